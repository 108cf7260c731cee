// gltf_validate: each test breaks one thing in an otherwise valid one-triangle file and checks
// the exact, located message. Files are parsed by tinygltf first, as in the importer, so these
// are faults tinygltf itself lets through.
#include "gltf_validate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "gltf_test_files.h"

namespace clusterbake {
namespace {

using testing::GltfBuilder;

// One triangle: accessors[0] = 3 float positions (bufferViews[0], 36 bytes),
// accessors[1] = 3 u16 indices (bufferViews[1], 6 bytes); buffers[0] is 42 bytes.
GltfBuilder one_triangle(std::vector<Vec3f> positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}},
                         std::vector<uint32_t> indices = {0, 1, 2},
                         int index_type = testing::kGltfUnsignedShort) {
    GltfBuilder b;
    const int pos = b.add_positions(positions);
    const int idx = b.add_indices(indices, index_type);
    const int mesh = b.add_mesh(pos, idx);
    b.set_scene({b.add_node({{"mesh", mesh}})});
    return b;
}

// Parses with tinygltf (must succeed) and validates.
Status validate(const GltfBuilder& b) {
    tinygltf::TinyGLTF loader;
    tinygltf::Model model;
    std::string err, warn;
    const std::string text = b.gltf_text();
    const bool parsed = loader.LoadASCIIFromString(&model, &err, &warn, text.c_str(),
                                                   unsigned(text.size()), "");
    EXPECT_TRUE(parsed) << err;
    if (!parsed) return {StatusCode::kInternal, "tinygltf refused the test file: " + err};
    std::vector<std::string> warnings;
    return gltf::validate_model(model, gltf::ValidateOptions{}, &warnings);
}

void expect_invalid(const Status& s, const std::string& message) {
    EXPECT_EQ(s.code(), StatusCode::kInvalidInput) << s.to_string();
    EXPECT_EQ(s.message(), message);
}

TEST(GltfValidate, ValidFilePasses) {
    const Status s = validate(one_triangle());
    EXPECT_TRUE(s.is_ok()) << s.to_string();
}

TEST(GltfValidate, IndexOutOfRange) {
    expect_invalid(validate(one_triangle({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {0, 1, 9001})),
                   "meshes[0].primitives[0].indices: index 9001 >= vertex count 3");
}

TEST(GltfValidate, AccessorPastBufferView) {
    GltfBuilder b = one_triangle();
    b.doc["accessors"][0]["count"] = 100;  // 100 x 12 bytes in a 36-byte view
    expect_invalid(validate(b), "accessors[0]: byte range [0, 1200) exceeds bufferViews[0] length 36");
}

TEST(GltfValidate, StrideCountsInTheByteRange) {
    GltfBuilder b = one_triangle();
    b.doc["bufferViews"][0]["byteStride"] = 16;  // last element starts at 32, ends at 44
    expect_invalid(validate(b), "accessors[0]: byte range [0, 44) exceeds bufferViews[0] length 36");
}

TEST(GltfValidate, AccessorOffsetOverflowIsCaught) {
    GltfBuilder b = one_triangle();
    b.doc["accessors"][0]["byteOffset"] = std::numeric_limits<uint64_t>::max() - 4;
    const Status s = validate(b);
    EXPECT_EQ(s.code(), StatusCode::kInvalidInput);
    EXPECT_NE(s.message().find("accessors[0]: "), std::string::npos) << s.message();
}

TEST(GltfValidate, StrideBelowElementSize) {
    GltfBuilder b = one_triangle();
    b.doc["bufferViews"][0]["byteStride"] = 8;
    expect_invalid(validate(b), "accessors[0]: bufferViews[0].byteStride 8 < element size 12");
}

TEST(GltfValidate, BufferViewPastBuffer) {
    GltfBuilder b = one_triangle();
    b.doc["bufferViews"][1]["byteLength"] = 1000;
    expect_invalid(validate(b), "bufferViews[1]: byte range [36, 1036) exceeds buffers[0] length 42");
}

TEST(GltfValidate, MissingBuffer) {
    GltfBuilder b = one_triangle();
    b.doc["bufferViews"][0]["buffer"] = 3;
    expect_invalid(validate(b), "bufferViews[0].buffer: buffer 3 does not exist (1 buffers)");
}

TEST(GltfValidate, PositionComponentTypeMustBeFloatOrQuantized) {
    GltfBuilder b = one_triangle();
    b.doc["accessors"][0]["componentType"] = testing::kGltfUnsignedInt;  // same size as float
    expect_invalid(validate(b),
                   "meshes[0].primitives[0].attributes.POSITION: accessors[0] has component type "
                   "5125 (UNSIGNED_INT), expected FLOAT or a KHR_mesh_quantization type");
}

TEST(GltfValidate, PositionMustBeVec3) {
    GltfBuilder b = one_triangle();
    b.doc["accessors"][0]["type"] = "VEC2";
    expect_invalid(validate(b), "meshes[0].primitives[0].attributes.POSITION: accessors[0] has "
                                "type VEC2, expected VEC3");
}

TEST(GltfValidate, IndicesMustBeUnsignedScalars) {
    GltfBuilder b = one_triangle({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {0, 1, 2},
                                 testing::kGltfUnsignedInt);
    b.doc["accessors"][1]["componentType"] = testing::kGltfFloat;
    expect_invalid(validate(b),
                   "meshes[0].primitives[0].indices: accessors[1] has component type 5126 "
                   "(FLOAT), expected UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
}

TEST(GltfValidate, UnknownComponentType) {
    GltfBuilder b = one_triangle({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {0, 1, 2},
                                 testing::kGltfUnsignedInt);
    b.doc["accessors"][1]["componentType"] = 5124;  // INT: not allowed in glTF 2.0
    expect_invalid(validate(b),
                   "accessors[1].componentType: 5124 (INT) is not a glTF 2.0 component type");
}

TEST(GltfValidate, NanPosition) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    expect_invalid(validate(one_triangle({{0, 0, 0}, {1, 0, 0}, {nan, 1, 0}})),
                   "meshes[0].primitives[0].attributes.POSITION: vertex 2 is not finite "
                   "(nan, 1, 0)");
}

TEST(GltfValidate, NodeCycle) {
    GltfBuilder b = one_triangle();
    b.add_node({{"children", {2}}});  // nodes[1] -> nodes[2] -> nodes[1]
    b.add_node({{"children", {1}}});
    expect_invalid(validate(b), "nodes[1]: cycle in the node graph nodes[1] -> nodes[2] -> nodes[1]");
}

TEST(GltfValidate, SelfCycle) {
    GltfBuilder b = one_triangle();
    b.doc["nodes"][0]["children"] = {0};
    expect_invalid(validate(b), "nodes[0].children[0]: node 0 is its own child (cycle)");
}

TEST(GltfValidate, NodeWithTwoParents) {
    GltfBuilder b = one_triangle();
    const int shared = b.add_node({{"mesh", 0}});
    const int a = b.add_node({{"children", {shared}}});
    const int c = b.add_node({{"children", {shared}}});
    b.set_scene({a, c});
    expect_invalid(validate(b), "nodes[3].children[0]: node 1 already has parent nodes[2]");
}

TEST(GltfValidate, SceneRootMustBeParentless) {
    GltfBuilder b = one_triangle();
    const int parent = b.add_node({{"children", {0}}});
    b.set_scene({parent, 0});
    expect_invalid(validate(b), "scenes[0].nodes[1]: node 0 is a child of nodes[1], not a root");
}

TEST(GltfValidate, ReferencesInRange) {
    {
        GltfBuilder b = one_triangle();
        b.doc["meshes"][0]["primitives"][0]["material"] = 4;
        expect_invalid(validate(b),
                       "meshes[0].primitives[0].material: material 4 does not exist (0 materials)");
    }
    {
        GltfBuilder b = one_triangle();
        b.doc["nodes"][0]["mesh"] = 7;
        expect_invalid(validate(b), "nodes[0].mesh: mesh 7 does not exist (1 meshes)");
    }
    {
        GltfBuilder b = one_triangle();
        b.doc["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = 9;
        expect_invalid(validate(b), "meshes[0].primitives[0].attributes.NORMAL: accessor 9 does "
                                    "not exist (2 accessors)");
    }
    {
        GltfBuilder b = one_triangle();
        b.doc["nodes"][0]["children"] = {5};
        expect_invalid(validate(b), "nodes[0].children[0]: node 5 does not exist (1 nodes)");
    }
    {
        GltfBuilder b = one_triangle();
        b.doc["materials"] = {{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 2}}}}}}};
        expect_invalid(validate(b), "materials[0].pbrMetallicRoughness.baseColorTexture.index: "
                                    "texture 2 does not exist (0 textures)");
    }
}

TEST(GltfValidate, SparseIndicesInRange) {
    GltfBuilder b = one_triangle();
    const std::vector<uint8_t> sparse_index = {7, 0, 0, 0};  // u16 index 7 (+ padding)
    const int iv = b.add_view(sparse_index);
    const std::vector<uint8_t> value(12, 0);
    const int vv = b.add_view(value);
    b.doc["accessors"][0]["sparse"] = {
        {"count", 1},
        {"indices", {{"bufferView", iv}, {"componentType", testing::kGltfUnsignedShort}}},
        {"values", {{"bufferView", vv}}}};
    expect_invalid(validate(b), "accessors[0].sparse.indices: index 7 >= accessor count 3");
}

TEST(GltfValidate, UnbackedAccessorIsCapped) {
    GltfBuilder b = one_triangle();
    b.doc["accessors"][0].erase("bufferView");
    b.doc["accessors"][0]["count"] = uint64_t(1) << 40;
    const Status s = validate(b);
    EXPECT_EQ(s.code(), StatusCode::kTooLarge) << s.to_string();
    EXPECT_EQ(s.message().rfind("accessors[0]: ", 0), 0u) << s.message();
}

TEST(GltfValidate, ElementSizes) {
    EXPECT_EQ(gltf::element_size(testing::kGltfFloat, TINYGLTF_TYPE_VEC3), 12u);
    EXPECT_EQ(gltf::element_size(testing::kGltfUnsignedByte, TINYGLTF_TYPE_VEC3), 3u);
    // Matrix columns are padded to 4 bytes (glTF 2.0 section 3.6.2.4).
    EXPECT_EQ(gltf::element_size(testing::kGltfUnsignedByte, TINYGLTF_TYPE_MAT3), 12u);
    EXPECT_EQ(gltf::element_size(testing::kGltfShort, TINYGLTF_TYPE_MAT3), 24u);
    EXPECT_EQ(gltf::element_size(testing::kGltfFloat, TINYGLTF_TYPE_MAT4), 64u);
    EXPECT_EQ(gltf::element_size(5124, TINYGLTF_TYPE_SCALAR), 0u);
}

// Validates and returns the warnings (the status must be ok).
std::vector<std::string> warnings_of(const GltfBuilder& b) {
    tinygltf::TinyGLTF loader;
    tinygltf::Model model;
    std::string err, warn;
    const std::string text = b.gltf_text();
    EXPECT_TRUE(loader.LoadASCIIFromString(&model, &err, &warn, text.c_str(),
                                           unsigned(text.size()), ""))
        << err;
    std::vector<std::string> warnings;
    const Status s = gltf::validate_model(model, gltf::ValidateOptions{}, &warnings);
    EXPECT_TRUE(s.is_ok()) << s.to_string();
    return warnings;
}

TEST(GltfValidate, ColourFactorsNoFloatHoldsAreRefused) {
    GltfBuilder b = one_triangle();
    b.doc["materials"] = {{{"emissiveFactor", {1e39, 0, 0}}}};
    expect_invalid(validate(b), "materials[0].emissiveFactor[0]: 1e+39 does not fit a float");
    b.doc["materials"] = {{{"pbrMetallicRoughness", {{"baseColorFactor", {0.5, -1e40, 0.5, 1}}}}}};
    expect_invalid(validate(b), "materials[0].pbrMetallicRoughness.baseColorFactor[1]: -1e+40 "
                                "does not fit a float");
    // Each fits, their product does not.
    b.doc["materials"] = {{{"emissiveFactor", {1, 0, 1e30}},
                           {"extensions",
                            {{"KHR_materials_emissive_strength", {{"emissiveStrength", 1e10}}}}}}};
    expect_invalid(validate(b), "materials[0].extensions.KHR_materials_emissive_strength."
                                "emissiveStrength: 1e+10 times emissiveFactor 1e+30 does not "
                                "fit a float");
}

TEST(GltfValidate, ColourFactorsOutsideTheSpecsRangeAreWarnedAbout) {
    GltfBuilder b = one_triangle();
    b.doc["materials"] = {{{"pbrMetallicRoughness", {{"baseColorFactor", {2, 0.5, -0.25, 1}}}},
                           {"emissiveFactor", {0, 3, -1}}}};
    const std::vector<std::string> w = warnings_of(b);
    const std::vector<std::string> expected = {
        "materials[0].pbrMetallicRoughness.baseColorFactor[0]: 2 is outside [0, 1]; the "
        "reflectance is clamped into it",
        "materials[0].emissiveFactor[1]: 3 is above 1 (KHR_materials_emissive_strength is the "
        "way to brighter emission); used as given",
        "materials[0].pbrMetallicRoughness.baseColorFactor[2]: -0.25 is outside [0, 1]; the "
        "reflectance is clamped into it",
        "materials[0].emissiveFactor[2]: -1 is below 0; taken as 0"};
    EXPECT_EQ(w, expected);
    b.doc["materials"] = {{{"pbrMetallicRoughness", {{"baseColorFactor", {1, 0.5, 0, 1}}}},
                           {"emissiveFactor", {1, 0, 0.5}}}};
    EXPECT_TRUE(warnings_of(b).empty());
}

}  // namespace
}  // namespace clusterbake
