// CityJSON 1.0 / 1.1 / 2.0 importer (nlohmann/json).
//
// Only building-like CityObjects are read: Building, BuildingPart and BuildingInstallation
// (parts and installations become buildings of their own whose parent_id is the id of the
// Building at the top of their "parents" chain). Surfaces are polygons with holes,
// triangulated by triangulate_polygon. Vertices are decompressed with "transform"
// (v * scale + translate); template vertices ("vertices-templates") are not compressed in
// CityJSON and are used as they are.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/triangulation.hpp"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <unordered_set>
#include <utility>
#include <vector>

namespace helio::mapping::detail {
// Defined in citygml_reader.cpp (shared by both readers).
std::string import_read_whole_file(const std::filesystem::path& file);
std::size_t import_first_content_byte(const std::string& text);
std::string import_normalise_crs_name(std::string_view name);
void import_weld_identical_vertices(Building& building);
double import_parse_double(const std::string& text);
}  // namespace helio::mapping::detail

namespace helio::mapping {
namespace {

using nlohmann::json;

bool is_building_like(const std::string& type) {
  return type == "Building" || type == "BuildingPart" || type == "BuildingInstallation";
}

// Line and column (1-based) of a byte offset given by nlohmann's parse_error (1-based count
// of the bytes read, so the offending byte is at byte - 1).
std::pair<std::size_t, std::size_t> line_column(const std::string& text, std::size_t byte) {
  const std::size_t at = std::min(byte == 0 ? 0 : byte - 1, text.size());
  std::size_t line = 1;
  std::size_t line_start = 0;
  for (std::size_t i = 0; i < at; ++i) {
    if (text[i] == '\n') {
      ++line;
      line_start = i + 1;
    }
  }
  return {line, at - line_start + 1};
}

// nlohmann's message without its "[json.exception...] parse error at line x, column y: ".
std::string parse_error_reason(const std::string& what) {
  std::string s = what;
  if (const auto p = s.find("] "); p != std::string::npos) s = s.substr(p + 2);
  if (s.rfind("parse error", 0) == 0) {
    if (const auto p = s.find(": "); p != std::string::npos) s = s.substr(p + 2);
  }
  return s;
}

double finite_number(const json& v, const std::string& what) {
  if (!v.is_number()) throw InputError(what + " is not a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw InputError(what + " is not a finite number");
  return d;
}

Eigen::Vector3d number_triple(const json& v, const std::string& what) {
  if (!v.is_array() || v.size() < 3) throw InputError(what + " is not an array of 3 numbers");
  return {finite_number(v[0], what + "[0]"), finite_number(v[1], what + "[1]"),
          finite_number(v[2], what + "[2]")};
}

// LoD as a number: CityJSON 1.1+ writes strings ("2.2"), 1.0 numbers (2 or 1.3).
std::optional<double> lod_value(const json& g) {
  const auto it = g.find("lod");
  if (it == g.end()) return std::nullopt;
  if (it->is_number()) return it->get<double>();
  if (it->is_string()) {
    const double d = detail::import_parse_double(it->get<std::string>());
    if (std::isfinite(d)) return d;
  }
  return std::nullopt;
}

class Reader {
 public:
  Reader(std::string name, const json& root, const ImportOptions& options)
      : name_(std::move(name)), root_(root), options_(options) {}

  SourceModel read();

 private:
  void read_transform();
  void read_vertices();
  void read_templates();
  std::string read_crs(SourceModel& model) const;
  std::string root_building(const std::string& id, const json& objects) const;
  void mesh_geometry(const json& g, const std::string& id, std::size_t gi, Building& b) const;

  std::string name_;
  const json& root_;
  const ImportOptions& options_;
  Eigen::Vector3d scale_ = Eigen::Vector3d::Ones();
  Eigen::Vector3d translate_ = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<Eigen::Vector3d> template_vertices_;
  const json* templates_ = nullptr;
};

void Reader::read_transform() {
  const auto it = root_.find("transform");
  if (it == root_.end()) return;
  if (!it->is_object()) throw InputError(name_ + ": \"transform\" is not an object");
  const auto s = it->find("scale");
  const auto t = it->find("translate");
  if (s == it->end() || t == it->end()) {
    throw InputError(name_ + ": \"transform\" needs \"scale\" and \"translate\"");
  }
  scale_ = number_triple(*s, name_ + ": \"transform\".scale");
  translate_ = number_triple(*t, name_ + ": \"transform\".translate");
  if ((scale_.array() == 0.0).any()) {
    throw InputError(name_ + ": \"transform\".scale has a zero component");
  }
}

void Reader::read_vertices() {
  const auto it = root_.find("vertices");
  if (it == root_.end() || !it->is_array()) {
    throw InputError(name_ + ": no \"vertices\" array (not a valid CityJSON file)");
  }
  vertices_.reserve(it->size());
  for (std::size_t i = 0; i < it->size(); ++i) {
    const json& v = (*it)[i];
    if (!v.is_array() || v.size() < 3 || !v[0].is_number() || !v[1].is_number() ||
        !v[2].is_number()) {
      throw InputError(name_ + ": \"vertices\"[" + std::to_string(i) +
                       "] is not an array of 3 numbers");
    }
    const Eigen::Vector3d raw(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
    const Eigen::Vector3d p = raw.cwiseProduct(scale_) + translate_;
    if (!p.allFinite()) {
      throw InputError(name_ + ": \"vertices\"[" + std::to_string(i) + "] is not finite");
    }
    vertices_.push_back(p);
  }
}

void Reader::read_templates() {
  const auto it = root_.find("geometry-templates");
  if (it == root_.end()) return;
  if (!it->is_object()) throw InputError(name_ + ": \"geometry-templates\" is not an object");
  const auto t = it->find("templates");
  const auto v = it->find("vertices-templates");
  if (t == it->end() || !t->is_array() || v == it->end() || !v->is_array()) {
    throw InputError(
        name_ + ": \"geometry-templates\" needs arrays \"templates\" and \"vertices-templates\"");
  }
  templates_ = &*t;
  template_vertices_.reserve(v->size());
  for (std::size_t i = 0; i < v->size(); ++i) {
    template_vertices_.push_back(
        number_triple((*v)[i], name_ + ": \"vertices-templates\"[" + std::to_string(i) + "]"));
  }
}

std::string Reader::read_crs(SourceModel& model) const {
  if (!options_.crs_override.empty()) return options_.crs_override;
  const auto md = root_.find("metadata");
  if (md == root_.end() || !md->is_object()) return "";
  std::string declared;
  if (const auto rs = md->find("referenceSystem"); rs != md->end() && rs->is_string()) {
    declared = rs->get<std::string>();
  } else if (const auto crs = md->find("crs");
             crs != md->end() && crs->is_object() && crs->contains("epsg")) {
    // CityJSON 0.x: "crs": {"epsg": 7415}
    const json& e = (*crs)["epsg"];
    if (e.is_number_integer()) declared = "EPSG:" + std::to_string(e.get<long long>());
  }
  if (declared.empty()) return "";
  std::string crs = detail::import_normalise_crs_name(declared);
  if (crs.empty()) {
    model.warnings.push_back(name_ + ": unrecognised \"referenceSystem\" \"" + declared +
                             "\"; give the CRS explicitly");
  }
  return crs;
}

// The Building at the top of an object's "parents" chain (the object itself if it has none).
std::string Reader::root_building(const std::string& id, const json& objects) const {
  std::string current = id;
  std::unordered_set<std::string> visited{current};
  for (;;) {
    const json& o = objects.at(current);
    const auto p = o.find("parents");
    if (p == o.end() || !p->is_array() || p->empty() || !(*p)[0].is_string()) return current;
    const std::string parent = (*p)[0].get<std::string>();
    const auto po = objects.find(parent);
    if (po == objects.end()) return parent;  // dangling: the id is all we know
    const auto pt = po->find("type");
    if (pt == po->end() || !pt->is_string() || !is_building_like(pt->get<std::string>())) {
      return current;
    }
    if (!visited.insert(parent).second) {
      throw InputError(name_ + ": CityObject \"" + id + "\": cycle in \"parents\"");
    }
    current = parent;
  }
}

void Reader::mesh_geometry(const json& g, const std::string& id, std::size_t gi,
                           Building& b) const {
  const std::string where = name_ + ": CityObject \"" + id + "\" geometry " + std::to_string(gi);
  const std::string type = g.value("type", std::string());

  // Vertex lookup: the file's vertices, or a template's vertices placed by the instance.
  const json* boundaries = nullptr;
  std::string geom_type = type;
  bool instance = false;
  Eigen::Matrix4d matrix = Eigen::Matrix4d::Identity();
  Eigen::Vector3d reference = Eigen::Vector3d::Zero();
  if (type == "GeometryInstance") {
    instance = true;
    const auto t = g.find("template");
    if (t == g.end() || !t->is_number_integer() || templates_ == nullptr ||
        t->get<long long>() < 0 ||
        static_cast<std::size_t>(t->get<long long>()) >= templates_->size()) {
      throw InputError(where + ": GeometryInstance refers to a missing geometry template");
    }
    const json& tmpl = (*templates_)[t->get<std::size_t>()];
    const auto bd = g.find("boundaries");
    if (bd == g.end() || !bd->is_array() || bd->empty() || !(*bd)[0].is_number_integer()) {
      throw InputError(where + ": GeometryInstance needs \"boundaries\": [reference vertex]");
    }
    const long long ref = (*bd)[0].get<long long>();
    if (ref < 0 || static_cast<std::size_t>(ref) >= vertices_.size()) {
      throw InputError(where + ": reference vertex index " + std::to_string(ref) +
                       " out of range (" + std::to_string(vertices_.size()) + " vertices)");
    }
    reference = vertices_[static_cast<std::size_t>(ref)];
    const auto m = g.find("transformationMatrix");
    if (m == g.end() || !m->is_array() || m->size() != 16) {
      throw InputError(where + ": \"transformationMatrix\" must have 16 numbers");
    }
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) {
        matrix(r, c) = finite_number((*m)[static_cast<std::size_t>(4 * r + c)],
                                     where + ": \"transformationMatrix\"");
      }
    }
    if (!tmpl.is_object()) throw InputError(where + ": geometry template is not an object");
    geom_type = tmpl.value("type", std::string());
    const auto tb = tmpl.find("boundaries");
    if (tb == tmpl.end()) throw InputError(where + ": geometry template has no boundaries");
    boundaries = &*tb;
  } else {
    const auto bd = g.find("boundaries");
    if (bd == g.end()) throw InputError(where + ": no \"boundaries\"");
    boundaries = &*bd;
  }

  auto vertex = [&](const json& index) -> Eigen::Vector3d {
    if (!index.is_number_integer()) throw InputError(where + ": vertex index is not an integer");
    const long long k = index.get<long long>();
    const auto& pool = instance ? template_vertices_ : vertices_;
    if (k < 0 || static_cast<std::size_t>(k) >= pool.size()) {
      throw InputError(where + ": vertex index " + std::to_string(k) + " out of range (" +
                       std::to_string(pool.size()) +
                       (instance ? " template vertices)" : " vertices)"));
    }
    const Eigen::Vector3d& v = pool[static_cast<std::size_t>(k)];
    if (!instance) return v;
    const Eigen::Vector4d q = matrix * Eigen::Vector4d(v.x(), v.y(), v.z(), 1.0);
    if (q.w() == 0.0) throw InputError(where + ": transformationMatrix maps a vertex to infinity");
    return q.head<3>() / q.w() + reference;
  };

  auto surface = [&](const json& s) {
    if (!s.is_array() || s.empty()) throw InputError(where + ": malformed surface");
    Ring outer;
    std::vector<Ring> holes;
    for (std::size_t r = 0; r < s.size(); ++r) {
      if (!s[r].is_array()) throw InputError(where + ": malformed ring");
      Ring ring;
      ring.reserve(s[r].size());
      for (const json& index : s[r]) ring.push_back(vertex(index));
      if (r == 0) {
        outer = std::move(ring);
      } else {
        holes.push_back(std::move(ring));
      }
    }
    triangulate_polygon(outer, holes, b.vertices, b.triangles);
  };
  auto shell = [&](const json& sh) {
    if (!sh.is_array()) throw InputError(where + ": malformed shell");
    for (const json& s : sh) surface(s);
  };
  auto solid = [&](const json& so) {
    if (!so.is_array()) throw InputError(where + ": malformed solid");
    for (const json& sh : so) shell(sh);
  };

  if (!boundaries->is_array()) throw InputError(where + ": \"boundaries\" is not an array");
  if (geom_type == "MultiSurface" || geom_type == "CompositeSurface") {
    shell(*boundaries);
  } else if (geom_type == "Solid") {
    solid(*boundaries);
  } else if (geom_type == "MultiSolid" || geom_type == "CompositeSolid") {
    for (const json& so : *boundaries) solid(so);
  } else {
    throw InputError(where + ": unsupported geometry type \"" + geom_type + "\"");
  }
}

SourceModel Reader::read() {
  SourceModel model;
  const std::string version = root_.contains("version") && root_["version"].is_string()
                                  ? root_["version"].get<std::string>()
                                  : std::string();
  model.format = version.empty() ? "CityJSON" : "CityJSON " + version;
  if (version.empty()) {
    model.warnings.push_back(name_ + ": no \"version\"; read as CityJSON 2.0");
  } else if (version.rfind("1.0", 0) != 0 && version.rfind("1.1", 0) != 0 &&
             version.rfind("2.0", 0) != 0) {
    model.warnings.push_back(name_ + ": CityJSON version " + version +
                             " is not one of 1.0, 1.1, 2.0; reading it as 2.0");
  }
  const auto objects_it = root_.find("CityObjects");
  if (objects_it == root_.end() || !objects_it->is_object()) {
    throw InputError(name_ + ": no \"CityObjects\" object (not a valid CityJSON file)");
  }
  const json& objects = *objects_it;

  read_transform();
  read_vertices();
  read_templates();
  model.crs = read_crs(model);

  // Surface geometry types this reader meshes; points and lines are skipped.
  auto meshable = [](const std::string& t) {
    return t == "MultiSurface" || t == "CompositeSurface" || t == "Solid" || t == "MultiSolid" ||
           t == "CompositeSolid" || t == "GeometryInstance";
  };

  std::set<std::string> roots;
  std::set<std::string> roots_emitted;
  std::set<double> lods_present;
  for (const auto& [id, o] : objects.items()) {
    if (!o.is_object()) throw InputError(name_ + ": CityObject \"" + id + "\" is not an object");
    const std::string type = o.value("type", std::string());
    if (!is_building_like(type)) continue;
    const std::string root_id = root_building(id, objects);
    roots.insert(root_id);

    const auto geoms = o.find("geometry");
    if (geoms == o.end() || !geoms->is_array() || geoms->empty()) continue;

    // Each geometry's LoD (an instance takes its template's).
    std::vector<std::pair<std::size_t, double>> candidates;
    for (std::size_t gi = 0; gi < geoms->size(); ++gi) {
      const json& g = (*geoms)[gi];
      if (!g.is_object()) {
        throw InputError(name_ + ": CityObject \"" + id + "\" geometry " + std::to_string(gi) +
                         " is not an object");
      }
      const std::string gt = g.value("type", std::string());
      if (!meshable(gt)) continue;
      std::optional<double> lod = lod_value(g);
      if (gt == "GeometryInstance" && templates_ != nullptr) {
        const auto t = g.find("template");
        if (t != g.end() && t->is_number_integer() && t->get<long long>() >= 0 &&
            static_cast<std::size_t>(t->get<long long>()) < templates_->size()) {
          lod = lod_value((*templates_)[t->get<std::size_t>()]);
        }
      }
      const double l = lod.value_or(0.0);
      lods_present.insert(l);
      if (options_.lod && static_cast<int>(std::floor(l)) != *options_.lod) continue;
      candidates.emplace_back(gi, l);
    }
    if (candidates.empty()) continue;
    double best = -std::numeric_limits<double>::infinity();
    for (const auto& c : candidates) best = std::max(best, c.second);

    Building b;
    b.id = id;
    if (root_id != id) b.parent_id = root_id;
    for (const auto& [gi, l] : candidates) {
      if (l == best) mesh_geometry((*geoms)[gi], id, gi, b);
    }
    if (b.triangles.empty()) continue;
    detail::import_weld_identical_vertices(b);

    if (const auto attrs = o.find("attributes"); attrs != o.end() && attrs->is_object()) {
      if (const auto h = attrs->find("measuredHeight"); h != attrs->end()) {
        if (h->is_number()) {
          b.height_m = h->get<double>();
        } else if (h->is_string()) {
          b.height_m = detail::import_parse_double(h->get<std::string>());
        }
      }
      if (const auto s = attrs->find("storeysAboveGround"); s != attrs->end()) {
        double v = std::numeric_limits<double>::quiet_NaN();
        if (s->is_number()) {
          v = s->get<double>();
        } else if (s->is_string()) {
          v = detail::import_parse_double(s->get<std::string>());
        }
        if (std::isfinite(v) && v >= 0 && v < 1e6) b.storeys = static_cast<int>(std::lround(v));
      }
    }
    roots_emitted.insert(root_id);
    model.buildings.push_back(std::move(b));
  }

  if (model.buildings.empty()) {
    if (roots.empty()) throw InputError(name_ + ": no buildings found");
    std::string lods;
    for (double l : lods_present) {
      std::string t = std::to_string(l);
      t.erase(t.find_last_not_of('0') + 1);
      if (!t.empty() && t.back() == '.') t.pop_back();
      lods += (lods.empty() ? "" : ", ") + t;
    }
    if (options_.lod) {
      throw InputError(name_ + ": no buildings found at LoD " + std::to_string(*options_.lod) +
                       " (LoDs present: " + (lods.empty() ? "none" : lods) + ")");
    }
    throw InputError(name_ + ": no buildings found with surface geometry");
  }
  const std::size_t skipped = roots.size() - roots_emitted.size();
  if (skipped > 0) {
    model.warnings.push_back(
        name_ + ": " + std::to_string(skipped) + " of " + std::to_string(roots.size()) +
        " buildings have no surface geometry" +
        (options_.lod ? " at LoD " + std::to_string(*options_.lod) : std::string()) +
        " and were skipped");
  }
  return model;
}

}  // namespace

SourceModel read_cityjson(const std::filesystem::path& file, const ImportOptions& options) {
  const std::string name = file.string();
  const std::string text = detail::import_read_whole_file(file);
  const std::size_t first = detail::import_first_content_byte(text);
  if (first >= text.size()) throw InputError(name + ": file is empty");
  if (text[first] == '<') {
    throw InputError(name + ": line 1: not a CityJSON file: it is XML (CityGML?)");
  }
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    const auto [line, column] = line_column(text, e.byte);
    throw InputError(name + ": line " + std::to_string(line) + ", column " +
                     std::to_string(column) + ": malformed JSON: " + parse_error_reason(e.what()));
  }
  if (!root.is_object())
    throw InputError(name + ": not a CityJSON file: top level is not an object");
  const auto type = root.find("type");
  if (type == root.end() || !type->is_string()) {
    throw InputError(name + ": not a CityJSON file: no \"type\": \"CityJSON\"");
  }
  if (type->get<std::string>() != "CityJSON") {
    throw InputError(name + ": not a CityJSON file: \"type\" is \"" + type->get<std::string>() +
                     "\"" +
                     (type->get<std::string>() == "CityJSONFeature"
                          ? " (CityJSON Text Sequences are not supported)"
                          : ""));
  }
  try {
    return Reader(name, root, options).read();
  } catch (const json::exception& e) {
    // A member of the wrong JSON type that the checks above did not anticipate.
    throw InputError(name + ": unexpected CityJSON structure: " + e.what());
  }
}

}  // namespace helio::mapping
