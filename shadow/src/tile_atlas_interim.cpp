// INTERIM stand-in for shadow::gather_halo_mesh until the halo is merged (the lead removes
// this file at merge): the tile's own mesh only, no buildings of other tiles.
#include "helio/shadow/city_atlas.hpp"

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/errors.hpp"

namespace helio::shadow {

mapping::CityMesh gather_halo_mesh(const std::filesystem::path& city_dir,
                                   const mapping::CityManifest& city, const std::string& tile_id,
                                   const Eigen::Vector3d& /*sun_enu*/, double /*halo_cap_m*/) {
  for (const auto& tile : city.tiles)
    if (tile.id == tile_id) return mapping::load_bundle(city_dir / tile.file).mesh;
  throw InputError(city_dir.string() + ": city has no tile " + tile_id);
}

}  // namespace helio::shadow
