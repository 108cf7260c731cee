// Internal to the bake exporter (gltf_export.h): the caller's values checked against the objects
// located in the file, for each mesh mode, before anything is written: a wrong count, a
// non-finite value or a refined vertex outside its primitive is the caller's error
// (kInvalidInput, located), never a malformed output.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "clusterbake/gltf_export.h"
#include "clusterbake/refined_mesh.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"
#include "gltf_export_document.h"

namespace clusterbake::exporter {

// `count` finite values; `of` completes the message ("... values for a primitive of N vertices").
Status check_values(const std::vector<Vec3f>& v, size_t count, const std::string& loc,
                    const char* of = "a primitive of");

// The original mode: one entry per Scene object, each baked one sized to its primitive.
Status check_all_values(const Scene& scene, const std::vector<ObjectRef>& refs,
                        const BakedVertexValues& values, const ExportOptions& options);

// The refined mode: one RefinedObject per Scene object, its values, triangles and vertices
// consistent with each other and with the primitive (source vertices, weights summing to 1).
Status check_refined(const Scene& scene, const std::vector<ObjectRef>& refs,
                     const RefinedMesh& refined, const ExportOptions& options);

}  // namespace clusterbake::exporter
