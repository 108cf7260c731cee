// Internal to the bake exporter (gltf_export.h, "Refined geometry"): a baked primitive's
// geometry replaced by its refined object's, every attribute and morph target carried over to
// the new vertices and the triangles wound for the node's transform. New accessors are appended;
// the old ones stay in the file for their other users.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "clusterbake/refined_mesh.h"
#include "clusterbake/status.h"
#include "gltf_export_accessors.h"
#include "gltf_export_attributes.h"
#include "gltf_export_document.h"

namespace clusterbake::exporter {

// Whether the node's world transform mirrors (determinant < 0): the importer then swapped two
// corners of each triangle, and the output must swap them back, since glTF viewers decide the
// front face from the same determinant (glTF 2.0 section 3.7.4).
class MirrorTest {
public:
    explicit MirrorTest(const json& doc);

    bool mirrored(size_t node) const;

private:
    // The sign of the local transform's determinant: the matrix's, or T R S's, which is the
    // scale's (a unit quaternion rotates; the importer reads a zero one as no rotation).
    static int local_sign(const json& node);

    const json& nodes_;
    std::vector<int64_t> parent_;
};

// Replaces a primitive's geometry by a refined object's (gltf_export.h, "Refined geometry").
class RefinedGeometryWriter {
public:
    RefinedGeometryWriter(json& doc, const std::vector<uint8_t>& bin, AttributeWriter& writer)
        : doc_(doc), reader_(doc, bin), writer_(writer) {}

    Status write(json& prim, const RefinedObject& r, size_t vertex_count, bool mirrored,
                 const std::string& ploc, std::vector<std::string>* warnings);

private:
    // One attribute (or morph target delta) on the refined vertices; returns the new accessor.
    Expected<size_t> attribute(const json& value, const std::string& name, const RefinedObject& r,
                               size_t vertex_count, bool target, const std::string& loc);

    json& doc_;
    AccessorReader reader_;
    AttributeWriter& writer_;
};

}  // namespace clusterbake::exporter
