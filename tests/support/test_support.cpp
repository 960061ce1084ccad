#include "support/test_support.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

namespace verge::test {

std::string DatasetPath(const std::string& relative) {
  return std::string(VERGE_DATASETS_DIR) + "/" + relative;
}

std::string AssimpModelsDir() { return "/usr/share/assimp/models"; }

std::string MakeTempDir(const std::string& tag) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = tag;
  if (info) name += std::string("_") + info->test_suite_name() + "_" + info->name();
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  const auto dir = std::filesystem::temp_directory_path() / ("verge_test_" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

std::string WriteBesideNominalCamera(const std::string& tag, const std::string& file_name,
                                     const std::string& text) {
  const std::string dir = MakeTempDir(tag);
  std::filesystem::copy_file(DatasetPath("mockup/camera_nominal.yaml"), dir + "/cam.yaml");
  const std::string path = dir + "/" + file_name;
  std::ofstream(path) << text;
  return path;
}

std::uint64_t TestSeed(std::uint64_t fallback) {
  if (const char* s = std::getenv("VERGE_TEST_SEED")) return std::strtoull(s, nullptr, 10);
  return fallback;
}

std::string SeedTrace(std::uint64_t seed) {
  return "seed " + std::to_string(seed) + " (replay with VERGE_TEST_SEED=" + std::to_string(seed) +
         ")";
}

}  // namespace verge::test
