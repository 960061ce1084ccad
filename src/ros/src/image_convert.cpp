#include "image_convert.hpp"

#include <sensor_msgs/image_encodings.h>
#include <cmath>

namespace verge::ros {

bool ImageToGrey(const sensor_msgs::Image& msg, Image* grey, std::string* why) {
  namespace enc = sensor_msgs::image_encodings;
  int channels = 0;
  int r = 2, g = 1, b = 0;
  if (msg.encoding == enc::MONO8) {
    channels = 1;
  } else if (msg.encoding == enc::BGR8 || msg.encoding == enc::BGRA8) {
    channels = msg.encoding == enc::BGR8 ? 3 : 4;
  } else if (msg.encoding == enc::RGB8 || msg.encoding == enc::RGBA8) {
    channels = msg.encoding == enc::RGB8 ? 3 : 4;
    r = 0;
    b = 2;
  } else {
    *why = "image encoding '" + msg.encoding + "' not supported (mono8, bgr8, rgb8, bgra8, rgba8)";
    return false;
  }
  const size_t w = msg.width, h = msg.height;
  if (w == 0 || h == 0 || msg.step < w * channels || msg.data.size() < msg.step * h) {
    *why = "malformed image message (size, step or data)";
    return false;
  }
  *grey = Image(static_cast<int>(w), static_cast<int>(h), 1);
  for (size_t y = 0; y < h; ++y) {
    const std::uint8_t* row = msg.data.data() + y * msg.step;
    for (size_t x = 0; x < w; ++x) {
      const std::uint8_t* p = row + x * channels;
      grey->pixels[y * w + x] =
          channels == 1
              ? p[0]
              : static_cast<std::uint8_t>(std::lround(0.299 * p[r] + 0.587 * p[g] + 0.114 * p[b]));
    }
  }
  return true;
}

void GreyToImage(const Image& image, sensor_msgs::Image* msg) {
  namespace enc = sensor_msgs::image_encodings;
  msg->width = static_cast<std::uint32_t>(image.width);
  msg->height = static_cast<std::uint32_t>(image.height);
  msg->encoding = image.channels == 3 ? enc::BGR8 : enc::MONO8;
  msg->is_bigendian = 0;
  msg->step = static_cast<std::uint32_t>(image.width * image.channels);
  msg->data = image.pixels;
}

}  // namespace verge::ros
