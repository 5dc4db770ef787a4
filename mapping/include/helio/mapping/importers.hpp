// Importers: one reader per family of formats, each filling a SourceModel.
//
// Every reader throws helio::InputError naming the file (and the line where the parser gives
// it) for empty, truncated or malformed input, and never returns a partial model.
#pragma once

#include "helio/mapping/city_model.hpp"

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace helio::mapping {

/// CityGML 1.0 / 2.0 through libcitygml: LoD1/LoD2 Buildings and BuildingParts.
/// CRS taken from the envelopes' srsName (libcitygml 2.4.3 leaves the model SRS empty).
SourceModel read_citygml(const std::filesystem::path& file, const ImportOptions& options);

/// CityJSON 1.0 / 1.1 / 2.0: transform, Solid / MultiSolid / CompositeSolid, MultiSurface and
/// CompositeSurface, geometry templates, BuildingPart under its parent, referenceSystem.
SourceModel read_cityjson(const std::filesystem::path& file, const ImportOptions& options);

/// OpenStreetMap XML / PBF through libosmium: building ways and multipolygon relations
/// extruded from their footprints. Vertices are (lon, lat, h) with crs "OGC:CRS84".
SourceModel read_osm(const std::filesystem::path& file, const ImportOptions& options);

/// read_osm streamed: the file is read in blocks, never whole, and each building (the same
/// ones read_osm builds, in the same order) is handed to `take` as it is assembled; only the
/// node locations (16 bytes a node) and the open multipolygons are kept. `wanted` (null: all)
/// picks buildings by id ("w123", "r45") before they are extruded. `header`, if given,
/// receives read_osm's format, CRS and warnings (its buildings are left alone). Returns false,
/// after handing over some buildings perhaps, when the file is not sorted by type and id (JOSM
/// files): read it with read_osm then.
bool stream_osm(const std::filesystem::path& file, const ImportOptions& options,
                const std::function<bool(const std::string& id)>& wanted,
                const std::function<void(Building&&)>& take, SourceModel* header);

/// Any mesh format assimp reads; each mesh (or node) becomes one building. Georeferenced by
/// options.crs_override (vertices in that CRS) or options.origin (vertices local ENU metres).
SourceModel read_mesh(const std::filesystem::path& file, const ImportOptions& options);

/// Chooses the reader by content and extension; throws InputError listing supported formats.
SourceModel read_city_file(const std::filesystem::path& file, const ImportOptions& options);

/// Human-readable list of supported inputs, for error messages and --help.
std::string supported_formats_text();

}  // namespace helio::mapping
