#pragma once
// An 8-bit RGB image (rows from the top) and PNG files through libpng. Not rt-safe.

#include <cstdint>
#include <filesystem>
#include <vector>

namespace drivesim::visual {

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // width·height·3, row 0 at the top
  const std::uint8_t* at(int x, int y) const noexcept {
    return &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                 static_cast<std::size_t>(x)) *
                3];
  }
  double luma(int x, int y) const noexcept;  // Rec. 709 weights on the 8-bit values, 0 … 255
};

void write_png(const std::filesystem::path& file, const Image& img);  // throws runtime_error
Image read_png(const std::filesystem::path& file);                    // throws runtime_error

// Image difference statistics: mean |a − b| over all channels [0 … 255], and the fraction of
// pixels where any channel differs by more than `threshold`.
struct ImageDiff {
  double mean_abs = 0;
  double fraction_over = 0;
  int max_abs = 0;
};
ImageDiff compare(const Image& a, const Image& b, int threshold);  // throws on a size mismatch

}  // namespace drivesim::visual
