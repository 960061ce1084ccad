// Import of real files nobody here wrote (Debian's assimp-testmodels), of every file in its
// invalid/ folder (isolated child process: bounded time and memory), format detection by
// content, units and limits.
#include "verge/cad/import.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"

namespace verge::cad {
namespace {

namespace fs = std::filesystem;

std::string TestModel(const std::string& relative) {
  return test::AssimpModelsDir() + "/" + relative;
}

// Cubes in six formats, some with per-face normals and texture coordinates (so vertices
// are duplicated per face), some with node transforms (glTF).
const char* const kCubes[] = {
    "OBJ/box.obj",
    "PLY/cube.ply",
    "PLY/cube_binary.ply",
    "OFF/Cube.off",
    "glTF2/BoxTextured-glTF/BoxTextured.gltf",
    "glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf",
    "glTF2/BoxTextured-glTF-Binary/BoxTextured.glb",
};

TEST(Import, CubesGiveEightJunctionsAndTwelveLines) {
  for (const char* name : kCubes) {
    SCOPED_TRACE(name);
    const cad::Model model = cad::Model::Load(TestModel(name));
    EXPECT_EQ(model.mesh().num_triangles(), 12u);
    EXPECT_EQ(model.lines().size(), 12u);
    ASSERT_EQ(model.junctions().size(), 8u);
    for (const Junction& j : model.junctions()) {
      EXPECT_EQ(j.line_ids.size(), 3u);
      EXPECT_EQ(j.branch_directions.size(), 3u);
    }
  }
}

TEST(Import, IsolatedAndInProcessAgree) {
  ImportOptions in_process;
  in_process.isolated = false;
  for (const char* name : kCubes) {
    SCOPED_TRACE(name);
    const TriangleMesh a = ImportMesh(TestModel(name));
    const TriangleMesh b = ImportMesh(TestModel(name), in_process);
    ASSERT_EQ(a.vertices.size(), b.vertices.size());
    ASSERT_EQ(a.triangles, b.triangles);
    for (size_t i = 0; i < a.vertices.size(); ++i) EXPECT_EQ(a.vertices[i], b.vertices[i]);
  }
}

TEST(Import, AsciiAndBinaryStlAgree) {
  const TriangleMesh ascii = ImportMesh(TestModel("STL/Spider_ascii.stl"));
  const TriangleMesh binary = ImportMesh(TestModel("STL/Spider_binary.stl"));
  EXPECT_EQ(DetectFormat(TestModel("STL/Spider_ascii.stl")), "stl");
  EXPECT_EQ(DetectFormat(TestModel("STL/Spider_binary.stl")), "stl");
  EXPECT_EQ(ascii.num_triangles(), binary.num_triangles());
  EXPECT_GT(ascii.num_triangles(), 1000u);
}

// Every file in invalid/ is a verge::Error naming the file, within a bounded time. The
// bound (20 s) is far above the ~0.2 s each takes and far below a hang or a 16 GB
// allocation (OutOfMemory.off asks for 1.3e9 vertices).
TEST(Import, EveryInvalidFileIsAClearErrorInBoundedTime) {
  int count = 0;
  for (const auto& entry : fs::directory_iterator(TestModel("invalid"))) {
    const std::string path = entry.path().string();
    SCOPED_TRACE(path);
    const auto start = std::chrono::steady_clock::now();
    try {
      ImportMesh(path);
      ADD_FAILURE() << "imported an invalid file";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_GT(std::string(e.what()).size(), path.size() + 5) << e.what();
    }
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_LT(s, 20.0);
    ++count;
  }
  EXPECT_GE(count, 15);
}

TEST(Import, OutOfMemoryFileHitsTheMemoryLimit) {
  const std::string path = TestModel("invalid/OutOfMemory.off");
  try {
    ImportMesh(path);
    FAIL() << "imported";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("memory limit"), std::string::npos) << e.what();
  }
}

TEST(Import, DroppedFaceStatementsAreRejected) {
  // malformed2.obj has an empty "f" line that assimp silently drops: a partial cube.
  EXPECT_THROW(ImportMesh(TestModel("invalid/malformed2.obj")), Error);
}

TEST(Import, FormatDetectedByContentUnderAWrongName) {
  const std::string dir = test::MakeTempDir("cad_import_detect");
  const std::pair<const char*, const char*> cases[] = {
      {"OBJ/box.obj", "obj"},
      {"PLY/cube.ply", "ply"},
      {"PLY/cube_binary.ply", "ply"},
      {"OFF/Cube.off", "off"},
      {"STL/Spider_binary.stl", "stl"},
      {"STL/Spider_ascii.stl", "stl"},
      {"glTF2/BoxTextured-glTF-Binary/BoxTextured.glb", "glb"},
      {"glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf", "gltf"},
  };
  for (const auto& [name, format] : cases) {
    SCOPED_TRACE(name);
    for (const char* wrong : {".dat", ".stl", ""}) {
      const std::string copy = dir + "/model" + wrong;
      fs::copy_file(TestModel(name), copy, fs::copy_options::overwrite_existing);
      EXPECT_EQ(DetectFormat(copy), format);
      const TriangleMesh a = ImportMesh(copy);
      const TriangleMesh b = ImportMesh(TestModel(name));
      EXPECT_EQ(a.num_triangles(), b.num_triangles());
    }
  }
}

TEST(Import, UnitScalesCoordinates) {
  ImportOptions mm;
  mm.unit = ParseLengthUnit("mm");
  ImportOptions cm;
  cm.unit = LengthUnit::kCentimetre;
  const TriangleMesh m = ImportMesh(TestModel("OBJ/box.obj"));
  const TriangleMesh a = ImportMesh(TestModel("OBJ/box.obj"), mm);
  const TriangleMesh b = ImportMesh(TestModel("OBJ/box.obj"), cm);
  Vec3 lo, hi, alo, ahi, blo, bhi;
  m.BoundingBox(&lo, &hi);
  a.BoundingBox(&alo, &ahi);
  b.BoundingBox(&blo, &bhi);
  EXPECT_THAT(ahi, test::IsNearVector(Vec3(hi * 1e-3), 1e-12));
  EXPECT_THAT(bhi, test::IsNearVector(Vec3(hi * 1e-2), 1e-12));
  EXPECT_THROW(ParseLengthUnit("inch"), Error);
}

TEST(Import, LimitsAreEnforced) {
  ImportOptions few;
  few.max_triangles = 5;
  EXPECT_THROW(ImportMesh(TestModel("OBJ/box.obj"), few), Error);
  few.isolated = false;
  EXPECT_THROW(ImportMesh(TestModel("OBJ/box.obj"), few), Error);
  EXPECT_THROW(ImportMesh("/nonexistent/model.obj"), Error);
  ImportOptions bad;
  bad.timeout_s = 0;
  EXPECT_THROW(bad.Validate(), Error);
}

TEST(Import, TimeoutKillsTheChild) {
  // A 100k-triangle OBJ cannot be forked, parsed and sent back within 1 ms.
  const std::string dir = test::MakeTempDir("cad_import_timeout");
  TriangleMesh big;
  for (int i = 0; i < 8400; ++i) Append(&big, MakeBox(Vec3(i, 0, 0), Vec3(i + 0.5, 1, 1)));
  WriteObj(dir + "/big.obj", big);
  ImportOptions fast;
  fast.timeout_s = 0.001;
  try {
    ImportMesh(dir + "/big.obj", fast);
    FAIL() << "imported within 1 ms";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("timed out"), std::string::npos) << e.what();
  }
}

TEST(Import, ErrorNamesTheFileAndAssimpsReason) {
  const std::string dir = test::MakeTempDir("cad_import_garbage");
  const std::string path = dir + "/garbage.obj";
  std::ofstream(path) << "v 0 0 0\nv 1 0 0\nf 1 2 7\n";
  try {
    ImportMesh(path);
    FAIL() << "imported";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(path + ": ", 0), 0u) << what;
  }
}

}  // namespace
}  // namespace verge::cad
