// The bake exporter (gltf_export.h). The original file's JSON is edited as a document: new
// accessors, bufferViews, meshes (instance copies) and materials are appended, a few indices
// are redirected, and nothing is renumbered, so every reference the file already holds (from
// animations, skins, extensions we do not know) stays valid.
//
// This file is the export's sequence and the public entry points: each mode's plan (what every
// Scene object gets), then one pass shared by both modes that merges the buffers, gives each
// baked node its mesh (the original entry or an instance copy), writes the attributes, makes
// the materials unlit and assembles the GLB. The steps are in gltf_export_*.cpp: the document
// and its objects (document), the values' checks (checks), buffers and images (buffers), new
// accessors (attributes), reading accessors (accessors), refined geometry (refined), materials
// (materials); the L2 fit is vertex_fit.cpp.
#include "clusterbake/gltf_export.h"

#include <cmath>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <new>
#include <set>
#include <utility>

#include "atomic_write.h"
#include "clusterbake/refined_mesh.h"
#include "glb_container.h"
#include "gltf_export_attributes.h"
#include "gltf_export_buffers.h"
#include "gltf_export_checks.h"
#include "gltf_export_document.h"
#include "gltf_export_materials.h"
#include "gltf_export_refined.h"

namespace clusterbake {
using namespace exporter;  // this file's own internals, split over gltf_export_*.h
namespace {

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
    std::set<PrimKey> baked, both_sides;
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
                if (bake.refined->has_back_side()) both_sides.insert({target, refs[o].primitive});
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
    if (Status s = make_materials_single_sided(doc, both_sides, &result); !s) return s;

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

}  // namespace clusterbake
