#include "clusterbake/gltf_scene_writer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#include <nlohmann/json.hpp>

#include "atomic_write.h"
#include "glb_container.h"

namespace clusterbake {

namespace {

using nlohmann::json;

constexpr int kFloat = 5126, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr int kTriangles = 4;

// Floats go through double so nlohmann prints the exact float value (shortest double repr,
// which parses back to the same float).
json vec3(Vec3f v) { return json::array({double(v.x), double(v.y), double(v.z)}); }

template <typename T>
void append_pod(std::vector<uint8_t>& out, const T* data, size_t count) {
    const size_t bytes = sizeof(T) * count;
    const size_t at = out.size();
    out.resize(at + bytes);
    if (bytes) std::memcpy(out.data() + at, data, bytes);
}

// One primitive's vertex data, corners shared where position and normal are bit-identical.
struct PrimitiveData {
    std::vector<Vec3f> positions, normals;
    std::vector<uint32_t> indices;
    Bounds3f bounds;
};

struct CornerKey {
    uint32_t bits[6];
    bool operator==(const CornerKey& o) const { return std::memcmp(bits, o.bits, 24) == 0; }
};
struct CornerHash {
    size_t operator()(const CornerKey& k) const {
        uint64_t h = 0xcbf29ce484222325ull;
        for (uint32_t b : k.bits) h = (h ^ b) * 0x100000001b3ull;
        return size_t(h ^ (h >> 29));
    }
};

PrimitiveData make_primitive(const Scene& scene, const std::vector<uint32_t>& triangles) {
    PrimitiveData p;
    std::unordered_map<CornerKey, uint32_t, CornerHash> index_of;
    index_of.reserve(triangles.size() * 2);
    p.indices.reserve(triangles.size() * 3);
    for (uint32_t t : triangles) {
        const Vec3f corners[3] = {scene.p0[t], scene.p1[t], scene.p2[t]};
        const Vec3f n = scene.normal[t];
        for (const Vec3f& c : corners) {
            CornerKey key;
            std::memcpy(key.bits, &c, 12);
            std::memcpy(key.bits + 3, &n, 12);
            auto [it, inserted] = index_of.try_emplace(key, uint32_t(p.positions.size()));
            if (inserted) {
                p.positions.push_back(c);
                p.normals.push_back(n);
                p.bounds.grow(c);
            }
            p.indices.push_back(it->second);
        }
    }
    return p;
}

// Rotation quaternion (x, y, z, w) of the orthonormal basis with columns right, up, back: the
// glTF camera looks down its local -z with +y up.
json camera_rotation(Vec3f forward, Vec3f up_hint) {
    const Vec3f back = -normalize(forward);
    Vec3f right = normalize(cross(up_hint, back));
    if (length(right) == 0) right = normalize(cross(Vec3f(0, 0, 1), back));
    if (length(right) == 0) right = Vec3f(1, 0, 0);
    const Vec3f up = cross(back, right);
    // Shepperd's method on the matrix m[row][col] with columns right, up, back.
    const double m00 = right.x, m01 = up.x, m02 = back.x;
    const double m10 = right.y, m11 = up.y, m12 = back.y;
    const double m20 = right.z, m21 = up.z, m22 = back.z;
    const double trace = m00 + m11 + m22;
    double x, y, z, w;
    if (trace > 0) {
        const double s = 2.0 * std::sqrt(trace + 1.0);
        w = 0.25 * s; x = (m21 - m12) / s; y = (m02 - m20) / s; z = (m10 - m01) / s;
    } else if (m00 > m11 && m00 > m22) {
        const double s = 2.0 * std::sqrt(1.0 + m00 - m11 - m22);
        w = (m21 - m12) / s; x = 0.25 * s; y = (m01 + m10) / s; z = (m02 + m20) / s;
    } else if (m11 > m22) {
        const double s = 2.0 * std::sqrt(1.0 + m11 - m00 - m22);
        w = (m02 - m20) / s; x = (m01 + m10) / s; y = 0.25 * s; z = (m12 + m21) / s;
    } else {
        const double s = 2.0 * std::sqrt(1.0 + m22 - m00 - m11);
        w = (m10 - m01) / s; x = (m02 + m20) / s; y = (m12 + m21) / s; z = 0.25 * s;
    }
    const double len = std::sqrt(x * x + y * y + z * z + w * w);
    return json::array({x / len, y / len, z / len, w / len});
}

// Rotation taking the node's -z axis to `direction` (for spot and directional lights).
json direction_rotation(Vec3f direction) {
    const Vec3f d = normalize(direction);
    const Vec3f hint = std::fabs(d.y) > 0.99f ? Vec3f(0, 0, 1) : Vec3f(0, 1, 0);
    return camera_rotation(d, hint);
}

}  // namespace

Expected<std::vector<uint8_t>> scene_to_glb(const Scene& scene) {
    const size_t n = scene.triangle_count();
    if (scene.p1.size() != n || scene.p2.size() != n || scene.normal.size() != n ||
        scene.material.size() != n || scene.object.size() != n)
        return Status(StatusCode::kInvalidInput, "scene: per-triangle arrays differ in length");

    // Group triangles by object id, then by material in order of first use.
    uint32_t object_ids = uint32_t(scene.objects.size());
    for (size_t t = 0; t < n; ++t) {
        if (scene.material[t] >= scene.materials.size())
            return Status(StatusCode::kInvalidInput,
                          "triangle " + std::to_string(t) + ": material " +
                              std::to_string(scene.material[t]) +
                              " >= material count " + std::to_string(scene.materials.size()));
        if (!is_finite(scene.p0[t]) || !is_finite(scene.p1[t]) || !is_finite(scene.p2[t]))
            return Status(StatusCode::kInvalidInput,
                          "triangle " + std::to_string(t) + ": corner is not finite");
        object_ids = std::max(object_ids, scene.object[t] + 1);
    }
    struct Group {
        uint32_t material;
        std::vector<uint32_t> triangles;
    };
    std::vector<std::vector<Group>> groups(object_ids);
    for (size_t t = 0; t < n; ++t) {
        std::vector<Group>& g = groups[scene.object[t]];
        auto it = std::find_if(g.begin(), g.end(),
                               [&](const Group& x) { return x.material == scene.material[t]; });
        if (it == g.end()) {
            g.push_back({scene.material[t], {}});
            it = g.end() - 1;
        }
        it->triangles.push_back(uint32_t(t));
    }

    json doc;
    doc["asset"] = {{"version", "2.0"}, {"generator", "clusterbake gltf_scene_writer"}};
    json materials = json::array();
    bool uses_emissive_strength = false;
    for (const Material& m : scene.materials) {
        json jm;
        if (!m.name.empty()) jm["name"] = m.name;
        const Vec3f rho = m.reflectance;
        jm["pbrMetallicRoughness"] = {
            {"baseColorFactor", {double(rho.x), double(rho.y), double(rho.z), 1.0}},
            {"metallicFactor", 0.0},
            {"roughnessFactor", 1.0}};
        const float peak = max_component(m.emission);
        if (peak > 0) {
            if (peak > 1) {
                // emissiveFactor is clamped to [0, 1] by the spec; the rest is the strength.
                jm["emissiveFactor"] = vec3(m.emission / peak);
                jm["extensions"]["KHR_materials_emissive_strength"] = {
                    {"emissiveStrength", double(peak)}};
                uses_emissive_strength = true;
            } else {
                jm["emissiveFactor"] = vec3(m.emission);
            }
        }
        jm["doubleSided"] = m.double_sided;
        materials.push_back(std::move(jm));
    }

    std::vector<uint8_t> bin;
    json buffer_views = json::array(), accessors = json::array(), meshes = json::array(),
         nodes = json::array();
    auto add_view = [&](size_t offset, size_t length, int target) {
        buffer_views.push_back({{"buffer", 0}, {"byteOffset", offset}, {"byteLength", length},
                                {"target", target}});
        return buffer_views.size() - 1;
    };
    for (uint32_t id = 0; id < object_ids; ++id) {
        if (groups[id].empty()) continue;
        const std::string name =
            id < scene.objects.size() && !scene.objects[id].name.empty()
                ? scene.objects[id].name
                : "object_" + std::to_string(id);
        json primitives = json::array();
        for (const Group& g : groups[id]) {
            const PrimitiveData p = make_primitive(scene, g.triangles);
            // Each primitive gets its own three views; all offsets stay 4-byte aligned because
            // every element is a multiple of 4 bytes.
            const size_t pos_view = add_view(bin.size(), p.positions.size() * 12, kArrayBuffer);
            append_pod(bin, p.positions.data(), p.positions.size());
            const size_t nrm_view = add_view(bin.size(), p.normals.size() * 12, kArrayBuffer);
            append_pod(bin, p.normals.data(), p.normals.size());
            const size_t idx_view =
                add_view(bin.size(), p.indices.size() * 4, kElementArrayBuffer);
            append_pod(bin, p.indices.data(), p.indices.size());
            accessors.push_back({{"bufferView", pos_view}, {"componentType", kFloat},
                                 {"count", p.positions.size()}, {"type", "VEC3"},
                                 {"min", vec3(p.bounds.lower)}, {"max", vec3(p.bounds.upper)}});
            const size_t pos_accessor = accessors.size() - 1;
            accessors.push_back({{"bufferView", nrm_view}, {"componentType", kFloat},
                                 {"count", p.normals.size()}, {"type", "VEC3"}});
            const size_t nrm_accessor = accessors.size() - 1;
            accessors.push_back({{"bufferView", idx_view}, {"componentType", kUnsignedInt},
                                 {"count", p.indices.size()}, {"type", "SCALAR"}});
            const size_t idx_accessor = accessors.size() - 1;
            primitives.push_back({{"attributes", {{"POSITION", pos_accessor},
                                                  {"NORMAL", nrm_accessor}}},
                                  {"indices", idx_accessor},
                                  {"material", g.material},
                                  {"mode", kTriangles}});
        }
        meshes.push_back({{"name", name}, {"primitives", std::move(primitives)}});
        nodes.push_back({{"name", name}, {"mesh", meshes.size() - 1}});
    }

    if (scene.camera) {
        const Camera& c = *scene.camera;
        json perspective = {{"yfov", double(c.yfov)}, {"znear", 0.01}};
        if (c.aspect > 0) perspective["aspectRatio"] = double(c.aspect);
        doc["cameras"] = json::array(
            {{{"name", "camera"}, {"type", "perspective"}, {"perspective", perspective}}});
        nodes.push_back({{"name", "camera"}, {"camera", 0}, {"translation", vec3(c.eye)},
                         {"rotation", camera_rotation(c.forward, c.up)}});
    }

    bool uses_lights = false;
    if (!scene.lights.empty()) {
        json lights = json::array();
        for (size_t i = 0; i < scene.lights.size(); ++i) {
            const PunctualLight& l = scene.lights[i];
            json jl = {{"color", vec3(l.color)}, {"intensity", double(l.intensity)}};
            if (!l.name.empty()) jl["name"] = l.name;
            if (l.range > 0) jl["range"] = double(l.range);
            switch (l.type) {
                case LightType::kPoint: jl["type"] = "point"; break;
                case LightType::kDirectional: jl["type"] = "directional"; break;
                case LightType::kSpot:
                    jl["type"] = "spot";
                    jl["spot"] = {{"innerConeAngle", double(l.inner_cone_angle)},
                                  {"outerConeAngle", double(l.outer_cone_angle)}};
                    break;
            }
            lights.push_back(std::move(jl));
            json node = {{"name", l.name.empty() ? "light_" + std::to_string(i) : l.name},
                         {"translation", vec3(l.position)},
                         {"extensions", {{"KHR_lights_punctual", {{"light", i}}}}}};
            if (l.type != LightType::kPoint) node["rotation"] = direction_rotation(l.direction);
            nodes.push_back(std::move(node));
        }
        doc["extensions"]["KHR_lights_punctual"] = {{"lights", std::move(lights)}};
        uses_lights = true;
    }

    json scene_nodes = json::array();
    for (size_t i = 0; i < nodes.size(); ++i) scene_nodes.push_back(i);
    doc["scene"] = 0;
    doc["scenes"] = json::array({{{"nodes", std::move(scene_nodes)}}});
    if (!nodes.empty()) doc["nodes"] = std::move(nodes);
    if (!meshes.empty()) doc["meshes"] = std::move(meshes);
    if (!materials.empty()) doc["materials"] = std::move(materials);
    if (!accessors.empty()) doc["accessors"] = std::move(accessors);
    if (!buffer_views.empty()) doc["bufferViews"] = std::move(buffer_views);
    if (!bin.empty()) doc["buffers"] = json::array({{{"byteLength", bin.size()}}});
    json used = json::array();
    if (uses_emissive_strength) used.push_back("KHR_materials_emissive_strength");
    if (uses_lights) used.push_back("KHR_lights_punctual");
    if (!used.empty()) doc["extensionsUsed"] = std::move(used);

    return detail::assemble_glb(doc.dump(), std::move(bin), "scene");
}

Status write_scene_glb(const Scene& scene, const std::string& path) {
    Expected<std::vector<uint8_t>> glb = scene_to_glb(scene);
    if (!glb) return Status(glb.status().code(), path + ": " + glb.status().message());
    return detail::write_file_atomic(path, *glb);
}

}  // namespace clusterbake
