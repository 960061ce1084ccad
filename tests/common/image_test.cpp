// ReadImage / WriteImage (image.hpp): the formats round-trip, and a header declaring more
// pixels than verge reads is refused before OpenCV allocates them, naming the file, the
// format and the declared size.
#include "verge/common/image.hpp"

#include <fstream>
#include <string>
#include <vector>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"

namespace verge {
namespace {

using testing::HasSubstr;

Image Pattern(int width, int height) {
  Image img(width, height, 1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      img.pixels[static_cast<size_t>(y) * width + x] = (x * 37 + y * 11) % 256;
  return img;
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string Be16(unsigned v) { return {static_cast<char>(v >> 8), static_cast<char>(v & 0xFF)}; }
std::string Be32(unsigned v) { return Be16(v >> 16) + Be16(v & 0xFFFF); }
std::string Le16(unsigned v) { return {static_cast<char>(v & 0xFF), static_cast<char>(v >> 8)}; }
std::string Le32(unsigned v) { return Le16(v & 0xFFFF) + Le16(v >> 16); }

// Every format ReadImage accepts comes back with its size (and, lossless, its pixels).
TEST(ReadImage, EveryAcceptedFormatRoundTrips) {
  const std::string dir = test::MakeTempDir("image_roundtrip");
  const Image img = Pattern(23, 17);
  for (const std::string ext : {"png", "bmp", "pgm", "tif", "jpg"}) {
    const std::string path = dir + "/pattern." + ext;
    WriteImage(path, img);
    const Image back = ReadImage(path, true);
    EXPECT_EQ(back.width, 23) << ext;
    EXPECT_EQ(back.height, 17) << ext;
    if (ext != "jpg") {
      EXPECT_EQ(back.pixels, img.pixels) << ext;
    }
  }
}

// Headers of a few dozen bytes declaring 20000 x 20000 = 4e8 pixels (above 2^26; OpenCV
// would try 400 MB to 1.2 GB): refused before decoding, with the file, format and size.
TEST(ReadImage, HeaderDeclaringTooManyPixelsIsRefusedPerFormat) {
  const std::string dir = test::MakeTempDir("image_huge");
  const unsigned n = 20000;
  struct Case {
    const char* name;
    const char* format;
    std::string bytes;
  };
  const std::string jfif =
      std::string("\xFF\xE0", 2) + Be16(16) + std::string("JFIF\0\1\1\0\0\1\0\1\0\0", 14);
  const std::vector<Case> cases = {
      {"huge.png", "PNG",
       std::string("\x89PNG\r\n\x1a\n", 8) + Be32(13) + "IHDR" + Be32(n) + Be32(n) +
           std::string("\x08\x00\x00\x00\x00", 5) + Be32(0)},
      {"huge.jpg", "JPEG",
       std::string("\xFF\xD8", 2) + jfif + std::string("\xFF\xC0", 2) + Be16(11) + "\x08" +
           Be16(n) + Be16(n) + std::string("\x01\x01\x11\x00", 4)},
      {"huge_le.tif", "TIFF",
       std::string("II*\0", 4) + Le32(8) + Le16(2) + Le16(256) + Le16(4) + Le32(1) + Le32(n) +
           Le16(257) + Le16(3) + Le32(1) + Le16(n) + Le16(0) + Le32(0)},
      {"huge_be.tif", "TIFF",
       std::string("MM\0*", 4) + Be32(8) + Be16(2) + Be16(256) + Be16(3) + Be32(1) + Be16(n) +
           Be16(0) + Be16(257) + Be16(4) + Be32(1) + Be32(n) + Be32(0)},
      {"huge.pgm", "PNM", "P5\n# a comment\n20000 20000\n255\n"},
      {"huge.bmp", "BMP",
       std::string("BM", 2) + Le32(54) + Le32(0) + Le32(54) + Le32(40) + Le32(n) + Le32(n) +
           Le16(1) + Le16(8)},
  };
  for (const Case& c : cases) {
    const std::string path = dir + "/" + c.name;
    WriteBytes(path, c.bytes);
    try {
      ReadImage(path, true);
      ADD_FAILURE() << "accepted " << path;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr(path));
      EXPECT_THAT(e.what(), HasSubstr(std::string(c.format) +
                                      " header declares 20000 x 20000 = 400000000 pixels"));
    }
  }
}

// The largest sizes a PNG header can declare: the product does not fit 63 bits, and the
// message says so instead of overflowing.
TEST(ReadImage, HeaderWhosePixelCountOverflowsIsRefused) {
  const std::string path = test::MakeTempDir("image_overflow") + "/max.png";
  WriteBytes(path, std::string("\x89PNG\r\n\x1a\n", 8) + Be32(13) + "IHDR" + Be32(0xFFFFFFFFu) +
                       Be32(0xFFFFFFFFu) + std::string("\x08\x00\x00\x00\x00", 5) + Be32(0));
  try {
    ReadImage(path, false);
    ADD_FAILURE() << "accepted " << path;
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("4294967295 x 4294967295 = over 2^63 pixels"));
  }
}

// Another format, or none: named, not handed to OpenCV.
TEST(ReadImage, OtherFormatsAreRefusedNamingWhatIsRead) {
  const std::string dir = test::MakeTempDir("image_other");
  for (const std::string& bytes : {std::string("GIF89a\1\0\1\0\0\0\0;"), std::string("hello")}) {
    const std::string path = dir + "/other.img";
    WriteBytes(path, bytes);
    try {
      ReadImage(path, true);
      ADD_FAILURE() << "accepted " << bytes;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr(path));
      EXPECT_THAT(e.what(), HasSubstr("not a PNG, JPEG, BMP, PNM (P1-P6) or TIFF image"));
    }
  }
}

}  // namespace
}  // namespace verge
