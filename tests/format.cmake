# ctest helio_format: every C++ source of the project is formatted as .clang-format says.
# Run as: cmake -DHELIO_SOURCE_DIR=<repo> -DCLANG_FORMAT=<clang-format> -P format.cmake
if(NOT CLANG_FORMAT)
  message(FATAL_ERROR "clang-format not found (scripts/install-deps.sh installs it)")
endif()
set(sources)
foreach(dir mapping shadow planning avoidance server app tests bench)
  file(GLOB_RECURSE found ${HELIO_SOURCE_DIR}/${dir}/*.cpp ${HELIO_SOURCE_DIR}/${dir}/*.hpp
       ${HELIO_SOURCE_DIR}/${dir}/*.h)
  list(APPEND sources ${found})
endforeach()
# Test data are inputs, not our code (the layering fixtures are deliberately wrong code).
list(FILTER sources EXCLUDE REGEX "/tests/data/")
execute_process(COMMAND ${CLANG_FORMAT} --dry-run --Werror ${sources}
                RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  string(REGEX MATCHALL "[^\n]*: error: code should be clang-formatted" bad "${err}")
  list(REMOVE_DUPLICATES bad)
  string(REPLACE ";" "\n" bad "${bad}")
  message(FATAL_ERROR "not formatted as .clang-format says (run clang-format -i on them):\n${bad}")
endif()
list(LENGTH sources n)
message(STATUS "helio_format: ${n} files formatted as .clang-format says")
