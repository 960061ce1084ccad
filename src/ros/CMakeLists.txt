# verge::ros_core: the middleware-free logic of the localisation node (no ROS types), and,
# with ROS 1 found, verge::ros (RosHeadDriver), verge_node and verge_sim_node (docs/ros.md).
# Not installed with the library package: a ROS 2 node or another host builds it from source.
add_library(verge_ros_core STATIC src/node_logic.cpp)
add_library(verge::ros_core ALIAS verge_ros_core)
target_include_directories(verge_ros_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(verge_ros_core PRIVATE ${VERGE_WARNINGS})
target_link_libraries(verge_ros_core PUBLIC verge::localization verge::common
                                     PRIVATE nlohmann_json::nlohmann_json)

if(VERGE_ROS_FOUND)
  add_library(verge_ros_driver STATIC src/ros_head_driver.cpp src/image_convert.cpp)
  add_library(verge::ros_driver ALIAS verge_ros_driver)
  target_include_directories(verge_ros_driver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                     ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_options(verge_ros_driver PRIVATE ${VERGE_WARNINGS})
  target_link_libraries(verge_ros_driver PUBLIC verge::measurement PkgConfig::VERGE_ROS
                                                Threads::Threads)

  add_executable(verge_node src/verge_node.cpp)
  target_compile_options(verge_node PRIVATE ${VERGE_WARNINGS})
  # The localiser of a robot: no simulation (no renderer, simulated heads, rig or scene).
  target_link_libraries(verge_node PRIVATE verge::ros_driver verge::ros_core)

  add_executable(verge_sim_node src/verge_sim_node.cpp)
  target_compile_options(verge_sim_node PRIVATE ${VERGE_WARNINGS})
  target_link_libraries(verge_sim_node PRIVATE verge::ros_driver verge::simulation)
endif()
