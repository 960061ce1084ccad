# Simulated head and renderer benchmarks (issue 3).
verge_add_benchmark(measurement_renderer_benchmark
  SOURCES renderer_benchmark.cpp
  LINK verge::measurement opencv_core opencv_imgproc)
target_compile_definitions(measurement_renderer_benchmark PRIVATE
  VERGE_DATASETS_DIR="${VERGE_DATASETS_DIR}")
