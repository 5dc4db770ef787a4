# helio::app — the application layer: opening worlds (bundle, in-memory import, atlas) by one
# policy, quick maps, the file and picture writers; and the `helio` program (cli/).
file(GLOB HELIO_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
helio_add_library(app SOURCES ${HELIO_APP_SOURCES})
helio_link_layer(app PUBLIC helio::server)
# Cairo draws every plot (src/plot.cpp, SVG and PNG surfaces).
# PROJ: WGS84 <-> a city's CRS (src/city_environment.cpp).
helio_link_layer(app PRIVATE helio_octomap nlohmann_json::nlohmann_json PkgConfig::CAIRO PROJ::proj)
# GDAL writes the GeoTIFFs (src/gis_geotiff.cpp, docs/gis.md).
helio_link_layer(app PRIVATE GDAL::GDAL)
# MPI is called only by src/city_atlas_mpi.cpp, and only when mpirun or srun started the process.
helio_link_layer(app PRIVATE MPI::MPI_CXX)

file(GLOB HELIO_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(helio ${HELIO_CLI_SOURCES})
helio_set_defaults(helio)
# The sun-hours PNG (cli/cmd_sunhours.cpp) is drawn by helio::app's plotting module.
target_link_libraries(helio PRIVATE helio::app CLI11::CLI11 nlohmann_json::nlohmann_json
                                    helio_octomap)
