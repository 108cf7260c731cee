#include "clusterbake/scene.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace clusterbake {

Bounds3f Scene::bounds() const {
    Bounds3f b;
    for (size_t t = 0; t < triangle_count(); ++t) b.grow(triangle_bounds(t));
    return b;
}

std::vector<Bounds3f> Scene::all_triangle_bounds() const {
    std::vector<Bounds3f> boxes(triangle_count());
    for (size_t t = 0; t < boxes.size(); ++t) boxes[t] = triangle_bounds(t);
    return boxes;
}

bool Scene::has_emission() const {
    for (const Material& m : materials)
        if (max_component(m.emission) > 0.0f) return true;
    return !lights.empty();
}

bool Scene::add_triangle(Vec3f a, Vec3f b, Vec3f c, uint32_t material_index,
                         uint32_t object_index, std::array<uint32_t, 3> source) {
    if (!is_finite(a) || !is_finite(b) || !is_finite(c)) return false;
    // The cross product in double: float cancellation would call tiny valid triangles
    // degenerate in scenes with large coordinates.
    const double ux = double(b.x) - a.x, uy = double(b.y) - a.y, uz = double(b.z) - a.z;
    const double vx = double(c.x) - a.x, vy = double(c.y) - a.y, vz = double(c.z) - a.z;
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    const float triangle_area = static_cast<float>(0.5 * len);
    if (!(len > 0.0) || !std::isfinite(triangle_area) || !(triangle_area > 0.0f)) return false;
    p0.push_back(a);
    p1.push_back(b);
    p2.push_back(c);
    normal.push_back(Vec3f(float(nx / len), float(ny / len), float(nz / len)));
    area.push_back(triangle_area);
    material.push_back(material_index);
    object.push_back(object_index);
    source_vertices.push_back(source);
    return true;
}

namespace {

std::string number(double x) {
    char text[32];
    std::snprintf(text, sizeof text, "%.3g", x);
    return text;
}

}  // namespace

Status check_scene_extent(const Bounds3f& b) {
    if (!(b.lower.x <= b.upper.x)) return Status::ok();
    const double dx = double(b.upper.x) - b.lower.x, dy = double(b.upper.y) - b.lower.y,
                 dz = double(b.upper.z) - b.lower.z;
    const double diagonal = std::sqrt(dx * dx + dy * dy + dz * dz);
    double coordinate = 0.0;
    for (const Vec3f corner : {b.lower, b.upper})
        for (int axis = 0; axis < 3; ++axis)
            coordinate = std::max(coordinate, std::fabs(double(corner[axis])));
    const std::string range = "the supported range is a bounding-box diagonal of " +
                              number(kMinSceneExtent) + " to " + number(kMaxSceneExtent) +
                              " and coordinates within +-" + number(kMaxSceneCoordinate) +
                              " (scene units, after node transforms); rescale the scene";
    if (!(diagonal >= kMinSceneExtent && diagonal <= kMaxSceneExtent))
        return Status(StatusCode::kInvalidInput,
                      "the scene's extent (bounding-box diagonal) is " + number(diagonal) + "; " +
                          range);
    if (!(coordinate <= kMaxSceneCoordinate))
        return Status(StatusCode::kInvalidInput,
                      "the scene reaches a coordinate of " + number(coordinate) + "; " + range);
    return Status::ok();
}

}  // namespace clusterbake
