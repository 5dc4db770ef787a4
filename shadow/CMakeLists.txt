# helio::shadow — the sun and the light: sun position, exact shadows, atlas, solar power.
file(GLOB HELIO_SHADOW_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
helio_add_library(shadow SOURCES ${HELIO_SHADOW_SOURCES})
helio_link_layer(shadow PUBLIC helio::mapping)
helio_link_layer(shadow PRIVATE CGAL::CGAL PkgConfig::ERFA
                                nlohmann_json::nlohmann_json OpenSSL::Crypto TBB::tbb ZLIB::ZLIB
                                Threads::Threads)
