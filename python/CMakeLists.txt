# The Python client's tests (docs/python.md): pytest with Debian's interpreter (/usr/bin/python3,
# which has python3-pytest, -numpy and -matplotlib; the python3 on PATH may be another one)
# against the helio program of this build. Two tests so that ctest -j runs them side by side.
option(HELIO_PYTHON_TESTS "Test the Python client (python/) with Debian's pytest" ON)
if(NOT HELIO_PYTHON_TESTS)
  return()
endif()
set(HELIO_DEBIAN_PYTHON /usr/bin/python3 CACHE FILEPATH "Debian's Python (with python3-pytest)")
execute_process(COMMAND ${HELIO_DEBIAN_PYTHON} -c "import pytest, numpy, matplotlib"
                RESULT_VARIABLE helio_python_ok OUTPUT_QUIET ERROR_QUIET)
if(NOT helio_python_ok EQUAL 0)
  message(FATAL_ERROR "${HELIO_DEBIAN_PYTHON} cannot import pytest, numpy and matplotlib "
                      "(scripts/install-deps.sh installs python3-pytest, python3-numpy and "
                      "python3-matplotlib); or configure with -DHELIO_PYTHON_TESTS=OFF")
endif()

set(helio_python_env
    "HELIO_CLI=$<TARGET_FILE:helio>" "HELIO_ASSETS=${PROJECT_SOURCE_DIR}/assets"
    "PYTHONDONTWRITEBYTECODE=1")
# -p no:cacheprovider: nothing written into the source tree; each test its own basetemp.
add_test(NAME python_client
         COMMAND ${HELIO_DEBIAN_PYTHON} -m pytest -q -p no:cacheprovider
                 --basetemp=${CMAKE_CURRENT_BINARY_DIR}/pytest_client
                 --ignore=${CMAKE_CURRENT_SOURCE_DIR}/tests/test_install.py
                 ${CMAKE_CURRENT_SOURCE_DIR}/tests)
add_test(NAME python_install
         COMMAND ${HELIO_DEBIAN_PYTHON} -m pytest -q -p no:cacheprovider
                 --basetemp=${CMAKE_CURRENT_BINARY_DIR}/pytest_install
                 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_install.py)
set_tests_properties(python_client python_install PROPERTIES
                     LABELS python TIMEOUT 600 ENVIRONMENT "${helio_python_env}")
