# verge::ros_core without ROS: odometry increments, map->odom, the node's request handling.
verge_add_test(ros_node_logic_tests
  SOURCES node_logic_test.cpp
  LINK verge::ros_core verge::simulation)

# The whole loop under roscore (verge_sim_node + verge_node over ROS topics, rendered images),
# with a rosbag of the run re-checked offline, on both bundled walks. Needs the ROS 1 nodes.
if(VERGE_ROS_FOUND)
  foreach(_env mockup tank)
    add_test(NAME ros_integration_${_env}
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ros_integration_test.sh
                     ${CMAKE_BINARY_DIR}/bin ${VERGE_DATASETS_DIR}/${_env}/walk.json
                     ${CMAKE_BINARY_DIR}/ros_integration_${_env})
    # Each test has its own roscore on a free port, so they run alongside each other and the
    # rest of the suite; the cost makes a fresh ctest start them first (the longest tests).
    set_tests_properties(ros_integration_${_env} PROPERTIES TIMEOUT 900 LABELS "ros;slow"
                                                            COST 1000)
  endforeach()
endif()
