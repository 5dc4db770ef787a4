// Files the tests make: a fresh temporary folder, a whole file read back, and the one box
// city that the CLI, world and server tests import.
#pragma once

#include <filesystem>
#include <string>

namespace helio::test {

/// A new, empty folder under the system's temporary folder whose name starts with `prefix`
/// (unique per call: mkdtemp).
std::filesystem::path make_temp_dir(const std::string& prefix);

/// The whole file as bytes; throws std::runtime_error when it cannot be opened.
std::string read_file(const std::filesystem::path& file);

/// A fresh temporary folder for one scope (mkdtemp), removed with all it holds at the end.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "helio_test_");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  /// Writes `content` (bytes) to the file `name` in the folder and returns its path.
  std::filesystem::path write(const std::string& name, const std::string& content) const;

 private:
  std::filesystem::path path_;
};

/// Writes a 20 m (x) by 10 m (y) by 15 m box standing on the ground at (0..20, 0..10) as a
/// Wavefront OBJ file (six outward-facing quads).
void write_box_obj(const std::filesystem::path& file);

}  // namespace helio::test
