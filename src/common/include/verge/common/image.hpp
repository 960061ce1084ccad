// A small owning image type for public interfaces, so that no OpenCV type appears in
// them. Row-major, tightly packed, 8-bit grey or 8-bit BGR.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace verge {

struct Image {
  int width = 0;
  int height = 0;
  int channels = 1;  // 1 (grey) or 3 (BGR)
  std::vector<std::uint8_t> pixels;

  Image() = default;
  Image(int w, int h, int c = 1, std::uint8_t fill = 0)
      : width(w), height(h), channels(c), pixels(static_cast<size_t>(w) * h * c, fill) {}
  bool empty() const { return width <= 0 || height <= 0 || pixels.empty(); }
  std::uint8_t& at(int x, int y, int c = 0) {
    return pixels[(static_cast<size_t>(y) * width + x) * channels + c];
  }
  std::uint8_t at(int x, int y, int c = 0) const {
    return pixels[(static_cast<size_t>(y) * width + x) * channels + c];
  }
};

// Reads a PNG, JPEG, BMP, PNM (P1-P6) or TIFF file, 8 bits per channel, as grey
// (channels = 1) or colour. Throws verge::Error naming the file when it cannot be read or
// decoded, is another format, or its header declares more than 2^26 pixels (checked before
// decoding: OpenCV's own limit, 2^30, lets a 51-byte file allocate gigabytes).
Image ReadImage(const std::string& path, bool grey = true);
// Writes by extension (.png recommended). Throws verge::Error on failure.
void WriteImage(const std::string& path, const Image& image);

}  // namespace verge
