// Frame rate and load time of the viewer in headless chromium (a driver, not a test; numbers go
// to docs/performance.md). For each world: the time from navigation to the scene loaded and the
// first shadow layer drawn, then frames per second over `--seconds` while the camera orbits
// (one render per requestAnimationFrame), and the same with everything hidden: the baseline of
// this browser and renderer, measured in the same run.
//
//   node viewer/tests/measure.mjs --helio build/app/helio --bundle B --atlas A \
//        [--city C --city-atlas CA] [--viewer build/viewer/dist] [--seconds 5] [--query ?date=...]
import { parseArgs } from 'node:util';
import { startServe } from './fixture.mjs';
import { startViewer } from './browser.mjs';

const { values: a } = parseArgs({
  options: {
    helio: { type: 'string' }, bundle: { type: 'string' }, atlas: { type: 'string' },
    city: { type: 'string' }, 'city-atlas': { type: 'string' }, viewer: { type: 'string' },
    seconds: { type: 'string', default: '5' }, query: { type: 'string', default: '' },
  },
});
if (!a.helio) throw new Error('measure.mjs: --helio is required');
if (a.viewer) process.env.HELIO_VIEWER_DIST = a.viewer;
const seconds = Number(a.seconds);

// Orbits the camera about its target for `s` seconds, one render per frame; frames per second.
async function orbitFps(page, s, hidden) {
  return page.evaluate(async ({ s, hidden }) => {
    const v = window.helio.view;
    v.orbit();
    const shown = [v.buildings.visible, v.enu.visible];
    if (hidden) { v.buildings.visible = false; v.enu.visible = false; }
    const c = v.controls, cam = v.camera;
    const off = cam.position.clone().sub(c.target);
    let frames = 0;
    const t0 = performance.now();
    await new Promise((done) => {
      const tick = (now) => {
        const ang = ((now - t0) / 1000) * 0.5;
        cam.position.set(c.target.x + off.x * Math.cos(ang) - off.z * Math.sin(ang), c.target.y + off.y,
          c.target.z + off.x * Math.sin(ang) + off.z * Math.cos(ang));
        cam.lookAt(c.target);
        v.render();
        frames++;
        if (now - t0 < s * 1000) requestAnimationFrame(tick); else done();
      };
      requestAnimationFrame(tick);
    });
    const fps = frames / ((performance.now() - t0) / 1000);
    [v.buildings.visible, v.enu.visible] = shown;
    return fps;
  }, { s, hidden });
}

async function triangles(page) {
  return page.evaluate(() => {
    let n = 0;
    window.helio.view.buildings.traverse((o) => {
      if (o.isMesh) n += (o.geometry.index ? o.geometry.index.count : o.geometry.attributes.position.count) / 3;
    });
    return n;
  });
}

async function measure(name, target, atlas) {
  const t0 = Date.now();
  const v = await startViewer((t, x) => startServe(t, x, a.helio), target, atlas ? ['--atlas', atlas] : [], { query: a.query });
  const wall = (Date.now() - t0) / 1000;
  try {
    const r = await v.page.evaluate(() => ({ state: window.helio.state, error: window.helio.error, t: window.helio.timings,
      nav: performance.getEntriesByType('navigation')[0].startTime, tiles: window.helio.tiles ? window.helio.tiles() : null }));
    if (r.state !== 'ready') throw new Error(`${name}: ${r.error}`);
    // Tiles still coming in after the first: wait until none is in flight.
    if (r.tiles) await v.page.waitForFunction(() => window.helio.tiles().inFlight === 0, null, { timeout: 120000 });
    const tiles = r.tiles ? await v.page.evaluate(() => window.helio.tiles()) : null;
    const fps = await orbitFps(v.page, seconds, false);
    const base = await orbitFps(v.page, seconds, true);
    const row = {
      world: name, load_scene_s: ((r.t.scene - r.nav) / 1000).toFixed(2),
      load_ready_s: ((r.t.shadows - r.nav) / 1000).toFixed(2),
      modules_s: ((r.t.start - r.nav) / 1000).toFixed(2),
      serve_and_browser_start_to_ready_s: wall.toFixed(1),
      triangles: await triangles(v.page), tiles_loaded: tiles ? `${tiles.loaded}/${tiles.total}` : '-',
      fps_orbit: fps.toFixed(1), fps_empty_baseline: base.toFixed(1),
    };
    console.log(JSON.stringify(row));
    return row;
  } finally {
    await v.close();
  }
}

const rows = [];
if (a.bundle) rows.push(await measure('bundle', a.bundle, a.atlas));
if (a.city) rows.push(await measure('city', a.city, a['city-atlas']));
console.table(rows);
