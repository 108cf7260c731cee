// The sky (sky.h): the equirectangular convention both ways, and the OpenEXR reader with its
// errors.
#include "clusterbake/sky.h"

#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <ImfRgbaFile.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

namespace clusterbake {
namespace {

namespace fs = std::filesystem;

// A map whose texel (u, v) has radiance (u, v, 1), so a lookup says which pixel it hit.
Sky indexed_map(int w, int h) {
    std::vector<Vec3f> texels;
    for (int v = 0; v < h; ++v)
        for (int u = 0; u < w; ++u) texels.push_back(Vec3f(float(u), float(v), 1.0f));
    return Sky::map(w, h, texels);
}

TEST(Sky, PixelAndDirectionRoundTrip) {
    const Sky sky = indexed_map(16, 8);
    for (int v = 0; v < 8; ++v)
        for (int u = 0; u < 16; ++u) {
            const Vec3f w = sky.direction_of_pixel(u, v);
            EXPECT_NEAR(length(w), 1.0f, 1e-6f);  // unit, float rounding
            int pu = -1, pv = -1;
            sky.pixel_of_direction(w, pu, pv);
            EXPECT_EQ(pu, u) << "v " << v;
            EXPECT_EQ(pv, v) << "u " << u;
            EXPECT_EQ(sky.radiance(w), Vec3f(float(u), float(v), 1.0f));
        }
}

TEST(Sky, DocumentedConvention) {
    const Sky sky = indexed_map(16, 8);
    int u = -1, v = -1;
    // Row 0 is the zenith (+Y), the last row the nadir.
    sky.pixel_of_direction({0, 1, 0}, u, v);
    EXPECT_EQ(v, 0);
    sky.pixel_of_direction({0, -1, 0}, u, v);
    EXPECT_EQ(v, 7);
    // On the horizon: the left edge looks along -Z, a quarter across along +X, the centre
    // along +Z, three quarters along -X. (Directions a little past each boundary, so that the
    // pixel is unambiguous.)
    const float s = std::sin(0.01f), c = std::cos(0.01f);
    sky.pixel_of_direction({s, 0.001f, -c}, u, v);  // just right of -Z
    EXPECT_EQ(u, 0);
    EXPECT_EQ(v, 3);  // just above the horizon: the last row of the upper half
    sky.pixel_of_direction({c, -0.001f, s}, u, v);  // just past +X
    EXPECT_EQ(u, 4);
    EXPECT_EQ(v, 4);  // just below the horizon
    sky.pixel_of_direction({-s, 0.0f, c}, u, v);  // just past +Z
    EXPECT_EQ(u, 8);
    sky.pixel_of_direction({-c, 0.0f, -s}, u, v);  // just past -X
    EXPECT_EQ(u, 12);
    // Pixel centres: column 0 centre sits half a column (pi / 16) right of -Z, towards +X.
    const Vec3f w = sky.direction_of_pixel(0, 3);
    const float theta = float(std::numbers::pi * 3.5 / 8), phi = float(std::numbers::pi / 16);
    EXPECT_NEAR(w.x, std::sin(theta) * std::sin(phi), 1e-6f);
    EXPECT_NEAR(w.y, std::cos(theta), 1e-6f);
    EXPECT_NEAR(w.z, -std::sin(theta) * std::cos(phi), 1e-6f);
}

TEST(Sky, ConstantAndNone) {
    const Sky none;
    EXPECT_EQ(none.kind(), Sky::Kind::kNone);
    EXPECT_FALSE(none.emits());
    EXPECT_EQ(none.radiance({0, 1, 0}), Vec3f(0.0f));
    const Sky sky = Sky::constant({1, 2, 3});
    EXPECT_TRUE(sky.emits());
    EXPECT_EQ(sky.radiance({0.6f, -0.8f, 0}), Vec3f(1, 2, 3));
    EXPECT_EQ(sky.max_radiance(), Vec3f(1, 2, 3));
    EXPECT_FALSE(Sky::constant(Vec3f(0.0f)).emits());
}

class SkyExr : public ::testing::Test {
protected:
    void SetUp() override {
        std::string pattern = (fs::temp_directory_path() / "clusterbake sky XXXXXX").string();
        ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
        dir_ = pattern;
    }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(dir_, ec);
    }

    // A w x h half-float RGBA EXR whose pixel (u, v) is value(u, v).
    template <typename F>
    std::string write(const std::string& name, int w, int h, F value) {
        const std::string path = (dir_ / name).string();
        std::vector<Imf::Rgba> pixels;
        for (int v = 0; v < h; ++v)
            for (int u = 0; u < w; ++u) {
                const Vec3f c = value(u, v);
                pixels.emplace_back(c.x, c.y, c.z, 1.0f);
            }
        Imf::RgbaOutputFile file(path.c_str(), w, h, Imf::WRITE_RGBA);
        file.setFrameBuffer(pixels.data(), 1, size_t(w));
        file.writePixels(h);
        return path;
    }

    fs::path dir_;
};

TEST_F(SkyExr, LoadsTheTexelsInOrder) {
    // Small integers and halves are exact in half floats.
    const std::string path = write("sky map.exr", 6, 3, [](int u, int v) {
        return Vec3f(float(u), float(v), 0.5f);
    });
    Expected<Sky> sky = Sky::load_exr(path);
    ASSERT_TRUE(sky) << sky.status().to_string();
    EXPECT_EQ(sky->kind(), Sky::Kind::kMap);
    EXPECT_EQ(sky->width(), 6);
    EXPECT_EQ(sky->height(), 3);
    for (int v = 0; v < 3; ++v)
        for (int u = 0; u < 6; ++u)
            EXPECT_EQ(sky->texels()[size_t(v * 6 + u)], Vec3f(float(u), float(v), 0.5f));
    EXPECT_EQ(sky->max_radiance(), Vec3f(5, 2, 0.5f));
    EXPECT_EQ(sky->radiance({0, 1, 0}).y, 0.0f) << "row 0 is the zenith";
}

TEST_F(SkyExr, Errors) {
    Expected<Sky> missing = Sky::load_exr((dir_ / "no such sky.exr").string());
    ASSERT_FALSE(missing);
    EXPECT_EQ(missing.status().code(), StatusCode::kInvalidInput);  // the caller's bad input
    EXPECT_NE(missing.status().message().find("no such sky.exr"), std::string::npos);

    const std::string text = (dir_ / "not an exr.exr").string();
    std::ofstream(text) << "hello";
    Expected<Sky> garbage = Sky::load_exr(text);
    ASSERT_FALSE(garbage);
    EXPECT_EQ(garbage.status().code(), StatusCode::kInvalidInput) << "a file that is not EXR is bad input";
    const uint8_t truncated[] = {0x76, 0x2f, 0x31, 0x01, 0x02};  // the EXR magic, then nothing
    Expected<Sky> cut = Sky::decode_exr(truncated, "upload");
    ASSERT_FALSE(cut);
    EXPECT_EQ(cut.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(cut.status().message().find("upload"), std::string::npos) << cut.status().message();

    const std::string negative = write("negative.exr", 4, 2, [](int u, int v) {
        return u == 2 && v == 1 ? Vec3f(1.0f, -1.0f, 1.0f) : Vec3f(1.0f);
    });
    Expected<Sky> bad = Sky::load_exr(negative);
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(bad.status().message().find("(2, 1)"), std::string::npos) << bad.status().message();

    const std::string tiny = write("tiny.exr", 1, 1, [](int, int) { return Vec3f(1.0f); });
    Expected<Sky> small = Sky::load_exr(tiny);
    ASSERT_FALSE(small);
    EXPECT_EQ(small.status().code(), StatusCode::kInvalidInput);
}

}  // namespace
}  // namespace clusterbake
