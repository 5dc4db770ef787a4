// Reader dispatch: by extension, with a look at the content where the extension is shared
// between formats (.xml: OSM or CityGML; .json: CityJSON or not).
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"

#include <assimp/Importer.hpp>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <system_error>

namespace helio::mapping {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

/// The first `n` bytes of the file.
std::string head_of(const std::filesystem::path& file, std::size_t n) {
  std::ifstream in(file, std::ios::binary);
  std::string buf(n, '\0');
  in.read(buf.data(), static_cast<std::streamsize>(n));
  buf.resize(static_cast<std::size_t>(in.gcount()));
  return buf;
}

/// Name of the XML root element (without namespace prefix), or empty.
std::string xml_root(const std::string& head) {
  std::size_t pos = 0;
  while ((pos = head.find('<', pos)) != std::string::npos) {
    ++pos;
    if (pos >= head.size()) break;
    const char c = head[pos];
    if (c == '?' || c == '!') continue;  // declaration, comment, doctype
    std::size_t end = pos;
    while (end < head.size() && !std::isspace(static_cast<unsigned char>(head[end])) &&
           head[end] != '>' && head[end] != '/') {
      ++end;
    }
    std::string tag = head.substr(pos, end - pos);
    if (const auto colon = tag.find(':'); colon != std::string::npos) tag = tag.substr(colon + 1);
    return tag;
  }
  return {};
}

bool looks_like_cityjson(const std::string& text) {
  // "type" : "CityJSON" with any whitespace around the colon.
  for (std::size_t pos = 0; (pos = text.find("\"CityJSON\"", pos)) != std::string::npos; ++pos) {
    std::size_t i = pos;
    while (i > 0 && std::isspace(static_cast<unsigned char>(text[i - 1]))) --i;
    if (i == 0 || text[i - 1] != ':') continue;
    --i;
    while (i > 0 && std::isspace(static_cast<unsigned char>(text[i - 1]))) --i;
    if (i >= 6 && text.compare(i - 6, 6, "\"type\"") == 0) return true;
  }
  return false;
}

}  // namespace

std::string supported_formats_text() {
  std::string assimp_ext;
  Assimp::Importer importer;
  importer.GetExtensionList(assimp_ext);  // "*.3ds;*.obj;..."
  return "CityGML 1.0/2.0 (.gml, .citygml, .xml), CityJSON 1.0/1.1/2.0 (.json, .city.json, "
         ".cityjson), OpenStreetMap (.osm, .osm.xml, .pbf, .osm.pbf, .osm.bz2, .osm.gz), "
         "and meshes read by assimp (needs --crs or --origin): " +
         assimp_ext;
}

SourceModel read_city_file(const std::filesystem::path& file, const ImportOptions& options) {
  const std::string name = file.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    throw InputError(name + ": no such file");
  }
  const auto size = std::filesystem::file_size(file, ec);
  if (ec) throw InputError(name + ": cannot read file (" + ec.message() + ")");
  if (size == 0) throw InputError(name + ": file is empty");

  const std::string fname = lower(file.filename().string());
  const std::string ext = lower(file.extension().string());
  auto ends_with = [&](const std::string& s) {
    return fname.size() >= s.size() && fname.compare(fname.size() - s.size(), s.size(), s) == 0;
  };

  if (ends_with(".osm") || ends_with(".pbf") || ends_with(".osm.bz2") || ends_with(".osm.gz")) {
    return read_osm(file, options);
  }
  if (ext == ".gml" || ext == ".citygml") return read_citygml(file, options);
  if (ext == ".cityjson" || ends_with(".city.json")) return read_cityjson(file, options);
  if (ext == ".xml") {
    const std::string root = xml_root(head_of(file, 4096));
    if (root == "osm") return read_osm(file, options);
    if (root == "CityModel") return read_citygml(file, options);
    throw InputError(name + ": unsupported format '.xml' (root element '" + root +
                     "' is neither <osm> nor <CityModel>); supported: " + supported_formats_text());
  }
  if (ext == ".json") {
    // The root's "type" may come after all CityObjects (3D BAG files): look at the whole file.
    if (looks_like_cityjson(head_of(file, static_cast<std::size_t>(size)))) {
      return read_cityjson(file, options);
    }
    throw InputError(name +
                     ": unsupported format '.json' (no \"type\": \"CityJSON\"); "
                     "supported: " +
                     supported_formats_text());
  }
  Assimp::Importer importer;
  if (!ext.empty() && importer.IsExtensionSupported(ext)) return read_mesh(file, options);
  throw InputError(name + ": unsupported format '" + ext +
                   "'; supported: " + supported_formats_text());
}

}  // namespace helio::mapping
