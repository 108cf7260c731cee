#include "gltf_validate.h"

#include <bit>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <sstream>
#include <utility>

namespace clusterbake::gltf {

// Every decoder below memcpy's little-endian glTF data straight into host integers and floats.
static_assert(std::endian::native == std::endian::little, "glTF decoding assumes little endian");

size_t component_size(int component_type) {
    switch (component_type) {
        case TINYGLTF_COMPONENT_TYPE_BYTE:
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
        case TINYGLTF_COMPONENT_TYPE_SHORT:
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
        case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
        default: return 0;  // INT and DOUBLE are not glTF 2.0 component types
    }
}

size_t component_count(int type) {
    switch (type) {
        case TINYGLTF_TYPE_SCALAR: return 1;
        case TINYGLTF_TYPE_VEC2: return 2;
        case TINYGLTF_TYPE_VEC3: return 3;
        case TINYGLTF_TYPE_VEC4: return 4;
        case TINYGLTF_TYPE_MAT2: return 4;
        case TINYGLTF_TYPE_MAT3: return 9;
        case TINYGLTF_TYPE_MAT4: return 16;
        default: return 0;
    }
}

size_t element_size(int component_type, int type) {
    const size_t c = component_size(component_type);
    const size_t n = component_count(type);
    if (c == 0 || n == 0) return 0;
    // glTF 2.0 section 3.6.2.4: matrix columns start on 4-byte boundaries.
    size_t columns = 0;
    if (type == TINYGLTF_TYPE_MAT2) columns = 2;
    if (type == TINYGLTF_TYPE_MAT3) columns = 3;
    if (type == TINYGLTF_TYPE_MAT4) columns = 4;
    if (columns == 0) return c * n;
    const size_t column_bytes = (columns * c + 3) / 4 * 4;
    return columns * column_bytes;
}

const char* component_type_name(int component_type) {
    switch (component_type) {
        case TINYGLTF_COMPONENT_TYPE_BYTE: return "BYTE";
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return "UNSIGNED_BYTE";
        case TINYGLTF_COMPONENT_TYPE_SHORT: return "SHORT";
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return "UNSIGNED_SHORT";
        case TINYGLTF_COMPONENT_TYPE_INT: return "INT";
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return "UNSIGNED_INT";
        case TINYGLTF_COMPONENT_TYPE_FLOAT: return "FLOAT";
        case TINYGLTF_COMPONENT_TYPE_DOUBLE: return "DOUBLE";
        default: return "unknown";
    }
}

namespace {

const char* type_name(int type) {
    switch (type) {
        case TINYGLTF_TYPE_SCALAR: return "SCALAR";
        case TINYGLTF_TYPE_VEC2: return "VEC2";
        case TINYGLTF_TYPE_VEC3: return "VEC3";
        case TINYGLTF_TYPE_VEC4: return "VEC4";
        case TINYGLTF_TYPE_MAT2: return "MAT2";
        case TINYGLTF_TYPE_MAT3: return "MAT3";
        case TINYGLTF_TYPE_MAT4: return "MAT4";
        default: return "unknown";
    }
}

std::string str(size_t v) { return std::to_string(v); }
std::string str(int v) { return std::to_string(v); }
std::string str(double v) {
    std::ostringstream out;
    out << v;
    return out.str();
}
std::string str(Vec3f v) {
    std::ostringstream out;
    out << v;
    return out.str();
}

// A reference `index` into an array of `size` elements called `what` ("accessor", ...).
bool in_range(int index, size_t size) { return index >= 0 && size_t(index) < size; }

// end = offset + length, false on overflow.
bool add_overflows(uint64_t a, uint64_t b, uint64_t* sum) {
    return __builtin_add_overflow(a, b, sum);
}
bool mul_overflows(uint64_t a, uint64_t b, uint64_t* product) {
    return __builtin_mul_overflow(a, b, product);
}

// The bytes [begin, end) an accessor (or a sparse section) occupies inside its buffer view.
// False on arithmetic overflow, which the caller reports as out of range.
bool accessor_byte_range(uint64_t offset, uint64_t count, uint64_t stride, uint64_t elem,
                         uint64_t* end) {
    if (count == 0) {
        *end = offset;
        return true;
    }
    uint64_t span = 0;
    if (mul_overflows(stride, count - 1, &span)) return false;
    if (add_overflows(span, elem, &span)) return false;
    return !add_overflows(offset, span, end);
}

bool all_finite(const std::vector<double>& values) {
    for (double v : values)
        if (!std::isfinite(v)) return false;
    return true;
}

// Effective stride of an accessor in a validated view: byteStride, or tightly packed.
size_t accessor_stride(const tinygltf::Model& model, const tinygltf::Accessor& accessor) {
    const size_t elem = element_size(accessor.componentType, accessor.type);
    if (accessor.bufferView < 0) return elem;
    const size_t stride = model.bufferViews[size_t(accessor.bufferView)].byteStride;
    return stride != 0 ? stride : elem;
}

// Start of an accessor's bytes in its buffer, or nullptr for an unbacked (zero) accessor.
const unsigned char* accessor_data(const tinygltf::Model& model,
                                   const tinygltf::Accessor& accessor) {
    if (accessor.bufferView < 0) return nullptr;
    const tinygltf::BufferView& view = model.bufferViews[size_t(accessor.bufferView)];
    const tinygltf::Buffer& buffer = model.buffers[size_t(view.buffer)];
    return buffer.data.data() + view.byteOffset + accessor.byteOffset;
}

const unsigned char* view_data(const tinygltf::Model& model, int view_index, size_t offset) {
    const tinygltf::BufferView& view = model.bufferViews[size_t(view_index)];
    return model.buffers[size_t(view.buffer)].data.data() + view.byteOffset + offset;
}

template <typename T>
T load(const unsigned char* p) {
    T v;
    std::memcpy(&v, p, sizeof(T));
    return v;
}

}  // namespace

uint32_t load_index(const unsigned char* p, int component_type) {
    switch (component_type) {
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return *p;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return load<uint16_t>(p);
        default: return load<uint32_t>(p);
    }
}

// One component as float; glTF 2.0 section 3.11 gives the normalized integer conversions.
float load_component(const unsigned char* p, int component_type, bool normalized) {
    switch (component_type) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: return load<float>(p);
        case TINYGLTF_COMPONENT_TYPE_BYTE: {
            const float v = float(load<int8_t>(p));
            return normalized ? std::fmax(v / 127.0f, -1.0f) : v;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
            const float v = float(*p);
            return normalized ? v / 255.0f : v;
        }
        case TINYGLTF_COMPONENT_TYPE_SHORT: {
            const float v = float(load<int16_t>(p));
            return normalized ? std::fmax(v / 32767.0f, -1.0f) : v;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            const float v = float(load<uint16_t>(p));
            return normalized ? v / 65535.0f : v;
        }
        default: return float(load<uint32_t>(p));
    }
}

namespace {

Vec3f load_vec3(const unsigned char* p, int component_type, bool normalized) {
    const size_t c = component_size(component_type);
    return {load_component(p, component_type, normalized),
            load_component(p + c, component_type, normalized),
            load_component(p + 2 * c, component_type, normalized)};
}

bool is_position_component_type(int t) {
    return t == TINYGLTF_COMPONENT_TYPE_FLOAT || t == TINYGLTF_COMPONENT_TYPE_BYTE ||
           t == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE || t == TINYGLTF_COMPONENT_TYPE_SHORT ||
           t == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
}

bool is_index_component_type(int t) {
    return t == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
           t == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
           t == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
}

class Validator {
public:
    Validator(const tinygltf::Model& model, const ValidateOptions& options,
              std::vector<std::string>* warnings)
        : m_(model), options_(options), warnings_(warnings) {}

    Status run() {
        Status s = buffers_and_views();
        if (s) s = accessors();
        if (s) s = meshes();
        if (s) s = materials_and_textures();
        if (s) s = nodes();
        if (s) s = node_graph_and_scenes();
        if (s) s = lights();
        return s;
    }

private:
    static Status fail(const std::string& location, const std::string& what) {
        return {StatusCode::kInvalidInput, location + ": " + what};
    }
    void warn(const std::string& location, const std::string& what) {
        if (warnings_) warnings_->push_back(location + ": " + what);
    }
    // "accessor 9 does not exist (4 accessors)"
    static std::string missing(const char* what, int index, size_t size, const char* plural) {
        return std::string(what) + " " + str(index) + " does not exist (" + str(size) + " " +
               plural + ")";
    }

    Status buffers_and_views() {
        // Buffers need no check of their own: tinygltf sizes data from byteLength (checked
        // against the data URI, the GLB chunk or the file), and views are checked against data.
        for (size_t i = 0; i < m_.bufferViews.size(); ++i) {
            const tinygltf::BufferView& v = m_.bufferViews[i];
            const std::string loc = "bufferViews[" + str(i) + "]";
            if (!in_range(v.buffer, m_.buffers.size()))
                return fail(loc + ".buffer", missing("buffer", v.buffer, m_.buffers.size(),
                                                     "buffers"));
            const size_t size = m_.buffers[size_t(v.buffer)].data.size();
            uint64_t end = 0;
            if (add_overflows(v.byteOffset, v.byteLength, &end) || end > size)
                return fail(loc, range_text(v.byteOffset, 1, 0, v.byteLength) +
                                     " exceeds buffers[" + str(v.buffer) + "] length " +
                                     str(size));
            if (v.byteStride != 0 && (v.byteStride < 4 || v.byteStride > 252 ||
                                      v.byteStride % 4 != 0))
                return fail(loc + ".byteStride", str(v.byteStride) +
                                                     " is not a multiple of 4 in [4, 252]");
        }
        return Status::ok();
    }

    Status accessors() {
        for (size_t i = 0; i < m_.accessors.size(); ++i) {
            const tinygltf::Accessor& a = m_.accessors[i];
            const std::string loc = "accessors[" + str(i) + "]";
            const size_t elem = element_size(a.componentType, a.type);
            if (component_size(a.componentType) == 0)
                return fail(loc + ".componentType",
                            str(a.componentType) + " (" + component_type_name(a.componentType) +
                                ") is not a glTF 2.0 component type");
            if (elem == 0) return fail(loc + ".type", "unknown accessor type " + str(a.type));
            if (a.bufferView >= 0) {
                if (!in_range(a.bufferView, m_.bufferViews.size()))
                    return fail(loc + ".bufferView", missing("bufferView", a.bufferView,
                                                             m_.bufferViews.size(),
                                                             "bufferViews"));
                const tinygltf::BufferView& v = m_.bufferViews[size_t(a.bufferView)];
                if (v.byteStride != 0 && v.byteStride < elem)
                    return fail(loc, "bufferViews[" + str(a.bufferView) + "].byteStride " +
                                         str(v.byteStride) + " < element size " + str(elem));
                const size_t stride = v.byteStride != 0 ? v.byteStride : elem;
                uint64_t end = 0;
                if (!accessor_byte_range(a.byteOffset, a.count, stride, elem, &end) ||
                    end > v.byteLength)
                    return fail(loc, range_text(a.byteOffset, a.count, stride, elem) +
                                         " exceeds bufferViews[" + str(a.bufferView) +
                                         "] length " + str(v.byteLength));
            } else {
                // Zero-filled: its memory is not bounded by the input, so cap it.
                uint64_t bytes = 0;
                if (mul_overflows(a.count, elem, &bytes) || bytes > options_.max_unbacked_bytes)
                    return {StatusCode::kTooLarge,
                            loc + ": " + str(a.count) + " elements without a bufferView " +
                                "exceed the cap of " + str(options_.max_unbacked_bytes) +
                                " bytes"};
            }
            if (a.sparse.isSparse) {
                Status s = sparse(loc + ".sparse", a, elem);
                if (!s) return s;
            }
        }
        return Status::ok();
    }

    static std::string range_text(uint64_t offset, uint64_t count, uint64_t stride,
                                  uint64_t elem) {
        uint64_t end = 0;
        if (!accessor_byte_range(offset, count, stride, elem, &end))
            return "byte range of " + str(size_t(count)) + " elements at offset " +
                   str(size_t(offset)) + " (overflows)";
        return "byte range [" + str(size_t(offset)) + ", " + str(size_t(end)) + ")";
    }

    // A tightly packed section [offset, offset + count x elem) of a view (sparse indices/values).
    Status packed_section(const std::string& loc, int view, uint64_t offset, uint64_t count,
                          uint64_t elem) {
        if (!in_range(view, m_.bufferViews.size()))
            return fail(loc + ".bufferView",
                        missing("bufferView", view, m_.bufferViews.size(), "bufferViews"));
        const tinygltf::BufferView& v = m_.bufferViews[size_t(view)];
        uint64_t end = 0;
        if (!accessor_byte_range(offset, count, elem, elem, &end) || end > v.byteLength)
            return fail(loc, range_text(offset, count, elem, elem) + " exceeds bufferViews[" +
                                 str(view) + "] length " + str(v.byteLength));
        return Status::ok();
    }

    Status sparse(const std::string& loc, const tinygltf::Accessor& a, size_t elem) {
        const auto& sp = a.sparse;
        if (sp.count < 0 || size_t(sp.count) > a.count)
            return fail(loc + ".count", str(sp.count) + " is not in [0, accessor count " +
                                            str(a.count) + "]");
        if (!is_index_component_type(sp.indices.componentType))
            return fail(loc + ".indices.componentType",
                        str(sp.indices.componentType) + " (" +
                            component_type_name(sp.indices.componentType) +
                            "), expected UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
        if (sp.indices.byteOffset < 0 || sp.values.byteOffset < 0)
            return fail(loc, "negative byteOffset");
        const size_t count = size_t(sp.count);
        const size_t index_size = component_size(sp.indices.componentType);
        Status s = packed_section(loc + ".indices", sp.indices.bufferView,
                                  size_t(sp.indices.byteOffset), count, index_size);
        if (s) s = packed_section(loc + ".values", sp.values.bufferView,
                                  size_t(sp.values.byteOffset), count, elem);
        if (!s) return s;
        const unsigned char* p =
            view_data(m_, sp.indices.bufferView, size_t(sp.indices.byteOffset));
        for (size_t k = 0; k < count; ++k) {
            const uint32_t index = load_index(p + k * index_size, sp.indices.componentType);
            if (index >= a.count)
                return fail(loc + ".indices", "index " + str(size_t(index)) +
                                                  " >= accessor count " + str(a.count));
        }
        return Status::ok();
    }

    Status meshes() {
        // Accessors already content-checked, so shared accessors are decoded once.
        std::set<int> finite_positions;
        std::set<std::pair<int, size_t>> indices_checked;
        for (size_t mi = 0; mi < m_.meshes.size(); ++mi) {
            const tinygltf::Mesh& mesh = m_.meshes[mi];
            for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
                const tinygltf::Primitive& prim = mesh.primitives[pi];
                const std::string loc =
                    "meshes[" + str(mi) + "].primitives[" + str(pi) + "]";
                if (prim.mode < TINYGLTF_MODE_POINTS || prim.mode > TINYGLTF_MODE_TRIANGLE_FAN)
                    return fail(loc + ".mode", str(prim.mode) + " is not a glTF primitive mode");
                for (const auto& [name, index] : prim.attributes)
                    if (!in_range(index, m_.accessors.size()))
                        return fail(loc + ".attributes." + name,
                                    missing("accessor", index, m_.accessors.size(),
                                            "accessors"));
                if (prim.material >= 0 && !in_range(prim.material, m_.materials.size()))
                    return fail(loc + ".material", missing("material", prim.material,
                                                           m_.materials.size(), "materials"));
                const auto position = prim.attributes.find("POSITION");
                if (position == prim.attributes.end())
                    return fail(loc + ".attributes", "no POSITION attribute");
                const std::string ploc = loc + ".attributes.POSITION";
                const tinygltf::Accessor& pa = m_.accessors[size_t(position->second)];
                if (pa.type != TINYGLTF_TYPE_VEC3)
                    return fail(ploc, "accessors[" + str(position->second) + "] has type " +
                                          type_name(pa.type) + ", expected VEC3");
                if (!is_position_component_type(pa.componentType))
                    return fail(ploc, "accessors[" + str(position->second) +
                                          "] has component type " + str(pa.componentType) +
                                          " (" + component_type_name(pa.componentType) +
                                          "), expected FLOAT or a KHR_mesh_quantization type");
                if (finite_positions.insert(position->second).second) {
                    const std::vector<Vec3f> p = read_positions(m_, position->second);
                    for (size_t v = 0; v < p.size(); ++v)
                        if (!is_finite(p[v]))
                            return fail(ploc, "vertex " + str(v) + " is not finite " + str(p[v]));
                }
                if (prim.indices < 0) continue;
                const std::string iloc = loc + ".indices";
                if (!in_range(prim.indices, m_.accessors.size()))
                    return fail(iloc, missing("accessor", prim.indices, m_.accessors.size(),
                                              "accessors"));
                const tinygltf::Accessor& ia = m_.accessors[size_t(prim.indices)];
                if (ia.type != TINYGLTF_TYPE_SCALAR)
                    return fail(iloc, "accessors[" + str(prim.indices) + "] has type " +
                                          type_name(ia.type) + ", expected SCALAR");
                if (!is_index_component_type(ia.componentType))
                    return fail(iloc, "accessors[" + str(prim.indices) + "] has component type " +
                                          str(ia.componentType) + " (" +
                                          component_type_name(ia.componentType) +
                                          "), expected UNSIGNED_BYTE, UNSIGNED_SHORT or "
                                          "UNSIGNED_INT");
                if (!indices_checked.insert({prim.indices, pa.count}).second) continue;
                const std::vector<uint32_t> idx = read_indices(m_, prim.indices);
                for (uint32_t index : idx)
                    if (index >= pa.count)
                        return fail(iloc, "index " + str(size_t(index)) + " >= vertex count " +
                                              str(pa.count));
            }
        }
        return Status::ok();
    }

    Status texture_ref(const std::string& loc, int index) {
        if (index < 0) return Status::ok();  // tinygltf's "absent"
        if (!in_range(index, m_.textures.size()))
            return fail(loc + ".index", missing("texture", index, m_.textures.size(),
                                                "textures"));
        return Status::ok();
    }

    Status materials_and_textures() {
        for (size_t i = 0; i < m_.materials.size(); ++i) {
            const tinygltf::Material& mat = m_.materials[i];
            const std::string loc = "materials[" + str(i) + "]";
            const auto& pbr = mat.pbrMetallicRoughness;
            if (pbr.baseColorFactor.size() != 4)
                return fail(loc + ".pbrMetallicRoughness.baseColorFactor",
                            str(pbr.baseColorFactor.size()) + " values, expected 4");
            if (!all_finite(pbr.baseColorFactor))
                return fail(loc + ".pbrMetallicRoughness.baseColorFactor", "not finite");
            if (mat.emissiveFactor.size() != 3)
                return fail(loc + ".emissiveFactor",
                            str(mat.emissiveFactor.size()) + " values, expected 3");
            if (!all_finite(mat.emissiveFactor))
                return fail(loc + ".emissiveFactor", "not finite");
            // The spec's ranges (glTF 2.0 5.19, 5.22): beyond them a value is still used, a
            // reflectance clamped into [0, 1] (above 1 a surface would create light), a
            // negative emission as 0; one that no float holds is refused.
            for (size_t c = 0; c < 3; ++c) {
                const std::string at = "[" + str(c) + "]";
                const double b = pbr.baseColorFactor[c], e = mat.emissiveFactor[c];
                if (std::fabs(b) > FLT_MAX)
                    return fail(loc + ".pbrMetallicRoughness.baseColorFactor" + at,
                                str(b) + " does not fit a float");
                if (std::fabs(e) > FLT_MAX)
                    return fail(loc + ".emissiveFactor" + at, str(e) + " does not fit a float");
                if (b < 0.0 || b > 1.0)
                    warn(loc + ".pbrMetallicRoughness.baseColorFactor" + at,
                         str(b) + " is outside [0, 1]; the reflectance is clamped into it");
                if (e < 0.0)
                    warn(loc + ".emissiveFactor" + at, str(e) + " is below 0; taken as 0");
                else if (e > 1.0)
                    warn(loc + ".emissiveFactor" + at,
                         str(e) + " is above 1 (KHR_materials_emissive_strength is the way to "
                                  "brighter emission); used as given");
            }
            Status s = texture_ref(loc + ".pbrMetallicRoughness.baseColorTexture",
                                   pbr.baseColorTexture.index);
            if (s) s = texture_ref(loc + ".pbrMetallicRoughness.metallicRoughnessTexture",
                                   pbr.metallicRoughnessTexture.index);
            if (s) s = texture_ref(loc + ".emissiveTexture", mat.emissiveTexture.index);
            if (s) s = texture_ref(loc + ".normalTexture", mat.normalTexture.index);
            if (s) s = texture_ref(loc + ".occlusionTexture", mat.occlusionTexture.index);
            if (!s) return s;
            const auto ext = mat.extensions.find("KHR_materials_emissive_strength");
            if (ext != mat.extensions.end() && ext->second.Has("emissiveStrength")) {
                const tinygltf::Value& v = ext->second.Get("emissiveStrength");
                const std::string sloc =
                    loc + ".extensions.KHR_materials_emissive_strength.emissiveStrength";
                if (!v.IsNumber()) return fail(sloc, "not a number");
                const double strength = v.GetNumberAsDouble();
                if (!std::isfinite(strength) || strength < 0)
                    return fail(sloc, str(strength) + " is not a finite value >= 0");
                for (double e : mat.emissiveFactor)
                    if (std::fabs(e) * strength > FLT_MAX)
                        return fail(sloc, str(strength) + " times emissiveFactor " + str(e) +
                                              " does not fit a float");
            }
        }
        for (size_t i = 0; i < m_.textures.size(); ++i) {
            const int source = m_.textures[i].source;
            if (source >= 0 && !in_range(source, m_.images.size()))
                return fail("textures[" + str(i) + "].source",
                            missing("image", source, m_.images.size(), "images"));
        }
        return Status::ok();
    }

    Status transform_part(const std::string& loc, const std::vector<double>& v, size_t size) {
        if (!v.empty() && v.size() != size)
            return fail(loc, str(v.size()) + " values, expected " + str(size));
        if (!all_finite(v)) return fail(loc, "not finite");
        return Status::ok();
    }

    Status nodes() {
        for (size_t i = 0; i < m_.nodes.size(); ++i) {
            const tinygltf::Node& n = m_.nodes[i];
            const std::string loc = "nodes[" + str(i) + "]";
            if (n.mesh >= 0 && !in_range(n.mesh, m_.meshes.size()))
                return fail(loc + ".mesh", missing("mesh", n.mesh, m_.meshes.size(), "meshes"));
            if (n.camera >= 0 && !in_range(n.camera, m_.cameras.size()))
                return fail(loc + ".camera",
                            missing("camera", n.camera, m_.cameras.size(), "cameras"));
            Status s = transform_part(loc + ".matrix", n.matrix, 16);
            if (s) s = transform_part(loc + ".translation", n.translation, 3);
            if (s) s = transform_part(loc + ".rotation", n.rotation, 4);
            if (s) s = transform_part(loc + ".scale", n.scale, 3);
            if (!s) return s;
            const auto ext = n.extensions.find("KHR_lights_punctual");
            if (ext != n.extensions.end()) {
                const std::string lloc = loc + ".extensions.KHR_lights_punctual.light";
                const tinygltf::Value& v = ext->second.Get("light");
                if (!v.IsNumber()) return fail(lloc, "missing or not a number");
                const double light = v.GetNumberAsDouble();
                if (!(light >= 0 && light < double(m_.lights.size())) ||
                    light != std::floor(light))
                    return fail(lloc, "light " + str(light) + " does not exist (" +
                                          str(m_.lights.size()) + " lights)");
            }
        }
        return Status::ok();
    }

    Status node_graph_and_scenes() {
        const size_t n = m_.nodes.size();
        std::vector<int> parent(n, -1);
        for (size_t i = 0; i < n; ++i) {
            const auto& children = m_.nodes[i].children;
            for (size_t j = 0; j < children.size(); ++j) {
                const int c = children[j];
                const std::string loc = "nodes[" + str(i) + "].children[" + str(j) + "]";
                if (!in_range(c, n)) return fail(loc, missing("node", c, n, "nodes"));
                if (size_t(c) == i)
                    return fail(loc, "node " + str(c) + " is its own child (cycle)");
                // A second parent would instance the subtree twice (or close a cycle);
                // glTF 2.0 requires the node hierarchy to be a set of disjoint trees.
                if (parent[size_t(c)] != -1)
                    return fail(loc, "node " + str(c) + " already has parent nodes[" +
                                         str(parent[size_t(c)]) + "]");
                parent[size_t(c)] = int(i);
            }
        }
        // With at most one parent each, a cycle is a loop of parent links: walk up from every
        // node, marking the current path (1) and finished nodes (2). O(nodes), no recursion.
        std::vector<uint8_t> state(n, 0);
        std::vector<int> path;
        for (size_t start = 0; start < n; ++start) {
            path.clear();
            int x = int(start);
            while (x != -1 && state[size_t(x)] == 0) {
                state[size_t(x)] = 1;
                path.push_back(x);
                x = parent[size_t(x)];
            }
            if (x != -1 && state[size_t(x)] == 1) {
                // path = [start, parent(start), ..., x, parent(x), ...]: the cycle is the part
                // from x on; listed parent to child it reads x -> (last) -> ... -> x.
                std::string cycle = "nodes[" + str(x) + "]";
                size_t k = path.size();
                while (k > 0 && path[k - 1] != x) {
                    cycle += " -> nodes[" + str(path[k - 1]) + "]";
                    --k;
                }
                cycle += " -> nodes[" + str(x) + "]";
                return fail("nodes[" + str(x) + "]", "cycle in the node graph " + cycle);
            }
            for (int p : path) state[size_t(p)] = 2;
        }
        if (m_.defaultScene < -1 ||
            (m_.defaultScene >= 0 && !in_range(m_.defaultScene, m_.scenes.size())))
            return fail("scene", missing("scene", m_.defaultScene, m_.scenes.size(), "scenes"));
        for (size_t s = 0; s < m_.scenes.size(); ++s) {
            const auto& roots = m_.scenes[s].nodes;
            std::set<int> seen;
            for (size_t k = 0; k < roots.size(); ++k) {
                const int r = roots[k];
                const std::string loc = "scenes[" + str(s) + "].nodes[" + str(k) + "]";
                if (!in_range(r, n)) return fail(loc, missing("node", r, n, "nodes"));
                if (parent[size_t(r)] != -1)
                    return fail(loc, "node " + str(r) + " is a child of nodes[" +
                                         str(parent[size_t(r)]) + "], not a root");
                if (!seen.insert(r).second)
                    return fail(loc, "node " + str(r) + " is listed twice");
            }
        }
        return Status::ok();
    }

    Status lights() {
        for (size_t i = 0; i < m_.lights.size(); ++i) {
            const tinygltf::Light& l = m_.lights[i];
            const std::string loc = "extensions.KHR_lights_punctual.lights[" + str(i) + "]";
            if (l.type != "point" && l.type != "spot" && l.type != "directional")
                return fail(loc + ".type", "\"" + l.type + "\" is not point, spot or directional");
            if (!l.color.empty() && l.color.size() != 3)
                return fail(loc + ".color", str(l.color.size()) + " values, expected 3");
            if (!all_finite(l.color) || !std::isfinite(l.intensity) || !std::isfinite(l.range) ||
                !std::isfinite(l.spot.innerConeAngle) || !std::isfinite(l.spot.outerConeAngle))
                return fail(loc, "not finite");
        }
        return Status::ok();
    }

    const tinygltf::Model& m_;
    const ValidateOptions& options_;
    std::vector<std::string>* warnings_;
};

// Overwrites the sparse elements of a decoded accessor; `set(i, p)` stores element i from the
// bytes at p (values use the accessor's own component type).
template <typename Set>
void apply_sparse(const tinygltf::Model& model, const tinygltf::Accessor& a, size_t elem,
                  Set set) {
    if (!a.sparse.isSparse || a.sparse.count <= 0) return;
    const auto& sp = a.sparse;
    const unsigned char* indices = view_data(model, sp.indices.bufferView,
                                             size_t(sp.indices.byteOffset));
    const unsigned char* values = view_data(model, sp.values.bufferView,
                                            size_t(sp.values.byteOffset));
    const size_t index_size = component_size(sp.indices.componentType);
    for (size_t k = 0; k < size_t(sp.count); ++k) {
        const uint32_t i = load_index(indices + k * index_size, sp.indices.componentType);
        if (i < a.count) set(i, values + k * elem);
    }
}

}  // namespace

Status validate_model(const tinygltf::Model& model, const ValidateOptions& options,
                      std::vector<std::string>* warnings) {
    return Validator(model, options, warnings).run();
}

std::vector<Vec3f> read_positions(const tinygltf::Model& model, int accessor_index) {
    const tinygltf::Accessor& a = model.accessors[size_t(accessor_index)];
    std::vector<Vec3f> out(a.count, Vec3f{});
    const unsigned char* base = accessor_data(model, a);
    const size_t stride = accessor_stride(model, a);
    if (base != nullptr)
        for (size_t i = 0; i < a.count; ++i)
            out[i] = load_vec3(base + i * stride, a.componentType, a.normalized);
    apply_sparse(model, a, element_size(a.componentType, a.type),
                 [&](uint32_t i, const unsigned char* p) {
                     out[i] = load_vec3(p, a.componentType, a.normalized);
                 });
    return out;
}

std::vector<uint32_t> read_indices(const tinygltf::Model& model, int accessor_index) {
    const tinygltf::Accessor& a = model.accessors[size_t(accessor_index)];
    std::vector<uint32_t> out(a.count, 0u);
    const unsigned char* base = accessor_data(model, a);
    const size_t stride = accessor_stride(model, a);
    if (base != nullptr) {
        // The common tightly packed cases as plain copies; the gas station is all u32.
        if (a.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT && stride == 4) {
            if (a.count > 0)
                std::memcpy(out.data(), base, a.count * 4);
        } else {
            for (size_t i = 0; i < a.count; ++i)
                out[i] = load_index(base + i * stride, a.componentType);
        }
    }
    apply_sparse(model, a, element_size(a.componentType, a.type),
                 [&](uint32_t i, const unsigned char* p) {
                     out[i] = load_index(p, a.componentType);
                 });
    return out;
}

}  // namespace clusterbake::gltf
