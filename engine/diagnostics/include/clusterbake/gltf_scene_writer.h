// Writes a Scene (e.g. one from scene_generators.h) as a self-contained glTF 2.0 binary (.glb),
// so generated scenes can be baked through the same import path as uploads, shown in any glTF
// viewer, and handed to other tools. This is not the bake exporter (gltf_export.h), which adds
// results to the user's original file; here the Scene itself is the source of truth.
//
// Layout of the file:
//   - one node per object (Scene::objects, or per distinct Scene::object id when objects do not
//     name it), named after the object, with identity transform (the Scene is in world space);
//   - one mesh per node, named after the object, with one triangle primitive per material used by
//     the object's triangles (glTF has one material per primitive), in order of first use;
//   - POSITION (float VEC3, with exact min/max), NORMAL (the flat triangle normal), and u32
//     indices; corners are shared within a primitive where position and normal coincide exactly;
//   - materials: baseColorFactor = (reflectance, 1), metallic 0, roughness 1, doubleSided, name;
//     emission Le is split into emissiveFactor = Le / max(Le) and KHR_materials_emissive_strength
//     = max(Le) when max(Le) > 1, so that e.g. Le = (17, 12, 4) survives a round trip;
//   - Scene::camera as a perspective camera on its own node "camera" (znear 0.01 m, no zfar);
//   - Scene::lights as KHR_lights_punctual lights on nodes named after them.
// Everything is little-endian; float values are written exactly (decimal round-trips to float).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "clusterbake/scene.h"
#include "clusterbake/status.h"

namespace clusterbake {

// The .glb bytes. kInvalidInput (with the triangle's index) when a triangle names a material
// that does not exist or a corner is not finite.
Expected<std::vector<uint8_t>> scene_to_glb(const Scene& scene);

// Writes scene_to_glb(scene) to path atomically (temporary file, fsync, rename). The failure's
// message names the path.
Status write_scene_glb(const Scene& scene, const std::string& path);

}  // namespace clusterbake
