// Shadow atlas, file format version 2: encoding, checking and decoding the blocks of a slot.
#include "atlas_codec.hpp"

#include "helio/mapping/errors.hpp"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <limits>

namespace helio::shadow::codec {

namespace {

void put_value(std::vector<std::uint8_t>& out, std::uint32_t v, unsigned w) {
  out.push_back(static_cast<std::uint8_t>(v & 0xff));
  if (w == 2) out.push_back(static_cast<std::uint8_t>(v >> 8));
}

/// Throws unless `col` is sorted, disjoint, non-touching and inside [0, nz].
void check_input_column(std::span<const CellRange> col, std::uint32_t nz, const std::string& where,
                        std::size_t c) {
  std::uint32_t prev_end = 0;
  for (std::size_t r = 0; r < col.size(); ++r) {
    const CellRange cr = col[r];
    if (!(cr.k0 < cr.k1) || cr.k1 > nz || (r > 0 && cr.k0 <= prev_end)) {
      throw RangeError(where + "column " + std::to_string(c) + " has an invalid cell range");
    }
    prev_end = cr.k1;
  }
}

unsigned code_of(std::span<const CellRange> col) {
  if (col.empty()) return kSunlit;
  if (col.size() > 1) return kList;
  return col[0].k0 == 0 ? kGround : kFloating;
}

void put_column(std::vector<std::uint8_t>& data, std::span<const CellRange> col, unsigned w) {
  switch (code_of(col)) {
    case kSunlit:
      return;
    case kGround:
      put_value(data, col[0].k1, w);
      return;
    case kFloating:
      put_value(data, col[0].k0, w);
      put_value(data, col[0].k1, w);
      return;
    default:
      put_value(data, static_cast<std::uint32_t>(col.size()), w);
      for (const CellRange& r : col) {
        put_value(data, r.k0, w);
        put_value(data, r.k1, w);
      }
  }
}

/// Appends a ground block: map of the shaded columns, then their k1 in column order.
void encode_ground_block(const SlotShadow& s, const AtlasGrid& g, std::uint32_t x0,
                         std::uint32_t y0, std::uint32_t cx, std::uint32_t cy,
                         std::vector<std::uint8_t>& out) {
  const unsigned w = value_bytes(g.nz);
  std::array<std::uint64_t, kMapWords> map{};
  std::vector<std::uint32_t> k1s;
  for (unsigned j = 0; j < kBlockColumns; ++j) {
    const std::uint32_t lx = j % kBlockSide, ly = j / kBlockSide;
    if (lx >= cx || ly >= cy) continue;
    const auto col = s.column(std::size_t{y0 + ly} * g.nx + x0 + lx);
    if (col.empty()) continue;
    map[j / 64] |= std::uint64_t{1} << (j % 64);
    k1s.push_back(col[0].k1);
  }
  const auto [lo, hi] = std::minmax_element(k1s.begin(), k1s.end());
  const std::uint32_t base = *lo;
  const bool nibbles = *hi - base <= kNibbleMax && w + (k1s.size() + 1) / 2 < k1s.size() * w;
  out.push_back(nibbles ? kGroundNibble : kGroundOnly);
  for (const std::uint64_t m : map) {
    for (int b = 0; b < 8; ++b) out.push_back(static_cast<std::uint8_t>(m >> (8 * b)));
  }
  if (!nibbles) {
    for (const std::uint32_t k1 : k1s) put_value(out, k1, w);
    return;
  }
  put_value(out, base, w);
  for (std::size_t i = 0; i < k1s.size(); i += 2) {
    const std::uint32_t high = i + 1 < k1s.size() ? k1s[i + 1] - base : 0;  // padding: 0
    out.push_back(static_cast<std::uint8_t>((k1s[i] - base) | (high << 4)));
  }
}

/// Appends block (bx, by) of slot `s` to `out`.
void encode_block(const SlotShadow& s, const AtlasGrid& g, std::uint32_t bx, std::uint32_t by,
                  std::vector<std::uint8_t>& out) {
  const unsigned w = value_bytes(g.nz);
  const std::uint32_t x0 = bx * kBlockSide, y0 = by * kBlockSide;
  const std::uint32_t cx = std::min(kBlockSide, g.nx - x0), cy = std::min(kBlockSide, g.ny - y0);
  bool all_sunlit = true, all_shaded = true, ground_only = true;
  for (std::uint32_t ly = 0; ly < cy; ++ly) {
    for (std::uint32_t lx = 0; lx < cx; ++lx) {
      const auto col = s.column(std::size_t{y0 + ly} * g.nx + x0 + lx);
      all_sunlit = all_sunlit && col.empty();
      all_shaded = all_shaded && col.size() == 1 && col[0].k0 == 0 && col[0].k1 == g.nz;
      ground_only = ground_only && (col.empty() || (col.size() == 1 && col[0].k0 == 0));
    }
  }
  if (all_sunlit) return;
  if (all_shaded) {
    out.push_back(kAllShaded);
    return;
  }
  if (ground_only) {
    encode_ground_block(s, g, x0, y0, cx, cy, out);
    return;
  }
  std::array<std::uint64_t, kWords> codes{};
  std::array<std::uint32_t, kWords> prefix{};
  std::vector<std::uint8_t> data;
  for (unsigned j = 0; j < kBlockColumns; ++j) {
    if (j % kCodesPerWord == 0) prefix[j / kCodesPerWord] = static_cast<std::uint32_t>(data.size());
    const std::uint32_t lx = j % kBlockSide, ly = j / kBlockSide;
    if (lx >= cx || ly >= cy) continue;  // outside the grid: sunlit
    const auto col = s.column(std::size_t{y0 + ly} * g.nx + x0 + lx);
    codes[j / kCodesPerWord] |= std::uint64_t{code_of(col)} << (2 * (j % kCodesPerWord));
    put_column(data, col, w);
  }
  const bool wide = data.size() > kNarrowLimit;
  out.push_back(wide ? kMixedWide : kMixedNarrow);
  for (const std::uint64_t c : codes) {
    for (int b = 0; b < 8; ++b) out.push_back(static_cast<std::uint8_t>(c >> (8 * b)));
  }
  const std::size_t nb = prefix_bytes(wide ? kMixedWide : kMixedNarrow);
  for (const std::uint32_t v : prefix) {
    for (std::size_t b = 0; b < nb; ++b) out.push_back(static_cast<std::uint8_t>(v >> (8 * b)));
  }
  out.insert(out.end(), data.begin(), data.end());
}

}  // namespace

std::uint32_t crc32_of(const std::uint8_t* p, std::size_t n) {
  uLong crc = ::crc32(0L, Z_NULL, 0);
  while (n > 0) {  // zlib takes uInt lengths
    const uInt chunk = static_cast<uInt>(std::min<std::size_t>(n, 1u << 30));
    crc = ::crc32(crc, p, chunk);
    p += chunk;
    n -= chunk;
  }
  return static_cast<std::uint32_t>(crc);
}

EncodedSlot encode_slot(const SlotShadow& s, const AtlasGrid& g, const std::string& where) {
  for (std::size_t c = 0; c < g.columns(); ++c) check_input_column(s.column(c), g.nz, where, c);
  const BlockLayout L = block_layout(g);
  EncodedSlot e;
  e.offsets.reserve(L.blocks() + 1);
  e.crcs.reserve(L.blocks());
  for (std::uint32_t by = 0; by < L.by; ++by) {
    for (std::uint32_t bx = 0; bx < L.bx; ++bx) {
      const std::size_t start = e.data.size();
      e.offsets.push_back(static_cast<std::uint32_t>(start));
      encode_block(s, g, bx, by, e.data);
      if (e.data.size() > std::numeric_limits<std::uint32_t>::max()) {
        throw RangeError(where + "encoded slot over 4 GiB, the format's limit per slot");
      }
      e.crcs.push_back(crc32_of(e.data.data() + start, e.data.size() - start));
    }
  }
  e.offsets.push_back(static_cast<std::uint32_t>(e.data.size()));
  return e;
}

namespace {

/// Checks the data of one column with code c at d (bytes_left available): values inside
/// [0, nz], ranges increasing with gaps. Returns its size, or 0 when invalid.
std::size_t check_column(unsigned c, const std::uint8_t* d, std::size_t bytes_left,
                         std::uint32_t nz, unsigned w) {
  if (c == kSunlit) return 0;
  if (bytes_left < w) return 0;
  if (c == kGround) {
    const std::uint32_t k1 = load_value(d, w);
    return k1 >= 1 && k1 <= nz ? w : 0;
  }
  if (c == kFloating) {
    if (bytes_left < 2 * w) return 0;
    const std::uint32_t k0 = load_value(d, w), k1 = load_value(d + w, w);
    return k0 >= 1 && k0 < k1 && k1 <= nz ? 2 * w : 0;
  }
  const std::uint32_t count = load_value(d, w);
  const std::size_t size = w + 2 * std::size_t{w} * count;
  if (count < 2 || bytes_left < size) return 0;
  std::uint32_t prev_end = 0;
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::uint32_t k0 = load_value(d + w + 2 * w * i, w);
    const std::uint32_t k1 = load_value(d + 2 * w + 2 * w * i, w);
    if (!(k0 < k1) || k1 > nz || (i > 0 && k0 <= prev_end)) return 0;
    prev_end = k1;
  }
  return size;
}

std::string check_ground_block(const std::uint8_t* p, std::size_t n, std::uint32_t cols_x,
                               std::uint32_t cols_y, std::uint32_t nz) {
  if (n < kGroundHead) return "ground block shorter than its map";
  const unsigned w = value_bytes(nz);
  std::size_t shaded = 0;
  for (unsigned j = 0; j < kBlockColumns; ++j) {
    if (((load_u64(p + 1 + 8 * (j / 64)) >> (j % 64)) & 1u) == 0) continue;
    if (j % kBlockSide >= cols_x || j / kBlockSide >= cols_y) {
      return "column outside the grid is not sunlit";
    }
    ++shaded;
  }
  const bool nibbles = p[0] == kGroundNibble;
  const std::size_t size = kGroundHead + (nibbles ? w + (shaded + 1) / 2 : shaded * w);
  if (n != size || (nibbles && shaded == 0)) return "ground block size does not match its map";
  if (nibbles && shaded % 2 == 1 && (p[n - 1] >> 4) != 0) return "ground block padding not zero";
  for (std::size_t i = 0; i < shaded; ++i) {
    const std::uint8_t* q = p + kGroundHead;
    const std::uint32_t k1 = nibbles ? load_value(q, w) + ((q[w + i / 2] >> (4 * (i % 2))) & 15u)
                                     : load_value(q + i * w, w);
    if (k1 < 1 || k1 > nz) return "ground block has an invalid cell range";
  }
  return {};
}

}  // namespace

std::string check_block(const std::uint8_t* p, std::size_t n, std::uint32_t cols_x,
                        std::uint32_t cols_y, std::uint32_t nz) {
  if (n == 0) return {};
  if (p[0] == kAllShaded) return n == 1 ? std::string() : "all-shaded block longer than 1 byte";
  if (p[0] == kGroundOnly || p[0] == kGroundNibble) {
    return check_ground_block(p, n, cols_x, cols_y, nz);
  }
  if (p[0] != kMixedNarrow && p[0] != kMixedWide) return "unknown block kind";
  const std::size_t head = 1 + kCodeBytes + kWords * prefix_bytes(p[0]);
  if (n < head) return "block shorter than its column codes";
  const unsigned w = value_bytes(nz);
  const std::uint8_t* data = data_section(p);
  const std::size_t data_bytes = n - head;
  if ((p[0] == kMixedWide) != (data_bytes > kNarrowLimit)) return "block width does not fit";
  std::size_t off = 0;
  for (unsigned word = 0; word < kWords; ++word) {
    const std::uint8_t* at = p + 1 + kCodeBytes + word * prefix_bytes(p[0]);
    std::uint32_t prefix = 0;
    std::memcpy(&prefix, at, prefix_bytes(p[0]));
    if (prefix != off) return "block prefix offset " + std::to_string(word) + " is wrong";
    const std::uint64_t bits = load_u64(p + 1 + 8 * word);
    for (unsigned f = 0; f < kCodesPerWord; ++f) {
      const unsigned j = word * kCodesPerWord + f;
      const unsigned c = static_cast<unsigned>(bits >> (2 * f)) & 3u;
      if (c == kSunlit) continue;
      if (j % kBlockSide >= cols_x || j / kBlockSide >= cols_y) {
        return "column outside the grid is not sunlit";
      }
      const std::size_t size = check_column(c, data + off, data_bytes - off, nz, w);
      if (size == 0) return "column " + std::to_string(j) + " of the block is invalid";
      off += size;
    }
  }
  if (off != data_bytes) return "block data longer than its columns use";
  return {};
}

void decode_column(const std::uint8_t* p, std::size_t n, unsigned j, std::uint32_t nz,
                   std::vector<CellRange>& out) {
  if (n == 0) return;
  if (p[0] == kAllShaded) {
    out.push_back({0, static_cast<std::uint16_t>(nz)});
    return;
  }
  const unsigned w = value_bytes(nz);
  if (p[0] == kGroundOnly || p[0] == kGroundNibble) {
    const std::uint32_t k1 = ground_k1(p, j, w);
    if (k1 > 0) out.push_back({0, static_cast<std::uint16_t>(k1)});
    return;
  }
  unsigned code;
  const std::uint8_t* d = column_data(p, j, w, code);
  auto v = [&](const std::uint8_t* q) { return static_cast<std::uint16_t>(load_value(q, w)); };
  switch (code) {
    case kSunlit:
      return;
    case kGround:
      out.push_back({0, v(d)});
      return;
    case kFloating:
      out.push_back({v(d), v(d + w)});
      return;
    default: {
      const std::uint32_t count = load_value(d, w);
      for (std::uint32_t i = 0; i < count; ++i) {
        out.push_back({v(d + w + 2 * w * i), v(d + 2 * w + 2 * w * i)});
      }
    }
  }
}

}  // namespace helio::shadow::codec
