// Small fixed-size vector math. Geometry is stored in float (world space, metres by glTF
// convention); sums over many elements are accumulated in double by their callers.
#pragma once

#include <cmath>
#include <ostream>

namespace clusterbake {

struct Vec3f {
    float x = 0, y = 0, z = 0;

    constexpr Vec3f() = default;
    constexpr Vec3f(float x_, float y_, float z_) : x(x_), y(y_), z(z_) {}
    constexpr explicit Vec3f(float s) : x(s), y(s), z(s) {}

    constexpr float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }

    constexpr Vec3f operator+(Vec3f b) const { return {x + b.x, y + b.y, z + b.z}; }
    constexpr Vec3f operator-(Vec3f b) const { return {x - b.x, y - b.y, z - b.z}; }
    constexpr Vec3f operator-() const { return {-x, -y, -z}; }
    constexpr Vec3f operator*(float s) const { return {x * s, y * s, z * s}; }
    constexpr Vec3f operator/(float s) const { return {x / s, y / s, z / s}; }
    constexpr Vec3f operator*(Vec3f b) const { return {x * b.x, y * b.y, z * b.z}; }
    Vec3f& operator+=(Vec3f b) { x += b.x; y += b.y; z += b.z; return *this; }
    Vec3f& operator-=(Vec3f b) { x -= b.x; y -= b.y; z -= b.z; return *this; }
    Vec3f& operator*=(float s) { x *= s; y *= s; z *= s; return *this; }
    constexpr bool operator==(const Vec3f&) const = default;
};

constexpr Vec3f operator*(float s, Vec3f v) { return v * s; }
constexpr float dot(Vec3f a, Vec3f b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
constexpr Vec3f cross(Vec3f a, Vec3f b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float length(Vec3f a) { return std::sqrt(dot(a, a)); }
inline Vec3f normalize(Vec3f a) {
    const float len = length(a);
    return len > 0 ? a / len : Vec3f{};
}
// Plain comparisons rather than std::fmin/fmax: those are library calls at -O2 (NaN rules), and
// boxes are grown in every hot loop. Inputs are finite wherever boxes are built.
inline Vec3f min(Vec3f a, Vec3f b) {
    return {b.x < a.x ? b.x : a.x, b.y < a.y ? b.y : a.y, b.z < a.z ? b.z : a.z};
}
inline Vec3f max(Vec3f a, Vec3f b) {
    return {b.x > a.x ? b.x : a.x, b.y > a.y ? b.y : a.y, b.z > a.z ? b.z : a.z};
}
inline bool is_finite(Vec3f a) {
    return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z);
}
constexpr float max_component(Vec3f a) {
    return a.x > a.y ? (a.x > a.z ? a.x : a.z) : (a.y > a.z ? a.y : a.z);
}

inline std::ostream& operator<<(std::ostream& out, Vec3f v) {
    return out << "(" << v.x << ", " << v.y << ", " << v.z << ")";
}

// Double precision, for geometry that float cancellation would spoil (form factors near
// contact, closest points, grid walks over large coordinates). An aggregate: Vec3d{x, y, z}.
struct Vec3d {
    double x = 0, y = 0, z = 0;

    constexpr double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    Vec3d& operator+=(Vec3d b) { x += b.x; y += b.y; z += b.z; return *this; }
    constexpr bool operator==(const Vec3d&) const = default;
};

constexpr Vec3d to_double(Vec3f v) { return {v.x, v.y, v.z}; }
constexpr Vec3d operator+(Vec3d a, Vec3d b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
constexpr Vec3d operator-(Vec3d a, Vec3d b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
constexpr Vec3d operator-(Vec3d a) { return {-a.x, -a.y, -a.z}; }
constexpr Vec3d operator*(Vec3d a, double s) { return {a.x * s, a.y * s, a.z * s}; }
constexpr double dot(Vec3d a, Vec3d b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
constexpr Vec3d cross(Vec3d a, Vec3d b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double length(Vec3d a) { return std::sqrt(dot(a, a)); }
inline Vec3d normalize(Vec3d a) {
    const double len = length(a);
    return len > 0 ? a * (1.0 / len) : Vec3d{};
}

inline std::ostream& operator<<(std::ostream& out, Vec3d v) {
    return out << "(" << v.x << ", " << v.y << ", " << v.z << ")";
}

}  // namespace clusterbake
