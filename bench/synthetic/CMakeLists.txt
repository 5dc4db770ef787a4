# The synthetic city generator as a library: the program bench/helio_synthetic_city.cpp and the
# tests (tests/mapping/test_synthetic_city.cpp) link it. Only the C++ standard library.
add_library(helio_synthetic_city_lib STATIC ${CMAKE_CURRENT_LIST_DIR}/synthetic_city.cpp)
helio_set_defaults(helio_synthetic_city_lib)
target_include_directories(helio_synthetic_city_lib PUBLIC ${CMAKE_CURRENT_LIST_DIR})
