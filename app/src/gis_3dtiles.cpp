// 3D Tiles 1.1 (OGC 22-025r4): tileset.json with a root ENU -> ECEF transform and one glTF 2.0
// binary (GLB) content per tile. Per-building metadata the 1.1 way: EXT_mesh_features gives
// every vertex its building's feature id (_FEATURE_ID_0), EXT_structural_metadata holds the
// property table of the buildings (one row per feature id). The GLB is laid out here (glTF 2.0
// section 4.4) because assimp 5.2 cannot write either extension.
#include "helio/app/gis.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <map>

namespace helio::app {
namespace {

using nlohmann::json;

constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr int kFloat = 5126, kUnsignedInt = 5125;
constexpr double kFloatNoData = -9999.0;  // property value of a building without the attribute
constexpr std::int64_t kIntNoData = -1;

/// The BIN chunk being filled and the glTF's bufferViews describing it.
struct Bin {
  std::string bytes;
  json views = json::array();

  template <typename T>
  std::size_t add(const std::vector<T>& data, int target = 0) {
    while (bytes.size() % 8 != 0) bytes.push_back('\0');  // metadata needs 8-byte alignment
    json v = {{"buffer", 0}, {"byteOffset", bytes.size()}, {"byteLength", data.size() * sizeof(T)}};
    if (target) v["target"] = target;
    bytes.append(reinterpret_cast<const char*>(data.data()), data.size() * sizeof(T));
    views.push_back(v);
    return views.size() - 1;
  }
  std::size_t add_string(const std::string& s) {
    return add(std::vector<char>(s.begin(), s.end()));
  }
};

enum class Kind { kString, kFloat64, kInt64 };

Kind kind_of(const mapping::MeshAttribute& a) {
  if (std::holds_alternative<std::string>(a)) return Kind::kString;
  if (std::holds_alternative<double>(a)) return Kind::kFloat64;
  return Kind::kInt64;  // int64 and bool
}

/// The building class: every attribute key met, in order of first appearance, with its kind.
std::vector<std::pair<std::string, Kind>> class_properties(const TilesetTile& tile) {
  std::vector<std::pair<std::string, Kind>> props = {{"building_id", Kind::kString}};
  std::map<std::string, bool> seen = {{"building_id", true}};
  for (const auto& m : tile.meshes)
    for (const auto& [key, value] : m.attributes)
      if (seen.emplace(key, true).second) props.emplace_back(key, kind_of(value));
  return props;
}

const mapping::MeshAttribute* find_attribute(const mapping::ExportMesh& m, const std::string& key) {
  for (const auto& [k, v] : m.attributes)
    if (k == key) return &v;
  return nullptr;
}

/// One property column of the table into the BIN chunk; its schema entry and table entry.
std::pair<json, json> property_column(const std::vector<mapping::ExportMesh>& meshes,
                                      const std::string& key, Kind kind, Bin& bin) {
  bool missing = false;
  if (kind == Kind::kString) {
    std::string values;
    std::vector<std::uint32_t> offsets{0};
    for (const auto& m : meshes) {
      const auto* a = find_attribute(m, key);
      const std::string* s = a ? std::get_if<std::string>(a) : nullptr;
      values += key == "building_id" ? m.name : (s ? *s : "");
      missing = missing || (key != "building_id" && !s);
      offsets.push_back(static_cast<std::uint32_t>(values.size()));
    }
    json def = {{"type", "STRING"}};
    if (missing) def["noData"] = "";
    json col = {{"values", bin.add_string(values)},
                {"stringOffsets", bin.add(offsets)},
                {"stringOffsetType", "UINT32"}};
    return {def, col};
  }
  if (kind == Kind::kFloat64) {
    std::vector<double> values;
    for (const auto& m : meshes) {
      const auto* a = find_attribute(m, key);
      const double* d = a ? std::get_if<double>(a) : nullptr;
      const bool ok = d && std::isfinite(*d);
      missing = missing || !ok;
      values.push_back(ok ? *d : kFloatNoData);
    }
    json def = {{"type", "SCALAR"}, {"componentType", "FLOAT64"}};
    if (missing) def["noData"] = kFloatNoData;
    return {def, json{{"values", bin.add(values)}}};
  }
  std::vector<std::int64_t> values;
  for (const auto& m : meshes) {
    const auto* a = find_attribute(m, key);
    std::int64_t v = kIntNoData;
    if (a && std::holds_alternative<std::int64_t>(*a)) v = std::get<std::int64_t>(*a);
    if (a && std::holds_alternative<bool>(*a)) v = std::get<bool>(*a) ? 1 : 0;
    missing = missing || !a;
    values.push_back(v);
  }
  json def = {{"type", "SCALAR"}, {"componentType", "INT64"}};
  if (missing) def["noData"] = kIntNoData;
  return {def, json{{"values", bin.add(values)}}};
}

/// The tile's meshes as one primitive: positions glTF y-up (x, z, -y), a feature id per
/// vertex (the mesh's row in the property table), 32-bit indices. Returns the ENU box.
Eigen::AlignedBox3d add_geometry(const TilesetTile& tile, Bin& bin, json& gltf) {
  std::vector<float> pos, fid;
  std::vector<std::uint32_t> idx;
  Eigen::AlignedBox3f box_gltf;
  Eigen::AlignedBox3d box;
  for (std::size_t b = 0; b < tile.meshes.size(); ++b) {
    const auto& m = tile.meshes[b];
    const auto base = static_cast<std::uint32_t>(fid.size());
    for (const auto& v : m.vertices) {
      const Eigen::Vector3f g(float(v.x()), float(v.z()), float(-v.y()));
      pos.insert(pos.end(), {g.x(), g.y(), g.z()});
      fid.push_back(float(b));  // exact: feature counts stay far below 2^24
      box_gltf.extend(g);
      box.extend(v);
    }
    for (const auto& t : m.triangles)
      idx.insert(idx.end(), {base + t[0], base + t[1], base + t[2]});
  }
  const std::size_t n = fid.size();
  auto vmin = [](const Eigen::Vector3f& v) { return json::array({v.x(), v.y(), v.z()}); };
  gltf["accessors"] = json::array({{{"bufferView", bin.add(pos, kArrayBuffer)},
                                    {"componentType", kFloat},
                                    {"count", n},
                                    {"type", "VEC3"},
                                    {"min", vmin(box_gltf.min())},
                                    {"max", vmin(box_gltf.max())}},
                                   {{"bufferView", bin.add(fid, kArrayBuffer)},
                                    {"componentType", kFloat},
                                    {"count", n},
                                    {"type", "SCALAR"}},
                                   {{"bufferView", bin.add(idx, kElementArrayBuffer)},
                                    {"componentType", kUnsignedInt},
                                    {"count", idx.size()},
                                    {"type", "SCALAR"}}});
  json features = {{"featureCount", tile.meshes.size()}, {"attribute", 0}, {"propertyTable", 0}};
  json primitive = {{"attributes", {{"POSITION", 0}, {"_FEATURE_ID_0", 1}}},
                    {"indices", 2},
                    {"mode", 4},
                    {"material", 0},
                    {"extensions", {{"EXT_mesh_features", {{"featureIds", {features}}}}}}};
  gltf["meshes"] = json::array({{{"name", tile.id}, {"primitives", {primitive}}}});
  return box;
}

std::string glb_bytes(const json& gltf, std::string bin) {
  std::string js = gltf.dump();
  while (js.size() % 4 != 0) js.push_back(' ');
  while (bin.size() % 4 != 0) bin.push_back('\0');
  std::string out;
  auto u32 = [&](std::uint32_t v) {
    char raw[4];
    std::memcpy(raw, &v, 4);
    out.append(raw, 4);
  };
  out += "glTF";
  u32(2);
  u32(static_cast<std::uint32_t>(12 + 8 + js.size() + 8 + bin.size()));
  u32(static_cast<std::uint32_t>(js.size()));
  u32(0x4E4F534A);  // JSON
  out += js;
  u32(static_cast<std::uint32_t>(bin.size()));
  u32(0x004E4942);  // BIN
  out += bin;
  return out;
}

/// The tile's GLB; `box` gets its ENU bounding box.
std::string tile_glb(const TilesetTile& tile, const mapping::GltfGeoreference& geo,
                     Eigen::AlignedBox3d& box) {
  Bin bin;
  json gltf = {
      {"asset",
       {{"version", "2.0"},
        {"generator", "helio"},
        {"extras",
         {{"georeference",
           {{"crs", geo.crs},
            {"origin",
             {{"lat_deg", geo.origin.lat_deg},
              {"lon_deg", geo.origin.lon_deg},
              {"h_m", geo.origin.h_m}}},
            {"enu_to_ecef", geo.enu_to_ecef},
            {"frame", "the tileset root's ENU frame, glTF y-up: (x, y, z)_glTF = (e, u, -n)"}}}}}}},
      {"extensionsUsed", {"EXT_mesh_features", "EXT_structural_metadata"}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", tile.id}}}},
      {"materials",
       {{{"pbrMetallicRoughness",
          {{"baseColorFactor", {0.8, 0.78, 0.75, 1.0}},
           {"metallicFactor", 0.0},
           {"roughnessFactor", 1.0}}},
         {"doubleSided", true}}}}};
  box = add_geometry(tile, bin, gltf);
  json schema_props = json::object(), table_props = json::object();
  for (const auto& [key, kind] : class_properties(tile)) {
    auto [def, col] = property_column(tile.meshes, key, kind, bin);
    schema_props[key] = def;
    table_props[key] = col;
  }
  gltf["extensions"]["EXT_structural_metadata"] = {
      {"schema",
       {{"id", "helio_buildings"}, {"classes", {{"building", {{"properties", schema_props}}}}}}},
      {"propertyTables",
       {{{"class", "building"}, {"count", tile.meshes.size()}, {"properties", table_props}}}}};
  gltf["bufferViews"] = bin.views;
  gltf["buffers"] = {{{"byteLength", (bin.bytes.size() + 3) / 4 * 4}}};
  return glb_bytes(gltf, bin.bytes);
}

json box_volume(const Eigen::AlignedBox3d& b) {
  const Eigen::Vector3d c = b.center(), h = (b.max() - b.min()) / 2;
  return {{"box", {c.x(), c.y(), c.z(), h.x(), 0, 0, 0, h.y(), 0, 0, 0, h.z()}}};
}

void check_target(const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  const auto parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
  if (!fs::is_directory(parent)) {
    throw InputError(dir.string() + ": directory " + parent.string() + " does not exist");
  }
  if (fs::exists(dir) &&
      !(fs::is_directory(dir) && (fs::is_empty(dir) || fs::exists(dir / "tileset.json")))) {
    throw InputError(dir.string() +
                     ": exists and is not a tileset directory (no tileset.json); not replaced");
  }
}

}  // namespace

TilesetSummary write_tileset(const std::filesystem::path& dir, const std::string& crs,
                             const mapping::GeoPoint& origin,
                             const std::vector<TilesetTile>& tiles) {
  check_target(dir);
  const mapping::GltfGeoreference geo = gltf_georeference(crs, origin);
  TilesetSummary summary;
  json children = json::array();
  Eigen::AlignedBox3d all;
  std::vector<std::pair<std::string, std::string>> files;
  for (const auto& tile : tiles) {
    std::size_t triangles = 0;
    for (const auto& m : tile.meshes) triangles += m.triangles.size();
    if (triangles == 0) continue;  // a tile without buildings has no content
    Eigen::AlignedBox3d box;
    files.emplace_back("tiles/" + tile.id + ".glb", tile_glb(tile, geo, box));
    all.extend(box);
    children.push_back({{"boundingVolume", box_volume(box)},
                        {"geometricError", 0.0},
                        {"content", {{"uri", files.back().first}}}});
    ++summary.tiles;
    summary.buildings += tile.meshes.size();
    summary.triangles += triangles;
  }
  if (files.empty()) throw InputError(dir.string() + ": no building with triangles to write");
  // Leaves are the full-detail meshes (error 0); the root, drawn as nothing, errs by its size.
  const double root_error = (all.max() - all.min()).norm();
  const json tileset = {
      {"asset", {{"version", "1.1"}, {"generator", "helio"}}},
      {"geometricError", root_error},
      {"extras",
       {{"crs", crs},
        {"origin",
         {{"lat_deg", origin.lat_deg}, {"lon_deg", origin.lon_deg}, {"h_m", origin.h_m}}}}},
      {"root",
       {{"transform", geo.enu_to_ecef},
        {"boundingVolume", box_volume(all)},
        {"geometricError", root_error},
        {"refine", "ADD"},
        {"children", children}}}};
  write_directory_atomically(dir, [&](const std::filesystem::path& tmp) {
    std::filesystem::create_directories(tmp / "tiles");
    for (const auto& [name, bytes] : files) write_bytes_atomically(tmp / name, bytes);
    write_bytes_atomically(tmp / "tileset.json", tileset.dump(1) + "\n");
  });
  return summary;
}

std::vector<mapping::ExportMesh> bundle_tileset_meshes(const mapping::CityBundle& bundle) {
  const auto& mesh = bundle.mesh;
  std::vector<mapping::ExportMesh> out(bundle.buildings.size());
  std::vector<std::uint32_t> local(mesh.vertices.size(), std::numeric_limits<std::uint32_t>::max());
  std::vector<std::vector<std::size_t>> tris(bundle.buildings.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (mesh.triangle_building[t] < tris.size()) tris[mesh.triangle_building[t]].push_back(t);
  }
  for (std::size_t b = 0; b < out.size(); ++b) {
    auto& m = out[b];
    m.name = bundle.buildings[b].id;
    std::vector<std::uint32_t> touched;
    for (const auto t : tris[b]) {
      mapping::TriangleIndices tri{};
      for (int k = 0; k < 3; ++k) {
        const auto g = mesh.triangles[t][std::size_t(k)];
        if (local[g] == std::numeric_limits<std::uint32_t>::max()) {
          local[g] = static_cast<std::uint32_t>(m.vertices.size());
          m.vertices.push_back(mesh.vertices[g]);
          touched.push_back(g);
        }
        tri[std::size_t(k)] = local[g];
      }
      m.triangles.push_back(tri);
    }
    for (const auto g : touched) local[g] = std::numeric_limits<std::uint32_t>::max();
  }
  for (std::size_t b = 0; b < out.size(); ++b) {
    auto& m = out[b];
    const auto& src = bundle.buildings[b];
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const auto& v : m.vertices) lo = std::min(lo, v.z()), hi = std::max(hi, v.z());
    m.attributes.emplace_back(
        "height_m", m.vertices.empty() ? std::numeric_limits<double>::quiet_NaN() : hi - lo);
    if (!src.parent_id.empty()) m.attributes.emplace_back("parent_id", src.parent_id);
    if (std::isfinite(src.height_m)) m.attributes.emplace_back("source_height_m", src.height_m);
    if (src.storeys >= 0) m.attributes.emplace_back("storeys", std::int64_t{src.storeys});
  }
  return out;
}

}  // namespace helio::app
