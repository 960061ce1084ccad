# verge::ros_core without ROS: covariance layouts, map->odom, the node's request handling.
verge_add_test(ros_node_logic_tests
  SOURCES node_logic_test.cpp
  LINK verge::ros_core verge::simulation)

# The whole loop under roscore (verge_sim_node + verge_node over ROS topics, rendered images),
# with a rosbag of the run re-checked offline. Needs the ROS 1 nodes.
if(VERGE_ROS_FOUND)
  add_test(NAME ros_integration
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ros_integration_test.sh
                   ${CMAKE_BINARY_DIR}/bin ${VERGE_DATASETS_DIR}/mockup/walk.json
                   ${CMAKE_BINARY_DIR}/ros_integration)
  set_tests_properties(ros_integration PROPERTIES TIMEOUT 900 LABELS "ros;slow" RUN_SERIAL ON)
endif()
