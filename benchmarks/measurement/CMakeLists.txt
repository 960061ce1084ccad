foreach(_part head vision verging faults)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${_part}_benchmarks.cmake OPTIONAL)
endforeach()
