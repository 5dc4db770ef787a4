// The 3D view: renderer, the two cameras (orbit and the top-down map preset), the city's
// buildings (one glTF for a bundle, tiles loaded by view for a city), picking.
//
// Frames: the server speaks east-north-up metres (a bundle) or CRS easting, northing, height (a
// city). The view frame is that minus `offset` (the city's reference offset, zero for a bundle),
// so float32 vertices keep centimetres. three.js is y-up like glTF: view (e, n, u) is three.js
// (e, u, -n); everything the page draws itself lives in `enu`, a group that does this turn.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

export const COLORS = {
  background: 0xc9d3df,
  ground: 0xb9b9b0,
  building: 0xd9a37a,
  picked: 0xff4fd8,
};

export class SceneView {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
    this.renderer.setPixelRatio(1);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(COLORS.background);
    this.enu = new THREE.Group();
    this.enu.rotation.x = -Math.PI / 2;  // (e, n, u) -> (e, u, -n)
    this.scene.add(this.enu);
    this.buildings = new THREE.Group();
    this.scene.add(this.buildings);
    this.offset = [0, 0, 0];
    this.box = new THREE.Box3();  // of the view frame (e, n, u): everything
    this.focus = null;  // the part the presets frame (a city: its busiest tiles), else box
    this.buildingMaterial = new THREE.MeshLambertMaterial({ color: COLORS.building });
    this.pickedMaterial = new THREE.MeshLambertMaterial({ color: COLORS.picked });
    this.picked = null;

    this.ambient = new THREE.AmbientLight(0xffffff, 1.2);
    this.sunLight = new THREE.DirectionalLight(0xffffff, 1.8);
    this.sunLight.position.set(0.3, 1, 0.2);
    this.scene.add(this.ambient, this.sunLight);

    this.perspective = new THREE.PerspectiveCamera(45, 1, 1, 50000);
    this.ortho = new THREE.OrthographicCamera(-1, 1, 1, -1, 1, 50000);
    this.camera = this.perspective;
    this.mode = 'orbit';
    this.controls = null;
    this.listeners = [];
    this.loader = new GLTFLoader();
    this.resize();
    new ResizeObserver(() => { this.resize(); this.requestRender(); }).observe(canvas);
    this.renderQueued = false;
    this.frameHooks = [];
  }

  // Server coordinates to three.js world coordinates, and back.
  toThree(p) {
    return new THREE.Vector3(p[0] - this.offset[0], p[2] - this.offset[2], -(p[1] - this.offset[1]));
  }
  fromThree(v) {
    return [v.x + this.offset[0], -v.z + this.offset[1], v.y + this.offset[2]];
  }
  // Server coordinates to the enu group's local (view frame) coordinates.
  toView(p) {
    return new THREE.Vector3(p[0] - this.offset[0], p[1] - this.offset[1], p[2] - this.offset[2]);
  }

  resize() {
    const w = this.canvas.clientWidth || 1, h = this.canvas.clientHeight || 1;
    this.renderer.setSize(w, h, false);
    this.perspective.aspect = w / h;
    this.perspective.updateProjectionMatrix();
    this.fitOrtho();
  }

  fitOrtho() {
    const w = this.canvas.clientWidth || 1, h = this.canvas.clientHeight || 1;
    const b = this.framed();
    const size = b.isEmpty() ? new THREE.Vector3(100, 100, 10) : b.getSize(new THREE.Vector3());
    // Scale so the whole box fits, north up, 4 % margin.
    const half = 0.52 * Math.max(size.x, size.y * w / h);
    this.ortho.left = -half; this.ortho.right = half;
    this.ortho.top = half * h / w; this.ortho.bottom = -half * h / w;
    this.ortho.updateProjectionMatrix();
  }

  framed() { return this.focus ?? this.box; }

  centre() {
    const b = this.framed();
    return b.isEmpty() ? new THREE.Vector3() : b.getCenter(new THREE.Vector3());
  }

  setControls(camera, rotate) {
    if (this.controls) this.controls.dispose();
    this.camera = camera;
    this.controls = new OrbitControls(camera, this.canvas);
    this.controls.enableRotate = rotate;
    this.controls.screenSpacePanning = !rotate;
    this.controls.enableDamping = false;
    const c = this.centre();
    this.controls.target.set(c.x, c.z, -c.y);
    this.controls.addEventListener('change', () => this.viewChanged());
    this.controls.update();
  }

  // The map preset: orthographic, straight down, north up, east right, the whole scene in view.
  topDown() {
    const c = this.centre();
    const size = this.box.isEmpty() ? 100 : this.box.getSize(new THREE.Vector3()).z;  // height: all
    this.ortho.position.set(c.x, c.z + size + 2000, -c.y);
    this.ortho.up.set(0, 0, -1);
    this.ortho.zoom = 1;
    this.fitOrtho();
    this.ortho.lookAt(c.x, c.z, -c.y);
    this.mode = 'top';
    this.setControls(this.ortho, false);
    this.viewChanged();
  }

  orbit() {
    const c = this.centre();
    const size = this.framed().isEmpty() ? new THREE.Vector3(100, 100, 10) : this.framed().getSize(new THREE.Vector3());
    const r = 0.8 * Math.max(size.x, size.y);
    this.perspective.position.set(c.x - 0.3 * r, c.z + 0.7 * r, -c.y + 0.9 * r);
    this.perspective.up.set(0, 1, 0);
    this.mode = 'orbit';
    this.setControls(this.perspective, true);
    this.viewChanged();
  }

  onViewChange(fn) { this.listeners.push(fn); }
  viewChanged() {
    for (const fn of this.listeners) fn();
    this.requestRender();
  }

  requestRender() {
    if (this.renderQueued) return;
    this.renderQueued = true;
    requestAnimationFrame(() => { this.renderQueued = false; this.render(); });
  }

  render() {
    for (const fn of this.frameHooks) fn();
    this.renderer.render(this.scene, this.camera);
  }

  // Renders now and returns the frame's RGBA pixels, rows from the top (for the tests).
  readPixels() {
    this.render();
    const gl = this.renderer.getContext();
    const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const buf = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, buf);
    const out = new Uint8Array(w * h * 4);
    for (let y = 0; y < h; y++) out.set(buf.subarray((h - 1 - y) * w * 4, (h - y) * w * 4), y * w * 4);
    return { width: w, height: h, data: out };
  }

  // Server point -> canvas CSS pixel (x right, y down).
  project(p) {
    const v = this.toThree(p).project(this.camera);
    const r = this.canvas.getBoundingClientRect();
    return { x: (v.x + 1) / 2 * r.width, y: (1 - v.y) / 2 * r.height };
  }

  ray(clientX, clientY) {
    const r = this.canvas.getBoundingClientRect();
    const ndc = new THREE.Vector2(((clientX - r.left) / r.width) * 2 - 1, -((clientY - r.top) / r.height) * 2 + 1);
    const caster = new THREE.Raycaster();
    caster.setFromCamera(ndc, this.camera);
    return caster;
  }

  // The server point where the view ray through a pixel meets the horizontal plane at height z.
  pointAtHeight(clientX, clientY, z) {
    const plane = new THREE.Plane(new THREE.Vector3(0, 1, 0), -(z - this.offset[2]));
    const hit = this.ray(clientX, clientY).ray.intersectPlane(plane, new THREE.Vector3());
    return hit ? this.fromThree(hit) : null;
  }

  // The building under a pixel: its glTF node's extras (building_id, height_m), or null.
  pickBuilding(clientX, clientY) {
    const hits = this.ray(clientX, clientY).intersectObject(this.buildings, true);
    for (const h of hits) {
      for (let o = h.object; o; o = o.parent) {
        if (o.userData && o.userData.building_id !== undefined) {
          this.highlight(h.object);
          return { ...o.userData, name: o.name, point: this.fromThree(h.point) };
        }
      }
    }
    this.highlight(null);
    return null;
  }

  highlight(mesh) {
    if (this.picked) this.picked.material = this.buildingMaterial;
    this.picked = mesh;
    if (mesh) mesh.material = this.pickedMaterial;
    this.requestRender();
  }

  // Adds a glTF (ArrayBuffer) of buildings; returns its root.
  async addGlb(buffer, translation = [0, 0, 0]) {
    const gltf = await this.loader.parseAsync(buffer, '');
    const root = gltf.scene;
    root.position.set(translation[0], translation[2], -translation[1]);
    root.traverse((o) => {
      if (o.isMesh) {
        o.material = this.buildingMaterial;
        o.geometry.computeVertexNormals();
      }
    });
    this.buildings.add(root);
    this.requestRender();
    return root;
  }

  // The view-frame box of the buildings loaded, grown by `box` (view frame).
  extendBox(box) {
    this.box.union(box);
  }

  setSun(directionEnu, aboveHorizon) {
    const d = directionEnu;
    this.sunLight.position.set(d[0], d[2], -d[1]).multiplyScalar(1000);
    this.sunLight.intensity = aboveHorizon ? 1.8 : 0.0;
    this.requestRender();
  }
}

// Box in three.js world coordinates of a view-frame box.
export function viewBoxFromThree(b) {
  return new THREE.Box3(new THREE.Vector3(b.min.x, -b.max.z, b.min.y), new THREE.Vector3(b.max.x, -b.min.z, b.max.y));
}
