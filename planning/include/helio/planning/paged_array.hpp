// Per-node arrays whose cost is the nodes a search touches, not the lattice's size.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <new>
#include <type_traits>
#include <vector>

#include <sys/mman.h>
#include <unistd.h>

namespace helio::planning {

/// An array of n trivially copyable T whose every byte reads 0 until written, backed by an
/// anonymous private mapping: the kernel supplies zeroed 4 KiB pages on first touch, so making
/// one costs O(1), memory grows with the pages a search writes, and clear() (madvise
/// MADV_DONTNEED) costs the pages that were touched. Indexing is a plain pointer access, so
/// the A* inner loop is unchanged. Linux-specific (mmap/madvise/mincore). Move-only.
template <class T>
class ZeroPagedArray {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  ZeroPagedArray() = default;
  explicit ZeroPagedArray(std::size_t n) : n_(n) {
    if (n == 0) return;
    void* p = mmap(nullptr, bytes(), PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    data_ = static_cast<T*>(p);
  }
  ZeroPagedArray(const ZeroPagedArray&) = delete;
  ZeroPagedArray& operator=(const ZeroPagedArray&) = delete;
  ZeroPagedArray(ZeroPagedArray&& o) noexcept : data_(o.data_), n_(o.n_) {
    o.data_ = nullptr;
    o.n_ = 0;
  }
  ZeroPagedArray& operator=(ZeroPagedArray&& o) noexcept {
    if (this != &o) {
      release();
      data_ = o.data_;
      n_ = o.n_;
      o.data_ = nullptr;
      o.n_ = 0;
    }
    return *this;
  }
  ~ZeroPagedArray() { release(); }

  T* data() { return data_; }
  const T* data() const { return data_; }
  std::size_t size() const { return n_; }
  T& operator[](std::size_t i) { return data_[i]; }
  const T& operator[](std::size_t i) const { return data_[i]; }

  /// Every element back to all-zero bytes; gives the touched pages back to the kernel.
  void clear() {
    if (data_ && madvise(data_, bytes(), MADV_DONTNEED) != 0)
      std::memset(static_cast<void*>(data_), 0, bytes());  // not expected on Linux
  }

  /// Bytes of the mapping currently backed by memory (mincore), for memory accounting.
  std::size_t resident_bytes() const {
    if (!data_) return 0;
    const std::size_t page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
    const std::size_t pages = (bytes() + page - 1) / page;
    std::vector<unsigned char> v(pages);
    if (mincore(data_, bytes(), v.data()) != 0) return bytes();
    std::size_t r = 0;
    for (unsigned char c : v) r += (c & 1u);
    return r * page;
  }

 private:
  std::size_t bytes() const { return n_ * sizeof(T); }
  void release() {
    if (data_) munmap(data_, bytes());
    data_ = nullptr;
  }
  T* data_ = nullptr;
  std::size_t n_ = 0;
};

/// An array of n T that reads `fill` until written, allocated in pages of 2^PageBits elements
/// on first write (operator[]): constructing it costs a page table of n / 2^PageBits pointers,
/// and memory grows with the pages a search touches. For the energy searches' per-node labels,
/// whose work per node dwarfs the page look-up.
template <class T, unsigned PageBits = 12>
class PagedArray {
 public:
  PagedArray(std::size_t n, T fill) : fill_(fill), pages_((n >> PageBits) + 1) {}

  /// The element, allocating (and filling) its page on first access.
  T& operator[](std::size_t i) {
    auto& p = pages_[i >> PageBits];
    if (!p) {
      p = std::make_unique<T[]>(kPage);
      for (std::size_t q = 0; q < kPage; ++q) p[q] = fill_;
      ++allocated_;
    }
    return p[i & (kPage - 1)];
  }
  /// The element without allocating.
  T get(std::size_t i) const {
    const auto& p = pages_[i >> PageBits];
    return p ? p[i & (kPage - 1)] : fill_;
  }
  std::size_t pages_allocated() const { return allocated_; }

 private:
  static constexpr std::size_t kPage = std::size_t{1} << PageBits;
  T fill_;
  std::vector<std::unique_ptr<T[]>> pages_;
  std::size_t allocated_ = 0;
};

}  // namespace helio::planning
