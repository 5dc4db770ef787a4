# The web viewer (docs/viewer.md): the page and the three.js files it imports, copied from the
# sources and viewer/node_modules into ${PROJECT_BINARY_DIR}/viewer/dist, the default directory
# of `helio serve --http` (--viewer). Nothing is fetched here: node_modules comes from `npm ci`,
# run by scripts/install-deps.sh at set-up time from the pinned package-lock.json.
set(HELIO_VIEWER_DIST ${PROJECT_BINARY_DIR}/viewer/dist)
file(GLOB helio_viewer_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*)
set(helio_viewer_stamp ${CMAKE_CURRENT_BINARY_DIR}/dist.stamp)
add_custom_command(
  OUTPUT ${helio_viewer_stamp}
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_CURRENT_SOURCE_DIR} -DDST=${HELIO_VIEWER_DIST}
          -DSTAMP=${helio_viewer_stamp} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/copy_viewer.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/index.html ${helio_viewer_sources}
          ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
          ${CMAKE_CURRENT_SOURCE_DIR}/cmake/copy_viewer.cmake
  COMMENT "Copying the web viewer and three.js into ${HELIO_VIEWER_DIST}"
  VERBATIM)
add_custom_target(helio_viewer ALL DEPENDS ${helio_viewer_stamp})

if(HELIO_BUILD_TESTS)
  # The root enables testing after its subdirectories; this one needs it now for its tests.
  enable_testing()
  # Browser tests (label browser): Debian's chromium through playwright-core, against a real
  # `helio serve --http` on the Berlin tile. The fixture step makes the bundle, its atlas and a
  # simulation once per ctest run; each test file starts its own server and browser.
  find_program(HELIO_NODE node)
  set(helio_viewer_work ${CMAKE_CURRENT_BINARY_DIR}/test-work)
  set(helio_viewer_env HELIO_CLI=$<TARGET_FILE:helio> HELIO_VIEWER_WORK=${helio_viewer_work}
                       HELIO_VIEWER_DIST=${HELIO_VIEWER_DIST})
  add_test(NAME viewer_fixture
           COMMAND ${HELIO_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/tests/fixture.mjs setup)
  set_tests_properties(viewer_fixture PROPERTIES FIXTURES_SETUP viewer_world LABELS browser
                       TIMEOUT 180 ENVIRONMENT "${helio_viewer_env}")
  foreach(name load shadows plan replay city city_plan cesium)
    add_test(NAME viewer_browser_${name}
             COMMAND ${HELIO_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/tests/${name}.test.mjs
             WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
    set_tests_properties(viewer_browser_${name} PROPERTIES FIXTURES_REQUIRED viewer_world
                         LABELS browser TIMEOUT 240 ENVIRONMENT "${helio_viewer_env}")
  endforeach()
endif()
