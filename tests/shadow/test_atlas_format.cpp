// Shadow atlas file format version 2 (docs/atlas.md, "File format"): random slots of every block
// kind written and read back equal to the input at every column and cell, sizes from the
// documented layout, deterministic bytes, corrupt and truncated files refused naming the problem.
#include "helio/mapping/errors.hpp"
#include "helio/shadow/atlas.hpp"

#include <gtest/gtest.h>
#include <openssl/evp.h>
#include <zlib.h>

#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>

namespace helio::shadow {
namespace {

namespace fs = std::filesystem;
using Column = std::vector<CellRange>;

constexpr std::uint32_t kSide = 16;  // block edge, columns (docs/atlas.md)

fs::path temp_file(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("helio_atlas_format_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

std::vector<char> read_bytes(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}
void write_bytes(const fs::path& f, const std::vector<char>& b) {
  std::ofstream out(f, std::ios::binary | std::ios::trunc);
  out.write(b.data(), static_cast<std::streamsize>(b.size()));
}

SlotShadow to_slot(const std::vector<Column>& cols) {
  SlotShadow s;
  s.offsets.push_back(0);
  for (const Column& c : cols) {
    s.ranges.insert(s.ranges.end(), c.begin(), c.end());
    s.offsets.push_back(static_cast<std::uint32_t>(s.ranges.size()));
  }
  return s;
}

/// A random column of a grid nz cells high: empty, one ground range, one floating range, a few
/// ranges, or a comb [0,1), [2,3), ... (the most ranges a column can have).
Column random_column(std::mt19937_64& rng, std::uint32_t nz, int kind) {
  std::uniform_int_distribution<std::uint32_t> K(0, nz);
  Column c;
  if (kind == 1) c.push_back({0, static_cast<std::uint16_t>(std::max(1u, K(rng)))});
  if (kind == 2 && nz >= 2) {
    const std::uint32_t k0 = 1 + K(rng) % (nz - 1);
    c.push_back(
        {static_cast<std::uint16_t>(k0), static_cast<std::uint16_t>(k0 + 1 + K(rng) % (nz - k0))});
  }
  if (kind == 3 && nz >= 3) {
    const std::uint32_t m = 2 + K(rng) % std::min<std::uint32_t>(40, (nz + 1) / 2 - 1);
    std::set<std::uint32_t> cuts;
    while (cuts.size() < 2 * m) cuts.insert(K(rng));
    const std::vector<std::uint32_t> v(cuts.begin(), cuts.end());
    for (std::size_t i = 0; i < v.size(); i += 2) {
      c.push_back({static_cast<std::uint16_t>(v[i]), static_cast<std::uint16_t>(v[i + 1])});
    }
  }
  if (kind == 4) {
    for (std::uint32_t k = 0; k + 1 <= nz; k += 2) {
      c.push_back({static_cast<std::uint16_t>(k), static_cast<std::uint16_t>(k + 1)});
    }
  }
  return c;
}

/// A slot of nx x ny columns whose blocks are, block by block, all sunlit, all shaded, all
/// sunlit or ground ranges (with any k1, or k1 within 15 of each other), or random mixes of every
/// column kind (`comb` adds comb columns).
std::vector<Column> random_slot(std::mt19937_64& rng, std::uint32_t nx, std::uint32_t ny,
                                std::uint32_t nz, bool comb) {
  std::vector<Column> cols(std::size_t{nx} * ny);
  std::uniform_int_distribution<int> Kind(0, comb ? 4 : 3), Pattern(0, 4);
  const std::uint32_t bx = (nx + kSide - 1) / kSide, by = (ny + kSide - 1) / kSide;
  for (std::uint32_t b = 0; b < bx * by; ++b) {
    const int pattern = Pattern(rng);
    const std::uint32_t base = 1 + static_cast<std::uint32_t>(rng() % std::max(1u, nz - 15));
    for (std::uint32_t ly = 0; ly < kSide; ++ly)
      for (std::uint32_t lx = 0; lx < kSide; ++lx) {
        const std::uint32_t ix = (b % bx) * kSide + lx, iy = (b / bx) * kSide + ly;
        if (ix >= nx || iy >= ny) continue;
        Column& c = cols[std::size_t{iy} * nx + ix];
        if (pattern == 1) c = {{0, static_cast<std::uint16_t>(nz)}};
        if (pattern == 2) c = random_column(rng, nz, static_cast<int>(rng() % 2));
        if (pattern == 3) c = random_column(rng, nz, Kind(rng));
        if (pattern == 4 && rng() % 3 != 0) {  // ground ranges whose k1 lie within 15
          c = {{0, static_cast<std::uint16_t>(std::min<std::uint32_t>(nz, base + rng() % 16))}};
        }
      }
  }
  return cols;
}

AtlasData make_data(std::uint32_t nx, std::uint32_t ny, std::uint32_t nz,
                    const std::vector<std::vector<Column>>& slots) {
  AtlasData d;
  d.bundle_id = "format-test";
  d.origin = {43.73, 7.42, 0};
  d.grid = {-8.0, 3.5, -2.0, 0.5, nx, ny, nz};
  d.mesh_top_z_m = d.grid.z_top_m();
  d.step_s = 900;
  for (std::size_t i = 0; i < slots.size(); ++i) {
    d.slots.push_back({UtcTime{1e9 + 900.0 * static_cast<double>(i)}, {0.3, -0.5, 0.81}});
    d.shadows.push_back(to_slot(slots[i]));
  }
  return d;
}

/// Expects every column of every slot of `a` to equal `truth`, and lookup at cell centres
/// (every cell, or for tall grids each range's boundary cells and a sample) to say shaded
/// exactly where `truth` has a range.
void expect_equal(const Atlas& a, const std::vector<std::vector<Column>>& truth) {
  const AtlasGrid& g = a.grid();
  ASSERT_EQ(a.slot_count(), truth.size());
  std::vector<CellRange> buffer;
  for (std::size_t s = 0; s < truth.size(); ++s)
    for (std::uint32_t iy = 0; iy < g.ny; ++iy)
      for (std::uint32_t ix = 0; ix < g.nx; ++ix) {
        const Column& want = truth[s][std::size_t{iy} * g.nx + ix];
        const auto got = a.column(s, ix, iy, buffer);
        ASSERT_TRUE(std::equal(got.begin(), got.end(), want.begin(), want.end()))
            << "slot " << s << " column " << ix << "," << iy;
        std::vector<std::uint32_t> ks;
        if (g.nz <= 256) {
          for (std::uint32_t k = 0; k < g.nz; ++k) ks.push_back(k);
        } else {
          for (std::size_t i = 0; i < want.size(); ++i) {
            if (i == 64 && want.size() > 128) i = want.size() - 64;  // a comb: both ends
            const CellRange& r = want[i];
            for (const int k : {r.k0 - 1, int{r.k0}, r.k1 - 1, int{r.k1}}) {
              if (k >= 0 && k < static_cast<int>(g.nz)) ks.push_back(static_cast<std::uint32_t>(k));
            }
          }
          for (std::uint32_t k = 0; k < g.nz; k += 997) ks.push_back(k);
          ks.push_back(g.nz - 1);
        }
        for (const std::uint32_t k : ks) {
          const bool shaded = std::any_of(
              want.begin(), want.end(), [&](const CellRange& r) { return k >= r.k0 && k < r.k1; });
          ASSERT_EQ(a.lookup(g.cell_centre(ix, iy, k), s) == Light::kShaded, shaded)
              << "slot " << s << " column " << ix << "," << iy << " cell " << k;
        }
      }
}

TEST(AtlasFormat, RandomSlotsOfEveryBlockKindRoundTrip) {
  std::mt19937_64 rng(13);
  struct Case {
    std::uint32_t nx, ny, nz;
    bool comb;
  };
  // nz 1 (one cell), 255 (the largest with 1-byte values), 256, 65535 (the limit, with comb
  // columns of 32768 ranges: blocks whose data exceed 64 KiB); partial edge blocks; one column.
  const Case cases[] = {{37, 21, 1, false},     {40, 33, 255, true}, {17, 16, 256, true},
                        {18, 17, 65535, false}, {3, 2, 65535, true}, {1, 1, 7, true}};
  for (const Case& c : cases) {
    std::vector<std::vector<Column>> slots;
    for (int s = 0; s < 3; ++s) slots.push_back(random_slot(rng, c.nx, c.ny, c.nz, c.comb));
    if (c.comb) slots[0][0] = random_column(rng, c.nz, 4);           // at nz 65535: a wide block
    slots.push_back(std::vector<Column>(std::size_t{c.nx} * c.ny));  // empty: all sunlit
    slots.push_back(std::vector<Column>(std::size_t{c.nx} * c.ny,
                                        Column{{0, static_cast<std::uint16_t>(c.nz)}}));  // full
    const fs::path file = temp_file("random.atlas");
    write_atlas(make_data(c.nx, c.ny, c.nz, slots), file);
    const Atlas a = Atlas::open(file, "format-test");
    SCOPED_TRACE("grid " + std::to_string(c.nx) + "x" + std::to_string(c.ny) + "x" +
                 std::to_string(c.nz));
    expect_equal(a, slots);
    fs::remove(file);
  }
}

TEST(AtlasFormat, SizesFollowTheDocumentedLayout) {
  // 40 x 20 columns: 3 x 2 blocks. Header 256, slot table 48 per slot, index 8 per block + 8 per
  // slot, trailing SHA-256 32; an all-sunlit block takes 0 bytes, an all-shaded one 1 byte, a
  // mixed one 1 + 64 (codes) + 16 (prefixes) + its data (1 byte per cell index when
  // nz <= 255), a ground block (only sunlit columns and ranges from the ground) 1 + 32 (map) + 1
  // per shaded column, or 1 + 32 + 1 (the least k1) + 4 bits per shaded column when all its
  // k1 lie within 15 of the least and that is smaller.
  const std::uint32_t nx = 40, ny = 20, nz = 30;
  std::vector<Column> sunlit(nx * ny), shaded(nx * ny, Column{{0, nz}}), one(nx * ny);
  one[5] = {{0, 3}};            // block 0: one ground range, 1 byte
  one[41] = {{4, 9}};           // block 0: one floating range, 2 bytes
  one[700] = {{0, 2}, {5, 6}};  // block 4 (ix 20, iy 17): a list, 1 + 2 * 2 bytes
  std::vector<Column> ground(nx * ny);
  ground[2] = {{0, 30}};  // block 0
  ground[35] = {{0, 1}};  // block 2 (ix 35, iy 0)
  ground[75] = {{0, 7}};  // block 2 (ix 35, iy 1): 2 values, 1 byte each
  const std::uint16_t near[5] = {10, 12, 20, 11, 25}, spread[5] = {1, 17, 3, 4, 5};
  for (int i = 0; i < 5; ++i) {
    ground[16 + i] = {{0, near[i]}};              // block 1: k1 within 15 of the least, 4 bits
    ground[16 * 40 + 16 + i] = {{0, spread[i]}};  // block 4: 16 apart, 1 byte each
  }
  const fs::path file = temp_file("sizes.atlas");
  write_atlas(make_data(nx, ny, nz, {sunlit, shaded, one, ground}), file);
  const std::size_t blocks = 6, slots = 4, directory = 256 + slots * (48 + 8 * (blocks + 1));
  const std::size_t mixed = 1 + 64 + 16, ground_head = 1 + 32;
  EXPECT_EQ(fs::file_size(file), directory + 0 + 6 * 1 + (mixed + 3) + (mixed + 5) +
                                     (ground_head + 1) + (ground_head + 2) + (ground_head + 1 + 3) +
                                     (ground_head + 5) + 32);
  expect_equal(Atlas::open(file), {sunlit, shaded, one, ground});
  // No slot at all: the header and the digest.
  write_atlas(make_data(nx, ny, nz, {}), file);
  EXPECT_EQ(fs::file_size(file), 256u + 32u);
  EXPECT_EQ(Atlas::open(file).slot_count(), 0u);
  fs::remove(file);
}

TEST(AtlasFormat, SameDataGivesTheSameBytes) {
  std::mt19937_64 rng(5);
  const std::vector<std::vector<Column>> slots = {random_slot(rng, 50, 40, 200, true),
                                                  random_slot(rng, 50, 40, 200, false)};
  const fs::path f1 = temp_file("a.atlas"), f2 = temp_file("b.atlas");
  write_atlas(make_data(50, 40, 200, slots), f1);
  write_atlas(make_data(50, 40, 200, slots), f2);
  EXPECT_EQ(read_bytes(f1), read_bytes(f2));
  EXPECT_EQ(Atlas::open(f1).sha256(), Atlas::open(f2).sha256());
  fs::remove(f1);
  fs::remove(f2);
}

TEST(AtlasFormat, InvalidRangesAreNotWritten) {
  const fs::path file = temp_file("bad.atlas");
  for (const Column& bad :
       {Column{{3, 3}}, Column{{0, 31}}, Column{{0, 4}, {4, 6}}, Column{{5, 8}, {1, 2}}}) {
    std::vector<Column> cols(4 * 4);
    cols[6] = bad;
    EXPECT_THROW(write_atlas(make_data(4, 4, 30, {cols}), file), RangeError);
  }
  EXPECT_FALSE(fs::exists(file));
}

class AtlasFormatFile : public ::testing::Test {
 protected:
  // 40 x 40 columns (3 x 3 blocks), 3 slots of random mixed blocks; slot 1, block 4 (the
  // centre block) made mixed so a byte of it can be flipped.
  void SetUp() override {
    std::mt19937_64 rng(99);
    for (int s = 0; s < 3; ++s) slots_.push_back(random_slot(rng, kN, kN, 60, false));
    for (std::uint32_t iy = 16; iy < 32; ++iy)
      for (std::uint32_t ix = 16; ix < 32; ++ix) {
        slots_[1][iy * kN + ix] = random_column(rng, 60, static_cast<int>((ix + iy) % 4));
      }
    file_ = temp_file("corrupt.atlas");
    write_atlas(make_data(kN, kN, 60, slots_), file_);
  }
  void TearDown() override { fs::remove(file_); }

  /// File offset of block b of slot s and its length, read from the documented layout:
  /// slot table entry at 256 + 48 s holds the slot's data offset at +32; the slot's index of
  /// (blocks + 1) entries (uint32 offset, uint32 CRC-32) follows the slot table.
  std::pair<std::size_t, std::size_t> block_at(const std::vector<char>& b, std::size_t s,
                                               std::size_t blk) const {
    std::uint64_t data = 0;
    std::memcpy(&data, b.data() + 256 + 48 * s + 32, 8);
    const std::size_t index = 256 + 48 * 3 + s * (kBlocks + 1) * 8 + blk * 8;
    std::uint32_t off0 = 0, off1 = 0;
    std::memcpy(&off0, b.data() + index, 4);
    std::memcpy(&off1, b.data() + index + 8, 4);
    return {data + off0, off1 - off0};
  }
  void expect_refused(const std::vector<std::string>& parts) const {
    try {
      (void)Atlas::open(file_);
      ADD_FAILURE() << "accepted a bad atlas";
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(file_.string()), std::string::npos) << m;
      for (const auto& p : parts) EXPECT_NE(m.find(p), std::string::npos) << m;
    }
  }

  static constexpr std::uint32_t kN = 40;
  static constexpr std::size_t kBlocks = 9;
  std::vector<std::vector<Column>> slots_;
  fs::path file_;
};

TEST_F(AtlasFormatFile, FlippedByteInABlockIsRefusedNamingSlotAndBlock) {
  auto b = read_bytes(file_);
  const auto [at, n] = block_at(b, 1, 4);
  ASSERT_GT(n, 81u);  // a mixed block
  b[at + n / 2] ^= 0x04;
  write_bytes(file_, b);
  expect_refused({"slot 1, block 4", "ix 16..31, iy 16..31", "checksum mismatch (CRC-32)"});
}

TEST_F(AtlasFormatFile, BadBlockWithValidChecksumsIsRefused) {
  // A column code set on the last column of block 4 in slot 1 without data for it: the block
  // is re-signed (CRC-32 in the index, so the directory CRC at byte 192 and the SHA-256 too),
  // and the structure check still refuses it.
  auto b = read_bytes(file_);
  const auto [at, n] = block_at(b, 1, 4);
  b[at + 1 + 63] = static_cast<char>(b[at + 1 + 63] | 0xc0);  // code of column 255 := list
  const auto* u = reinterpret_cast<const Bytef*>(b.data());
  const uLong crc0 = ::crc32(0L, Z_NULL, 0);
  const auto block_crc = static_cast<std::uint32_t>(::crc32(crc0, u + at, static_cast<uInt>(n)));
  std::memcpy(b.data() + 256 + 48 * 3 + (kBlocks + 1) * 8 + 4 * 8 + 4, &block_crc, 4);
  std::memset(b.data() + 192, 0, 4);
  const std::size_t directory = 256 + 48 * 3 + 3 * (kBlocks + 1) * 8;
  const auto dir_crc = static_cast<std::uint32_t>(::crc32(crc0, u, static_cast<uInt>(directory)));
  std::memcpy(b.data() + 192, &dir_crc, 4);
  unsigned char d[32];
  unsigned int len = 0;
  EVP_Digest(b.data(), b.size() - 32, d, &len, EVP_sha256(), nullptr);
  std::memcpy(b.data() + b.size() - 32, d, 32);
  write_bytes(file_, b);
  expect_refused({"slot 1, block 4"});
}

TEST_F(AtlasFormatFile, TruncatedOrExtendedFileIsRefused) {
  auto b = read_bytes(file_);
  b.push_back(0);
  write_bytes(file_, b);
  expect_refused({"truncated or extended"});
  b.resize(b.size() / 2);
  write_bytes(file_, b);
  expect_refused({"truncated or extended"});
  b.resize(200);
  write_bytes(file_, b);
  expect_refused({"shorter than the header"});
}

TEST_F(AtlasFormatFile, TrailingDigestIsVerified) {
  auto b = read_bytes(file_);
  b.back() ^= 0x01;
  write_bytes(file_, b);
  expect_refused({"SHA-256"});
}

TEST_F(AtlasFormatFile, VersionOneIsRefusedWithAMessageToRebuild) {
  auto b = read_bytes(file_);
  b[8] = 1;
  write_bytes(file_, b);
  expect_refused({"version 1", "rebuild"});
}

}  // namespace
}  // namespace helio::shadow
