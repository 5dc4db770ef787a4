# Benchmarks: Google Benchmark programs and driver programs; results in docs/performance.md.
# The synthetic city library (bench/synthetic) is added by the tests when they are built.
if(NOT TARGET helio_synthetic_city_lib)
  add_subdirectory(synthetic)
endif()
file(GLOB HELIO_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(source ${HELIO_BENCH_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  helio_set_defaults(${name})
  target_link_libraries(${name} PRIVATE helio::app benchmark::benchmark CGAL::CGAL
                                        nlohmann_json::nlohmann_json helio_octomap)
  target_compile_definitions(${name} PRIVATE HELIO_ASSETS_DIR="${PROJECT_SOURCE_DIR}/assets")
endforeach()
target_link_libraries(helio_synthetic_city PRIVATE helio_synthetic_city_lib)
# bench_city builds its city with the tests' fixture (tests/app/city_atlas_fixture.hpp).
if(TARGET helio_test_support)
  target_include_directories(bench_city PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(bench_city PRIVATE helio_test_support)
else()
  set_target_properties(bench_city PROPERTIES EXCLUDE_FROM_ALL ON)
endif()
# bench_bigmap generates its maps with the tests' generator (tests/app/big_map_gen.hpp).
target_include_directories(bench_bigmap PRIVATE ${PROJECT_SOURCE_DIR}/tests)
