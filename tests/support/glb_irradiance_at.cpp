#include "glb_irradiance_at.h"

#include <tbb/parallel_for.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "clusterbake/gltf_import.h"
#include "clusterbake/probes.h"

namespace clusterbake::testing {
namespace {

// A probe faces a triangle when their normals are within 60 degrees: the output mesh of a flat
// surface has the input's normal, so anything this far off is another surface.
constexpr double kFacingCosine = 0.5;

Status invalid(const std::string& message) {
    return Status(StatusCode::kInvalidInput, "glb_irradiance_at: " + message);
}

// The values of primitive (mesh, primitive)'s _IRRADIANCE, one per POSITION element.
Expected<std::vector<Vec3f>> read_irradiance(const tinygltf::Model& model, int mesh,
                                             int primitive) {
    const std::string where = "meshes[" + std::to_string(mesh) + "].primitives[" +
                              std::to_string(primitive) + "]";
    if (mesh < 0 || size_t(mesh) >= model.meshes.size() || primitive < 0 ||
        size_t(primitive) >= model.meshes[size_t(mesh)].primitives.size())
        return invalid(where + ": no such primitive in the parsed file");
    const tinygltf::Primitive& p = model.meshes[size_t(mesh)].primitives[size_t(primitive)];
    const auto irradiance = p.attributes.find("_IRRADIANCE");
    const auto position = p.attributes.find("POSITION");
    if (irradiance == p.attributes.end()) return invalid(where + ": no _IRRADIANCE");
    if (position == p.attributes.end()) return invalid(where + ": no POSITION");
    const auto accessor_at = [&](int index) -> const tinygltf::Accessor* {
        return index >= 0 && size_t(index) < model.accessors.size()
                   ? &model.accessors[size_t(index)]
                   : nullptr;
    };
    const tinygltf::Accessor* a = accessor_at(irradiance->second);
    const tinygltf::Accessor* positions = accessor_at(position->second);
    if (!a || !positions) return invalid(where + ": an attribute names no accessor");
    if (a->type != TINYGLTF_TYPE_VEC3 || a->componentType != TINYGLTF_COMPONENT_TYPE_FLOAT)
        return invalid(where + ": _IRRADIANCE is not FLOAT VEC3");
    if (a->count != positions->count)
        return invalid(where + ": _IRRADIANCE has " + std::to_string(a->count) +
                       " values for " + std::to_string(positions->count) + " vertices");
    if (a->sparse.isSparse || a->bufferView < 0 ||
        size_t(a->bufferView) >= model.bufferViews.size())
        return invalid(where + ": _IRRADIANCE is sparse or has no bufferView");
    const tinygltf::BufferView& view = model.bufferViews[size_t(a->bufferView)];
    if (view.buffer < 0 || size_t(view.buffer) >= model.buffers.size())
        return invalid(where + ": _IRRADIANCE's bufferView names no buffer");
    const std::vector<unsigned char>& data = model.buffers[size_t(view.buffer)].data;
    const size_t stride = view.byteStride ? view.byteStride : 3 * sizeof(float);
    const size_t start = view.byteOffset + a->byteOffset;
    if (a->count > 0 && start + stride * (a->count - 1) + 3 * sizeof(float) > data.size())
        return invalid(where + ": _IRRADIANCE's bytes lie outside its buffer");
    std::vector<Vec3f> values(a->count);
    for (size_t i = 0; i < values.size(); ++i) {
        float v[3];
        std::memcpy(v, data.data() + start + i * stride, sizeof v);
        values[i] = {v[0], v[1], v[2]};
    }
    return values;
}

// Barycentric weights of q, a point on triangle (a, b, c), clamped into the triangle (q may lie
// a rounding error outside) and summing to 1.
std::array<double, 3> barycentric(const Vec3d& q, const Vec3d& a, const Vec3d& b,
                                  const Vec3d& c) {
    const Vec3d e0 = b - a, e1 = c - a, d = q - a;
    const double d00 = dot(e0, e0), d01 = dot(e0, e1), d11 = dot(e1, e1);
    const double d20 = dot(d, e0), d21 = dot(d, e1);
    const double denominator = d00 * d11 - d01 * d01;
    const double v = (d11 * d20 - d01 * d21) / denominator;
    const double w = (d00 * d21 - d01 * d20) / denominator;
    std::array<double, 3> weight{std::clamp(1.0 - v - w, 0.0, 1.0), std::clamp(v, 0.0, 1.0),
                                 std::clamp(w, 0.0, 1.0)};
    const double sum = weight[0] + weight[1] + weight[2];
    for (double& x : weight) x /= sum;
    return weight;
}

}  // namespace

Expected<GlbIrradianceAt> glb_irradiance_at(std::span<const uint8_t> glb,
                                            std::span<const Probe> probes) {
    ImportOptions options;
    options.untrusted = true;  // a GLB stands alone
    Expected<ImportResult> imported = import_gltf_memory(glb, options);
    if (!imported) return invalid("import: " + imported.status().message());
    const Scene& scene = imported->scene;

    tinygltf::Model model;
    tinygltf::TinyGLTF loader;
    std::string error, warning;
    if (!loader.LoadBinaryFromMemory(&model, &error, &warning, glb.data(),
                                     unsigned(glb.size())))
        return invalid("tinygltf: " + error);

    // The values per Scene object (one node's primitive; instances share their mesh only when
    // the exporter did not duplicate it, and then they carry the same values anyway).
    std::vector<std::vector<Vec3f>> object_values(scene.objects.size());
    for (size_t o = 0; o < scene.objects.size(); ++o) {
        if (scene.objects[o].triangle_count == 0) continue;
        Expected<std::vector<Vec3f>> values =
            read_irradiance(model, scene.objects[o].mesh, scene.objects[o].primitive);
        if (!values) return values.status();
        object_values[o] = std::move(*values);
    }
    for (size_t t = 0; t < scene.triangle_count(); ++t)
        for (uint32_t v : scene.source_vertices[t])
            if (v >= object_values[scene.object[t]].size())
                return invalid("triangle " + std::to_string(t) + ": vertex " +
                               std::to_string(v) + " has no _IRRADIANCE value");

    GlbIrradianceAt out;
    out.triangles = scene.triangle_count();
    out.irradiance.assign(probes.size(), Vec3f(std::numeric_limits<float>::quiet_NaN()));
    std::vector<uint8_t> matched(probes.size(), 0);  // not NaN: the file's values may be NaN
    tbb::parallel_for(size_t(0), probes.size(), [&](size_t i) {
        const Probe& probe = probes[i];
        // The nearest facing triangle; at equal distance a front-facing one before a back.
        double best_distance = INFINITY;
        bool best_front = false;
        size_t best = SIZE_MAX;
        Vec3d best_point{};
        for (size_t t = 0; t < scene.triangle_count(); ++t) {
            const double cosine = dot(to_double(scene.normal[t]), probe.normal);
            const bool front = cosine > kFacingCosine;
            const bool back = cosine < -kFacingCosine &&
                              scene.materials[scene.material[t]].double_sided;
            if (!front && !back) continue;
            const Vec3d q = closest_point_on_triangle(probe.position, to_double(scene.p0[t]),
                                                      to_double(scene.p1[t]),
                                                      to_double(scene.p2[t]));
            const double distance = length(q - probe.position);
            if (distance < best_distance || (distance == best_distance && front && !best_front)) {
                best_distance = distance;
                best_front = front;
                best = t;
                best_point = q;
            }
        }
        if (best == SIZE_MAX) return;
        matched[i] = 1;
        const std::array<double, 3> w =
            barycentric(best_point, to_double(scene.p0[best]), to_double(scene.p1[best]),
                        to_double(scene.p2[best]));
        const std::vector<Vec3f>& values = object_values[scene.object[best]];
        Vec3d h{};
        for (int c = 0; c < 3; ++c) h += to_double(values[scene.source_vertices[best][c]]) * w[c];
        out.irradiance[i] = Vec3f(float(h.x), float(h.y), float(h.z));
    });
    out.unmatched = size_t(std::count(matched.begin(), matched.end(), uint8_t(0)));
    return out;
}

}  // namespace clusterbake::testing
