// The atlas's shadows and the sun-hours layer, both a texture on a horizontal plane at the
// chosen height: one cell per grid point, from `sunlit` batches of the grid's cell centres
// (and one `occupied` batch, so cells inside buildings are left clear: they are not shade).
import * as THREE from 'three';

export const SHADE_COLORS = {
  sunlit: [0xef, 0xe3, 0xa6],
  shaded: [0x2b, 0x3f, 0x8c],
};

// A grid of square cells over a view-frame box, at most `maxCells` cells. Corners on whole
// metres so the centres are short numbers in the request text.
export function makeGrid(box, maxCells) {
  const w = box.max.x - box.min.x, h = box.max.y - box.min.y;
  const cell = Math.max(1, Math.ceil(Math.sqrt((w * h) / maxCells)));
  const xmin = Math.floor(box.min.x), ymin = Math.floor(box.min.y);
  const nx = Math.max(1, Math.ceil((box.max.x - xmin) / cell));
  const ny = Math.max(1, Math.ceil((box.max.y - ymin) / cell));
  return { xmin, ymin, nx, ny, cell };
}

// Cell centres in server coordinates at view height z (server height offset[2] + z), row by
// row from the south-west.
export function gridPoints(grid, offset, zView) {
  const z = offset[2] + zView;
  const pts = new Array(grid.nx * grid.ny);
  for (let j = 0; j < grid.ny; j++) {
    for (let i = 0; i < grid.nx; i++) {
      pts[j * grid.nx + i] = [offset[0] + grid.xmin + (i + 0.5) * grid.cell,
        offset[1] + grid.ymin + (j + 0.5) * grid.cell, z];
    }
  }
  return pts;
}

// One batch method over many points, split into requests the server accepts: at most its
// max_batch_points, and well under max_request_bytes (about 32 bytes a point in the text).
export async function batch(rpc, method, points, extra, limits) {
  const byBytes = Math.floor((limits?.max_request_bytes ?? 1048576) / 64);
  const size = Math.max(1, Math.min(limits?.max_batch_points ?? 100000, byBytes));
  const parts = [];
  for (let k = 0; k < points.length; k += size) parts.push(points.slice(k, k + size));
  const key = method === 'occupied' ? 'occupied' : 'sunlit';
  const out = new Uint8Array(points.length);
  let at = 0;
  const answers = await Promise.all(parts.map((p) => rpc.call(method, { points: p, ...extra })));
  for (const a of answers) {
    for (const v of a[key]) out[at++] = v ? 1 : 0;
  }
  return out;
}

function ramp(t) {
  // Dark blue (no sun) to pale yellow (all day), as the legend's CSS gradient.
  const stops = [[0x1b, 0x2a, 0x6b], [0x2f, 0x7f, 0xb8], [0x6c, 0xc4, 0xa4], [0xf2, 0xe3, 0x5c], [0xff, 0xf6, 0xc8]];
  const x = Math.min(1, Math.max(0, t)) * (stops.length - 1);
  const k = Math.min(stops.length - 2, Math.floor(x)), f = x - k;
  return stops[k].map((c, i) => Math.round(c + f * (stops[k + 1][i] - c)));
}

export class GroundLayer {
  constructor(view) {
    this.view = view;
    this.mesh = null;
    this.texture = null;
    this.grid = null;
  }

  // Puts the grid's texture at view-frame height zView; `color(k)` gives cell k's RGBA.
  show(grid, zView, color) {
    const { nx, ny, cell } = grid;
    const data = new Uint8Array(nx * ny * 4);
    for (let k = 0; k < nx * ny; k++) data.set(color(k), 4 * k);
    if (!this.mesh || this.grid !== grid) {
      this.dispose();
      this.texture = new THREE.DataTexture(data, nx, ny, THREE.RGBAFormat);
      this.texture.magFilter = THREE.NearestFilter;
      this.texture.minFilter = THREE.NearestFilter;
      this.texture.colorSpace = THREE.SRGBColorSpace;
      const geom = new THREE.PlaneGeometry(nx * cell, ny * cell);
      const mat = new THREE.MeshBasicMaterial({ map: this.texture, transparent: true, side: THREE.DoubleSide, depthWrite: false });
      this.mesh = new THREE.Mesh(geom, mat);
      this.mesh.renderOrder = 1;
      this.view.enu.add(this.mesh);
      this.grid = grid;
    } else {
      this.texture.image.data.set(data);
    }
    this.texture.needsUpdate = true;
    this.mesh.position.set(grid.xmin + nx * cell / 2, grid.ymin + ny * cell / 2, zView);
    this.mesh.visible = true;
    this.view.requestRender();
  }

  hide() {
    if (this.mesh) this.mesh.visible = false;
    this.view.requestRender();
  }

  dispose() {
    if (!this.mesh) return;
    this.view.enu.remove(this.mesh);
    this.mesh.geometry.dispose();
    this.mesh.material.dispose();
    this.texture.dispose();
    this.mesh = null;
  }
}

export function shadowColor(sunlit, occupied) {
  return (k) => occupied[k] ? [0, 0, 0, 0] : [...(sunlit[k] ? SHADE_COLORS.sunlit : SHADE_COLORS.shaded), 255];
}

export function sunHoursColor(hours, occupied, maxHours) {
  return (k) => occupied[k] ? [0, 0, 0, 0] : [...ramp(maxHours > 0 ? hours[k] / maxHours : 0), 255];
}
