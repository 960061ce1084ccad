# Simulated head, renderer and scene files (issue 3).
list(APPEND VERGE_MEASUREMENT_SOURCES src/scene.cpp src/renderer.cpp src/simulated_head.cpp)
