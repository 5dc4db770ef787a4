// Debian's chromium driven by playwright-core (no browser download): headless, software WebGL
// (SwiftShader through ANGLE), and none of chromium's background connections, which this
// machine's closed network refuses (/work/shared/docs/DEPENDENCIES.md).
import { chromium } from 'playwright-core';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';

export function chromiumPath() {
  if (process.env.HELIO_CHROMIUM) return process.env.HELIO_CHROMIUM;
  for (const p of ['/usr/bin/chromium', '/usr/bin/chromium-browser']) if (fs.existsSync(p)) return p;
  return execFileSync('sh', ['-c', 'command -v chromium'], { encoding: 'utf8' }).trim();
}

export async function launch() {
  return chromium.launch({
    executablePath: chromiumPath(),
    headless: true,
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--disable-quic', '--no-first-run', '--disable-default-apps', '--disable-breakpad'],
  });
}

// A page of the viewer at `url`, with every console error and page error collected.
export async function openViewer(browser, url, { width = 1200, height = 700, timezoneId = 'Europe/Berlin' } = {}) {
  const context = await browser.newContext({ viewport: { width, height }, timezoneId });
  const page = await context.newPage();
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(`console: ${m.text()} [${m.location().url}]`); });
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  page.on('requestfailed', (r) => errors.push(`requestfailed: ${r.url()} ${r.failure()?.errorText}`));
  await page.goto(url);
  await page.waitForFunction(() => window.helio && (window.helio.state === 'ready' || window.helio.state === 'error'),
    null, { timeout: 60000 });
  return { context, page, errors };
}

// The fixture's server (with the simulation's replay) and a browser page of its viewer.
export async function startViewer(startServe, target, serveArgs, { query = '', ...opts } = {}) {
  const serve = await startServe(target, serveArgs);
  const browser = await launch();
  try {
    const v = await openViewer(browser, `${serve.url}${query}`, opts);
    return { serve, browser, ...v, close: async () => { await browser.close(); return serve.stop(); } };
  } catch (e) {
    await browser.close();
    await serve.stop();
    throw new Error(`${e.message}\nhelio serve stderr:\n${serve.stderr()}`);
  }
}

// Sets the range input `id` to `value` by the keyboard, as a user does: Home, then arrow keys.
export async function slideTo(page, id, value) {
  const s = page.locator(`#${id}`);
  await s.focus();
  await page.keyboard.press('Home');
  for (let k = 0; k < value; k++) await page.keyboard.press('ArrowRight');
}

// Any page at `url` (not the viewer: e.g. tests/cesium/), with every console error, page error
// and failed request collected, and every requested URL; resolves once `ready` (a function run
// in the page) returns true.
export async function openPage(browser, url, ready, { width = 1200, height = 700, timeout = 60000 } = {}) {
  const context = await browser.newContext({ viewport: { width, height } });
  const page = await context.newPage();
  const errors = [];
  const requests = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(`console: ${m.text()} [${m.location().url}]`); });
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  page.on('requestfailed', (r) => errors.push(`requestfailed: ${r.url()} ${r.failure()?.errorText}`));
  page.on('request', (r) => requests.push(r.url()));
  await page.goto(url);
  await page.waitForFunction(ready, null, { timeout });
  return { context, page, errors, requests };
}
