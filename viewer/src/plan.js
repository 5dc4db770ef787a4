// Planning: the `plan` request of the protocol (a scenario without its world, docs/protocol.md)
// built from the panel, and its path drawn in the view coloured by battery, each leg marked
// sunlit or shaded.
import * as THREE from 'three';

// The registry's planners (docs/planning.md, `helio plan --help`); a server that lists its own
// planners in `hello` replaces this list.
export const PLANNERS = ['energy_optimal', 'time_optimal', 'time_heuristic', 'astar',
  'smoothed_astar', 'dijkstra', 'rrt', 'rrtstar'];

// The vehicle of assets/scenarios/berlin_mission.json: a 1 km flight fits its battery.
export const VEHICLE = {
  speed_mps: 12, power_cruise_w: 30, power_climb_w: 34, power_descent_w: 26,
  panel_efficiency: 0.2, panel_area_m2: 0.3, solar_density_w_m2: 380,
  battery_capacity_j: 3000, battery_min_j: 300, solar_source: 'constant',
};

// A city plans in the frame of one tile, over the box of start and goal grown by this much
// horizontally (docs/protocol.md, plan): room to go round the buildings between them.
export const CITY_MARGIN_M = 150;

// Points and band are server coordinates: a bundle's local metres, or on a city (`city` true)
// CRS easting, northing and height, sent as {"crs": [e, n, h]} (a city refuses local [x, y, z]).
export function planParams({ planner, departure, zMin, zMax, resolution, start, goal, city = false }) {
  const p = {
    name: 'viewer plan',
    vehicle: { ...VEHICLE, z_min_m: zMin, z_max_m: zMax },
    planning: { planner, resolution_m: resolution },
    mission: { start, goal, departure },
  };
  if (city) {
    p.mission.start = { crs: start };
    p.mission.goal = { crs: goal };
    p.margin_m = CITY_MARGIN_M;
  }
  return p;
}

// Red at the battery floor, orange half way, green at capacity.
export function batteryColor(b, min, cap) {
  const t = Math.min(1, Math.max(0, (b - min) / Math.max(1e-9, cap - min)));
  const a = [0xd7, 0x30, 0x1f], m = [0xfd, 0xae, 0x61], z = [0x1a, 0x98, 0x50];
  const [p, q, f] = t < 0.5 ? [a, m, t * 2] : [m, z, t * 2 - 1];
  return new THREE.Color(...p.map((c, i) => (c + f * (q[i] - c)) / 255));
}

// Overlays are in three.js's transparent pass, drawn after the ground layer in renderOrder and
// over everything (no depth test).
const dot = (color, size) => new THREE.PointsMaterial({ color, size, sizeAttenuation: false, depthTest: false, transparent: true });

// A flat ribbon of half-width w along the path (horizontal offsets), per-vertex colours.
function ribbon(pts, colors, w) {
  const pos = [], col = [];
  for (let i = 0; i + 1 < pts.length; i++) {
    const a = pts[i], b = pts[i + 1];
    const d = new THREE.Vector2(b.x - a.x, b.y - a.y);
    const n = d.lengthSq() > 1e-12 ? new THREE.Vector2(-d.y, d.x).normalize().multiplyScalar(w) : new THREE.Vector2(w, 0);
    const q = [[a, -1, i], [a, 1, i], [b, 1, i + 1], [a, -1, i], [b, 1, i + 1], [b, -1, i + 1]];
    for (const [p, sgn, k] of q) {
      pos.push(p.x + sgn * n.x, p.y + sgn * n.y, p.z);
      col.push(...colors.slice(3 * k, 3 * k + 3));
    }
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
  g.setAttribute('color', new THREE.Float32BufferAttribute(col, 3));
  return g;
}

export class PlanLayer {
  constructor(view) {
    this.view = view;
    this.group = new THREE.Group();
    this.group.renderOrder = 3;
    view.enu.add(this.group);
    this.endpoints = new THREE.Group();
    view.enu.add(this.endpoints);
  }

  clear(group) {
    for (const o of [...group.children]) {
      group.remove(o);
      o.geometry.dispose();
      o.material.dispose();
    }
  }

  showEndpoints(start, goal) {
    this.clear(this.endpoints);
    const add = (p, color) => {
      if (!p) return;
      const g = new THREE.BufferGeometry().setFromPoints([this.view.toView(p)]);
      const pts = new THREE.Points(g, dot(color, 14));
      pts.renderOrder = 5;
      this.endpoints.add(pts);
    };
    add(start, 0x00c853);
    add(goal, 0xd50000);
    this.view.requestRender();
  }

  // Draws a plan result's path: a 5 m wide band with per-vertex battery colours, and a dot at
  // the middle of every leg, yellow when it starts sunlit, violet when shaded. Positions are
  // server coordinates (a city's: CRS metres), drawn minus the view's offset like the tiles.
  showPath(result, vehicle) {
    this.clear(this.group);
    const path = result.path || [];
    if (path.length < 2) { this.view.requestRender(); return; }
    const pts = path.map((v) => this.view.toView(v.position));
    const colors = [];
    for (const v of path) colors.push(...batteryColor(v.battery_j, vehicle.battery_min_j, vehicle.battery_capacity_j).toArray());
    const band = new THREE.Mesh(ribbon(pts, colors, 2.5),
      new THREE.MeshBasicMaterial({ vertexColors: true, side: THREE.DoubleSide, depthTest: false, transparent: true }));
    band.renderOrder = 3;
    this.group.add(band);
    const lit = [], dark = [];
    for (let i = 0; i + 1 < path.length; i++) {
      (path[i].sunlit ? lit : dark).push(pts[i].clone().lerp(pts[i + 1], 0.5));
    }
    for (const [list, color] of [[lit, 0xffd21f], [dark, 0x3b2d7a]]) {
      if (!list.length) continue;
      const p = new THREE.Points(new THREE.BufferGeometry().setFromPoints(list), dot(color, 4));
      p.renderOrder = 4;
      this.group.add(p);
    }
    this.view.requestRender();
  }
}

export function summaryText(result) {
  const s = result.summary || {};
  const f = (v, d = 1) => (typeof v === 'number' ? v.toFixed(d) : '-');
  return [
    `status        ${result.status}${result.reason ? ` (${result.reason})` : ''}`,
    `planner       ${result.planner}`,
    `departure     ${result.departure ?? '-'}`,
    `vertices      ${(result.path || []).length}`,
    `length        ${f(s.path_length_m)} m`,
    `flight time   ${f(s.flight_time_s)} s`,
    `energy used   ${f(s.energy_used_j)} J`,
    `solar gained  ${f(s.solar_gained_j)} J`,
    `net energy    ${f(s.net_energy_j)} J`,
    `battery final ${f(s.battery_final_j)} J (min ${f(s.battery_min_j)} J)`,
    `in shadow     ${f(s.time_in_shadow_s)} s`,
    `feasible      ${s.feasible === undefined ? '-' : s.feasible ? 'yes' : 'no'}`,
    `planning      ${f(s.planning_time_ms, 0)} ms`,
    // A city's result: the CRS of its positions and the tile whose frame the search ran in.
    ...(result.frame ? [`frame         ${result.frame.crs}, tile ${result.frame.tile}`] : []),
  ].join('\n');
}
