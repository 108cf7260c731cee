// A small 8-bit RGB image for previews and diagnostic pictures, with PNG output.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "clusterbake/status.h"

namespace clusterbake {

struct Rgb8 {
    uint8_t r = 0, g = 0, b = 0;
    constexpr bool operator==(const Rgb8&) const = default;
};

// Row-major, top row first, 3 bytes per pixel (sRGB-encoded values, as PNG viewers expect).
struct ImageRgb8 {
    int width = 0;
    int height = 0;
    std::vector<Rgb8> pixels;  // width * height

    ImageRgb8() = default;
    ImageRgb8(int w, int h, Rgb8 fill = {}) : width(w), height(h), pixels(size_t(w) * h, fill) {}

    bool empty() const { return width <= 0 || height <= 0; }
    Rgb8& at(int x, int y) { return pixels[size_t(y) * width + x]; }
    const Rgb8& at(int x, int y) const { return pixels[size_t(y) * width + x]; }

    // Copies src into this image with its top-left corner at (x, y), clipped to this image.
    void blit(const ImageRgb8& src, int x, int y);
};

// PNG bytes of the image (stb_image_write, default compression). Empty for an empty image.
std::vector<uint8_t> encode_png(const ImageRgb8& image);

// Writes the PNG atomically (temporary file, fsync, rename). kInvalidInput for an empty image,
// kIoError with the path when the file cannot be written.
Status write_png(const ImageRgb8& image, const std::string& path);

}  // namespace clusterbake
