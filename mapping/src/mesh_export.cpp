// Mesh export through assimp's Exporter (scenes built by hand) and the bundle's binary PLY.
#include "helio/mapping/mesh_export.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"

#include <assimp/scene.h>
#include <assimp/Exporter.hpp>
#include <nlohmann/json.hpp>

#include <bit>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <memory>
#include <sstream>
#include <string_view>
#include <system_error>

namespace helio::mapping {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the PLY writer and reader copy little-endian numbers as they are in memory");

enum class Format { kGlb, kGltf, kPly, kObj };

Format format_of(const std::filesystem::path& out) {
  std::string ext = out.extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".glb") return Format::kGlb;
  if (ext == ".gltf") return Format::kGltf;
  if (ext == ".ply") return Format::kPly;
  if (ext == ".obj") return Format::kObj;
  throw InputError(out.string() + ": unsupported export format '" + ext +
                   "'; supported: " + supported_export_extensions());
}

void check_indices(const std::vector<Eigen::Vector3d>& vertices,
                   const std::vector<TriangleIndices>& triangles, const std::string& where) {
  for (const auto& t : triangles) {
    for (const auto i : t) {
      if (i >= vertices.size()) {
        throw InputError(where + ": triangle index " + std::to_string(i) + " out of range (" +
                         std::to_string(vertices.size()) + " vertices)");
      }
    }
  }
}

template <typename T>
void put(std::string& buf, T v) {
  char raw[sizeof(T)];
  std::memcpy(raw, &v, sizeof(T));
  buf.append(raw, sizeof(T));
}

nlohmann::json to_json(const MeshAttribute& a) {
  return std::visit([](const auto& v) { return nlohmann::json(v); }, a);
}

/// The assimp scene of the meshes (with triangles), y-up when `y_up`.
std::unique_ptr<aiScene> build_scene(const std::vector<const ExportMesh*>& meshes, bool y_up) {
  auto scene = std::make_unique<aiScene>();
  scene->mNumMaterials = 1;
  scene->mMaterials = new aiMaterial*[1];
  scene->mMaterials[0] = new aiMaterial();
  aiString material_name("default");
  scene->mMaterials[0]->AddProperty(&material_name, AI_MATKEY_NAME);

  const auto n = static_cast<unsigned>(meshes.size());
  scene->mRootNode = new aiNode("root");
  scene->mNumMeshes = n;
  scene->mMeshes = new aiMesh*[n];
  scene->mRootNode->mNumChildren = n;
  scene->mRootNode->mChildren = new aiNode*[n];
  for (unsigned i = 0; i < n; ++i) {
    const ExportMesh& src = *meshes[i];
    auto* m = new aiMesh();
    scene->mMeshes[i] = m;
    m->mName = aiString(src.name);
    m->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
    m->mMaterialIndex = 0;
    m->mNumVertices = static_cast<unsigned>(src.vertices.size());
    m->mVertices = new aiVector3D[m->mNumVertices];
    for (unsigned v = 0; v < m->mNumVertices; ++v) {
      const Eigen::Vector3d& p = src.vertices[v];
      m->mVertices[v] = y_up ? aiVector3D(static_cast<ai_real>(p.x()), static_cast<ai_real>(p.z()),
                                          static_cast<ai_real>(-p.y()))
                             : aiVector3D(static_cast<ai_real>(p.x()), static_cast<ai_real>(p.y()),
                                          static_cast<ai_real>(p.z()));
    }
    m->mNumFaces = static_cast<unsigned>(src.triangles.size());
    m->mFaces = new aiFace[m->mNumFaces];
    for (unsigned f = 0; f < m->mNumFaces; ++f) {
      m->mFaces[f].mNumIndices = 3;
      m->mFaces[f].mIndices = new unsigned[3];
      for (unsigned k = 0; k < 3; ++k) m->mFaces[f].mIndices[k] = src.triangles[f][k];
    }

    auto* node = new aiNode(src.name);
    node->mParent = scene->mRootNode;
    node->mNumMeshes = 1;
    node->mMeshes = new unsigned[1]{i};
    scene->mRootNode->mChildren[i] = node;
  }
  return scene;
}

/// Exports through assimp into a temporary sibling directory under the final file name (so
/// that side files such as a glTF .bin are referenced by their final names), then moves
/// every file written there into the target directory, each atomically.
void export_with_assimp(const aiScene& scene, const char* format_id,
                        const std::filesystem::path& out,
                        const std::function<void(const std::filesystem::path&)>& patch = {}) {
  const auto dir = out.has_parent_path() ? out.parent_path() : std::filesystem::path(".");
  if (!std::filesystem::is_directory(dir)) {
    throw InputError(out.string() + ": directory " + dir.string() + " does not exist");
  }
  const auto tmp_dir = temporary_sibling(out, "export");
  std::error_code ec;
  std::filesystem::create_directories(tmp_dir, ec);
  if (ec)
    throw InputError(out.string() + ": cannot create temporary directory " + tmp_dir.string());
  try {
    Assimp::Exporter exporter;
    const auto tmp_file = tmp_dir / out.filename();
    if (exporter.Export(&scene, format_id, tmp_file.string()) != aiReturn_SUCCESS) {
      throw InputError(out.string() + ": assimp export failed: " + exporter.GetErrorString());
    }
    if (patch) patch(tmp_file);
    for (const auto& entry : std::filesystem::directory_iterator(tmp_dir)) {
      write_file_atomically(dir / entry.path().filename(), [&](const std::filesystem::path& t) {
        std::filesystem::rename(entry.path(), t);
      });
    }
  } catch (...) {
    std::filesystem::remove_all(tmp_dir, ec);
    throw;
  }
  std::filesystem::remove_all(tmp_dir, ec);
}

/// asset.extras.georeference (docs/gis.md): the frame of the glTF's coordinates.
nlohmann::json georeference_json(const GltfGeoreference& g) {
  return {{"crs", g.crs},
          {"origin",
           {{"lat_deg", g.origin.lat_deg}, {"lon_deg", g.origin.lon_deg}, {"h_m", g.origin.h_m}}},
          {"frame",
           "local east-north-up metres (PROJ topocentric about origin, WGS 84); glTF "
           "coordinates are y-up: (x, y, z)_glTF = (east, up, -north)"},
          {"enu_to_ecef", g.enu_to_ecef},
          {"enu_to_ecef_layout", "4x4, column-major (m[4*col+row]), ECEF = M * (e, n, u, 1)"},
          {"height_datum",
           "origin h_m is the sources' height, taken as height above the WGS 84 "
           "ellipsoid (no geoid model offline)"}};
}

/// The node extras for the written meshes: node with "mesh": k gets meshes[k]'s attributes.
/// assimp 5.2's glTF2 exporter drops aiNode::mMetaData, so the JSON is patched after export.
void add_gltf_extras(nlohmann::json& gltf, const std::vector<const ExportMesh*>& meshes,
                     const GltfGeoreference* georeference) {
  if (georeference) gltf["asset"]["extras"]["georeference"] = georeference_json(*georeference);
  if (!gltf.contains("nodes")) return;
  for (auto& node : gltf["nodes"]) {
    if (!node.contains("mesh")) continue;
    const auto k = node["mesh"].get<std::size_t>();
    if (k >= meshes.size() || meshes[k]->attributes.empty()) continue;
    nlohmann::json extras = nlohmann::json::object();
    for (const auto& [key, value] : meshes[k]->attributes) extras[key] = to_json(value);
    node["extras"] = std::move(extras);
  }
}

std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_all(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  f.close();
  if (!f) throw InputError(p.string() + ": cannot write file");
}

/// Adds node extras to a .gltf (JSON) or .glb (binary container, glTF 2.0 spec section 4.4:
/// 12-byte header, then a JSON chunk padded with spaces to 4 bytes, then the BIN chunk).
void patch_gltf(const std::filesystem::path& file, bool binary,
                const std::vector<const ExportMesh*>& meshes,
                const GltfGeoreference* georeference) {
  const std::string bytes = read_all(file);
  if (!binary) {
    auto gltf = nlohmann::json::parse(bytes);
    add_gltf_extras(gltf, meshes, georeference);
    write_all(file, gltf.dump(1) + "\n");
    return;
  }
  auto u32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    std::memcpy(&v, bytes.data() + at, 4);
    return v;
  };
  constexpr std::uint32_t kJsonChunk = 0x4E4F534A;  // "JSON"
  if (bytes.size() < 20 || bytes.compare(0, 4, "glTF") != 0 || u32(12 + 4) != kJsonChunk ||
      20 + std::size_t{u32(12)} > bytes.size()) {
    throw InputError(file.string() + ": assimp wrote an unexpected GLB layout");
  }
  const std::size_t json_len = u32(12);
  auto gltf = nlohmann::json::parse(bytes.substr(20, json_len));
  add_gltf_extras(gltf, meshes, georeference);
  std::string json = gltf.dump();
  while (json.size() % 4 != 0) json.push_back(' ');
  const std::string rest = bytes.substr(20 + json_len);
  std::string out;
  out.reserve(20 + json.size() + rest.size());
  out.append(bytes, 0, 8);  // magic and version
  put(out, static_cast<std::uint32_t>(20 + json.size() + rest.size()));
  put(out, static_cast<std::uint32_t>(json.size()));
  put(out, kJsonChunk);
  out += json;
  out += rest;
  write_all(file, out);
}

void write_sidecar(const std::vector<const ExportMesh*>& meshes, const std::filesystem::path& out) {
  bool any = false;
  for (const auto* m : meshes) any = any || !m->attributes.empty();
  if (!any) return;
  nlohmann::json list = nlohmann::json::array();
  for (const auto* m : meshes) {
    nlohmann::json attrs = nlohmann::json::object();
    for (const auto& [k, v] : m->attributes) attrs[k] = to_json(v);
    list.push_back({{"name", m->name}, {"attributes", attrs}});
  }
  const nlohmann::json doc = {{"meshes", list}};
  write_bytes_atomically(std::filesystem::path(out.string() + ".attributes.json"),
                         doc.dump(1) + "\n");
}

std::string ply_bytes(const CityMesh& mesh) {
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\n"
         << "comment helio city mesh: local east-north-up metres, z up\n"
         << "element vertex " << mesh.vertices.size() << "\n"
         << "property double x\nproperty double y\nproperty double z\n"
         << "element face " << mesh.triangles.size() << "\n"
         << "property list uchar uint vertex_indices\nproperty uint building\nend_header\n";
  std::string buf = header.str();
  buf.reserve(buf.size() + mesh.vertices.size() * 24 + mesh.triangles.size() * 17);
  for (const auto& v : mesh.vertices) {
    put(buf, v.x());
    put(buf, v.y());
    put(buf, v.z());
  }
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    put(buf, static_cast<std::uint8_t>(3));
    for (const auto i : mesh.triangles[t]) put(buf, static_cast<std::uint32_t>(i));
    put(buf, static_cast<std::uint32_t>(mesh.triangle_building[t]));
  }
  return buf;
}

/// What the header of a bundle PLY promises.
struct PlyLayout {
  std::size_t vertices = 0, faces = 0;
  int vertex_size = 0;  ///< Bytes per coordinate: 4 (float) or 8 (double).
};

constexpr std::string_view kPlyEndHeader = "end_header\n";

/// What the header lines read so far have declared.
struct PlyHeaderState {
  PlyLayout layout;
  std::string element;
  int vertex_props = 0;
  bool have_faces = false, have_building = false, have_list = false;
};

bool is_int32_type(const std::string& t) {
  return t == "uint" || t == "int" || t == "uint32" || t == "int32";
}

/// One "property ..." line of the current element; `fail` throws naming the line.
template <class Fail>
void parse_ply_property(std::istringstream& ls, PlyHeaderState& st, const Fail& fail) {
  std::string type;
  ls >> type;
  if (st.element == "vertex") {
    std::string prop;
    ls >> prop;
    const int size = (type == "double" || type == "float64")  ? 8
                     : (type == "float" || type == "float32") ? 4
                                                              : 0;
    const char* expected[] = {"x", "y", "z"};
    if (size == 0 || st.vertex_props >= 3 || prop != expected[st.vertex_props] ||
        (st.layout.vertex_size != 0 && size != st.layout.vertex_size)) {
      fail("vertex properties must be x, y, z of one type, float or double");
    }
    st.layout.vertex_size = size;
    ++st.vertex_props;
  } else if (st.element == "face") {
    if (type == "list") {
      std::string count_type, index_type, prop;
      ls >> count_type >> index_type >> prop;
      if ((count_type != "uchar" && count_type != "uint8") || !is_int32_type(index_type) ||
          st.have_list || st.have_building) {
        fail("face list must be 'list uchar uint vertex_indices' and come first");
      }
      st.have_list = true;
    } else {
      std::string prop;
      ls >> prop;
      if (prop != "building" || !is_int32_type(type) || !st.have_list) {
        fail("unexpected face property '" + prop + "'");
      }
      st.have_building = true;
    }
  } else {
    fail("property outside an element");
  }
}

/// Parses the header text (before end_header) of a PLY written by write_ply_mesh.
PlyLayout parse_ply_header(const std::string& text, const std::string& name) {
  std::istringstream header(text);
  std::string line;
  int line_no = 0;
  auto fail = [&](const std::string& what) {
    throw InputError(name + ":" + std::to_string(line_no) + ": " + what);
  };
  PlyHeaderState st;
  while (std::getline(header, line)) {
    ++line_no;
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "ply" || word == "comment" || word == "obj_info" || word.empty()) continue;
    if (word == "format") {
      std::string fmt;
      ls >> fmt;
      if (fmt != "binary_little_endian") fail("only binary_little_endian PLY is supported");
    } else if (word == "element") {
      std::size_t count = 0;
      ls >> st.element >> count;
      if (!ls) fail("bad element line");
      if (st.element == "vertex") {
        st.layout.vertices = count;
      } else if (st.element == "face") {
        st.layout.faces = count;
        st.have_faces = true;
      } else {
        fail("unexpected element '" + st.element + "'");
      }
    } else if (word == "property") {
      parse_ply_property(ls, st, fail);
    } else {
      fail("unexpected header line '" + line + "'");
    }
  }
  if (st.vertex_props != 3 || !st.have_faces || !st.have_list || !st.have_building) {
    throw InputError(name + ": PLY header lacks vertex x/y/z or face vertex_indices/building");
  }
  return st.layout;
}

/// Reads the binary body from `body` on: vertices, then faces with their building index.
CityMesh read_ply_body(const std::string& data, std::size_t body, const PlyLayout& layout,
                       const std::string& name) {
  const std::size_t vbytes = static_cast<std::size_t>(layout.vertex_size) * 3;
  constexpr std::size_t fbytes = 1 + 3 * 4 + 4;
  // Overflow-safe: counts larger than the file are caught before the multiplication matters.
  if (layout.vertices > data.size() / vbytes || layout.faces > data.size() / fbytes ||
      data.size() - body != layout.vertices * vbytes + layout.faces * fbytes) {
    throw InputError(name + ": body is " + std::to_string(data.size() - body) +
                     " bytes, header promises " + std::to_string(layout.vertices) +
                     " vertices and " + std::to_string(layout.faces) +
                     " triangles (truncated or not triangles?)");
  }
  CityMesh mesh;
  mesh.vertices.reserve(layout.vertices);
  mesh.triangles.reserve(layout.faces);
  mesh.triangle_building.reserve(layout.faces);
  const char* p = data.data() + body;
  auto take = [&p](auto& v) {
    std::memcpy(&v, p, sizeof(v));
    p += sizeof(v);
  };
  for (std::size_t i = 0; i < layout.vertices; ++i) {
    Eigen::Vector3d v;
    for (int k = 0; k < 3; ++k) {
      if (layout.vertex_size == 8) {
        double d;
        take(d);
        v[k] = d;
      } else {
        float f;
        take(f);
        v[k] = f;
      }
    }
    mesh.vertices.push_back(v);
  }
  for (std::size_t t = 0; t < layout.faces; ++t) {
    std::uint8_t count;
    take(count);
    if (count != 3) {
      throw InputError(name + ": face " + std::to_string(t) + " has " + std::to_string(count) +
                       " vertices, expected 3");
    }
    TriangleIndices tri{};
    for (auto& i : tri) {
      take(i);
      if (i >= layout.vertices) {
        throw InputError(name + ": face " + std::to_string(t) + " refers to vertex " +
                         std::to_string(i) + " of " + std::to_string(layout.vertices));
      }
    }
    std::uint32_t building;
    take(building);
    mesh.triangles.push_back(tri);
    mesh.triangle_building.push_back(building);
  }
  return mesh;
}

}  // namespace

std::string supported_export_extensions() { return ".glb, .gltf, .ply, .obj"; }

void export_meshes(const std::vector<ExportMesh>& meshes, const std::filesystem::path& out,
                   const GltfGeoreference* georeference) {
  const Format format = format_of(out);
  std::vector<const ExportMesh*> written;
  for (const auto& m : meshes) {
    check_indices(m.vertices, m.triangles, out.string() + ": mesh '" + m.name + "'");
    if (!m.triangles.empty()) written.push_back(&m);
  }

  if (format == Format::kPly) {
    CityMesh merged;
    for (std::size_t i = 0; i < meshes.size(); ++i) {
      const auto base = static_cast<std::uint32_t>(merged.vertices.size());
      merged.vertices.insert(merged.vertices.end(), meshes[i].vertices.begin(),
                             meshes[i].vertices.end());
      for (const auto& t : meshes[i].triangles) {
        merged.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
        merged.triangle_building.push_back(static_cast<std::uint32_t>(i));
      }
    }
    write_ply_mesh(merged, out);
    std::vector<const ExportMesh*> all;
    for (const auto& m : meshes) all.push_back(&m);
    write_sidecar(all, out);
    return;
  }

  bool any_attributes = false;
  for (const auto* m : written) any_attributes = any_attributes || !m->attributes.empty();
  const auto scene = build_scene(written, /*y_up=*/true);
  switch (format) {
    case Format::kGlb:
    case Format::kGltf: {
      const bool binary = format == Format::kGlb;
      std::function<void(const std::filesystem::path&)> patch;
      if (any_attributes || georeference) {
        patch = [&](const std::filesystem::path& f) {
          patch_gltf(f, binary, written, georeference);
        };
      }
      export_with_assimp(*scene, binary ? "glb2" : "gltf2", out, patch);
      break;
    }
    default:
      // "objnomtl": one file, no .mtl beside it (there are no materials to describe).
      export_with_assimp(*scene, "objnomtl", out);
      write_sidecar(written, out);
      break;
  }
}

void export_city_mesh(const CityMesh& mesh, const std::vector<std::string>& building_ids,
                      const std::filesystem::path& out, const GltfGeoreference* georeference) {
  format_of(out);  // fail on the extension before any work
  check_indices(mesh.vertices, mesh.triangles, out.string());
  if (mesh.triangle_building.size() != mesh.triangles.size()) {
    throw InputError(out.string() + ": city mesh has " + std::to_string(mesh.triangles.size()) +
                     " triangles but " + std::to_string(mesh.triangle_building.size()) +
                     " building tags");
  }
  std::vector<ExportMesh> meshes(building_ids.size());
  for (std::size_t b = 0; b < building_ids.size(); ++b) meshes[b].name = building_ids[b];
  constexpr auto kUnset = std::numeric_limits<std::uint32_t>::max();
  // Per building, only the vertices its triangles use, renumbered in first-use order.
  std::vector<std::uint32_t> local(mesh.vertices.size(), kUnset);
  std::vector<std::uint32_t> touched;
  std::vector<std::vector<std::size_t>> tris_of(building_ids.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto b = mesh.triangle_building[t];
    if (b >= building_ids.size()) {
      throw InputError(out.string() + ": triangle " + std::to_string(t) + " has building " +
                       std::to_string(b) + " but only " + std::to_string(building_ids.size()) +
                       " ids were given");
    }
    tris_of[b].push_back(t);
  }
  for (std::size_t b = 0; b < building_ids.size(); ++b) {
    ExportMesh& em = meshes[b];
    for (const auto t : tris_of[b]) {
      TriangleIndices tri{};
      for (std::size_t k = 0; k < 3; ++k) {
        const auto g = mesh.triangles[t][k];
        if (local[g] == kUnset) {
          local[g] = static_cast<std::uint32_t>(em.vertices.size());
          em.vertices.push_back(mesh.vertices[g]);
          touched.push_back(g);
        }
        tri[k] = local[g];
      }
      em.triangles.push_back(tri);
    }
    for (const auto g : touched) local[g] = kUnset;
    touched.clear();
  }
  export_meshes(meshes, out, georeference);
}

void write_ply_mesh(const CityMesh& mesh, const std::filesystem::path& out) {
  check_indices(mesh.vertices, mesh.triangles, out.string());
  if (mesh.triangle_building.size() != mesh.triangles.size()) {
    throw InputError(out.string() + ": city mesh has " + std::to_string(mesh.triangles.size()) +
                     " triangles but " + std::to_string(mesh.triangle_building.size()) +
                     " building tags");
  }
  write_bytes_atomically(out, ply_bytes(mesh));
}

CityMesh read_ply_mesh(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(name + ": cannot open file");
  const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (data.empty()) throw InputError(name + ": file is empty");
  const auto end = data.find(kPlyEndHeader);
  if (data.rfind("ply\n", 0) != 0 || end == std::string::npos) {
    throw InputError(name + ": not a PLY file (no 'ply' magic or no end_header)");
  }
  const PlyLayout layout = parse_ply_header(data.substr(0, end), name);
  return read_ply_body(data, end + kPlyEndHeader.size(), layout, name);
}

}  // namespace helio::mapping
