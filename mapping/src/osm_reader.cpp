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
// GCC 12 false positive inside osmium's AreaBuilder::set_user (strlen on the user name of
// an object it has just copied), reported at our instantiation: silence it for this file.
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

/// Appends the closed prism of one outer ring with its holes to `b`. Returns false when the
/// footprint is degenerate (fewer than three points or zero area), adding nothing.
bool extrude(std::vector<Point2> outer, std::vector<std::vector<Point2>> holes, double base_m,
             double top_m, Building& b) {
  if (outer.size() < 3 || signed_area2(outer) == 0) return false;
  // Outer counter-clockwise (seen from above), holes clockwise: then the walls below, built
  // edge by edge, face outwards for both kinds of ring.
  if (signed_area2(outer) < 0) std::reverse(outer.begin(), outer.end());
  const std::size_t vertices_before = b.vertices.size();
  const std::size_t triangles_before = b.triangles.size();
  std::erase_if(holes, [](const auto& h) { return h.size() < 3 || signed_area2(h) == 0; });
  for (auto& h : holes) {
    if (signed_area2(h) > 0) std::reverse(h.begin(), h.end());
  }

  // Index of each footprint point's bottom vertex; its top vertex follows it.
  std::map<std::pair<double, double>, std::uint32_t> index_of;
  auto add_column = [&](const Point2& p) {
    const auto key = std::make_pair(p.x(), p.y());
    if (auto it = index_of.find(key); it != index_of.end()) return it->second;
    const auto i = static_cast<std::uint32_t>(b.vertices.size());
    b.vertices.emplace_back(p.x(), p.y(), base_m);
    b.vertices.emplace_back(p.x(), p.y(), top_m);
    index_of.emplace(key, i);
    return i;
  };

  auto add_walls = [&](const std::vector<Point2>& ring) {
    std::vector<std::uint32_t> idx;
    idx.reserve(ring.size());
    for (const auto& p : ring) idx.push_back(add_column(p));
    for (std::size_t i = 0, n = idx.size(); i < n; ++i) {
      const std::uint32_t b0 = idx[i], b1 = idx[(i + 1) % n];
      const std::uint32_t t0 = b0 + 1, t1 = b1 + 1;
      // (b0, b1, t1) has normal edge x up: to the right of the edge, i.e. outwards.
      b.triangles.push_back({b0, b1, t1});
      b.triangles.push_back({b0, t1, t0});
    }
  };
  add_walls(outer);
  for (const auto& h : holes) add_walls(h);

  // Top face: triangulated at the top height, keeps the outer ring's (upward) orientation.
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
  if (tt.empty()) {  // no cap: drop the walls too rather than leave an open prism
    b.vertices.resize(vertices_before);
    b.triangles.resize(triangles_before);
    return false;
  }

  // Weld the triangulation's vertices onto the wall columns (exact match first, nearest
  // within 1e-9 degrees otherwise, in case the triangulator reprojected them).
  std::vector<std::uint32_t> weld(tv.size());
  for (std::size_t i = 0; i < tv.size(); ++i) {
    const auto key = std::make_pair(tv[i].x(), tv[i].y());
    auto it = index_of.find(key);
    if (it == index_of.end()) {
      double best = 1e-9;
      for (auto jt = index_of.begin(); jt != index_of.end(); ++jt) {
        const double d = std::hypot(jt->first.first - key.first, jt->first.second - key.second);
        if (d <= best) {
          best = d;
          it = jt;
        }
      }
    }
    weld[i] = it != index_of.end() ? it->second : add_column(Point2(tv[i].x(), tv[i].y()));
  }
  for (const auto& t : tt) {
    const std::uint32_t a = weld[t[0]], c = weld[t[1]], d = weld[t[2]];
    if (a == c || c == d || a == d) continue;
    b.triangles.push_back({a + 1, c + 1, d + 1});  // top, facing up
    b.triangles.push_back({a, d, c});              // bottom, reversed: facing down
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

}  // namespace

SourceModel read_osm(const std::filesystem::path& file, const ImportOptions& options) {
  const std::string name = file.string();
  std::error_code ec;
  const auto size = std::filesystem::file_size(file, ec);
  if (ec) throw InputError(name + ": cannot read file (" + ec.message() + ")");
  if (size == 0) throw InputError(name + ": file is empty");
  if (!(options.storey_height_m > 0) || !std::isfinite(options.storey_height_m) ||
      !(options.default_height_m > 0) || !std::isfinite(options.default_height_m)) {
    throw RangeError("storey and default heights must be positive and finite");
  }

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

  // Parts of type=building relations get the relation's outline way as parent.
  std::unordered_map<osmium::object_id_type, std::string> part_parent;
  using Index = osmium::index::map::FlexMem<osmium::unsigned_object_id_type, osmium::Location>;
  osmium::TagsFilter filter{false};
  filter.add_rule(false, osmium::TagMatcher{"building", "no"});
  filter.add_rule(true, osmium::TagMatcher{"building"});
  filter.add_rule(false, osmium::TagMatcher{"building:part", "no"});
  filter.add_rule(true, osmium::TagMatcher{"building:part"});
  osmium::area::Assembler::config_type assembler_config;
  assembler_config.create_empty_areas = false;
  osmium::area::MultipolygonManager<osmium::area::Assembler> mp_manager{assembler_config, filter};

  std::set<osmium::object_id_type> done_ways, done_relations;
  CandidateHandler candidates;

  auto on_areas = [&](osmium::memory::Buffer&& areas) {
    for (const auto& area : areas.select<osmium::Area>()) {
      const bool from_way = area.from_way();
      const osmium::object_id_type oid = area.orig_id();
      (from_way ? done_ways : done_relations).insert(oid);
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
        continue;
      }
      model.buildings.push_back(std::move(b));
    }
  };

  try {
    for (const auto& rel : buffer.select<osmium::Relation>()) {
      mp_manager.relation(rel);
      const char* type = rel.tags().get_value_by_key("type");
      if (type != nullptr && std::string_view(type) == "building") {
        std::string outline;
        for (const auto& m : rel.members()) {
          if (m.type() == osmium::item_type::way && std::string_view(m.role()) == "outline") {
            outline = "w" + std::to_string(m.ref());
          }
        }
        if (!outline.empty()) {
          for (const auto& m : rel.members()) {
            if (m.type() == osmium::item_type::way && std::string_view(m.role()) == "part") {
              part_parent.emplace(m.ref(), outline);
            }
          }
        }
      }
    }
    mp_manager.prepare_for_lookup();

    // Sorted order: nodes before ways before relations, ids in osmium's order.
    osmium::ObjectPointerCollection objects;
    osmium::apply(buffer, objects);
    objects.sort(osmium::object_order_type_id_version{});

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
  if (model.buildings.empty()) {
    model.warnings.push_back(name + ": no buildings found");
  }
  return model;
}

}  // namespace helio::mapping
