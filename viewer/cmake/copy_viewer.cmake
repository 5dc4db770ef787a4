# Copies the viewer's page and the three.js files it imports into DST (see viewer/CMakeLists.txt).
# Run as `cmake -DSRC=viewer -DDST=dist -DSTAMP=file -P copy_viewer.cmake`.
set(three ${SRC}/node_modules/three)
if(NOT EXISTS ${three}/package.json OR NOT EXISTS ${three}/build/three.core.js)
  message(FATAL_ERROR "viewer: ${three} is missing: run scripts/install-deps.sh "
                      "(it runs `npm ci` in viewer/ from the pinned package-lock.json)")
endif()
# three.module.js imports three.core.js; GLTFLoader imports BufferGeometryUtils and SkeletonUtils.
set(files
  build/three.module.js build/three.core.js
  examples/jsm/loaders/GLTFLoader.js examples/jsm/controls/OrbitControls.js
  examples/jsm/utils/BufferGeometryUtils.js examples/jsm/utils/SkeletonUtils.js)
file(REMOVE_RECURSE ${DST})
file(MAKE_DIRECTORY ${DST}/src)
file(COPY ${SRC}/index.html DESTINATION ${DST})
file(GLOB sources ${SRC}/src/*)
file(COPY ${sources} DESTINATION ${DST}/src)
foreach(f IN LISTS files)
  get_filename_component(dir ${f} DIRECTORY)
  file(COPY ${three}/${f} DESTINATION ${DST}/vendor/three/${dir})
endforeach()
file(COPY ${three}/LICENSE DESTINATION ${DST}/vendor/three)
file(TOUCH ${STAMP})
