// What `helio serve` and `helio query BUNDLE` serve: a city bundle, its optional shadow atlas,
// the in-process shadow::LocalEnvironment over them, and the extras of the protocol.
#pragma once

#include "helio/mapping/bundle.hpp"
#include "helio/server/protocol.hpp"
#include "helio/shadow/local_environment.hpp"

#include <filesystem>
#include <memory>

namespace helio::server {

/// How a bundle is opened for serving.
struct CityOptions {
  std::filesystem::path atlas;    ///< Empty: no atlas, exact shadows only.
  double clearance_max_m = 20.0;  ///< Cap of clearance(), metres.
  shadow::ShadowMode shadow_mode = shadow::ShadowMode::atlas;
};

/// A loaded bundle and the environment over it.
struct ServedCity {
  std::shared_ptr<const mapping::CityBundle> bundle;
  std::shared_ptr<const shadow::LocalEnvironment> env;
  BundleInfo info;
  /// Mesh and origin for raycast, shadow_volume and plan.
  CityServices services() const { return CityServices{bundle}; }
};

/// Loads the bundle and the atlas (which must belong to it). The exact shadow tree and the
/// clearance map are built by LocalEnvironment on first use. With an atlas, the sun cache of
/// LocalEnvironment spans the atlas's slots (plus an hour either side). Throws InputError.
ServedCity open_city(const std::filesystem::path& bundle_dir, const CityOptions& options);

}  // namespace helio::server
