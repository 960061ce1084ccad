#include "verge/common/image.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "verge/common/error.hpp"

namespace verge {

namespace {

// OpenCV refuses images whose header declares more pixels than OPENCV_IO_MAX_IMAGE_PIXELS
// (read once, at its first decode; default 2^30, i.e. a 51-byte BMP may ask for 3 GB).
// verge's limit, kMaxImagePixels, unless the user set the variable.
constexpr const char* kMaxImagePixels = "67108864";  // 2^26: 8192 x 8192
void LimitDecodedImageSize() {
  static const bool once = [] {
    setenv("OPENCV_IO_MAX_IMAGE_PIXELS", kMaxImagePixels, /*overwrite=*/0);
    return true;
  }();
  (void)once;
}

}  // namespace

Image ReadImage(const std::string& path, bool grey) {
  LimitDecodedImageSize();
  {
    std::error_code ec;
    VERGE_THROW_IF(!std::filesystem::is_regular_file(path, ec),
                   path << ": no such image file (or not a regular file)");
    std::ifstream probe(path);
    VERGE_THROW_IF(!probe, path << ": cannot open image file");
  }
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
