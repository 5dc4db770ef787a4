// Shadow atlas: building over time slots, the file format (write, mmap + validate), queries.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/sun.hpp"

#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <string>
#include <system_error>

namespace helio::shadow {

static_assert(std::endian::native == std::endian::little, "the atlas format is little-endian");

namespace {

constexpr char kMagic[8] = {'H', 'E', 'L', 'I', 'O', 'A', 'T', 'L'};
constexpr std::size_t kDigestBytes = Sha256::kDigestBytes;

/// The fixed 256-byte header, field offsets fixed by the static_asserts below.
struct FileHeader {
  char magic[8];
  std::uint32_t version;
  std::uint32_t header_bytes;
  char bundle_id[64];  ///< ASCII, NUL-padded.
  double origin_lat_deg, origin_lon_deg, origin_h_m;
  double x_min_m, y_min_m, z0_m, resolution_m;
  std::uint32_t nx, ny, nz, slot_count;
  double mesh_top_z_m;
  double step_s;
  std::uint64_t range_count;
  std::uint64_t file_bytes;
  double ray_offset_m;
  std::uint8_t reserved[64];
};
static_assert(sizeof(FileHeader) == 256);
static_assert(offsetof(FileHeader, bundle_id) == 16);
static_assert(offsetof(FileHeader, origin_lat_deg) == 80);
static_assert(offsetof(FileHeader, nx) == 136);
static_assert(offsetof(FileHeader, mesh_top_z_m) == 152);
static_assert(offsetof(FileHeader, range_count) == 168);
static_assert(offsetof(FileHeader, reserved) == 192);

/// One slot-table entry (48 bytes).
struct FileSlot {
  double unix_s;
  double sun[3];
  std::uint64_t range_base;   ///< Index of the slot's first range in the range array.
  std::uint64_t range_count;  ///< Ranges of this slot.
};
static_assert(sizeof(FileSlot) == 48);
static_assert(sizeof(CellRange) == 4);

std::uint64_t expected_file_bytes(std::uint64_t slots, std::uint64_t columns,
                                  std::uint64_t ranges) {
  return sizeof(FileHeader) + slots * sizeof(FileSlot) + slots * (columns + 1) * 4 + ranges * 4 +
         kDigestBytes;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Building.

std::vector<AtlasSlot> daylight_slots(const mapping::GeoPoint& origin, UtcTime start, UtcTime end,
                                      double step_s) {
  if (!(step_s > 0) || !std::isfinite(step_s)) {
    throw RangeError("atlas slots: the step must be a positive duration");
  }
  if (!(end.unix_s >= start.unix_s)) throw RangeError("atlas slots: the end is before the start");
  const double n = std::floor((end.unix_s - start.unix_s) / step_s + 1e-9) + 1;
  if (n > 100000) throw RangeError("atlas slots: more than 100000 slots; use a longer step");
  std::vector<AtlasSlot> out;
  for (std::size_t i = 0; i < static_cast<std::size_t>(n); ++i) {
    const UtcTime t{start.unix_s + static_cast<double>(i) * step_s};
    const SunPosition sun = sun_position(origin.lat_deg, origin.lon_deg, origin.h_m, t);
    if (sun.above_horizon()) out.push_back({t, sun.direction_enu});
  }
  return out;
}

AtlasData build_atlas(const mapping::CityMesh& mesh, const std::string& bundle_id,
                      const mapping::GeoPoint& origin, const Eigen::AlignedBox3d& city_bbox,
                      const std::vector<AtlasSlot>& slots, const AtlasGridOptions& options,
                      double step_s, const AtlasProgress& progress) {
  AtlasData data;
  data.bundle_id = bundle_id;
  data.origin = origin;
  data.grid = make_grid(city_bbox, options);
  data.step_s = step_s;
  data.slots = slots;
  data.mesh_top_z_m = data.grid.z0_m;
  for (const auto& v : mesh.vertices) data.mesh_top_z_m = std::max(data.mesh_top_z_m, v.z());
  ShadowRasterizer raster(mesh, data.grid);
  data.shadows.reserve(slots.size());
  for (std::size_t i = 0; i < slots.size(); ++i) {
    data.shadows.push_back(raster.compute(slots[i].sun_enu));
    if (progress) progress(i + 1, slots.size());
  }
  return data;
}

void write_atlas(const AtlasData& data, const std::filesystem::path& file) {
  const AtlasGrid& g = data.grid;
  const std::string name = file.string();
  if (data.bundle_id.size() > 64) {
    throw RangeError(name + ": bundle id longer than 64 characters");
  }
  if (data.shadows.size() != data.slots.size()) {
    throw RangeError(name + ": " + std::to_string(data.slots.size()) + " slots but " +
                     std::to_string(data.shadows.size()) + " shadow sets");
  }
  if (data.slots.size() > 0xffffffffu) throw RangeError(name + ": too many slots");
  const std::size_t cols = g.columns();
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < data.slots.size(); ++i) {
    const SlotShadow& sh = data.shadows[i];
    if (sh.offsets.size() != cols + 1 || sh.offsets.back() != sh.ranges.size()) {
      throw RangeError(name + ": slot " + std::to_string(i) + " does not match the grid");
    }
    if (i > 0 && !(data.slots[i].time > data.slots[i - 1].time)) {
      throw RangeError(name + ": slot times must increase strictly (slot " + std::to_string(i) +
                       ")");
    }
    total += sh.ranges.size();
  }

  FileHeader h{};
  std::memcpy(h.magic, kMagic, 8);
  h.version = kAtlasFormatVersion;
  h.header_bytes = sizeof(FileHeader);
  std::memcpy(h.bundle_id, data.bundle_id.data(), data.bundle_id.size());
  h.origin_lat_deg = data.origin.lat_deg;
  h.origin_lon_deg = data.origin.lon_deg;
  h.origin_h_m = data.origin.h_m;
  h.x_min_m = g.x_min_m;
  h.y_min_m = g.y_min_m;
  h.z0_m = g.z0_m;
  h.resolution_m = g.resolution_m;
  h.nx = g.nx;
  h.ny = g.ny;
  h.nz = g.nz;
  h.slot_count = static_cast<std::uint32_t>(data.slots.size());
  h.mesh_top_z_m = data.mesh_top_z_m;
  h.step_s = data.step_s;
  h.range_count = total;
  h.file_bytes = expected_file_bytes(data.slots.size(), cols, total);
  h.ray_offset_m = kShadowRayOffsetM;

  std::vector<FileSlot> table(data.slots.size());
  std::uint64_t base = 0;
  for (std::size_t i = 0; i < data.slots.size(); ++i) {
    const auto& s = data.slots[i];
    table[i] = {s.time.unix_s,
                {s.sun_enu.x(), s.sun_enu.y(), s.sun_enu.z()},
                base,
                data.shadows[i].ranges.size()};
    base += data.shadows[i].ranges.size();
  }

  write_file_atomically(file, [&](const std::filesystem::path& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) {
      throw InputError(name + ": cannot create " + tmp.string() + ": " + std::strerror(errno));
    }
    Sha256 sha;
    bool ok = true;
    auto put = [&](const void* p, std::size_t n) {
      if (n == 0) return;
      sha.update(p, n);
      ok = ok && std::fwrite(p, 1, n, f) == n;
    };
    put(&h, sizeof h);
    put(table.data(), table.size() * sizeof(FileSlot));
    for (const auto& sh : data.shadows) put(sh.offsets.data(), sh.offsets.size() * 4);
    for (const auto& sh : data.shadows) put(sh.ranges.data(), sh.ranges.size() * 4);
    const auto digest = sha.digest();
    ok = ok && std::fwrite(digest.data(), 1, digest.size(), f) == digest.size();
    ok = (std::fclose(f) == 0) && ok;
    if (!ok) throw InputError(name + ": write failed: " + std::strerror(errno));
  });
}

// ---------------------------------------------------------------------------------------------
// Reading.

struct Atlas::Impl {
  std::string file;
  void* map = nullptr;
  std::size_t bytes = 0;
  std::string bundle_id;
  std::string sha256;
  mapping::GeoPoint origin;
  AtlasGrid grid;
  double inv_res = 1;
  double mesh_top = 0;
  double step_s = 0;
  bool top_covers_mesh = false;
  std::vector<AtlasSlot> slots;
  std::vector<const std::uint32_t*> slot_offsets;  ///< Per slot: columns + 1 offsets.
  std::vector<const CellRange*> slot_ranges;       ///< Per slot: its first range.

  ~Impl() {
    if (map) ::munmap(map, bytes);
  }
  [[noreturn]] void fail(const std::string& what) const { throw InputError(file + ": " + what); }
};

Atlas::Atlas() : impl_(std::make_unique<Impl>()) {}
Atlas::~Atlas() = default;
Atlas::Atlas(Atlas&&) noexcept = default;
Atlas& Atlas::operator=(Atlas&&) noexcept = default;

Atlas Atlas::open(const std::filesystem::path& file, const std::string& expected_bundle_id) {
  Atlas atlas;
  Impl& m = *atlas.impl_;
  m.file = file.string();
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) m.fail(std::string("cannot open shadow atlas: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    m.fail(std::string("cannot stat: ") + std::strerror(errno));
  }
  m.bytes = static_cast<std::size_t>(st.st_size);
  if (m.bytes < sizeof(FileHeader) + kDigestBytes) {
    ::close(fd);
    m.fail("not a shadow atlas: " + std::to_string(m.bytes) + " bytes, shorter than the header");
  }
  m.map = ::mmap(nullptr, m.bytes, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (m.map == MAP_FAILED) {
    m.map = nullptr;
    m.fail(std::string("cannot map: ") + std::strerror(errno));
  }
  const auto* base = static_cast<const unsigned char*>(m.map);

  FileHeader h;
  std::memcpy(&h, base, sizeof h);
  if (std::memcmp(h.magic, kMagic, 8) != 0) m.fail("not a shadow atlas (bad magic)");
  if (h.version != kAtlasFormatVersion) {
    m.fail("atlas format version " + std::to_string(h.version) + ", this program reads " +
           std::to_string(kAtlasFormatVersion));
  }
  if (h.header_bytes != sizeof(FileHeader)) m.fail("header size field is wrong");
  if (h.file_bytes != m.bytes) {
    m.fail("truncated or extended: " + std::to_string(m.bytes) + " bytes, header says " +
           std::to_string(h.file_bytes));
  }
  // Checksum before anything else is trusted.
  {
    Sha256 sha;
    sha.update(base, m.bytes - kDigestBytes);
    const auto d = sha.digest();
    if (std::memcmp(d.data(), base + m.bytes - kDigestBytes, kDigestBytes) != 0) {
      m.fail("checksum mismatch (SHA-256): the file is corrupted");
    }
    m.sha256 = to_hex(d.data(), d.size());
  }
  if (h.bundle_id[63] != '\0' && std::memchr(h.bundle_id, '\0', 64) == nullptr) {
    m.bundle_id.assign(h.bundle_id, 64);
  } else {
    m.bundle_id.assign(h.bundle_id, ::strnlen(h.bundle_id, 64));
  }
  if (!expected_bundle_id.empty() && m.bundle_id != expected_bundle_id) {
    m.fail("built for bundle '" + m.bundle_id + "', not for bundle '" + expected_bundle_id + "'");
  }
  m.origin = {h.origin_lat_deg, h.origin_lon_deg, h.origin_h_m};
  m.grid = {h.x_min_m, h.y_min_m, h.z0_m, h.resolution_m, h.nx, h.ny, h.nz};
  if (!(h.resolution_m > 0) || !std::isfinite(h.resolution_m) || !std::isfinite(h.x_min_m) ||
      !std::isfinite(h.y_min_m) || !std::isfinite(h.z0_m) || !std::isfinite(h.mesh_top_z_m) ||
      !std::isfinite(h.step_s) || h.step_s < 0) {
    m.fail("header holds a non-finite or non-positive grid value");
  }
  if (h.nx == 0 || h.ny == 0 || h.nz == 0 || h.nz > 65535) m.fail("header grid size is invalid");
  const std::uint64_t cols = std::uint64_t{h.nx} * h.ny;
  if (cols >= (std::uint64_t{1} << 32)) m.fail("header grid has too many columns");
  // Sizes in 128 bits would be overkill: every factor is bounded by the file size first.
  if (h.slot_count > m.bytes / sizeof(FileSlot) || h.range_count > m.bytes / 4 ||
      cols > m.bytes / 4) {
    m.fail("header counts exceed the file size");
  }
  if (expected_file_bytes(h.slot_count, cols, h.range_count) != m.bytes) {
    m.fail("size mismatch: header counts need " +
           std::to_string(expected_file_bytes(h.slot_count, cols, h.range_count)) +
           " bytes, the file has " + std::to_string(m.bytes));
  }
  m.inv_res = 1.0 / h.resolution_m;
  m.mesh_top = h.mesh_top_z_m;
  m.step_s = h.step_s;
  m.top_covers_mesh = m.grid.z_top_m() >= m.mesh_top;

  const unsigned char* table = base + sizeof(FileHeader);
  const auto* offsets =
      reinterpret_cast<const std::uint32_t*>(table + h.slot_count * sizeof(FileSlot));
  const auto* ranges =
      reinterpret_cast<const CellRange*>(offsets + std::uint64_t{h.slot_count} * (cols + 1));
  std::uint64_t next_base = 0;
  for (std::uint32_t i = 0; i < h.slot_count; ++i) {
    FileSlot fs;
    std::memcpy(&fs, table + i * sizeof(FileSlot), sizeof fs);
    const std::string where = "slot " + std::to_string(i) + ": ";
    if (!std::isfinite(fs.unix_s) || !std::isfinite(fs.sun[0]) || !std::isfinite(fs.sun[1]) ||
        !std::isfinite(fs.sun[2])) {
      m.fail(where + "non-finite time or sun vector");
    }
    if (i > 0 && !(fs.unix_s > m.slots.back().time.unix_s)) m.fail(where + "times not increasing");
    if (fs.range_base != next_base || fs.range_count > h.range_count - fs.range_base) {
      m.fail(where + "range base/count outside the range array");
    }
    next_base += fs.range_count;
    const std::uint32_t* off = offsets + std::uint64_t{i} * (cols + 1);
    const CellRange* rng = ranges + fs.range_base;
    if (off[0] != 0 || off[cols] != fs.range_count) m.fail(where + "column offsets do not span");
    for (std::uint64_t c = 0; c < cols; ++c) {
      if (off[c + 1] < off[c] || off[c + 1] > fs.range_count) {
        m.fail(where + "column offset " + std::to_string(c) + " out of order or range");
      }
      std::uint32_t prev_end = 0;
      for (std::uint32_t r = off[c]; r < off[c + 1]; ++r) {
        const CellRange cr = rng[r];
        if (!(cr.k0 < cr.k1) || cr.k1 > h.nz || (r > off[c] && cr.k0 <= prev_end)) {
          m.fail(where + "column " + std::to_string(c) + " has an invalid cell range");
        }
        prev_end = cr.k1;
      }
    }
    m.slots.push_back({UtcTime{fs.unix_s}, Eigen::Vector3d(fs.sun[0], fs.sun[1], fs.sun[2])});
    m.slot_offsets.push_back(off);
    m.slot_ranges.push_back(rng);
  }
  if (next_base != h.range_count) m.fail("range array longer than the slots use");
  return atlas;
}

const std::string& Atlas::bundle_id() const { return impl_->bundle_id; }
const mapping::GeoPoint& Atlas::origin() const { return impl_->origin; }
const AtlasGrid& Atlas::grid() const { return impl_->grid; }
double Atlas::mesh_top_z_m() const { return impl_->mesh_top; }
double Atlas::step_s() const { return impl_->step_s; }
std::size_t Atlas::file_bytes() const { return impl_->bytes; }
const std::string& Atlas::sha256() const { return impl_->sha256; }
std::size_t Atlas::slot_count() const { return impl_->slots.size(); }
AtlasSlot Atlas::slot(std::size_t i) const { return impl_->slots[i]; }

std::span<const CellRange> Atlas::column(std::size_t slot, std::uint32_t ix,
                                         std::uint32_t iy) const {
  const std::size_t c = std::size_t{iy} * impl_->grid.nx + ix;
  const std::uint32_t* off = impl_->slot_offsets[slot];
  const CellRange* r = impl_->slot_ranges[slot];
  return {r + off[c], r + off[c + 1]};
}

Light Atlas::lookup(const Eigen::Vector3d& p, std::size_t slot) const {
  const Impl& m = *impl_;
  const AtlasGrid& g = m.grid;
  if (!(m.slots[slot].sun_enu.z() > 0)) return Light::kShaded;
  const double fx = (p.x() - g.x_min_m) * m.inv_res;
  const double fy = (p.y() - g.y_min_m) * m.inv_res;
  if (!(fx >= 0 && fx < g.nx && fy >= 0 && fy < g.ny)) return Light::kUnknown;
  const double fz = (p.z() - g.z0_m) * m.inv_res;
  if (fz < 0) return Light::kShaded;  // below the ground
  if (!(fz < g.nz)) {
    if (std::isnan(fz)) return Light::kUnknown;
    return m.top_covers_mesh ? Light::kSunlit : Light::kUnknown;
  }
  const std::size_t c = static_cast<std::size_t>(fy) * g.nx + static_cast<std::size_t>(fx);
  const std::uint32_t k = static_cast<std::uint32_t>(fz);
  const std::uint32_t* off = m.slot_offsets[slot];
  const CellRange* r = m.slot_ranges[slot];
  for (std::uint32_t i = off[c], e = off[c + 1]; i < e; ++i) {
    if (k < r[i].k0) return Light::kSunlit;
    if (k < r[i].k1) return Light::kShaded;
  }
  return Light::kSunlit;
}

std::optional<std::size_t> Atlas::slot_for(UtcTime t) const {
  const auto& s = impl_->slots;
  if (s.empty() || !std::isfinite(t.unix_s)) return std::nullopt;
  auto it = std::lower_bound(s.begin(), s.end(), t,
                             [](const AtlasSlot& a, UtcTime b) { return a.time < b; });
  std::size_t best;
  if (it == s.end()) {
    best = s.size() - 1;
  } else if (it == s.begin()) {
    best = 0;
  } else {
    const std::size_t hi = static_cast<std::size_t>(it - s.begin());
    const double dlo = t.unix_s - s[hi - 1].time.unix_s;
    const double dhi = s[hi].time.unix_s - t.unix_s;
    best = dlo <= dhi ? hi - 1 : hi;  // tie: the earlier slot
  }
  if (std::abs(s[best].time.unix_s - t.unix_s) <= 0.5 * impl_->step_s) return best;
  return std::nullopt;
}

Light Atlas::lookup(const Eigen::Vector3d& p, UtcTime t) const {
  if (auto slot = slot_for(t)) return lookup(p, *slot);
  const auto& o = impl_->origin;
  const SunPosition sun = sun_position(o.lat_deg, o.lon_deg, o.h_m, t);
  return sun.above_horizon() ? Light::kUnknown : Light::kShaded;
}

bool Atlas::sunlit_exact(const Eigen::Vector3d& p, UtcTime t, const ExactShadow& exact) const {
  const auto& o = impl_->origin;
  const SunPosition sun = sun_position(o.lat_deg, o.lon_deg, o.h_m, t);
  return exact.sunlit(p, sun.direction_enu);
}

bool Atlas::sunlit(const Eigen::Vector3d& p, UtcTime t, const ExactShadow& exact) const {
  const Light l = lookup(p, t);
  if (l == Light::kUnknown) return sunlit_exact(p, t, exact);
  return l == Light::kSunlit;
}

nlohmann::json describe_atlas(const std::filesystem::path& file) {
  const Atlas a = Atlas::open(file);
  const AtlasGrid& g = a.grid();
  nlohmann::json j;
  j["format_version"] = kAtlasFormatVersion;
  j["bundle_id"] = a.bundle_id();
  j["origin"] = {
      {"lat_deg", a.origin().lat_deg}, {"lon_deg", a.origin().lon_deg}, {"h_m", a.origin().h_m}};
  j["resolution_m"] = g.resolution_m;
  j["extent"] = {
      {"x_min", g.x_min_m}, {"y_min", g.y_min_m}, {"x_max", g.x_max_m()}, {"y_max", g.y_max_m()}};
  j["z0_m"] = g.z0_m;
  j["z_top_m"] = g.z_top_m();
  j["nx"] = g.nx;
  j["ny"] = g.ny;
  j["nz"] = g.nz;
  j["mesh_top_z_m"] = a.mesh_top_z_m();
  j["step_s"] = a.step_s();
  j["file_bytes"] = a.file_bytes();
  j["sha256"] = a.sha256();
  nlohmann::json slots = nlohmann::json::array();
  const double cells = static_cast<double>(g.columns()) * g.nz;
  for (std::size_t i = 0; i < a.slot_count(); ++i) {
    const AtlasSlot s = a.slot(i);
    std::uint64_t shaded = 0;
    for (std::uint32_t iy = 0; iy < g.ny; ++iy) {
      for (std::uint32_t ix = 0; ix < g.nx; ++ix) {
        for (const CellRange& r : a.column(i, ix, iy)) shaded += r.k1 - r.k0;
      }
    }
    const double az = rad_to_deg(std::atan2(s.sun_enu.x(), s.sun_enu.y()));
    slots.push_back({{"time", format_iso8601(s.time)},
                     {"sun_enu", {s.sun_enu.x(), s.sun_enu.y(), s.sun_enu.z()}},
                     {"azimuth_deg", az < 0 ? az + 360 : az},
                     {"elevation_deg", rad_to_deg(std::asin(std::clamp(s.sun_enu.z(), -1.0, 1.0)))},
                     {"shaded_fraction", static_cast<double>(shaded) / cells}});
  }
  j["slots"] = std::move(slots);
  return j;
}

}  // namespace helio::shadow
