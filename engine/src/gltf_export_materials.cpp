// The unlit materials (gltf_export_materials.h): KHR_materials_unlit added to the materials of
// baked primitives, on a copy where an unbaked primitive shares the material.
#include "gltf_export_materials.h"

#include <algorithm>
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

}  // namespace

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

}  // namespace clusterbake::exporter
