// Accessors read from the document (gltf_export_accessors.h): the layout is checked against the
// bufferView and the merged buffer (offset, stride, count, sparse ranges), each fault located,
// since the exporter is handed the file's bytes and cannot assume the importer's checks ran.
#include "gltf_export_accessors.h"

#include <algorithm>
#include <cstring>
#include <utility>

namespace clusterbake::exporter {
namespace {

// glTF's accessor type names and tinygltf's codes for them (gltf::element_size takes those).
int type_code(const json& type) {
    static const std::pair<const char*, int> types[] = {
        {"SCALAR", TINYGLTF_TYPE_SCALAR}, {"VEC2", TINYGLTF_TYPE_VEC2},
        {"VEC3", TINYGLTF_TYPE_VEC3},     {"VEC4", TINYGLTF_TYPE_VEC4},
        {"MAT2", TINYGLTF_TYPE_MAT2},     {"MAT3", TINYGLTF_TYPE_MAT3},
        {"MAT4", TINYGLTF_TYPE_MAT4}};
    if (!type.is_string()) return 0;
    for (const auto& [name, code] : types)
        if (type.get<std::string>() == name) return code;
    return 0;
}

// Whether count elements of elem bytes at offset, stride apart, fit in length bytes.
bool elements_fit(uint64_t offset, uint64_t count, uint64_t stride, uint64_t elem,
                  uint64_t length) {
    if (offset > length || elem > length - offset) return false;
    return count == 0 || (count - 1) <= (length - offset - elem) / std::max<uint64_t>(stride, 1);
}

}  // namespace

Status AccessorReader::read(uint64_t index, size_t needed, AccessorData* out) const {
    const json& accessors = array_of(doc_, "accessors");
    const std::string loc = at("accessors", index);
    if (index >= accessors.size() || !accessors[index].is_object())
        return invalid(loc + ": does not exist");
    const json& a = accessors[index];
    uint64_t component = 0, count = 0, offset = 0;
    if (!get_index(a, "componentType", &component) ||
        gltf::component_size(int(component)) == 0)
        return invalid(loc + ".componentType: missing or not a glTF component type");
    const int code = a.contains("type") ? type_code(a["type"]) : 0;
    if (code == 0) return invalid(loc + ".type: missing or not a glTF accessor type");
    if (!get_index(a, "count", &count) || count < needed)
        return invalid(loc + ".count: missing or below the primitive's " +
                       std::to_string(needed) + " vertices");
    if (a.contains("byteOffset") && !get_index(a, "byteOffset", &offset))
        return invalid(loc + ".byteOffset: not a non-negative integer");
    out->component = int(component);
    out->type = a["type"];
    out->normalized = a.contains("normalized") && a["normalized"].is_boolean() &&
                      a["normalized"].get<bool>();
    out->components = gltf::component_count(code);
    out->element_bytes = gltf::element_size(int(component), code);
    const size_t elem = out->element_bytes;
    out->bytes.assign(needed * elem, 0);
    if (a.contains("bufferView")) {
        std::span<const uint8_t> view;
        uint64_t stride = 0;
        if (Status s = view_bytes(a["bufferView"], loc + ".bufferView", &view, &stride); !s)
            return s;
        if (stride == 0) stride = elem;
        if (stride < elem)
            return invalid(loc + ": byteStride " + std::to_string(stride) +
                           " is below the element size " + std::to_string(elem));
        if (!elements_fit(offset, count, stride, elem, view.size()))
            return invalid(loc + ": " + std::to_string(count) + " elements at offset " +
                           std::to_string(offset) + " exceed the bufferView's " +
                           std::to_string(view.size()) + " bytes");
        for (size_t i = 0; i < needed; ++i)
            std::memcpy(out->bytes.data() + i * elem, view.data() + offset + i * stride, elem);
    }
    if (a.contains("sparse")) return read_sparse(a["sparse"], loc + ".sparse", count, out);
    return Status::ok();
}

Status AccessorReader::view_bytes(const json& index, const std::string& loc,
                                  std::span<const uint8_t>* out, uint64_t* stride) const {
    const json& views = array_of(doc_, "bufferViews");
    uint64_t v = 0, offset = 0, length = 0;
    if (!to_index(index, &v)) return invalid(loc + ": not an index");
    if (v >= views.size() || !views[v].is_object())
        return invalid(loc + ": bufferViews[" + std::to_string(v) + "] does not exist");
    const json& view = views[v];
    // merge_buffers made every view's byteOffset absolute in the one buffer.
    if (!get_index(view, "byteOffset", &offset) || !get_index(view, "byteLength", &length) ||
        offset > bin_.size() || length > bin_.size() - offset)
        return invalid(at("bufferViews", v) + ": byte range outside the buffer");
    *stride = 0;
    if (view.contains("byteStride") && !get_index(view, "byteStride", stride))
        return invalid(at("bufferViews", v) + ".byteStride: not a non-negative integer");
    *out = std::span<const uint8_t>(bin_).subspan(size_t(offset), size_t(length));
    return Status::ok();
}

Status AccessorReader::read_sparse(const json& sparse, const std::string& loc, uint64_t count,
                                   AccessorData* out) const {
    uint64_t n = 0, index_type = 0, index_offset = 0, value_offset = 0;
    if (!get_index(sparse, "count", &n) || n > count)
        return invalid(loc + ".count: missing or over the accessor's count");
    if (n == 0) return Status::ok();
    const json* indices = sparse.contains("indices") ? &sparse["indices"] : nullptr;
    const json* values = sparse.contains("values") ? &sparse["values"] : nullptr;
    if (!indices || !values || !indices->is_object() || !values->is_object() ||
        !indices->contains("bufferView") || !values->contains("bufferView"))
        return invalid(loc + ": indices or values missing");
    if (!get_index(*indices, "componentType", &index_type) ||
        (index_type != 5121 && index_type != kUnsignedShort && index_type != kUnsignedInt))
        return invalid(loc + ".indices.componentType: not an unsigned integer type");
    if ((indices->contains("byteOffset") &&
         !get_index(*indices, "byteOffset", &index_offset)) ||
        (values->contains("byteOffset") && !get_index(*values, "byteOffset", &value_offset)))
        return invalid(loc + ": byteOffset not a non-negative integer");
    std::span<const uint8_t> iv, vv;
    uint64_t unused = 0;
    if (Status s = view_bytes((*indices)["bufferView"], loc + ".indices.bufferView", &iv,
                              &unused);
        !s)
        return s;
    if (Status s = view_bytes((*values)["bufferView"], loc + ".values.bufferView", &vv,
                              &unused);
        !s)
        return s;
    const size_t isize = gltf::component_size(int(index_type)), elem = out->element_bytes;
    if (!elements_fit(index_offset, n, isize, isize, iv.size()) ||
        !elements_fit(value_offset, n, elem, elem, vv.size()))
        return invalid(loc + ": indices or values exceed their bufferView");
    const size_t needed = out->bytes.size() / elem;
    for (size_t k = 0; k < n; ++k) {
        const uint32_t i =
            gltf::load_index(iv.data() + index_offset + k * isize, int(index_type));
        if (i >= count)
            return invalid(loc + ".indices: index " + std::to_string(i) +
                           " >= accessor count " + std::to_string(count));
        if (i < needed)
            std::memcpy(out->bytes.data() + i * elem, vv.data() + value_offset + k * elem,
                        elem);
    }
    return Status::ok();
}

}  // namespace clusterbake::exporter
