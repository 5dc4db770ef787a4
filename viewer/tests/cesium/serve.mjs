// The static server of the CesiumJS test page (viewer/tests/cesium.test.mjs), on loopback:
//   /cesium/...  npm's cesium Build/Cesium from viewer/node_modules (nothing from a CDN)
//   /page/...    this folder (index.html, page.js)
//   /NAME/...    each tileset folder given in `mounts`
// Also a command, to look at a tileset yourself (docs/gis.md, "3D Tiles 1.1"):
//   node viewer/tests/cesium/serve.mjs DIR [PORT]   then open the URL it prints.
import fs from 'node:fs';
import http from 'node:http';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
export const CESIUM_BUILD = path.resolve(here, '../../node_modules/cesium/Build/Cesium');

const MIME = {
  '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.css': 'text/css',
  '.json': 'application/json', '.glb': 'model/gltf-binary', '.wasm': 'application/wasm',
  '.png': 'image/png', '.jpg': 'image/jpeg', '.svg': 'image/svg+xml', '.xml': 'application/xml',
};

// Resolves to the listening http.Server (port 0: an ephemeral one; see server.address().port).
export function serveCesium(mounts, port = 0) {
  if (!fs.existsSync(path.join(CESIUM_BUILD, 'Cesium.js'))) {
    throw new Error(`${CESIUM_BUILD}/Cesium.js is missing: run \`npm ci\` in viewer/ (scripts/install-deps.sh does)`);
  }
  const roots = { ...mounts, cesium: CESIUM_BUILD, page: here };
  const server = http.createServer((req, res) => {
    let file = null;
    try {
      const url = new URL(req.url, 'http://localhost');
      const [, top, ...rest] = decodeURIComponent(url.pathname).split('/');
      const root = Object.hasOwn(roots, top) ? path.resolve(roots[top]) : null;
      const f = root && path.resolve(root, rest.join('/') || 'index.html');
      // Only files inside a mount: no `..` out of it.
      if (f && f.startsWith(root + path.sep) && fs.statSync(f, { throwIfNoEntry: false })?.isFile()) file = f;
    } catch { /* a malformed URL is a 404 like any other */ }
    if (!file) {
      res.writeHead(404, { 'content-type': 'text/plain' });
      res.end(`not found: ${req.url}\n`);
      return;
    }
    res.writeHead(200, { 'content-type': MIME[path.extname(file)] || 'application/octet-stream' });
    fs.createReadStream(file).pipe(res);
  });
  return new Promise((resolve, reject) => {
    server.once('error', reject);
    server.listen(port, '127.0.0.1', () => resolve(server));
  });
}

if (process.argv[1] === fileURLToPath(import.meta.url)) {
  const [dir, port = '0'] = process.argv.slice(2);
  if (!dir || !fs.existsSync(path.join(dir, 'tileset.json'))) {
    console.error('usage: node viewer/tests/cesium/serve.mjs DIR [PORT]   (DIR holds a tileset.json, from `helio export ... --3dtiles DIR`)');
    process.exit(2);
  }
  const server = await serveCesium({ tiles: dir }, Number(port));
  console.log(`http://127.0.0.1:${server.address().port}/page/?tileset=/tiles/tileset.json`);
}
