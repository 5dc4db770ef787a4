// (b) Moving the time slider from morning to evening moves the shade from the west to the east
// side of the buildings, measured on the rendered top-down frame; the day's animation steps the
// slider; the sun-hours layer equals the sum of the server's own sunlit answers over the day.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { fixturePaths, startServe, screenshotPath, SLOTS, SLOTS_QUERY } from './fixture.mjs';
import { startViewer, slideTo } from './browser.mjs';
import { decode, classify, shadeSides } from './pixels.mjs';

const fx = fixturePaths();
let v;
before(async () => {
  v = await startViewer(startServe, fx.bundle, ['--atlas', fx.atlas, '--replay', fx.sim], { query: SLOTS_QUERY });
});
after(async () => { if (v) assert.equal(await v.close(), 0); });

const SHADE = { shaded: [0x2b, 0x3f, 0x8c], sunlit: [0xef, 0xe3, 0xa6] };

// Slider index of the slot at UTC time HH:MM.
const slotOf = (page, hhmm) => page.evaluate((h) => window.helio.times.findIndex((t) =>
  new Date(t).toISOString().slice(11, 16) === h), hhmm);

async function shadeAt(page, utcHHMM, name) {
  const k = await slotOf(page, utcHHMM);
  assert.ok(k >= 0, `a slot at ${utcHHMM}Z`);
  const n = await page.evaluate(() => window.helio.shadow.updates);
  await slideTo(page, 'time-slider', k);
  await page.waitForFunction(({ n, k }) => !window.helio.shadow.busy && window.helio.shadow.updates > n &&
    window.helio.shadow.time === document.getElementById('time-label').textContent &&
    Number(document.getElementById('time-slider').value) === k, { n, k }, { timeout: 60000 });
  const f = decode(await page.evaluate(() => window.helio.readPixels()));
  await page.screenshot({ path: screenshotPath(name) });
  const s = shadeSides(classify(f, SHADE), f.width, f.height);
  const sun = await page.evaluate(() => window.helio.shadow.sun);
  return { ...s, time: await page.evaluate(() => window.helio.shadow.time), azimuth: sun.azimuth_deg };
}

test('morning shade lies west of the buildings, evening shade east', async () => {
  const { page, errors } = v;
  await page.evaluate(() => window.helio.topDown());
  await page.fill('#height', '2');
  await page.dispatchEvent('#height', 'change');
  const morning = await shadeAt(page, '05:00', 'shadows_0700');  // 07:00+02:00
  const evening = await shadeAt(page, '17:00', 'shadows_1900');  // 19:00+02:00
  console.log('morning', morning, '\nevening', evening);
  assert.equal(morning.time, '2026-06-21T07:00:00+02:00');
  assert.equal(evening.time, '2026-06-21T19:00:00+02:00');
  // The sun: east-north-east in the morning, west-north-west in the evening (the server's sun).
  assert.ok(morning.azimuth > 45 && morning.azimuth < 110, `morning azimuth ${morning.azimuth}`);
  assert.ok(evening.azimuth > 250 && evening.azimuth < 315, `evening azimuth ${evening.azimuth}`);
  assert.ok(morning.shadePixels > 5000 && evening.shadePixels > 5000);
  // Shade runs that end at a building's west wall against those that start at its east wall.
  assert.ok(morning.westFraction > 0.55, `morning: ${morning.westFraction} of the shade beside buildings is west of them`);
  assert.ok(evening.westFraction < 0.45, `evening: ${evening.westFraction} of the shade beside buildings is west of them`);
  // And the centroid of the shade, relative to the buildings', moves east by at least 10 px.
  const m = morning.shadeMeanX - morning.buildingMeanX, e = evening.shadeMeanX - evening.buildingMeanX;
  assert.ok(m < 0 && e > 0 && e - m > 10, `shade centroid relative to buildings: morning ${m} px, evening ${e} px`);
  assert.deepEqual(errors, []);
});

test('the animation steps the slider through the day', async () => {
  const { page, errors } = v;
  const k0 = Number(await page.inputValue('#time-slider'));
  const n0 = await page.evaluate(() => window.helio.shadow.updates);
  await page.click('#animate');
  await page.waitForFunction((n) => window.helio.shadow.updates >= n + 3, n0, { timeout: 60000 });
  await page.click('#animate');
  const k1 = Number(await page.inputValue('#time-slider'));
  assert.ok(k1 !== k0, `slider moved from ${k0} to ${k1}`);
  assert.deepEqual(errors, []);
});

test('sun hours are the day\'s sunlit slots summed, per cell', async () => {
  const { page, errors } = v;
  await page.fill('#height', '6');
  await page.dispatchEvent('#height', 'change');
  await page.waitForFunction(() => !window.helio.shadow.busy && window.helio.shadow.height === 6, null, { timeout: 60000 });
  await page.click('#sunhours-run');
  await page.waitForFunction(() => window.helio.sunHours?.visible && window.helio.sunHours.height === 6, null, { timeout: 120000 });
  const sh = await page.evaluate(() => {
    const s = window.helio.sunHours;
    return { ...s, grid: { ...s.grid } };
  });
  await page.screenshot({ path: screenshotPath('sunhours_6m') });
  assert.equal(sh.day, '2026-06-21');
  assert.ok(sh.slots >= 24, `${sh.slots} slots`);
  // 40 cells spread over the grid: the server's sunlit answer at each slot, summed here.
  const g = sh.grid, cells = [];
  for (let s = 0; s < 40; s++) cells.push(Math.floor(((s * 7919) % 1000) / 1000 * g.nx * g.ny));
  const pts = cells.map((k) => [g.xmin + (k % g.nx + 0.5) * g.cell, g.ymin + (Math.floor(k / g.nx) + 0.5) * g.cell, 6]);
  const want = new Array(cells.length).fill(0);
  for (const t of sh.slotTimes) {
    const res = await fetch(`${v.serve.url}rpc`, { method: 'POST', body: JSON.stringify({ id: 1, method: 'sunlit', params: { points: pts, time: t } }) });
    const lit = (await res.json()).result.sunlit;
    lit.forEach((b, i) => { want[i] += b ? SLOTS[2] / 60 : 0; });  // the atlas's step, hours
  }
  let compared = 0;
  cells.forEach((k, i) => {
    if (sh.occupied[k]) return;
    compared++;
    assert.ok(Math.abs(sh.hours[k] - want[i]) < 1e-9, `cell ${k}: ${sh.hours[k]} h, server ${want[i]} h`);
  });
  assert.ok(compared > 20);
  assert.ok(Math.abs(sh.maxHours - Math.max(...sh.hours.filter((_, k) => !sh.occupied[k]))) < 1e-9);
  assert.equal(await page.locator('#sunhours-max').textContent(), `${sh.maxHours.toFixed(2)} h`);
  assert.ok(sh.maxHours > 10, `an open cell has ${sh.maxHours} h of sun at the solstice`);
  await page.click('#sunhours-hide');
  assert.deepEqual(errors, []);
});
