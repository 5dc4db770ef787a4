# helio::mapping — the world: city model, georeference, importers, voxelisation, bundles.
file(GLOB HELIO_MAPPING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
helio_add_library(mapping SOURCES ${HELIO_MAPPING_SOURCES})
helio_link_layer(mapping PUBLIC Eigen3::Eigen helio_octomap nlohmann_json::nlohmann_json)
helio_link_layer(mapping PRIVATE
  CGAL::CGAL assimp::assimp citygml::citygml PROJ::proj GDAL::GDAL
          ZLIB::ZLIB BZip2::BZip2 EXPAT::EXPAT OpenSSL::Crypto TBB::tbb Threads::Threads)
