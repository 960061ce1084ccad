#include "verge/common/reproducibility.hpp"

#include <gtest/gtest.h>

#include <filesystem>

namespace verge {
namespace {

TEST(Reproducibility, FindsALoadedLibraryByItsFileNameAndFollowsTheLinks) {
#if defined(__linux__)
  // Every test binary loads the C library and the C++ runtime.
  const std::string libc = LoadedLibraryPath("libc.so");
  ASSERT_FALSE(libc.empty());
  EXPECT_TRUE(std::filesystem::is_regular_file(libc)) << libc;
  EXPECT_FALSE(std::filesystem::is_symlink(libc)) << libc;
  EXPECT_NE(LoadedLibraryPath("libstdc++.so"), "");
#endif
  EXPECT_EQ(LoadedLibraryPath("libverge_no_such_library.so"), "");
}

TEST(Reproducibility, WarnsAboutAtlasLapackOnlyAndSaysHowToSelectTheReferenceOne) {
  // OpenCV's core (linked by verge::common) loads the system's liblapack.so.3.
  const std::string lapack = LoadedLibraryPath("liblapack.so");
  const std::string warning = ReproducibilityWarning();
  if (lapack.find("/atlas/") == std::string::npos) {
    EXPECT_EQ(warning, "") << "LAPACK: " << lapack;
  } else {
    EXPECT_NE(warning.find(lapack), std::string::npos) << warning;
    EXPECT_NE(warning.find("update-alternatives --set liblapack.so.3-"), std::string::npos)
        << warning;
    EXPECT_NE(warning.find("/lapack/liblapack.so.3"), std::string::npos) << warning;
  }
}

}  // namespace
}  // namespace verge
