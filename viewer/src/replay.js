// The replay of a `helio simulate` run (GET /api/replay, written by `helio simulate --out` as
// replay.json): the planned global path, the vehicle and its trail coloured by mode, the
// unknown obstacles along their tracks, the sensor's detections of the current step, and a
// marker at every mode switch once the replay has passed it.
import * as THREE from 'three';

export const MODE_COLORS = { tracking: 0x2a9d3a, reactive: 0xe4572e };
const modeColor = (m) => MODE_COLORS[m] ?? 0x555555;

// Index of the last element of `list` with key(el) <= t (0 when t is before the first).
export function lastAtOrBefore(list, t, key) {
  let lo = 0, hi = list.length - 1;
  if (hi < 0 || key(list[0]) > t) return 0;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (key(list[mid]) <= t) lo = mid; else hi = mid - 1;
  }
  return lo;
}

// Position on a track [{t_s, position}] at time t, linear between samples, held at the ends.
export function trackAt(track, t) {
  const i = lastAtOrBefore(track, t, (s) => s.t_s);
  const a = track[i], b = track[Math.min(i + 1, track.length - 1)];
  if (b === a || b.t_s <= a.t_s || t <= a.t_s) return a.position;
  const f = Math.min(1, (t - a.t_s) / (b.t_s - a.t_s));
  return a.position.map((v, k) => v + f * (b.position[k] - v));
}

export class ReplayLayer {
  constructor(view, data) {
    this.view = view;
    this.data = data;
    this.group = new THREE.Group();
    view.enu.add(this.group);
    this.t0 = data.steps.length ? data.steps[0].t_s : 0;
    this.t1 = data.steps.length ? data.steps[data.steps.length - 1].t_s : 0;
    this.build();
  }

  line(points, material) {
    const l = new THREE.Line(new THREE.BufferGeometry().setFromPoints(points), material);
    l.renderOrder = 5;
    this.group.add(l);
    return l;
  }

  build() {
    const v = this.view, d = this.data;
    if (d.global_path?.length > 1) {
      this.line(d.global_path.map((p) => v.toView(p)), new THREE.LineDashedMaterial({ color: 0x1f4e9c, dashSize: 4, gapSize: 3, depthTest: false, transparent: true }))
        .computeLineDistances();
    }
    // The trail: every step, coloured by its mode, drawn up to the current step.
    const pts = d.steps.map((s) => v.toView(s.position));
    const colors = [];
    for (const s of d.steps) colors.push(...new THREE.Color(modeColor(s.mode)).toArray());
    const g = new THREE.BufferGeometry().setFromPoints(pts);
    g.setAttribute('color', new THREE.Float32BufferAttribute(colors, 3));
    this.trail = new THREE.Line(g, new THREE.LineBasicMaterial({ vertexColors: true, depthTest: false, transparent: true }));
    this.trail.renderOrder = 5;
    this.group.add(this.trail);

    // The vehicle: a cone along its heading (degrees from north, eastward), 12 m long.
    const cone = new THREE.ConeGeometry(4, 12, 12);
    cone.rotateZ(-Math.PI / 2);  // apex along +x (east) before the heading turn
    this.vehicle = new THREE.Mesh(cone, new THREE.MeshBasicMaterial({ color: 0x111111, depthTest: false, transparent: true }));
    this.vehicle.renderOrder = 6;
    this.group.add(this.vehicle);

    this.obstacles = (d.obstacles || []).map((o) => {
      const size = o.size_m ?? o.size;
      const geom = size ? new THREE.BoxGeometry(...size) : new THREE.SphereGeometry(o.radius_m ?? 1, 16, 12);
      const m = new THREE.Mesh(geom, new THREE.MeshBasicMaterial({ color: 0x9b59b6, transparent: true, opacity: 0.85, depthTest: false }));
      m.renderOrder = 6;
      this.group.add(m);
      return { o, m };
    });

    this.detections = new THREE.Points(new THREE.BufferGeometry(),
      new THREE.PointsMaterial({ color: 0x00bcd4, size: 3, sizeAttenuation: false, depthTest: false, transparent: true }));
    this.detections.renderOrder = 6;
    this.group.add(this.detections);

    this.switchMarkers = (d.mode_switches || []).map((s) => {
      const i = lastAtOrBefore(d.steps, s.t_s, (st) => st.t_s);
      const p = v.toView(d.steps[i]?.position ?? [0, 0, 0]);
      const ring = new THREE.Mesh(new THREE.RingGeometry(3, 4.5, 24),
        new THREE.MeshBasicMaterial({ color: modeColor(s.to), side: THREE.DoubleSide, depthTest: false, transparent: true }));
      ring.position.copy(p);
      ring.renderOrder = 6;
      ring.visible = false;
      this.group.add(ring);
      return { s, ring };
    });
  }

  // Shows the state at time t (s from the run's start); returns the switches shown.
  show(t) {
    const d = this.data;
    const i = lastAtOrBefore(d.steps, t, (s) => s.t_s);
    const st = d.steps[i];
    if (!st) return [];
    this.trail.geometry.setDrawRange(0, i + 1);
    this.vehicle.position.copy(this.view.toView(st.position));
    this.vehicle.rotation.set(0, 0, Math.PI / 2 - (st.heading_deg * Math.PI) / 180);
    for (const { o, m } of this.obstacles) {
      if (o.track?.length) m.position.copy(this.view.toView(trackAt(o.track, t)));
    }
    const dets = (st.detections || []).map((p) => this.view.toView(p));
    this.detections.geometry.dispose();
    this.detections.geometry = new THREE.BufferGeometry().setFromPoints(dets);
    const shown = [];
    for (const { s, ring } of this.switchMarkers) {
      ring.visible = s.t_s <= t;
      if (ring.visible) shown.push(s);
    }
    this.view.requestRender();
    return { step: i, state: st, shown };
  }

  dispose() {
    this.view.enu.remove(this.group);
    this.group.traverse((o) => { o.geometry?.dispose(); o.material?.dispose(); });
  }
}
