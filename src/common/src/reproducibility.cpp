#include "verge/common/reproducibility.hpp"

#include <climits>
#include <cstdlib>
#include <string>

#if defined(__linux__)
#include <link.h>
#endif

namespace verge {

std::string LoadedLibraryPath(const std::string& stem) {
#if defined(__linux__)
  struct Search {
    const std::string* stem;
    std::string path;
  } search{&stem, ""};
  dl_iterate_phdr(
      [](dl_phdr_info* info, size_t, void* data) -> int {
        auto* s = static_cast<Search*>(data);
        if (info->dlpi_name == nullptr || info->dlpi_name[0] == '\0') return 0;
        const std::string name = info->dlpi_name;
        const size_t slash = name.rfind('/');
        const std::string file = slash == std::string::npos ? name : name.substr(slash + 1);
        if (file.compare(0, s->stem->size(), *s->stem) != 0) return 0;
        char resolved[PATH_MAX];
        s->path = realpath(name.c_str(), resolved) != nullptr ? std::string(resolved) : name;
        return 1;  // stop: the first match is the one the loader binds
      },
      &search);
  return search.path;
#else
  (void)stem;
  return "";
#endif
}

std::string ReproducibilityWarning() {
  const std::string lapack = LoadedLibraryPath("liblapack.so");
  const size_t atlas = lapack.find("/atlas/");
  if (atlas != std::string::npos) {
    // Debian's layout: <libdir>/atlas/liblapack.so.3 and <libdir>/lapack/liblapack.so.3,
    // chosen by the alternative liblapack.so.3-<multiarch triplet> (libdir's last part).
    const std::string libdir = lapack.substr(0, atlas);
    const std::string triplet = libdir.substr(libdir.rfind('/') + 1);
    return "liblapack.so.3 is ATLAS's (" + lapack +
           "): its results move in their last bits with what the calling thread ran before, "
           "so trials that calibrate a head (OpenCV's calibrations call LAPACK) can differ "
           "with --threads and the shard split. For bit-reproducible figures select the "
           "reference LAPACK: sudo update-alternatives --set liblapack.so.3-" +
           triplet + " " + libdir + "/lapack/liblapack.so.3 (scripts/install_deps.sh does; " +
           "docs/reliability.md)";
  }
  return "";
}

}  // namespace verge
