// Mesh export for viewers (glTF/GLB, PLY, OBJ through assimp) and the bundle's own PLY.
//
// Axes: meshes are given in local east-north-up metres (z up). glTF is y-up by its
// specification and OBJ is y-up by convention (Blender's and most viewers' default import),
// so .glb/.gltf/.obj are written as (x, z, -y); .ply keeps z up (MeshLab, Blender's PLY
// importer and CloudCompare read it as z-up). Reading an exported .glb/.gltf/.obj back with
// read_mesh(UpAxis::kY) gives the original coordinates again (to float precision).
//
// Attributes: glTF stores each mesh's attributes in its node's "extras" (assimp 5.2's glTF2
// exporter drops node metadata, so they are added to the JSON after export; assimp's importer
// reads them back as aiNode::mMetaData). OBJ and PLY cannot hold them, so when any mesh has
// attributes a sidecar
// "<file>.attributes.json" is written next to those files:
//   {"meshes": [{"name": "...", "attributes": {"key": value, ...}}, ...]}
// in the order of the meshes (the same order as the objects in the file).
//
// Every file is written under a temporary name in the target directory and renamed into place
// when complete, so a reader never sees a partial file.
#pragma once

#include "helio/mapping/city_model.hpp"

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace helio::mapping {

/// A value that both glTF extras and JSON can carry.
using MeshAttribute = std::variant<bool, std::int64_t, double, std::string>;

/// One named triangle mesh: one object (glTF node, OBJ group) in the exported file.
struct ExportMesh {
  std::string name;                       ///< Object name, e.g. a building id.
  std::vector<Eigen::Vector3d> vertices;  ///< Local ENU metres, z up.
  std::vector<TriangleIndices> triangles;
  /// Per-mesh attributes, e.g. building id, UTC time (ISO 8601), sun azimuth/elevation (deg).
  std::vector<std::pair<std::string, MeshAttribute>> attributes;
};

/// Where a glTF's local ENU frame is on the earth, written to asset.extras.georeference of
/// .glb/.gltf files (docs/gis.md): the CRS the model came from, the frame's origin, and the
/// ENU -> ECEF matrix (column-major, WGS 84 geocentric metres). The glTF's own coordinates are
/// y-up, (x, z, -y) of ENU (see Axes above), so ECEF = M * (x, -z, y, 1) of a glTF vertex.
struct GltfGeoreference {
  std::string crs;
  GeoPoint origin;
  std::array<double, 16> enu_to_ecef{};  ///< m[4 * col + row]
};

/// Extensions accepted by export_meshes / export_city_mesh, for messages: ".glb, .gltf, ...".
std::string supported_export_extensions();

/// Writes `meshes` to `out`, the format chosen by its extension (.glb, .gltf, .ply, .obj).
/// Meshes without triangles are left out of .glb/.gltf/.obj (and of their sidecar).
/// .ply is written as one mesh with a per-face uint "building" property (the mesh's index in
/// `meshes`); the others hold one object per mesh. Throws InputError for an unknown
/// extension (listing the supported ones), for an index out of range in a mesh, or when the
/// file cannot be written.
/// With `georeference`, .glb/.gltf carry it in asset.extras (other formats: ignored).
void export_meshes(const std::vector<ExportMesh>& meshes, const std::filesystem::path& out,
                   const GltfGeoreference* georeference = nullptr);

/// Writes a city mesh, split into one object per building named building_ids[b], to `out`
/// (format by extension as export_meshes). building_ids.size() must exceed every
/// mesh.triangle_building value (else InputError). Only used vertices are written per object.
void export_city_mesh(const CityMesh& mesh, const std::vector<std::string>& building_ids,
                      const std::filesystem::path& out,
                      const GltfGeoreference* georeference = nullptr);

/// Writes the bundle's mesh.ply: binary little-endian PLY, vertices as double x, y, z (local
/// ENU metres, exact round trip), faces as a uchar-counted uint index list plus a uint
/// "building" property (CityMesh::triangle_building).
void write_ply_mesh(const CityMesh& mesh, const std::filesystem::path& out);

/// Reads a file written by write_ply_mesh (also accepts float vertices and int indices).
/// Throws InputError naming the file for a bad header, a truncated body, a non-triangle face
/// or an index out of range.
CityMesh read_ply_mesh(const std::filesystem::path& file);

}  // namespace helio::mapping
