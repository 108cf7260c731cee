// Internal to the bake exporter (gltf_export.h): new accessors appended to the document, each
// over its own new bufferView at the end of the one GLB buffer, and the COLOR_0 values. Appending
// renumbers nothing, so every index the file already holds stays valid.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "clusterbake/vec.h"
#include "gltf_export_document.h"

namespace clusterbake::exporter {

class AttributeWriter {
public:
    AttributeWriter(json& doc, std::vector<uint8_t>& bin) : doc_(doc), bin_(bin) {}

    // FLOAT VEC3, tightly packed. Returns the accessor index.
    size_t add_float3(const std::vector<Vec3f>& v);

    // UNSIGNED_SHORT normalized VEC3 with byteStride 8: vertex attribute elements must start
    // 4-byte aligned (glTF 2.0 section 3.6.2.4), a 6-byte element needs 2 bytes of padding.
    size_t add_unorm16x3(const std::vector<Vec3f>& v);

    // FLOAT of `type` (components floats an element), tightly packed (always 4-byte aligned).
    size_t add_floats(const std::vector<float>& data, const char* type, size_t components);

    // Elements of any layout, copied as they are; the stride pads them to 4 bytes.
    size_t add_elements(const std::vector<uint8_t>& elements, size_t element_bytes,
                        int component, const std::string& type, bool normalized);

    // Triangle indices: UNSIGNED_SHORT when every index is below 65535 (the largest value of
    // a type is not allowed, glTF 2.0 section 3.7.2.1), else UNSIGNED_INT.
    size_t add_indices(const std::vector<uint32_t>& indices, size_t vertex_count);

    static uint16_t encode_unorm16(float v);

private:
    size_t add_view(const void* data, size_t bytes, int stride, int target);
    size_t add_accessor(size_t view, int component, bool normalized, size_t count,
                        const std::string& type);

    json& doc_;
    std::vector<uint8_t>& bin_;
};

// COLOR_0 = clamp(exposure * Q / pi, 0, 1) per channel (DESIGN.md 3).
std::vector<Vec3f> color_values(const std::vector<Vec3f>& q, float exposure);

}  // namespace clusterbake::exporter
