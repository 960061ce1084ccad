// libFuzzer harness: verge::ReadCameraYaml (OpenCV FileStorage YAML) on arbitrary bytes
// written to a temporary file. Every failure must be verge::Error, and an accepted camera
// must pass its own Validate().
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "fuzz_util.hpp"
#include "verge/common/camera.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  const std::string path = verge::fuzz::WriteInput("camera.yaml", data, size);
  verge::fuzz::ExpectOnlyVergeErrors("ReadCameraYaml", [&] {
    const verge::CameraIntrinsics camera = verge::ReadCameraYaml(path);
    try {
      camera.Validate("accepted camera");
    } catch (const verge::Error& e) {
      std::fprintf(stderr, "ReadCameraYaml accepted an invalid camera: %s\n", e.what());
      std::abort();
    }
  });
  return 0;
}
