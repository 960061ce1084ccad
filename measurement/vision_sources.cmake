# Vision: SUSAN edges, the normalised Hough transform, the junction tracker (issue 4).
list(APPEND VERGE_MEASUREMENT_SOURCES src/susan.cpp src/hough.cpp src/junction_tracker.cpp)
