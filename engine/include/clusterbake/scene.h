// The imported scene: world-space triangles in flat arrays (structure of arrays), with the
// glTF origin of each triangle so results can be written back into the original file.
// Radiometry follows DESIGN.md section 3: reflectance rho in [0,1] per RGB channel (linear),
// emitted radiance Le in glTF "nits" (emitted exitance E = pi * Le).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "clusterbake/bounds.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake {

struct Material {
    std::string name;             // glTF material name ("" when unnamed)
    Vec3f reflectance{0.8f};      // baseColorFactor x mean linear baseColorTexture texel
    Vec3f emission{0.0f};         // Le = emissiveFactor x emissive_strength x mean emissive texel
    bool double_sided = false;    // glTF doubleSided; otherwise only the CCW front side is lit
    int gltf_index = -1;          // index in the glTF materials array, -1 for the glTF default
};

// One drawn glTF primitive: a mesh primitive under one node. A mesh instanced under several
// nodes gives several objects. This is the "object" of the object-coherence statistic.
struct SceneObject {
    int node = -1;
    int mesh = -1;
    int primitive = -1;
    std::string name;             // node name, or mesh name when the node has none
    uint32_t first_triangle = 0;  // the object's triangles are [first, first + count) in Scene
    uint32_t triangle_count = 0;
};

enum class LightType { kPoint, kSpot, kDirectional };

// KHR_lights_punctual, in world space. Intensity in the extension's units (cd or lux).
struct PunctualLight {
    LightType type = LightType::kPoint;
    std::string name;
    Vec3f color{1.0f};
    float intensity = 1.0f;
    float range = 0.0f;           // 0 = infinite
    Vec3f position{};
    Vec3f direction{0, 0, -1};    // the direction the light travels (node's -Z in world space)
    float inner_cone_angle = 0.0f;
    float outer_cone_angle = 0.7853982f;
    int node = -1;
};

struct Camera {
    Vec3f eye{};
    Vec3f forward{0, 0, -1};
    Vec3f up{0, 1, 0};
    float yfov = 0.8f;            // vertical field of view, radians
    float aspect = 0.0f;          // 0 = unknown, use the image's
    int node = -1;
};

struct Scene {
    // Per triangle. Corners are in world space; mirrored nodes are already re-wound, so the
    // normal cross(p1 - p0, p2 - p0) always points to the front side.
    std::vector<Vec3f> p0, p1, p2;
    std::vector<Vec3f> normal;                  // unit geometric normal
    std::vector<float> area;                    // m^2
    std::vector<uint32_t> material;             // index into materials
    std::vector<uint32_t> object;               // index into objects
    std::vector<std::array<uint32_t, 3>> source_vertices;  // corner vertex indices in the primitive

    std::vector<Material> materials;
    std::vector<SceneObject> objects;
    std::vector<PunctualLight> lights;
    std::optional<Camera> camera;               // the first camera of the default scene, if any

    size_t triangle_count() const { return p0.size(); }
    Bounds3f triangle_bounds(size_t t) const {
        Bounds3f b;
        b.grow(p0[t]);
        b.grow(p1[t]);
        b.grow(p2[t]);
        return b;
    }
    Bounds3f bounds() const;
    std::vector<Bounds3f> all_triangle_bounds() const;
    bool has_emission() const;

    // Appends one triangle; computes its normal and area. Returns false (and adds nothing) when
    // the triangle is degenerate: non-finite corners or an area of zero or infinity in float.
    bool add_triangle(Vec3f a, Vec3f b, Vec3f c, uint32_t material_index, uint32_t object_index,
                      std::array<uint32_t, 3> source = {0, 0, 0});
};

// The sizes the engine computes correctly: a bounding-box diagonal within [kMinSceneExtent,
// kMaxSceneExtent] and every coordinate within +-kMaxSceneCoordinate, in scene units after node
// transforms. Beyond them float areas and cluster volumes over- or underflow and results drift
// before anything fails (docs/extreme_scales.md), and Embree refuses rays near 1.8e18.
constexpr double kMinSceneExtent = 1e-9;
constexpr double kMaxSceneExtent = 1e11;
constexpr double kMaxSceneCoordinate = 1e12;

// kInvalidInput, naming the extent and the supported range, when `corners` (the box of the
// scene's triangle corners, degenerate triangles included) lies outside it; ok for an empty box.
Status check_scene_extent(const Bounds3f& corners);

}  // namespace clusterbake
