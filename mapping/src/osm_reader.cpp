// OpenStreetMap importer: building footprints extruded into closed prisms.
//
// Footprints are assembled by libosmium's area assembler (closed ways and multipolygon
// relations, outer and inner rings). Heights follow the OSM "Simple 3D Buildings" tags:
//   top    = height, else building:height, else building:levels * storey height
//            (roof:levels are NOT added: the roof is not modelled, the prism stops at the
//            eaves level the storeys give), else options.default_height_m;
//   bottom = min_height, else building:min_level * storey height, else 0.
// Units: metres unless the value says feet ("40 ft", "40'", "12'6\"").
//
// Input may be unsorted and carry negative ids (JOSM files): the whole file is read into
// memory once, sorted by (type, id) the way osmium orders objects, and then run through the
// node-location index (separate indexes for positive and negative ids) and the multipolygon
// manager in that order, so ways never come before their nodes.
//
// stream_osm reads a file whose nodes and ways are sorted (PBF extracts are) without that
// buffer: relations first, then nodes and ways in one pass through the same index and manager, each
// building handed over as it is assembled; a tiled city reads big OSM files this way
// (docs/city.md). GCC 12 false positive inside osmium's AreaBuilder::set_user (strlen on the user
// name of an object it has just copied), reported at our instantiation: silence it for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wstringop-overread"
#endif

#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/triangulation.hpp"

#include <osmium/area/assembler.hpp>
#include <osmium/area/multipolygon_manager.hpp>
#include <osmium/handler/check_order.hpp>
#include <osmium/handler/node_locations_for_ways.hpp>
#include <osmium/index/map/flex_mem.hpp>
#include <osmium/io/any_input.hpp>
#include <osmium/io/reader.hpp>
#include <osmium/object_pointer_collection.hpp>
#include <osmium/osm/object_comparisons.hpp>
#include <osmium/tags/tags_filter.hpp>
#include <osmium/visitor.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <unordered_set>

namespace helio::mapping {
namespace {

constexpr double kMaxHeightM = 1000.0;  // Taller than any building: a tag above is an error.
constexpr double kFootM = 0.3048;
constexpr double kInchM = 0.0254;

/// Parsed length, or the reason it was rejected.
struct LengthParse {
  std::optional<double> value_m;
  std::string problem;
};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

/// Reads a leading decimal number; returns the rest in `rest`.
std::optional<double> leading_number(std::string_view s, std::string_view& rest) {
  double v = 0;
  const auto* first = s.data();
  const auto* last = s.data() + s.size();
  // from_chars accepts "nan"/"inf": only digits, sign and point may start a length.
  if (s.empty() || !(std::isdigit(static_cast<unsigned char>(s.front())) || s.front() == '.' ||
                     s.front() == '-' || s.front() == '+')) {
    return std::nullopt;
  }
  if (s.front() == '+') ++first;
  auto [ptr, ec] = std::from_chars(first, last, v, std::chars_format::fixed);
  if (ec != std::errc{}) return std::nullopt;
  rest = std::string_view(ptr, static_cast<std::size_t>(last - ptr));
  return v;
}

/// Parses an OSM length value: "12", "12 m", "12.5m", "40 ft", "40'", "12'6\"".
LengthParse parse_length(std::string_view text) {
  LengthParse out;
  std::string_view rest;
  const auto number = leading_number(trim(text), rest);
  if (!number) {
    out.problem = "not a number";
    return out;
  }
  double value = *number;
  rest = trim(rest);
  if (rest.empty() || rest == "m" || rest == "metre" || rest == "metres" || rest == "meter" ||
      rest == "meters") {
    // metres
  } else if (rest == "ft" || rest == "feet" || rest == "'") {
    value *= kFootM;
  } else if (rest.front() == '\'') {
    // feet and inches: 12'6"
    std::string_view inch_rest;
    const auto inches = leading_number(trim(rest.substr(1)), inch_rest);
    if (!inches || trim(inch_rest) != "\"") {
      out.problem = "unknown unit '" + std::string(rest) + "'";
      return out;
    }
    value = value * kFootM + *inches * kInchM;
  } else {
    out.problem = "unknown unit '" + std::string(rest) + "'";
    return out;
  }
  if (!std::isfinite(value)) {
    out.problem = "not finite";
  } else if (value < 0) {
    out.problem = "negative";
  } else if (value > kMaxHeightM) {
    out.problem = "above 1000 m";
  } else {
    out.value_m = value;
  }
  return out;
}

/// Parses a storey count (non-negative, at most kMaxHeightM / 1 m storeys).
LengthParse parse_levels(std::string_view text) {
  LengthParse out;
  std::string_view rest;
  const auto number = leading_number(trim(text), rest);
  if (!number || !trim(rest).empty()) {
    out.problem = "not a number";
  } else if (!std::isfinite(*number) || *number < 0) {
    out.problem = "negative or not finite";
  } else if (*number > kMaxHeightM) {
    out.problem = "absurdly many";
  } else {
    out.value_m = *number;  // a count here, not metres
  }
  return out;
}

struct Heights {
  double base_m = 0;
  double top_m = 0;
  int storeys = -1;
};

/// Resolves the extrusion heights of one object from its tags (see the file comment).
Heights resolve_heights(const osmium::TagList& tags, const std::string& where,
                        const ImportOptions& options, std::vector<std::string>& warnings) {
  auto tag_value = [&](const char* key, bool levels) -> std::optional<double> {
    const char* v = tags.get_value_by_key(key);
    if (v == nullptr) return std::nullopt;
    const LengthParse p = levels ? parse_levels(v) : parse_length(v);
    if (!p.value_m) {
      warnings.push_back(where + ": bad " + key + "='" + v + "' (" + p.problem +
                         "), using the next height source");
    }
    return p.value_m;
  };

  Heights h;
  const auto levels = tag_value("building:levels", true);
  if (levels) h.storeys = static_cast<int>(std::floor(*levels));

  std::optional<double> top = tag_value("height", false);
  if (!top) top = tag_value("building:height", false);
  if (!top && levels) top = *levels * options.storey_height_m;
  h.top_m = top.value_or(options.default_height_m);
  if (!(h.top_m > 0)) {  // height=0 or building:levels=0 would give a flat, empty prism
    warnings.push_back(where + ": height 0 m, using the default " +
                       std::to_string(options.default_height_m) + " m");
    h.top_m = options.default_height_m;
  }

  std::optional<double> base = tag_value("min_height", false);
  if (!base) {
    if (const auto min_level = tag_value("building:min_level", true)) {
      base = *min_level * options.storey_height_m;
    }
  }
  h.base_m = base.value_or(0.0);
  if (h.base_m >= h.top_m) {
    warnings.push_back(where + ": base " + std::to_string(h.base_m) + " m not below top " +
                       std::to_string(h.top_m) + " m, base set to 0");
    h.base_m = 0;
  }
  return h;
}

bool is_building(const osmium::TagList& tags) {
  const char* b = tags.get_value_by_key("building");
  const char* p = tags.get_value_by_key("building:part");
  return (b != nullptr && std::string_view(b) != "no") ||
         (p != nullptr && std::string_view(p) != "no");
}

using Point2 = Eigen::Vector2d;

/// Ring points without the closing duplicate and without repeated consecutive points.
std::vector<Point2> ring_points(const osmium::NodeRefList& ring) {
  std::vector<Point2> pts;
  pts.reserve(ring.size());
  for (const auto& nr : ring) {
    const Point2 p(nr.location().lon(), nr.location().lat());
    if (pts.empty() || pts.back() != p) pts.push_back(p);
  }
  while (pts.size() > 1 && pts.front() == pts.back()) pts.pop_back();
  return pts;
}

/// Twice the signed area (shoelace), positive for counter-clockwise, in degrees squared.
double signed_area2(const std::vector<Point2>& pts) {
  double a = 0;
  for (std::size_t i = 0, n = pts.size(); i < n; ++i) {
    const Point2& p = pts[i];
    const Point2& q = pts[(i + 1) % n];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return a;
}

/// Drops degenerate holes and orients the rings: outer counter-clockwise (seen from above),
/// holes clockwise. Then walls built edge by edge face outwards for both kinds of ring.
void orient_rings(std::vector<Point2>& outer, std::vector<std::vector<Point2>>& holes) {
  if (signed_area2(outer) < 0) std::reverse(outer.begin(), outer.end());
  std::erase_if(holes, [](const auto& h) { return h.size() < 3 || signed_area2(h) == 0; });
  for (auto& h : holes) {
    if (signed_area2(h) > 0) std::reverse(h.begin(), h.end());
  }
}

/// The vertical columns of a prism in `b`: each footprint point has a bottom vertex at the
/// base and, right after it, a top vertex.
class Columns {
 public:
  Columns(Building& b, double base_m, double top_m) : b_(b), base_m_(base_m), top_m_(top_m) {}

  /// Index of p's bottom vertex, adding the column when p is new.
  std::uint32_t add(const Point2& p) {
    const auto key = std::make_pair(p.x(), p.y());
    if (auto it = index_of_.find(key); it != index_of_.end()) return it->second;
    const auto i = static_cast<std::uint32_t>(b_.vertices.size());
    b_.vertices.emplace_back(p.x(), p.y(), base_m_);
    b_.vertices.emplace_back(p.x(), p.y(), top_m_);
    index_of_.emplace(key, i);
    return i;
  }

  /// The column a triangulation vertex at (x, y) belongs to: exact match first, nearest
  /// within kWeldToleranceDeg otherwise (in case the triangulator reprojected it), else new.
  std::uint32_t weld(double x, double y) {
    auto it = index_of_.find(std::make_pair(x, y));
    if (it == index_of_.end()) {
      double best = kWeldToleranceDeg;
      for (auto jt = index_of_.begin(); jt != index_of_.end(); ++jt) {
        const double d = std::hypot(jt->first.first - x, jt->first.second - y);
        if (d <= best) {
          best = d;
          it = jt;
        }
      }
    }
    return it != index_of_.end() ? it->second : add(Point2(x, y));
  }

 private:
  static constexpr double kWeldToleranceDeg = 1e-9;
  Building& b_;
  double base_m_, top_m_;
  std::map<std::pair<double, double>, std::uint32_t> index_of_;
};

/// Two triangles per edge of the ring, between its columns.
void add_walls(const std::vector<Point2>& ring, Columns& columns, Building& b) {
  std::vector<std::uint32_t> idx;
  idx.reserve(ring.size());
  for (const auto& p : ring) idx.push_back(columns.add(p));
  for (std::size_t i = 0, n = idx.size(); i < n; ++i) {
    const std::uint32_t b0 = idx[i], b1 = idx[(i + 1) % n];
    const std::uint32_t t0 = b0 + 1, t1 = b1 + 1;
    // (b0, b1, t1) has normal edge x up: to the right of the edge, i.e. outwards.
    b.triangles.push_back({b0, b1, t1});
    b.triangles.push_back({b0, t1, t0});
  }
}

/// Top and bottom faces: the footprint triangulated once, welded onto the columns; the top
/// keeps the outer ring's (upward) orientation, the bottom is reversed. False when the
/// triangulation is empty (nothing added).
bool add_caps(const std::vector<Point2>& outer, const std::vector<std::vector<Point2>>& holes,
              double top_m, Columns& columns, Building& b) {
  auto to_ring = [&](const std::vector<Point2>& pts) {
    Ring r;
    r.reserve(pts.size());
    for (const auto& p : pts) r.emplace_back(p.x(), p.y(), top_m);
    return r;
  };
  std::vector<Ring> hole_rings;
  hole_rings.reserve(holes.size());
  for (const auto& h : holes) hole_rings.push_back(to_ring(h));
  std::vector<Eigen::Vector3d> tv;
  std::vector<TriangleIndices> tt;
  triangulate_polygon(to_ring(outer), hole_rings, tv, tt);
  if (tt.empty()) return false;
  std::vector<std::uint32_t> weld(tv.size());
  for (std::size_t i = 0; i < tv.size(); ++i) weld[i] = columns.weld(tv[i].x(), tv[i].y());
  for (const auto& t : tt) {
    const std::uint32_t a = weld[t[0]], c = weld[t[1]], d = weld[t[2]];
    if (a == c || c == d || a == d) continue;
    b.triangles.push_back({a + 1, c + 1, d + 1});  // top, facing up
    b.triangles.push_back({a, d, c});              // bottom, reversed: facing down
  }
  return true;
}

/// Appends the closed prism of one outer ring with its holes to `b`. Returns false when the
/// footprint is degenerate (fewer than three points or zero area), adding nothing.
bool extrude(std::vector<Point2> outer, std::vector<std::vector<Point2>> holes, double base_m,
             double top_m, Building& b) {
  if (outer.size() < 3 || signed_area2(outer) == 0) return false;
  orient_rings(outer, holes);
  const std::size_t vertices_before = b.vertices.size();
  const std::size_t triangles_before = b.triangles.size();
  Columns columns(b, base_m, top_m);
  add_walls(outer, columns, b);
  for (const auto& h : holes) add_walls(h, columns, b);
  if (!add_caps(outer, holes, top_m, columns, b)) {
    // No cap: drop the walls too rather than leave an open prism.
    b.vertices.resize(vertices_before);
    b.triangles.resize(triangles_before);
    return false;
  }
  return true;
}

/// Collects the building candidates (to report those that yield no area) and the parts of
/// type=building relations (to give them a parent).
class CandidateHandler : public osmium::handler::Handler {
 public:
  std::set<osmium::object_id_type> ways_;
  std::set<osmium::object_id_type> relations_;

  void way(const osmium::Way& way) {
    if (is_building(way.tags())) ways_.insert(way.id());
  }
  void relation(const osmium::Relation& rel) {
    const char* type = rel.tags().get_value_by_key("type");
    if (type != nullptr && std::string_view(type) == "multipolygon" && is_building(rel.tags())) {
      relations_.insert(rel.id());
    }
  }
};

std::string osm_format_of(const std::filesystem::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".pbf") return "pbf";
  if (ext == ".bz2") return "osm.bz2";
  if (ext == ".gz") return "osm.gz";
  return "osm";  // .osm, .xml and anything else: OSM XML
}

/// Throws when the file is missing or empty, or the height options are not positive finite.
void check_osm_input(const std::filesystem::path& file, const ImportOptions& options) {
  const std::string name = file.string();
  std::error_code ec;
  const auto size = std::filesystem::file_size(file, ec);
  if (ec) throw InputError(name + ": cannot read file (" + ec.message() + ")");
  if (size == 0) throw InputError(name + ": file is empty");
  if (!(options.storey_height_m > 0) || !std::isfinite(options.storey_height_m) ||
      !(options.default_height_m > 0) || !std::isfinite(options.default_height_m)) {
    throw RangeError("storey and default heights must be positive and finite");
  }
}

/// Way id -> the id ("w...") of the outline way of the type=building relation it is a part of.
using PartParents = std::unordered_map<osmium::object_id_type, std::string>;

/// Records the parts of a type=building relation under its outline way (if it has one).
void add_building_parts(const osmium::Relation& rel, PartParents& part_parent) {
  const char* type = rel.tags().get_value_by_key("type");
  if (type == nullptr || std::string_view(type) != "building") return;
  std::string outline;
  for (const auto& m : rel.members()) {
    if (m.type() == osmium::item_type::way && std::string_view(m.role()) == "outline") {
      outline = "w" + std::to_string(m.ref());
    }
  }
  if (outline.empty()) return;
  for (const auto& m : rel.members()) {
    if (m.type() == osmium::item_type::way && std::string_view(m.role()) == "part") {
      part_parent.emplace(m.ref(), outline);
    }
  }
}

/// The objects the area assembler builds areas of: building and building:part, not "no".
osmium::TagsFilter building_filter() {
  osmium::TagsFilter filter{false};
  filter.add_rule(false, osmium::TagMatcher{"building", "no"});
  filter.add_rule(true, osmium::TagMatcher{"building"});
  filter.add_rule(false, osmium::TagMatcher{"building:part", "no"});
  filter.add_rule(true, osmium::TagMatcher{"building:part"});
  return filter;
}

/// Turns one assembled area into a building of `model` (or a warning when degenerate).
void add_area(const osmium::Area& area, const std::string& name, const ImportOptions& options,
              const PartParents& part_parent, SourceModel& model) {
  const bool from_way = area.from_way();
  const osmium::object_id_type oid = area.orig_id();
  Building b;
  b.id = (from_way ? "w" : "r") + std::to_string(oid);
  const std::string where = name + ": " + b.id;
  if (from_way) {
    if (auto it = part_parent.find(oid); it != part_parent.end()) b.parent_id = it->second;
  }
  const Heights h = resolve_heights(area.tags(), where, options, model.warnings);
  b.height_m = h.top_m;
  b.storeys = h.storeys;
  bool any = false;
  for (const auto& outer : area.outer_rings()) {
    std::vector<std::vector<Point2>> holes;
    for (const auto& inner : area.inner_rings(outer)) holes.push_back(ring_points(inner));
    any = extrude(ring_points(outer), std::move(holes), h.base_m, h.top_m, b) || any;
  }
  if (!any || b.triangles.empty()) {
    model.warnings.push_back(where + ": degenerate footprint (zero area), skipped");
    return;
  }
  model.buildings.push_back(std::move(b));
}

/// Warns about the building ways and relations that yielded no area.
void warn_unassembled(const CandidateHandler& candidates,
                      const std::set<osmium::object_id_type>& done_ways,
                      const std::set<osmium::object_id_type>& done_relations,
                      const std::string& name, SourceModel& model) {
  for (const auto id : candidates.ways_) {
    if (!done_ways.count(id)) {
      model.warnings.push_back(name + ": w" + std::to_string(id) +
                               ": building way is not a valid closed polygon (unclosed, "
                               "fewer than 3 nodes, missing nodes or self-intersecting), "
                               "skipped");
    }
  }
  for (const auto id : candidates.relations_) {
    if (!done_relations.count(id)) {
      model.warnings.push_back(name + ": r" + std::to_string(id) +
                               ": building multipolygon could not be assembled (missing "
                               "members or invalid rings), skipped");
    }
  }
}

using BuildingAreas = osmium::area::MultipolygonManager<osmium::area::Assembler>;

/// stream_osm's first pass: the relations only, into the multipolygon manager, the building
/// parts' parents, the candidates, and the member ways of building multipolygons.
void read_building_relations(const osmium::io::File& osm_file, BuildingAreas& mp_manager,
                             PartParents& part_parent, CandidateHandler& candidates,
                             std::unordered_set<osmium::object_id_type>& member_ways) {
  osmium::io::Reader relations{osm_file, osmium::osm_entity_bits::relation};
  while (osmium::memory::Buffer buffer = relations.read()) {
    for (const auto& rel : buffer.select<osmium::Relation>()) {
      mp_manager.relation(rel);
      add_building_parts(rel, part_parent);
      candidates.relation(rel);
      const char* type = rel.tags().get_value_by_key("type");
      if (type != nullptr && std::string_view(type) == "multipolygon" && is_building(rel.tags()))
        for (const auto& m : rel.members())
          if (m.type() == osmium::item_type::way) member_ways.insert(m.ref());
    }
  }
  relations.close();
}

}  // namespace

SourceModel read_osm(const std::filesystem::path& file, const ImportOptions& options) {
  check_osm_input(file, options);
  const std::string name = file.string();
  const std::string fmt = osm_format_of(file);
  SourceModel model;
  model.format = fmt == "pbf" ? "OSM PBF" : "OSM XML";
  model.crs = "OGC:CRS84";

  osmium::memory::Buffer buffer;
  try {
    buffer = osmium::io::read_file(osmium::io::File{name, fmt});
  } catch (const std::exception& e) {
    throw InputError(name + ": " + e.what());
  }

  PartParents part_parent;
  osmium::area::Assembler::config_type assembler_config;
  assembler_config.create_empty_areas = false;
  osmium::area::MultipolygonManager<osmium::area::Assembler> mp_manager{assembler_config,
                                                                        building_filter()};
  std::set<osmium::object_id_type> done_ways, done_relations;
  CandidateHandler candidates;
  auto on_areas = [&](osmium::memory::Buffer&& areas) {
    for (const auto& area : areas.select<osmium::Area>()) {
      (area.from_way() ? done_ways : done_relations).insert(area.orig_id());
      add_area(area, name, options, part_parent, model);
    }
  };

  try {
    // First pass: relations (multipolygon members, building parts); second: everything in
    // sorted order (nodes before ways before relations, ids in osmium's order).
    for (const auto& rel : buffer.select<osmium::Relation>()) {
      mp_manager.relation(rel);
      add_building_parts(rel, part_parent);
    }
    mp_manager.prepare_for_lookup();
    osmium::ObjectPointerCollection objects;
    osmium::apply(buffer, objects);
    objects.sort(osmium::object_order_type_id_version{});
    using Index = osmium::index::map::FlexMem<osmium::unsigned_object_id_type, osmium::Location>;
    Index positive, negative;
    osmium::handler::NodeLocationsForWays<Index, Index> locations{positive, negative};
    locations.ignore_errors();  // ways with missing nodes are reported as candidates below
    osmium::apply(objects.begin(), objects.end(), locations, candidates,
                  mp_manager.handler(on_areas));
  } catch (const osmium::out_of_order_error& e) {
    throw InputError(name + ": " + e.what() + " (duplicate object id " +
                     std::to_string(e.object_id) + ")");
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(name + ": " + e.what());
  }

  warn_unassembled(candidates, done_ways, done_relations, name, model);
  if (model.buildings.empty()) model.warnings.push_back(name + ": no buildings found");
  return model;
}

bool stream_osm(const std::filesystem::path& file, const ImportOptions& options,
                const std::function<bool(const std::string& id)>& wanted,
                const std::function<void(Building&&)>& take, SourceModel* header) {
  check_osm_input(file, options);
  const std::string name = file.string();
  const std::string fmt = osm_format_of(file);
  const osmium::io::File osm_file{name, fmt};
  PartParents part_parent;
  osmium::area::Assembler::config_type assembler_config;
  assembler_config.create_empty_areas = false;
  BuildingAreas mp_manager{assembler_config, building_filter()};
  // Member ways of building multipolygons: they go to the manager even when not wanted.
  std::unordered_set<osmium::object_id_type> member_ways;
  std::set<osmium::object_id_type> done_ways, done_relations;
  CandidateHandler candidates;
  SourceModel scratch;  // one building at a time, and the warnings
  auto on_areas = [&](osmium::memory::Buffer&& areas) {
    for (const auto& area : areas.select<osmium::Area>()) {
      (area.from_way() ? done_ways : done_relations).insert(area.orig_id());
      const std::string id = (area.from_way() ? "w" : "r") + std::to_string(area.orig_id());
      if (wanted && !wanted(id)) continue;
      add_area(area, name, options, part_parent, scratch);
      for (auto& b : scratch.buildings) take(std::move(b));
      scratch.buildings.clear();
    }
  };
  try {
    read_building_relations(osm_file, mp_manager, part_parent, candidates, member_ways);
    mp_manager.prepare_for_lookup();
    using Index = osmium::index::map::FlexMem<osmium::unsigned_object_id_type, osmium::Location>;
    Index positive, negative;
    osmium::handler::NodeLocationsForWays<Index, Index> locations{positive, negative};
    locations.ignore_errors();
    osmium::handler::CheckOrder check_order;
    auto& second_pass = mp_manager.handler(on_areas);
    // Nodes and ways only (relations were read above): only they must come in order.
    osmium::io::Reader reader{osm_file,
                              osmium::osm_entity_bits::node | osmium::osm_entity_bits::way};
    while (osmium::memory::Buffer buffer = reader.read()) {
      for (auto& object : buffer.select<osmium::OSMObject>()) {
        osmium::apply_item(object, check_order, locations, candidates);
        if (object.type() == osmium::item_type::way) {
          const auto& way = static_cast<const osmium::Way&>(object);
          if (!wanted || wanted("w" + std::to_string(way.id())) || member_ways.count(way.id()))
            second_pass.way(way);
        }
      }
    }
    reader.close();
    second_pass.flush();
  } catch (const osmium::out_of_order_error&) {
    return false;  // not sorted: the caller reads the file whole (read_osm)
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(name + ": " + e.what());
  }
  if (header) {
    warn_unassembled(candidates, done_ways, done_relations, name, scratch);
    if (done_ways.empty() && done_relations.empty())
      scratch.warnings.push_back(name + ": no buildings found");
    header->format = fmt == "pbf" ? "OSM PBF" : "OSM XML";
    header->crs = "OGC:CRS84";
    header->warnings = std::move(scratch.warnings);
  }
  return true;
}

}  // namespace helio::mapping
