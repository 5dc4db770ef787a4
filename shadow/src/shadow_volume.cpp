// Exact sun-shadow volumes: sweep of a building's back-facing surface along -s, unioned,
// clipped at the ground and minus the building, all in exact arithmetic (CGAL Epeck).
//
// Why the back faces suffice: for a closed solid B, a point p outside B whose sun ray meets B
// first enters B through a face whose outward normal n has n.s < 0. So
//   B (+) [0,L](-s)  =  B  ∪  U_{n.s<0} (T (+) [0,L](-s)),
// and the shadow volume is that union minus B. Connected patches of back faces are swept as one
// polyhedron when that polyhedron is embedded (checked exactly); otherwise per triangle.
// A surface that intersects itself bounds no B: there every non-parallel face is swept and
// nothing is subtracted, which gives the exact point test's shaded set (includes_building).

#include "helio/shadow/shadow_volume.hpp"

#include "helio/mapping/errors.hpp"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Cartesian_converter.h>
#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Nef_polyhedron_3.h>
#include <CGAL/Polygon_mesh_processing/bbox.h>
#include <CGAL/Polygon_mesh_processing/corefinement.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/triangulate_faces.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Projection_traits_3.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/boost/graph/Euler_operations.h>
#include <CGAL/boost/graph/helpers.h>
#include <CGAL/exceptions.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <deque>
#include <limits>
#include <map>
#include <sstream>
#include <utility>

namespace helio::shadow {
namespace {

using EK = CGAL::Exact_predicates_exact_constructions_kernel;
using IK = CGAL::Exact_predicates_inexact_constructions_kernel;
using EMesh = CGAL::Surface_mesh<EK::Point_3>;
using IMesh = CGAL::Surface_mesh<IK::Point_3>;
using EFace = EMesh::Face_index;
using EVertex = EMesh::Vertex_index;
namespace PMP = CGAL::Polygon_mesh_processing;

/// Thrown inside this file for a building that cannot be handled; becomes kFailed.
struct BuildingFailure {
  std::string why;
};

/// Thrown inside this file when options.should_stop asks to abandon the building; becomes
/// kCancelled.
struct Cancelled {};

/// Polls the caller's stop request; called between the exact Boolean steps, each of which can
/// take seconds on a large building, so a cancelled building returns within one step.
void poll(const std::function<bool()>& should_stop) {
  if (should_stop && should_stop()) throw Cancelled{};
}

/// Corefinement visitor that polls the stop request inside one Boolean operation (every 64th
/// progress step), so a union that runs for minutes on nearly coplanar faces is abandoned
/// part-way. Throwing out of corefinement is safe here: its operands are always copies, which
/// are dropped. CGAL copies the visitor, hence the shared counter.
struct PollingVisitor : PMP::Corefinement::Default_visitor<EMesh> {
  explicit PollingVisitor(const std::function<bool()>& stop)
      : should_stop(&stop), steps(std::make_shared<unsigned>(0)) {}
  void check() const {
    if (*should_stop && ((*steps)++ & 63u) == 63u && (*should_stop)()) throw Cancelled{};
  }
  void progress_filtering_intersections(double) const { check(); }
  void edge_face_intersections_step() const { check(); }
  void intersection_of_coplanar_faces_step() const { check(); }
  void triangulating_faces_step() const { check(); }
  void build_output_step() const { check(); }

  const std::function<bool()>* should_stop;
  std::shared_ptr<unsigned> steps;
};

/// Named parameters that attach a PollingVisitor to the first operand of a corefinement.
auto polled(const std::function<bool()>& should_stop) {
  return CGAL::parameters::visitor(PollingVisitor(should_stop));
}

/// A closed triangle mesh whose halfedge structure is consistent (no non-manifold vertex that
/// add_face let through), embedded and bounding a volume. CGAL's orientation and corefinement
/// functions take all of this as a precondition and do not check it in release builds: feeding
/// them a mesh that fails it is undefined behaviour (it crashed on four Berlin buildings).
bool is_embedded_solid(const EMesh& mesh) {
  return CGAL::is_valid_polygon_mesh(mesh) && CGAL::is_triangle_mesh(mesh) &&
         CGAL::is_closed(mesh) && !PMP::does_self_intersect(mesh) && PMP::does_bound_a_volume(mesh);
}

EMesh union_all(std::vector<EMesh> parts, const char* what,
                const std::function<bool()>& should_stop, std::vector<EMesh>* leftovers = nullptr);

/// A building's surface as an exact triangle mesh. `solid`: closed, embedded, outward-oriented
/// (the union of its parts when it had several). Otherwise a closed, consistently oriented
/// surface that intersects itself: the sweep then covers every triangle (see compute_one).
struct BuildingSurface {
  EMesh mesh;
  bool solid = true;
};

/// The building's triangles as an exact, closed surface mesh. Open meshes get their holes
/// filled (CDT in the hole's plane: for LoD2 that is the missing footprint).
BuildingSurface building_surface(const mapping::CityMesh& mesh, std::uint32_t building,
                                 bool& repaired, const std::function<bool()>& should_stop) {
  std::vector<EK::Point_3> points;
  std::vector<std::vector<std::size_t>> polygons;
  std::map<std::uint32_t, std::size_t> index;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (mesh.triangle_building[t] != building) continue;
    std::vector<std::size_t> poly;
    for (std::uint32_t v : mesh.triangles[t]) {
      auto [it, inserted] = index.try_emplace(v, points.size());
      if (inserted) {
        const Eigen::Vector3d& p = mesh.vertices.at(v);
        points.emplace_back(p.x(), p.y(), p.z());
      }
      poly.push_back(it->second);
    }
    polygons.push_back(std::move(poly));
  }
  // Merges equal points, drops degenerate and duplicate triangles (exact on the doubles).
  PMP::repair_polygon_soup(points, polygons);
  // Drops triangles whose three (distinct) points are collinear: zero area.
  std::erase_if(polygons, [&](const std::vector<std::size_t>& p) {
    return p.size() != 3 || CGAL::collinear(points[p[0]], points[p[1]], points[p[2]]);
  });
  if (polygons.size() < 4) throw BuildingFailure{"fewer than 4 valid triangles"};
  PMP::orient_polygon_soup(points, polygons);
  if (!PMP::is_polygon_soup_a_polygon_mesh(polygons))
    throw BuildingFailure{"triangles do not form a manifold surface"};
  BuildingSurface out;
  EMesh& solid = out.mesh;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, solid);
  if (!CGAL::is_valid_polygon_mesh(solid)) throw BuildingFailure{"inconsistent surface mesh"};

  repaired = false;
  if (!CGAL::is_closed(solid)) {
    std::vector<EMesh::Halfedge_index> borders;
    PMP::extract_boundary_cycles(solid, std::back_inserter(borders));
    for (auto h : borders) {
      std::vector<EFace> added;
      PMP::triangulate_hole(solid, h, std::back_inserter(added),
                            CGAL::parameters::use_2d_constrained_delaunay_triangulation(true));
    }
    repaired = true;
    if (!CGAL::is_valid_polygon_mesh(solid) || !CGAL::is_closed(solid))
      throw BuildingFailure{"open mesh whose holes could not be filled"};
  }
  if (PMP::does_self_intersect(solid)) {
    // LoD2 buildings are often several closed parts (wings, a tower) that overlap or
    // interpenetrate: each part is a valid solid and the building is their union. A surface that
    // intersects itself otherwise is kept as it is (CGAL 5.5's experimental autorefinement was
    // tried and crashed or dropped parts of buildings; docs/shadow_volumes.md).
    std::vector<EMesh> parts;
    PMP::split_connected_components(solid, parts);
    bool all_solid = parts.size() >= 2;
    for (EMesh& part : parts) {
      if (!all_solid) break;
      all_solid = CGAL::is_closed(part) && is_embedded_solid(part);
      if (all_solid) PMP::orient_to_bound_a_volume(part);
    }
    if (!all_solid) {
      out.solid = false;
      return out;
    }
    try {
      solid = union_all(std::move(parts),
                        "union of the building's overlapping parts is not manifold", should_stop);
    } catch (const BuildingFailure&) {
      out.solid = false;  // union_all threw before `solid` was assigned: it is the input surface
      return out;
    }
    repaired = true;
  }
  if (!PMP::does_bound_a_volume(solid)) throw BuildingFailure{"building mesh bounds no volume"};
  PMP::orient_to_bound_a_volume(solid);
  return out;
}

/// Sweep of a set of faces of `solid` (all back-facing, or all front-facing with `front`) along
/// -L*s: the faces reversed, their translates, and a ribbon of quads along the set's boundary.
/// Returns false when that is not a manifold closed embedded polyhedron (the caller then sweeps
/// per triangle).
bool sweep_faces(const EMesh& solid, const std::vector<EFace>& faces, const EK::Vector_3& shift,
                 bool front, EMesh& out) {
  out = EMesh();  // Surface_mesh::clear() would also drop the point property
  std::map<EVertex, std::pair<EVertex, EVertex>> copies;  // original -> (top, translated)
  auto vertex_pair = [&](EVertex v) {
    auto it = copies.find(v);
    if (it != copies.end()) return it->second;
    const EK::Point_3& p = solid.point(v);
    auto pair = std::make_pair(out.add_vertex(p), out.add_vertex(p + shift));
    copies.emplace(v, pair);
    return pair;
  };
  std::vector<bool> in_set(solid.number_of_faces() + solid.number_of_removed_faces(), false);
  for (EFace f : faces) in_set[f.idx()] = true;
  // A front face's sweep lies behind it: every face of the sweep turns the other way round.
  auto add = [&](EVertex a, EVertex b, EVertex c) {
    return (front ? out.add_face(a, c, b) : out.add_face(a, b, c)) != EMesh::null_face();
  };
  for (EFace f : faces) {
    std::array<EVertex, 3> v{};
    std::size_t i = 0;
    for (EVertex w : CGAL::vertices_around_face(solid.halfedge(f), solid)) {
      if (i == 3) throw BuildingFailure{"non-triangular face"};
      v[i++] = w;
    }
    auto a = vertex_pair(v[0]), b = vertex_pair(v[1]), c = vertex_pair(v[2]);
    // The sweep lies on the normal side of a back face: its own face there is reversed, the
    // translated copy keeps the orientation.
    if (!add(a.first, c.first, b.first) || !add(a.second, b.second, c.second)) return false;
  }
  for (EFace f : faces) {
    for (auto h : CGAL::halfedges_around_face(solid.halfedge(f), solid)) {
      EFace g = solid.face(solid.opposite(h));
      if (g != EMesh::null_face() && in_set[g.idx()]) continue;
      auto u = vertex_pair(solid.source(h)), v = vertex_pair(solid.target(h));
      if (!add(u.first, v.first, v.second) || !add(u.first, v.second, u.second)) return false;
    }
  }
  return is_embedded_solid(out);
}

/// Evaluates every vertex exactly, which drops the lazy-evaluation DAG behind it. Without this,
/// each union builds its intersection points on the previous union's constructions and the
/// cost of later predicates grows with the depth of that chain (profiled: 60% of the time in
/// GMP's gcd on a 156-triangle Berlin building).
void flatten_exact(EMesh& mesh) {
  for (EVertex v : mesh.vertices()) CGAL::exact(mesh.point(v));
}

/// Union of closed meshes, added one by one to a running result in the given (breadth-first,
/// so mostly edge-adjacent) order. A piece whose union with the result would be non-manifold
/// (it touches it only along an edge or at a vertex) is retried after the others. When no
/// remaining piece can be added: throws BuildingFailure{what}, or with `leftovers` moves them
/// there and returns the union so far.
EMesh union_all(std::vector<EMesh> parts, const char* what,
                const std::function<bool()>& should_stop, std::vector<EMesh>* leftovers) {
  if (parts.empty()) return EMesh{};
  std::deque<EMesh> queue(std::make_move_iterator(parts.begin() + 1),
                          std::make_move_iterator(parts.end()));
  EMesh result = std::move(parts.front());
  std::size_t failures_in_a_row = 0;
  while (!queue.empty()) {
    EMesh piece = std::move(queue.front());
    queue.pop_front();
    poll(should_stop);
    EMesh a = result, out;
    // Corefinement returns true for outputs with non-manifold vertices too; such a mesh would
    // violate the next operation's preconditions, so it counts as a failure here.
    // (The union of two embedded solids is embedded; only the halfedge structure needs a check.)
    if (PMP::corefine_and_compute_union(a, piece, out, polled(should_stop)) &&
        CGAL::is_valid_polygon_mesh(out)) {
      flatten_exact(out);
      result = std::move(out);
      failures_in_a_row = 0;
    } else {
      queue.push_back(std::move(piece));
      if (++failures_in_a_row >= queue.size()) {
        if (!leftovers) throw BuildingFailure{what};
        leftovers->assign(std::make_move_iterator(queue.begin()),
                          std::make_move_iterator(queue.end()));
        return result;
      }
    }
  }
  return result;
}

using Nef = CGAL::Nef_polyhedron_3<EK>;

/// Union of closed meshes as Nef polyhedra (which represent any polyhedral set, so pieces that
/// touch only along an edge are fine), in a balanced tree of pairwise unions. For the per-triangle
/// prisms of a self-intersecting surface this is far faster than corefining them one by one into
/// a growing mesh: 0.7 s instead of over 60 s on BLDG_0003000b00668b1e (docs/shadow_volumes.md).
Nef nef_union(const EMesh& first, const std::vector<EMesh>& rest,
              const std::function<bool()>& should_stop) {
  std::vector<Nef> level;
  level.reserve(rest.size() + 1);
  level.emplace_back(first);
  for (const EMesh& piece : rest) {
    poll(should_stop);
    level.emplace_back(piece);
  }
  while (level.size() > 1) {
    std::vector<Nef> next;
    next.reserve(level.size() / 2 + 1);
    for (std::size_t i = 0; i + 1 < level.size(); i += 2) {
      poll(should_stop);
      next.push_back(level[i] + level[i + 1]);
    }
    if (level.size() % 2 == 1) next.push_back(std::move(level.back()));
    level = std::move(next);
  }
  return std::move(level.front());
}

/// Constrained Delaunay triangulation in the plane of one Nef facet (exact, projected along
/// the facet's normal); the face info is the nesting depth in the facet's cycles.
using FacetTraits = CGAL::Projection_traits_3<EK>;
using FacetFace = CGAL::Constrained_triangulation_face_base_2<
    FacetTraits, CGAL::Triangulation_face_base_with_info_2<int, FacetTraits>>;
using FacetTds =
    CGAL::Triangulation_data_structure_2<CGAL::Triangulation_vertex_base_2<FacetTraits>, FacetFace>;
using FacetCdt = CGAL::Constrained_Delaunay_triangulation_2<FacetTraits, FacetTds>;

/// Sets each face's info to its depth: 0 outside every cycle, +1 across each constraint.
void mark_depths(FacetCdt& cdt) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = -1;
  std::deque<std::pair<FacetCdt::Face_handle, int>> queue{{cdt.infinite_face(), 0}};
  while (!queue.empty()) {
    auto [f, depth] = queue.front();
    queue.pop_front();
    if (f->info() != -1) continue;
    f->info() = depth;
    for (int i = 0; i < 3; ++i) {
      FacetCdt::Face_handle g = f->neighbor(i);
      if (g->info() == -1) queue.push_back({g, depth + (cdt.is_constrained({f, i}) ? 1 : 0)});
    }
  }
}

/// The boundary of a regularized Nef polyhedron as a triangle soup, written here because CGAL
/// 5.5's convert_nef_polyhedron_to_polygon_soup reads past an empty queue on some facets (it
/// segfaulted on BLDG_0003000b0037ad43). One side of every facet between the set and its
/// complement, its cycles (outer boundary and holes) triangulated by a CDT in its plane, the
/// triangles at odd depth kept, counter-clockwise about that side's normal; the whole soup is
/// reversed when its signed volume is negative, so the triangles face outward.
void nef_boundary_soup(const Nef& nef, std::vector<EK::Point_3>& points,
                       std::vector<std::vector<std::size_t>>& triangles) {
  std::map<EK::Point_3, std::size_t> index;
  auto id = [&](const EK::Point_3& p) {
    auto [it, inserted] = index.try_emplace(p, points.size());
    if (inserted) points.push_back(p);
    return it->second;
  };
  for (auto f = nef.halffacets_begin(); f != nef.halffacets_end(); ++f) {
    if (f->incident_volume()->mark() || !f->twin()->incident_volume()->mark()) continue;
    FacetCdt cdt(FacetTraits(f->plane().orthogonal_vector()));
    for (auto c = f->facet_cycles_begin(); c != f->facet_cycles_end(); ++c) {
      if (!c.is_shalfedge()) continue;  // a loop without vertices bounds nothing polyhedral
      Nef::SHalfedge_around_facet_const_circulator start(c), end(start);
      std::vector<EK::Point_3> cycle;
      CGAL_For_all(start, end) cycle.push_back(start->source()->center_vertex()->point());
      for (std::size_t i = 0; i < cycle.size(); ++i)
        if (cycle[i] != cycle[(i + 1) % cycle.size()])
          cdt.insert_constraint(cycle[i], cycle[(i + 1) % cycle.size()]);
    }
    mark_depths(cdt);
    for (auto t = cdt.finite_faces_begin(); t != cdt.finite_faces_end(); ++t) {
      if (t->info() % 2 == 0) continue;
      triangles.push_back(
          {id(t->vertex(0)->point()), id(t->vertex(1)->point()), id(t->vertex(2)->point())});
    }
  }
  // Summed in the exact number type (a lazy sum would recurse as deep as the soup is long).
  EK::Exact_kernel::FT six_volume = 0;
  for (const auto& t : triangles) {
    auto p = [&](int i) { return CGAL::exact(points[t[i]]) - CGAL::ORIGIN; };
    six_volume += CGAL::determinant(p(0), p(1), p(2));
  }
  if (six_volume < 0)
    for (auto& t : triangles) std::swap(t[1], t[2]);
}

/// Splits `faces` into edge-connected subsets, each in breadth-first order.
std::vector<std::vector<EFace>> connected_subsets(const EMesh& mesh,
                                                  const std::vector<EFace>& faces) {
  std::map<EFace, bool> pending;
  for (EFace f : faces) pending[f] = true;
  std::vector<std::vector<EFace>> out;
  for (EFace f0 : faces) {
    if (!pending[f0]) continue;
    std::vector<EFace> subset;
    std::deque<EFace> queue{f0};
    pending[f0] = false;
    while (!queue.empty()) {
      EFace f = queue.front();
      queue.pop_front();
      subset.push_back(f);
      for (auto h : CGAL::halfedges_around_face(mesh.halfedge(f), mesh)) {
        EFace g = mesh.face(mesh.opposite(h));
        auto it = pending.find(g);
        if (it == pending.end() || !it->second) continue;
        it->second = false;
        queue.push_back(g);
      }
    }
    out.push_back(std::move(subset));
  }
  return out;
}

void check_direction(const Eigen::Vector3d& sun) {
  if (!sun.allFinite() || sun.norm() == 0)
    throw RangeError("shadow volume: sun direction must be finite and non-zero");
}

}  // namespace

const char* to_string(ShadowVolumeStatus status) {
  switch (status) {
    case ShadowVolumeStatus::kOk:
      return "ok";
    case ShadowVolumeStatus::kEmpty:
      return "empty";
    case ShadowVolumeStatus::kSunBelowHorizon:
      return "sun below horizon";
    case ShadowVolumeStatus::kFailed:
      return "failed";
    case ShadowVolumeStatus::kCancelled:
      return "cancelled";
  }
  return "?";
}

namespace {

double lowest_z(const mapping::CityMesh& mesh) {
  double z = std::numeric_limits<double>::infinity();
  for (const auto& t : mesh.triangles)
    for (auto v : t) z = std::min(z, mesh.vertices.at(v).z());
  return z;
}

/// CPU time of the calling thread, seconds. A building is built on one thread, so this is what
/// it has cost, whatever else the machine runs (wall time grew fivefold at load 10 on 2 cores).
double thread_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

/// The stop request of one building: the caller's, and the per-building CPU-time limit, which
/// sets `out_of_time` when it is what stops (then the building is kFailed, not kCancelled).
/// Must be created on the thread that builds the volume (the limit counts that thread's time).
std::function<bool()> stop_request(const ShadowVolumeOptions& options, bool& out_of_time) {
  if (!std::isfinite(options.building_time_limit_s)) return options.should_stop;
  const double give_up_at = thread_cpu_seconds() + options.building_time_limit_s;
  return [&options, &out_of_time, give_up_at] {
    if (options.should_stop && options.should_stop()) return true;
    out_of_time = thread_cpu_seconds() > give_up_at;
    return out_of_time;
  };
}

double highest_z(const EMesh& mesh) {
  double z = -std::numeric_limits<double>::infinity();
  for (EVertex v : mesh.vertices()) z = std::max(z, CGAL::to_double(mesh.point(v).z()));
  return z;
}

/// Which faces are swept (exact sign of n.s), of those whose sweep reaches above the ground:
/// of a solid the back faces; of a self-intersecting surface also the front faces (every face
/// not parallel to s), since there a segment may meet the surface first from either side.
enum Facing : unsigned char { kSkip, kBack, kFront };

std::vector<Facing> classify_faces(const EMesh& solid, bool is_solid, const EK::Vector_3& sun,
                                   double ground) {
  std::vector<Facing> facing(solid.number_of_faces() + solid.number_of_removed_faces(), kSkip);
  for (EFace f : solid.faces()) {
    auto h = solid.halfedge(f);
    const auto& a = solid.point(solid.source(h));
    const auto& b = solid.point(solid.target(h));
    const auto& c = solid.point(solid.target(solid.next(h)));
    if (!(a.z() > ground || b.z() > ground || c.z() > ground)) continue;
    const CGAL::Orientation o = CGAL::orientation(a, b, c, a + sun);
    if (o == CGAL::NEGATIVE)
      facing[f.idx()] = kBack;
    else if (o == CGAL::POSITIVE && !is_solid)
      facing[f.idx()] = kFront;
  }
  return facing;
}

/// Appends the sweep of one edge-connected patch of faces of one class to `sweeps`: as one
/// polyhedron when that is embedded; otherwise the patch folds over along s (typically a
/// raised floor plus walls whose shadow falls under the building, or overlapping walls of a
/// self-intersecting surface), and its downward and its other faces are swept separately,
/// then per triangle where even those fold.
void sweep_patch(const EMesh& solid, const std::vector<EFace>& patch, const EK::Vector_3& shift,
                 bool front, std::vector<EMesh>& sweeps) {
  EMesh swept;
  if (sweep_faces(solid, patch, shift, front, swept)) {
    sweeps.push_back(std::move(swept));
    return;
  }
  for (bool downward : {true, false}) {
    std::vector<EFace> part;
    for (EFace f : patch) {
      auto h = solid.halfedge(f);
      const auto n = CGAL::normal(solid.point(solid.source(h)), solid.point(solid.target(h)),
                                  solid.point(solid.target(solid.next(h))));
      if ((n.z() < 0) == downward) part.push_back(f);
    }
    for (const auto& component : connected_subsets(solid, part)) {
      if (sweep_faces(solid, component, shift, front, swept)) {
        sweeps.push_back(std::move(swept));
        continue;
      }
      for (EFace f : component) {
        if (!sweep_faces(solid, {f}, shift, front, swept))
          throw BuildingFailure{"degenerate swept prism"};
        sweeps.push_back(std::move(swept));
      }
    }
  }
}

/// The sweeps along `shift` of every patch (edge-connected faces of one class) of `solid`.
std::vector<EMesh> sweep_all(const EMesh& solid, const std::vector<Facing>& facing,
                             const EK::Vector_3& shift, const std::function<bool()>& should_stop) {
  std::vector<EMesh> sweeps;
  for (Facing cls : {kBack, kFront}) {
    std::vector<EFace> faces;
    for (EFace f : solid.faces())
      if (facing[f.idx()] == cls) faces.push_back(f);
    for (const auto& patch : connected_subsets(solid, faces)) {
      poll(should_stop);  // each patch costs an exact self-intersection test
      sweep_patch(solid, patch, shift, cls == kFront, sweeps);
    }
  }
  return sweeps;
}

/// The box {z >= ground} reaching 1 m beyond `bb` sideways and above max(bb, zmax): the
/// intersection with it cuts at the ground plane only.
EMesh ground_box(const CGAL::Bbox_3& bb, double zmax, double ground) {
  constexpr double kBeyondM = 1.0;
  const double x0 = bb.xmin() - kBeyondM, y0 = bb.ymin() - kBeyondM;
  const double x1 = bb.xmax() + kBeyondM, y1 = bb.ymax() + kBeyondM;
  const double z1 = std::max(bb.zmax(), zmax) + kBeyondM;
  // Corners: bit 0 -> x, bit 1 -> y, bit 2 -> z; faces as quads, then one soup.
  std::vector<EK::Point_3> corners;
  for (int i = 0; i < 8; ++i)
    corners.emplace_back(i & 1 ? x1 : x0, i & 2 ? y1 : y0, i & 4 ? z1 : ground);
  std::vector<std::vector<std::size_t>> quads{{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                              {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  EMesh box;
  PMP::polygon_soup_to_polygon_mesh(corners, quads, box);
  PMP::triangulate_faces(box);
  PMP::orient_to_bound_a_volume(box);
  return box;
}

/// (shadow \ building) ∩ box by corefinement (no subtraction when `building` is null). False
/// when an operation fails or gives a mesh that is not valid: the exact result touches itself.
/// Intermediate results can touch themselves along an edge in degenerate (axis-aligned)
/// configurations where the final one does not, so both orders of the two operations are tried.
bool clip_by_corefinement(const EMesh& shadow, const EMesh* building, const EMesh& box, EMesh& out,
                          const std::function<bool()>& should_stop) {
  auto step = [&](bool subtract, EMesh a, EMesh& result) {
    poll(should_stop);
    EMesh b = subtract ? *building : box;
    return (subtract ? PMP::corefine_and_compute_difference(a, b, result, polled(should_stop))
                     : PMP::corefine_and_compute_intersection(a, b, result, polled(should_stop))) &&
           CGAL::is_valid_polygon_mesh(result);
  };
  if (!building) return step(false, shadow, out);
  for (bool subtract_first : {true, false}) {
    EMesh tmp;
    out = EMesh();  // a failed attempt may leave a partial output behind
    if (step(subtract_first, shadow, tmp) && step(!subtract_first, tmp, out)) return true;
  }
  return false;
}

/// The same set with Nef polyhedra, which represent any polyhedral set: the union of `shadow`
/// and `leftovers`, minus `building` (when not null), intersected with `box`. The boundary
/// comes back as a soup whose non-manifold vertices and edges orient_polygon_soup duplicates,
/// so the mesh is closed and valid as a halfedge structure, touching itself where the volume
/// does (also where a vertex lies on another face, which the soup's shared vertices do not
/// show): the rounded mesh's self-intersection test tells.
EMesh clip_by_nef(const EMesh& shadow, const std::vector<EMesh>& leftovers, const EMesh* building,
                  const EMesh& box, const std::function<bool()>& should_stop) {
  poll(should_stop);
  Nef nef = nef_union(shadow, leftovers, should_stop);
  poll(should_stop);
  if (building) nef -= Nef(*building);
  nef = (nef * Nef(box)).regularization();
  std::vector<EK::Point_3> points;
  std::vector<std::vector<std::size_t>> polygons;
  try {
    nef_boundary_soup(nef, points, polygons);
  } catch (const std::exception& e) {  // the CDT's exception for crossing constraints
    throw BuildingFailure{std::string("a Nef facet could not be triangulated: ") + e.what()};
  }
  PMP::orient_polygon_soup(points, polygons);
  EMesh out;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, out);
  if (!CGAL::is_valid_polygon_mesh(out) || !CGAL::is_closed(out))
    throw BuildingFailure{"clipped difference with the building is not a closed surface"};
  return out;
}

/// Enclosed volume of a closed exact mesh, summed in the exact number type: PMP::volume on
/// Epeck builds one lazy expression over all faces, whose evaluation recurses as deep as the
/// mesh is large.
double exact_volume(const EMesh& mesh) {
  using ET = EK::Exact_kernel;
  ET::FT sum = 0;
  for (EFace f : mesh.faces()) {
    auto h = mesh.halfedge(f);
    const ET::Point_3 a = CGAL::exact(mesh.point(mesh.source(h)));
    const ET::Point_3 b = CGAL::exact(mesh.point(mesh.target(h)));
    const ET::Point_3 c = CGAL::exact(mesh.point(mesh.target(mesh.next(h))));
    sum += CGAL::determinant(a - CGAL::ORIGIN, b - CGAL::ORIGIN, c - CGAL::ORIGIN);
  }
  return CGAL::to_double(sum / 6);
}

/// What rounding an exact mesh to doubles broke, judged by exact predicates on the doubles:
/// faces whose rounded triangle is degenerate (three collinear points; two vertices rounding
/// onto one point make every triangle on their edge one), and faces whose rounded triangle
/// meets one it shares no vertex or edge with. Degenerate faces count first: CGAL's
/// intersection test needs non-degenerate triangles, so it runs only when there are none.
struct RoundingDefects {
  std::vector<EFace> degenerate, crossing;
  bool empty() const { return degenerate.empty() && crossing.empty(); }
  /// The measure a repair edit must decrease (lexicographic), so the repair cannot cycle.
  bool fewer_than(const RoundingDefects& other) const {
    return std::make_pair(degenerate.size(), crossing.size()) <
           std::make_pair(other.degenerate.size(), other.crossing.size());
  }
  std::vector<EFace> faces() const { return degenerate.empty() ? crossing : degenerate; }
};

/// Rounds `exact` to doubles into out's mesh (each coordinate to the nearest double), sets
/// out's checks (closed, self_intersecting, bounds_volume) from exact predicates on the
/// rounded mesh (Epick) and returns what the rounding broke.
RoundingDefects round_into(const EMesh& exact, ShadowVolume& out) {
  out.vertices.clear();
  out.triangles.clear();
  std::vector<std::uint32_t> ids(exact.number_of_vertices() + exact.number_of_removed_vertices());
  for (EVertex v : exact.vertices()) {
    const auto& p = exact.point(v);
    ids[v.idx()] = static_cast<std::uint32_t>(out.vertices.size());
    out.vertices.emplace_back(CGAL::to_double(p.x()), CGAL::to_double(p.y()),
                              CGAL::to_double(p.z()));
  }
  std::vector<EFace> order;  // rounded face i is exact face order[i]
  for (EFace f : exact.faces()) {
    mapping::TriangleIndices t{};
    std::size_t i = 0;
    for (EVertex v : CGAL::vertices_around_face(exact.halfedge(f), exact)) {
      // Boolean operations on triangle meshes give triangles; guard anyway rather than
      // write past the array.
      if (i == 3) throw BuildingFailure{"non-triangular face in the result"};
      t[i++] = ids[v.idx()];
    }
    if (i != 3) throw BuildingFailure{"degenerate face in the result"};
    out.triangles.push_back(t);
    order.push_back(f);
  }
  const IMesh rounded = to_surface_mesh<IMesh>(out);
  const bool same_faces = rounded.number_of_faces() == out.triangles.size();
  out.closed = same_faces && CGAL::is_closed(rounded);
  RoundingDefects defects;
  auto point = [&](std::uint32_t i) {
    const Eigen::Vector3d& p = out.vertices[i];
    return IK::Point_3(p.x(), p.y(), p.z());
  };
  for (std::size_t i = 0; i < out.triangles.size(); ++i) {
    const auto& t = out.triangles[i];
    if (CGAL::collinear(point(t[0]), point(t[1]), point(t[2])))
      defects.degenerate.push_back(order[i]);
  }
  if (defects.degenerate.empty()) {
    std::vector<std::pair<IMesh::Face_index, IMesh::Face_index>> pairs;
    PMP::self_intersections(rounded, std::back_inserter(pairs));
    out.self_intersecting = !pairs.empty();
    if (same_faces)
      for (const auto& [f, g] : pairs)
        defects.crossing.insert(defects.crossing.end(), {order[f.idx()], order[g.idx()]});
  } else {
    out.self_intersecting = true;
  }
  out.bounds_volume = out.closed && !out.self_intersecting && PMP::does_bound_a_volume(rounded);
  out.status = ShadowVolumeStatus::kOk;
  return defects;
}

/// Largest distance, metres, by which the repair of a rounded mesh may move the surface (a
/// vertex collapsed onto a neighbour, or an edge flipped in a flat pair of triangles): far
/// below the 1 m cells that use the volumes, far above the 1e-13 m that rounding moves a point.
constexpr double kRoundingRepairMaxM = 1e-6;
/// Round-and-repair passes before a rounded mesh that still fails its checks is given up.
constexpr int kRoundingRepairPasses = 8;

/// One local edit of an exact mesh that creates no point: collapse the edge of `h` onto one
/// of its ends (kKeepTarget: the source moves onto the target), or flip it.
struct LocalEdit {
  enum Kind { kKeepTarget, kKeepSource, kFlip } kind;
  EMesh::Halfedge_index h;
  double moved_m;  ///< How far the surface moves (collapse: the edge length; flip: the lowest
                   ///< height of the tetrahedron of the two triangles).
};

double distance(const EK::Point_3& a, const EK::Point_3& b) {
  return std::sqrt(CGAL::to_double(CGAL::squared_distance(a, b)));
}

/// The edits on the edges of face f, smallest move first, those that move at most
/// kRoundingRepairMaxM.
std::vector<LocalEdit> edits_of(const EMesh& m, EFace f) {
  std::vector<LocalEdit> out;
  for (auto h : CGAL::halfedges_around_face(m.halfedge(f), m)) {
    const auto& a = m.point(m.source(h));
    const auto& b = m.point(m.target(h));
    const double length = distance(a, b);
    out.push_back({LocalEdit::kKeepTarget, h, length});
    out.push_back({LocalEdit::kKeepSource, h, length});
    const auto o = m.opposite(h);
    if (m.is_border(o)) continue;
    const auto& c = m.point(m.target(m.next(h)));
    const auto& d = m.point(m.target(m.next(o)));
    // 6 V / |cross| of each face is that face's height; the thinnest one bounds the move.
    const double six_volume = std::abs(CGAL::to_double(CGAL::determinant(b - a, c - a, d - a)));
    double widest = 0;
    for (const auto& [p, q, r] :
         {std::tie(a, b, c), std::tie(a, b, d), std::tie(a, c, d), std::tie(b, c, d)})
      widest = std::max(
          widest, std::sqrt(CGAL::to_double(CGAL::cross_product(q - p, r - p).squared_length())));
    if (widest > 0) out.push_back({LocalEdit::kFlip, h, six_volume / widest});
  }
  std::erase_if(out, [](const LocalEdit& e) { return !(e.moved_m <= kRoundingRepairMaxM); });
  std::stable_sort(out.begin(), out.end(),
                   [](const LocalEdit& x, const LocalEdit& y) { return x.moved_m < y.moved_m; });
  return out;
}

/// Applies the edit when its combinatorial preconditions hold (link condition of a collapse;
/// a flip whose new edge does not exist yet and leaves both ends with at least 3 edges).
bool apply(EMesh& m, const LocalEdit& e) {
  const auto edge = m.edge(e.h);
  if (e.kind == LocalEdit::kFlip) {
    const EVertex c = m.target(m.next(e.h)), d = m.target(m.next(m.opposite(e.h)));
    if (CGAL::halfedge(c, d, m).second || m.degree(m.source(e.h)) <= 3 ||
        m.degree(m.target(e.h)) <= 3)
      return false;
    CGAL::Euler::flip_edge(e.h, m);
    return true;
  }
  if (!CGAL::Euler::does_satisfy_link_condition(edge, m)) return false;
  const EK::Point_3 kept =
      m.point(e.kind == LocalEdit::kKeepTarget ? m.target(e.h) : m.source(e.h));
  const EVertex v = CGAL::Euler::collapse_edge(edge, m);
  m.point(v) = kept;
  return true;
}

/// One repair pass over the faces that rounding broke: for each one still present, the
/// smallest edit after which the rounded mesh has fewer defects (RoundingDefects::fewer_than)
/// and the exact mesh is still an embedded solid (checked exactly on the whole mesh) is
/// applied. Requiring fewer defects keeps an edit that only moves a defect elsewhere out: a
/// flip of a flat pair next to two vertices that round onto one point (BLDG_0003000a004883d2)
/// replaced one degenerate triangle by another, pass after pass, while the collapse of the
/// edge between them, which welds the two, was never reached. `defects` is updated; returns
/// the number of edits applied; `moved_m` becomes the largest move.
int repair_pass(EMesh& exact, RoundingDefects& defects, double& moved_m,
                const std::function<bool()>& should_stop) {
  int applied = 0;
  ShadowVolume scratch;
  for (EFace f : defects.faces()) {
    if (exact.is_removed(f)) continue;
    for (const LocalEdit& edit : edits_of(exact, f)) {
      poll(should_stop);
      EMesh trial = exact;  // Surface_mesh copies keep their indices
      if (!apply(trial, edit)) continue;
      RoundingDefects after = round_into(trial, scratch);  // cheap: filtered predicates
      if (!after.fewer_than(defects)) continue;
      if (!is_embedded_solid(trial)) continue;  // exact self-intersection test: the costly one
      exact = std::move(trial);
      defects = std::move(after);
      moved_m = std::max(moved_m, edit.moved_m);
      ++applied;
      break;
    }
  }
  return applied;
}

/// Rounds the exact result into `out` so that the rounded mesh keeps what the exact one has:
/// round, find the faces the rounding broke with exact predicates on the doubles, repair them
/// locally in the exact mesh by edits that create no point (edge collapses and flips, each kept
/// only if the rounded mesh gets fewer defects and the exact mesh stays an embedded solid), and
/// round again: iterated rounding with a local repair step, as in iterated snap rounding
/// (Halperin and Packer 2002, for segments in 2D; Valque 2024, "3D snap rounding", thesis,
/// Universite de Lorraine, behind CGAL 6.1's autorefine_triangle_soup snapping, which Debian
/// 12's CGAL 5.5 lacks). A result that still fails after kRoundingRepairPasses, or whose broken
/// faces no edit can repair, is reported by its checks (valid() false). out.volume_m3 is that
/// of the repaired exact mesh. Only an exact mesh that is an embedded solid is repaired
/// (`repair`): one that touches itself fails the checks where it touches, which no edit should
/// remove.
void round_with_repair(EMesh exact, ShadowVolume& out, bool repair,
                       const std::function<bool()>& should_stop) {
  out.rounding_edits = 0;
  out.rounding_moved_m = 0;
  RoundingDefects defects = round_into(exact, out);
  for (int pass = 0; repair && !defects.empty() && pass < kRoundingRepairPasses; ++pass) {
    const int applied = repair_pass(exact, defects, out.rounding_moved_m, should_stop);
    if (applied == 0) break;
    out.rounding_edits += applied;
    exact.collect_garbage();
    defects = round_into(exact, out);  // indices changed with the garbage collection
  }
  out.volume_m3 = exact_volume(exact);
}

/// Sets the sun fields of `result` from the unit vector s towards the sun.
void set_sun(ShadowVolume& result, const Eigen::Vector3d& s) {
  result.sun_direction_enu = s;
  result.sun_elevation_rad = std::asin(std::clamp(s.z(), -1.0, 1.0));
  result.sun_azimuth_rad = std::atan2(s.x(), s.y());
  if (result.sun_azimuth_rad < 0) result.sun_azimuth_rad += 2 * std::numbers::pi;
}

/// The construction of docs/shadow_volumes.md, Method, for a sun above the horizon: fills
/// `result` (status kOk or kEmpty); throws BuildingFailure, Cancelled or CGAL's exceptions.
void build_volume(const mapping::CityMesh& mesh, std::uint32_t building, const Eigen::Vector3d& s,
                  const ShadowVolumeOptions& options, double ground,
                  const std::function<bool()>& should_stop, ShadowVolume& result) {
  BuildingSurface surface = building_surface(mesh, building, result.building_repaired, should_stop);
  const EMesh& solid = surface.mesh;
  result.includes_building = !surface.solid;
  const double zmax = highest_z(solid);
  if (zmax <= ground) {
    result.status = ShadowVolumeStatus::kEmpty;
    return;
  }
  // Untruncated: long enough for the highest point's shadow to pass 1 m below the ground.
  constexpr double kBelowGroundM = 1.0;
  result.sweep_length_m = std::min(options.max_length_m, (zmax - ground) / s.z() + kBelowGroundM);
  const EK::Vector_3 sun_vec(s.x(), s.y(), s.z());
  std::vector<EMesh> sweeps =
      sweep_all(solid, classify_faces(solid, surface.solid, sun_vec, ground),
                sun_vec * (-result.sweep_length_m), should_stop);
  if (sweeps.empty()) {
    result.status = ShadowVolumeStatus::kEmpty;
    return;
  }
  // Pieces that only touch the union along an edge or at a vertex stay in `leftovers`; they
  // are added with Nef polyhedra. The many folding prisms of a self-intersecting surface all
  // go that way (nef_union).
  std::vector<EMesh> leftovers;
  EMesh shadow;
  if (surface.solid) {
    shadow = union_all(std::move(sweeps), "union of swept prisms is not manifold", should_stop,
                       &leftovers);
  } else {
    shadow = std::move(sweeps.front());
    leftovers.assign(std::make_move_iterator(sweeps.begin() + 1),
                     std::make_move_iterator(sweeps.end()));
  }
  CGAL::Bbox_3 bb = PMP::bbox(shadow);
  for (const EMesh& piece : leftovers) bb += PMP::bbox(piece);
  const EMesh box = ground_box(bb, zmax, ground);
  const EMesh* subtract = surface.solid ? &solid : nullptr;
  // Corefinement cannot output a result that touches itself along an edge or at a vertex (the
  // shadow of a wing wrapping round a lower part of the same building); where the shadow's
  // faces coincide with the building's it can also leave a sheet of zero thickness, a mesh
  // valid as a halfedge structure that is no embedded solid (the Berlin afternoon building
  // BLDG_00030000002429fd). Nef polyhedra give the regularized set (sheets removed) either way.
  EMesh difference;
  bool by_corefinement =
      leftovers.empty() && clip_by_corefinement(shadow, subtract, box, difference, should_stop);
  if (by_corefinement && difference.number_of_faces() > 0 && !is_embedded_solid(difference))
    by_corefinement = false;
  if (!by_corefinement) {
    difference = clip_by_nef(shadow, leftovers, subtract, box, should_stop);
    result.touches_itself = difference.number_of_faces() > 0 && !is_embedded_solid(difference);
  }
  if (difference.is_empty() || difference.number_of_faces() == 0) {
    result.status = ShadowVolumeStatus::kEmpty;
    return;
  }
  round_with_repair(std::move(difference), result, !result.touches_itself, should_stop);
  if (!result.valid() && by_corefinement) {
    // Nef polyhedra merge coplanar faces into whole facets before triangulating them, which
    // leaves fewer slivers: the same exact set, re-triangulated, is kept if it passes.
    ShadowVolume retry = result;
    try {
      EMesh rebuilt = clip_by_nef(shadow, leftovers, subtract, box, should_stop);
      if (is_embedded_solid(rebuilt)) {
        round_with_repair(std::move(rebuilt), retry, true, should_stop);
        if (retry.valid()) result = std::move(retry);
      }
    } catch (const BuildingFailure&) {
      // Keep the corefinement result; valid() reports its rounding.
    }
  }
  result.status = ShadowVolumeStatus::kOk;
}

ShadowVolume compute_one(const mapping::CityMesh& mesh, std::uint32_t building,
                         const Eigen::Vector3d& sun_in, const ShadowVolumeOptions& options,
                         double ground) {
  ShadowVolume result;
  result.building = building;
  bool out_of_time = false;
  const std::function<bool()> should_stop = stop_request(options, out_of_time);
  const Eigen::Vector3d s = sun_in.normalized();
  set_sun(result, s);
  result.ground_z_m = ground;
  // Nothing of a half-built volume is returned.
  auto abandon = [&result](ShadowVolumeStatus status, std::string why) {
    ShadowVolume blank;
    blank.building = result.building;
    blank.sun_azimuth_rad = result.sun_azimuth_rad;
    blank.sun_elevation_rad = result.sun_elevation_rad;
    blank.sun_direction_enu = result.sun_direction_enu;
    blank.ground_z_m = result.ground_z_m;
    blank.includes_building = result.includes_building;
    result = std::move(blank);
    result.status = status;
    result.problem = std::move(why);
  };
  try {
    poll(should_stop);
    if (s.z() <= 0) {
      result.status = ShadowVolumeStatus::kSunBelowHorizon;
      return result;
    }
    build_volume(mesh, building, s, options, ground, should_stop, result);
  } catch (const BuildingFailure& failure) {
    abandon(ShadowVolumeStatus::kFailed, failure.why);
  } catch (const CGAL::Failure_exception& e) {
    // A CGAL check that stays on in release builds (CGAL_error_msg and the like): the
    // building's geometry is one that CGAL cannot handle, not a bug of the caller.
    const std::string file = e.filename();
    abandon(ShadowVolumeStatus::kFailed, "CGAL check failed: " + e.expression() + " (" +
                                             file.substr(file.find_last_of('/') + 1) + ":" +
                                             std::to_string(e.line_number()) + ")");
  } catch (const Cancelled&) {
    if (out_of_time) {
      std::ostringstream why;
      why << "not finished within the limit of " << options.building_time_limit_s
          << " s per building";
      if (result.includes_building) why << " (self-intersecting surface, swept face by face)";
      abandon(ShadowVolumeStatus::kFailed, why.str());
    } else {
      abandon(ShadowVolumeStatus::kCancelled, "cancelled");
    }
  }
  return result;
}

}  // namespace

ShadowVolume compute_shadow_volume(const mapping::CityMesh& mesh, std::uint32_t building,
                                   const Eigen::Vector3d& sun, const ShadowVolumeOptions& options) {
  check_direction(sun);
  if (!(options.max_length_m > 0)) throw RangeError("shadow volume: max_length_m must be > 0");
  if (!(options.building_time_limit_s > 0))
    throw RangeError("shadow volume: building_time_limit_s must be > 0 seconds");
  if (mesh.triangle_building.size() != mesh.triangles.size())
    throw RangeError("shadow volume: mesh has " + std::to_string(mesh.triangles.size()) +
                     " triangles but " + std::to_string(mesh.triangle_building.size()) +
                     " building tags");
  if (std::find(mesh.triangle_building.begin(), mesh.triangle_building.end(), building) ==
      mesh.triangle_building.end())
    throw RangeError("shadow volume: building index " + std::to_string(building) +
                     " has no triangles");
  const double ground = std::isnan(options.ground_z_m) ? lowest_z(mesh) : options.ground_z_m;
  if (!std::isfinite(ground)) throw RangeError("shadow volume: ground_z_m must be finite");
  ShadowVolume v = compute_one(mesh, building, sun, options, ground);
  if (v.status == ShadowVolumeStatus::kFailed)
    v.problem = "building " + std::to_string(building) + ": " + v.problem;
  return v;
}

std::vector<ShadowVolume> compute_shadow_volumes(const mapping::CityMesh& mesh,
                                                 const SunPosition& sun, UtcTime time,
                                                 const ShadowVolumeOptions& options,
                                                 const std::vector<std::uint32_t>& buildings,
                                                 const std::vector<std::string>& ids,
                                                 const ShadowVolumeProgress& progress) {
  std::vector<std::uint32_t> list = buildings;
  if (list.empty()) {
    list = mesh.triangle_building;
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  std::vector<ShadowVolume> out;
  out.reserve(list.size());
  // Once one building is cancelled the rest are too, without work: their construction polls
  // this always-true request first.
  ShadowVolumeOptions stopped = options;
  stopped.should_stop = [] { return true; };
  bool cancelled = false;
  for (std::size_t i = 0; i < list.size(); ++i) {
    ShadowVolume v =
        compute_shadow_volume(mesh, list[i], sun.direction_enu, cancelled ? stopped : options);
    cancelled = cancelled || v.status == ShadowVolumeStatus::kCancelled;
    v.time = time;
    v.sun_azimuth_rad = sun.azimuth_rad;
    if (list[i] < ids.size()) {
      v.building_id = ids[list[i]];
      if (v.status == ShadowVolumeStatus::kFailed) v.problem += " (id " + v.building_id + ")";
    }
    out.push_back(std::move(v));
    if (progress) progress(i + 1, list.size());
  }
  return out;
}

struct ShadowVolumeLocator::Impl {
  using Primitive = CGAL::AABB_face_graph_triangle_primitive<IMesh>;
  using Tree = CGAL::AABB_tree<CGAL::AABB_traits<IK, Primitive>>;
  IMesh mesh;
  Tree tree;
  std::unique_ptr<CGAL::Side_of_triangle_mesh<IMesh, IK>> side;
};

ShadowVolumeLocator::ShadowVolumeLocator(const ShadowVolume& volume) : impl_(new Impl) {
  // Ray parity needs a closed mesh; touching itself (duplicated vertices) does not disturb it.
  if (!volume.usable())
    throw RangeError("shadow volume locator: volume of building " +
                     std::to_string(volume.building) + " is not a closed mesh");
  impl_->mesh = to_surface_mesh<IMesh>(volume);
  impl_->tree.insert(faces(impl_->mesh).first, faces(impl_->mesh).second, impl_->mesh);
  impl_->tree.accelerate_distance_queries();
  impl_->side = std::make_unique<CGAL::Side_of_triangle_mesh<IMesh, IK>>(impl_->tree);
}

ShadowVolumeLocator::~ShadowVolumeLocator() = default;
ShadowVolumeLocator::ShadowVolumeLocator(ShadowVolumeLocator&&) noexcept = default;
ShadowVolumeLocator& ShadowVolumeLocator::operator=(ShadowVolumeLocator&&) noexcept = default;

VolumeSide ShadowVolumeLocator::side(const Eigen::Vector3d& p) const {
  switch ((*impl_->side)(IK::Point_3(p.x(), p.y(), p.z()))) {
    case CGAL::ON_BOUNDED_SIDE:
      return VolumeSide::kInside;
    case CGAL::ON_BOUNDARY:
      return VolumeSide::kOnBoundary;
    default:
      return VolumeSide::kOutside;
  }
}

double ShadowVolumeLocator::distance_to_surface(const Eigen::Vector3d& p) const {
  return std::sqrt(impl_->tree.squared_distance(IK::Point_3(p.x(), p.y(), p.z())));
}

}  // namespace helio::shadow
