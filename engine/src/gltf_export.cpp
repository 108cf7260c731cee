// The bake exporter (gltf_export.h). The original file's JSON is edited as a document: new
// accessors, bufferViews, meshes (instance copies) and materials are appended, a few indices
// are redirected, and nothing is renumbered, so every reference the file already holds (from
// animations, skins, extensions we do not know) stays valid.
#include "clusterbake/gltf_export.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <utility>

#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

#include "atomic_write.h"
#include "clusterbake/check.h"
#include "clusterbake/refined_mesh.h"
#include "glb_container.h"
#include "gltf_validate.h"

namespace clusterbake {
namespace {

using nlohmann::json;

constexpr int kUnsignedShort = 5123, kUnsignedInt = 5125, kFloat = 5126;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr const char* kUnlit = "KHR_materials_unlit";

Status invalid(std::string message) { return {StatusCode::kInvalidInput, std::move(message)}; }

std::string at(const char* array, size_t i) {
    return std::string(array) + "[" + std::to_string(i) + "]";
}

// doc[key] when it is an array, else an empty array (absent glTF arrays are empty).
const json& array_of(const json& doc, const char* key) {
    static const json empty = json::array();
    const auto it = doc.find(key);
    return it != doc.end() && it->is_array() ? *it : empty;
}

// A non-negative integer, or false.
bool to_index(const json& value, uint64_t* out) {
    if (value.is_number_unsigned()) {
        *out = value.get<uint64_t>();
        return true;
    }
    if (value.is_number_integer() && value.get<int64_t>() >= 0) {
        *out = uint64_t(value.get<int64_t>());
        return true;
    }
    return false;
}

// A non-negative integer property, or false.
bool get_index(const json& object, const char* key, uint64_t* out) {
    if (!object.is_object()) return false;
    const auto it = object.find(key);
    return it != object.end() && to_index(*it, out);
}

void align(std::vector<uint8_t>& bin, size_t alignment) {
    while (bin.size() % alignment) bin.push_back(0);
}

// ---- the parsed original ---------------------------------------------------------------------

struct Document {
    json doc;
    std::span<const uint8_t> glb_bin;  // the GLB BIN chunk, empty for .gltf text
    bool glb = false;
};

Expected<Document> load_document(std::span<const uint8_t> bytes, size_t max_bytes) {
    if (bytes.size() > max_bytes)
        return Status(StatusCode::kTooLarge, "input of " + std::to_string(bytes.size()) +
                                                 " bytes is over the cap of " +
                                                 std::to_string(max_bytes) + " bytes");
    Document d;
    std::span<const uint8_t> text = bytes;
    if (detail::is_glb(bytes)) {
        detail::GlbChunks chunks;
        if (Status s = detail::parse_glb(bytes, &chunks, nullptr); !s) return s;
        text = chunks.json;
        d.glb_bin = chunks.bin;
        d.glb = true;
    }
    if (Status s = detail::check_json_depth(text); !s) return s;
    try {
        // nlohmann skips a UTF-8 BOM and rejects invalid UTF-8 in strings.
        d.doc = json::parse(text.begin(), text.end());
    } catch (const json::exception& e) {
        return invalid(std::string("glTF JSON: ") + e.what());
    }
    if (!d.doc.is_object()) return invalid("glTF JSON: the document is not an object");
    return d;
}

// One Scene object located in the document.
struct ObjectRef {
    size_t node = 0, mesh = 0, primitive = 0;
    size_t vertex_count = 0;
};

Status locate_objects(const json& doc, const Scene& scene, std::vector<ObjectRef>* out) {
    const json& nodes = array_of(doc, "nodes");
    const json& meshes = array_of(doc, "meshes");
    const json& accessors = array_of(doc, "accessors");
    out->clear();
    out->reserve(scene.objects.size());
    std::set<std::pair<size_t, size_t>> seen;  // (node, primitive)
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        const SceneObject& o = scene.objects[i];
        const std::string loc = "scene.objects[" + std::to_string(i) + "] (node " +
                                std::to_string(o.node) + ", mesh " + std::to_string(o.mesh) +
                                ", primitive " + std::to_string(o.primitive) + ")";
        if (o.node < 0 || size_t(o.node) >= nodes.size())
            return invalid(loc + ": the file has " + std::to_string(nodes.size()) +
                           " nodes; is the scene imported from this file?");
        uint64_t mesh = 0;
        if (!get_index(nodes[size_t(o.node)], "mesh", &mesh) || o.mesh < 0 ||
            mesh != uint64_t(o.mesh))
            return invalid(loc + ": " + at("nodes", size_t(o.node)) +
                           " does not draw that mesh; is the scene imported from this file?");
        if (mesh >= meshes.size() || !meshes[mesh].is_object())
            return invalid(loc + ": " + at("meshes", mesh) + " does not exist");
        const json& prims = array_of(meshes[mesh], "primitives");
        if (o.primitive < 0 || size_t(o.primitive) >= prims.size())
            return invalid(loc + ": " + at("meshes", mesh) + " has " +
                           std::to_string(prims.size()) + " primitives");
        const std::string ploc = at("meshes", mesh) + "." + at("primitives", size_t(o.primitive));
        const json& prim = prims[size_t(o.primitive)];
        uint64_t position = 0, count = 0;
        if (!prim.contains("attributes") ||
            !get_index(prim["attributes"], "POSITION", &position) ||
            position >= accessors.size())
            return invalid(ploc + ".attributes.POSITION: missing or out of range");
        if (!get_index(accessors[position], "count", &count) || count == 0)
            return invalid(at("accessors", position) + ".count: missing or zero");
        if (!seen.insert({size_t(o.node), size_t(o.primitive)}).second)
            return invalid(loc + ": the same node and primitive appear twice in the scene");
        if (uint64_t(o.first_triangle) + o.triangle_count > scene.source_vertices.size())
            return invalid(loc + ": triangles out of the scene's range");
        for (uint32_t t = o.first_triangle; t < o.first_triangle + o.triangle_count; ++t) {
            for (uint32_t v : scene.source_vertices[t])
                if (v >= count)
                    return invalid(loc + ": triangle " + std::to_string(t) + " uses vertex " +
                                   std::to_string(v) + " >= the primitive's vertex count " +
                                   std::to_string(count));
        }
        out->push_back({size_t(o.node), size_t(mesh), size_t(o.primitive), size_t(count)});
    }
    return Status::ok();
}

Status check_values(const std::vector<Vec3f>& v, size_t count, const std::string& loc,
                    const char* of = "a primitive of") {
    if (v.size() != count)
        return invalid(loc + ": " + std::to_string(v.size()) + " values for " + of + " " +
                       std::to_string(count) + " vertices");
    for (size_t i = 0; i < v.size(); ++i)
        if (!is_finite(v[i])) return invalid(loc + "[" + std::to_string(i) + "]: not finite");
    return Status::ok();
}

Status check_all_values(const Scene& scene, const std::vector<ObjectRef>& refs,
                        const BakedVertexValues& values, const ExportOptions& options) {
    if (values.objects.size() != scene.objects.size())
        return invalid("values.objects: " + std::to_string(values.objects.size()) +
                       " entries for a scene of " + std::to_string(scene.objects.size()) +
                       " objects");
    for (size_t i = 0; i < refs.size(); ++i) {
        const BakedVertexValues::Object& v = values.objects[i];
        const std::string loc = "values.objects[" + std::to_string(i) + "]";
        if (v.irradiance.empty()) {
            if (!v.radiosity.empty())
                return invalid(loc + ".irradiance: empty while radiosity is given");
            continue;  // not baked
        }
        if (Status s = check_values(v.irradiance, refs[i].vertex_count, loc + ".irradiance"); !s)
            return s;
        if (!v.radiosity.empty() || options.output == ExportOptions::Output::kRadiance)
            if (Status s = check_values(v.radiosity, refs[i].vertex_count, loc + ".radiosity");
                !s)
                return s;
    }
    return Status::ok();
}

// ---- buffers and images ----------------------------------------------------------------------

class Reader {
public:
    Reader(const ExportOptions& options, std::string base_dir, size_t already_read)
        : options_(options), base_dir_(std::move(base_dir)), read_(already_read) {}

    // The bytes behind an external URI (trusted mode only), resolved exactly as the importer
    // resolves them: tinygltf 2.7 joins base_dir + "/" + uri as strings and does not
    // percent-decode, so the exporter reads the very files the Scene was made from.
    Status read_external(const std::string& uri, const std::string& loc,
                         std::vector<uint8_t>* out) {
        if (options_.untrusted)
            return invalid(loc + ": external URI \"" + uri +
                           "\" refused: untrusted input must be a GLB or use data: URIs only");
        if (uri.find("://") != std::string::npos)
            return {StatusCode::kUnsupported, loc + ": URI \"" + uri + "\" is not a file path"};
        std::string joined = uri;
        if (!base_dir_.empty())
            joined = base_dir_.back() == '/' ? base_dir_ + uri : base_dir_ + "/" + uri;
        const std::filesystem::path path(joined);
        std::error_code ec;
        const uintmax_t size = std::filesystem::file_size(path, ec);
        if (ec)
            return {StatusCode::kIoError,
                    loc + ": cannot read " + path.string() + ": " + ec.message()};
        if (size > options_.max_bytes - std::min(options_.max_bytes, read_))
            return {StatusCode::kTooLarge, loc + ": " + path.string() +
                                               ": input and external files exceed the cap of " +
                                               std::to_string(options_.max_bytes) + " bytes"};
        std::ifstream in(path, std::ios::binary);
        out->resize(size_t(size));
        if (!in || !in.read(reinterpret_cast<char*>(out->data()), std::streamsize(size)))
            return {StatusCode::kIoError, loc + ": cannot read " + path.string()};
        read_ += size_t(size);
        return Status::ok();
    }

private:
    const ExportOptions& options_;
    std::string base_dir_;
    size_t read_;
};

// Merges every buffer into `bin` (the future GLB buffer 0) and rebases the bufferViews. Each
// buffer starts 8-byte aligned, which keeps every accessor's component alignment (glTF requires
// offsets to be multiples of the component size, at most 4, relative to the buffer).
Status merge_buffers(Document& d, Reader& reader, std::vector<uint8_t>* bin) {
    json& doc = d.doc;
    const json buffers = array_of(doc, "buffers");
    std::vector<size_t> base(buffers.size());
    for (size_t i = 0; i < buffers.size(); ++i) {
        const std::string loc = at("buffers", i);
        const json& b = buffers[i];
        uint64_t length = 0;
        if (!get_index(b, "byteLength", &length))
            return invalid(loc + ".byteLength: missing or negative");
        std::vector<uint8_t> external;
        std::span<const uint8_t> data;
        const auto uri = b.find("uri");
        if (uri == b.end()) {
            if (i != 0 || !d.glb)
                return invalid(loc + ": no uri, and only a GLB's buffers[0] may omit it");
            data = d.glb_bin;
        } else if (!uri->is_string()) {
            return invalid(loc + ".uri: not a string");
        } else if (const std::string u = uri->get<std::string>(); u.rfind("data:", 0) == 0) {
            // The importer read it with tinygltf's decoder; so does the exporter.
            std::string mime;
            if (!tinygltf::IsDataURI(u) || !tinygltf::DecodeDataURI(&external, mime, u, 0, false))
                return invalid(loc + ".uri: not a base64 data: URI tinygltf can read");
            data = external;
        } else {
            if (Status s = reader.read_external(u, loc + ".uri", &external); !s) return s;
            data = external;
        }
        if (data.size() < length)
            return invalid(loc + ": " + std::to_string(data.size()) + " bytes of data for a " +
                           "byteLength of " + std::to_string(length));
        align(*bin, 8);
        base[i] = bin->size();
        bin->insert(bin->end(), data.begin(), data.begin() + ptrdiff_t(length));
    }

    auto rebase = [&](json& view, const std::string& loc) -> Status {
        uint64_t buffer = 0, offset = 0;
        if (!get_index(view, "buffer", &buffer) || buffer >= buffers.size())
            return invalid(loc + ".buffer: missing or out of range");
        if (view.contains("byteOffset") && !get_index(view, "byteOffset", &offset))
            return invalid(loc + ".byteOffset: not a non-negative integer");
        view["buffer"] = 0;
        view["byteOffset"] = base[buffer] + offset;
        return Status::ok();
    };
    if (doc.contains("bufferViews") && doc["bufferViews"].is_array()) {
        json& views = doc["bufferViews"];
        for (size_t i = 0; i < views.size(); ++i) {
            if (Status s = rebase(views[i], at("bufferViews", i)); !s) return s;
            // EXT_meshopt_compression keeps the compressed bytes' location in the extension.
            json* ext = nullptr;
            if (views[i].contains("extensions") && views[i]["extensions"].is_object() &&
                views[i]["extensions"].contains("EXT_meshopt_compression"))
                ext = &views[i]["extensions"]["EXT_meshopt_compression"];
            if (ext && ext->is_object())
                if (Status s = rebase(*ext, at("bufferViews", i) +
                                                ".extensions.EXT_meshopt_compression");
                    !s)
                    return s;
        }
    }
    // buffers[0] keeps its own name, extras and extensions; the others' are merged away.
    if (!buffers.empty()) {
        json first = buffers[0];
        first.erase("uri");
        doc["buffers"] = json::array({first});
    }
    return Status::ok();
}

std::string sniff_mime(std::span<const uint8_t> b, const std::string& uri) {
    auto starts = [&](std::initializer_list<uint8_t> magic, size_t at = 0) {
        if (b.size() < at + magic.size()) return false;
        return std::equal(magic.begin(), magic.end(), b.begin() + ptrdiff_t(at));
    };
    if (starts({0x89, 'P', 'N', 'G'})) return "image/png";
    if (starts({0xFF, 0xD8, 0xFF})) return "image/jpeg";
    if (starts({'R', 'I', 'F', 'F'}) && starts({'W', 'E', 'B', 'P'}, 8)) return "image/webp";
    if (starts({0xAB, 'K', 'T', 'X', ' ', '2', '0'})) return "image/ktx2";
    std::string ext = std::filesystem::path(uri).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](char c) { return char(std::tolower(c)); });
    if (ext == ".dds") return "image/vnd-ms.dds";
    return "";
}

// Images in external files go into the BIN chunk so the output stands alone.
Status embed_images(json& doc, Reader& reader, std::vector<uint8_t>* bin,
                    std::vector<std::string>* warnings) {
    if (!doc.contains("images") || !doc["images"].is_array()) return Status::ok();
    json& images = doc["images"];
    for (size_t i = 0; i < images.size(); ++i) {
        json& image = images[i];
        const std::string loc = at("images", i);
        if (!image.is_object() || !image.contains("uri")) continue;
        if (!image["uri"].is_string()) return invalid(loc + ".uri: not a string");
        const std::string uri = image["uri"];
        if (uri.rfind("data:", 0) == 0) continue;  // valid in a GLB as it is
        std::vector<uint8_t> bytes;
        if (Status s = reader.read_external(uri, loc + ".uri", &bytes); !s) return s;
        std::string mime = image.contains("mimeType") && image["mimeType"].is_string()
                               ? image["mimeType"].get<std::string>()
                               : sniff_mime(bytes, uri);
        if (mime.empty()) {
            // glTF requires mimeType with a bufferView; without one, keep the reference.
            warnings->push_back(loc + ": \"" + uri + "\" is of unknown type; kept as an " +
                                "external URI (relative to the output file)");
            continue;
        }
        align(*bin, 4);
        doc["bufferViews"].push_back(
            {{"buffer", 0}, {"byteOffset", bin->size()}, {"byteLength", bytes.size()}});
        bin->insert(bin->end(), bytes.begin(), bytes.end());
        image.erase("uri");
        image["bufferView"] = doc["bufferViews"].size() - 1;
        image["mimeType"] = mime;
    }
    return Status::ok();
}

// ---- new attributes --------------------------------------------------------------------------

class AttributeWriter {
public:
    AttributeWriter(json& doc, std::vector<uint8_t>& bin) : doc_(doc), bin_(bin) {}

    // FLOAT VEC3, tightly packed. Returns the accessor index.
    size_t add_float3(const std::vector<Vec3f>& v) {
        std::vector<float> data(v.size() * 3);
        for (size_t i = 0; i < v.size(); ++i)
            data[i * 3] = v[i].x, data[i * 3 + 1] = v[i].y, data[i * 3 + 2] = v[i].z;
        return add_floats(data, "VEC3", 3);
    }

    // UNSIGNED_SHORT normalized VEC3 with byteStride 8: vertex attribute elements must start
    // 4-byte aligned (glTF 2.0 section 3.6.2.4), a 6-byte element needs 2 bytes of padding.
    size_t add_unorm16x3(const std::vector<Vec3f>& v) {
        std::vector<uint16_t> data(v.size() * 4, 0);
        for (size_t i = 0; i < v.size(); ++i)
            for (int c = 0; c < 3; ++c) data[i * 4 + size_t(c)] = encode_unorm16(v[i][c]);
        const size_t view = add_view(data.data(), data.size() * 2, 8, kArrayBuffer);
        return add_accessor(view, kUnsignedShort, true, v.size(), "VEC3");
    }

    // FLOAT of `type` (components floats an element), tightly packed (always 4-byte aligned).
    size_t add_floats(const std::vector<float>& data, const char* type, size_t components) {
        const size_t view = add_view(data.data(), data.size() * 4, 0, kArrayBuffer);
        return add_accessor(view, kFloat, false, data.size() / components, type);
    }

    // Elements of any layout, copied as they are; the stride pads them to 4 bytes.
    size_t add_elements(const std::vector<uint8_t>& elements, size_t element_bytes,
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

    // Triangle indices: UNSIGNED_SHORT when every index is below 65535 (the largest value of
    // a type is not allowed, glTF 2.0 section 3.7.2.1), else UNSIGNED_INT.
    size_t add_indices(const std::vector<uint32_t>& indices, size_t vertex_count) {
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

    static uint16_t encode_unorm16(float v) {
        // glTF 2.0 section 3.11: c = round(f * 65535); v is already in [0, 1].
        return uint16_t(std::lround(double(v) * 65535.0));
    }

private:
    size_t add_view(const void* data, size_t bytes, int stride, int target) {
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
    size_t add_accessor(size_t view, int component, bool normalized, size_t count,
                        const std::string& type) {
        json a = {{"bufferView", view}, {"componentType", component}, {"count", count},
                  {"type", type}};
        if (normalized) a["normalized"] = true;
        doc_["accessors"].push_back(std::move(a));
        return doc_["accessors"].size() - 1;
    }

    json& doc_;
    std::vector<uint8_t>& bin_;
};

std::vector<Vec3f> color_values(const std::vector<Vec3f>& q, float exposure) {
    // COLOR_0 = clamp(exposure * Q / pi, 0, 1) (DESIGN.md 3), in double before the one rounding.
    std::vector<Vec3f> out(q.size());
    for (size_t i = 0; i < q.size(); ++i)
        for (int c = 0; c < 3; ++c)
            out[i][c] = float(
                std::clamp(double(exposure) * double(q[i][c]) / std::numbers::pi, 0.0, 1.0));
    return out;
}

// ---- materials -------------------------------------------------------------------------------

void add_extension_used(json& doc, const char* name) {
    json& used = doc["extensionsUsed"];
    if (used.is_null()) used = json::array();
    if (std::find(used.begin(), used.end(), name) == used.end()) used.push_back(name);
}

bool has_unlit(const json& material) {
    return material.is_object() && material.contains("extensions") &&
           material["extensions"].is_object() && material["extensions"].contains(kUnlit);
}

// Key of a primitive in the output document.
using PrimKey = std::pair<size_t, size_t>;  // (mesh, primitive)

Status make_baked_materials_unlit(json& doc, const std::set<PrimKey>& baked,
                                  ExportResult* result) {
    if (baked.empty()) return Status::ok();
    json& meshes = doc["meshes"];
    const size_t material_count = array_of(doc, "materials").size();
    // Who uses each material: baked and / or unbaked primitives, over every mesh in the file
    // (an unreferenced mesh counts as a user too: keeping it intact is the safe side).
    std::vector<char> baked_use(material_count, 0), other_use(material_count, 0);
    for (size_t m = 0; m < meshes.size(); ++m) {
        const json& prims = array_of(meshes[m], "primitives");
        for (size_t p = 0; p < prims.size(); ++p) {
            uint64_t mat = 0;
            if (!get_index(prims[p], "material", &mat) || mat >= material_count) continue;
            (baked.count({m, p}) ? baked_use : other_use)[mat] = 1;
        }
    }
    std::map<uint64_t, size_t> target;  // material -> the material its baked users get
    for (size_t mat = 0; mat < material_count; ++mat) {
        if (!baked_use[mat]) continue;
        json& material = doc["materials"][mat];
        if (!material.is_object() ||
            (material.contains("extensions") && !material["extensions"].is_object()))
            return invalid(at("materials", mat) + ": not an object, or extensions not an object");
        if (has_unlit(material)) {
            target[mat] = mat;
        } else if (!other_use[mat]) {
            material["extensions"][kUnlit] = json::object();
            target[mat] = mat;
        } else {
            json copy = material;
            copy["extensions"][kUnlit] = json::object();
            doc["materials"].push_back(std::move(copy));
            target[mat] = doc["materials"].size() - 1;
            ++result->material_copies;
        }
    }
    int unlit_default = -1;
    for (const PrimKey& k : baked) {
        json& prim = meshes[k.first]["primitives"][k.second];
        uint64_t mat = 0;
        if (get_index(prim, "material", &mat) && mat < material_count) {
            prim["material"] = target[mat];
            continue;
        }
        if (unlit_default < 0) {
            // glTF 2.0 section 3.9.6: the default material is base colour 1, metallic 1,
            // roughness 1, single-sided; all of those are the property defaults.
            doc["materials"].push_back({{"name", "clusterbake_unlit_default"},
                                        {"extensions", {{kUnlit, json::object()}}}});
            unlit_default = int(doc["materials"].size()) - 1;
            ++result->material_copies;
        }
        prim["material"] = unlit_default;
    }
    if (doc.contains("extensionsUsed") && !doc["extensionsUsed"].is_array())
        return invalid("extensionsUsed: not an array");
    add_extension_used(doc, kUnlit);
    return Status::ok();
}

// ---- refined geometry ------------------------------------------------------------------------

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

// One accessor's first elements, decoded from the document and the merged buffer: tightly
// packed, sparse substitution applied, zeros without a bufferView (glTF 2.0 section 3.6.2).
// The importer reads accessors from tinygltf's model (gltf_validate.h); the exporter works on
// the JSON document, so it checks the layout itself and shares only the component decoding.
struct AccessorData {
    int component = 0;
    json type;
    bool normalized = false;
    size_t components = 0, element_bytes = 0;
    std::vector<uint8_t> bytes;  // `needed` elements

    const uint8_t* element(size_t i) const { return bytes.data() + i * element_bytes; }
    // Component c of element i (not for matrices, whose columns may be padded).
    float value(size_t i, size_t c) const {
        return gltf::load_component(element(i) + c * gltf::component_size(component), component,
                                    normalized);
    }
    bool is_matrix() const { return type.get<std::string>().rfind("MAT", 0) == 0; }
};

class AccessorReader {
public:
    AccessorReader(const json& doc, const std::vector<uint8_t>& bin) : doc_(doc), bin_(bin) {}

    // Elements [0, needed) of accessors[index]; its count must be at least `needed`.
    Status read(uint64_t index, size_t needed, AccessorData* out) const {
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

private:
    Status view_bytes(const json& index, const std::string& loc, std::span<const uint8_t>* out,
                      uint64_t* stride) const {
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

    Status read_sparse(const json& sparse, const std::string& loc, uint64_t count,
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

    const json& doc_;
    const std::vector<uint8_t>& bin_;
};

// Whether the node's world transform mirrors (determinant < 0): the importer then swapped two
// corners of each triangle, and the output must swap them back, since glTF viewers decide the
// front face from the same determinant (glTF 2.0 section 3.7.4).
class MirrorTest {
public:
    explicit MirrorTest(const json& doc) : nodes_(array_of(doc, "nodes")) {
        parent_.assign(nodes_.size(), -1);
        for (size_t i = 0; i < nodes_.size(); ++i)
            for (const json& c : array_of(nodes_[i], "children"))
                if (c.is_number_unsigned() && c.get<uint64_t>() < nodes_.size())
                    parent_[c.get<size_t>()] = int64_t(i);
    }

    bool mirrored(size_t node) const {
        int sign = 1;
        // At most one step per node: the importer refuses cycles, but the file may differ.
        for (int64_t n = int64_t(node), steps = 0; n >= 0 && steps <= int64_t(nodes_.size());
             n = parent_[size_t(n)], ++steps)
            sign *= local_sign(nodes_[size_t(n)]);
        return sign < 0;
    }

private:
    // The sign of the local transform's determinant: the matrix's, or T R S's, which is the
    // scale's (a unit quaternion rotates; the importer reads a zero one as no rotation).
    static int local_sign(const json& node) {
        auto number = [](const json& a, size_t i) {
            return a.is_array() && i < a.size() && a[i].is_number() ? a[i].get<double>() : 0.0;
        };
        double det = 1.0;
        if (node.contains("matrix") && node["matrix"].is_array() && node["matrix"].size() == 16) {
            const json& m = node["matrix"];
            auto e = [&](int r, int c) { return number(m, size_t(c * 4 + r)); };  // column-major
            det = e(0, 0) * (e(1, 1) * e(2, 2) - e(1, 2) * e(2, 1)) -
                  e(0, 1) * (e(1, 0) * e(2, 2) - e(1, 2) * e(2, 0)) +
                  e(0, 2) * (e(1, 0) * e(2, 1) - e(1, 1) * e(2, 0));
        } else if (node.contains("scale") && node["scale"].is_array() &&
                   node["scale"].size() == 3) {
            det = number(node["scale"], 0) * number(node["scale"], 1) * number(node["scale"], 2);
        }
        return det < 0 ? -1 : (det > 0 ? 1 : 0);
    }

    const json& nodes_;
    std::vector<int64_t> parent_;
};

bool starts_with(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

// Replaces a primitive's geometry by a refined object's (gltf_export.h, "Refined geometry").
class RefinedGeometryWriter {
public:
    RefinedGeometryWriter(json& doc, const std::vector<uint8_t>& bin, AttributeWriter& writer)
        : doc_(doc), reader_(doc, bin), writer_(writer) {}

    Status write(json& prim, const RefinedObject& r, size_t vertex_count, bool mirrored,
                 const std::string& ploc, std::vector<std::string>* warnings) {
        if (!prim["attributes"].is_object()) return invalid(ploc + ".attributes: not an object");
        json attributes = json::object();
        for (const auto& [name, value] : prim["attributes"].items()) {
            // The colours are the caller's; the old ones would not match the new vertices.
            if (name == "COLOR_0" || name == "_IRRADIANCE" || name == "_RADIOSITY") continue;
            Expected<size_t> a = attribute(value, name, r, vertex_count, false,
                                           ploc + ".attributes." + name);
            if (!a) return a.status();
            attributes[name] = *a;
        }
        prim["attributes"] = std::move(attributes);

        std::vector<uint32_t> indices;
        indices.reserve(r.triangles.size() * 3);
        for (const auto& t : r.triangles) {
            // RefinedObject winds like the Scene, i.e. counter-clockwise in world space.
            indices.push_back(t[0]);
            indices.push_back(mirrored ? t[2] : t[1]);
            indices.push_back(mirrored ? t[1] : t[2]);
        }
        prim["indices"] = writer_.add_indices(indices, r.vertices.size());
        prim.erase("mode");  // TRIANGLES, the default

        if (prim.contains("targets") && prim["targets"].is_array()) {
            json& targets = prim["targets"];
            for (size_t k = 0; k < targets.size(); ++k) {
                if (!targets[k].is_object()) continue;
                json target = json::object();
                for (const auto& [name, value] : targets[k].items()) {
                    if (name == "COLOR_0") continue;
                    Expected<size_t> a =
                        attribute(value, name, r, vertex_count, true,
                                  ploc + "." + at("targets", k) + "." + name);
                    if (!a) return a.status();
                    target[name] = *a;
                }
                targets[k] = std::move(target);
            }
        }
        if (prim.contains("extensions") && prim["extensions"].is_object() &&
            prim["extensions"].contains("KHR_draco_mesh_compression")) {
            prim["extensions"].erase("KHR_draco_mesh_compression");
            if (prim["extensions"].empty()) prim.erase("extensions");
            warnings->push_back(ploc + ": KHR_draco_mesh_compression removed (the refined " +
                                "geometry is stored uncompressed)");
        }
        return Status::ok();
    }

private:
    // One attribute (or morph target delta) on the refined vertices; returns the new accessor.
    Expected<size_t> attribute(const json& value, const std::string& name, const RefinedObject& r,
                               size_t vertex_count, bool target, const std::string& loc) {
        uint64_t index = 0;
        if (!to_index(value, &index)) return invalid(loc + ": not an accessor index");
        AccessorData d;
        if (Status s = reader_.read(index, vertex_count, &d); !s)
            return invalid(loc + ": " + s.message());
        const size_t n = r.vertices.size();
        const bool geometric = name == "POSITION" || name == "NORMAL" || name == "TANGENT" ||
                               starts_with(name, "TEXCOORD_") || starts_with(name, "COLOR_");
        const bool discrete = !target && (starts_with(name, "JOINTS_") ||
                                          starts_with(name, "WEIGHTS_") || d.is_matrix() ||
                                          (!geometric && d.component != kFloat && !d.normalized));
        if (discrete) {
            std::vector<uint8_t> bytes(n * d.element_bytes);
            for (size_t i = 0; i < n; ++i)
                std::memcpy(bytes.data() + i * d.element_bytes,
                            d.element(r.vertices[i].nearest_source()), d.element_bytes);
            return writer_.add_elements(bytes, d.element_bytes, d.component,
                                        d.type.get<std::string>(), d.normalized);
        }
        const size_t m = d.components;
        std::vector<float> out(n * m);
        for (size_t i = 0; i < n; ++i) {
            const RefinedVertex& v = r.vertices[i];
            for (size_t c = 0; c < m; ++c) {
                double sum = 0;
                for (size_t k = 0; k < 3; ++k)
                    if (v.weight[k] != 0) sum += v.weight[k] * double(d.value(v.source[k], c));
                out[i * m + c] = float(sum);
            }
            // Directions are unit vectors (tangent w is the handedness sign), deltas are not.
            if (!target && (name == "NORMAL" || name == "TANGENT") && m >= 3) {
                float* x = &out[i * m];
                const size_t nearest = v.nearest_source();
                Vec3f dir = normalize(Vec3f(x[0], x[1], x[2]));
                if (dir == Vec3f{})
                    dir = normalize(Vec3f(d.value(nearest, 0), d.value(nearest, 1),
                                          d.value(nearest, 2)));
                x[0] = dir.x, x[1] = dir.y, x[2] = dir.z;
                if (name == "TANGENT" && m == 4) x[3] = d.value(nearest, 3);
            }
        }
        const size_t accessor = writer_.add_floats(out, d.type.get<std::string>().c_str(), m);
        if (name == "POSITION") {
            // Required on POSITION, targets' included (glTF 2.0 section 3.7.2.1).
            json lo = json::array(), hi = json::array();
            for (size_t c = 0; c < m; ++c) {
                float a = std::numeric_limits<float>::infinity(), b = -a;
                for (size_t i = 0; i < n; ++i)
                    a = std::min(a, out[i * m + c]), b = std::max(b, out[i * m + c]);
                lo.push_back(double(a));
                hi.push_back(double(b));
            }
            doc_["accessors"][accessor]["min"] = std::move(lo);
            doc_["accessors"][accessor]["max"] = std::move(hi);
        }
        return accessor;
    }

    json& doc_;
    AccessorReader reader_;
    AttributeWriter& writer_;
};

// ---- the export ------------------------------------------------------------------------------

// What one Scene object gets in the output.
struct ObjectBake {
    const std::vector<Vec3f>* irradiance = nullptr;  // per output vertex; null: not baked
    const std::vector<Vec3f>* radiosity = nullptr;   // null or empty: no _RADIOSITY
    const RefinedObject* refined = nullptr;          // new geometry; null: the primitive's own
};

// Checks a mode's values against the objects located in the file and says what each gets.
using BakePlan = std::function<Expected<std::vector<ObjectBake>>(const std::vector<ObjectRef>&)>;

// Both mesh modes: everything but the plan is shared (buffers, images, instancing, materials).
Expected<ExportResult> export_impl(std::span<const uint8_t> bytes, const Scene& scene,
                                   const ExportOptions& options, const std::string& base_dir,
                                   const BakePlan& plan) {
    if (Status s = validate(options); !s) return s;
    Expected<Document> loaded = load_document(bytes, options.max_bytes);
    if (!loaded) return loaded.status();
    Document& d = *loaded;
    std::vector<ObjectRef> refs;
    if (Status s = locate_objects(d.doc, scene, &refs); !s) return s;
    Expected<std::vector<ObjectBake>> planned = plan(refs);
    if (!planned) return planned.status();
    const std::vector<ObjectBake>& bakes = *planned;

    ExportResult result;
    std::vector<uint8_t> bin;
    Reader reader(options, base_dir, bytes.size());
    if (Status s = merge_buffers(d, reader, &bin); !s) return s;
    if (Status s = embed_images(d.doc, reader, &bin, &result.warnings); !s) return s;

    json& doc = d.doc;
    // Baked objects grouped by node (one node draws one mesh), nodes in index order.
    std::map<size_t, std::vector<size_t>> objects_of_node;
    for (size_t i = 0; i < refs.size(); ++i)
        if (bakes[i].irradiance) objects_of_node[refs[i].node].push_back(i);
    // How many nodes reference each mesh, over the whole file (other scenes included).
    std::map<uint64_t, size_t> mesh_users, baked_mesh_users;
    for (const json& node : array_of(doc, "nodes")) {
        uint64_t mesh = 0;
        if (get_index(node, "mesh", &mesh)) ++mesh_users[mesh];
    }
    for (const auto& [node, objects] : objects_of_node) ++baked_mesh_users[refs[objects[0]].mesh];

    // Snapshots of the original meshes, so every copy starts from the untouched entry.
    const json original_meshes = array_of(doc, "meshes");
    std::map<uint64_t, size_t> copies_started;  // mesh -> baked nodes handled so far
    AttributeWriter writer(doc, bin);
    RefinedGeometryWriter geometry(doc, bin, writer);
    const MirrorTest mirror(doc);
    std::set<PrimKey> baked;
    for (const auto& [node, objects] : objects_of_node) {
        const size_t mesh = refs[objects[0]].mesh;
        size_t target = mesh;
        const bool first = copies_started[mesh]++ == 0;
        if (!(first && mesh_users[mesh] == baked_mesh_users[mesh])) {
            doc["meshes"].push_back(original_meshes[mesh]);
            target = doc["meshes"].size() - 1;
            doc["nodes"][node]["mesh"] = target;
            ++result.mesh_copies;
        }
        for (size_t o : objects) {
            const ObjectBake& bake = bakes[o];
            json& prim = doc["meshes"][target]["primitives"][refs[o].primitive];
            if (bake.refined) {
                const std::string ploc =
                    at("meshes", target) + "." + at("primitives", refs[o].primitive);
                if (Status s = geometry.write(prim, *bake.refined, refs[o].vertex_count,
                                              mirror.mirrored(node), ploc, &result.warnings);
                    !s)
                    return s;
                ++result.refined_primitives;
            }
            const std::vector<Vec3f>& q = options.output == ExportOptions::Output::kRadiance
                                              ? *bake.radiosity
                                              : *bake.irradiance;
            const std::vector<Vec3f> color = color_values(q, options.exposure);
            json& attributes = prim["attributes"];
            attributes["COLOR_0"] = options.color_format == ExportOptions::ColorFormat::kUnorm16
                                        ? writer.add_unorm16x3(color)
                                        : writer.add_float3(color);
            attributes["_IRRADIANCE"] = writer.add_float3(*bake.irradiance);
            if (bake.radiosity && !bake.radiosity->empty())
                attributes["_RADIOSITY"] = writer.add_float3(*bake.radiosity);
            if (prim.contains("targets") && prim["targets"].is_array())
                for (json& t : prim["targets"])
                    if (t.is_object()) t.erase("COLOR_0");
            baked.insert({target, refs[o].primitive});
            ++result.baked_primitives;
        }
    }
    if (options.unlit)
        if (Status s = make_baked_materials_unlit(doc, baked, &result); !s) return s;

    if (!bin.empty()) {
        if (!doc.contains("buffers") || !doc["buffers"].is_array() || doc["buffers"].empty())
            doc["buffers"] = json::array({json::object()});
        doc["buffers"][0]["byteLength"] = bin.size();
    }
    Expected<std::vector<uint8_t>> glb =
        detail::assemble_glb(doc.dump(), std::move(bin), "baked glTF");
    if (!glb) return glb.status();
    result.glb = std::move(*glb);
    return result;
}

// The original mode's plan: the values as given, on the primitives' own vertices.
Expected<ExportResult> export_original(std::span<const uint8_t> bytes, const Scene& scene,
                                       const BakedVertexValues& values,
                                       const ExportOptions& options, const std::string& base_dir) {
    return export_impl(
        bytes, scene, options, base_dir,
        [&](const std::vector<ObjectRef>& refs) -> Expected<std::vector<ObjectBake>> {
            if (Status s = check_all_values(scene, refs, values, options); !s) return s;
            std::vector<ObjectBake> bakes(refs.size());
            for (size_t i = 0; i < refs.size(); ++i)
                if (!values.objects[i].irradiance.empty())
                    bakes[i] = {&values.objects[i].irradiance, &values.objects[i].radiosity,
                                nullptr};
            return bakes;
        });
}

Status check_refined(const Scene& scene, const std::vector<ObjectRef>& refs,
                     const RefinedMesh& refined, const ExportOptions& options) {
    if (refined.objects.size() != scene.objects.size())
        return invalid("refined.objects: " + std::to_string(refined.objects.size()) +
                       " entries for a scene of " + std::to_string(scene.objects.size()) +
                       " objects");
    for (size_t i = 0; i < refs.size(); ++i) {
        const RefinedObject& r = refined.objects[i];
        const std::string loc = "refined.objects[" + std::to_string(i) + "]";
        if (r.irradiance.empty()) {
            if (!r.radiosity.empty())
                return invalid(loc + ".irradiance: empty while radiosity is given");
            continue;  // not baked
        }
        const size_t n = r.vertices.size();
        if (Status s = check_values(r.irradiance, n, loc + ".irradiance", "a refined mesh of"); !s)
            return s;
        if (!r.radiosity.empty() || options.output == ExportOptions::Output::kRadiance)
            if (Status s = check_values(r.radiosity, n, loc + ".radiosity", "a refined mesh of");
                !s)
                return s;
        if (r.triangles.empty()) return invalid(loc + ".triangles: empty");
        for (size_t t = 0; t < r.triangles.size(); ++t)
            for (uint32_t v : r.triangles[t])
                if (v >= n)
                    return invalid(loc + ".triangles[" + std::to_string(t) + "]: vertex " +
                                   std::to_string(v) + " >= " + std::to_string(n));
        for (size_t k = 0; k < n; ++k) {
            const RefinedVertex& v = r.vertices[k];
            const std::string vloc = loc + ".vertices[" + std::to_string(k) + "]";
            double sum = 0;
            for (size_t j = 0; j < 3; ++j) {
                if (v.source[j] >= refs[i].vertex_count)
                    return invalid(vloc + ": source vertex " + std::to_string(v.source[j]) +
                                   " >= the primitive's vertex count " +
                                   std::to_string(refs[i].vertex_count));
                if (!(std::isfinite(v.weight[j]) && v.weight[j] >= 0))
                    return invalid(vloc + ": weight not finite and >= 0");
                sum += v.weight[j];
            }
            if (std::fabs(sum - 1.0) > 1e-9) return invalid(vloc + ": weights do not sum to 1");
            if (!r.subdivided && v.weight[0] != 1.0)
                return invalid(vloc + ": not a corner of the primitive, but the object is not "
                                      "subdivided");
        }
    }
    return Status::ok();
}

// The refined mode's plan: refined geometry where an object was subdivided; elsewhere the
// values moved onto the primitive's own vertices (which are the refined vertices, renumbered).
Expected<ExportResult> export_refined(std::span<const uint8_t> bytes, const Scene& scene,
                                      const RefinedMesh& refined, const ExportOptions& options,
                                      const std::string& base_dir) {
    std::vector<BakedVertexValues::Object> kept;  // must outlive the export
    auto on_primitive = [](const RefinedObject& r, const std::vector<Vec3f>& values,
                           size_t count) {
        if (values.empty()) return std::vector<Vec3f>();
        std::vector<Vec3f> out(count, Vec3f(0.0f));  // unused vertices get 0, as the fit does
        for (size_t k = 0; k < r.vertices.size(); ++k) out[r.vertices[k].source[0]] = values[k];
        return out;
    };
    return export_impl(
        bytes, scene, options, base_dir,
        [&](const std::vector<ObjectRef>& refs) -> Expected<std::vector<ObjectBake>> {
            if (Status s = check_refined(scene, refs, refined, options); !s) return s;
            kept.resize(refs.size());
            std::vector<ObjectBake> bakes(refs.size());
            for (size_t i = 0; i < refs.size(); ++i) {
                const RefinedObject& r = refined.objects[i];
                if (r.irradiance.empty()) continue;
                if (r.subdivided) {
                    bakes[i] = {&r.irradiance, &r.radiosity, &r};
                    continue;
                }
                kept[i].irradiance = on_primitive(r, r.irradiance, refs[i].vertex_count);
                kept[i].radiosity = on_primitive(r, r.radiosity, refs[i].vertex_count);
                bakes[i] = {&kept[i].irradiance, &kept[i].radiosity, nullptr};
            }
            return bakes;
        });
}

template <typename F>
auto guarded(const char* what, F&& f) -> decltype(f()) {
    // Public entry points never let an exception out (STYLE.md: status at every boundary).
    try {
        return f();
    } catch (const std::bad_alloc&) {
        return Status(StatusCode::kTooLarge, std::string(what) + ": out of memory");
    } catch (const std::exception& e) {
        return Status(StatusCode::kInternal, std::string(what) + ": " + e.what());
    }
}

// Reads the input (capped; its directory is the base directory), runs an export on it, and
// writes the GLB atomically. Messages name the failing path.
Status write_glb(const std::string& input_path, const std::string& output_path,
                 const ExportOptions& options,
                 const std::function<Expected<ExportResult>(std::span<const uint8_t>,
                                                            const std::string&)>& run) {
    Expected<ExportResult> out = guarded("glTF export", [&]() -> Expected<ExportResult> {
        std::error_code ec;
        const uintmax_t size = std::filesystem::file_size(input_path, ec);
        if (ec) return Status(StatusCode::kIoError, "cannot read " + input_path + ": " +
                                                        ec.message());
        if (size > options.max_bytes)
            return Status(StatusCode::kTooLarge, std::to_string(size) +
                                                     " bytes, over the cap of " +
                                                     std::to_string(options.max_bytes));
        std::vector<uint8_t> bytes(static_cast<size_t>(size));
        std::ifstream in(input_path, std::ios::binary);
        if (!in || !in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(size)))
            return Status(StatusCode::kIoError, "cannot read " + input_path);
        return run(bytes, std::filesystem::path(input_path).parent_path().string());
    });
    if (!out) return Status(out.status().code(), input_path + ": " + out.status().message());
    return detail::write_file_atomic(output_path, out->glb);
}

}  // namespace

Status validate(const ExportOptions& options) {
    if (!(std::isfinite(options.exposure) && options.exposure > 0))
        return invalid("export options: exposure " + std::to_string(options.exposure) +
                       " must be finite and > 0");
    if (options.output != ExportOptions::Output::kLighting &&
        options.output != ExportOptions::Output::kRadiance)
        return invalid("export options: unknown output " + std::to_string(int(options.output)));
    if (options.color_format != ExportOptions::ColorFormat::kFloat &&
        options.color_format != ExportOptions::ColorFormat::kUnorm16)
        return invalid("export options: unknown color format " +
                       std::to_string(int(options.color_format)));
    if (options.max_bytes == 0) return invalid("export options: max_bytes must be > 0");
    return Status::ok();
}

Expected<ExportResult> export_baked_glb(std::span<const uint8_t> original_file, const Scene& scene,
                                        const BakedVertexValues& values,
                                        const ExportOptions& options,
                                        const std::string& base_dir) {
    return guarded("glTF export", [&] {
        return export_original(original_file, scene, values, options, base_dir);
    });
}

Status write_baked_glb(const std::string& input_path, const std::string& output_path,
                       const Scene& scene, const BakedVertexValues& values,
                       const ExportOptions& options) {
    return write_glb(input_path, output_path, options,
                     [&](std::span<const uint8_t> bytes, const std::string& dir) {
                         return export_original(bytes, scene, values, options, dir);
                     });
}

Expected<ExportResult> export_refined_glb(std::span<const uint8_t> original_file,
                                          const Scene& scene, const RefinedMesh& refined,
                                          const ExportOptions& options,
                                          const std::string& base_dir) {
    return guarded("glTF export", [&] {
        return export_refined(original_file, scene, refined, options, base_dir);
    });
}

Status write_refined_glb(const std::string& input_path, const std::string& output_path,
                         const Scene& scene, const RefinedMesh& refined,
                         const ExportOptions& options) {
    return write_glb(input_path, output_path, options,
                     [&](std::span<const uint8_t> bytes, const std::string& dir) {
                         return export_refined(bytes, scene, refined, options, dir);
                     });
}

Expected<std::vector<size_t>> primitive_vertex_counts(std::span<const uint8_t> original_file,
                                                      const Scene& scene) {
    return guarded("glTF export", [&]() -> Expected<std::vector<size_t>> {
        Expected<Document> d = load_document(original_file, std::numeric_limits<size_t>::max());
        if (!d) return d.status();
        std::vector<ObjectRef> refs;
        if (Status s = locate_objects(d->doc, scene, &refs); !s) return s;
        std::vector<size_t> counts;
        counts.reserve(refs.size());
        for (const ObjectRef& r : refs) counts.push_back(r.vertex_count);
        return counts;
    });
}

// ---- L2 fit ----------------------------------------------------------------------------------

std::vector<Vec3f> fit_vertex_values(size_t vertex_count,
                                     std::span<const std::array<uint32_t, 3>> triangles,
                                     std::span<const float> triangle_areas,
                                     std::span<const std::array<Vec3f, 3>> corner_values,
                                     FitStats* stats) {
    CB_CHECK_EQ(triangles.size(), triangle_areas.size());
    CB_CHECK_EQ(triangles.size(), corner_values.size());
    const size_t n = vertex_count, nt = triangles.size();
    // M is applied matrix-free: per triangle, (M x)_i += a/12 * (2 x_i + x_j + x_k)
    // = a/12 * (x_i + (x_i + x_j + x_k)). Its diagonal d_i = sum a/6 is the Jacobi
    // preconditioner; for P1 mass matrices D^-1 M has its spectrum in [1/2, 2] on any
    // triangulation (Wathen 1987), so CG needs a few dozen iterations whatever the mesh size.
    std::vector<double> w(nt), diag(n, 0.0);
    for (size_t t = 0; t < nt; ++t) {
        CB_CHECK(triangle_areas[t] > 0 && std::isfinite(triangle_areas[t]));
        w[t] = double(triangle_areas[t]) / 12.0;
        for (uint32_t v : triangles[t]) {
            CB_CHECK_LT(v, n);
            diag[v] += 2.0 * w[t];
        }
    }
    auto apply = [&](const std::vector<double>& x, std::vector<double>& y) {
        std::fill(y.begin(), y.end(), 0.0);
        for (size_t t = 0; t < nt; ++t) {
            const auto& tri = triangles[t];
            const double s = x[tri[0]] + x[tri[1]] + x[tri[2]];
            for (uint32_t v : tri) y[v] += w[t] * (x[v] + s);
        }
    };

    std::vector<Vec3f> out(n, Vec3f(0.0f));
    FitStats st;
    const int max_iterations = int(std::min<size_t>(2 * n + 10, 100000));
    std::vector<double> b(n), x(n), r(n), z(n), p(n), q(n);
    for (int c = 0; c < 3; ++c) {
        // b_i = integral phi_i f: for f linear over the triangle with corner values f_k,
        // area/12 * (2 f_i + f_j + f_k), the same element matrix as M.
        std::fill(b.begin(), b.end(), 0.0);
        for (size_t t = 0; t < nt; ++t) {
            const auto& f = corner_values[t];
            CB_CHECK(is_finite(f[0]) && is_finite(f[1]) && is_finite(f[2]));
            const double s = double(f[0][c]) + double(f[1][c]) + double(f[2][c]);
            for (int k = 0; k < 3; ++k) b[triangles[t][size_t(k)]] += w[t] * (f[size_t(k)][c] + s);
        }
        double b_norm = 0;
        for (size_t i = 0; i < n; ++i) b_norm += b[i] * b[i];
        b_norm = std::sqrt(b_norm);
        // Start from the lumped-mass solution b_i / sum_j M_ij (an area-weighted average,
        // sum_j M_ij = d_i * 3/2): already close, and exact for a constant field.
        for (size_t i = 0; i < n; ++i) x[i] = diag[i] > 0 ? b[i] / (1.5 * diag[i]) : 0.0;
        apply(x, q);
        for (size_t i = 0; i < n; ++i) r[i] = b[i] - q[i];
        auto precondition = [&] {
            for (size_t i = 0; i < n; ++i) z[i] = diag[i] > 0 ? r[i] / diag[i] : 0.0;
        };
        precondition();
        p = z;
        double rz = 0, r_norm = 0;
        for (size_t i = 0; i < n; ++i) rz += r[i] * z[i], r_norm += r[i] * r[i];
        r_norm = std::sqrt(r_norm);
        int it = 0;
        const double tolerance = 1e-7 * b_norm;
        while (r_norm > tolerance && it < max_iterations) {
            apply(p, q);
            double pq = 0;
            for (size_t i = 0; i < n; ++i) pq += p[i] * q[i];
            if (!(pq > 0)) break;  // exact solution reached (p = 0) or rounding
            const double alpha = rz / pq;
            double rz_new = 0;
            r_norm = 0;
            for (size_t i = 0; i < n; ++i) {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
                r_norm += r[i] * r[i];
            }
            r_norm = std::sqrt(r_norm);
            precondition();
            for (size_t i = 0; i < n; ++i) rz_new += r[i] * z[i];
            const double beta = rz_new / rz;
            rz = rz_new;
            for (size_t i = 0; i < n; ++i) p[i] = z[i] + beta * p[i];
            ++it;
        }
        st.iterations = std::max(st.iterations, it);
        st.relative_residual =
            std::max(st.relative_residual, b_norm > 0 ? r_norm / b_norm : 0.0);
        for (size_t i = 0; i < n; ++i) out[i][c] = float(x[i]);
    }
    if (stats) *stats = st;
    return out;
}

std::vector<Vec3f> fit_object_vertex_values(const Scene& scene, size_t object,
                                            size_t vertex_count,
                                            std::span<const std::array<Vec3f, 3>> corner_values,
                                            FitStats* stats) {
    CB_CHECK_LT(object, scene.objects.size());
    const SceneObject& o = scene.objects[object];
    CB_CHECK_EQ(corner_values.size(), size_t(o.triangle_count));
    CB_CHECK_LE(size_t(o.first_triangle) + o.triangle_count, scene.source_vertices.size());
    return fit_vertex_values(
        vertex_count, std::span(scene.source_vertices).subspan(o.first_triangle, o.triangle_count),
        std::span(scene.area).subspan(o.first_triangle, o.triangle_count), corner_values, stats);
}

}  // namespace clusterbake
