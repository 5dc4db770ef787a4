# helio::avoidance — kinematics, simulated sensors (PCL), perception, control, simulator.
file(GLOB HELIO_AVOIDANCE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
helio_add_library(avoidance SOURCES ${HELIO_AVOIDANCE_SOURCES})
# PCL is PUBLIC: sensor.hpp and perception.hpp hand out pcl::PointCloud frames.
helio_link_layer(avoidance PUBLIC helio::planning helio_pcl)
helio_link_layer(avoidance PRIVATE CGAL::CGAL nlohmann_json::nlohmann_json Threads::Threads)
