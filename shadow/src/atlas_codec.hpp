// Shadow atlas, file format version 2: the block encoding of one slot (docs/atlas.md, "File
// format"). Internal to helio::shadow: atlas_file.cpp writes and maps files, this encodes and
// decodes the blocks of 16 x 16 columns a slot is cut into.
//
// A block's payload is empty (every column sunlit), one byte kAllShaded (every column [0, nz)),
// a ground block (every column sunlit or one range from the ground [0, k1)): the kind byte, a
// 256-bit map of the shaded columns in 4 little-endian 64-bit words, then k1 of each shaded
// column in column order (or, when they lie within 15 of their least, that least k1 and
// k1 - least in 4 bits each, low nibble first); or a mixed block: the kind byte, 256 two-bit column
// codes in 8 little-endian 64-bit words, 8 prefix offsets (uint16, or uint32 in a wide block)
// saying where each word's first column's data starts, then the data of the columns that are not
// sunlit, in column order. Values (cell indices and range counts) take w bytes, w = 1 when nz <=
// 255, else 2.
#pragma once

#include "helio/shadow/atlas.hpp"

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace helio::shadow::codec {

inline constexpr std::uint32_t kBlockSide = 16;  ///< Columns per block edge.
inline constexpr std::uint32_t kBlockColumns = kBlockSide * kBlockSide;
inline constexpr std::uint32_t kCodesPerWord = 32;  ///< Two-bit codes per 64-bit word.
inline constexpr std::uint32_t kWords = kBlockColumns / kCodesPerWord;
inline constexpr std::size_t kCodeBytes = kWords * 8;
inline constexpr std::size_t kNarrowLimit = 0xffff;  ///< Largest data section of a narrow block.

/// First byte of a non-empty block payload.
enum BlockKind : std::uint8_t {
  kAllShaded = 1,
  kMixedNarrow = 2,
  kMixedWide = 3,
  kGroundOnly = 4,
  kGroundNibble = 5,  ///< Ground block whose k1 lie within base..base+15: 4 bits each.
};
inline constexpr std::uint32_t kMapWords = kBlockColumns / 64;  ///< Words of a ground block's map.
inline constexpr std::size_t kGroundHead = 1 + kMapWords * 8;   ///< Kind byte and map.
inline constexpr std::uint32_t kNibbleMax = 15;  ///< Largest k1 - base of a kGroundNibble block.
/// Two-bit code of a column in a mixed block.
enum ColumnCode : unsigned {
  kSunlit = 0,    ///< No range, no data.
  kGround = 1,    ///< One range [0, k1): data k1.
  kFloating = 2,  ///< One range [k0, k1), k0 > 0: data k0, k1.
  kList = 3,      ///< Two or more ranges: data n, then n pairs k0, k1.
};

/// Bytes per stored value: 1 when every cell index and count fits in a byte.
inline unsigned value_bytes(std::uint32_t nz) { return nz <= 255 ? 1 : 2; }

/// Blocks along x and y covering the grid (edge blocks may be partial).
struct BlockLayout {
  std::uint32_t bx = 0, by = 0;
  std::size_t blocks() const { return std::size_t{bx} * by; }
};
inline BlockLayout block_layout(const AtlasGrid& g) {
  return {(g.nx + kBlockSide - 1) / kBlockSide, (g.ny + kBlockSide - 1) / kBlockSide};
}

/// One slot encoded: block payloads back to back, offsets (blocks + 1) into them, a CRC-32 per
/// block payload (zlib's crc32).
struct EncodedSlot {
  std::vector<std::uint8_t> data;
  std::vector<std::uint32_t> offsets;
  std::vector<std::uint32_t> crcs;
};

/// Encodes `s` on grid `g`. Throws RangeError (prefixed by `where`) when a column's ranges are
/// not sorted, disjoint, non-touching and inside [0, nz], or the slot's payload exceeds 4 GiB.
EncodedSlot encode_slot(const SlotShadow& s, const AtlasGrid& g, const std::string& where);

/// CRC-32 (zlib) of n bytes.
std::uint32_t crc32_of(const std::uint8_t* p, std::size_t n);

/// Checks a block payload of n bytes for a block with cols_x x cols_y columns inside the grid:
/// kind, sizes, prefix offsets, every column's ranges valid, columns outside the grid sunlit,
/// the data section used exactly. Returns "" when valid, else the problem.
std::string check_block(const std::uint8_t* p, std::size_t n, std::uint32_t cols_x,
                        std::uint32_t cols_y, std::uint32_t nz);

/// Appends the ranges of column j (= local_y * 16 + local_x) of a valid block payload to out.
void decode_column(const std::uint8_t* p, std::size_t n, unsigned j, std::uint32_t nz,
                   std::vector<CellRange>& out);

// --- The query path (inline: Atlas::lookup calls it per point). -----------------------------

inline std::uint32_t load_value(const std::uint8_t* p, unsigned w) {
  return w == 1 ? p[0] : static_cast<std::uint32_t>(p[0] | (p[1] << 8));
}
inline std::uint64_t load_u64(const std::uint8_t* p) {
  std::uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}
/// Bytes of a column's data with code c starting at d.
inline std::size_t column_bytes(unsigned c, const std::uint8_t* d, unsigned w) {
  if (c == kSunlit) return 0;
  if (c == kGround) return w;
  if (c == kFloating) return 2 * std::size_t{w};
  return w + 2 * std::size_t{w} * load_value(d, w);
}
inline std::size_t prefix_bytes(std::uint8_t kind) { return kind == kMixedWide ? 4 : 2; }
inline const std::uint8_t* data_section(const std::uint8_t* p) {
  return p + 1 + kCodeBytes + kWords * prefix_bytes(p[0]);
}

/// Column j's code in a mixed block, and (when not sunlit) its data.
inline const std::uint8_t* column_data(const std::uint8_t* p, unsigned j, unsigned w,
                                       unsigned& code) {
  constexpr std::uint64_t kLow = 0x5555555555555555ull;
  const unsigned word = j / kCodesPerWord, field = j % kCodesPerWord;
  const std::uint64_t bits = load_u64(p + 1 + 8 * word);
  code = static_cast<unsigned>(bits >> (2 * field)) & 3u;
  if (code == kSunlit) return nullptr;
  const std::uint8_t* at = p + 1 + kCodeBytes + word * prefix_bytes(p[0]);
  std::size_t off;
  if (p[0] == kMixedWide) {
    std::uint32_t v;
    std::memcpy(&v, at, 4);
    off = v;
  } else {
    off = load_value(at, 2);
  }
  const std::uint8_t* data = data_section(p);
  const std::uint64_t below = bits & ((std::uint64_t{1} << (2 * field)) - 1);
  const std::uint64_t lo = below & kLow, hi = (below >> 1) & kLow;
  if ((lo & hi) == 0) {
    // Only fixed-size columns before j in this word: ground w bytes, floating 2w.
    off += w * (static_cast<std::size_t>(std::popcount(lo)) + 2u * std::popcount(hi));
    return data + off;
  }
  for (unsigned f = 0; f < field; ++f) {  // a list column before j: walk the word
    off += column_bytes(static_cast<unsigned>(bits >> (2 * f)) & 3u, data + off, w);
  }
  return data + off;
}

/// Ground block (either kind): column j's k1, or 0 when it is sunlit.
inline std::uint32_t ground_k1(const std::uint8_t* p, unsigned j, unsigned w) {
  const unsigned word = j / 64, bit = j % 64;
  const std::uint64_t bits = load_u64(p + 1 + 8 * word);
  if (((bits >> bit) & 1u) == 0) return 0;
  std::size_t index =
      static_cast<std::size_t>(std::popcount(bits & ((std::uint64_t{1} << bit) - 1)));
  for (unsigned i = 0; i < word; ++i)
    index += static_cast<std::size_t>(std::popcount(load_u64(p + 1 + 8 * i)));
  if (p[0] == kGroundNibble) {
    const std::uint8_t* q = p + kGroundHead;
    return load_value(q, w) + ((q[w + index / 2] >> (4 * (index % 2))) & 15u);
  }
  return load_value(p + kGroundHead + index * w, w);
}

/// Is cell k (< nz) of column j shaded, in a valid block payload of n bytes?
inline bool block_shaded(const std::uint8_t* p, std::size_t n, unsigned j, std::uint32_t k,
                         unsigned w) {
  if (n == 0) return false;
  if (p[0] == kAllShaded) return true;
  if (p[0] == kGroundOnly || p[0] == kGroundNibble) return k < ground_k1(p, j, w);
  unsigned code;
  const std::uint8_t* d = column_data(p, j, w, code);
  switch (code) {
    case kSunlit:
      return false;
    case kGround:
      return k < load_value(d, w);
    case kFloating:
      return k >= load_value(d, w) && k < load_value(d + w, w);
    default: {
      const std::uint32_t count = load_value(d, w);
      d += w;
      for (std::uint32_t i = 0; i < count; ++i, d += 2 * w) {
        if (k < load_value(d, w)) return false;
        if (k < load_value(d + w, w)) return true;
      }
      return false;
    }
  }
}

}  // namespace helio::shadow::codec
