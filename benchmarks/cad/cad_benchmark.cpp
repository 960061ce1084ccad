// CAD benchmarks: import + feature/junction extraction of a generated ~1M-triangle model
// (against assimp's own in-process read of the same file: the library peer), and one
// per-view query on the mockup (against the same number of bare AABB-tree ray casts).
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <assimp/Importer.hpp>
#include <cstdio>
#include <filesystem>
#include <string>

#include "verge/cad/mockup.hpp"
#include "verge/cad/model.hpp"

namespace {

using namespace verge;

// CPU seconds used by waited-for child processes so far (the isolated import's assimp).
double ChildCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_CHILDREN, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}
using namespace verge::cad;

// A grid of 289 x 289 boxes of varied heights: 83521 boxes, 1,002,252 triangles.
const std::string& BigModelPath() {
  static const std::string path = [] {
    const std::string p =
        (std::filesystem::temp_directory_path() / "verge_cad_bench_1M.obj").string();
    if (!std::filesystem::exists(p)) {
      TriangleMesh m;
      for (int i = 0; i < 289; ++i)
        for (int j = 0; j < 289; ++j) {
          const double h = 0.2 + 0.1 * ((i * 7 + j * 13) % 5);
          Append(&m, MakeBox(Vec3(i, j, 0), Vec3(i + 0.6, j + 0.6, h)));
        }
      WriteObj(p, m);
    }
    return p;
  }();
  return path;
}

void BM_ImportAndExtract1M(benchmark::State& state) {
  const std::string& path = BigModelPath();
  size_t junctions = 0, triangles = 0;
  const double child0 = ChildCpuSeconds();
  for (auto _ : state) {
    const Model model = Model::Load(path);
    junctions = model.junctions().size();
    triangles = model.mesh().num_triangles();
  }
  state.counters["triangles"] = static_cast<double>(triangles);
  state.counters["junctions"] = static_cast<double>(junctions);
  state.counters["child_cpu_s"] = (ChildCpuSeconds() - child0) / state.iterations();
}
BENCHMARK(BM_ImportAndExtract1M)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_ImportOnly1M(benchmark::State& state) {
  const std::string& path = BigModelPath();
  const double child0 = ChildCpuSeconds();
  for (auto _ : state) benchmark::DoNotOptimize(ImportMesh(path).num_triangles());
  state.counters["child_cpu_s"] = (ChildCpuSeconds() - child0) / state.iterations();
}
BENCHMARK(BM_ImportOnly1M)->Unit(benchmark::kMillisecond)->Iterations(2);

// Peer: assimp reading the same file in-process with the same post-processing.
void BM_AssimpPeer1M(benchmark::State& state) {
  const std::string& path = BigModelPath();
  for (auto _ : state) {
    Assimp::Importer importer;
    const aiScene* scene =
        importer.ReadFile(path, aiProcess_ValidateDataStructure | aiProcess_FindInvalidData |
                                    aiProcess_FindDegenerates | aiProcess_JoinIdenticalVertices |
                                    aiProcess_Triangulate);
    benchmark::DoNotOptimize(scene);
  }
}
BENCHMARK(BM_AssimpPeer1M)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_FeaturesOnly1M(benchmark::State& state) {
  const TriangleMesh mesh = ImportMesh(BigModelPath());
  for (auto _ : state) benchmark::DoNotOptimize(Model::FromMesh(mesh).junctions().size());
}
BENCHMARK(BM_FeaturesOnly1M)->Unit(benchmark::kMillisecond)->Iterations(2);

const Model& Mockup() {
  static const Model model = Model::FromMesh(MakeMockup());
  return model;
}

// One per-view query: the head in the cell looking at the lower part of a long wall.
void BM_MockupView(benchmark::State& state) {
  const Model& model = Mockup();
  const CameraIntrinsics camera;  // 640 x 480, f = 800
  const Pose3 world_T_cam = CameraLookingAt(Vec3(0.2, -0.3, 1.2), Vec3(-1.5, -0.3, 0.4));
  size_t visible = 0;
  for (auto _ : state) {
    const ViewResult view = model.View(camera, world_T_cam);
    visible = view.junctions.size();
    benchmark::DoNotOptimize(view.lines_in_image);
  }
  state.counters["visible_junctions"] = static_cast<double>(visible);
}
BENCHMARK(BM_MockupView)->Unit(benchmark::kMicrosecond);

// Peer: 1000 bare visibility ray casts on the same tree (what View spends its time on).
void BM_MockupThousandRays(benchmark::State& state) {
  const Model& model = Mockup();
  const Vec3 eye(0.2, -0.3, 1.2);
  for (auto _ : state) {
    int n = 0;
    for (int i = 0; i < 1000; ++i) {
      const Vec3 target(-1.5, -1.0 + 0.0014 * i, 0.05 + 0.001 * i);
      n += model.IsVisible(eye, target);
    }
    benchmark::DoNotOptimize(n);
  }
}
BENCHMARK(BM_MockupThousandRays)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
