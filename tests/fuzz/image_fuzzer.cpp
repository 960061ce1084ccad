// libFuzzer harness: verge::ReadImage (cv::imread: PNG, JPEG, PNM, BMP, TIFF, ...) on
// arbitrary bytes written to a temporary file, grey and colour. Every failure must be
// verge::Error; an accepted image must be consistent (size = width x height x channels).
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "fuzz_util.hpp"
#include "verge/common/image.hpp"

namespace {

void CheckImage(const verge::Image& image, int channels) {
  const size_t expected = static_cast<size_t>(image.width) * image.height * image.channels;
  if (image.empty() || image.channels != channels || image.pixels.size() != expected) {
    std::fprintf(stderr, "ReadImage returned an inconsistent image %dx%dx%d (%zu bytes)\n",
                 image.width, image.height, image.channels, image.pixels.size());
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  const std::string path = verge::fuzz::WriteInput("image.bin", data, size);
  verge::fuzz::ExpectOnlyVergeErrors("ReadImage(grey)",
                                     [&] { CheckImage(verge::ReadImage(path, true), 1); });
  verge::fuzz::ExpectOnlyVergeErrors("ReadImage(colour)",
                                     [&] { CheckImage(verge::ReadImage(path, false), 3); });
  return 0;
}
