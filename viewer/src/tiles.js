// A city's tiles, loaded by view: a tile is fetched (GET /api/tiles/ID.glb, metres relative to
// the city's reference offset) when its box is in the camera's frustum and within `range` of
// the point the camera looks at; at most `maxLoaded` stay, the farthest out of view go first.
import * as THREE from 'three';

export class TileLoader {
  constructor(view, rpc, list, { range = 2500, maxLoaded = 24, concurrent = 2 } = {}) {
    this.view = view;
    this.rpc = rpc;
    this.range = range;
    this.maxLoaded = maxLoaded;
    this.concurrent = concurrent;
    this.tiles = list.tiles.map((t) => ({
      id: t.id,
      // min/max are server (CRS) coordinates; the box is three.js world coordinates.
      box: new THREE.Box3().setFromPoints([view.toThree(t.min), view.toThree(t.max)]),
      buildings: t.buildings ?? 0, root: null, loading: false, lastSeen: 0,
    }));
    this.inFlight = 0;
    this.loadedCount = 0;
    this.onLoaded = null;
    this.frame = 0;
  }

  // The view box (e, n, u) of all tiles.
  viewBox() {
    const b = new THREE.Box3();
    for (const t of this.tiles) b.union(t.box);
    return new THREE.Box3(new THREE.Vector3(b.min.x, -b.max.z, b.min.y), new THREE.Vector3(b.max.x, -b.min.z, b.max.y));
  }

  // The view box of the tile with the most buildings, grown by `margin` metres: what the
  // presets frame first.
  busiestBox(margin) {
    const t = this.tiles.reduce((a, b) => (b.buildings > a.buildings ? b : a), this.tiles[0]);
    const b = t.box;
    return new THREE.Box3(new THREE.Vector3(b.min.x - margin, -b.max.z - margin, b.min.y),
      new THREE.Vector3(b.max.x + margin, -b.min.z + margin, b.max.y));
  }

  wanted() {
    const cam = this.view.camera;
    cam.updateMatrixWorld();
    const frustum = new THREE.Frustum().setFromProjectionMatrix(
      new THREE.Matrix4().multiplyMatrices(cam.projectionMatrix, cam.matrixWorldInverse));
    const target = this.view.controls ? this.view.controls.target : new THREE.Vector3();
    return this.tiles
      .map((t) => ({ t, d: t.box.distanceToPoint(target), seen: frustum.intersectsBox(t.box) }))
      .filter((x) => x.seen && x.d <= this.range)
      .sort((a, b) => a.d - b.d);
  }

  update() {
    this.frame++;
    const want = this.wanted();
    for (const { t } of want) t.lastSeen = this.frame;
    for (const { t } of want) {
      if (this.inFlight >= this.concurrent) break;
      if (!t.root && !t.loading) this.load(t);
    }
    this.evict();
  }

  async load(t) {
    t.loading = true;
    this.inFlight++;
    try {
      const buf = await this.rpc.get(`api/tiles/${encodeURIComponent(t.id)}.glb`, 'buffer');
      if (buf) {
        t.root = await this.view.addGlb(buf);
        this.loadedCount++;
      }
    } finally {
      t.loading = false;
      this.inFlight--;
    }
    if (this.onLoaded) this.onLoaded(t);
    this.update();
  }

  evict() {
    const loaded = this.tiles.filter((t) => t.root);
    if (loaded.length <= this.maxLoaded) return;
    loaded.sort((a, b) => a.lastSeen - b.lastSeen);
    for (const t of loaded.slice(0, loaded.length - this.maxLoaded)) {
      if (t.lastSeen === this.frame) break;  // everything left is in view
      this.view.buildings.remove(t.root);
      t.root.traverse((o) => o.geometry?.dispose());
      t.root = null;
      this.loadedCount--;
    }
  }

  state() {
    return { total: this.tiles.length, loaded: this.loadedCount, inFlight: this.inFlight, wanted: this.wanted().map((x) => x.t.id) };
  }
}
