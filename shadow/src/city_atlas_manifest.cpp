// ATLASDIR/atlas.json: the manifest of a city's atlas (shadow/include/helio/shadow/city_atlas.hpp).
#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/shadow/city_atlas.hpp"

#include <fstream>

namespace helio::shadow {
namespace fs = std::filesystem;

nlohmann::json city_atlas_manifest_to_json(const CityAtlasManifest& m) {
  nlohmann::json j;
  j["format"] = "helio city atlas";
  j["format_version"] = m.format_version;
  j["city_digest"] = m.city_digest;
  j["crs"] = m.crs;
  j["tile_size"] = m.tile_size_m;
  j["step_s"] = m.step_s;
  j["resolution"] = m.resolution_m;
  j["halo_cap"] = m.halo_cap_m;
  // Times as ISO 8601 for people, and as POSIX seconds so that reading them back is exact.
  nlohmann::json slots = nlohmann::json::array();
  for (const UtcTime t : m.slot_times)
    slots.push_back({{"time", format_iso8601(t)}, {"unix_s", t.unix_s}});
  j["slots"] = std::move(slots);
  nlohmann::json units = nlohmann::json::array();
  for (const auto& u : m.units) {
    units.push_back({{"tile", u.tile_id},
                     {"first_slot", u.first_slot},
                     {"slot_count", u.slot_count},
                     {"file", u.file},
                     {"sha256", u.sha256},
                     {"bytes", u.bytes},
                     {"cpu_s", u.cpu_s}});
  }
  j["units"] = std::move(units);
  return j;
}

CityAtlasManifest city_atlas_manifest_from_json(const nlohmann::json& j) {
  CityAtlasManifest m;
  if (j.value("format", std::string{}) != "helio city atlas")
    throw InputError("format: not \"helio city atlas\"");
  m.format_version = j.at("format_version").get<int>();
  if (m.format_version != kCityAtlasFormatVersion) {
    throw InputError("city atlas format version " + std::to_string(m.format_version) +
                     " is not supported (this program reads version " +
                     std::to_string(kCityAtlasFormatVersion) + ")");
  }
  m.city_digest = j.at("city_digest").get<std::string>();
  m.crs = j.at("crs").get<std::string>();
  m.tile_size_m = j.at("tile_size").get<double>();
  m.step_s = j.at("step_s").get<double>();
  m.resolution_m = j.at("resolution").get<double>();
  m.halo_cap_m = j.at("halo_cap").get<double>();
  for (const auto& s : j.at("slots")) m.slot_times.push_back({s.at("unix_s").get<double>()});
  for (std::size_t i = 1; i < m.slot_times.size(); ++i) {
    if (!(m.slot_times[i - 1] < m.slot_times[i]))
      throw InputError("slots: times not strictly increasing at slot " + std::to_string(i));
  }
  for (const auto& ju : j.at("units")) {
    CityAtlasUnit u;
    u.tile_id = ju.at("tile").get<std::string>();
    u.first_slot = ju.at("first_slot").get<std::size_t>();
    u.slot_count = ju.at("slot_count").get<std::size_t>();
    if (u.slot_count == 0 || u.first_slot + u.slot_count > m.slot_times.size()) {
      throw InputError("units: tile " + u.tile_id + " names slots beyond the " +
                       std::to_string(m.slot_times.size()) + " of the manifest");
    }
    u.file = ju.at("file").get<std::string>();
    if (fs::path(u.file).is_absolute() || u.file.find("..") != std::string::npos)
      throw InputError("units: file '" + u.file + "' is not a path inside the atlas directory");
    u.sha256 = ju.at("sha256").get<std::string>();
    u.bytes = ju.at("bytes").get<std::uint64_t>();
    u.cpu_s = ju.at("cpu_s").get<double>();
    m.units.push_back(std::move(u));
  }
  return m;
}

bool is_city_atlas(const fs::path& dir) {
  std::error_code ec;
  return fs::is_regular_file(dir / kCityAtlasManifestFile, ec);
}

CityAtlasManifest load_city_atlas_manifest(const fs::path& dir) {
  const fs::path file = dir / kCityAtlasManifestFile;
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open the city atlas manifest");
  try {
    return city_atlas_manifest_from_json(nlohmann::json::parse(in));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file.string() + ": " + e.what());
  } catch (const InputError& e) {
    throw InputError(file.string() + ": " + e.what());
  }
}

void write_city_atlas_manifest(const CityAtlasManifest& manifest, const fs::path& dir) {
  write_bytes_atomically(dir / kCityAtlasManifestFile,
                         city_atlas_manifest_to_json(manifest).dump(2) + "\n");
}

}  // namespace helio::shadow
