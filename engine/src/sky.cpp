#include "clusterbake/sky.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <stdexcept>

#include <ImfArray.h>
#include <ImfIO.h>
#include <ImfRgbaFile.h>

#include "clusterbake/check.h"
#include "read_file.h"

namespace clusterbake {
namespace {
constexpr double kPi = 3.14159265358979323846;
}

Sky Sky::constant(Vec3f radiance) {
    Sky sky;
    sky.kind_ = Kind::kConstant;
    sky.constant_ = radiance;
    sky.max_radiance_ = radiance;
    return sky;
}

Sky Sky::map(int width, int height, std::vector<Vec3f> texels) {
    CB_CHECK(width >= 2 && height >= 1 && texels.size() == size_t(width) * size_t(height));
    Sky sky;
    sky.kind_ = Kind::kMap;
    sky.width_ = width;
    sky.height_ = height;
    sky.texels_ = std::move(texels);
    for (const Vec3f& t : sky.texels_) sky.max_radiance_ = max(sky.max_radiance_, t);
    return sky;
}

namespace {

// An OpenEXR input stream over bytes in memory, so a sky map sent with a request is decoded
// without a temporary file.
class MemoryStream final : public Imf::IStream {
public:
    MemoryStream(std::span<const uint8_t> bytes, const std::string& name)
        : Imf::IStream(name.c_str()), bytes_(bytes) {}
    bool read(char c[], int n) override {
        if (n < 0 || uint64_t(n) > bytes_.size() - at_)
            throw std::runtime_error("unexpected end of file");
        std::memcpy(c, bytes_.data() + at_, size_t(n));
        at_ += uint64_t(n);
        return at_ < bytes_.size();
    }
    uint64_t tellg() override { return at_; }
    void seekg(uint64_t pos) override {
        if (pos > bytes_.size()) throw std::runtime_error("seek past the end of the file");
        at_ = pos;
    }

private:
    std::span<const uint8_t> bytes_;
    uint64_t at_ = 0;
};

}  // namespace

Expected<Sky> Sky::load_exr(const std::string& path) {
    Expected<std::vector<uint8_t>> bytes = detail::read_whole_file(path);
    if (!bytes) return bytes.status();
    return decode_exr(*bytes, path);
}

Expected<Sky> Sky::decode_exr(std::span<const uint8_t> bytes, const std::string& name) {
    const std::string& path = name;
    int width = 0, height = 0;
    Imf::Array2D<Imf::Rgba> pixels;
    try {
        MemoryStream stream(bytes, name);
        Imf::RgbaInputFile file(stream);
        const Imath::Box2i window = file.dataWindow();
        width = window.max.x - window.min.x + 1;
        height = window.max.y - window.min.y + 1;
        if (width < 2 || height < 1 || int64_t(width) * height > (int64_t(1) << 28))
            return Status(StatusCode::kInvalidInput,
                          path + ": a sky map must be at least 2 x 1 and at most 2^28 pixels, got " +
                              std::to_string(width) + " x " + std::to_string(height));
        pixels.resizeErase(height, width);
        file.setFrameBuffer(&pixels[0][0] - window.min.x - window.min.y * width, 1, width);
        file.readPixels(window.min.y, window.max.y);
    } catch (const std::exception& e) {
        return Status(StatusCode::kInvalidInput, path + ": cannot read as OpenEXR: " + e.what());
    }
    std::vector<Vec3f> texels(size_t(width) * size_t(height));
    for (int v = 0; v < height; ++v)
        for (int u = 0; u < width; ++u) {
            const Imf::Rgba& p = pixels[v][u];
            const Vec3f t{float(p.r), float(p.g), float(p.b)};
            for (int c = 0; c < 3; ++c)
                if (!std::isfinite(t[c]) || t[c] < 0.0f)
                    return Status(StatusCode::kInvalidInput,
                                  path + ": pixel (" + std::to_string(u) + ", " +
                                      std::to_string(v) +
                                      ") is negative or not finite; a sky radiance must be >= 0");
            texels[size_t(v) * width + u] = t;
        }
    return map(width, height, std::move(texels));
}

Vec3f Sky::direction_of_pixel(int u, int v) const {
    const double theta = kPi * (v + 0.5) / height_;
    const double phi = 2.0 * kPi * (u + 0.5) / width_;
    return Vec3f{float(std::sin(theta) * std::sin(phi)), float(std::cos(theta)),
                 float(-std::sin(theta) * std::cos(phi))};
}

void Sky::pixel_of_direction(Vec3f w, int& u, int& v) const {
    const double theta = std::acos(std::clamp(double(w.y), -1.0, 1.0));
    double phi = std::atan2(double(w.x), -double(w.z));
    if (phi < 0.0) phi += 2.0 * kPi;
    u = std::clamp(int(phi / (2.0 * kPi) * width_), 0, width_ - 1);
    v = std::clamp(int(theta / kPi * height_), 0, height_ - 1);
}

Vec3f Sky::radiance(Vec3f w) const {
    switch (kind_) {
        case Kind::kNone: return {};
        case Kind::kConstant: return constant_;
        case Kind::kMap: {
            int u = 0, v = 0;
            pixel_of_direction(w, u, v);
            return texels_[size_t(v) * width_ + u];
        }
    }
    return {};
}

}  // namespace clusterbake
