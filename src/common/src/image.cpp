#include "verge/common/image.hpp"

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "verge/common/error.hpp"

namespace verge {

namespace {

// The most pixels an image may declare: 2^26 (8192 x 8192). OpenCV's own limit
// (OPENCV_IO_MAX_IMAGE_PIXELS, read when the library loads) is 2^30, so a 51-byte BMP could
// make cv::imread allocate 2.7 GB before it found the data missing (image_fuzzer).
constexpr std::int64_t kMaxImagePixels = std::int64_t{1} << 26;

// The pixel count a BMP header declares (BITMAPINFOHEADER width and height at bytes 18 and
// 22, little-endian, height negative for top-down), or -1 when the file is not a BMP.
std::int64_t BmpDeclaredPixels(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char h[26] = {};
  if (!in.read(reinterpret_cast<char*>(h), sizeof h) || h[0] != 'B' || h[1] != 'M') return -1;
  auto le32 = [&](int o) {
    const std::uint32_t u = std::uint32_t{h[o]} | std::uint32_t{h[o + 1]} << 8 |
                            std::uint32_t{h[o + 2]} << 16 | std::uint32_t{h[o + 3]} << 24;
    return static_cast<std::int64_t>(static_cast<std::int32_t>(u));
  };
  return std::llabs(le32(18)) * std::llabs(le32(22));
}

}  // namespace

Image ReadImage(const std::string& path, bool grey) {
  {
    std::error_code ec;
    VERGE_THROW_IF(!std::filesystem::is_regular_file(path, ec),
                   path << ": no such image file (or not a regular file)");
    std::ifstream probe(path);
    VERGE_THROW_IF(!probe, path << ": cannot open image file");
  }
  const std::int64_t declared = BmpDeclaredPixels(path);
  VERGE_THROW_IF(declared > kMaxImagePixels, path << ": the BMP header declares " << declared
                                                  << " pixels, more than the " << kMaxImagePixels
                                                  << " verge reads");
  cv::Mat m;
  try {
    m = cv::imread(path, grey ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    throw Error(path, std::string("cannot decode image (") + e.msg + ")");
  }
  VERGE_THROW_IF(m.empty(), path << ": not an image OpenCV can decode");
  VERGE_THROW_IF(m.depth() != CV_8U, path << ": only 8-bit images are supported");
  Image img(m.cols, m.rows, m.channels());
  for (int y = 0; y < m.rows; ++y) {
    std::copy(m.ptr<std::uint8_t>(y), m.ptr<std::uint8_t>(y) + m.cols * m.channels(),
              img.pixels.begin() + static_cast<size_t>(y) * m.cols * m.channels());
  }
  return img;
}

void WriteImage(const std::string& path, const Image& image) {
  VERGE_THROW_IF(image.empty(), path << ": refusing to write an empty image");
  const cv::Mat m(image.height, image.width, image.channels == 3 ? CV_8UC3 : CV_8UC1,
                  const_cast<std::uint8_t*>(image.pixels.data()));
  bool ok = false;
  try {
    ok = cv::imwrite(path, m);
  } catch (const cv::Exception& e) {
    throw Error(path, std::string("cannot write image (") + e.msg + ")");
  }
  VERGE_THROW_IF(!ok, path << ": cannot write image");
}

}  // namespace verge
