// Importer for any mesh format assimp reads (OBJ, glTF/GLB, PLY, STL, FBX, COLLADA, OFF, ...).
//
// Every (node, mesh) pair of the scene graph becomes one Building, with the node's world
// transform applied, so a mesh instanced by two nodes gives two buildings. Mesh files carry no
// georeference: either the user names the CRS the vertices are in (options.crs_override; the
// model's crs is that code) or gives the geographic position of the mesh's (0, 0, 0)
// (options.origin; the vertices are local east-north-up metres about it and the model's crs
// is the marker "LOCAL", which georeferencing treats as "already local about options.origin").
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"

#include <assimp/importerdesc.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>

#include <set>
#include <system_error>

namespace helio::mapping {
namespace {

struct Walker {
  const aiScene& scene;
  UpAxis up;
  SourceModel& model;
  std::set<std::string> used_ids;
  std::size_t next_mesh = 0;

  std::string unique_id(std::string wanted) {
    const std::string fallback = "mesh" + std::to_string(next_mesh);
    if (wanted.empty() || used_ids.count(wanted)) wanted = fallback;
    for (int k = 1; used_ids.count(wanted); ++k) wanted = fallback + "_" + std::to_string(k);
    used_ids.insert(wanted);
    return wanted;
  }

  void visit(const aiNode& node, const aiMatrix4x4& parent) {
    const aiMatrix4x4 world = parent * node.mTransformation;
    for (unsigned k = 0; k < node.mNumMeshes; ++k) {
      const aiMesh& mesh = *scene.mMeshes[node.mMeshes[k]];
      // A node holding one mesh names the building; several meshes take their own names.
      std::string wanted = node.mNumMeshes == 1 ? node.mName.C_Str() : mesh.mName.C_Str();
      if (wanted.empty()) wanted = mesh.mName.C_Str();
      Building b;
      b.id = unique_id(wanted);
      ++next_mesh;
      b.vertices.reserve(mesh.mNumVertices);
      for (unsigned i = 0; i < mesh.mNumVertices; ++i) {
        const aiVector3D p = world * mesh.mVertices[i];
        if (up == UpAxis::kY) {
          b.vertices.emplace_back(p.x, -p.z, p.y);  // y-up to z-up, right-handed
        } else {
          b.vertices.emplace_back(p.x, p.y, p.z);
        }
      }
      for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
        const aiFace& face = mesh.mFaces[f];
        if (face.mNumIndices != 3) continue;  // points and lines carry no surface
        b.triangles.push_back({face.mIndices[0], face.mIndices[1], face.mIndices[2]});
      }
      if (b.triangles.empty()) continue;  // a point cloud or line set, not a building
      model.buildings.push_back(std::move(b));
    }
    for (unsigned c = 0; c < node.mNumChildren; ++c) visit(*node.mChildren[c], world);
  }
};

}  // namespace

SourceModel read_mesh(const std::filesystem::path& file, const ImportOptions& options) {
  const std::string name = file.string();
  std::error_code ec;
  const auto size = std::filesystem::file_size(file, ec);
  if (ec) throw InputError(name + ": cannot read file (" + ec.message() + ")");
  if (size == 0) throw InputError(name + ": file is empty");

  SourceModel model;
  if (!options.crs_override.empty()) {
    model.crs = options.crs_override;
  } else if (options.origin) {
    model.crs = "LOCAL";
  } else {
    throw CrsError(name +
                   ": a mesh file has no georeference; give its CRS (--crs EPSG:N) or "
                   "the latitude/longitude of its origin (--origin)");
  }

  Assimp::Importer importer;
  // Points and lines are dropped by SortByPType so that only triangles remain.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene =
      importer.ReadFile(name, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                  aiProcess_SortByPType | aiProcess_ValidateDataStructure);
  if (scene == nullptr) {
    throw InputError(name + ": " + importer.GetErrorString());
  }
  if ((scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) != 0 || scene->mRootNode == nullptr) {
    throw InputError(name + ": incomplete scene (no geometry or truncated file)");
  }

  const std::size_t format_index = importer.GetImporterIndex(file.extension().string().c_str());
  const aiImporterDesc* desc = importer.GetImporterInfo(format_index);
  model.format = desc != nullptr ? std::string(desc->mName) : "mesh (assimp)";

  Walker walker{*scene, options.up_axis, model, {}, 0};
  walker.visit(*scene->mRootNode, aiMatrix4x4{});
  for (const auto& b : model.buildings) {
    for (const auto& v : b.vertices) {
      if (!v.allFinite()) {
        throw InputError(name + ": " + b.id + ": vertex with a non-finite coordinate");
      }
    }
  }
  if (model.buildings.empty()) {
    throw InputError(name + ": no triangles in the file (empty or truncated?)");
  }
  return model;
}

}  // namespace helio::mapping
