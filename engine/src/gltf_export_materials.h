// Internal to the bake exporter (gltf_export.h): the baked primitives' materials made unlit
// (KHR_materials_unlit), so viewers show baseColor x COLOR_0 instead of lighting the surface a
// second time, and single-sided where the geometry carries both sides. A material another
// primitive also uses is copied, not changed, so that one still looks as it did.
#pragma once

#include <cstddef>
#include <set>
#include <utility>

#include "clusterbake/gltf_export.h"
#include "clusterbake/status.h"
#include "gltf_export_document.h"

namespace clusterbake::exporter {

// Key of a primitive in the output document.
using PrimKey = std::pair<size_t, size_t>;  // (mesh, primitive)

// Gives every primitive in `baked` an unlit material (its own, a copy, or one shared unlit
// default for primitives without one) and counts the appended materials in the result.
Status make_baked_materials_unlit(json& doc, const std::set<PrimKey>& baked,
                                  ExportResult* result);

// Makes the materials of the primitives in `two_sided` single-sided (doubleSided removed), on
// a copy where another primitive shares one: those primitives carry each side as its own,
// oppositely wound triangles (refined_mesh.h), which viewers must cull when they face away.
Status make_materials_single_sided(json& doc, const std::set<PrimKey>& two_sided,
                                   ExportResult* result);

}  // namespace clusterbake::exporter
