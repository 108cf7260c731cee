// The values a bake hands the exporter, checked against the file (gltf_export_checks.h): both
// mesh modes' plans run these before the document is touched.
#include "gltf_export_checks.h"

#include <cmath>

namespace clusterbake::exporter {

Status check_values(const std::vector<Vec3f>& v, size_t count, const std::string& loc,
                    const char* of) {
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

}  // namespace clusterbake::exporter
