cmake_minimum_required(VERSION 3.25)
# C is enabled because Debian's PCL config pulls VTK, whose MPI target needs MPI's C component.
project(helio VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(HELIO_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
option(HELIO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HELIO_BUILD_TESTS "Build the tests" ON)
option(HELIO_BUILD_BENCH "Build the benchmarks" ON)
option(HELIO_BUILD_FUZZ "Build the libFuzzer targets (needs clang)" OFF)

include(cmake/HelioDependencies.cmake)
include(cmake/HelioTargets.cmake)
# OpenMPI (Debian's libopenmpi-dev): `helio atlas CITY` under mpirun or srun spreads its work
# units over ranks (app/src/city_atlas_mpi.cpp, docs/cluster.md).
find_package(MPI REQUIRED COMPONENTS CXX)

# Layers, in dependency order: mapping <- shadow <- planning <- avoidance <- server <- app.
add_subdirectory(mapping)
add_subdirectory(shadow)
add_subdirectory(planning)
add_subdirectory(avoidance)
add_subdirectory(server)
add_subdirectory(app)
# The web viewer's page and its browser tests (docs/viewer.md).
add_subdirectory(viewer)

include(cmake/HelioInstall.cmake)

if(HELIO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  add_subdirectory(python)
endif()
if(HELIO_BUILD_BENCH)
  add_subdirectory(bench)
endif()
