#include "verge/common/image.hpp"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>

#include "verge/common/error.hpp"

namespace verge {

namespace {

// The most pixels an image may declare: 2^26 (8192 x 8192). OpenCV's own limit
// (OPENCV_IO_MAX_IMAGE_PIXELS, read when the library loads) is 2^30, so a 51-byte BMP could
// make cv::imread allocate 2.7 GB before it found the data missing (image_fuzzer).
constexpr std::int64_t kMaxImagePixels = std::int64_t{1} << 26;

// What an image file's header declares, read before OpenCV decodes it: the format and the
// size. Formats verge reads: PNG, JPEG, BMP, PNM (P1-P6) and TIFF; the size is -1 x -1 when
// the header is too short or malformed to say (OpenCV then refuses the file itself).
struct DeclaredImage {
  const char* format = nullptr;  // nullptr: none of the formats above
  std::int64_t width = -1, height = -1;
};

std::uint32_t Be(const unsigned char* p, int n) {
  std::uint32_t v = 0;
  for (int i = 0; i < n; ++i) v = v << 8 | p[i];
  return v;
}
std::uint32_t Le(const unsigned char* p, int n) {
  std::uint32_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = v << 8 | p[i];
  return v;
}

// JPEG: the first start-of-frame segment (SOF0-SOF15 except DHT, JPG, DAC): height and width
// after the precision byte, big-endian. Segments are walked by their lengths; at most 1 MiB.
void ProbeJpeg(std::ifstream& in, DeclaredImage* d) {
  std::streamoff at = 2;
  for (int segments = 0; segments < 4096 && at < (std::streamoff{1} << 20); ++segments) {
    unsigned char h[9] = {};
    in.clear();
    in.seekg(at);
    if (!in.read(reinterpret_cast<char*>(h), 4) || h[0] != 0xFF) return;
    const int marker = h[1];
    if (marker == 0xFF) {  // fill byte
      ++at;
      continue;
    }
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {
      at += 2;  // markers without a length
      continue;
    }
    if (marker == 0xDA || marker == 0xD9) return;  // scan data or the end before any frame
    const std::uint32_t length = Be(h + 2, 2);
    if (length < 2) return;
    const bool sof =
        marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (sof) {
      if (!in.read(reinterpret_cast<char*>(h + 4), 5)) return;
      d->height = Be(h + 5, 2);
      d->width = Be(h + 7, 2);
      return;
    }
    at += 2 + static_cast<std::streamoff>(length);
  }
}

// TIFF: ImageWidth (256) and ImageLength (257) in the first image file directory.
void ProbeTiff(std::ifstream& in, bool little, DeclaredImage* d) {
  auto u = [&](const unsigned char* p, int n) { return little ? Le(p, n) : Be(p, n); };
  unsigned char h[8] = {};
  in.clear();
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(h), 8)) return;
  in.seekg(static_cast<std::streamoff>(u(h + 4, 4)));
  unsigned char n[2] = {};
  if (!in.read(reinterpret_cast<char*>(n), 2)) return;
  const std::uint32_t entries = std::min<std::uint32_t>(u(n, 2), 4096);
  for (std::uint32_t i = 0; i < entries; ++i) {
    unsigned char e[12] = {};
    if (!in.read(reinterpret_cast<char*>(e), 12)) return;
    const std::uint32_t tag = u(e, 2), type = u(e + 2, 2);
    if (tag != 256 && tag != 257) continue;
    const std::int64_t v = type == 3 ? u(e + 8, 2) : type == 4 ? u(e + 8, 4) : -1;
    (tag == 256 ? d->width : d->height) = v;
  }
  if (d->width < 0 || d->height < 0) d->width = d->height = -1;
}

// PNM (P1-P6): width and height, the first two numbers after the magic, '#' comments skipped.
void ProbePnm(std::ifstream& in, DeclaredImage* d) {
  in.clear();
  in.seekg(2);
  std::int64_t v[2] = {-1, -1};
  for (int k = 0; k < 2; ++k) {
    int c = in.get();
    for (int guard = 0; guard < 4096 && c != EOF; ++guard) {
      if (c == '#') {
        while (c != EOF && c != '\n') c = in.get();
      } else if (std::isspace(c)) {
        c = in.get();
      } else {
        break;
      }
    }
    if (c == EOF || !std::isdigit(c)) return;
    std::int64_t x = 0;
    for (int digits = 0; c != EOF && std::isdigit(c) && digits < 12; ++digits, c = in.get())
      x = 10 * x + (c - '0');
    v[k] = x;
  }
  d->width = v[0];
  d->height = v[1];
}

DeclaredImage ProbeImage(const std::string& path) {
  DeclaredImage d;
  std::ifstream in(path, std::ios::binary);
  unsigned char h[26] = {};
  in.read(reinterpret_cast<char*>(h), sizeof h);
  const std::streamsize got = in.gcount();
  auto starts = [&](const char* magic, int n) {
    return got >= n && std::equal(h, h + n, reinterpret_cast<const unsigned char*>(magic));
  };
  if (starts("\x89PNG\r\n\x1a\n", 8)) {
    d.format = "PNG";  // IHDR: width and height, big-endian, at bytes 16 and 20
    if (got >= 24) {
      d.width = Be(h + 16, 4);
      d.height = Be(h + 20, 4);
    }
  } else if (starts("BM", 2)) {
    d.format = "BMP";  // BITMAPINFOHEADER: little-endian, height negative for top-down
    if (got >= 26) {
      d.width = std::llabs(static_cast<std::int32_t>(Le(h + 18, 4)));
      d.height = std::llabs(static_cast<std::int32_t>(Le(h + 22, 4)));
    }
  } else if (starts("\xFF\xD8", 2)) {
    d.format = "JPEG";
    ProbeJpeg(in, &d);
  } else if (starts("II*\0", 4) || starts("MM\0*", 4)) {
    d.format = "TIFF";
    ProbeTiff(in, h[0] == 'I', &d);
  } else if (got >= 2 && h[0] == 'P' && h[1] >= '1' && h[1] <= '6') {
    d.format = "PNM";
    ProbePnm(in, &d);
  }
  return d;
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
  const DeclaredImage declared = ProbeImage(path);
  VERGE_THROW_IF(!declared.format, path << ": not a PNG, JPEG, BMP, PNM (P1-P6) or TIFF image");
  if (declared.width > 0 && declared.height > kMaxImagePixels / declared.width) {
    const bool fits = declared.width <= std::numeric_limits<std::int64_t>::max() / declared.height;
    throw Error(
        path, std::string("the ") + declared.format + " header declares " +
                  std::to_string(declared.width) + " x " + std::to_string(declared.height) + " = " +
                  (fits ? std::to_string(declared.width * declared.height) : "over 2^63") +
                  " pixels, more than the " + std::to_string(kMaxImagePixels) + " verge reads");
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
