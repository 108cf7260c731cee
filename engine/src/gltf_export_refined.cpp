// The refined geometry (gltf_export_refined.h): each refined vertex's attributes are the
// dyadic combination of the primitive's vertices it stands for (RefinedVertex), discrete ones
// (joints, weights, integer ids, matrices) the nearest corner's, and the triangles get new
// indices in the primitive's winding.
#include "gltf_export_refined.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <utility>

namespace clusterbake::exporter {
namespace {

bool starts_with(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

}  // namespace

MirrorTest::MirrorTest(const json& doc) : nodes_(array_of(doc, "nodes")) {
    parent_.assign(nodes_.size(), -1);
    for (size_t i = 0; i < nodes_.size(); ++i)
        for (const json& c : array_of(nodes_[i], "children"))
            if (c.is_number_unsigned() && c.get<uint64_t>() < nodes_.size())
                parent_[c.get<size_t>()] = int64_t(i);
}

bool MirrorTest::mirrored(size_t node) const {
    int sign = 1;
    // At most one step per node: the importer refuses cycles, but the file may differ.
    for (int64_t n = int64_t(node), steps = 0; n >= 0 && steps <= int64_t(nodes_.size());
         n = parent_[size_t(n)], ++steps)
        sign *= local_sign(nodes_[size_t(n)]);
    return sign < 0;
}

int MirrorTest::local_sign(const json& node) {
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

Status RefinedGeometryWriter::write(json& prim, const RefinedObject& r, size_t vertex_count,
                                    bool mirrored, const std::string& ploc,
                                    std::vector<std::string>* warnings) {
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

Expected<size_t> RefinedGeometryWriter::attribute(const json& value, const std::string& name,
                                                  const RefinedObject& r, size_t vertex_count,
                                                  bool target, const std::string& loc) {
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
        // A back side's frame is the front's turned around: normal, tangent and bitangent
        // negated, so the handedness flips too (bitangent = cross(normal, tangent) w).
        if (v.back && (name == "NORMAL" || name == "TANGENT"))
            for (size_t c = 0; c < std::min<size_t>(m, target ? 3 : 4); ++c)
                out[i * m + c] = -out[i * m + c];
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

}  // namespace clusterbake::exporter
