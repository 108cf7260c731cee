#include "clusterbake/two_sided.h"

namespace clusterbake {

TwoSidedScene make_two_sided_scene(const Scene& input, const std::vector<uint8_t>* enclosed) {
    TwoSidedScene out;
    out.scene = input;
    const size_t n = input.triangle_count();
    out.source_triangle.resize(n);
    out.twin.assign(n, UINT32_MAX);
    for (uint32_t t = 0; t < n; ++t) out.source_triangle[t] = t;
    Scene& s = out.scene;
    for (uint32_t t = 0; t < n; ++t) {
        if (!input.materials[input.material[t]].double_sided) continue;
        if (enclosed && (*enclosed)[t]) {
            ++out.enclosed_left_out;
            continue;
        }
        const auto& v = input.source_vertices[t];
        // Swapping two corners turns the front around; the area and corners are the same.
        s.p0.push_back(input.p0[t]);
        s.p1.push_back(input.p2[t]);
        s.p2.push_back(input.p1[t]);
        s.normal.push_back(-input.normal[t]);
        s.area.push_back(input.area[t]);
        s.material.push_back(input.material[t]);
        s.object.push_back(input.object[t]);
        s.source_vertices.push_back({v[0], v[2], v[1]});
        out.twin[t] = uint32_t(s.p0.size() - 1);
        out.source_triangle.push_back(t);
    }
    return out;
}

std::vector<uint32_t> output_sides(const TwoSidedScene& two_sided,
                                   const std::vector<Vec3f>& triangle_irradiance) {
    std::vector<uint32_t> side(two_sided.twin.size());
    for (uint32_t t = 0; t < side.size(); ++t) {
        side[t] = t;
        const uint32_t w = two_sided.twin[t];
        if (w == UINT32_MAX) continue;
        const Vec3f a = triangle_irradiance[t], b = triangle_irradiance[w];
        if (b.x + b.y + b.z > a.x + a.y + a.z) side[t] = w;
    }
    return side;
}

std::vector<uint32_t> other_sides(const TwoSidedScene& two_sided) {
    std::vector<uint32_t> other(two_sided.scene.triangle_count());
    const size_t n = two_sided.twin.size();
    for (uint32_t t = 0; t < other.size(); ++t)
        other[t] = t < n ? two_sided.twin[t] : two_sided.source_triangle[t];
    return other;
}

}  // namespace clusterbake
