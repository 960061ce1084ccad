# Localiser benchmarks: a tracked fix on the geometric measurer (no images), its candidate
# prediction, against Eigen::umeyama on the same number of points.
verge_add_benchmark(localization_benchmarks
  SOURCES localization_benchmark.cpp
  LINK verge::localization verge::simulation verge::evaluation)
target_compile_definitions(localization_benchmarks PRIVATE
  VERGE_DATASETS_DIR="${VERGE_DATASETS_DIR}")
