verge_add_library(common
  SOURCES src/error.cpp src/geometry.cpp src/camera.cpp src/image.cpp src/json.cpp
          src/log.cpp src/navigation.cpp src/parallel.cpp src/random.cpp
          src/reproducibility.cpp src/statistics.cpp src/units.cpp
  PUBLIC_LINK Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE_LINK opencv_core opencv_imgcodecs)
