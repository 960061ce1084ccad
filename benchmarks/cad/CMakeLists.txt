verge_add_benchmark(cad_benchmarks SOURCES cad_benchmark.cpp LINK verge::cad assimp::assimp)
