// The original file as a JSON document (gltf_export_document.h): loading it from a GLB or .gltf
// text, the small readers the exporter uses on it, and locating the Scene's objects, each
// checked against the file, so the later steps can index the document without re-checking.
#include "gltf_export_document.h"

#include <set>
#include <utility>

#include "glb_container.h"

namespace clusterbake::exporter {

Status invalid(std::string message) { return {StatusCode::kInvalidInput, std::move(message)}; }

std::string at(const char* array, size_t i) {
    return std::string(array) + "[" + std::to_string(i) + "]";
}

const json& array_of(const json& doc, const char* key) {
    static const json empty = json::array();
    const auto it = doc.find(key);
    return it != doc.end() && it->is_array() ? *it : empty;
}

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

bool get_index(const json& object, const char* key, uint64_t* out) {
    if (!object.is_object()) return false;
    const auto it = object.find(key);
    return it != object.end() && to_index(*it, out);
}

void align(std::vector<uint8_t>& bin, size_t alignment) {
    while (bin.size() % alignment) bin.push_back(0);
}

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

}  // namespace clusterbake::exporter
