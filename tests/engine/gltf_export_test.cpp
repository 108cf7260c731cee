#include "clusterbake/gltf_export.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "clusterbake/gltf_import.h"
#include "clusterbake/sidecar_files.h"
#include "clusterbake/vertex_fit.h"
#include "gltf_test_files.h"
#include "parse_glb.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

using nlohmann::json;
using testing::GltfBuilder;

constexpr int kLines = 1;

// ---- the test file ---------------------------------------------------------------------------

int add_floats(GltfBuilder& b, const std::vector<float>& v, const std::string& type,
               size_t components) {
    std::vector<uint8_t> bytes(v.size() * 4);
    std::memcpy(bytes.data(), v.data(), bytes.size());
    return b.add_accessor(b.add_view(bytes), testing::kGltfFloat, v.size() / components, type);
}

std::vector<uint8_t> checker_png() {
    return testing::encode_png_rgba8(2, 2, {255, 0, 0, 255, 0, 255, 0, 255,  //
                                            0, 0, 255, 255, 255, 255, 255, 255});
}

struct FileOptions {
    bool image_in_buffer = true;  // GLB style; else a data: URI
    bool hidden_instance = true;  // a third node drawing mesh 0, outside the default scene
};

// A file exercising what the exporter must carry over:
//   mesh 0 "quad": 5 vertices (the last unused), NORMAL, TEXCOORD_0, u16 indices, the textured
//          material 0 (extras, a vendor extension); drawn by node 0 "left" and node 1 "right"
//          (x + 3), and by node 6 outside the scene when hidden_instance;
//   mesh 1: a triangle at z = 1 with an existing COLOR_0 (VEC4 float), material 1;
//   mesh 2: LINES with material 1 (an unbaked user of a baked material);
//   mesh 3: a triangle without material at z = -2;
//   node 2: camera 0 (with extras), animated; node 7: a KHR_lights_punctual light.
GltfBuilder make_file(const FileOptions& f = {}) {
    GltfBuilder b;
    const int pos = b.add_positions({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {5, 5, 0}});
    const int nrm = add_floats(b, {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1}, "VEC3", 3);
    const int uv = add_floats(b, {0, 0, 1, 0, 1, 1, 0, 1, 0, 0}, "VEC2", 2);
    const int idx = b.add_indices({0, 1, 2, 0, 2, 3});
    b.add_mesh(pos, idx, 4, 0);
    b.doc["meshes"][0]["name"] = "quad";
    b.doc["meshes"][0]["extras"] = {{"mesh_tag", 7}};
    b.doc["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = nrm;
    b.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = uv;

    const int tri = b.add_positions({{0, 0, 1}, {1, 0, 1}, {0, 1, 1}});
    const int old_color = add_floats(b, {1, 0, 0, 1, 0, 1, 0, 1, 0, 0, 1, 1}, "VEC4", 4);
    b.add_mesh(tri, -1, 4, 1);
    b.doc["meshes"][1]["primitives"][0]["attributes"]["COLOR_0"] = old_color;
    b.add_mesh(b.add_positions({{0, 0, 3}, {1, 0, 3}}), -1, kLines, 1);
    b.add_mesh(b.add_positions({{0, 0, 0}, {2, 0, 0}, {0, 2, 0}}));

    b.doc["materials"] = json::array(
        {{{"name", "textured"},
          {"pbrMetallicRoughness",
           {{"baseColorFactor", {0.9, 0.8, 0.7, 1.0}}, {"baseColorTexture", {{"index", 0}}}}},
          {"extras", {{"keep", {1, 2, 3}}}},
          {"extensions", {{"EXT_example_vendor", {{"answer", 42}}}}}},
         {{"name", "shared"}, {"pbrMetallicRoughness", {{"baseColorFactor", {0.5, 0.5, 0.5, 1}}}}}});
    b.doc["samplers"] = json::array({{{"magFilter", 9729}, {"wrapS", 33648}}});
    b.doc["textures"] = json::array({{{"sampler", 0}, {"source", 0}}});
    const std::vector<uint8_t> png = checker_png();
    if (f.image_in_buffer)
        b.doc["images"] = json::array(
            {{{"name", "checker"}, {"bufferView", b.add_view(png)}, {"mimeType", "image/png"}}});
    else
        b.doc["images"] = json::array({{{"name", "checker"}, {"uri", testing::png_data_uri(png)}}});
    b.doc["cameras"] = json::array({{{"type", "perspective"},
                                     {"perspective", {{"yfov", 0.7}, {"znear", 0.1}}},
                                     {"extras", {{"lens", "50mm"}}}}});
    b.doc["extensions"]["KHR_lights_punctual"]["lights"] =
        json::array({{{"type", "point"}, {"intensity", 10.0}, {"name", "bulb"}}});
    b.doc["extensionsUsed"] = {"EXT_example_vendor", "KHR_lights_punctual"};
    b.doc["extras"] = {{"project", "clusterbake"}};

    const int times = add_floats(b, {0, 1}, "SCALAR", 1);
    b.doc["accessors"][times]["min"] = {0.0};
    b.doc["accessors"][times]["max"] = {1.0};
    const int moves = add_floats(b, {0, 0, 5, 0, 1, 5}, "VEC3", 3);
    b.doc["animations"] = json::array(
        {{{"name", "dolly"},
          {"samplers", {{{"input", times}, {"output", moves}, {"interpolation", "LINEAR"}}}},
          {"channels", {{{"sampler", 0}, {"target", {{"node", 2}, {"path", "translation"}}}}}}}});

    b.add_node({{"name", "left"}, {"mesh", 0}, {"extras", {{"tag", "L"}}}});    // 0
    b.add_node({{"name", "right"}, {"mesh", 0}, {"translation", {3, 0, 0}}});   // 1
    b.add_node({{"name", "cam"}, {"camera", 0}, {"translation", {0, 0, 5}}});   // 2
    b.add_node({{"mesh", 1}});                                                  // 3
    b.add_node({{"mesh", 2}});                                                  // 4
    b.add_node({{"mesh", 3}, {"translation", {0, 0, -2}}});                     // 5
    b.add_node(f.hidden_instance ? json{{"name", "hidden"}, {"mesh", 0}}
                                 : json{{"name", "hidden"}});                 // 6
    b.add_node({{"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}},
                {"translation", {0, 3, 0}}});                                   // 7
    b.set_scene({0, 1, 2, 3, 4, 5, 7});
    return b;
}

ImportResult import_ok(const std::vector<uint8_t>& bytes) {
    Expected<ImportResult> r = import_gltf_memory(bytes);
    EXPECT_TRUE(r) << r.status().to_string();
    return r ? std::move(*r) : ImportResult{};
}

// The synthetic "solution": a function of world position, with a channel below zero (y < 0.5),
// one unclamped and one over pi (so COLOR_0 clamps at exposure 1).
Vec3f irradiance_at(Vec3f p) { return {0.2f + 0.3f * p.x, p.y - 0.5f, 5.0f + p.z}; }
Vec3f radiosity_at(Vec3f p) { return {1.0f + p.x, 2.0f, 0.5f * p.y}; }
const Vec3f kUnused(7, 8, 9);  // value of vertices no triangle uses

// Per object, per vertex: the world position (vertices no triangle uses stay NaN).
std::vector<std::vector<Vec3f>> vertex_positions(const Scene& s,
                                                 const std::vector<size_t>& counts) {
    std::vector<std::vector<Vec3f>> out(s.objects.size());
    for (size_t o = 0; o < s.objects.size(); ++o) {
        out[o].assign(counts[o], Vec3f(NAN));
        const SceneObject& obj = s.objects[o];
        for (uint32_t t = obj.first_triangle; t < obj.first_triangle + obj.triangle_count; ++t) {
            const Vec3f corners[3] = {s.p0[t], s.p1[t], s.p2[t]};
            for (int k = 0; k < 3; ++k) out[o][s.source_vertices[t][size_t(k)]] = corners[k];
        }
    }
    return out;
}

BakedVertexValues make_values(const Scene& s, const std::vector<uint8_t>& file,
                              bool with_radiosity = true) {
    Expected<std::vector<size_t>> counts = primitive_vertex_counts(file, s);
    EXPECT_TRUE(counts) << counts.status().to_string();
    const auto positions = vertex_positions(s, *counts);
    BakedVertexValues v;
    v.objects.resize(s.objects.size());
    for (size_t o = 0; o < s.objects.size(); ++o)
        for (const Vec3f& p : positions[o]) {
            const bool used = is_finite(p);
            v.objects[o].irradiance.push_back(used ? irradiance_at(p) : kUnused);
            if (with_radiosity) v.objects[o].radiosity.push_back(used ? radiosity_at(p) : kUnused);
        }
    return v;
}

// The scene object drawn by `node` (each test node draws one primitive).
size_t object_of_node(const Scene& s, int node) {
    for (size_t o = 0; o < s.objects.size(); ++o)
        if (s.objects[o].node == node) return o;
    ADD_FAILURE() << "node " << node << " draws no object";
    return 0;
}

// ---- reading the output ----------------------------------------------------------------------

json output_json(const std::vector<uint8_t>& glb) {
    uint32_t length = 0;
    std::memcpy(&length, glb.data() + 12, 4);
    return json::parse(glb.begin() + 20, glb.begin() + 20 + length);
}

std::span<const uint8_t> view_bytes(const tinygltf::Model& m, int view) {
    const tinygltf::BufferView& v = m.bufferViews[size_t(view)];
    return {m.buffers[size_t(v.buffer)].data.data() + v.byteOffset, v.byteLength};
}

// A VEC3 accessor as floats: FLOAT, or normalized UNSIGNED_SHORT (with its raw values).
std::vector<Vec3f> read_vec3(const tinygltf::Model& m, int index,
                             std::vector<std::array<uint16_t, 3>>* raw = nullptr) {
    const tinygltf::Accessor& a = m.accessors[size_t(index)];
    EXPECT_EQ(a.type, TINYGLTF_TYPE_VEC3);
    const tinygltf::BufferView& v = m.bufferViews[size_t(a.bufferView)];
    const size_t element = a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT ? 12 : 6;
    const size_t stride = v.byteStride ? v.byteStride : element;
    EXPECT_LE(a.byteOffset + stride * (a.count - 1) + element, v.byteLength);
    const uint8_t* base =
        m.buffers[size_t(v.buffer)].data.data() + v.byteOffset + a.byteOffset;
    std::vector<Vec3f> out(a.count);
    for (size_t i = 0; i < a.count; ++i) {
        const uint8_t* p = base + i * stride;
        if (a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT) {
            std::memcpy(&out[i], p, 12);
        } else {
            EXPECT_EQ(a.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
            EXPECT_TRUE(a.normalized);
            std::array<uint16_t, 3> c;
            std::memcpy(c.data(), p, 6);
            if (raw) raw->push_back(c);
            out[i] = Vec3f(float(c[0] / 65535.0), float(c[1] / 65535.0), float(c[2] / 65535.0));
        }
    }
    return out;
}

int attribute(const tinygltf::Primitive& p, const std::string& name) {
    const auto it = p.attributes.find(name);
    return it == p.attributes.end() ? -1 : it->second;
}

Vec3f expected_color(Vec3f q, float exposure) {
    Vec3f c;
    for (int k = 0; k < 3; ++k)
        c[k] = float(std::clamp(double(exposure) * double(q[k]) / std::numbers::pi, 0.0, 1.0));
    return c;
}

using testing::sorted_triangle_corners;

struct Exported {
    std::vector<uint8_t> input;
    ImportResult imported;
    BakedVertexValues values;
    ExportResult result;
    tinygltf::Model model;
};

Exported bake(const GltfBuilder& b, const ExportOptions& options = {}, bool glb = true) {
    Exported e;
    e.input = glb ? b.glb() : b.gltf_bytes();
    e.imported = import_ok(e.input);
    e.values = make_values(e.imported.scene, e.input);
    Expected<ExportResult> r = export_baked_glb(e.input, e.imported.scene, e.values, options);
    EXPECT_TRUE(r) << r.status().to_string();
    if (!r) return e;
    e.result = std::move(*r);
    e.model = testing::parse_glb(e.result.glb);
    return e;
}

// Checks COLOR_0 / _IRRADIANCE of the primitive `node` draws in the output against the values.
void expect_baked(const Exported& e, int node, const ExportOptions& options) {
    SCOPED_TRACE("node " + std::to_string(node));
    const size_t o = object_of_node(e.imported.scene, node);
    const tinygltf::Mesh& mesh = e.model.meshes[size_t(e.model.nodes[size_t(node)].mesh)];
    const tinygltf::Primitive& prim = mesh.primitives[0];
    ASSERT_GE(attribute(prim, "COLOR_0"), 0);
    ASSERT_GE(attribute(prim, "_IRRADIANCE"), 0);
    std::vector<std::array<uint16_t, 3>> raw;
    const std::vector<Vec3f> color = read_vec3(e.model, attribute(prim, "COLOR_0"), &raw);
    const std::vector<Vec3f> irradiance = read_vec3(e.model, attribute(prim, "_IRRADIANCE"));
    const BakedVertexValues::Object& v = e.values.objects[o];
    ASSERT_EQ(color.size(), v.irradiance.size());
    ASSERT_EQ(irradiance.size(), v.irradiance.size());
    const bool radiance = options.output == ExportOptions::Output::kRadiance;
    for (size_t i = 0; i < color.size(); ++i) {
        // The raw values, bit for bit: no exposure, no clamp, no 1/pi.
        EXPECT_EQ(irradiance[i], v.irradiance[i]) << "vertex " << i;
        const Vec3f want = expected_color(radiance ? v.radiosity[i] : v.irradiance[i],
                                          options.exposure);
        for (int c = 0; c < 3; ++c) {
            EXPECT_GE(color[i][c], 0.0f);
            EXPECT_LE(color[i][c], 1.0f);
            if (options.color_format == ExportOptions::ColorFormat::kFloat) {
                EXPECT_EQ(color[i][c], want[c]) << "vertex " << i << " channel " << c;
            } else {
                // unorm16: c = round(v * 65535), i.e. within half a step.
                EXPECT_LE(std::fabs(double(raw[i][size_t(c)]) - double(want[c]) * 65535.0), 0.5)
                    << "vertex " << i << " channel " << c;
            }
        }
    }
    if (!v.radiosity.empty()) {
        ASSERT_GE(attribute(prim, "_RADIOSITY"), 0);
        const std::vector<Vec3f> b = read_vec3(e.model, attribute(prim, "_RADIOSITY"));
        ASSERT_EQ(b.size(), v.radiosity.size());
        for (size_t i = 0; i < b.size(); ++i) EXPECT_EQ(b[i], v.radiosity[i]);
    }
}

// ---- export tests ----------------------------------------------------------------------------

TEST(GltfExport, AddsColorAndIrradianceToEveryBakedPrimitive) {
    const ExportOptions options;
    const Exported e = bake(make_file(), options);
    ASSERT_FALSE(e.result.glb.empty());
    // left, right, the coloured triangle and the plain triangle; not the lines.
    EXPECT_EQ(e.imported.scene.objects.size(), 4u);
    EXPECT_EQ(e.result.baked_primitives, 4u);
    for (int node : {0, 1, 3, 5}) expect_baked(e, node, options);

    // The values really are those of the synthetic field: some clamped to 1, some to 0, some
    // in between (so the test sees clamping and the unclamped attribute both).
    const size_t left = object_of_node(e.imported.scene, 0);
    const auto& prim = e.model.meshes[size_t(e.model.nodes[0].mesh)].primitives[0];
    const std::vector<Vec3f> color = read_vec3(e.model, attribute(prim, "COLOR_0"));
    const std::vector<Vec3f> irr = read_vec3(e.model, attribute(prim, "_IRRADIANCE"));
    ASSERT_EQ(color.size(), 5u);  // the POSITION count, unused vertex included
    EXPECT_EQ(color[0].z, 1.0f);  // 5 / pi > 1
    EXPECT_EQ(irr[0].z, 5.0f);
    EXPECT_EQ(color[0].y, 0.0f);  // -0.5 clamps to 0 ...
    EXPECT_EQ(irr[0].y, -0.5f);   // ... and is kept in _IRRADIANCE
    EXPECT_NEAR(color[2].x, 0.5 / std::numbers::pi, 1e-7);  // vertex (1, 1, 0)
    EXPECT_EQ(irr[4], kUnused);
    EXPECT_EQ(e.values.objects[left].irradiance[4], kUnused);
}

TEST(GltfExport, InstancedMeshIsDuplicatedPerNode) {
    {
        // Mesh 0 drawn by left, right, and the hidden node outside the scene: both baked nodes
        // get copies, the hidden one keeps the untouched original.
        const Exported e = bake(make_file({.hidden_instance = true}));
        const int left = e.model.nodes[0].mesh, right = e.model.nodes[1].mesh;
        EXPECT_NE(left, right);
        EXPECT_NE(left, 0);
        EXPECT_NE(right, 0);
        EXPECT_EQ(e.model.nodes[6].mesh, 0);
        EXPECT_EQ(attribute(e.model.meshes[0].primitives[0], "COLOR_0"), -1);
        EXPECT_EQ(e.result.mesh_copies, 2u);
        // The copies share every untouched accessor and differ in their own COLOR_0.
        const auto& pl = e.model.meshes[size_t(left)].primitives[0];
        const auto& pr = e.model.meshes[size_t(right)].primitives[0];
        const auto& po = e.model.meshes[0].primitives[0];
        for (const char* name : {"POSITION", "NORMAL", "TEXCOORD_0"}) {
            EXPECT_EQ(attribute(pl, name), attribute(po, name)) << name;
            EXPECT_EQ(attribute(pr, name), attribute(po, name)) << name;
        }
        EXPECT_EQ(pl.indices, po.indices);
        EXPECT_EQ(pr.indices, po.indices);
        EXPECT_NE(attribute(pl, "COLOR_0"), attribute(pr, "COLOR_0"));
        EXPECT_EQ(e.model.meshes[size_t(left)].name, "quad");
        EXPECT_TRUE(e.model.meshes[size_t(right)].extras.Has("mesh_tag"));
        const std::vector<Vec3f> cl = read_vec3(e.model, attribute(pl, "COLOR_0"));
        const std::vector<Vec3f> cr = read_vec3(e.model, attribute(pr, "COLOR_0"));
        // x channel: 0.2 + 0.3 x with x in [0, 1] (left) or [3, 4] (right).
        for (size_t i = 0; i < 4; ++i) EXPECT_GT(cr[i].x, cl[i].x + 0.2f) << "vertex " << i;
    }
    {
        // Without the hidden node every user of mesh 0 is baked: left keeps the entry itself.
        const Exported e = bake(make_file({.hidden_instance = false}));
        EXPECT_EQ(e.model.nodes[0].mesh, 0);
        EXPECT_EQ(e.model.nodes[1].mesh, int(e.model.meshes.size()) - 1);
        EXPECT_EQ(e.result.mesh_copies, 1u);
        EXPECT_GE(attribute(e.model.meshes[0].primitives[0], "COLOR_0"), 0);
    }
}

TEST(GltfExport, Unorm16ColorIsExactAndAligned) {
    ExportOptions options;
    options.color_format = ExportOptions::ColorFormat::kUnorm16;
    const Exported e = bake(make_file(), options);
    for (int node : {0, 1, 3, 5}) expect_baked(e, node, options);
    const auto& prim = e.model.meshes[size_t(e.model.nodes[0].mesh)].primitives[0];
    const tinygltf::Accessor& a = e.model.accessors[size_t(attribute(prim, "COLOR_0"))];
    EXPECT_EQ(a.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
    EXPECT_TRUE(a.normalized);
    const tinygltf::BufferView& v = e.model.bufferViews[size_t(a.bufferView)];
    EXPECT_EQ(v.byteStride, 8u);  // vertex attribute elements start 4-byte aligned
    EXPECT_EQ(v.byteOffset % 4, 0u);
    std::vector<std::array<uint16_t, 3>> raw;
    read_vec3(e.model, attribute(prim, "COLOR_0"), &raw);
    EXPECT_EQ(raw[0][2], 65535);  // clamped at 1
    EXPECT_EQ(raw[0][1], 0);      // clamped at 0
    // The unclamped attribute stays float whatever the colour format.
    EXPECT_EQ(e.model.accessors[size_t(attribute(prim, "_IRRADIANCE"))].componentType,
              TINYGLTF_COMPONENT_TYPE_FLOAT);
    // 8 bytes a vertex instead of float's 12.
    EXPECT_EQ(v.byteLength, 8 * a.count);
    const Exported f = bake(make_file());
    const auto& fprim = f.model.meshes[size_t(f.model.nodes[0].mesh)].primitives[0];
    const tinygltf::Accessor& fa = f.model.accessors[size_t(attribute(fprim, "COLOR_0"))];
    EXPECT_EQ(fa.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
    EXPECT_EQ(f.model.bufferViews[size_t(fa.bufferView)].byteLength, 12 * fa.count);
}

TEST(GltfExport, ExposureAndOutputOnlyChangeColor) {
    for (const auto output : {ExportOptions::Output::kLighting, ExportOptions::Output::kRadiance})
        for (float exposure : {0.25f, 1.0f, 3.0f}) {
            SCOPED_TRACE("exposure " + std::to_string(exposure) + " output " +
                         std::to_string(int(output)));
            ExportOptions options;
            options.exposure = exposure;
            options.output = output;
            const Exported e = bake(make_file(), options);
            for (int node : {0, 1, 3, 5}) expect_baked(e, node, options);
        }
    // Radiance shows B: the left quad's vertex 0 at (0, 0, 0) has B = (1, 2, 0).
    ExportOptions options;
    options.output = ExportOptions::Output::kRadiance;
    const Exported e = bake(make_file(), options);
    const auto& prim = e.model.meshes[size_t(e.model.nodes[0].mesh)].primitives[0];
    const std::vector<Vec3f> c = read_vec3(e.model, attribute(prim, "COLOR_0"));
    EXPECT_NEAR(c[0].x, 1.0 / std::numbers::pi, 1e-7);
    EXPECT_NEAR(c[0].y, 2.0 / std::numbers::pi, 1e-7);
    EXPECT_EQ(c[0].z, 0.0f);
}

TEST(GltfExport, ReplacesAnExistingColorWithoutTouchingItsAccessor) {
    const GltfBuilder b = make_file();
    const Exported e = bake(b);
    const int old_color = b.doc["meshes"][1]["primitives"][0]["attributes"]["COLOR_0"];
    const auto& prim = e.model.meshes[size_t(e.model.nodes[3].mesh)].primitives[0];
    EXPECT_NE(attribute(prim, "COLOR_0"), old_color);
    // The old accessor is still there, unchanged (VEC4, 3 elements), for any other user.
    const tinygltf::Accessor& a = e.model.accessors[size_t(old_color)];
    EXPECT_EQ(a.type, TINYGLTF_TYPE_VEC4);
    EXPECT_EQ(a.count, 3u);
    float first[4];
    std::memcpy(first, view_bytes(e.model, a.bufferView).data() + a.byteOffset, 16);
    EXPECT_EQ(first[0], 1.0f);
    EXPECT_EQ(first[3], 1.0f);
}

TEST(GltfExport, CarriesOverEverythingElse) {
    for (bool image_in_buffer : {true, false}) {
        SCOPED_TRACE(image_in_buffer ? "image in a bufferView" : "image as a data URI");
        const GltfBuilder b = make_file({.image_in_buffer = image_in_buffer});
        const Exported e = bake(b, {}, /*glb=*/image_in_buffer);
        const json in = b.doc;
        const json out = output_json(e.result.glb);
        // Untouched arrays are identical as JSON.
        for (const char* key : {"samplers", "textures", "cameras", "scenes", "scene", "extras",
                                "animations", "asset"})
            EXPECT_EQ(out[key], in[key]) << key;
        EXPECT_EQ(out["extensions"], in["extensions"]);  // KHR_lights_punctual
        for (const char* used : {"EXT_example_vendor", "KHR_lights_punctual"})
            EXPECT_NE(std::find(out["extensionsUsed"].begin(), out["extensionsUsed"].end(), used),
                      out["extensionsUsed"].end())
                << used;
        // Nodes: the same but for the mesh index of baked instances.
        ASSERT_EQ(out["nodes"].size(), in["nodes"].size());
        for (size_t n = 0; n < in["nodes"].size(); ++n) {
            json a = in["nodes"][n], c = out["nodes"][n];
            a.erase("mesh");
            c.erase("mesh");
            EXPECT_EQ(c, a) << "node " << n;
        }
        // Materials keep name, factors, texture, extras and extension (plus the unlit one).
        json m0 = out["materials"][0];
        ASSERT_TRUE(m0.contains("extensions"));
        m0["extensions"].erase("KHR_materials_unlit");
        EXPECT_EQ(m0, in["materials"][0]);
        // The image: the same PNG bytes, in a bufferView or as the same data URI.
        ASSERT_EQ(e.model.images.size(), 1u);
        EXPECT_EQ(e.model.images[0].name, "checker");
        if (image_in_buffer) {
            ASSERT_GE(e.model.images[0].bufferView, 0);
            EXPECT_EQ(e.model.images[0].mimeType, "image/png");
            const auto bytes = view_bytes(e.model, e.model.images[0].bufferView);
            const std::vector<uint8_t> png = checker_png();
            EXPECT_TRUE(std::equal(bytes.begin(), bytes.end(), png.begin(), png.end()));
        } else {
            EXPECT_EQ(out["images"], in["images"]);
        }
        EXPECT_EQ(e.model.images[0].width, 2);  // tinygltf decodes it
        // One GLB buffer, no URI, every original accessor's bytes unchanged.
        ASSERT_EQ(e.model.buffers.size(), 1u);
        EXPECT_TRUE(e.model.buffers[0].uri.empty());
        tinygltf::Model original;
        {
            tinygltf::TinyGLTF loader;
            std::string err, warn;
            const std::string text = b.gltf_text();
            ASSERT_TRUE(loader.LoadASCIIFromString(&original, &err, &warn, text.data(),
                                                   unsigned(text.size()), ""))
                << err;
        }
        for (size_t a = 0; a < original.accessors.size(); ++a) {
            const auto x = view_bytes(original, original.accessors[a].bufferView);
            const auto y = view_bytes(e.model, e.model.accessors[a].bufferView);
            EXPECT_TRUE(std::equal(x.begin(), x.end(), y.begin(), y.end())) << "accessor " << a;
        }
    }
}

TEST(GltfExport, BakedMaterialsBecomeUnlit) {
    const GltfBuilder b = make_file({.hidden_instance = false});
    const Exported e = bake(b);
    const json out = output_json(e.result.glb);
    auto unlit = [&](int material) {
        const json& m = out["materials"][size_t(material)];
        return m.contains("extensions") && m["extensions"].contains("KHR_materials_unlit");
    };
    auto material_of_node = [&](int node) {
        return e.model.meshes[size_t(e.model.nodes[size_t(node)].mesh)].primitives[0].material;
    };
    // Material 0: every user baked -> changed in place.
    EXPECT_EQ(material_of_node(0), 0);
    EXPECT_EQ(material_of_node(1), 0);
    EXPECT_TRUE(unlit(0));
    // Material 1: also used by the lines -> the lines keep it, the triangle gets an unlit copy.
    EXPECT_EQ(material_of_node(4), 1);
    EXPECT_FALSE(unlit(1));
    const int copy = material_of_node(3);
    EXPECT_GE(copy, 2);
    EXPECT_TRUE(unlit(copy));
    json c = out["materials"][size_t(copy)];
    c["extensions"].erase("KHR_materials_unlit");
    c.erase("extensions");
    EXPECT_EQ(c, b.doc["materials"][1]);
    // No material -> the glTF default plus unlit.
    const int def = material_of_node(5);
    ASSERT_GE(def, 2);
    EXPECT_NE(def, copy);
    EXPECT_TRUE(unlit(def));
    EXPECT_FALSE(out["materials"][size_t(def)].contains("pbrMetallicRoughness"));
    EXPECT_EQ(e.result.material_copies, 2u);
    EXPECT_NE(std::find(out["extensionsUsed"].begin(), out["extensionsUsed"].end(),
                        "KHR_materials_unlit"),
              out["extensionsUsed"].end());
    EXPECT_FALSE(out.contains("extensionsRequired"));  // viewers without it fall back to PBR

    // Option off: materials exactly as they were, no extension named.
    ExportOptions keep;
    keep.unlit = false;
    const Exported k = bake(b, keep);
    const json kout = output_json(k.result.glb);
    EXPECT_EQ(kout["materials"], b.doc["materials"]);
    EXPECT_EQ(kout["extensionsUsed"], b.doc["extensionsUsed"]);
    EXPECT_EQ(k.model.meshes[size_t(k.model.nodes[5].mesh)].primitives[0].material, -1);
}

TEST(GltfExport, OutputReimportsToTheSameTriangles) {
    for (bool hidden : {true, false}) {
        const Exported e = bake(make_file({.hidden_instance = hidden}));
        const ImportResult again = import_ok(e.result.glb);
        const Scene& a = e.imported.scene;
        const Scene& b = again.scene;
        EXPECT_EQ(sorted_triangle_corners(b), sorted_triangle_corners(a));
        ASSERT_EQ(b.objects.size(), a.objects.size());
        for (size_t o = 0; o < a.objects.size(); ++o) {
            EXPECT_EQ(b.objects[o].node, a.objects[o].node);
            EXPECT_EQ(b.objects[o].primitive, a.objects[o].primitive);
            EXPECT_EQ(b.objects[o].triangle_count, a.objects[o].triangle_count);
        }
        for (size_t t = 0; t < a.triangle_count(); ++t) {
            EXPECT_EQ(b.source_vertices[t], a.source_vertices[t]);
            EXPECT_EQ(b.materials[b.material[t]].reflectance,
                      a.materials[a.material[t]].reflectance);
        }
        EXPECT_EQ(b.lights.size(), 1u);
        EXPECT_TRUE(b.camera.has_value());
        // Baking the output again works (the new attributes replace the old ones).
        const BakedVertexValues v = make_values(b, e.result.glb);
        Expected<ExportResult> twice = export_baked_glb(e.result.glb, b, v);
        EXPECT_TRUE(twice) << twice.status().to_string();
    }
}

TEST(GltfExport, UnbakedObjectsAndPrimitivesStayUntouched) {
    const GltfBuilder b = make_file({.hidden_instance = false});
    const std::vector<uint8_t> input = b.glb();
    const ImportResult imported = import_ok(input);
    BakedVertexValues values = make_values(imported.scene, input);
    values.objects[object_of_node(imported.scene, 5)] = {};  // the plain triangle: not baked
    Expected<ExportResult> r = export_baked_glb(input, imported.scene, values);
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_EQ(r->baked_primitives, 3u);
    const json out = output_json(r->glb);
    EXPECT_EQ(out["meshes"][3], b.doc["meshes"][3]);
    EXPECT_EQ(out["meshes"][2], b.doc["meshes"][2]);  // the lines
    EXPECT_EQ(out["nodes"][5], b.doc["nodes"][5]);

    // Nothing baked at all: the file comes back as an equivalent GLB.
    BakedVertexValues none;
    none.objects.resize(imported.scene.objects.size());
    r = export_baked_glb(input, imported.scene, none);
    ASSERT_TRUE(r) << r.status().to_string();
    json o = output_json(r->glb), in = b.doc;
    o.erase("buffers");
    EXPECT_EQ(o, in);
}

TEST(GltfExport, GltfTextWithDataUriBufferBecomesOneGlbBuffer) {
    GltfBuilder b = make_file({.image_in_buffer = false});
    // Split the geometry over two data: URI buffers to see the merge rebase bufferViews.
    const Exported one = bake(b, {}, /*glb=*/false);
    ASSERT_EQ(one.model.buffers.size(), 1u);
    EXPECT_TRUE(one.model.buffers[0].uri.empty());
    for (int node : {0, 1, 3, 5}) expect_baked(one, node, {});

    GltfBuilder two = make_file({.image_in_buffer = false});
    const std::vector<uint8_t> extra = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
    json doc = two.doc;
    doc["buffers"] = json::array(
        {{{"byteLength", extra.size()},
          {"uri", "data:application/octet-stream;base64," + testing::base64_encode(extra)}},
         {{"byteLength", two.bin.size()},
          {"uri", "data:application/octet-stream;base64," + testing::base64_encode(two.bin)}}});
    for (json& v : doc["bufferViews"]) v["buffer"] = 1;
    doc["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 2}, {"byteLength", 5}});
    const std::string text = doc.dump();
    const std::vector<uint8_t> input(text.begin(), text.end());
    const ImportResult imported = import_ok(input);
    const BakedVertexValues values = make_values(imported.scene, input);
    Expected<ExportResult> r = export_baked_glb(input, imported.scene, values);
    ASSERT_TRUE(r) << r.status().to_string();
    const tinygltf::Model m = testing::parse_glb(r->glb);
    ASSERT_EQ(m.buffers.size(), 1u);
    const auto small = view_bytes(m, int(doc["bufferViews"].size()) - 1);
    EXPECT_EQ(std::vector<uint8_t>(small.begin(), small.end()),
              (std::vector<uint8_t>{3, 4, 5, 6, 7}));
    EXPECT_EQ(sorted_triangle_corners(import_ok(r->glb).scene),
              sorted_triangle_corners(imported.scene));
}

class TempDir {
public:
    TempDir() {
        static int counter = 0;
        path_ = std::filesystem::temp_directory_path() /
                ("clusterbake_export_" + std::to_string(::getpid()) + "_" +
                 std::to_string(counter++));
        std::filesystem::create_directories(path_);
    }
    ~TempDir() { std::filesystem::remove_all(path_); }
    std::string file(const std::string& name) const { return (path_ / name).string(); }

private:
    std::filesystem::path path_;
};

void write_file(const std::string& path, std::span<const uint8_t> bytes) {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
}

TEST(GltfExport, ExternalFilesAreEmbeddedInTrustedModeOnly) {
    TempDir dir;
    GltfBuilder b = make_file({.image_in_buffer = false});
    json doc = b.doc;
    doc["buffers"] = json::array({{{"byteLength", b.bin.size()}, {"uri", "scene.bin"}}});
    doc["images"][0] = {{"name", "checker"}, {"uri", "checker.png"}};
    write_file(dir.file("scene.bin"), b.bin);
    write_file(dir.file("checker.png"), checker_png());
    const std::string text = doc.dump();
    write_file(dir.file("scene.gltf"),
               std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()));

    Expected<ImportResult> imported = import_gltf_file(dir.file("scene.gltf"));
    ASSERT_TRUE(imported) << imported.status().to_string();
    const std::vector<uint8_t> input(text.begin(), text.end());
    const BakedVertexValues values = make_values(imported->scene, input);
    const std::string out_path = dir.file("baked.glb");
    ASSERT_TRUE(write_baked_glb(dir.file("scene.gltf"), out_path, imported->scene, values));

    std::ifstream in(out_path, std::ios::binary);
    const std::vector<uint8_t> glb((std::istreambuf_iterator<char>(in)),
                                   std::istreambuf_iterator<char>());
    const tinygltf::Model m = testing::parse_glb(glb);
    ASSERT_EQ(m.buffers.size(), 1u);
    EXPECT_TRUE(m.buffers[0].uri.empty());
    ASSERT_EQ(m.images.size(), 1u);
    EXPECT_TRUE(m.images[0].uri.empty());
    EXPECT_EQ(m.images[0].mimeType, "image/png");
    const auto png = view_bytes(m, m.images[0].bufferView);
    const std::vector<uint8_t> want = checker_png();
    EXPECT_TRUE(std::equal(png.begin(), png.end(), want.begin(), want.end()));
    // The GLB stands alone: it imports from memory in untrusted mode.
    ImportOptions untrusted;
    untrusted.untrusted = true;
    Expected<ImportResult> again = import_gltf_memory(glb, untrusted);
    ASSERT_TRUE(again) << again.status().to_string();
    EXPECT_EQ(sorted_triangle_corners(again->scene), sorted_triangle_corners(imported->scene));

    // Untrusted mode never opens a file.
    ExportOptions options;
    options.untrusted = true;
    Expected<ExportResult> refused =
        export_baked_glb(input, imported->scene, values, options, dir.file(""));
    EXPECT_FALSE(refused);
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(refused.status().message().find("scene.bin"), std::string::npos)
        << refused.status().message();
    // A missing file is an I/O error naming it.
    std::filesystem::remove(dir.file("checker.png"));
    Status missing = write_baked_glb(dir.file("scene.gltf"), out_path, imported->scene, values);
    EXPECT_EQ(missing.code(), StatusCode::kIoError);
    EXPECT_NE(missing.message().find("checker.png"), std::string::npos) << missing.message();
}

// tinygltf percent-decodes a URI before it opens the file; the export must open the same file,
// or a bake of a scene with "my%20scene.bin" solved, then failed in the export.
TEST(GltfExport, PercentEscapedUrisReadTheFilesTheImportRead) {
    TempDir dir;
    GltfBuilder b = make_file({.image_in_buffer = false});
    json doc = b.doc;
    doc["buffers"] = json::array({{{"byteLength", b.bin.size()}, {"uri", "my%20scene.bin"}}});
    doc["images"][0] = {{"uri", "checker%2Dpattern.png"}};
    write_file(dir.file("my scene.bin"), b.bin);
    write_file(dir.file("checker-pattern.png"), checker_png());
    const std::string text = doc.dump();
    write_file(dir.file("scene.gltf"),
               std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()));

    Expected<ImportResult> imported = import_gltf_file(dir.file("scene.gltf"));
    ASSERT_TRUE(imported) << imported.status().to_string();
    const std::vector<uint8_t> input(text.begin(), text.end());
    const BakedVertexValues values = make_values(imported->scene, input);
    const Status written =
        write_baked_glb(dir.file("scene.gltf"), dir.file("baked.glb"), imported->scene, values);
    EXPECT_TRUE(written) << written.to_string();
}

// Files held in memory (sidecar_files.h) stand in for the scene's folder: import and export read
// them and never the disk, and the URI rules of a trusted import still apply.
TEST(GltfExport, SidecarFilesStandInForTheScenesFolder) {
    GltfBuilder b = make_file({.image_in_buffer = false});
    json doc = b.doc;
    doc["buffers"] = json::array({{{"byteLength", b.bin.size()}, {"uri", "scene.bin"}}});
    doc["images"][0] = {{"uri", "textures/checker.png"}};
    std::string text = doc.dump();
    std::vector<uint8_t> input(text.begin(), text.end());
    SidecarFiles files;
    files["in-memory/scene.bin"] = b.bin;
    files["in-memory/textures/checker.png"] = checker_png();
    ImportOptions import_options;
    import_options.sidecar_files = &files;
    Expected<ImportResult> imported = import_gltf_memory(input, import_options, "in-memory");
    ASSERT_TRUE(imported) << imported.status().to_string();
    ExportOptions options;
    options.sidecar_files = &files;
    Expected<ExportResult> baked = export_baked_glb(
        input, imported->scene, make_values(imported->scene, input), options, "in-memory");
    ASSERT_TRUE(baked) << baked.status().to_string();
    const tinygltf::Model m = testing::parse_glb(baked->glb);
    ASSERT_EQ(m.images.size(), 1u);
    EXPECT_TRUE(m.images[0].uri.empty());
    const auto png = view_bytes(m, m.images[0].bufferView);
    const std::vector<uint8_t> want = checker_png();
    EXPECT_TRUE(std::equal(png.begin(), png.end(), want.begin(), want.end()));

    // A file the map lacks is missing.
    files.erase("in-memory/textures/checker.png");
    Expected<ImportResult> missing = import_gltf_memory(input, import_options, "in-memory");
    ASSERT_FALSE(missing);
    EXPECT_NE(missing.status().message().find("images[0].uri"), std::string::npos)
        << missing.status().message();
    // A URI out of the folder is refused before any lookup, though the map holds the file.
    doc["images"][0] = {{"uri", "../checker.png"}};
    text = doc.dump();
    input.assign(text.begin(), text.end());
    files["in-memory/../checker.png"] = checker_png();
    Expected<ImportResult> outside = import_gltf_memory(input, import_options, "in-memory");
    ASSERT_FALSE(outside);
    EXPECT_NE(outside.status().message().find("resolves outside the scene's folder"),
              std::string::npos)
        << outside.status().message();
}

TEST(GltfExport, BadInputsAreLocatedErrors) {
    const GltfBuilder b = make_file();
    const std::vector<uint8_t> input = b.glb();
    const ImportResult imported = import_ok(input);
    const Scene& scene = imported.scene;
    const BakedVertexValues good = make_values(scene, input);
    auto expect_invalid = [&](const BakedVertexValues& v, const ExportOptions& o,
                              const std::string& needle, const Scene* s = nullptr,
                              const std::vector<uint8_t>* bytes = nullptr) {
        Expected<ExportResult> r = export_baked_glb(bytes ? *bytes : input, s ? *s : scene, v, o);
        ASSERT_FALSE(r) << needle;
        EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput) << r.status().to_string();
        EXPECT_NE(r.status().message().find(needle), std::string::npos)
            << r.status().message();
    };
    ASSERT_TRUE(export_baked_glb(input, scene, good));

    BakedVertexValues v = good;
    v.objects[1].irradiance.pop_back();
    expect_invalid(v, {}, "values.objects[1].irradiance: 4 values for a primitive of 5");
    v = good;
    v.objects[0].irradiance.push_back({});
    expect_invalid(v, {}, "values.objects[0].irradiance");
    v = good;
    v.objects.pop_back();
    expect_invalid(v, {}, "values.objects: 3 entries for a scene of 4 objects");
    v = good;
    v.objects[2].irradiance[1].y = NAN;
    expect_invalid(v, {}, "values.objects[2].irradiance[1]: not finite");
    v = good;
    v.objects[2].radiosity.resize(1);
    expect_invalid(v, {}, "values.objects[2].radiosity: 1 values");
    v = good;
    for (auto& o : v.objects) o.radiosity.clear();
    ExportOptions radiance;
    radiance.output = ExportOptions::Output::kRadiance;
    expect_invalid(v, radiance, "radiosity: 0 values");
    EXPECT_TRUE(export_baked_glb(input, scene, v));  // lighting needs no radiosity

    for (float exposure : {0.0f, -1.0f, float(NAN), float(INFINITY)}) {
        ExportOptions o;
        o.exposure = exposure;
        expect_invalid(good, o, "exposure");
        EXPECT_FALSE(validate(o));
    }
    EXPECT_TRUE(validate(ExportOptions{}));

    // A scene that is not from this file.
    Scene other = scene;
    other.objects[0].mesh = 3;
    expect_invalid(good, {}, "does not draw that mesh", &other);
    other = scene;
    other.objects[1].node = 99;
    expect_invalid(good, {}, "the file has 8 nodes", &other);
    other = scene;
    other.source_vertices[other.objects[3].first_triangle][0] = 40;
    expect_invalid(good, {}, "uses vertex 40", &other);

    // Not a glTF, truncated GLB, deep JSON.
    const std::vector<uint8_t> garbage = {'n', 'o', 'p', 'e'};
    expect_invalid(good, {}, "glTF JSON", nullptr, &garbage);
    std::vector<uint8_t> truncated(input.begin(), input.begin() + ptrdiff_t(input.size() / 2));
    expect_invalid(good, {}, "GLB", nullptr, &truncated);
    std::string deep(10000, '[');
    const std::vector<uint8_t> deep_bytes(deep.begin(), deep.end());
    expect_invalid(good, {}, "nests deeper", nullptr, &deep_bytes);

    ExportOptions capped;
    capped.max_bytes = 100;
    Expected<ExportResult> big = export_baked_glb(input, scene, good, capped);
    EXPECT_EQ(big.status().code(), StatusCode::kTooLarge);
}

TEST(GltfExport, WriteBakedGlbIsAtomicAndReportsPaths) {
    TempDir dir;
    const GltfBuilder b = make_file();
    const std::vector<uint8_t> input = b.glb();
    write_file(dir.file("in.glb"), input);
    const ImportResult imported = import_ok(input);
    const BakedVertexValues values = make_values(imported.scene, input);
    ASSERT_TRUE(write_baked_glb(dir.file("in.glb"), dir.file("out.glb"), imported.scene, values));
    Expected<ExportResult> direct = export_baked_glb(input, imported.scene, values);
    ASSERT_TRUE(direct);
    std::ifstream in(dir.file("out.glb"), std::ios::binary);
    const std::vector<uint8_t> written((std::istreambuf_iterator<char>(in)),
                                       std::istreambuf_iterator<char>());
    EXPECT_EQ(written, direct->glb);  // deterministic, byte for byte
    int leftovers = 0;
    for (const auto& entry : std::filesystem::directory_iterator(dir.file("")))
        leftovers += entry.path().filename().string().find(".tmp") != std::string::npos;
    EXPECT_EQ(leftovers, 0);

    Status s = write_baked_glb(dir.file("missing.glb"), dir.file("x.glb"), imported.scene, values);
    EXPECT_EQ(s.code(), StatusCode::kIoError);
    EXPECT_NE(s.message().find("missing.glb"), std::string::npos);
    s = write_baked_glb(dir.file("in.glb"), dir.file("no/such/dir/x.glb"), imported.scene, values);
    EXPECT_EQ(s.code(), StatusCode::kIoError);
}

// Every shared scene (external .bin files, JPEG textures beside the file, thousands of nodes,
// instancing, zero-area triangles): fit a linear field through fit_object_vertex_values, write
// the GLB, and check that it stands alone and re-imports to the same triangles.
TEST(GltfExport, EverySharedSceneRoundTrips) {
    const std::filesystem::path root = CLUSTERBAKE_SHARED_SCENES;
    if (!std::filesystem::is_directory(root))
        GTEST_SKIP() << "shared scenes folder missing: " << root;
    TempDir dir;
    for (const char* name : {"cornell_box_mcguire/CornellBox-Original.gltf",
                             "gas_station/GasStation.gltf", "tea_set_polyhaven/tea_set_01_1k.gltf",
                             "vulkan_samples_subpass_scene/subpass_scene_opaque.gltf",
                             "vulkan_samples_primitives_zfight/primitives.gltf"}) {
        SCOPED_TRACE(name);
        const std::string path = (root / name).string();
        Expected<ImportResult> imported = import_gltf_file(path);
        ASSERT_TRUE(imported) << imported.status().to_string();
        const Scene& s = imported->scene;
        std::ifstream in(path, std::ios::binary);
        const std::vector<uint8_t> file((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
        Expected<std::vector<size_t>> counts = primitive_vertex_counts(file, s);
        ASSERT_TRUE(counts) << counts.status().to_string();
        BakedVertexValues values;
        values.objects.resize(s.objects.size());
        const Bounds3f box = s.bounds();
        const Vec3f extent = box.upper - box.lower;
        auto field = [&](Vec3f p) {  // linear, in [0, 10] over the scene
            const Vec3f u = (p - box.lower) / std::max(max_component(extent), 1e-6f);
            return Vec3f(10 * u.x, 5 + 5 * u.y - 2 * u.z, 1);
        };
        int worst_iterations = 0;
        for (size_t o = 0; o < s.objects.size(); ++o) {
            const SceneObject& obj = s.objects[o];
            std::vector<std::array<Vec3f, 3>> corners;
            for (uint32_t t = obj.first_triangle; t < obj.first_triangle + obj.triangle_count;
                 ++t)
                corners.push_back({field(s.p0[t]), field(s.p1[t]), field(s.p2[t])});
            FitStats stats;
            values.objects[o].irradiance =
                fit_object_vertex_values(s, o, (*counts)[o], corners, &stats);
            worst_iterations = std::max(worst_iterations, stats.iterations);
        }
        const std::string out = dir.file("baked.glb");
        ASSERT_TRUE(write_baked_glb(path, out, s, values));
        std::ifstream baked_in(out, std::ios::binary);
        const std::vector<uint8_t> glb((std::istreambuf_iterator<char>(baked_in)),
                                       std::istreambuf_iterator<char>());
        ImportOptions untrusted;
        untrusted.untrusted = true;  // no file beside it is needed any more
        Expected<ImportResult> again = import_gltf_memory(glb, untrusted);
        ASSERT_TRUE(again) << again.status().to_string();
        EXPECT_EQ(sorted_triangle_corners(again->scene), sorted_triangle_corners(s));
        EXPECT_EQ(again->dropped_triangles, imported->dropped_triangles);
        // The fitted linear field comes back at the vertices the triangles use.
        const tinygltf::Model m = testing::parse_glb(glb);
        size_t checked = 0;
        for (size_t o = 0; o < s.objects.size(); ++o) {
            const SceneObject& obj = s.objects[o];
            const int mesh = m.nodes[size_t(obj.node)].mesh;
            const auto& prim = m.meshes[size_t(mesh)].primitives[size_t(obj.primitive)];
            ASSERT_GE(attribute(prim, "_IRRADIANCE"), 0);
            const std::vector<Vec3f> h = read_vec3(m, attribute(prim, "_IRRADIANCE"));
            const uint32_t t = obj.first_triangle;
            // The field is linear, so the fit is exact at every used vertex (1e-3 of 10).
            EXPECT_NEAR(h[s.source_vertices[t][0]].x, field(s.p0[t]).x, 1e-3f)
                << "object " << o;
            ++checked;
        }
        EXPECT_EQ(checked, s.objects.size());
        std::printf("  %-58s %5zu objects, %7zu bytes out, CG <= %d iterations\n", name,
                    s.objects.size(), glb.size(), worst_iterations);
    }
}

// ---- the L2 fit ------------------------------------------------------------------------------

struct Mesh2d {
    std::vector<Vec3f> vertices;
    std::vector<std::array<uint32_t, 3>> triangles;
    std::vector<float> areas;
};

float area_of(const Mesh2d& m, const std::array<uint32_t, 3>& t) {
    return 0.5f * length(cross(m.vertices[t[1]] - m.vertices[t[0]],
                               m.vertices[t[2]] - m.vertices[t[0]]));
}

// An n x n grid of quads over [0, 1]^2 with jittered interior vertices, two triangles a quad.
Mesh2d jittered_grid(int n, uint32_t seed) {
    Mesh2d m;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> jitter(-0.3f, 0.3f);
    const float h = 1.0f / float(n);
    for (int y = 0; y <= n; ++y)
        for (int x = 0; x <= n; ++x) {
            const bool inner = x > 0 && y > 0 && x < n && y < n;
            m.vertices.push_back({(float(x) + (inner ? jitter(rng) : 0)) * h,
                                  (float(y) + (inner ? jitter(rng) : 0)) * h, 0});
        }
    auto v = [&](int x, int y) { return uint32_t(y * (n + 1) + x); };
    for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
            m.triangles.push_back({v(x, y), v(x + 1, y), v(x + 1, y + 1)});
            m.triangles.push_back({v(x, y), v(x + 1, y + 1), v(x, y + 1)});
        }
    for (const auto& t : m.triangles) m.areas.push_back(area_of(m, t));
    return m;
}

// Dense reference: assemble M and b and solve by Gaussian elimination with partial pivoting.
std::vector<double> dense_projection(const Mesh2d& m, const std::vector<double>& per_triangle) {
    const size_t n = m.vertices.size();
    std::vector<std::vector<double>> a(n, std::vector<double>(n + 1, 0.0));
    for (size_t t = 0; t < m.triangles.size(); ++t)
        for (int i = 0; i < 3; ++i) {
            const uint32_t vi = m.triangles[t][size_t(i)];
            a[vi][n] += double(m.areas[t]) / 3.0 * per_triangle[t];  // integral phi_i * const
            for (int j = 0; j < 3; ++j)
                a[vi][m.triangles[t][size_t(j)]] += double(m.areas[t]) / 12.0 * (i == j ? 2 : 1);
        }
    for (size_t c = 0; c < n; ++c) {
        size_t pivot = c;
        for (size_t r = c + 1; r < n; ++r)
            if (std::fabs(a[r][c]) > std::fabs(a[pivot][c])) pivot = r;
        std::swap(a[c], a[pivot]);
        for (size_t r = 0; r < n; ++r)
            if (r != c) {
                const double f = a[r][c] / a[c][c];
                for (size_t k = c; k <= n; ++k) a[r][k] -= f * a[c][k];
            }
    }
    std::vector<double> x(n);
    for (size_t i = 0; i < n; ++i) x[i] = a[i][n] / a[i][i];
    return x;
}

std::vector<std::array<Vec3f, 3>> constant_corners(const std::vector<double>& per_triangle) {
    std::vector<std::array<Vec3f, 3>> out;
    for (double v : per_triangle) out.push_back({Vec3f(float(v)), Vec3f(float(v)), Vec3f(float(v))});
    return out;
}

TEST(GltfExportFit, LinearFieldIsReproducedExactly) {
    const Mesh2d m = jittered_grid(12, 7);
    auto f = [](Vec3f p) { return Vec3f(1 + 2 * p.x - p.y, 0.5f + 3 * p.y, 10 - 4 * p.x + p.y); };
    std::vector<std::array<Vec3f, 3>> corners;
    for (const auto& t : m.triangles)
        corners.push_back({f(m.vertices[t[0]]), f(m.vertices[t[1]]), f(m.vertices[t[2]])});
    FitStats stats;
    const std::vector<Vec3f> g =
        fit_vertex_values(m.vertices.size(), m.triangles, m.areas, corners, &stats);
    ASSERT_EQ(g.size(), m.vertices.size());
    for (size_t i = 0; i < g.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            const float want = f(m.vertices[i])[c];
            // 1e-5 relative, floor 1e-6 near zero: CG stops at a 1e-7 relative residual.
            EXPECT_NEAR(g[i][c], want, std::max(1e-5f * std::fabs(want), 1e-6f))
                << "vertex " << i << " channel " << c;
        }
    EXPECT_LT(stats.relative_residual, 1e-7);
}

TEST(GltfExportFit, StepOnASquareHasTheClosedFormProjection) {
    // Unit square v0 (0,0) v1 (1,0) v2 (1,1) v3 (0,1); f = 1 on (v0, v1, v2), 0 on (v0, v2, v3).
    // M x = b by hand (w = area/12 = 1/24): rows v1: 2a + 2s = 4, v3: 2c + 2s = 0,
    // v0 = v2 = s: 6s + a + c = 4, so s = 1/2, a = 3/2, c = -1/2. The naive average of the
    // adjacent elements would be (1/2, 1, 1/2, 0).
    Mesh2d m;
    m.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    m.triangles = {{0, 1, 2}, {0, 2, 3}};
    m.areas = {0.5f, 0.5f};
    const std::vector<Vec3f> g =
        fit_vertex_values(4, m.triangles, m.areas, constant_corners({1.0, 0.0}));
    const float want[4] = {0.5f, 1.5f, 0.5f, -0.5f};
    for (size_t i = 0; i < 4; ++i)
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(g[i][c], want[i], 1e-6f) << "vertex " << i;
}

TEST(GltfExportFit, PiecewiseConstantStripMatchesTheDenseProjection) {
    // A strip of quads of alternating widths 1 and 0.2, lit (1) on the left half, dark (0) on
    // the right: a step across unequal areas, where averaging goes wrong.
    Mesh2d m;
    const int quads = 10;
    float x = 0;
    for (int q = 0; q <= quads; ++q) {
        m.vertices.push_back({x, 0, 0});
        m.vertices.push_back({x, 1, 0});
        x += q % 2 == 0 ? 1.0f : 0.2f;
    }
    std::vector<double> f;
    for (int q = 0; q < quads; ++q) {
        const uint32_t a = uint32_t(2 * q), b = a + 2, c = a + 3, d = a + 1;
        m.triangles.push_back({a, b, c});
        m.triangles.push_back({a, c, d});
        f.push_back(q < quads / 2 ? 1.0 : 0.0);
        f.push_back(q < quads / 2 ? 1.0 : 0.0);
    }
    for (const auto& t : m.triangles) m.areas.push_back(area_of(m, t));
    const std::vector<double> reference = dense_projection(m, f);
    FitStats stats;
    const std::vector<Vec3f> g =
        fit_vertex_values(m.vertices.size(), m.triangles, m.areas, constant_corners(f), &stats);
    for (size_t i = 0; i < g.size(); ++i)
        EXPECT_NEAR(g[i].y, reference[i], 1e-5) << "vertex " << i;  // float output of a
                                                                    // 1e-7 residual solve
    // The projection keeps the integral (the hat functions sum to 1); naive averaging of the
    // elements around each vertex does not, with unequal areas.
    std::vector<double> naive(m.vertices.size(), 0.0), adjacent(m.vertices.size(), 0.0);
    for (size_t t = 0; t < m.triangles.size(); ++t)
        for (uint32_t v : m.triangles[t]) naive[v] += f[t], adjacent[v] += 1;
    double exact = 0, fitted = 0, averaged = 0;
    for (size_t t = 0; t < m.triangles.size(); ++t) {
        const auto& tri = m.triangles[t];
        exact += m.areas[t] * f[t];
        fitted += m.areas[t] * (g[tri[0]].y + g[tri[1]].y + g[tri[2]].y) / 3.0;
        averaged += m.areas[t] *
                    (naive[tri[0]] / adjacent[tri[0]] + naive[tri[1]] / adjacent[tri[1]] +
                     naive[tri[2]] / adjacent[tri[2]]) / 3.0;
    }
    EXPECT_NEAR(fitted, exact, 1e-5 * exact);
    EXPECT_GT(std::fabs(averaged - exact), 1e-2 * exact);  // the bias the fit avoids
    // The L2 error of the fit is below that of the average (it is the minimum). Per triangle,
    // integral of h^2 for linear h = A/6 (h0^2 + h1^2 + h2^2 + h0 h1 + h1 h2 + h0 h2).
    auto l2_error = [&](auto value_at) {
        double e = 0;
        for (size_t t = 0; t < m.triangles.size(); ++t) {
            double h[3];
            for (int k = 0; k < 3; ++k) h[k] = value_at(m.triangles[t][size_t(k)]) - f[t];
            e += m.areas[t] / 6.0 *
                 (h[0] * h[0] + h[1] * h[1] + h[2] * h[2] + h[0] * h[1] + h[1] * h[2] +
                  h[0] * h[2]);
        }
        return e;
    };
    const double fit_error = l2_error([&](uint32_t v) { return double(g[v].y); });
    const double naive_error = l2_error([&](uint32_t v) { return naive[v] / adjacent[v]; });
    EXPECT_LT(fit_error, naive_error);
    EXPECT_LT(stats.iterations, int(m.vertices.size()));
}

TEST(GltfExportFit, ConjugateGradientsConvergeInFewIterations) {
    // Jacobi-preconditioned P1 mass matrices have condition number <= 4 on any mesh, so the
    // iteration count stays small and does not grow with the mesh.
    for (int n : {8, 32, 64}) {
        const Mesh2d m = jittered_grid(n, uint32_t(n));
        std::mt19937 rng(uint32_t(1000 + n));
        std::uniform_real_distribution<double> value(0.0, 10.0);
        std::vector<double> f(m.triangles.size());
        for (double& v : f) v = value(rng);
        FitStats stats;
        fit_vertex_values(m.vertices.size(), m.triangles, m.areas, constant_corners(f), &stats);
        EXPECT_LT(stats.iterations, 40) << "grid " << n;
        EXPECT_LT(stats.iterations, int(m.vertices.size())) << "grid " << n;
        EXPECT_LE(stats.relative_residual, 1e-7) << "grid " << n;
        if (n == 8) {
            const std::vector<double> reference = dense_projection(m, f);
            const std::vector<Vec3f> g =
                fit_vertex_values(m.vertices.size(), m.triangles, m.areas, constant_corners(f));
            for (size_t i = 0; i < g.size(); ++i)
                EXPECT_NEAR(g[i].x, reference[i], 1e-5 * 10) << "vertex " << i;
        }
    }
}

TEST(GltfExportFit, UnusedVerticesGetZeroAndSceneObjectsFit) {
    Mesh2d m;
    m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {9, 9, 9}};
    m.triangles = {{0, 1, 2}};
    m.areas = {0.5f};
    const std::vector<Vec3f> g =
        fit_vertex_values(5, m.triangles, m.areas, constant_corners({3.0}));
    ASSERT_EQ(g.size(), 5u);
    for (size_t i = 0; i < 3; ++i) EXPECT_NEAR(g[i].z, 3.0f, 1e-6f);  // constant: exact
    EXPECT_EQ(g[3], Vec3f(0.0f));
    EXPECT_EQ(g[4], Vec3f(0.0f));

    // Through a Scene: corners in the Scene's order, vertices in the primitive's numbering.
    const std::vector<uint8_t> input = make_file().glb();
    const ImportResult imported = import_ok(input);
    const Scene& s = imported.scene;
    const size_t right = object_of_node(s, 1);
    const SceneObject& o = s.objects[right];
    std::vector<std::array<Vec3f, 3>> corners;
    for (uint32_t t = o.first_triangle; t < o.first_triangle + o.triangle_count; ++t)
        corners.push_back({irradiance_at(s.p0[t]), irradiance_at(s.p1[t]), irradiance_at(s.p2[t])});
    const std::vector<Vec3f> fit = fit_object_vertex_values(s, right, 5, corners);
    const Vec3f world[4] = {{3, 0, 0}, {4, 0, 0}, {4, 1, 0}, {3, 1, 0}};  // node x + 3
    for (size_t i = 0; i < 4; ++i)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(fit[i][c], irradiance_at(world[i])[c], 1e-5f * 10) << "vertex " << i;
    EXPECT_EQ(fit[4], Vec3f(0.0f));  // the unused fifth vertex
}

}  // namespace
}  // namespace clusterbake
