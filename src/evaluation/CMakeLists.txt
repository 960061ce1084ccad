# verge::evaluation: the experiments as a library. The walk Monte Carlo (walk_bench.hpp),
# the metrics and the false-accept rule (metrics.hpp), the measurement engines
# (engine.hpp), calibrating a simulated head as a user would (user_calibration.hpp), the
# single-junction study with its section IV and sweep presets (junction_study.hpp) and
# loading a scene with its model (scene_and_model.hpp). `verge bench`, `verge localize`,
# `verge measure` and `verge calibrate` call it; a notebook or an embedding program can too.
verge_add_library(evaluation
  SOURCES
    src/scene_and_model.cpp
    src/user_calibration.cpp
    src/engine.cpp
    src/metrics.cpp
    src/walk_bench.cpp
    src/junction_study.cpp
    src/junction_paper.cpp
    src/junction_sweep.cpp
    src/bench_shards.cpp
    src/survey_score.cpp
  PUBLIC_LINK verge::simulation verge::localization verge::measurement verge::cad verge::common
  PRIVATE_LINK Threads::Threads)
