// The baked primitives' materials (gltf_export_materials.h): KHR_materials_unlit added, and
// doubleSided removed where both sides are in the geometry, each on a copy where another
// primitive shares the material.
#include "gltf_export_materials.h"

#include <algorithm>
#include <functional>
#include <map>
#include <vector>

namespace clusterbake::exporter {
namespace {

constexpr const char* kUnlit = "KHR_materials_unlit";

void add_extension_used(json& doc, const char* name) {
    json& used = doc["extensionsUsed"];
    if (used.is_null()) used = json::array();
    if (std::find(used.begin(), used.end(), name) == used.end()) used.push_back(name);
}

bool has_unlit(const json& material) {
    return material.is_object() && material.contains("extensions") &&
           material["extensions"].is_object() && material["extensions"].contains(kUnlit);
}

// Gives every primitive in `prims` a material that `change` was applied to: its own when no
// primitive outside `prims` uses it, else a copy (appended, counted in result->material_copies).
// `changed` says a material needs nothing. A primitive without a material gets
// `default_material` (appended once) when given, else keeps none.
Status edit_materials(json& doc, const std::set<PrimKey>& prims,
                      const std::function<bool(const json&)>& changed,
                      const std::function<void(json&)>& change, const json* default_material,
                      ExportResult* result) {
    if (prims.empty()) return Status::ok();
    json& meshes = doc["meshes"];
    const size_t material_count = array_of(doc, "materials").size();
    // Who uses each material: primitives in `prims` and / or others, over every mesh in the file
    // (an unreferenced mesh counts as a user too: keeping it intact is the safe side).
    std::vector<char> our_use(material_count, 0), other_use(material_count, 0);
    for (size_t m = 0; m < meshes.size(); ++m) {
        const json& list = array_of(meshes[m], "primitives");
        for (size_t p = 0; p < list.size(); ++p) {
            uint64_t mat = 0;
            if (!get_index(list[p], "material", &mat) || mat >= material_count) continue;
            (prims.count({m, p}) ? our_use : other_use)[mat] = 1;
        }
    }
    std::map<uint64_t, size_t> target;  // material -> the material the primitives get
    for (size_t mat = 0; mat < material_count; ++mat) {
        if (!our_use[mat]) continue;
        json& material = doc["materials"][mat];
        if (!material.is_object() ||
            (material.contains("extensions") && !material["extensions"].is_object()))
            return invalid(at("materials", mat) + ": not an object, or extensions not an object");
        if (changed(material)) {
            target[mat] = mat;
        } else if (!other_use[mat]) {
            change(material);
            target[mat] = mat;
        } else {
            json copy = material;
            change(copy);
            doc["materials"].push_back(std::move(copy));
            target[mat] = doc["materials"].size() - 1;
            ++result->material_copies;
        }
    }
    int shared_default = -1;
    for (const PrimKey& k : prims) {
        json& prim = meshes[k.first]["primitives"][k.second];
        uint64_t mat = 0;
        if (get_index(prim, "material", &mat) && mat < material_count) {
            prim["material"] = target[mat];
            continue;
        }
        if (!default_material) continue;
        if (shared_default < 0) {
            doc["materials"].push_back(*default_material);
            shared_default = int(doc["materials"].size()) - 1;
            ++result->material_copies;
        }
        prim["material"] = shared_default;
    }
    return Status::ok();
}

}  // namespace

Status make_baked_materials_unlit(json& doc, const std::set<PrimKey>& baked,
                                  ExportResult* result) {
    if (baked.empty()) return Status::ok();
    // glTF 2.0 section 3.9.6: the default material is base colour 1, metallic 1, roughness 1,
    // single-sided; all of those are the property defaults.
    const json unlit_default = {{"name", "clusterbake_unlit_default"},
                                {"extensions", {{kUnlit, json::object()}}}};
    if (Status s = edit_materials(
            doc, baked, has_unlit,
            [](json& material) { material["extensions"][kUnlit] = json::object(); },
            &unlit_default, result);
        !s)
        return s;
    if (doc.contains("extensionsUsed") && !doc["extensionsUsed"].is_array())
        return invalid("extensionsUsed: not an array");
    add_extension_used(doc, kUnlit);
    return Status::ok();
}

Status make_materials_single_sided(json& doc, const std::set<PrimKey>& two_sided,
                                   ExportResult* result) {
    return edit_materials(
        doc, two_sided,
        [](const json& material) {
            return !(material.contains("doubleSided") && material["doubleSided"] == true);
        },
        [](json& material) { material.erase("doubleSided"); }, nullptr, result);
}

}  // namespace clusterbake::exporter
