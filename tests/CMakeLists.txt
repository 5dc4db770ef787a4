# One GoogleTest executable per layer; test data reach the tests by compile definitions.
include(GoogleTest)

# What the suites share (tests/support): running the `helio` program, temporary folders, the box
# city. Only the C++ standard library and POSIX, so every layer's suite may link it.
add_library(helio_test_support STATIC support/cli.cpp support/files.cpp support/process.cpp)
helio_set_defaults(helio_test_support)
target_include_directories(helio_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(helio_test_support PRIVATE HELIO_CLI_PATH="$<TARGET_FILE:helio>")

function(helio_add_test_suite layer)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(helio_${layer}_tests ${sources})
  helio_set_defaults(helio_${layer}_tests)
  target_link_libraries(helio_${layer}_tests PRIVATE helio::${layer} GTest::gtest GTest::gtest_main
                                                     helio_test_support ${ARGN})
  target_include_directories(helio_${layer}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(helio_${layer}_tests PRIVATE
    HELIO_ASSETS_DIR="${PROJECT_SOURCE_DIR}/assets"
    HELIO_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    HELIO_CLI_PATH="$<TARGET_FILE:helio>")
  # The CLI path is only a string here; the full build (all targets) builds `helio` too.
  gtest_discover_tests(helio_${layer}_tests DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS ${layer})
endfunction()

helio_add_test_suite(mapping CGAL::CGAL nlohmann_json::nlohmann_json)
# The geodesy and city tests check against PROJ and ERFA directly (independent conversions).
target_link_libraries(helio_mapping_tests PRIVATE PROJ::proj PkgConfig::ERFA GDAL::GDAL)
if(HELIO_SANITIZE)
  # CGAL 5.5's arrangement iterators (under its Boolean set operations) downcast a face to a
  # derived face type the object does not have: UBSan's vptr check fires inside CGAL's headers,
  # not in our code. Only this test uses those operations (the exact overlap check), so only its
  # translation unit goes without the vptr check; every other check stays on.
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/mapping/test_synthetic_city.cpp
                              PROPERTIES COMPILE_OPTIONS -fno-sanitize=vptr)
endif()
# The synthetic city generator (bench/synthetic, only the standard library) is tested here.
if(NOT TARGET helio_synthetic_city_lib)
  add_subdirectory(${PROJECT_SOURCE_DIR}/bench/synthetic ${PROJECT_BINARY_DIR}/synthetic_city)
endif()
target_link_libraries(helio_mapping_tests PRIVATE helio_synthetic_city_lib)
helio_add_test_suite(shadow CGAL::CGAL nlohmann_json::nlohmann_json assimp::assimp PkgConfig::ERFA
                     ZLIB::ZLIB)
helio_add_test_suite(planning nlohmann_json::nlohmann_json)
helio_add_test_suite(avoidance helio_pcl nlohmann_json::nlohmann_json)
helio_add_test_suite(server helio_asio nlohmann_json::nlohmann_json)
helio_add_test_suite(app nlohmann_json::nlohmann_json EXPAT::EXPAT helio_asio)
if(HELIO_SANITIZE)
  # Lets a test skip a repeat that checks a scenario's numbers, not memory safety.
  target_compile_definitions(helio_app_tests PRIVATE HELIO_SANITIZER_BUILD=1)
endif()

# `mpirun -np 2 helio atlas CITY` against the single-process run, and a SIGKILLed run resumed
# (tests/app/mpi_city_atlas.sh, docs/cluster.md). Release build only: under ASan, OpenMPI's own
# allocations kept until exit would be reported as leaks of every rank.
if(NOT HELIO_SANITIZE)
  add_test(NAME helio_mpi_city_atlas
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/app/mpi_city_atlas.sh $<TARGET_FILE:helio>
                   ${MPIEXEC_EXECUTABLE} ${PROJECT_SOURCE_DIR}/assets
                   ${CMAKE_CURRENT_BINARY_DIR}/mpi_city_atlas_work)
  set_tests_properties(helio_mpi_city_atlas PROPERTIES LABELS app TIMEOUT 300
                       PASS_REGULAR_EXPRESSION "mpi_city_atlas: ok")
endif()

# Layering (tests/layering.cmake): no file includes a header of a higher layer, planning
# reaches neither importers.hpp nor atlas.hpp. The two fixtures check that it can fail.
add_test(NAME helio_layering
         COMMAND ${CMAKE_COMMAND} -DHELIO_SOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering.cmake)
add_test(NAME helio_layering_detects_upward_include
         COMMAND ${CMAKE_COMMAND} -DHELIO_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/data/layering/upward
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering.cmake)
set_tests_properties(helio_layering_detects_upward_include PROPERTIES PASS_REGULAR_EXPRESSION
  "mapping/src/upward.cpp \\(layer mapping\\) includes helio/shadow/sun.hpp, a header of the higher layer shadow")
add_test(NAME helio_layering_detects_planning_atlas
         COMMAND ${CMAKE_COMMAND}
                 -DHELIO_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/data/layering/planning_atlas
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering.cmake)
set_tests_properties(helio_layering_detects_planning_atlas PROPERTIES PASS_REGULAR_EXPRESSION
  "planning/src/through.cpp \\(layer planning\\) includes helio/shadow/atlas.hpp via helio/shadow/local_environment.hpp")
set_tests_properties(helio_layering helio_layering_detects_upward_include
                     helio_layering_detects_planning_atlas PROPERTIES LABELS layering)

# The fuzz targets' corpora replayed in every test build (no libFuzzer needed): a main() that
# calls LLVMFuzzerTestOneInput on each corpus file (fuzz/replay_main.cpp).
add_executable(replay_fuzz_request ${PROJECT_SOURCE_DIR}/server/fuzz/fuzz_request.cpp
                                   ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/replay_main.cpp)
add_executable(replay_fuzz_framing ${PROJECT_SOURCE_DIR}/server/fuzz/fuzz_framing.cpp
                                   ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/replay_main.cpp)
foreach(t replay_fuzz_request replay_fuzz_framing)
  helio_set_defaults(${t})
  target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${t} PRIVATE helio::server)
endforeach()
target_link_libraries(replay_fuzz_request PRIVATE nlohmann_json::nlohmann_json)
add_test(NAME fuzz_request_corpus
         COMMAND replay_fuzz_request ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/request_corpus)
add_test(NAME fuzz_framing_corpus
         COMMAND replay_fuzz_framing ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/framing_corpus)
set_tests_properties(fuzz_request_corpus fuzz_framing_corpus PROPERTIES LABELS server)

# Install + find_package(helio) from another project (tests/consumer/run.cmake): installs this
# build tree to a temporary prefix, builds tests/consumer against it and runs it.
add_test(NAME helio_consumer
         COMMAND ${CMAKE_COMMAND} -DHELIO_BUILD_DIR=${PROJECT_BINARY_DIR}
                 -DHELIO_CONSUMER_SOURCE=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                 -DHELIO_WORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
                 -DHELIO_CXX_COMPILER=${CMAKE_CXX_COMPILER}
                 -DHELIO_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
set_tests_properties(helio_consumer PROPERTIES LABELS consumer TIMEOUT 600)

# Formatting (tests/format.cmake): every C++ source as .clang-format says.
find_program(HELIO_CLANG_FORMAT NAMES clang-format clang-format-14)
add_test(NAME helio_format
         COMMAND ${CMAKE_COMMAND} -DHELIO_SOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DCLANG_FORMAT=${HELIO_CLANG_FORMAT} -P ${CMAKE_CURRENT_SOURCE_DIR}/format.cmake)
set_tests_properties(helio_format PROPERTIES LABELS format)

# GIS outputs (tests/app/test_gis_*.cpp, docs/gis.md): GeoTIFFs read back with GDAL, frames
# checked against PROJ, glTF contents imported with assimp.
target_link_libraries(helio_app_tests PRIVATE GDAL::GDAL PROJ::proj assimp::assimp)
# The HTTP bridge's tests talk to it with cpp-httplib's client (server/CMakeLists.txt).
target_link_libraries(helio_server_tests PRIVATE helio_httplib)
target_link_libraries(helio_app_tests PRIVATE helio_httplib)
