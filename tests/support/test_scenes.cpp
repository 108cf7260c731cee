#include "test_scenes.h"

#include <algorithm>

namespace clusterbake::testing {

std::vector<TriangleCorners> sorted_triangle_corners(const Scene& s) {
    std::vector<TriangleCorners> out;
    for (size_t t = 0; t < s.triangle_count(); ++t)
        out.push_back({s.p0[t].x, s.p0[t].y, s.p0[t].z, s.p1[t].x, s.p1[t].y, s.p1[t].z,
                       s.p2[t].x, s.p2[t].y, s.p2[t].z});
    std::sort(out.begin(), out.end());
    return out;
}

void add_grid(Scene& scene, Vec3f origin, Vec3f u, Vec3f v, int cells, uint32_t material,
              uint32_t object) {
    const float step = 1.0f / float(cells);
    for (int i = 0; i < cells; ++i)
        for (int j = 0; j < cells; ++j) {
            const Vec3f a = origin + u * (float(i) * step) + v * (float(j) * step);
            const Vec3f b = a + u * step, c = a + u * step + v * step, d = a + v * step;
            scene.add_triangle(a, b, c, material, object);
            scene.add_triangle(a, c, d, material, object);
        }
}

void add_indexed_grid(Scene& s, Vec3f origin, Vec3f u, Vec3f v, int cells, uint32_t material) {
    SceneObject o;
    o.node = int(s.objects.size());
    o.first_triangle = uint32_t(s.triangle_count());
    const uint32_t n = uint32_t(cells) + 1;
    auto at = [&](uint32_t i, uint32_t j) {
        return origin + u * (float(i) / float(cells)) + v * (float(j) / float(cells));
    };
    for (uint32_t i = 0; i < uint32_t(cells); ++i)
        for (uint32_t j = 0; j < uint32_t(cells); ++j) {
            const uint32_t a = i * n + j, b = (i + 1) * n + j, c = (i + 1) * n + j + 1,
                           d = i * n + j + 1;
            s.add_triangle(at(i, j), at(i + 1, j), at(i + 1, j + 1), material,
                           uint32_t(s.objects.size()), {a, b, c});
            s.add_triangle(at(i, j), at(i + 1, j + 1), at(i, j + 1), material,
                           uint32_t(s.objects.size()), {a, c, d});
        }
    o.triangle_count = uint32_t(s.triangle_count()) - o.first_triangle;
    s.objects.push_back(o);
}

Scene floor_under_emitter(int cells, bool blocker) {
    Scene scene;
    Material black, light;
    black.reflectance = Vec3f(0.0f);
    light.reflectance = Vec3f(0.0f);
    light.emission = Vec3f(1.0f);
    scene.materials = {black, light};
    add_indexed_grid(scene, {-2, 0, -2}, {0, 0, 4}, {4, 0, 0}, cells, 0);    // floor, faces +y
    add_indexed_grid(scene, {-0.5f, 1, -0.5f}, {1, 0, 0}, {0, 0, 1}, 2, 1);  // emitter, faces -y
    if (blocker) add_indexed_grid(scene, {-1, 0.5f, -1}, {0, 0, 2}, {2, 0, 0}, 2, 0);  // faces +y
    return scene;
}

void add_box(Scene& scene, Bounds3f box, int subdivisions, uint32_t material) {
    const uint32_t object = uint32_t(scene.objects.size());
    SceneObject record;
    record.name = "box_" + std::to_string(object);
    record.first_triangle = uint32_t(scene.triangle_count());
    const Vec3f lo = box.lower, ext = box.extent();
    // For each face: an origin corner and two edge vectors with cross(u, v) pointing outward.
    struct Face { Vec3f origin, u, v; };
    const Face faces[6] = {
        {lo, {0, ext.y, 0}, {ext.x, 0, 0}},                      // -z
        {lo + Vec3f(0, 0, ext.z), {ext.x, 0, 0}, {0, ext.y, 0}},  // +z
        {lo, {0, 0, ext.z}, {0, ext.y, 0}},                      // -x
        {lo + Vec3f(ext.x, 0, 0), {0, ext.y, 0}, {0, 0, ext.z}},  // +x
        {lo, {ext.x, 0, 0}, {0, 0, ext.z}},                      // -y
        {lo + Vec3f(0, ext.y, 0), {0, 0, ext.z}, {ext.x, 0, 0}},  // +y
    };
    const float step = 1.0f / float(subdivisions);
    for (const Face& f : faces) {
        for (int i = 0; i < subdivisions; ++i) {
            for (int j = 0; j < subdivisions; ++j) {
                const Vec3f a = f.origin + f.u * (i * step) + f.v * (j * step);
                const Vec3f b = a + f.u * step, c = a + f.u * step + f.v * step, d = a + f.v * step;
                scene.add_triangle(a, b, c, material, object);
                scene.add_triangle(a, c, d, material, object);
            }
        }
    }
    record.triangle_count = uint32_t(scene.triangle_count()) - record.first_triangle;
    scene.objects.push_back(record);
}

Scene make_box_grid(int nx, int ny, int subdivisions) {
    Scene scene;
    Material grey;
    grey.name = "grey";
    grey.reflectance = Vec3f(0.5f);
    scene.materials.push_back(grey);
    for (int x = 0; x < nx; ++x)
        for (int y = 0; y < ny; ++y)
            add_box(scene, {{3.0f * x, 0, 3.0f * y}, {3.0f * x + 1, 1, 3.0f * y + 1}},
                    subdivisions, 0);
    return scene;
}

}  // namespace clusterbake::testing
