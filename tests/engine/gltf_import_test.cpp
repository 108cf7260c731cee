// glTF import end to end: small files built in memory (gltf_test_files.h), and every real scene
// in ../shared/scenes. Positions are exact in float for the small files unless a tolerance is
// stated next to the assertion.
#include "clusterbake/gltf_import.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include <unistd.h>

#include "clusterbake/sidecar_files.h"
#include "gltf_test_files.h"

namespace clusterbake {
namespace {

using testing::GltfBuilder;
using nlohmann::json;

// glTF primitive modes.
constexpr int kLines = 1, kStrip = 5, kFan = 6;

const std::vector<Vec3f> kTriangle = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};  // CCW seen from +Z

Expected<ImportResult> import(const std::vector<uint8_t>& bytes, ImportOptions options = {}) {
    return import_gltf_memory(bytes, options);
}

bool has_warning(const ImportResult& r, const std::string& part) {
    for (const std::string& w : r.warnings)
        if (w.find(part) != std::string::npos) return true;
    return false;
}

void expect_near(Vec3f a, Vec3f b, float tolerance) {
    EXPECT_NEAR(a.x, b.x, tolerance) << a << " vs " << b;
    EXPECT_NEAR(a.y, b.y, tolerance) << a << " vs " << b;
    EXPECT_NEAR(a.z, b.z, tolerance) << a << " vs " << b;
}

// One mesh with one triangle; nodes are the test's business.
GltfBuilder triangle_mesh() {
    GltfBuilder b;
    const int pos = b.add_positions(kTriangle);  // accessors[0]
    const int idx = b.add_indices({0, 1, 2});    // accessors[1]
    b.add_mesh(pos, idx);
    return b;
}

TEST(GltfImport, TransformsAndInstancing) {
    GltfBuilder b = triangle_mesh();
    const int moved = b.add_node({{"mesh", 0}, {"name", "moved"}, {"translation", {10, 0, 0}}});
    // Rotation by 90 degrees about +Z (quaternion x, y, z, w) under a parent scaled by 2.
    const float h = std::sqrt(0.5f);
    const int rotated = b.add_node({{"mesh", 0}, {"rotation", {0, 0, h, h}}});
    const int parent = b.add_node({{"children", {rotated}}, {"scale", {2, 2, 2}}});
    // A column-major matrix translating by (0, 0, 5).
    const int matrix = b.add_node(
        {{"mesh", 0}, {"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 5, 1}}});
    b.set_scene({moved, parent, matrix});

    for (const auto& bytes : {b.gltf_bytes(), b.glb()}) {
        auto r = import(bytes);
        ASSERT_TRUE(r) << r.status().to_string();
        const Scene& s = r->scene;
        ASSERT_EQ(s.triangle_count(), 3u);
        ASSERT_EQ(s.objects.size(), 3u);  // one mesh under three nodes: three objects
        EXPECT_EQ(s.objects[0].node, moved);
        EXPECT_EQ(s.objects[0].name, "moved");
        EXPECT_EQ(s.objects[1].node, rotated);
        EXPECT_EQ(s.objects[2].node, matrix);
        for (uint32_t o = 0; o < 3; ++o) {
            EXPECT_EQ(s.objects[o].mesh, 0);
            EXPECT_EQ(s.objects[o].primitive, 0);
            EXPECT_EQ(s.objects[o].first_triangle, o);
            EXPECT_EQ(s.objects[o].triangle_count, 1u);
            EXPECT_EQ(s.object[o], o);
            EXPECT_EQ(s.source_vertices[o], (std::array<uint32_t, 3>{0, 1, 2}));
        }
        const float tol = 1e-6f;  // quaternion and matrix products in double, stored in float
        expect_near(s.p0[0], {10, 0, 0}, tol);
        expect_near(s.p1[0], {11, 0, 0}, tol);
        expect_near(s.p2[0], {10, 1, 0}, tol);
        expect_near(s.p1[1], {0, 2, 0}, tol);   // (1,0,0) rotated to +Y, scaled by 2
        expect_near(s.p2[1], {-2, 0, 0}, tol);  // (0,1,0) rotated to -X, scaled by 2
        EXPECT_NEAR(s.area[1], 2.0f, 1e-6f);
        expect_near(s.p2[2], {0, 1, 5}, tol);
        for (size_t t = 0; t < 3; ++t) expect_near(s.normal[t], {0, 0, 1}, tol);
    }
}

TEST(GltfImport, DefaultSceneSelectionAndNoScenes) {
    GltfBuilder b = triangle_mesh();
    const int a = b.add_node({{"mesh", 0}});
    const int c = b.add_node({{"mesh", 0}, {"translation", {0, 0, 3}}});
    b.doc["scenes"] = json::array({{{"nodes", {a}}}, {{"nodes", {c}}}});
    b.doc["scene"] = 1;
    auto r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    ASSERT_EQ(r->scene.objects.size(), 1u);
    EXPECT_EQ(r->scene.objects[0].node, c);

    // Without scenes every root node is drawn.
    b.doc.erase("scenes");
    b.doc.erase("scene");
    r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_EQ(r->scene.objects.size(), 2u);
}

TEST(GltfImport, StripsAndFans) {
    // A unit quad: v0 (0,0) v1 (1,0) v2 (0,1) v3 (1,1) for the strip.
    GltfBuilder b;
    const int strip_pos = b.add_positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}});
    b.add_mesh(strip_pos, -1, kStrip);
    // Fan around v0 (0,0): v1 (1,0) v2 (1,1) v3 (0,1) v4 (-1,1).
    const int fan_pos = b.add_positions({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {-1, 1, 0}});
    b.add_mesh(fan_pos, -1, kFan);
    b.set_scene({b.add_node({{"mesh", 0}}), b.add_node({{"mesh", 1}})});
    auto r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    const Scene& s = r->scene;
    ASSERT_EQ(s.triangle_count(), 2u + 3u);  // strip: n - 2, fan: n - 2
    using Tri = std::array<uint32_t, 3>;
    // glTF 2.0 section 3.7.2.1: strip i odd -> (i, i+2, i+1); fan -> (i+1, i+2, 0).
    EXPECT_EQ(s.source_vertices[0], (Tri{0, 1, 2}));
    EXPECT_EQ(s.source_vertices[1], (Tri{1, 3, 2}));
    EXPECT_EQ(s.source_vertices[2], (Tri{1, 2, 0}));
    EXPECT_EQ(s.source_vertices[3], (Tri{2, 3, 0}));
    EXPECT_EQ(s.source_vertices[4], (Tri{3, 4, 0}));
    // Every triangle keeps the counter-clockwise front, so all normals are +Z.
    for (size_t t = 0; t < s.triangle_count(); ++t) expect_near(s.normal[t], {0, 0, 1}, 1e-6f);
    EXPECT_NEAR(s.area[0] + s.area[1], 1.0f, 1e-6f);
}

TEST(GltfImport, AllIndexTypesAndNonIndexed) {
    const std::vector<Vec3f> quad = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    for (int type : {testing::kGltfUnsignedByte, testing::kGltfUnsignedShort,
                     testing::kGltfUnsignedInt}) {
        GltfBuilder b;
        const int pos = b.add_positions(quad);
        b.add_mesh(pos, b.add_indices({0, 1, 2, 0, 2, 3}, type));
        b.set_scene({b.add_node({{"mesh", 0}})});
        auto r = import(b.glb());
        ASSERT_TRUE(r) << "component type " << type << ": " << r.status().to_string();
        ASSERT_EQ(r->scene.triangle_count(), 2u) << "component type " << type;
        EXPECT_EQ(r->scene.source_vertices[1], (std::array<uint32_t, 3>{0, 2, 3}));
        EXPECT_EQ(r->scene.p2[1], quad[3]);
    }
    GltfBuilder b;
    b.add_mesh(b.add_positions({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 0, 0}, {1, 1, 0}, {0, 1, 0}}));
    b.set_scene({b.add_node({{"mesh", 0}})});
    auto r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    ASSERT_EQ(r->scene.triangle_count(), 2u);
    EXPECT_EQ(r->scene.source_vertices[1], (std::array<uint32_t, 3>{3, 4, 5}));
}

// A tetrahedron wound counter-clockwise seen from outside.
GltfBuilder tetrahedron(const json& node) {
    GltfBuilder b;
    const int pos = b.add_positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}});
    b.add_mesh(pos, b.add_indices({0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3}));
    json n = node;
    n["mesh"] = 0;
    b.set_scene({b.add_node(n)});
    return b;
}

// Counts faces whose normal points away from the solid's centre.
int outward_faces(const Scene& s) {
    Vec3f centre{};
    for (size_t t = 0; t < s.triangle_count(); ++t) centre += s.p0[t] + s.p1[t] + s.p2[t];
    centre = centre / float(3 * s.triangle_count());
    int outward = 0;
    for (size_t t = 0; t < s.triangle_count(); ++t) {
        const Vec3f c = (s.p0[t] + s.p1[t] + s.p2[t]) / 3.0f;
        if (dot(s.normal[t], c - centre) > 0) ++outward;
    }
    return outward;
}

TEST(GltfImport, MirroredNodeKeepsNormalsOutward) {
    auto plain = import(tetrahedron({}).gltf_bytes());
    ASSERT_TRUE(plain) << plain.status().to_string();
    ASSERT_EQ(plain->scene.triangle_count(), 4u);
    EXPECT_EQ(outward_faces(plain->scene), 4);

    auto mirrored = import(tetrahedron({{"scale", {-1, 1, 1}}}).gltf_bytes());
    ASSERT_TRUE(mirrored) << mirrored.status().to_string();
    ASSERT_EQ(mirrored->scene.triangle_count(), 4u);
    EXPECT_EQ(outward_faces(mirrored->scene), 4);
    // The re-winding is recorded in source_vertices too (corners 1 and 2 swapped).
    EXPECT_EQ(mirrored->scene.source_vertices[0], (std::array<uint32_t, 3>{0, 1, 2}));
    EXPECT_EQ(mirrored->scene.p1[0], Vec3f(-1, 0, 0));
}

TEST(GltfImport, QuantizedPositions) {
    GltfBuilder b;
    // Normalized SHORT, stride 8 (6 bytes + padding): 32767 -> 1.0, -32767 -> -1.0.
    const int16_t shorts[] = {0, 0, 0, 0, 0, 32767, 0, 0, -32767, 0, 0, 0};
    std::vector<uint8_t> sbytes(sizeof(shorts));
    std::memcpy(sbytes.data(), shorts, sizeof(shorts));
    const int sview = b.add_view(sbytes, 8);
    const int spos = b.add_accessor(sview, testing::kGltfShort, 3, "VEC3", true);
    // Unnormalized UNSIGNED_BYTE, stride 4: raw values 0..255, scaled by the node.
    const std::vector<uint8_t> ubytes = {0, 0, 0, 0, 4, 0, 0, 0, 0, 4, 0, 0};
    const int uview = b.add_view(ubytes, 4);
    const int upos = b.add_accessor(uview, testing::kGltfUnsignedByte, 3, "VEC3");
    b.add_mesh(spos);
    b.add_mesh(upos);
    b.set_scene({b.add_node({{"mesh", 0}}), b.add_node({{"mesh", 1}})});
    b.doc["nodes"][1]["scale"] = {0.25, 0.25, 0.25};
    b.doc["extensionsUsed"] = {"KHR_mesh_quantization"};
    b.doc["extensionsRequired"] = {"KHR_mesh_quantization"};
    auto r = import(b.glb());
    ASSERT_TRUE(r) << r.status().to_string();
    const Scene& s = r->scene;
    ASSERT_EQ(s.triangle_count(), 2u);
    EXPECT_EQ(s.p1[0], Vec3f(0, 1, 0));
    EXPECT_EQ(s.p2[0], Vec3f(-1, 0, 0));
    EXPECT_EQ(s.p1[1], Vec3f(1, 0, 0));
    EXPECT_EQ(s.p2[1], Vec3f(0, 1, 0));
    EXPECT_TRUE(r->warnings.empty()) << r->warnings.front();
}

TEST(GltfImport, SparsePositions) {
    GltfBuilder b;
    const int pos = b.add_positions({{0, 0, 0}, {1, 0, 0}, {5, 5, 5}});
    const std::vector<uint8_t> index = {2, 0, 0, 0};  // u8 index 2 + padding
    const int iview = b.add_view(index);
    const float value[3] = {0, 1, 0};
    std::vector<uint8_t> vbytes(12);
    std::memcpy(vbytes.data(), value, 12);
    const int vview = b.add_view(vbytes);
    b.doc["accessors"][pos]["sparse"] = {
        {"count", 1},
        {"indices", {{"bufferView", iview}, {"componentType", testing::kGltfUnsignedByte}}},
        {"values", {{"bufferView", vview}}}};
    b.add_mesh(pos);
    b.set_scene({b.add_node({{"mesh", 0}})});
    auto r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    ASSERT_EQ(r->scene.triangle_count(), 1u);
    EXPECT_EQ(r->scene.p2[0], Vec3f(0, 1, 0));
}

float srgb_to_linear(float c) {
    return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

// A 2x2 texture with grey levels 0, 64, 128, 255: the linear mean (0.3168) differs clearly from
// the sRGB mean (0.4382), so decoding before averaging is checked.
std::vector<uint8_t> grey_png() {
    // Written out rather than built with insert(): GCC 12 at -O3 warns falsely on the latter.
    const std::vector<uint8_t> rgba = {0, 0, 0, 255, 64, 64, 64, 255,
                                       128, 128, 128, 255, 255, 255, 255, 255};
    return testing::encode_png_rgba8(2, 2, rgba);
}

const float kGreyMean = (srgb_to_linear(0.0f) + srgb_to_linear(64 / 255.0f) +
                         srgb_to_linear(128 / 255.0f) + srgb_to_linear(1.0f)) / 4;

GltfBuilder textured(const json& image, const json& material) {
    GltfBuilder b = triangle_mesh();
    b.doc["meshes"][0]["primitives"][0]["material"] = 0;
    b.doc["images"] = json::array({image});
    b.doc["textures"] = {{{"source", 0}}};
    b.doc["materials"] = json::array({material});
    b.set_scene({b.add_node({{"mesh", 0}})});
    return b;
}

TEST(GltfImport, BaseColorTextureMeanIsLinear) {
    const json material = {
        {"pbrMetallicRoughness",
         {{"baseColorFactor", {0.5, 1.0, 1.0, 1.0}}, {"baseColorTexture", {{"index", 0}}}}}};
    // As a data URI in .gltf text.
    GltfBuilder b = textured({{"uri", testing::png_data_uri(grey_png())}}, material);
    auto r = import(b.gltf_bytes(), {.untrusted = true});
    ASSERT_TRUE(r) << r.status().to_string();
    ASSERT_GE(r->scene.materials.size(), 1u);
    // Tolerance: the 8-bit lookup table is exact to float rounding; 1e-5 absolute.
    expect_near(r->scene.materials[0].reflectance, {0.5f * kGreyMean, kGreyMean, kGreyMean}, 1e-5f);
    EXPECT_GT(std::fabs(kGreyMean - 0.4382f), 0.1f);  // the test distinguishes sRGB from linear

    // As a bufferView image in a GLB.
    GltfBuilder g = triangle_mesh();
    const std::vector<uint8_t> png = grey_png();
    const int view = g.add_view(png);
    g.doc["meshes"][0]["primitives"][0]["material"] = 0;
    g.doc["images"] = {{{"bufferView", view}, {"mimeType", "image/png"}}};
    g.doc["textures"] = {{{"source", 0}}};
    g.doc["materials"] = json::array({material});
    g.set_scene({g.add_node({{"mesh", 0}})});
    r = import(g.glb(), {.untrusted = true});
    ASSERT_TRUE(r) << r.status().to_string();
    expect_near(r->scene.materials[0].reflectance, {0.5f * kGreyMean, kGreyMean, kGreyMean}, 1e-5f);
}

TEST(GltfImport, UndecodableTextureWarnsAndUsesTheFactor) {
    const json material = {
        {"pbrMetallicRoughness",
         {{"baseColorFactor", {0.25, 0.5, 0.75, 1.0}}, {"baseColorTexture", {{"index", 0}}}}}};
    std::vector<uint8_t> broken = grey_png();
    broken.resize(40);  // header intact, image data cut off
    GltfBuilder b = textured({{"uri", testing::png_data_uri(broken)}}, material);
    auto r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_EQ(r->scene.materials[0].reflectance, Vec3f(0.25f, 0.5f, 0.75f));
    EXPECT_TRUE(has_warning(*r, "materials[0].pbrMetallicRoughness.baseColorTexture: images[0]"));
}

TEST(GltfImport, EmissionAndDefaultMaterial) {
    GltfBuilder b = triangle_mesh();
    b.add_mesh(0, 1);  // the same triangle without a material
    b.doc["meshes"][0]["primitives"][0]["material"] = 0;
    b.doc["materials"] = {
        {{"name", "lamp"},
         {"doubleSided", true},
         {"emissiveFactor", {1.0, 0.5, 0.25}},
         {"pbrMetallicRoughness", {{"baseColorFactor", {1.5, 0.2, -0.1, 1.0}}}},
         {"extensions", {{"KHR_materials_emissive_strength", {{"emissiveStrength", 4.0}}}}}}};
    b.set_scene({b.add_node({{"mesh", 0}}), b.add_node({{"mesh", 1}}), b.add_node({{"mesh", 1}})});
    auto r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    const Scene& s = r->scene;
    ASSERT_EQ(s.materials.size(), 2u);  // the default is appended once for two primitives
    const Material& lamp = s.materials[0];
    EXPECT_EQ(lamp.name, "lamp");
    EXPECT_EQ(lamp.gltf_index, 0);
    EXPECT_TRUE(lamp.double_sided);
    EXPECT_EQ(lamp.emission, Vec3f(4.0f, 2.0f, 1.0f));
    EXPECT_EQ(lamp.reflectance, Vec3f(1.0f, 0.2f, 0.0f));  // clamped into [0,1]
    const Material& fallback = s.materials[1];
    EXPECT_EQ(fallback.gltf_index, -1);
    EXPECT_EQ(fallback.reflectance, Vec3f(1.0f));
    EXPECT_EQ(fallback.emission, Vec3f(0.0f));
    EXPECT_FALSE(fallback.double_sided);
    EXPECT_EQ(s.material[0], 0u);
    EXPECT_EQ(s.material[1], 1u);
    EXPECT_EQ(s.material[2], 1u);
    EXPECT_TRUE(s.has_emission());
}

TEST(GltfImport, LightsAndCamera) {
    GltfBuilder b = triangle_mesh();
    const float h = std::sqrt(0.5f);
    b.doc["extensionsUsed"] = {"KHR_lights_punctual"};
    b.doc["extensions"]["KHR_lights_punctual"]["lights"] = {
        {{"type", "spot"}, {"name", "spot"}, {"color", {1.0, 0.5, 0.25}}, {"intensity", 20.0},
         {"range", 7.0}, {"spot", {{"innerConeAngle", 0.1}, {"outerConeAngle", 0.5}}}},
        {{"type", "directional"}}};
    // Rotated 90 degrees about +X: the light's -Z turns into +Y.
    const int spot = b.add_node({{"translation", {1, 2, 3}}, {"rotation", {h, 0, 0, h}},
                                 {"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}}});
    const int sun = b.add_node({{"extensions", {{"KHR_lights_punctual", {{"light", 1}}}}}});
    b.doc["cameras"] = {{{"type", "perspective"},
                         {"perspective", {{"yfov", 0.6}, {"aspectRatio", 1.5}, {"znear", 0.1}}}}};
    const int cam = b.add_node({{"camera", 0}, {"translation", {0, 0, 5}}});
    b.set_scene({spot, sun, cam});
    auto r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    const Scene& s = r->scene;
    ASSERT_EQ(s.lights.size(), 2u);
    const PunctualLight& l = s.lights[0];
    EXPECT_EQ(l.type, LightType::kSpot);
    EXPECT_EQ(l.name, "spot");
    EXPECT_EQ(l.color, Vec3f(1.0f, 0.5f, 0.25f));
    EXPECT_EQ(l.intensity, 20.0f);
    EXPECT_EQ(l.range, 7.0f);
    EXPECT_EQ(l.node, spot);
    expect_near(l.position, {1, 2, 3}, 1e-6f);
    expect_near(l.direction, {0, 1, 0}, 1e-6f);
    EXPECT_FLOAT_EQ(l.inner_cone_angle, 0.1f);
    EXPECT_FLOAT_EQ(l.outer_cone_angle, 0.5f);
    EXPECT_EQ(s.lights[1].type, LightType::kDirectional);
    expect_near(s.lights[1].direction, {0, 0, -1}, 1e-6f);
    ASSERT_TRUE(s.camera.has_value());
    expect_near(s.camera->eye, {0, 0, 5}, 1e-6f);
    expect_near(s.camera->forward, {0, 0, -1}, 1e-6f);
    expect_near(s.camera->up, {0, 1, 0}, 1e-6f);
    EXPECT_FLOAT_EQ(s.camera->yfov, 0.6f);
    EXPECT_FLOAT_EQ(s.camera->aspect, 1.5f);
    EXPECT_EQ(s.camera->node, cam);
}

TEST(GltfImport, ValidationErrorsAreLocated) {
    GltfBuilder b;
    const int pos = b.add_positions(kTriangle);
    b.add_mesh(pos, b.add_indices({0, 1, 3}));
    b.set_scene({b.add_node({{"mesh", 0}})});
    auto r = import(b.glb(), {.untrusted = true});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
    EXPECT_EQ(r.status().message(), "meshes[0].primitives[0].indices: index 3 >= vertex count 3");

    // A cycle hanging off the scene root must be reported, not followed forever.
    GltfBuilder c = triangle_mesh();
    c.add_node({{"mesh", 0}, {"children", {1}}});
    c.add_node({{"children", {0}}});
    c.set_scene({0});
    r = import(c.gltf_bytes());
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(r.status().message().find("cycle"), std::string::npos) << r.status().message();
}

TEST(GltfImport, DegenerateTrianglesAreDroppedAndCounted) {
    GltfBuilder b;
    const int pos = b.add_positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {2, 0, 0}});
    // A good one, a collinear one, one with a repeated corner.
    b.add_mesh(pos, b.add_indices({0, 1, 2, 0, 1, 3, 2, 2, 1}));
    b.set_scene({b.add_node({{"mesh", 0}})});
    auto r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_EQ(r->scene.triangle_count(), 1u);
    EXPECT_EQ(r->dropped_triangles, 2u);
    int summaries = 0;
    for (const std::string& w : r->warnings) summaries += w.find("dropped 2 of 3") != std::string::npos;
    EXPECT_EQ(summaries, 1);
    ASSERT_EQ(r->scene.objects.size(), 1u);
    EXPECT_EQ(r->scene.objects[0].triangle_count, 1u);
}

TEST(GltfImport, PointsAndLinesAreSkippedWithAWarning) {
    GltfBuilder b = triangle_mesh();
    b.doc["meshes"][0]["primitives"].push_back(
        json{{"attributes", {{"POSITION", 0}}}, {"mode", kLines}});
    b.set_scene({b.add_node({{"mesh", 0}})});
    auto r = import(b.gltf_bytes());
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_EQ(r->scene.triangle_count(), 1u);
    EXPECT_EQ(r->scene.objects.size(), 1u);
    EXPECT_TRUE(has_warning(*r, "meshes[0].primitives[1]: mode LINES skipped"));
}

// ---- untrusted mode and caps -----------------------------------------------------------------

// A fresh directory holding "tri.bin" with the one-triangle buffer and "tri.gltf" using it.
struct ExternalFiles {
    std::filesystem::path dir;
    std::string gltf_path;
    std::vector<uint8_t> gltf;

    ExternalFiles() {
        dir = std::filesystem::temp_directory_path() /
              ("clusterbake_gltf_test_" + std::to_string(::getpid()));
        std::filesystem::create_directories(dir);
        GltfBuilder b = triangle_mesh();
        b.set_scene({b.add_node({{"mesh", 0}})});
        b.doc["buffers"] = {{{"uri", "tri.bin"}, {"byteLength", b.bin.size()}}};
        std::ofstream(dir / "tri.bin", std::ios::binary)
            .write(reinterpret_cast<const char*>(b.bin.data()), std::streamsize(b.bin.size()));
        const std::string text = b.gltf_text();
        gltf.assign(text.begin(), text.end());
        gltf_path = (dir / "tri.gltf").string();
        std::ofstream(gltf_path, std::ios::binary) << text;
    }
    ~ExternalFiles() {
        std::error_code ec;
        std::filesystem::remove_all(dir, ec);
    }
};

TEST(GltfImport, TrustedModeReadsFilesBesideTheGltf) {
    ExternalFiles files;
    auto r = import_gltf_file(files.gltf_path);
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_EQ(r->scene.triangle_count(), 1u);
    r = import_gltf_memory(files.gltf, {}, files.dir.string());
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_EQ(r->scene.triangle_count(), 1u);
}

TEST(GltfImport, UntrustedModeRefusesExternalFiles) {
    ExternalFiles files;
    const ImportOptions untrusted{.untrusted = true};
    auto r = import_gltf_file(files.gltf_path, untrusted);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(r.status().message().find("\"tri.bin\" refused"), std::string::npos)
        << r.status().message();
    // Even with a base directory and an absolute path to a file that exists.
    r = import_gltf_memory(files.gltf, untrusted, files.dir.string());
    ASSERT_FALSE(r);
    const std::string absolute = (files.dir / "tri.bin").string();
    GltfBuilder b = triangle_mesh();
    b.set_scene({b.add_node({{"mesh", 0}})});
    b.doc["buffers"] = {{{"uri", absolute}, {"byteLength", b.bin.size()}}};
    r = import(b.gltf_bytes(), untrusted);
    ASSERT_FALSE(r);
    EXPECT_NE(r.status().message().find(absolute), std::string::npos) << r.status().message();
    // Trusted, an absolute path is refused too, as absolute (a relative URI is what glTF means).
    r = import(b.gltf_bytes());
    ASSERT_FALSE(r);
    EXPECT_NE(r.status().message().find("absolute URI"), std::string::npos) << r.status().message();

    // An external image is refused too (tinygltf alone would only warn).
    GltfBuilder t = textured({{"uri", absolute}},
                             {{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}});
    r = import(t.gltf_bytes(), untrusted);
    ASSERT_FALSE(r);
    EXPECT_NE(r.status().message().find(absolute), std::string::npos) << r.status().message();
}

// tinygltf looks for a file in base_dir and then in "." (the process's directory); only the
// scene's folder counts. Files held in memory (sidecar_files.h) show where it looks.
TEST(GltfImport, FilesAreNotTakenFromTheCurrentDirectory) {
    GltfBuilder b = triangle_mesh();
    b.set_scene({b.add_node({{"mesh", 0}})});
    b.doc["buffers"] = {{{"uri", "tri.bin"}, {"byteLength", b.bin.size()}}};
    SidecarFiles files;
    files["./tri.bin"] = b.bin;
    ImportOptions options;
    options.sidecar_files = &files;
    auto r = import_gltf_memory(b.gltf_bytes(), options, "scene-folder");
    ASSERT_FALSE(r);
    EXPECT_NE(r.status().message().find("tri.bin"), std::string::npos) << r.status().message();
    files["scene-folder/tri.bin"] = b.bin;
    r = import_gltf_memory(b.gltf_bytes(), options, "scene-folder");
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_EQ(r->scene.triangle_count(), 1u);
}

// Every file a scene references is read at import: a missing image fails it, located, before any
// work (the export would embed it; without this a bake solved, then failed in the export).
TEST(GltfImport, AMissingImageFileFailsTheImport) {
    ExternalFiles files;
    GltfBuilder t = textured({{"uri", "no such texture.png"}},
                             {{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}});
    auto r = import_gltf_memory(t.gltf_bytes(), ImportOptions{}, files.dir.string());
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(r.status().message().find("images[0].uri"), std::string::npos)
        << r.status().message();
    EXPECT_NE(r.status().message().find("no such texture.png"), std::string::npos)
        << r.status().message();
}

TEST(GltfImport, CapsGiveTooLarge) {
    GltfBuilder b = triangle_mesh();
    b.add_mesh(0, 1);
    b.set_scene({b.add_node({{"mesh", 0}}), b.add_node({{"mesh", 1}})});
    const std::vector<uint8_t> bytes = b.glb();

    ImportOptions small{.untrusted = true, .max_bytes = bytes.size() - 1};
    auto r = import(bytes, small);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kTooLarge);

    ImportOptions few{.untrusted = true, .max_triangles = 1};
    r = import(bytes, few);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kTooLarge);
    EXPECT_EQ(r.status().message(), "the scene draws 2 triangles, over the cap of 1");

    few.max_triangles = 2;
    EXPECT_TRUE(import(bytes, few));
}

TEST(GltfImport, RequiredDdsExtensionOnlyWarns) {
    GltfBuilder b = triangle_mesh();
    b.set_scene({b.add_node({{"mesh", 0}})});
    b.doc["extensionsRequired"] = {"MSFT_texture_dds"};
    auto r = import(b.gltf_bytes(), {.untrusted = true});
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_TRUE(has_warning(*r, "MSFT_texture_dds"));
}

TEST(GltfImport, RequiredGeometryExtensionIsUnsupported) {
    for (const char* name : {"KHR_draco_mesh_compression", "EXT_meshopt_compression",
                             "EXT_mesh_gpu_instancing"}) {
        GltfBuilder b = triangle_mesh();
        b.set_scene({b.add_node({{"mesh", 0}})});
        b.doc["extensionsUsed"] = {name};
        b.doc["extensionsRequired"] = {name};
        auto r = import(b.glb(), {.untrusted = true});
        ASSERT_FALSE(r) << name;
        EXPECT_EQ(r.status().code(), StatusCode::kUnsupported) << name;
        EXPECT_NE(r.status().message().find(name), std::string::npos) << r.status().message();
    }
}

// ---- hostile input ---------------------------------------------------------------------------

TEST(GltfImport, NotGltfAtAll) {
    for (const std::string& text : {std::string(""), std::string("hello"),
                                    std::string("\x89PNG\r\n\x1a\n", 8), std::string("[1, 2]")}) {
        auto r = import(std::vector<uint8_t>(text.begin(), text.end()));
        ASSERT_FALSE(r);
        EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
        EXPECT_EQ(r.status().message().rfind("not a glTF file", 0), 0u) << r.status().message();
    }
    const std::string broken = "{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [";
    auto r = import(std::vector<uint8_t>(broken.begin(), broken.end()));
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().message().rfind("glTF parse error: ", 0), 0u) << r.status().message();
}

TEST(GltfImport, DeepJsonNestingIsRefused) {
    std::string text = "{\"asset\": {\"version\": \"2.0\"}, \"extras\": ";
    text += std::string(100000, '[') + std::string(100000, ']') + "}";
    auto r = import(std::vector<uint8_t>(text.begin(), text.end()));
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(r.status().message().find("nests deeper"), std::string::npos);
}

TEST(GltfImport, GlbWhoseBinChunkOverrunsIsRefused) {
    GltfBuilder b = triangle_mesh();
    b.set_scene({b.add_node({{"mesh", 0}})});
    std::vector<uint8_t> glb = b.glb();
    // Claim 8 more BIN bytes than the container holds (tinygltf 2.7.0 alone would read them).
    const size_t json_length = size_t(glb[12]) | size_t(glb[13]) << 8;
    const size_t bin_header = 20 + json_length;
    glb[bin_header] = uint8_t(glb[bin_header] + 8);
    auto r = import(glb);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
    EXPECT_EQ(r.status().message().rfind("GLB: BIN chunk", 0), 0u) << r.status().message();
}

TEST(GltfImport, EveryPrefixOfAGlbFailsCleanly) {
    GltfBuilder b = tetrahedron({{"scale", {-1, 1, 1}}});
    const std::vector<uint8_t> glb = b.glb();
    ASSERT_TRUE(import(glb));
    for (size_t n = 0; n < glb.size(); ++n) {
        const std::vector<uint8_t> prefix(glb.begin(), glb.begin() + ptrdiff_t(n));
        auto r = import(prefix, {.untrusted = true});
        EXPECT_FALSE(r) << "prefix of " << n << " bytes imported";
    }
}

// ---- the real scenes -------------------------------------------------------------------------

struct RealScene {
    const char* path;    // under CLUSTERBAKE_SHARED_SCENES
    size_t drawn;        // README.md "drawn" triangle count
};

TEST(GltfImport, LoadsEverySharedScene) {
    const std::filesystem::path root = CLUSTERBAKE_SHARED_SCENES;
    if (!std::filesystem::is_directory(root))
        GTEST_SKIP() << "shared scenes folder missing: " << root;
    const RealScene scenes[] = {
        {"cornell_box_mcguire/CornellBox-Original.gltf", 32},
        {"gas_station/GasStation.gltf", 99002},
        {"tea_set_polyhaven/tea_set_01_1k.gltf", 40296},
        {"vulkan_samples_subpass_scene/subpass_scene_opaque.gltf", 23388},
        {"vulkan_samples_subpass_scene/subpass_scene_transparent.gltf", 208},
        {"vulkan_samples_primitives_zfight/primitives.gltf", 3636},
    };
    for (const RealScene& scene : scenes) {
        const std::string path = (root / scene.path).string();
        const auto start = std::chrono::steady_clock::now();
        auto r = import_gltf_file(path);
        const double ms = std::chrono::duration<double, std::milli>(
                              std::chrono::steady_clock::now() - start).count();
        ASSERT_TRUE(r) << path << ": " << r.status().to_string();
        const Scene& s = r->scene;
        // Every drawn triangle is either in the scene or counted as dropped.
        EXPECT_EQ(s.triangle_count() + r->dropped_triangles, scene.drawn) << path;
        EXPECT_GT(s.triangle_count(), 0u) << path;
        size_t covered = 0;
        for (const SceneObject& o : s.objects) {
            EXPECT_EQ(o.first_triangle, covered) << path;  // contiguous, in order
            covered += o.triangle_count;
        }
        EXPECT_EQ(covered, s.triangle_count()) << path;
        for (size_t t = 0; t < s.triangle_count(); ++t) {
            ASSERT_TRUE(is_finite(s.p0[t]) && is_finite(s.p1[t]) && is_finite(s.p2[t])) << path;
            ASSERT_TRUE(is_finite(s.normal[t]) && std::isfinite(s.area[t]) && s.area[t] > 0)
                << path << " triangle " << t;
            ASSERT_LT(s.material[t], s.materials.size()) << path;
        }
        for (const Material& m : s.materials) {
            ASSERT_TRUE(is_finite(m.reflectance) && is_finite(m.emission)) << path;
            EXPECT_LE(max_component(m.reflectance), 1.0f) << path;
        }
        // Timing is informational only (DESIGN.md section 8: no timed unit tests).
        std::printf("  %-58s %6zu triangles, %5zu dropped, %zu warnings, %.1f ms\n", scene.path,
                    s.triangle_count(), r->dropped_triangles, r->warnings.size(), ms);
    }
}

TEST(GltfImport, SharedSceneQuirks) {
    const std::filesystem::path root = CLUSTERBAKE_SHARED_SCENES;
    if (!std::filesystem::is_directory(root))
        GTEST_SKIP() << "shared scenes folder missing: " << root;
    // The gas station requires MSFT_texture_dds: a warning, not a failure.
    auto gas = import_gltf_file((root / "gas_station/GasStation.gltf").string());
    ASSERT_TRUE(gas) << gas.status().to_string();
    EXPECT_TRUE(has_warning(*gas, "MSFT_texture_dds"));
    EXPECT_EQ(gas->scene.materials.size(), 95u);
    // The Cornell box's light is its only emitter, with emissiveFactor (1,1,1).
    auto box = import_gltf_file((root / "cornell_box_mcguire/CornellBox-Original.gltf").string());
    ASSERT_TRUE(box) << box.status().to_string();
    int emitters = 0;
    for (const Material& m : box->scene.materials)
        if (max_component(m.emission) > 0) {
            ++emitters;
            EXPECT_EQ(m.emission, Vec3f(1.0f)) << m.name;
        }
    EXPECT_EQ(emitters, 1);
    // The tea set's base colour texture is decoded (a JPEG beside the file): not the factor.
    auto tea = import_gltf_file((root / "tea_set_polyhaven/tea_set_01_1k.gltf").string());
    ASSERT_TRUE(tea) << tea.status().to_string();
    ASSERT_EQ(tea->scene.materials.size(), 1u);
    const Vec3f rho = tea->scene.materials[0].reflectance;
    EXPECT_LT(max_component(rho), 0.99f) << rho;
    EXPECT_GT(max_component(rho), 0.0f) << rho;
}

}  // namespace
}  // namespace clusterbake
