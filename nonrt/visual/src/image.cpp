#include "drivesim/visual/image.hpp"

#include <png.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

namespace drivesim::visual {

double Image::luma(int x, int y) const noexcept {
  const std::uint8_t* p = at(x, y);
  return 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
}

void write_png(const std::filesystem::path& file, const Image& img) {
  png_image pi{};
  pi.version = PNG_IMAGE_VERSION;
  pi.width = static_cast<png_uint_32>(img.width);
  pi.height = static_cast<png_uint_32>(img.height);
  pi.format = PNG_FORMAT_RGB;
  if (!png_image_write_to_file(&pi, file.c_str(), 0, img.rgb.data(), 0, nullptr)) {
    throw std::runtime_error(file.string() + ": cannot write PNG: " + pi.message);
  }
}

Image read_png(const std::filesystem::path& file) {
  png_image pi{};
  pi.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&pi, file.c_str())) {
    throw std::runtime_error(file.string() + ": cannot read PNG: " + pi.message);
  }
  pi.format = PNG_FORMAT_RGB;
  Image img;
  img.width = static_cast<int>(pi.width);
  img.height = static_cast<int>(pi.height);
  img.rgb.resize(PNG_IMAGE_SIZE(pi));
  if (!png_image_finish_read(&pi, nullptr, img.rgb.data(), 0, nullptr)) {
    throw std::runtime_error(file.string() + ": cannot read PNG: " + pi.message);
  }
  return img;
}

ImageDiff compare(const Image& a, const Image& b, int threshold) {
  if (a.width != b.width || a.height != b.height || a.rgb.size() != b.rgb.size()) {
    throw std::runtime_error("compare: images of different sizes");
  }
  ImageDiff d;
  std::size_t over = 0;
  double sum = 0;
  const std::size_t n = a.rgb.size() / 3;
  for (std::size_t i = 0; i < n; ++i) {
    int m = 0;
    for (std::size_t c = 0; c < 3; ++c) {
      const int e = std::abs(int{a.rgb[3 * i + c]} - int{b.rgb[3 * i + c]});
      sum += e;
      m = std::max(m, e);
    }
    d.max_abs = std::max(d.max_abs, m);
    if (m > threshold) ++over;
  }
  d.mean_abs = n ? sum / static_cast<double>(3 * n) : 0;
  d.fraction_over = n ? static_cast<double>(over) / static_cast<double>(n) : 0;
  return d;
}

}  // namespace drivesim::visual
