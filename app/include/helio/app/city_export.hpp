// A whole city as one mesh for viewers: every building once, in one frame (docs/city.md,
// "Exporting a city").
#pragma once

#include "helio/mapping/city.hpp"
#include "helio/mapping/mesh_export.hpp"

#include <filesystem>
#include <string>
#include <vector>

namespace helio::app {

/// The buildings of a city moved into the frame of one of its tiles.
struct CityExport {
  std::string frame_tile;                   ///< Id of the tile whose frame the vertices are in.
  mapping::GeoPoint origin;                 ///< That frame's origin.
  std::vector<mapping::ExportMesh> meshes;  ///< One per building mesh, each once.
  std::size_t tiles = 0;                    ///< Tiles read.
};

/// The tile whose square's centre is nearest the centre of the city's extent (ties: the first
/// in the manifest). Throws InputError for a city without tiles.
std::string central_tile(const mapping::CityManifest& city);

/// Every building mesh of the city, taken from the tile that owns it (copies that reach into
/// neighbour tiles are left out), moved exactly (mapping::LocalFrame::transform_to) into the
/// frame of `frame_tile` (empty: central_tile). Each mesh is named by its building id and has
/// the attribute "tile" (its owner). Reads geometry only, one tile at a time. Throws
/// InputError for an unknown tile id or a tile bundle that cannot be read.
CityExport city_export_meshes(const std::filesystem::path& city_dir,
                              const std::string& frame_tile = {});

}  // namespace helio::app
