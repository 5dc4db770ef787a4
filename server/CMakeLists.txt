# helio::server — socket server, protocol, client library (the `helio` program is in app/).
file(GLOB HELIO_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
helio_add_library(server SOURCES ${HELIO_SERVER_SOURCES})
helio_link_layer(server PUBLIC helio::avoidance)
helio_link_layer(server PRIVATE helio_asio nlohmann_json::nlohmann_json Threads::Threads CGAL::CGAL)

# The HTTP bridge (src/http_bridge.cpp): Debian's cpp-httplib is a compiled library whose header
# must see the defines it was built with (OpenSSL, zlib, Brotli: its pkg-config Cflags). Linked
# by name, not by pkg-config's imported target, so that the exported helio::server names a plain
# library that an installed Helio's users find without that target.
pkg_check_modules(HTTPLIB REQUIRED cpp-httplib)
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/http_bridge.cpp PROPERTIES
                            COMPILE_OPTIONS "${HTTPLIB_CFLAGS}")
target_link_libraries(helio_server PRIVATE ${HTTPLIB_LIBRARIES})
# The default of `helio serve --viewer`: where the helio_viewer target builds the page.
target_compile_definitions(helio_server PRIVATE
                           HELIO_DEFAULT_VIEWER_DIR="${PROJECT_BINARY_DIR}/viewer/dist")
# For the tests' HTTP clients (tests/server/test_http_bridge.cpp): same defines, same library.
add_library(helio_httplib INTERFACE)
target_compile_options(helio_httplib INTERFACE ${HTTPLIB_CFLAGS})
target_link_libraries(helio_httplib INTERFACE ${HTTPLIB_LIBRARIES})

# libFuzzer targets (scripts/fuzz.sh): fuzz_request over the request parser and dispatcher
# (the server sources below are compiled into it with coverage and sanitizers; the layers
# below are linked as they are), fuzz_framing over the line framing alone.
set(HELIO_FUZZ_REQUEST_SOURCES src/protocol.cpp src/fast_path.cpp src/method_table.cpp
                               src/params.cpp src/plan_method.cpp src/raycast.cpp)
if(HELIO_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "HELIO_BUILD_FUZZ needs clang (e.g. -DCMAKE_CXX_COMPILER=clang++-14)")
  endif()
  add_executable(fuzz_request fuzz/fuzz_request.cpp ${HELIO_FUZZ_REQUEST_SOURCES})
  add_executable(fuzz_framing fuzz/fuzz_framing.cpp src/framing.cpp)
  foreach(t fuzz_request fuzz_framing)
    helio_set_defaults(${t})
    target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include
                                            ${CMAKE_CURRENT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
    target_compile_options(${t} PRIVATE -g -fsanitize=fuzzer,address,undefined
                                        -fno-sanitize-recover=undefined)
    target_link_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  endforeach()
  target_link_libraries(fuzz_request PRIVATE helio::planning nlohmann_json::nlohmann_json CGAL::CGAL)
endif()
