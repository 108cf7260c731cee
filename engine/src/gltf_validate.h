// Our own validation of a parsed glTF model, run before flattening (DESIGN.md section 2, STYLE.md
// "parse, then validate"). tinygltf checks the JSON shape but not that an accessor's bytes lie
// inside its buffer view, that indices stay below the vertex count, or that the node graph is a
// forest; flattening relies on all of that, so every read it does is in range once this passes.
//
// Private to the engine (engine/src): it exposes tinygltf types.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <tiny_gltf.h>

#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake::gltf {

struct ValidateOptions {
    // Accessors without a bufferView are zero-filled (plus sparse values), so their size is not
    // bounded by the input: cap the bytes they would occupy (element size x count). Default: the
    // ImportOptions input cap. Over the cap -> kTooLarge.
    size_t max_unbacked_bytes = size_t(512) << 20;
};

// Checks, in this order, and stops at the first fault (kInvalidInput unless noted):
//   buffers (data size vs byteLength), bufferViews (buffer index, byte range, byteStride),
//   accessors (component type, type, bufferView index, byte range incl. stride, sparse indices and
//   values; unbacked size -> kTooLarge), meshes (mode, POSITION present and VEC3 float or a
//   KHR_mesh_quantization type, indices SCALAR unsigned, material index, every index < vertex
//   count, every position finite), materials (factor sizes and finiteness, texture indices,
//   emissive strength), textures (source), nodes (mesh, camera, light and child indices, transform
//   sizes and finiteness), scenes (node indices, default scene), and the node graph (each node has
//   at most one parent, no cycles, scene roots are parentless and listed once).
// Messages name the location: "meshes[3].primitives[0].indices: index 9001 >= vertex count 512".
// Accessor min/max are never read (real files have wrong ones). Non-fatal findings go to
// `warnings` (may be null).
Status validate_model(const tinygltf::Model& model, const ValidateOptions& options,
                      std::vector<std::string>* warnings);

// Bytes of one component (1, 2 or 4) or 0 for an unknown component type.
size_t component_size(int component_type);
// Components per element (1 for SCALAR .. 16 for MAT4) or 0 for an unknown type.
size_t component_count(int type);
// Bytes of one element, including the column padding glTF requires for 1- and 2-byte matrices.
size_t element_size(int component_type, int type);
// "UNSIGNED_SHORT" etc., for messages.
const char* component_type_name(int component_type);

// One index (UNSIGNED_BYTE, _SHORT or _INT) at p, widened; one component at p as float, with
// glTF 2.0 section 3.11's conversion when normalized. The building blocks of the decoders
// below, also used by the exporter on accessors it reads from the JSON document.
uint32_t load_index(const unsigned char* p, int component_type);
float load_component(const unsigned char* p, int component_type, bool normalized);

// Decoders for validated accessors (call only after validate_model succeeded, or after the
// accessor's layout was checked): they trust the byte ranges. Sparse substitution is applied and
// an accessor without a bufferView reads as zeros.
//
// POSITION as float, or KHR_mesh_quantization's (u)byte/(u)short, normalized or not.
std::vector<Vec3f> read_positions(const tinygltf::Model& model, int accessor);
// Indices of any unsigned component type, widened to 32 bits.
std::vector<uint32_t> read_indices(const tinygltf::Model& model, int accessor);

}  // namespace clusterbake::gltf
