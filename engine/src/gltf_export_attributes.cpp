// The new attributes (gltf_export_attributes.h): accessors and bufferViews appended to the
// document with their bytes appended to the GLB buffer, and COLOR_0 from the baked values.
#include "gltf_export_attributes.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <utility>

namespace clusterbake::exporter {

size_t AttributeWriter::add_float3(const std::vector<Vec3f>& v) {
    std::vector<float> data(v.size() * 3);
    for (size_t i = 0; i < v.size(); ++i)
        data[i * 3] = v[i].x, data[i * 3 + 1] = v[i].y, data[i * 3 + 2] = v[i].z;
    return add_floats(data, "VEC3", 3);
}

size_t AttributeWriter::add_unorm16x3(const std::vector<Vec3f>& v) {
    std::vector<uint16_t> data(v.size() * 4, 0);
    for (size_t i = 0; i < v.size(); ++i)
        for (int c = 0; c < 3; ++c) data[i * 4 + size_t(c)] = encode_unorm16(v[i][c]);
    const size_t view = add_view(data.data(), data.size() * 2, 8, kArrayBuffer);
    return add_accessor(view, kUnsignedShort, true, v.size(), "VEC3");
}

size_t AttributeWriter::add_floats(const std::vector<float>& data, const char* type,
                                   size_t components) {
    const size_t view = add_view(data.data(), data.size() * 4, 0, kArrayBuffer);
    return add_accessor(view, kFloat, false, data.size() / components, type);
}

size_t AttributeWriter::add_elements(const std::vector<uint8_t>& elements, size_t element_bytes,
                                     int component, const std::string& type, bool normalized) {
    const size_t stride = (element_bytes + 3) / 4 * 4;
    const size_t count = elements.size() / element_bytes;
    std::vector<uint8_t> data(count * stride, 0);
    for (size_t i = 0; i < count; ++i)
        std::memcpy(data.data() + i * stride, elements.data() + i * element_bytes,
                    element_bytes);
    const size_t view = add_view(data.data(), data.size(),
                                 stride == element_bytes ? 0 : int(stride), kArrayBuffer);
    return add_accessor(view, component, normalized, count, type);
}

size_t AttributeWriter::add_indices(const std::vector<uint32_t>& indices, size_t vertex_count) {
    size_t view = 0;
    int component = kUnsignedInt;
    if (vertex_count < 65535) {
        std::vector<uint16_t> narrow(indices.begin(), indices.end());
        view = add_view(narrow.data(), narrow.size() * 2, 0, kElementArrayBuffer);
        component = kUnsignedShort;
    } else {
        view = add_view(indices.data(), indices.size() * 4, 0, kElementArrayBuffer);
    }
    return add_accessor(view, component, false, indices.size(), "SCALAR");
}

uint16_t AttributeWriter::encode_unorm16(float v) {
    // glTF 2.0 section 3.11: c = round(f * 65535); v is already in [0, 1].
    return uint16_t(std::lround(double(v) * 65535.0));
}

size_t AttributeWriter::add_view(const void* data, size_t bytes, int stride, int target) {
    align(bin_, 4);
    json view = {{"buffer", 0}, {"byteOffset", bin_.size()}, {"byteLength", bytes},
                 {"target", target}};
    if (stride) view["byteStride"] = stride;
    const size_t at = bin_.size();
    bin_.resize(at + bytes);
    if (bytes) std::memcpy(bin_.data() + at, data, bytes);  // little-endian host, as GLB
    doc_["bufferViews"].push_back(std::move(view));
    return doc_["bufferViews"].size() - 1;
}

size_t AttributeWriter::add_accessor(size_t view, int component, bool normalized, size_t count,
                                     const std::string& type) {
    json a = {{"bufferView", view}, {"componentType", component}, {"count", count},
              {"type", type}};
    if (normalized) a["normalized"] = true;
    doc_["accessors"].push_back(std::move(a));
    return doc_["accessors"].size() - 1;
}

std::vector<Vec3f> color_values(const std::vector<Vec3f>& q, float exposure) {
    // COLOR_0 = clamp(exposure * Q / pi, 0, 1) (DESIGN.md 3), in double before the one rounding.
    std::vector<Vec3f> out(q.size());
    for (size_t i = 0; i < q.size(); ++i)
        for (int c = 0; c < 3; ++c)
            out[i][c] = float(
                std::clamp(double(exposure) * double(q[i][c]) / std::numbers::pi, 0.0, 1.0));
    return out;
}

}  // namespace clusterbake::exporter
