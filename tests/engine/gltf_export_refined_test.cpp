// The `refined` mesh mode of the exporter (gltf_export.h), end to end: import a file, refine
// chosen elements by hand, build the refined mesh, export, and read the GLB back with tinygltf
// and with our importer.
#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "clusterbake/cluster_build.h"
#include "clusterbake/element_hierarchy.h"
#include "clusterbake/gltf_export.h"
#include "clusterbake/gltf_import.h"
#include "clusterbake/refined_mesh.h"
#include "clusterbake/two_sided.h"
#include "gltf_test_files.h"
#include "parse_glb.h"

namespace clusterbake {
namespace {

using nlohmann::json;
using testing::GltfBuilder;

template <typename T>
int add_data(GltfBuilder& b, const std::vector<T>& v, int component, size_t count,
             const std::string& type, bool normalized = false, int stride = 0) {
    std::vector<uint8_t> bytes(v.size() * sizeof(T));
    std::memcpy(bytes.data(), v.data(), bytes.size());
    return b.add_accessor(b.add_view(bytes, stride), component, count, type, normalized);
}

// The local quad of mesh 0: vertex i at kQuad[i] on z = 0.
const Vec3f kQuad[4] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
// TEXCOORD_0 is this linear function of the local position, so it is known at any new vertex.
std::array<float, 2> uv_of(Vec3f p) { return {0.25f + 0.5f * p.x, 0.75f - 0.5f * p.y}; }

// The test file:
//   mesh 0 "quad": kQuad with NORMAL (tilted, per vertex), TANGENT (w = -1 at vertex 3),
//          TEXCOORD_0 (float), TEXCOORD_1 (normalized u16, = xy), JOINTS_0 (u8, = the vertex
//          index), WEIGHTS_0 (float, 0.1 x index in the second slot), _ID (u16 scalar, 100 +
//          index, stride 4), u16 indices, the textured material 0 (extras); drawn by node 0
//          "left", node 1 "right" (x + 3) and node 2 "mirror" (scale -1 on x, x - 2);
//   mesh 1: a triangle at z = 1, material 1, left unrefined;
//   mesh 2 "morph": a TRIANGLE_STRIP quad of KHR_mesh_quantization SHORT positions (0..2, the
//          bufferView's vertex 3 is garbage that a sparse substitution replaces), one morph
//          target whose POSITION deltas are sparse (vertex 3: +4 in z), weights [0.5]; node 4,
//          scale 0.5 at z = -2.
GltfBuilder make_file() {
    GltfBuilder b;
    std::vector<float> pos, nrm, tan, uv, wts;
    std::vector<uint16_t> uv1, ids;
    std::vector<uint8_t> joints;
    for (int i = 0; i < 4; ++i) {
        const Vec3f p = kQuad[i];
        pos.insert(pos.end(), {p.x, p.y, p.z});
        const Vec3f n = normalize(Vec3f(0.3f * float(i) - 0.4f, 0.1f * float(i), 1.0f));
        nrm.insert(nrm.end(), {n.x, n.y, n.z});
        tan.insert(tan.end(), {1, 0, 0, i == 3 ? -1.0f : 1.0f});
        const auto t = uv_of(p);
        uv.insert(uv.end(), {t[0], t[1]});
        uv1.insert(uv1.end(), {uint16_t(p.x * 65535), uint16_t(p.y * 65535)});
        joints.insert(joints.end(), {uint8_t(i), 0, 0, 0});
        wts.insert(wts.end(), {1.0f - 0.1f * float(i), 0.1f * float(i), 0, 0});
        ids.insert(ids.end(), {uint16_t(100 + i), 0});
    }
    const int position = add_data(b, pos, testing::kGltfFloat, 4, "VEC3");
    const int idx = b.add_indices({0, 1, 2, 0, 2, 3});
    b.add_mesh(position, idx, 4, 0);
    json& a = b.doc["meshes"][0]["primitives"][0]["attributes"];
    a["NORMAL"] = add_data(b, nrm, testing::kGltfFloat, 4, "VEC3");
    a["TANGENT"] = add_data(b, tan, testing::kGltfFloat, 4, "VEC4");
    a["TEXCOORD_0"] = add_data(b, uv, testing::kGltfFloat, 4, "VEC2");
    a["TEXCOORD_1"] = add_data(b, uv1, testing::kGltfUnsignedShort, 4, "VEC2", true);
    a["JOINTS_0"] = add_data(b, joints, testing::kGltfUnsignedByte, 4, "VEC4");
    a["WEIGHTS_0"] = add_data(b, wts, testing::kGltfFloat, 4, "VEC4");
    a["_ID"] = add_data(b, ids, testing::kGltfUnsignedShort, 4, "SCALAR", false, 4);
    b.doc["meshes"][0]["name"] = "quad";
    b.doc["meshes"][0]["extras"] = {{"mesh_tag", 7}};

    b.add_mesh(b.add_positions({{0, 0, 1}, {1, 0, 1}, {0, 1, 1}}), -1, 4, 1);

    // Quantized strip: 4 SHORT VEC3 positions at stride 8; vertex 3 replaced by sparse.
    const std::vector<int16_t> q = {0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 9, 9, 9, 0};
    const int qpos = add_data(b, q, testing::kGltfShort, 4, "VEC3", false, 8);
    const std::vector<uint8_t> sparse_index = {3, 0, 0, 0};
    const std::vector<uint8_t> sparse_value = {2, 0, 2, 0, 0, 0};  // int16 (2, 2, 0)
    b.doc["accessors"][qpos]["sparse"] = {
        {"count", 1},
        {"indices", {{"bufferView", b.add_view(sparse_index)}, {"componentType", 5121}}},
        {"values", {{"bufferView", b.add_view(sparse_value)}}}};
    b.doc["accessors"][qpos]["min"] = {0, 0, 0};
    b.doc["accessors"][qpos]["max"] = {2, 2, 0};
    b.add_mesh(qpos, -1, 5, 1);  // TRIANGLE_STRIP
    const int delta = b.add_accessor(-1, testing::kGltfFloat, 4, "VEC3");
    const std::vector<float> dz = {0, 0, 4};
    const std::vector<uint8_t> dz_bytes(reinterpret_cast<const uint8_t*>(dz.data()),
                                        reinterpret_cast<const uint8_t*>(dz.data()) + 12);
    b.doc["accessors"][delta]["sparse"] = {
        {"count", 1},
        {"indices", {{"bufferView", b.add_view(sparse_index)}, {"componentType", 5121}}},
        {"values", {{"bufferView", b.add_view(dz_bytes)}}}};
    b.doc["accessors"][delta]["min"] = {0, 0, 0};
    b.doc["accessors"][delta]["max"] = {0, 0, 4};
    b.doc["meshes"][2]["primitives"][0]["targets"] = json::array({{{"POSITION", delta}}});
    b.doc["meshes"][2]["weights"] = {0.5};
    b.doc["meshes"][2]["name"] = "morph";
    b.doc["extensionsUsed"] = {"KHR_mesh_quantization"};
    b.doc["extensionsRequired"] = {"KHR_mesh_quantization"};

    b.doc["materials"] = json::array(
        {{{"name", "textured"},
          {"pbrMetallicRoughness",
           {{"baseColorFactor", {0.9, 0.8, 0.7, 1.0}}, {"baseColorTexture", {{"index", 0}}}}},
          {"extras", {{"keep", {1, 2, 3}}}}},
         {{"name", "plain"}, {"pbrMetallicRoughness", {{"baseColorFactor", {0.5, 0.5, 0.5, 1}}}}}});
    b.doc["samplers"] = json::array({{{"magFilter", 9729}}});
    b.doc["textures"] = json::array({{{"sampler", 0}, {"source", 0}}});
    const std::vector<uint8_t> png =
        testing::encode_png_rgba8(1, 1, std::vector<uint8_t>{200, 100, 50, 255});
    b.doc["images"] = json::array(
        {{{"name", "texel"}, {"bufferView", b.add_view(png)}, {"mimeType", "image/png"}}});
    b.doc["extras"] = {{"project", "clusterbake"}};

    b.add_node({{"name", "left"}, {"mesh", 0}, {"extras", {{"tag", "L"}}}});  // 0
    b.add_node({{"name", "right"}, {"mesh", 0}, {"translation", {3, 0, 0}}});  // 1
    b.add_node({{"name", "mirror"}, {"mesh", 0}, {"scale", {-1, 1, 1}},
                {"translation", {-2, 0, 0}}});                                 // 2
    b.add_node({{"mesh", 1}});                                                 // 3
    b.add_node({{"name", "morph"}, {"mesh", 2}, {"scale", {0.5, 0.5, 0.5}},
                {"translation", {0, 0, -2}}});                                 // 4
    b.set_scene({0, 1, 2, 3, 4});
    return b;
}

ImportResult import_ok(std::span<const uint8_t> bytes) {
    Expected<ImportResult> r = import_gltf_memory(bytes);
    EXPECT_TRUE(r) << r.status().to_string();
    return r ? std::move(*r) : ImportResult{};
}

size_t object_of_node(const Scene& s, int node) {
    for (size_t o = 0; o < s.objects.size(); ++o)
        if (s.objects[o].node == node) return o;
    ADD_FAILURE() << "node " << node << " draws no object";
    return 0;
}

// The import, its hierarchy with hand-made refinement, the refined mesh and the export.
struct Refined {
    std::vector<uint8_t> input;
    ImportResult imported;
    ClusterTree tree;
    std::unique_ptr<ElementHierarchy> elements;
    RefinedMesh mesh;
    ExportResult result;
    tinygltf::Model model;

    uint32_t root(int node, uint32_t k) const {
        const SceneObject& o = imported.scene.objects[object_of_node(imported.scene, node)];
        return elements->element_of_triangle(o.first_triangle + k);
    }
};

void subdivide_uniform(ElementHierarchy& el, uint32_t e, int depth) {
    if (depth == 0) return;
    const uint32_t first = el.subdivide(e);
    for (uint32_t k = 0; k < 4; ++k) subdivide_uniform(el, first + k, depth - 1);
}
void subdivide_path(ElementHierarchy& el, uint32_t e, const std::vector<uint32_t>& path) {
    for (uint32_t k : path) e = el.subdivide(e) + k;
}

// The synthetic solution: H and B functions of the element's world centroid.
Vec3f h_at(Vec3f c) { return {0.5f + 0.3f * c.x, 2.0f - c.y, 1.0f + c.z}; }

std::unique_ptr<Refined> bake(const GltfBuilder& b, const ExportOptions& options = {}) {
    auto r = std::make_unique<Refined>();
    r->input = b.glb();
    r->imported = import_ok(r->input);
    const Scene& scene = r->imported.scene;
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    EXPECT_TRUE(tree) << tree.status().to_string();
    if (!tree) return r;
    r->tree = std::move(*tree);
    r->elements = std::make_unique<ElementHierarchy>(scene, r->tree);
    ElementHierarchy& el = *r->elements;
    subdivide_uniform(el, r->root(0, 0), 2);     // left: one triangle two levels deep
    subdivide_path(el, r->root(1, 1), {0, 3});   // right: a different pattern
    subdivide_path(el, r->root(2, 0), {1, 1});   // mirror: another
    subdivide_uniform(el, r->root(4, 0), 1);     // morph: both triangles once
    subdivide_uniform(el, r->root(4, 1), 1);
    std::vector<Vec3f> h(el.size()), rad(el.size());
    for (uint32_t e = 0; e < el.size(); ++e) {
        if (!el.is_surface(e)) continue;
        h[e] = h_at(el.centroid(e));
        rad[e] = h[e] * 0.5f + Vec3f(0.25f);
    }
    std::vector<uint32_t> roots(scene.triangle_count());
    for (uint32_t t = 0; t < roots.size(); ++t) roots[t] = el.element_of_triangle(t);
    Expected<RefinedMesh> mesh = build_refined_mesh(scene, el, roots, h, rad);
    EXPECT_TRUE(mesh) << mesh.status().to_string();
    if (!mesh) return r;
    r->mesh = std::move(*mesh);
    Expected<ExportResult> out = export_refined_glb(r->input, scene, r->mesh, options);
    EXPECT_TRUE(out) << out.status().to_string();
    if (!out) return r;
    r->result = std::move(*out);
    r->model = testing::parse_glb(r->result.glb);
    return r;
}

int attribute(const tinygltf::Primitive& p, const std::string& name) {
    const auto it = p.attributes.find(name);
    return it == p.attributes.end() ? -1 : it->second;
}

// An output accessor's elements as raw bytes (our outputs are never sparse).
std::vector<std::vector<uint8_t>> elements_of(const tinygltf::Model& m, int index) {
    const tinygltf::Accessor& a = m.accessors[size_t(index)];
    EXPECT_FALSE(a.sparse.isSparse);
    const tinygltf::BufferView& v = m.bufferViews[size_t(a.bufferView)];
    const size_t elem = size_t(tinygltf::GetComponentSizeInBytes(uint32_t(a.componentType)) *
                               tinygltf::GetNumComponentsInType(uint32_t(a.type)));
    const size_t stride = v.byteStride ? v.byteStride : elem;
    EXPECT_EQ(stride % 4, 0u);  // vertex attributes are 4-byte aligned
    EXPECT_LE(a.byteOffset + stride * (a.count - 1) + elem, v.byteLength);
    const uint8_t* base = m.buffers[size_t(v.buffer)].data.data() + v.byteOffset + a.byteOffset;
    std::vector<std::vector<uint8_t>> out(a.count);
    for (size_t i = 0; i < a.count; ++i) out[i].assign(base + i * stride, base + i * stride + elem);
    return out;
}

std::vector<std::vector<float>> floats_of(const tinygltf::Model& m, int index) {
    EXPECT_EQ(m.accessors[size_t(index)].componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
    std::vector<std::vector<float>> out;
    for (const auto& e : elements_of(m, index)) {
        std::vector<float> f(e.size() / 4);
        std::memcpy(f.data(), e.data(), e.size());
        out.push_back(f);
    }
    return out;
}

const tinygltf::Primitive& primitive_of_node(const tinygltf::Model& m, int node) {
    return m.meshes[size_t(m.nodes[size_t(node)].mesh)].primitives[0];
}

double object_area(const Scene& s, size_t o) {
    double a = 0;
    const SceneObject& so = s.objects[o];
    for (uint32_t t = so.first_triangle; t < so.first_triangle + so.triangle_count; ++t)
        a += s.area[t];
    return a;
}

TEST(GltfExportRefined, ReimportsWithTheRefinedTrianglesAndArea) {
    const auto r = bake(make_file());
    ASSERT_FALSE(r->result.glb.empty());
    const Scene& a = r->imported.scene;
    ASSERT_EQ(a.objects.size(), 5u);
    EXPECT_EQ(r->result.baked_primitives, 5u);
    EXPECT_EQ(r->result.refined_primitives, 4u);  // the plain triangle keeps its geometry
    const ImportResult again = import_ok(r->result.glb);
    const Scene& b = again.scene;
    ASSERT_EQ(b.objects.size(), a.objects.size());
    EXPECT_EQ(b.triangle_count(), r->mesh.triangle_count());
    for (size_t o = 0; o < a.objects.size(); ++o) {
        SCOPED_TRACE("object " + std::to_string(o));
        EXPECT_EQ(b.objects[o].node, a.objects[o].node);
        EXPECT_EQ(b.objects[o].triangle_count, r->mesh.objects[o].triangles.size());
        const double want = object_area(a, o);
        EXPECT_NEAR(object_area(b, o), want, 1e-5 * want);  // relative 1e-5
        // Same front side everywhere, the mirrored node included: every face here is +z.
        for (uint32_t t = b.objects[o].first_triangle;
             t < b.objects[o].first_triangle + b.objects[o].triangle_count; ++t)
            EXPECT_NEAR(b.normal[t].z, 1.0f, 1e-6) << "triangle " << t;
    }
    // The re-imported world triangles are the refined mesh's (float rounding of the node
    // transforms aside: 1e-6).
    const RefinedWorldScene w = refined_world_scene(a, r->mesh);
    ASSERT_EQ(w.scene.triangle_count(), b.triangle_count());
    for (size_t o = 0; o < a.objects.size(); ++o) {
        std::vector<std::array<float, 3>> x, y;
        auto collect = [](const Scene& s, size_t obj, std::vector<std::array<float, 3>>* out) {
            const SceneObject& so = s.objects[obj];
            for (uint32_t t = so.first_triangle; t < so.first_triangle + so.triangle_count; ++t)
                for (const Vec3f& p : {s.p0[t], s.p1[t], s.p2[t]})
                    out->push_back({std::round(p.x * 1e5f), std::round(p.y * 1e5f),
                                    std::round(p.z * 1e5f)});
            std::sort(out->begin(), out->end());
        };
        collect(w.scene, o, &x);
        collect(b, o, &y);
        EXPECT_EQ(x, y) << "object " << o;
    }
}

TEST(GltfExportRefined, NewVerticesInterpolateEveryAttribute) {
    const auto r = bake(make_file());
    const tinygltf::Model& m = r->model;
    for (int node : {0, 1, 2}) {
        SCOPED_TRACE("node " + std::to_string(node));
        const tinygltf::Primitive& p = primitive_of_node(m, node);
        const size_t o = object_of_node(r->imported.scene, node);
        const RefinedObject& ro = r->mesh.objects[o];
        const auto pos = floats_of(m, attribute(p, "POSITION"));
        ASSERT_EQ(pos.size(), ro.vertices.size());
        const auto nrm = floats_of(m, attribute(p, "NORMAL"));
        const auto tan = floats_of(m, attribute(p, "TANGENT"));
        const auto uv0 = floats_of(m, attribute(p, "TEXCOORD_0"));
        const auto uv1 = floats_of(m, attribute(p, "TEXCOORD_1"));
        const auto wts = floats_of(m, attribute(p, "WEIGHTS_0"));
        const auto joints = elements_of(m, attribute(p, "JOINTS_0"));
        const auto ids = elements_of(m, attribute(p, "_ID"));
        EXPECT_EQ(m.accessors[size_t(attribute(p, "JOINTS_0"))].componentType,
                  TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE);
        EXPECT_EQ(m.accessors[size_t(attribute(p, "_ID"))].componentType,
                  TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
        // POSITION's min / max are those of the data.
        const tinygltf::Accessor& pa = m.accessors[size_t(attribute(p, "POSITION"))];
        ASSERT_EQ(pa.minValues.size(), 3u);
        for (int c = 0; c < 3; ++c) {
            float lo = INFINITY, hi = -INFINITY;
            for (const auto& v : pos)
                lo = std::min(lo, v[size_t(c)]), hi = std::max(hi, v[size_t(c)]);
            EXPECT_EQ(pa.minValues[size_t(c)], lo);
            EXPECT_EQ(pa.maxValues[size_t(c)], hi);
        }
        size_t new_vertices = 0;
        for (size_t i = 0; i < pos.size(); ++i) {
            const Vec3f x(pos[i][0], pos[i][1], pos[i][2]);
            // Local space: the quad, whatever the node transform.
            EXPECT_GE(x.x, 0.0f);
            EXPECT_LE(x.x, 1.0f);
            EXPECT_EQ(x.z, 0.0f);
            const auto want = uv_of(x);
            EXPECT_NEAR(uv0[i][0], want[0], 1e-6);  // linear attributes are exact (1e-6)
            EXPECT_NEAR(uv0[i][1], want[1], 1e-6);
            EXPECT_NEAR(uv1[i][0], x.x, 1e-4);      // normalized u16 input: 1/65535 steps
            EXPECT_NEAR(uv1[i][1], x.y, 1e-4);
            EXPECT_NEAR(std::hypot(nrm[i][0], nrm[i][1], nrm[i][2]), 1.0, 1e-6);
            EXPECT_NEAR(std::hypot(tan[i][0], tan[i][1], tan[i][2]), 1.0, 1e-6);
            // JOINTS, WEIGHTS, _ID and TANGENT.w all come from the same nearest corner.
            const int corner = joints[i][0];
            ASSERT_LT(corner, 4);
            // The vertex is the refined mesh's: its local position is the combination of the
            // corners it names, and its discrete attributes are its nearest corner's.
            const RefinedVertex& rv = ro.vertices[i];
            EXPECT_EQ(corner, int(rv.nearest_source()));
            Vec3f local{};
            for (int k = 0; k < 3; ++k)
                local += kQuad[rv.source[size_t(k)]] * float(rv.weight[size_t(k)]);
            EXPECT_EQ(x, local);
            EXPECT_NEAR(wts[i][1], 0.1f * float(corner), 1e-7);
            uint16_t id = 0;
            std::memcpy(&id, ids[i].data(), 2);
            EXPECT_EQ(id, 100 + corner);
            EXPECT_EQ(tan[i][3], corner == 3 ? -1.0f : 1.0f);
            bool is_corner = false;
            for (int k = 0; k < 4; ++k)
                if (x == kQuad[k]) {
                    is_corner = true;
                    EXPECT_EQ(corner, k);
                }
            new_vertices += !is_corner;
        }
        EXPECT_GT(new_vertices, 0u);
        // Small meshes get 16-bit indices.
        EXPECT_EQ(m.accessors[size_t(p.indices)].componentType,
                  TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
        EXPECT_EQ(m.accessors[size_t(p.indices)].count, 3 * ro.triangles.size());
        // The colours are the refined mesh's, one per new vertex, bit for bit.
        const auto irr = floats_of(m, attribute(p, "_IRRADIANCE"));
        ASSERT_EQ(irr.size(), ro.irradiance.size());
        for (size_t i = 0; i < irr.size(); ++i)
            EXPECT_EQ(Vec3f(irr[i][0], irr[i][1], irr[i][2]), ro.irradiance[i]);
        EXPECT_EQ(floats_of(m, attribute(p, "COLOR_0")).size(), pos.size());
        EXPECT_EQ(floats_of(m, attribute(p, "_RADIOSITY")).size(), pos.size());
    }
}

TEST(GltfExportRefined, InstancesGetTheirOwnRefinedCopies) {
    const auto r = bake(make_file());
    const tinygltf::Model& m = r->model;
    const int left = m.nodes[0].mesh, right = m.nodes[1].mesh, mirror = m.nodes[2].mesh;
    EXPECT_NE(left, right);
    EXPECT_NE(left, mirror);
    EXPECT_NE(right, mirror);
    EXPECT_EQ(r->result.mesh_copies, 2u);  // every user is baked: left keeps mesh 0 itself
    const auto& pl = primitive_of_node(m, 0);
    const auto& pr = primitive_of_node(m, 1);
    EXPECT_NE(attribute(pl, "POSITION"), attribute(pr, "POSITION"));
    EXPECT_NE(pl.indices, pr.indices);
    EXPECT_NE(m.accessors[size_t(attribute(pl, "POSITION"))].count,
              m.accessors[size_t(attribute(pr, "POSITION"))].count);
    for (int mesh : {left, right, mirror}) {
        EXPECT_EQ(m.meshes[size_t(mesh)].name, "quad");
        EXPECT_TRUE(m.meshes[size_t(mesh)].extras.Has("mesh_tag"));
    }
}

TEST(GltfExportRefined, DoubleSidedPrimitivesCarryBothSides) {
    // The quad's material made doubleSided; the solver's twins give each node's quad a back
    // side with its own values (H 1 in front, 3 behind), refined once on the front only.
    GltfBuilder b = make_file();
    b.doc["materials"][0]["doubleSided"] = true;
    const std::vector<uint8_t> input = b.glb();
    const ImportResult imported = import_ok(input);
    const Scene& scene = imported.scene;
    const TwoSidedScene two_sided = make_two_sided_scene(scene);
    ASSERT_GT(two_sided.twins(), 0u);
    Expected<ClusterTree> tree = build_cluster_tree(two_sided.scene);
    ASSERT_TRUE(tree) << tree.status().to_string();
    ElementHierarchy el(two_sided.scene, *tree);
    const size_t left = object_of_node(scene, 0);
    subdivide_uniform(el, el.element_of_triangle(scene.objects[left].first_triangle), 1);
    std::vector<Vec3f> h(el.size(), Vec3f(1.0f));
    for (uint32_t e = 0; e < el.size(); ++e)
        if (el.is_surface(e) && el.triangle(e) >= scene.triangle_count()) h[e] = Vec3f(3.0f);
    std::vector<uint32_t> fronts(scene.triangle_count());
    for (uint32_t t = 0; t < fronts.size(); ++t) fronts[t] = t;
    Expected<RefinedMesh> mesh = build_refined_mesh(scene, el, root_elements(el, fronts), h, {},
                                                    root_elements(el, two_sided.twin));
    ASSERT_TRUE(mesh) << mesh.status().to_string();
    Expected<ExportResult> out = export_refined_glb(input, scene, *mesh, {});
    ASSERT_TRUE(out) << out.status().to_string();
    const tinygltf::Model m = testing::parse_glb(out->glb);

    for (int node : {0, 1, 2}) {
        SCOPED_TRACE("node " + std::to_string(node));
        const tinygltf::Primitive& p = primitive_of_node(m, node);
        const RefinedObject& ro = mesh->objects[object_of_node(scene, node)];
        ASSERT_TRUE(ro.has_back_side());
        // Single-sided now, so a viewer culls the copy that faces away.
        EXPECT_FALSE(m.materials[size_t(p.material)].doubleSided);
        const auto nrm = floats_of(m, attribute(p, "NORMAL"));
        const auto tan = floats_of(m, attribute(p, "TANGENT"));
        const auto irr = floats_of(m, attribute(p, "_IRRADIANCE"));
        ASSERT_EQ(nrm.size(), ro.vertices.size());
        // Every back vertex has a front vertex at the same sources whose frame it turns around.
        size_t backs = 0;
        for (size_t i = 0; i < ro.vertices.size(); ++i) {
            const RefinedVertex& v = ro.vertices[i];
            EXPECT_FLOAT_EQ(irr[i][0], v.back ? 3.0f : 1.0f);
            if (!v.back) continue;
            ++backs;
            size_t f = 0;
            while (f < ro.vertices.size() &&
                   (ro.vertices[f].back || ro.vertices[f].source != v.source ||
                    ro.vertices[f].weight != v.weight))
                ++f;
            ASSERT_LT(f, ro.vertices.size()) << "back vertex " << i << " has no front twin";
            for (int c = 0; c < 3; ++c) {
                EXPECT_FLOAT_EQ(nrm[i][size_t(c)], -nrm[f][size_t(c)]);
                EXPECT_FLOAT_EQ(tan[i][size_t(c)], -tan[f][size_t(c)]);
            }
            EXPECT_FLOAT_EQ(tan[i][3], -tan[f][3]);
        }
        EXPECT_GE(backs, 4u);
    }
    // The re-import faces each way as wound: as many triangles face -z (the quad's back) as
    // the backs the mesh has, and their area is the quads'.
    const ImportResult again = import_ok(out->glb);
    for (int node : {0, 1, 2}) {
        const SceneObject& so = again.scene.objects[object_of_node(again.scene, node)];
        double front = 0, back = 0;
        for (uint32_t t = so.first_triangle; t < so.first_triangle + so.triangle_count; ++t)
            (again.scene.normal[t].z > 0 ? front : back) += again.scene.area[t];
        EXPECT_NEAR(front, back, 1e-5 * front) << "node " << node;
        EXPECT_GT(back, 0.0);
    }
}

TEST(GltfExportRefined, UnrefinedPrimitiveKeepsItsGeometry) {
    const GltfBuilder b = make_file();
    const auto r = bake(b);
    const tinygltf::Primitive& p = primitive_of_node(r->model, 3);
    const int position = b.doc["meshes"][1]["primitives"][0]["attributes"]["POSITION"];
    EXPECT_EQ(attribute(p, "POSITION"), position);
    EXPECT_EQ(p.indices, -1);
    EXPECT_EQ(p.mode, TINYGLTF_MODE_TRIANGLES);
    const size_t o = object_of_node(r->imported.scene, 3);
    EXPECT_FALSE(r->mesh.objects[o].subdivided);
    const auto irr = floats_of(r->model, attribute(p, "_IRRADIANCE"));
    ASSERT_EQ(irr.size(), 3u);
    // The refined vertices are the primitive's, renumbered back.
    for (const RefinedVertex& v : r->mesh.objects[o].vertices) {
        const size_t k = &v - r->mesh.objects[o].vertices.data();
        EXPECT_EQ(Vec3f(irr[v.source[0]][0], irr[v.source[0]][1], irr[v.source[0]][2]),
                  r->mesh.objects[o].irradiance[k]);
    }
}

TEST(GltfExportRefined, QuantizedSparseStripWithMorphTarget) {
    const auto r = bake(make_file());
    const tinygltf::Model& m = r->model;
    const tinygltf::Mesh& mesh = m.meshes[size_t(m.nodes[4].mesh)];
    ASSERT_EQ(mesh.weights.size(), 1u);  // the morph is kept
    const tinygltf::Primitive& p = mesh.primitives[0];
    EXPECT_EQ(p.mode, TINYGLTF_MODE_TRIANGLES);  // the strip became a list
    ASSERT_EQ(p.targets.size(), 1u);
    const auto pos = floats_of(m, attribute(p, "POSITION"));
    const int delta_index = p.targets[0].at("POSITION");
    const auto delta = floats_of(m, delta_index);
    ASSERT_EQ(delta.size(), pos.size());
    const tinygltf::Accessor& da = m.accessors[size_t(delta_index)];
    ASSERT_EQ(da.maxValues.size(), 3u);  // required on target POSITION
    EXPECT_EQ(da.maxValues[2], 4.0);
    size_t inside = 0;
    for (size_t i = 0; i < pos.size(); ++i) {
        const float x = pos[i][0], y = pos[i][1];
        EXPECT_GE(x, 0.0f);  // the sparse value replaced the garbage (9, 9, 9)
        EXPECT_LE(x, 2.0f);
        EXPECT_LE(y, 2.0f);
        // Triangles (0,1,2) and (1,3,2): vertex 3's weight is max(0, (x + y - 2) / 2).
        EXPECT_NEAR(delta[i][2], 4.0f * std::max(0.0f, (x + y - 2.0f) / 2.0f), 1e-6);
        EXPECT_EQ(delta[i][0], 0.0f);
        inside += x > 0 && x < 2 && y > 0 && y < 2;
    }
    EXPECT_GT(inside, 0u);
}

TEST(GltfExportRefined, MaterialsTexturesAndExtrasAreCarriedOver) {
    const GltfBuilder b = make_file();
    const auto r = bake(b);
    const json out = [&] {
        uint32_t length = 0;
        std::memcpy(&length, r->result.glb.data() + 12, 4);
        return json::parse(r->result.glb.begin() + 20, r->result.glb.begin() + 20 + length);
    }();
    EXPECT_EQ(out["extras"], b.doc["extras"]);
    EXPECT_EQ(out["nodes"][0]["extras"], b.doc["nodes"][0]["extras"]);
    EXPECT_EQ(out["textures"], b.doc["textures"]);
    EXPECT_EQ(out["samplers"], b.doc["samplers"]);
    EXPECT_EQ(out["images"].size(), 1u);
    EXPECT_EQ(out["materials"][0]["extras"], b.doc["materials"][0]["extras"]);
    EXPECT_TRUE(out["materials"][0]["extensions"].contains("KHR_materials_unlit"));
    EXPECT_EQ(out["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"], 0);
    EXPECT_NE(std::find(out["extensionsRequired"].begin(), out["extensionsRequired"].end(),
                        "KHR_mesh_quantization"),
              out["extensionsRequired"].end());
    for (int node : {0, 1, 2, 3, 4}) {
        const tinygltf::Primitive& p = primitive_of_node(r->model, node);
        EXPECT_GE(attribute(p, "COLOR_0"), 0) << "node " << node;
        EXPECT_EQ(p.material, node < 3 ? 0 : 1);
    }
    // The re-import sees the same material reflectance (the texture is still there).
    const ImportResult again = import_ok(r->result.glb);
    EXPECT_EQ(again.scene.materials[0].reflectance, r->imported.scene.materials[0].reflectance);
}

TEST(GltfExportRefined, RadianceOutputAndDeterminism) {
    ExportOptions options;
    options.output = ExportOptions::Output::kRadiance;
    options.color_format = ExportOptions::ColorFormat::kUnorm16;
    const auto a = bake(make_file(), options);
    const auto b = bake(make_file(), options);
    EXPECT_EQ(a->result.glb, b->result.glb);  // byte for byte
    const tinygltf::Primitive& p = primitive_of_node(a->model, 0);
    EXPECT_EQ(a->model.accessors[size_t(attribute(p, "COLOR_0"))].componentType,
              TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
}

class TempDir {
public:
    TempDir() {
        static int counter = 0;
        path_ = std::filesystem::temp_directory_path() /
                ("clusterbake_refined_" + std::to_string(::getpid()) + "_" +
                 std::to_string(counter++));
        std::filesystem::create_directories(path_);
    }
    ~TempDir() { std::filesystem::remove_all(path_); }
    std::string file(const std::string& name) const { return (path_ / name).string(); }

private:
    std::filesystem::path path_;
};

TEST(GltfExportRefined, WriteRefinedGlbMatchesTheExport) {
    TempDir dir;
    const auto r = bake(make_file());
    {
        std::ofstream out(dir.file("in.glb"), std::ios::binary);
        out.write(reinterpret_cast<const char*>(r->input.data()), std::streamsize(r->input.size()));
    }
    ASSERT_TRUE(write_refined_glb(dir.file("in.glb"), dir.file("out.glb"), r->imported.scene,
                                  r->mesh));
    std::ifstream in(dir.file("out.glb"), std::ios::binary);
    const std::vector<uint8_t> written((std::istreambuf_iterator<char>(in)),
                                       std::istreambuf_iterator<char>());
    EXPECT_EQ(written, r->result.glb);
    const Status s =
        write_refined_glb(dir.file("missing.glb"), dir.file("x.glb"), r->imported.scene, r->mesh);
    EXPECT_EQ(s.code(), StatusCode::kIoError);
    EXPECT_NE(s.message().find("missing.glb"), std::string::npos);
}

TEST(GltfExportRefined, BadInputsAreLocatedErrors) {
    const GltfBuilder b = make_file();
    const auto r = bake(b);
    const Scene& scene = r->imported.scene;
    auto expect_invalid = [&](std::span<const uint8_t> file, const RefinedMesh& mesh,
                              const std::string& needle) {
        Expected<ExportResult> out = export_refined_glb(file, scene, mesh);
        ASSERT_FALSE(out);
        EXPECT_EQ(out.status().code(), StatusCode::kInvalidInput);
        EXPECT_NE(out.status().message().find(needle), std::string::npos)
            << out.status().message();
    };
    RefinedMesh fewer = r->mesh;
    fewer.objects.pop_back();
    expect_invalid(r->input, fewer, "refined.objects: 4 entries");
    RefinedMesh bad_values = r->mesh;
    bad_values.objects[0].irradiance.pop_back();
    expect_invalid(r->input, bad_values, "refined.objects[0].irradiance");
    RefinedMesh bad_source = r->mesh;
    bad_source.objects[0].vertices[5].source[1] = 4;
    expect_invalid(r->input, bad_source, "refined.objects[0].vertices[5]: source vertex 4");
    RefinedMesh bad_index = r->mesh;
    bad_index.objects[0].triangles[0][2] = 100000;
    expect_invalid(r->input, bad_index, "refined.objects[0].triangles[0]");
    // A file whose structure matches the scene but whose TEXCOORD_0 lies outside its view.
    GltfBuilder broken = b;
    const int uv = broken.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"];
    broken.doc["accessors"][uv]["byteOffset"] = 4096;
    expect_invalid(broken.glb(), r->mesh, "attributes.TEXCOORD_0: accessors[");
}

// The shared scenes (external .bin files, JPEG textures beside the file, zero-area triangles,
// normals, UVs, tangents): refine a sparse, deterministic choice of elements, write the
// refined GLB, re-import it standalone and compare the triangle count and the area per object.
// The gas station (1102 objects, 99k triangles) is left out: it alone takes 0.9 s in release,
// 10x that under the sanitizers; GltfExport.EverySharedSceneRoundTrips covers its file.
TEST(GltfExportRefined, EverySharedSceneRoundTrips) {
    const std::filesystem::path root = CLUSTERBAKE_SHARED_SCENES;
    if (!std::filesystem::is_directory(root))
        GTEST_SKIP() << "shared scenes folder missing: " << root;
    TempDir dir;
    for (const char* name : {"cornell_box_mcguire/CornellBox-Original.gltf",
                             "tea_set_polyhaven/tea_set_01_1k.gltf",
                             "vulkan_samples_subpass_scene/subpass_scene_opaque.gltf",
                             "vulkan_samples_primitives_zfight/primitives.gltf"}) {
        SCOPED_TRACE(name);
        const std::string path = (root / name).string();
        Expected<ImportResult> imported = import_gltf_file(path);
        ASSERT_TRUE(imported) << imported.status().to_string();
        const Scene& s = imported->scene;
        Expected<ClusterTree> tree = build_cluster_tree(s);
        ASSERT_TRUE(tree) << tree.status().to_string();
        ElementHierarchy el(s, *tree);
        for (uint32_t t = 0; t < s.triangle_count(); ++t) {
            if (t % 29 == 0) subdivide_path(el, el.element_of_triangle(t), {t % 4, (t / 4) % 4});
            else if (t % 7 == 0) el.subdivide(el.element_of_triangle(t));
        }
        std::vector<Vec3f> h(el.size());
        for (uint32_t e = 0; e < el.size(); ++e)
            if (el.is_surface(e)) h[e] = Vec3f(1.0f + float(e % 13), 2.0f, 3.0f);
        std::vector<uint32_t> roots(s.triangle_count());
        for (uint32_t t = 0; t < roots.size(); ++t) roots[t] = el.element_of_triangle(t);
        Expected<RefinedMesh> mesh = build_refined_mesh(s, el, roots, h);
        ASSERT_TRUE(mesh) << mesh.status().to_string();
        const std::string out = dir.file("refined.glb");
        ASSERT_TRUE(write_refined_glb(path, out, s, *mesh));
        std::ifstream in(out, std::ios::binary);
        const std::vector<uint8_t> glb((std::istreambuf_iterator<char>(in)),
                                       std::istreambuf_iterator<char>());
        ImportOptions untrusted;
        untrusted.untrusted = true;  // it stands alone
        Expected<ImportResult> again = import_gltf_memory(glb, untrusted);
        ASSERT_TRUE(again) << again.status().to_string();
        const Scene& b = again->scene;
        ASSERT_EQ(b.objects.size(), s.objects.size());
        size_t refined = 0;
        for (size_t o = 0; o < s.objects.size(); ++o) {
            // Degenerate input triangles are dropped by the importer either way; refined
            // ones can only lose sub-triangles that are degenerate in float world space.
            EXPECT_EQ(b.objects[o].triangle_count, mesh->objects[o].triangles.size())
                << "object " << o;
            const double want = object_area(s, o);
            EXPECT_NEAR(object_area(b, o), want, 1e-4 * want) << "object " << o;  // relative
            refined += mesh->objects[o].subdivided;
        }
        std::printf("  %-58s %5zu objects (%zu refined), %7zu -> %7zu triangles, %zu balance "
                    "splits\n",
                    name, s.objects.size(), refined, s.triangle_count(), b.triangle_count(),
                    mesh->balance_splits);
    }
}

}  // namespace
}  // namespace clusterbake
