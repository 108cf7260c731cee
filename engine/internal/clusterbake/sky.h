// The sky: light arriving from infinitely far away in every direction that no geometry blocks
// (issue "solver", section 3). A scene input like its materials, so the solver and the Monte Carlo
// reference (a separate code path) read the same definition.
//
// Radiometry (DESIGN.md 3): the sky is a radiance L(w) (glTF "nits", linear RGB) arriving from
// direction w (unit, world space, pointing from the surface towards the sky). A point with normal
// n receives the irradiance H = integral over the visible part of the hemisphere of L(w) cos dw;
// an unoccluded constant sky gives H = pi * L.
//
// Kinds:
//   constant  one radiance for every direction (--sky R,G,B).
//   map       an equirectangular (latitude-longitude) OpenEXR image (--sky-exr FILE) in glTF
//             axes (+Y up). Row v spans the polar angle theta in [pi v / H, pi (v + 1) / H]
//             from the zenith (+Y; row 0) to the nadir (last row); column u spans the azimuth
//             phi in [2 pi u / W, 2 pi (u + 1) / W], with w = (sin theta sin phi, cos theta,
//             -sin theta cos phi): the left edge looks along -Z, a quarter across along +X,
//             the centre along +Z. Texels are looked up nearest, no filtering.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake {

class Sky {
public:
    enum class Kind { kNone, kConstant, kMap };

    Sky() = default;
    static Sky constant(Vec3f radiance);
    // Reads an RGB(A) OpenEXR file (any channel type; alpha ignored). kIoError when the file
    // cannot be read, kInvalidInput for a non-finite or negative texel (located by pixel) or an
    // image smaller than 2 x 1.
    static Expected<Sky> load_exr(const std::string& path);
    // The same from the file's bytes; `name` is what messages call it.
    static Expected<Sky> decode_exr(std::span<const uint8_t> bytes, const std::string& name);
    // A map from texels in memory (row-major, row 0 = zenith); for tests. CHECKs the size.
    static Sky map(int width, int height, std::vector<Vec3f> texels);

    Kind kind() const { return kind_; }
    bool emits() const { return kind_ != Kind::kNone && max_component(max_radiance_) > 0.0f; }
    // The radiance arriving from unit direction w.
    Vec3f radiance(Vec3f w) const;
    // The largest radiance of any direction (the constant, or the brightest texel).
    Vec3f max_radiance() const { return max_radiance_; }
    int width() const { return width_; }
    int height() const { return height_; }
    const std::vector<Vec3f>& texels() const { return texels_; }

    // The map convention, both ways: the unit direction at the centre of pixel (u, v), and the
    // pixel whose area contains direction w.
    Vec3f direction_of_pixel(int u, int v) const;
    void pixel_of_direction(Vec3f w, int& u, int& v) const;

private:
    Kind kind_ = Kind::kNone;
    Vec3f constant_{};
    Vec3f max_radiance_{};
    int width_ = 0, height_ = 0;
    std::vector<Vec3f> texels_;
};

}  // namespace clusterbake
