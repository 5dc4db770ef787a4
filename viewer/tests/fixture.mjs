// The browser tests' world, made by the real `helio` program: the Berlin-Kreuzberg tile
// imported at 4 m, its shadow atlas for 2026-06-21 (04:00 to 22:00 CEST, 30 min slots, 2 m
// cells), a closed-loop `helio simulate` run of the berlin_dynamic scenario on that bundle, and
// the same file as a city of 500 m tiles with a two-slot atlas.
// `node fixture.mjs setup` makes them (ctest's fixture step, about 10 to 20 s); every test then
// starts its own `helio serve --http 127.0.0.1:0` on them.
import { spawn, execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
export const SOURCE_DIR = path.resolve(here, '../..');
export const ASSETS = path.join(SOURCE_DIR, 'assets');

function need(name) {
  const v = process.env[name];
  if (!v) throw new Error(`${name} is not set (viewer/CMakeLists.txt sets it for the ctest tests)`);
  return v;
}

export const env = {
  helio: () => need('HELIO_CLI'),
  work: () => need('HELIO_VIEWER_WORK'),
  dist: () => process.env.HELIO_VIEWER_DIST || null,
  shots: () => process.env.HELIO_SCREENSHOT_DIR || path.join(need('HELIO_VIEWER_WORK'), '..', 'screenshots'),
};

export const DAY = '2026-06-21';
// The atlases' --start, --end and --step (minutes) in setup() below. The page takes their
// slots from the server's `info` (bundle.atlas_slots), so the URLs give none (no ?slots=).
export const SLOTS = [`${DAY}T04:00+02:00`, `${DAY}T22:00+02:00`, 30];
export const SLOTS_QUERY = '';
export const CITY_SLOTS = [`${DAY}T07:00+02:00`, `${DAY}T19:00+02:00`, 720];
export const CITY_SLOTS_QUERY = '';

export function fixturePaths(work = env.work()) {
  if (!fs.existsSync(path.join(work, 'fixture.done'))) {
    throw new Error(`${work}: no fixture; the ctest fixture step makes it (ctest -L browser, or node viewer/tests/fixture.mjs setup)`);
  }
  return paths(work);
}

function paths(work) {
  return {
    work,
    bundle: path.join(work, 'berlin'),
    atlas: path.join(work, 'berlin.atlas'),
    scenario: path.join(work, 'berlin_dynamic.json'),
    sim: path.join(work, 'sim'),
    city: path.join(work, 'city'),
    cityAtlas: path.join(work, 'city-atlas'),
  };
}

function run(cmd, args, opts = {}) {
  const t = Date.now();
  execFileSync(cmd, args, { stdio: ['ignore', 'ignore', 'inherit'], ...opts });
  console.log(`fixture: ${path.basename(cmd)} ${args[0]}: ${((Date.now() - t) / 1000).toFixed(1)} s`);
}

// The dynamic scenario of assets/scenarios/berlin_dynamic.json with the fixture's bundle as its
// city (its own "../../out/berlin" would depend on what the demo left in out/).
export function writeSimScenario(file, bundle) {
  const sc = JSON.parse(fs.readFileSync(path.join(ASSETS, 'scenarios', 'berlin_dynamic.json'), 'utf8'));
  sc.city = { bundle, shadow_mode: 'exact' };
  fs.writeFileSync(file, JSON.stringify(sc, null, 2));
}

// Makes the fixture anew (the previous one, made by another helio, may not match this one).
export function setup(work = env.work(), helio = env.helio()) {
  const p = paths(work);
  const stamp = path.join(work, 'fixture.done');
  fs.rmSync(work, { recursive: true, force: true });
  fs.mkdirSync(work, { recursive: true });
  run(helio, ['import', path.join(ASSETS, 'cities/berlin/kreuzberg_3910_5817.gml'), '--resolution', '4', '--out', p.bundle]);
  run(helio, ['atlas', p.bundle, '--start', SLOTS[0], '--end', SLOTS[1],
    '--step', `${SLOTS[2]}m`, '--resolution', '2', '--out', p.atlas]);
  writeSimScenario(p.scenario, p.bundle);
  run(helio, ['simulate', p.scenario, '--out', p.sim]);
  // A city of 500 m tiles from the same file, with a two-slot atlas (07:00 and 19:00).
  const src = path.join(work, 'city-src');
  fs.mkdirSync(src);
  fs.symlinkSync(path.join(ASSETS, 'cities/berlin/kreuzberg_3910_5817.gml'), path.join(src, 'kreuzberg_3910_5817.gml'));
  run(helio, ['import', src, '--tile-size', '500', '--resolution', '4', '--out', p.city]);
  run(helio, ['atlas', p.city, '--start', CITY_SLOTS[0], '--end', CITY_SLOTS[1], '--step', `${CITY_SLOTS[2]}m`,
    '--resolution', '4', '--out', p.cityAtlas]);
  fs.writeFileSync(stamp, new Date().toISOString() + '\n');
  return p;
}

// `helio serve ... --http 127.0.0.1:0`: resolves once it has printed the port it listens on.
export function startServe(target, extra = [], helio = env.helio()) {
  const args = ['serve', target, '--http', '127.0.0.1:0', ...extra];
  if (env.dist()) args.push('--viewer', env.dist());
  const proc = spawn(helio, args, { stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '', err = '';
  proc.stderr.on('data', (d) => { err += d; });
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => { proc.kill('SIGKILL'); reject(new Error(`helio serve printed no port in 60 s:\n${out}\n${err}`)); }, 60000);
    proc.on('exit', (code) => { clearTimeout(timer); reject(new Error(`helio serve exited (${code}):\n${out}\n${err}`)); });
    proc.stdout.on('data', (d) => {
      out += d;
      const m = /https?:\/\/127\.0\.0\.1:(\d+)|http\s+127\.0\.0\.1:(\d+)/.exec(out);
      if (!m) return;
      clearTimeout(timer);
      proc.removeAllListeners('exit');
      const port = Number(m[1] || m[2]);
      resolve({
        proc, port, url: `http://127.0.0.1:${port}/`, stderr: () => err,
        stop: () => new Promise((res) => {
          if (proc.exitCode !== null) return res(proc.exitCode);
          proc.on('exit', (code) => res(code));
          proc.kill('SIGTERM');
        }),
      });
    });
  });
}

export function screenshotPath(name) {
  const dir = env.shots();
  fs.mkdirSync(dir, { recursive: true });
  return path.join(dir, `${name}.png`);
}

if (process.argv[1] === fileURLToPath(import.meta.url) && process.argv[2] === 'setup') {
  const t = Date.now();
  setup();
  console.log(`fixture: ready in ${((Date.now() - t) / 1000).toFixed(1)} s`);
}
