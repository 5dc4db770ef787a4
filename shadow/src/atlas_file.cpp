// Shadow atlas: building over time slots, the file format (write, mmap + validate), queries.
#include "atlas_codec.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/sun.hpp"

#include <tbb/parallel_for.h>
#include <zlib.h>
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
  std::uint32_t block_side;   ///< Columns per block edge (16).
  std::uint32_t value_bytes;  ///< Bytes per stored cell index: 1 when nz <= 255, else 2.
  std::uint64_t file_bytes;
  double ray_offset_m;
  std::uint32_t directory_crc;  ///< CRC-32 of header (this field zero), slot table, indexes.
  std::uint8_t reserved[60];
};
static_assert(sizeof(FileHeader) == 256);
static_assert(offsetof(FileHeader, bundle_id) == 16);
static_assert(offsetof(FileHeader, origin_lat_deg) == 80);
static_assert(offsetof(FileHeader, nx) == 136);
static_assert(offsetof(FileHeader, mesh_top_z_m) == 152);
static_assert(offsetof(FileHeader, block_side) == 168);
static_assert(offsetof(FileHeader, file_bytes) == 176);
static_assert(offsetof(FileHeader, directory_crc) == 192);

/// One slot-table entry (48 bytes).
struct FileSlot {
  double unix_s;
  double sun[3];
  std::uint64_t data_offset;  ///< File offset of the slot's first block payload.
  std::uint64_t data_bytes;   ///< Bytes of all its block payloads.
};
static_assert(sizeof(FileSlot) == 48);

/// One block-index entry: where the block's payload starts (relative to the slot's data) and
/// its CRC-32. Each slot's index has blocks + 1 entries; the last holds the data size, CRC 0.
struct IndexEntry {
  std::uint32_t offset;
  std::uint32_t crc;
};
static_assert(sizeof(IndexEntry) == 8);

/// Header, slot table and block indexes: the part covered by the directory CRC.
std::uint64_t directory_bytes(std::uint64_t slots, std::uint64_t blocks) {
  return sizeof(FileHeader) + slots * sizeof(FileSlot) + slots * (blocks + 1) * sizeof(IndexEntry);
}

/// CRC-32 of the directory: the header with its directory_crc field zero, then `rest`.
std::uint32_t directory_crc(FileHeader h, const std::uint8_t* rest, std::size_t rest_bytes) {
  h.directory_crc = 0;
  const std::uint32_t head = codec::crc32_of(reinterpret_cast<const std::uint8_t*>(&h), sizeof h);
  return static_cast<std::uint32_t>(
      ::crc32_combine(head, codec::crc32_of(rest, rest_bytes), static_cast<z_off_t>(rest_bytes)));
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

namespace {

/// Throws RangeError unless `data` can be written: bundle id length, one shadow per slot, each
/// matching the grid, times increasing.
void check_atlas_data(const AtlasData& data, const std::string& name) {
  if (data.bundle_id.size() > 64) {
    throw RangeError(name + ": bundle id longer than 64 characters");
  }
  if (data.shadows.size() != data.slots.size()) {
    throw RangeError(name + ": " + std::to_string(data.slots.size()) + " slots but " +
                     std::to_string(data.shadows.size()) + " shadow sets");
  }
  if (data.slots.size() > 0xffffffffu) throw RangeError(name + ": too many slots");
  const AtlasGrid& g = data.grid;
  if (g.nx == 0 || g.ny == 0 || g.nz == 0 || g.nz > 65535 || g.columns() >= (1ull << 32)) {
    throw RangeError(name + ": grid size outside the format's limits");
  }
  for (std::size_t i = 0; i < data.slots.size(); ++i) {
    const SlotShadow& sh = data.shadows[i];
    if (sh.offsets.size() != g.columns() + 1 || sh.offsets.back() != sh.ranges.size()) {
      throw RangeError(name + ": slot " + std::to_string(i) + " does not match the grid");
    }
    if (i > 0 && !(data.slots[i].time > data.slots[i - 1].time)) {
      throw RangeError(name + ": slot times must increase strictly (slot " + std::to_string(i) +
                       ")");
    }
  }
}

FileHeader make_header(const AtlasData& data, std::uint64_t file_bytes) {
  const AtlasGrid& g = data.grid;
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
  h.block_side = codec::kBlockSide;
  h.value_bytes = codec::value_bytes(g.nz);
  h.file_bytes = file_bytes;
  h.ray_offset_m = kShadowRayOffsetM;
  return h;
}

}  // namespace

void write_atlas(const AtlasData& data, const std::filesystem::path& file) {
  const std::string name = file.string();
  check_atlas_data(data, name);
  const std::size_t n = data.slots.size();
  const std::size_t blocks = codec::block_layout(data.grid).blocks();
  // Slots encode independently (deterministic: each slot's bytes depend on that slot only).
  std::vector<codec::EncodedSlot> enc(n);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
    enc[i] =
        codec::encode_slot(data.shadows[i], data.grid, name + ": slot " + std::to_string(i) + ": ");
  });
  const std::uint64_t dir_bytes = directory_bytes(n, blocks);
  std::vector<std::uint8_t> rest(dir_bytes - sizeof(FileHeader));  // slot table + indexes
  std::uint64_t at = dir_bytes;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& s = data.slots[i];
    const FileSlot fs{
        s.time.unix_s, {s.sun_enu.x(), s.sun_enu.y(), s.sun_enu.z()}, at, enc[i].data.size()};
    std::memcpy(rest.data() + i * sizeof(FileSlot), &fs, sizeof fs);
    auto* index = rest.data() + n * sizeof(FileSlot) + i * (blocks + 1) * sizeof(IndexEntry);
    for (std::size_t b = 0; b <= blocks; ++b) {
      const IndexEntry e{enc[i].offsets[b], b < blocks ? enc[i].crcs[b] : 0u};
      std::memcpy(index + b * sizeof(IndexEntry), &e, sizeof e);
    }
    at += enc[i].data.size();
  }
  FileHeader h = make_header(data, at + kDigestBytes);
  h.directory_crc = directory_crc(h, rest.data(), rest.size());

  write_file_atomically(file, [&](const std::filesystem::path& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) {
      throw InputError(name + ": cannot create " + tmp.string() + ": " + std::strerror(errno));
    }
    Sha256 sha;
    bool ok = true;
    auto put = [&](const void* p, std::size_t bytes) {
      if (bytes == 0) return;
      sha.update(p, bytes);
      ok = ok && std::fwrite(p, 1, bytes, f) == bytes;
    };
    put(&h, sizeof h);
    put(rest.data(), rest.size());
    for (const auto& e : enc) put(e.data.data(), e.data.size());
    const auto digest = sha.digest();
    ok = ok && std::fwrite(digest.data(), 1, digest.size(), f) == digest.size();
    ok = (std::fclose(f) == 0) && ok;
    if (!ok) throw InputError(name + ": write failed: " + std::strerror(errno));
  });
}

// ---------------------------------------------------------------------------------------------
// Reading.

struct Atlas::Impl {
  /// One slot in the mapped file: its block index (blocks + 1 entries) and its block data.
  struct SlotView {
    const IndexEntry* index = nullptr;
    const std::uint8_t* data = nullptr;
  };

  std::string file;
  void* map = nullptr;
  std::size_t bytes = 0;
  std::string bundle_id;
  std::string sha256;
  mapping::GeoPoint origin;
  AtlasGrid grid;
  codec::BlockLayout layout;
  unsigned value_bytes = 1;
  double inv_res = 1;
  double mesh_top = 0;
  double step_s = 0;
  bool top_covers_mesh = false;
  std::vector<AtlasSlot> slots;
  std::vector<SlotView> views;

  ~Impl() {
    if (map) ::munmap(map, bytes);
  }
  [[noreturn]] void fail(const std::string& what) const { throw InputError(file + ": " + what); }

  const unsigned char* base() const { return static_cast<const unsigned char*>(map); }
  /// Maps the whole file read-only (it must be at least a header and a digest long).
  void map_file(const std::filesystem::path& path);
  /// The header, once magic, version and size check out.
  FileHeader read_header();
  /// Bundle id (checked against `expected` unless empty), origin, grid and time step.
  void read_identity(const FileHeader& h, const std::string& expected);
  /// Checks the grid values and the block layout; verifies the directory CRC.
  void check_grid(const FileHeader& h);
  /// The slot table and each slot's block index, checked against the file's size.
  void read_slots(const FileHeader& h);
  /// Every block of every slot: its CRC-32 and its structure (parallel over slots).
  void check_blocks() const;
  /// Slot i's problem, "" when every block checks out.
  std::string check_slot(std::size_t i) const;
  /// SHA-256 of everything before the trailing digest, against that digest.
  void check_sha256();

  /// Payload of block b of slot i and its size.
  const std::uint8_t* block(std::size_t i, std::size_t b, std::size_t& n) const {
    const IndexEntry* e = views[i].index + b;
    n = e[1].offset - e[0].offset;
    return views[i].data + e[0].offset;
  }
};

void Atlas::Impl::map_file(const std::filesystem::path& path) {
  file = path.string();
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(std::string("cannot open shadow atlas: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    fail(std::string("cannot stat: ") + std::strerror(errno));
  }
  bytes = static_cast<std::size_t>(st.st_size);
  if (bytes < sizeof(FileHeader) + kDigestBytes) {
    ::close(fd);
    fail("not a shadow atlas: " + std::to_string(bytes) + " bytes, shorter than the header");
  }
  map = ::mmap(nullptr, bytes, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (map == MAP_FAILED) {
    map = nullptr;
    fail(std::string("cannot map: ") + std::strerror(errno));
  }
}

FileHeader Atlas::Impl::read_header() {
  FileHeader h;
  std::memcpy(&h, base(), sizeof h);
  if (std::memcmp(h.magic, kMagic, 8) != 0) fail("not a shadow atlas (bad magic)");
  if (h.version == kAtlasFormatVersionPerColumn) {
    fail(
        "atlas format version 1 (per-column ranges) is no longer read; this program reads "
        "version " +
        std::to_string(kAtlasFormatVersion) + ": rebuild the atlas with `helio atlas`");
  }
  if (h.version != kAtlasFormatVersion) {
    fail("atlas format version " + std::to_string(h.version) + ", this program reads " +
         std::to_string(kAtlasFormatVersion));
  }
  if (h.header_bytes != sizeof(FileHeader)) fail("header size field is wrong");
  if (h.file_bytes != bytes) {
    fail("truncated or extended: " + std::to_string(bytes) + " bytes, header says " +
         std::to_string(h.file_bytes));
  }
  return h;
}

void Atlas::Impl::read_identity(const FileHeader& h, const std::string& expected) {
  bundle_id.assign(h.bundle_id, ::strnlen(h.bundle_id, 64));
  if (!expected.empty() && bundle_id != expected) {
    fail("built for bundle '" + bundle_id + "', not for bundle '" + expected + "'");
  }
  origin = {h.origin_lat_deg, h.origin_lon_deg, h.origin_h_m};
  grid = {h.x_min_m, h.y_min_m, h.z0_m, h.resolution_m, h.nx, h.ny, h.nz};
}

void Atlas::Impl::check_grid(const FileHeader& h) {
  if (h.nx == 0 || h.ny == 0 || h.nz == 0 || h.nz > 65535) fail("header grid size is invalid");
  const std::uint64_t cols = std::uint64_t{h.nx} * h.ny;
  if (cols >= (std::uint64_t{1} << 32)) fail("header grid has too many columns");
  if (h.block_side != codec::kBlockSide || h.value_bytes != codec::value_bytes(h.nz)) {
    fail("header block layout is invalid");
  }
  layout = codec::block_layout({0, 0, 0, 1, h.nx, h.ny, h.nz});
  // Every factor is bounded by the file size before the product is formed.
  const std::uint64_t index_entries = bytes / sizeof(IndexEntry);
  if (h.slot_count > bytes / sizeof(FileSlot) ||
      (h.slot_count > 0 && layout.blocks() + 1 > index_entries / h.slot_count) ||
      directory_bytes(h.slot_count, layout.blocks()) > bytes - kDigestBytes) {
    fail("header counts exceed the file size");
  }
  // The directory (header, slot table, block indexes) is checked before any of it is used.
  const std::uint64_t dir = directory_bytes(h.slot_count, layout.blocks());
  if (directory_crc(h, base() + sizeof(FileHeader), dir - sizeof(FileHeader)) != h.directory_crc) {
    fail(
        "checksum mismatch (CRC-32) in the header, slot table or block index: the file is "
        "corrupted");
  }
  if (!(h.resolution_m > 0) || !std::isfinite(h.resolution_m) || !std::isfinite(h.x_min_m) ||
      !std::isfinite(h.y_min_m) || !std::isfinite(h.z0_m) || !std::isfinite(h.mesh_top_z_m) ||
      !std::isfinite(h.step_s) || h.step_s < 0) {
    fail("header holds a non-finite or non-positive grid value");
  }
  value_bytes = h.value_bytes;
}

void Atlas::Impl::read_slots(const FileHeader& h) {
  const std::size_t blocks = layout.blocks();
  const unsigned char* table = base() + sizeof(FileHeader);
  const unsigned char* indexes = table + std::size_t{h.slot_count} * sizeof(FileSlot);
  std::uint64_t next = directory_bytes(h.slot_count, blocks);
  for (std::uint32_t i = 0; i < h.slot_count; ++i) {
    FileSlot fs;
    std::memcpy(&fs, table + i * sizeof(FileSlot), sizeof fs);
    const std::string where = "slot " + std::to_string(i) + ": ";
    if (!std::isfinite(fs.unix_s) || !std::isfinite(fs.sun[0]) || !std::isfinite(fs.sun[1]) ||
        !std::isfinite(fs.sun[2])) {
      fail(where + "non-finite time or sun vector");
    }
    if (i > 0 && !(fs.unix_s > slots.back().time.unix_s)) fail(where + "times not increasing");
    if (fs.data_offset != next || fs.data_bytes > bytes - kDigestBytes - next) {
      fail(where + "block data outside the file");
    }
    next += fs.data_bytes;
    // Index entries are 8-byte aligned: the directory's parts are multiples of 8 bytes long.
    const auto* index =
        reinterpret_cast<const IndexEntry*>(indexes + std::size_t{i} * (blocks + 1) * 8);
    if (index[0].offset != 0 || index[blocks].offset != fs.data_bytes || index[blocks].crc != 0) {
      fail(where + "block index does not span the slot's data");
    }
    for (std::size_t b = 0; b < blocks; ++b) {
      if (index[b + 1].offset < index[b].offset) {
        fail(where + "block offset " + std::to_string(b + 1) + " out of order");
      }
    }
    slots.push_back({UtcTime{fs.unix_s}, Eigen::Vector3d(fs.sun[0], fs.sun[1], fs.sun[2])});
    views.push_back({index, base() + fs.data_offset});
  }
  if (next != bytes - kDigestBytes) fail("block data shorter than the file");
}

std::string Atlas::Impl::check_slot(std::size_t i) const {
  for (std::size_t b = 0; b < layout.blocks(); ++b) {
    std::size_t n;
    const std::uint8_t* p = block(i, b, n);
    const std::uint32_t bx = static_cast<std::uint32_t>(b % layout.bx);
    const std::uint32_t by = static_cast<std::uint32_t>(b / layout.bx);
    const std::uint32_t x0 = bx * codec::kBlockSide, y0 = by * codec::kBlockSide;
    const std::uint32_t cx = std::min(codec::kBlockSide, grid.nx - x0);
    const std::uint32_t cy = std::min(codec::kBlockSide, grid.ny - y0);
    const std::string where = "slot " + std::to_string(i) + ", block " + std::to_string(b) +
                              " (columns ix " + std::to_string(x0) + ".." +
                              std::to_string(x0 + cx - 1) + ", iy " + std::to_string(y0) + ".." +
                              std::to_string(y0 + cy - 1) + "): ";
    if (codec::crc32_of(p, n) != views[i].index[b].crc) {
      return where + "checksum mismatch (CRC-32): the block is corrupted";
    }
    const std::string problem = codec::check_block(p, n, cx, cy, grid.nz);
    if (!problem.empty()) return where + problem;
  }
  return {};
}

void Atlas::Impl::check_blocks() const {
  std::vector<std::string> problems(slots.size());
  tbb::parallel_for(std::size_t{0}, slots.size(),
                    [&](std::size_t i) { problems[i] = check_slot(i); });
  for (const std::string& p : problems) {
    if (!p.empty()) fail(p);  // the first corrupt slot, whatever the threads' order
  }
}

void Atlas::Impl::check_sha256() {
  Sha256 sha;
  sha.update(base(), bytes - kDigestBytes);
  const auto d = sha.digest();
  if (std::memcmp(d.data(), base() + bytes - kDigestBytes, kDigestBytes) != 0) {
    fail("checksum mismatch (SHA-256 of the whole file): the file is corrupted");
  }
  sha256 = to_hex(d.data(), d.size());
}

Atlas::Atlas() : impl_(std::make_unique<Impl>()) {}
Atlas::~Atlas() = default;
Atlas::Atlas(Atlas&&) noexcept = default;
Atlas& Atlas::operator=(Atlas&&) noexcept = default;

Atlas Atlas::open(const std::filesystem::path& file, const std::string& expected_bundle_id) {
  Atlas atlas;
  Impl& m = *atlas.impl_;
  m.map_file(file);
  const FileHeader h = m.read_header();
  m.check_grid(h);
  m.read_identity(h, expected_bundle_id);
  m.inv_res = 1.0 / h.resolution_m;
  m.mesh_top = h.mesh_top_z_m;
  m.step_s = h.step_s;
  m.top_covers_mesh = m.grid.z_top_m() >= m.mesh_top;
  m.read_slots(h);
  m.check_blocks();
  m.check_sha256();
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

std::span<const CellRange> Atlas::column(std::size_t slot, std::uint32_t ix, std::uint32_t iy,
                                         std::vector<CellRange>& buffer) const {
  const Impl& m = *impl_;
  buffer.clear();
  const std::size_t b = std::size_t{iy / codec::kBlockSide} * m.layout.bx + ix / codec::kBlockSide;
  const unsigned j = (iy % codec::kBlockSide) * codec::kBlockSide + ix % codec::kBlockSide;
  std::size_t n;
  const std::uint8_t* p = m.block(slot, b, n);
  codec::decode_column(p, n, j, m.grid.nz, buffer);
  return buffer;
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
  const auto ix = static_cast<std::uint32_t>(fx), iy = static_cast<std::uint32_t>(fy);
  const std::size_t b = std::size_t{iy / codec::kBlockSide} * m.layout.bx + ix / codec::kBlockSide;
  const unsigned j = (iy % codec::kBlockSide) * codec::kBlockSide + ix % codec::kBlockSide;
  std::size_t n;
  const std::uint8_t* blk = m.block(slot, b, n);
  return codec::block_shaded(blk, n, j, static_cast<std::uint32_t>(fz), m.value_bytes)
             ? Light::kShaded
             : Light::kSunlit;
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
  std::vector<CellRange> buffer;
  const double cells = static_cast<double>(g.columns()) * g.nz;
  for (std::size_t i = 0; i < a.slot_count(); ++i) {
    const AtlasSlot s = a.slot(i);
    std::uint64_t shaded = 0;
    for (std::uint32_t iy = 0; iy < g.ny; ++iy) {
      for (std::uint32_t ix = 0; ix < g.nx; ++ix) {
        for (const CellRange& r : a.column(i, ix, iy, buffer)) shaded += r.k1 - r.k0;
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
