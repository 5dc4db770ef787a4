// Screenshots of the viewer's states for a person to look at (scripts/demo.sh puts them in
// out/viewer). Not a test: it asserts nothing beyond the page reaching each state.
//
//   node viewer/tests/screenshots.mjs --helio build/app/helio --bundle out/berlin \
//        --atlas out/berlin.atlas [--replay out/simulate/hybrid] [--viewer build/viewer/dist] --out out/viewer
import fs from 'node:fs';
import path from 'node:path';
import { parseArgs } from 'node:util';
import { startServe } from './fixture.mjs';
import { startViewer, slideTo } from './browser.mjs';

const { values: a } = parseArgs({
  options: {
    helio: { type: 'string' }, bundle: { type: 'string' }, atlas: { type: 'string' },
    replay: { type: 'string' }, viewer: { type: 'string' }, out: { type: 'string' },
    query: { type: 'string', default: '' },
  },
});
for (const k of ['helio', 'bundle', 'out']) if (!a[k]) throw new Error(`screenshots.mjs: --${k} is required`);
if (a.viewer) process.env.HELIO_VIEWER_DIST = a.viewer;
fs.mkdirSync(a.out, { recursive: true });

const serveArgs = [];
if (a.atlas) serveArgs.push('--atlas', a.atlas);
if (a.replay) serveArgs.push('--replay', a.replay);
const v = await startViewer((t, x) => startServe(t, x, a.helio), a.bundle, serveArgs, { query: a.query });
const { page } = v;
const shot = async (name) => {
  const file = path.join(a.out, `${name}.png`);
  await page.screenshot({ path: file });
  console.log(`screenshots: ${file}`);
};
const idle = () => page.waitForFunction(() => !window.helio.shadow.busy, null, { timeout: 120000 });

try {
  if (await page.evaluate(() => window.helio.state) !== 'ready') throw new Error(await page.evaluate(() => window.helio.error));
  await page.click('#view-orbit');
  await shot('viewer_orbit');
  await page.click('#view-top');
  // Shadows at 07:00 and 19:00 local time (the slots nearest), at 2 m.
  for (const hh of ['07', '19']) {
    const k = await page.evaluate((h) => window.helio.times.findIndex((t) =>
      new Intl.DateTimeFormat('en-GB', { hour: '2-digit', hour12: false }).format(t) === h), hh);
    if (k < 0) continue;
    await slideTo(page, 'time-slider', k);
    await page.waitForFunction((k) => Number(document.getElementById('time-slider').value) === k, k);
    await idle();
    await shot(`viewer_shadows_${hh}00`);
  }
  await page.click('#sunhours-run');
  await page.waitForFunction(() => window.helio.sunHours?.visible, null, { timeout: 300000 });
  await shot('viewer_sunhours');
  await page.click('#sunhours-hide');
  await idle();
  // A plan from the west to the east of the Berlin tile, at 40 m, with A* (its points are the
  // tile's local metres, so a city gets no plan shot here; viewer_browser_city_plan takes one).
  const city = await page.evaluate(() => window.helio.info.bundle?.kind === 'city');
  if (!city) await planShot();
  if (await page.evaluate(() => window.helio.replay.loaded)) {
    await page.selectOption('#replay-speed', '64');
    await page.click('#replay-play');
    await page.waitForFunction(() => window.helio.replay.ended, null, { timeout: 120000 });
    await shot('viewer_replay_end');
  }
} finally {
  await v.close();
}

async function planShot() {
  await page.selectOption('#planner', 'astar');
  await page.click('#pick-start');
  const box = await page.locator('#canvas').boundingBox();
  for (const p of [[-400, -100, 40], [300, 120, 40]]) {
    const px = await page.evaluate((q) => window.helio.project(q), p);
    await page.mouse.click(box.x + px.x, box.y + px.y);
  }
  await page.click('#plan-run');
  await page.waitForFunction(() => window.helio.plans > 0, null, { timeout: 60000 });
  await shot('viewer_plan');
}
