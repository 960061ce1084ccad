verge_add_test(measurement_kinematics_tests
  SOURCES kinematics_test.cpp
  LINK verge::measurement)
# Each part of the module adds its own suites.
foreach(_part head vision verging faults)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${_part}_tests.cmake OPTIONAL)
endforeach()
