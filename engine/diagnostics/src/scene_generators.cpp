#include "clusterbake/scene_generators.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "clusterbake/check.h"

namespace clusterbake {

namespace {

constexpr float kPi = 3.14159265358979f;

// ---- deterministic randomness ------------------------------------------------------------

// splitmix64 (Steele, Lea, Flood 2014): a full-period counter-based generator whose output is
// defined by integer arithmetic alone, so every standard library gives the same stream.
uint64_t splitmix64(uint64_t& state) {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

// Hashes a seed with up to four integers into an independent stream start, so that each room (or
// door) draws from its own stream and changing one room's contents never shifts another's.
uint64_t hash_seed(uint64_t seed, uint64_t a, uint64_t b = 0, uint64_t c = 0, uint64_t d = 0) {
    uint64_t state = seed;
    uint64_t h = splitmix64(state);
    for (uint64_t v : {a, b, c, d}) {
        state = h ^ (v * 0xD6E8FEB86659FD93ull);
        h = splitmix64(state);
    }
    return h;
}

class Rng {
public:
    explicit Rng(uint64_t seed) : state_(seed) {}
    uint64_t next() { return splitmix64(state_); }
    // Uniform in [0, 1) with 24 bits, exactly representable in float.
    float uniform() { return float(next() >> 40) * (1.0f / 16777216.0f); }
    float range(float lo, float hi) { return lo + (hi - lo) * uniform(); }
    // Uniform integer in [0, n), n > 0 (Lemire's multiply-shift, no modulo bias worth noting).
    int below(int n) { return int(((next() >> 32) * uint64_t(n)) >> 32); }
    bool chance(float p) { return uniform() < p; }

private:
    uint64_t state_;
};

// ---- building blocks -----------------------------------------------------------------------

// A rigid placement in the xz-plane: rotation about +y followed by a translation. The local
// +z axis maps to (sin_yaw, 0, cos_yaw), so furniture modelled "facing +z" faces that way.
struct Xform {
    Vec3f origin{};
    float cos_yaw = 1.0f;
    float sin_yaw = 0.0f;

    static Xform facing(Vec3f origin, float dir_x, float dir_z) {
        const float len = std::sqrt(dir_x * dir_x + dir_z * dir_z);
        return len > 0 ? Xform{origin, dir_z / len, dir_x / len} : Xform{origin};
    }
    Vec3f point(Vec3f p) const {
        return origin + Vec3f(cos_yaw * p.x + sin_yaw * p.z, p.y, -sin_yaw * p.x + cos_yaw * p.z);
    }
    Vec3f direction(Vec3f d) const {
        return {cos_yaw * d.x + sin_yaw * d.z, d.y, -sin_yaw * d.x + cos_yaw * d.z};
    }
};

class SceneBuilder {
public:
    explicit SceneBuilder(Scene& scene) : scene_(scene) {}

    uint32_t material(std::string name, Vec3f reflectance, Vec3f emission = Vec3f(0.0f)) {
        Material m;
        m.name = std::move(name);
        m.reflectance = reflectance;
        m.emission = emission;
        m.double_sided = false;
        scene_.materials.push_back(std::move(m));
        return uint32_t(scene_.materials.size() - 1);
    }
    void use(uint32_t material_index) { material_ = material_index; }

    void begin_object(std::string name) {
        CB_CHECK(!open_);
        SceneObject o;
        o.node = int(scene_.objects.size());
        o.mesh = o.node;
        o.primitive = 0;
        o.name = std::move(name);
        o.first_triangle = uint32_t(scene_.triangle_count());
        scene_.objects.push_back(std::move(o));
        corner_ = 0;
        open_ = true;
    }
    void end_object() {
        CB_CHECK(open_);
        SceneObject& o = scene_.objects.back();
        o.triangle_count = uint32_t(scene_.triangle_count()) - o.first_triangle;
        // An object without triangles (everything degenerate) would only confuse consumers.
        if (o.triangle_count == 0) scene_.objects.pop_back();
        open_ = false;
    }
    size_t triangle_count() const { return scene_.triangle_count(); }

    void triangle(Vec3f a, Vec3f b, Vec3f c) {
        CB_CHECK(open_);
        if (scene_.add_triangle(a, b, c, material_, uint32_t(scene_.objects.size() - 1),
                                {corner_, corner_ + 1, corner_ + 2}))
            corner_ += 3;
    }

    // A planar quad a-b-c-d (in order around its boundary), wound so its front faces `facing`.
    void quad(Vec3f a, Vec3f b, Vec3f c, Vec3f d, Vec3f facing) {
        if (dot(cross(b - a, c - a), facing) < 0) std::swap(b, d);
        triangle(a, b, c);
        triangle(a, c, d);
    }

    // The parallelogram origin + s*u + t*v, s,t in [0,1], as nu x nv cells of two triangles,
    // front facing `facing`.
    void grid(Vec3f origin, Vec3f u, Vec3f v, int nu, int nv, Vec3f facing) {
        if (dot(cross(u, v), facing) < 0) {
            std::swap(u, v);
            std::swap(nu, nv);
        }
        nu = std::max(nu, 1);
        nv = std::max(nv, 1);
        for (int j = 0; j < nv; ++j) {
            for (int i = 0; i < nu; ++i) {
                const Vec3f p00 = origin + u * (float(i) / nu) + v * (float(j) / nv);
                const Vec3f p10 = origin + u * (float(i + 1) / nu) + v * (float(j) / nv);
                const Vec3f p11 = origin + u * (float(i + 1) / nu) + v * (float(j + 1) / nv);
                const Vec3f p01 = origin + u * (float(i) / nu) + v * (float(j + 1) / nv);
                // Alternate the diagonal so that long grids have no directional bias.
                if ((i + j) % 2 == 0) {
                    triangle(p00, p10, p11);
                    triangle(p00, p11, p01);
                } else {
                    triangle(p00, p10, p01);
                    triangle(p10, p11, p01);
                }
            }
        }
    }

    // The local box [lo, hi] placed by x, all six faces facing out (12 triangles). skip_bottom
    // leaves out the face at lo.y (e.g. resting on the floor, never seen).
    void box(const Xform& x, Vec3f lo, Vec3f hi, bool skip_bottom = false) {
        auto corner = [&](int i) {
            return x.point({(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z});
        };
        const Vec3f c[8] = {corner(0), corner(1), corner(2), corner(3),
                            corner(4), corner(5), corner(6), corner(7)};
        quad(c[1], c[3], c[7], c[5], x.direction({1, 0, 0}));   // +x
        quad(c[0], c[4], c[6], c[2], x.direction({-1, 0, 0}));  // -x
        quad(c[2], c[6], c[7], c[3], x.direction({0, 1, 0}));   // +y
        if (!skip_bottom) quad(c[0], c[1], c[5], c[4], x.direction({0, -1, 0}));  // -y
        quad(c[4], c[5], c[7], c[6], x.direction({0, 0, 1}));   // +z
        quad(c[0], c[2], c[3], c[1], x.direction({0, 0, -1}));  // -z
    }

    // A closed cylinder along +y: local base centre, radius, height, `segments` side quads and
    // centre-fan caps (fans avoid the slivers of a polygon triangulation).
    void cylinder(const Xform& x, Vec3f base, float radius, float height, int segments,
                  bool bottom_cap = true) {
        segments = std::max(segments, 3);
        std::vector<Vec3f> ring(static_cast<size_t>(segments));
        for (int i = 0; i < segments; ++i) {
            const float a = 2.0f * kPi * float(i) / float(segments);
            ring[size_t(i)] = {radius * std::cos(a), 0.0f, radius * std::sin(a)};
        }
        const Vec3f up(0, height, 0);
        const Vec3f top_centre = x.point(base + up), bottom_centre = x.point(base);
        for (int i = 0; i < segments; ++i) {
            const Vec3f r0 = ring[size_t(i)], r1 = ring[size_t((i + 1) % segments)];
            const Vec3f b0 = x.point(base + r0), b1 = x.point(base + r1);
            const Vec3f t0 = x.point(base + r0 + up), t1 = x.point(base + r1 + up);
            quad(b0, b1, t1, t0, x.direction(r0 + r1));
            const Vec3f up_dir = x.direction({0, 1, 0});
            if (dot(cross(t0 - top_centre, t1 - top_centre), up_dir) > 0)
                triangle(top_centre, t0, t1);
            else
                triangle(top_centre, t1, t0);
            if (bottom_cap) {
                if (dot(cross(b0 - bottom_centre, b1 - bottom_centre), up_dir) < 0)
                    triangle(bottom_centre, b0, b1);
                else
                    triangle(bottom_centre, b1, b0);
            }
        }
    }

private:
    Scene& scene_;
    uint32_t material_ = 0;
    uint32_t corner_ = 0;
    bool open_ = false;
};

// Linear RGB approximations of the Cornell box's measured spectral reflectances and of its light,
// as used by Benedikt Bitterli's "Rendering Resources" cornell-box scene (2016, converted from the
// Cornell data) and by the pbrt-v4 / Mitsuba 3 test scenes derived from it.
constexpr Vec3f kCornellWhite{0.725f, 0.71f, 0.68f};
constexpr Vec3f kCornellRed{0.63f, 0.065f, 0.05f};
constexpr Vec3f kCornellGreen{0.14f, 0.45f, 0.091f};
constexpr Vec3f kLightReflectance{0.78f, 0.78f, 0.78f};
constexpr Vec3f kLightRadiance{17.0f, 12.0f, 4.0f};

// ---- furniture, modelled in a local frame: on the floor (y = 0), centred, front towards +z ---

void add_table(SceneBuilder& b, const Xform& x, float width, float depth, float height) {
    const float top = 0.04f, leg = 0.06f, inset = 0.05f;
    b.box(x, {-width / 2, height - top, -depth / 2}, {width / 2, height, depth / 2});
    for (int i = 0; i < 4; ++i) {
        const float lx = (i & 1) ? width / 2 - inset - leg : -width / 2 + inset;
        const float lz = (i & 2) ? depth / 2 - inset - leg : -depth / 2 + inset;
        b.box(x, {lx, 0, lz}, {lx + leg, height - top, lz + leg}, true);
    }
}

// Seat 0.44 x 0.44 at 0.45 m, four legs, a backrest at the -z edge (the sitter faces +z).
void add_chair(SceneBuilder& b, const Xform& x, uint32_t frame, uint32_t seat) {
    const float half = 0.22f, seat_y = 0.45f, leg = 0.035f;
    b.use(frame);
    for (int i = 0; i < 4; ++i) {
        const float lx = (i & 1) ? half - leg : -half;
        const float lz = (i & 2) ? half - leg : -half;
        b.box(x, {lx, 0, lz}, {lx + leg, seat_y - 0.05f, lz + leg}, true);
    }
    b.use(seat);
    b.box(x, {-half, seat_y - 0.05f, -half}, {half, seat_y, half});
    b.box(x, {-half, seat_y, -half}, {half, seat_y + 0.48f, -half + 0.04f});
}

// An open shelf: two sides, a back panel and `boards` boards (the lowest just above the floor).
// Returns the heights of the board tops, where books stand.
std::vector<float> add_shelf(SceneBuilder& b, const Xform& x, float width, float depth,
                             float height, int boards) {
    const float t = 0.025f;
    b.box(x, {-width / 2, 0, -depth / 2}, {-width / 2 + t, height, depth / 2}, true);
    b.box(x, {width / 2 - t, 0, -depth / 2}, {width / 2, height, depth / 2}, true);
    b.box(x, {-width / 2 + t, 0, -depth / 2}, {width / 2 - t, height, -depth / 2 + t}, true);
    std::vector<float> tops;
    for (int i = 0; i < boards; ++i) {
        const float y = 0.05f + (height - 0.05f - t) * float(i) / float(std::max(boards - 1, 1));
        b.box(x, {-width / 2 + t, y, -depth / 2 + t}, {width / 2 - t, y + t, depth / 2});
        tops.push_back(y + t);
    }
    return tops;
}

// Books standing on the boards of a shelf built by add_shelf with the same x, width and depth.
void add_books(SceneBuilder& b, const Xform& x, float width, float depth,
               const std::vector<float>& board_tops, const std::vector<uint32_t>& colours,
               Rng& rng) {
    const float t = 0.025f;
    for (size_t i = 0; i + 1 < board_tops.size(); ++i) {
        const float clearance = board_tops[i + 1] - t - board_tops[i];
        float pos = -width / 2 + t + 0.01f;
        while (true) {
            if (rng.chance(0.12f)) pos += rng.range(0.04f, 0.15f);  // a gap in the row
            const float w = rng.range(0.02f, 0.055f);
            if (pos + w > width / 2 - t - 0.01f) break;
            const float h = clearance * rng.range(0.55f, 0.9f);
            const float d = (depth - t) * rng.range(0.65f, 0.92f);
            b.use(colours[size_t(rng.below(int(colours.size())))]);
            b.box(x, {pos, board_tops[i], depth / 2 - d}, {pos + w, board_tops[i] + h, depth / 2},
                  true);
            pos += w + 0.002f;
        }
    }
}

void add_floor_lamp(SceneBuilder& b, const Xform& x, uint32_t metal, uint32_t shade) {
    const int segments = 12;
    b.use(metal);
    b.cylinder(x, {0, 0, 0}, 0.16f, 0.03f, segments, false);
    b.cylinder(x, {0, 0.03f, 0}, 0.015f, 1.42f, 8, false);
    b.use(shade);
    b.cylinder(x, {0, 1.40f, 0}, 0.21f, 0.26f, segments * 2);
}

void add_desk(SceneBuilder& b, const Xform& x, float width, float depth) {
    const float h = 0.74f, top = 0.03f, side = 0.03f;
    b.box(x, {-width / 2, h - top, -depth / 2}, {width / 2, h, depth / 2});
    b.box(x, {-width / 2, 0, -depth / 2}, {-width / 2 + side, h - top, depth / 2 - 0.05f}, true);
    b.box(x, {width / 2 - side, 0, -depth / 2}, {width / 2, h - top, depth / 2 - 0.05f}, true);
}

// A monitor (foot, neck, screen) and a keyboard on a desk top at height `desk_top`; the screen
// faces +z.
void add_monitor(SceneBuilder& b, const Xform& x, float desk_top, float desk_depth) {
    const float back = -desk_depth / 2 + 0.12f;
    b.box(x, {-0.12f, desk_top, back - 0.08f}, {0.12f, desk_top + 0.015f, back + 0.08f}, true);
    b.box(x, {-0.025f, desk_top + 0.015f, back - 0.015f}, {0.025f, desk_top + 0.2f, back + 0.015f},
          true);
    b.box(x, {-0.3f, desk_top + 0.12f, back + 0.015f}, {0.3f, desk_top + 0.47f, back + 0.045f});
    b.box(x, {-0.22f, desk_top, back + 0.25f}, {0.22f, desk_top + 0.02f, back + 0.4f}, true);
}

void add_cabinet(SceneBuilder& b, const Xform& x, float width, float depth, float height,
                 uint32_t body, uint32_t handle) {
    b.use(body);
    b.box(x, {-width / 2, 0, -depth / 2}, {width / 2, height, depth / 2}, true);
    b.use(handle);
    for (float side : {-1.0f, 1.0f}) {
        const float hx = side * 0.04f;
        b.box(x, {hx - 0.01f, height * 0.45f, depth / 2}, {hx + 0.01f, height * 0.65f,
                                                          depth / 2 + 0.02f});
    }
}

}  // namespace

// ---- the Cornell box -------------------------------------------------------------------------

Scene make_cornell_box() {
    Scene scene;
    SceneBuilder b(scene);
    const uint32_t white = b.material("White", kCornellWhite);
    const uint32_t red = b.material("Red", kCornellRed);
    const uint32_t green = b.material("Green", kCornellGreen);
    const uint32_t light = b.material("Light", kLightReflectance, kLightRadiance);

    // The published data is already right-handed and Y up (red wall at +x, camera looking +z).
    auto mm = [](float x, float y, float z) { return Vec3f(x, y, z) * 0.001f; };
    const Vec3f up(0, 1, 0), down(0, -1, 0);

    b.use(white);
    b.begin_object("floor");
    b.quad(mm(552.8f, 0, 0), mm(0, 0, 0), mm(0, 0, 559.2f), mm(549.6f, 0, 559.2f), up);
    b.end_object();

    // The ceiling with a hole where the light is (x 213..343, z 227..332), so the light does not
    // coincide with the ceiling surface.
    b.begin_object("ceiling");
    const float cy = 548.8f;
    b.quad(mm(556, cy, 0), mm(556, cy, 227), mm(0, cy, 227), mm(0, cy, 0), down);
    b.quad(mm(556, cy, 332), mm(556, cy, 559.2f), mm(0, cy, 559.2f), mm(0, cy, 332), down);
    b.quad(mm(213, cy, 227), mm(213, cy, 332), mm(0, cy, 332), mm(0, cy, 227), down);
    b.quad(mm(556, cy, 227), mm(556, cy, 332), mm(343, cy, 332), mm(343, cy, 227), down);
    b.end_object();

    b.begin_object("back_wall");
    b.quad(mm(549.6f, 0, 559.2f), mm(0, 0, 559.2f), mm(0, cy, 559.2f), mm(556, cy, 559.2f),
           {0, 0, -1});
    b.end_object();

    b.use(red);
    b.begin_object("left_wall");
    b.quad(mm(552.8f, 0, 0), mm(549.6f, 0, 559.2f), mm(556, cy, 559.2f), mm(556, cy, 0),
           {-1, 0, 0});
    b.end_object();

    b.use(green);
    b.begin_object("right_wall");
    b.quad(mm(0, 0, 559.2f), mm(0, 0, 0), mm(0, cy, 0), mm(0, cy, 559.2f), {1, 0, 0});
    b.end_object();

    // Blocks: the published top and four sides (no bottom); each side faces away from the
    // block's vertical axis.
    auto block = [&](const char* name, float height, const Vec3f (&corners)[4]) {
        b.use(white);
        b.begin_object(name);
        Vec3f centre{};
        for (const Vec3f& c : corners) centre += c * 0.25f;
        b.quad(mm(corners[0].x, height, corners[0].z), mm(corners[1].x, height, corners[1].z),
               mm(corners[2].x, height, corners[2].z), mm(corners[3].x, height, corners[3].z), up);
        for (int i = 0; i < 4; ++i) {
            const Vec3f a = corners[i], c = corners[(i + 1) % 4];
            const Vec3f out = (a + c) * 0.5f - centre;
            b.quad(mm(a.x, 0, a.z), mm(a.x, height, a.z), mm(c.x, height, c.z), mm(c.x, 0, c.z),
                   {out.x, 0, out.z});
        }
        b.end_object();
    };
    const Vec3f short_block[4] = {{130, 0, 65}, {82, 0, 225}, {240, 0, 272}, {290, 0, 114}};
    const Vec3f tall_block[4] = {{423, 0, 247}, {265, 0, 296}, {314, 0, 456}, {472, 0, 406}};
    block("short_block", 165.0f, short_block);
    block("tall_block", 330.0f, tall_block);

    b.use(light);
    b.begin_object("light");
    b.quad(mm(343, cy, 227), mm(343, cy, 332), mm(213, cy, 332), mm(213, cy, 227), down);
    b.end_object();

    // The published camera: 35 mm focal length, 25 x 25 mm film.
    Camera camera;
    camera.eye = mm(278, 273, -800);
    camera.forward = {0, 0, 1};
    camera.up = {0, 1, 0};
    camera.yfov = 2.0f * std::atan(12.5f / 35.0f);
    camera.aspect = 1.0f;
    scene.camera = camera;
    return scene;
}

namespace {

// The materials shared by the furnished generators: the Cornell walls, the light, and furniture.
struct FurniturePalette {
    uint32_t white, red, green, light, wood, fabric, metal, shade;
    std::vector<uint32_t> books;
};

FurniturePalette add_furniture_palette(SceneBuilder& b) {
    FurniturePalette p;
    p.white = b.material("White", kCornellWhite);
    p.red = b.material("Red", kCornellRed);
    p.green = b.material("Green", kCornellGreen);
    p.light = b.material("Light", kLightReflectance, kLightRadiance);
    p.wood = b.material("Wood", {0.42f, 0.27f, 0.15f});
    p.fabric = b.material("Fabric", {0.20f, 0.30f, 0.55f});
    p.metal = b.material("Metal", {0.55f, 0.55f, 0.57f});
    p.shade = b.material("LampShade", {0.85f, 0.80f, 0.65f});
    p.books = {b.material("BookRed", {0.55f, 0.08f, 0.07f}),
               b.material("BookBlue", {0.08f, 0.15f, 0.45f}),
               b.material("BookOchre", {0.65f, 0.45f, 0.12f}),
               b.material("BookGrey", {0.35f, 0.35f, 0.33f}),
               b.material("BookGreen", {0.10f, 0.32f, 0.15f})};
    return p;
}

}  // namespace

// ---- the furnished room ----------------------------------------------------------------------

Scene make_furnished_room(int tessellation) {
    const int tess = std::clamp(tessellation, 1, 64);
    const float width = 6.0f, depth = 5.0f, height = 3.0f;
    auto cells = [tess](float metres) { return std::max(1, int(std::lround(metres * tess))); };

    Scene scene;
    SceneBuilder b(scene);
    const FurniturePalette palette = add_furniture_palette(b);

    // The room: x in [0, 6], z in [0, 5], y in [0, 3]; every surface faces inwards.
    b.use(palette.white);
    b.begin_object("floor");
    b.grid({0, 0, 0}, {width, 0, 0}, {0, 0, depth}, cells(width), cells(depth), {0, 1, 0});
    b.end_object();
    b.begin_object("ceiling");
    b.grid({0, height, 0}, {width, 0, 0}, {0, 0, depth}, cells(width), cells(depth), {0, -1, 0});
    b.end_object();
    b.begin_object("wall_front");
    b.grid({0, 0, 0}, {width, 0, 0}, {0, height, 0}, cells(width), cells(height), {0, 0, 1});
    b.end_object();
    b.begin_object("wall_back");
    b.grid({0, 0, depth}, {width, 0, 0}, {0, height, 0}, cells(width), cells(height), {0, 0, -1});
    b.end_object();
    b.use(palette.red);
    b.begin_object("wall_left");
    b.grid({0, 0, 0}, {0, 0, depth}, {0, height, 0}, cells(depth), cells(height), {1, 0, 0});
    b.end_object();
    b.use(palette.green);
    b.begin_object("wall_right");
    b.grid({width, 0, 0}, {0, 0, depth}, {0, height, 0}, cells(depth), cells(height), {-1, 0, 0});
    b.end_object();

    // A 1.2 x 0.8 m emitting panel 1 cm below the ceiling, facing down.
    b.use(palette.light);
    b.begin_object("ceiling_light");
    b.quad({2.4f, height - 0.01f, 2.1f}, {3.6f, height - 0.01f, 2.1f},
           {3.6f, height - 0.01f, 2.9f}, {2.4f, height - 0.01f, 2.9f}, {0, -1, 0});
    b.end_object();

    int chair_count = 0;
    auto chair = [&](Vec3f at, Vec3f look_at) {
        b.begin_object("chair_" + std::to_string(chair_count++));
        add_chair(b, Xform::facing(at, look_at.x - at.x, look_at.z - at.z), palette.metal, palette.fabric);
        b.end_object();
    };

    // A dining table with four chairs, and a smaller table turned by 90 degrees with two.
    const Vec3f table0(2.0f, 0, 3.1f), table1(4.5f, 0, 1.5f);
    b.use(palette.wood);
    b.begin_object("table_0");
    add_table(b, Xform{table0}, 1.6f, 0.9f, 0.75f);
    b.end_object();
    for (float dx : {-0.4f, 0.4f})
        for (float side : {-1.0f, 1.0f}) chair(table0 + Vec3f(dx, 0, side * 0.7f), table0);
    b.use(palette.wood);
    b.begin_object("table_1");
    add_table(b, Xform::facing(table1, 1, 0), 1.2f, 0.8f, 0.75f);
    b.end_object();
    for (float side : {-1.0f, 1.0f}) chair(table1 + Vec3f(side * 0.65f, 0, 0), table1);

    // A bookshelf against the front wall (its front faces +z, into the room), and its books.
    const Xform shelf_frame = Xform::facing({1.8f, 0, 0.2f}, 0, 1);
    b.use(palette.wood);
    b.begin_object("shelf_0");
    const std::vector<float> boards = add_shelf(b, shelf_frame, 1.6f, 0.36f, 2.0f, 5);
    b.end_object();
    Rng rng(hash_seed(0x5eed, 1));
    b.begin_object("books_0");
    add_books(b, shelf_frame, 1.6f, 0.36f, boards, palette.books, rng);
    b.end_object();

    b.begin_object("lamp_0");
    add_floor_lamp(b, Xform{{5.4f, 0, 0.6f}}, palette.metal, palette.shade);
    b.end_object();

    b.use(palette.wood);
    b.begin_object("cabinet_0");
    add_cabinet(b, Xform::facing({5.75f, 0, 2.9f}, -1, 0), 1.0f, 0.45f, 0.9f, palette.wood, palette.metal);
    b.end_object();

    // In the back corner by the red wall, under the ceiling, looking down across the tables
    // towards the shelf, the lamp and the green wall: the side an automatic outside view
    // (hierarchy_picture.h) sees too.
    Camera camera;
    camera.eye = {0.35f, 2.6f, 4.65f};
    camera.forward = normalize(Vec3f(3.6f, 0.3f, 1.4f) - camera.eye);
    camera.up = {0, 1, 0};
    camera.yfov = 1.15f;
    scene.camera = camera;
    return scene;
}

// ---- the architectural scene -----------------------------------------------------------------

namespace {

constexpr float kRoomWidth = 6.0f;    // outer x extent of one room cell, m
constexpr float kRoomDepth = 5.0f;    // outer z extent
constexpr float kStorey = 3.0f;       // floor-to-floor height
constexpr float kCeiling = 2.8f;      // clear height; the 0.2 m slab is not modelled
constexpr float kHalfWall = 0.06f;    // half a wall's thickness
constexpr float kDoorWidth = 0.9f;
constexpr float kDoorHeight = 2.1f;

// One planned rectangle of a wall, floor or ceiling: origin + s*u + t*v, gridded later once the
// cell size that meets the triangle budget is known.
struct PlannedRect {
    Vec3f origin, u, v, facing;
    uint32_t object;  // index into PlannedSurface
};
struct PlannedSurface {
    std::string name;
    uint32_t material;
};

int grid_cells(float length, float cell) { return std::max(1, int(std::ceil(length / cell))); }

size_t grid_triangles(const std::vector<PlannedRect>& rects, float cell) {
    size_t n = 0;
    for (const PlannedRect& r : rects)
        n += 2 * size_t(grid_cells(length(r.u), cell)) * size_t(grid_cells(length(r.v), cell));
    return n;
}

// Door along the wall between two neighbouring cells: its start along the wall, the same for
// the rooms on both sides because it is hashed from the wall's identity alone.
float door_start(uint64_t seed, int storey, int axis, int i, int k, float wall_length) {
    Rng rng(hash_seed(seed, 0xD00D, uint64_t(storey), uint64_t(axis) * 65536 + uint64_t(i),
                      uint64_t(k)));
    return rng.range(0.4f, wall_length - kDoorWidth - 0.4f);
}

}  // namespace

Scene make_architectural_scene(size_t target_triangles, uint64_t seed) {
    Scene scene;
    SceneBuilder b(scene);
    const FurniturePalette palette = add_furniture_palette(b);
    const uint32_t floor_material = b.material("Floor", {0.45f, 0.40f, 0.35f});
    const uint32_t plastic = b.material("Plastic", {0.05f, 0.05f, 0.06f});

    // About 2,400 triangles per room: half furniture, half walls, floor and ceiling.
    const size_t target = std::max<size_t>(target_triangles, 1);
    const int rooms = int(std::max<size_t>(1, (target + 1200) / 2400));
    const int storeys = std::clamp(int(std::lround(std::cbrt(double(rooms)) / 2.0)), 1, 12);
    const int per_storey = (rooms + storeys - 1) / storeys;
    const int nx = int(std::ceil(std::sqrt(double(per_storey))));
    const int nz = (per_storey + nx - 1) / nx;
    auto room_exists = [&](int s, int i, int k) {
        if (s < 0 || s >= storeys || i < 0 || i >= nx || k < 0 || k >= nz) return false;
        return s * per_storey + k * nx + i < rooms;
    };
    const size_t furniture_budget_per_room = target / 2 / size_t(rooms);

    scene.p0.reserve(target + target / 8);
    scene.p1.reserve(target + target / 8);
    scene.p2.reserve(target + target / 8);
    scene.normal.reserve(target + target / 8);
    scene.area.reserve(target + target / 8);
    scene.material.reserve(target + target / 8);
    scene.object.reserve(target + target / 8);
    scene.source_vertices.reserve(target + target / 8);

    std::vector<PlannedSurface> surfaces;
    std::vector<PlannedRect> rects;
    const float inner_w = kRoomWidth - 2 * kHalfWall, inner_d = kRoomDepth - 2 * kHalfWall;

    for (int room = 0; room < rooms; ++room) {
        const int s = room / per_storey, i = (room % per_storey) % nx, k = (room % per_storey) / nx;
        const std::string tag = "s" + std::to_string(s) + "_x" + std::to_string(i) + "_z" +
                                std::to_string(k);
        // Room-local frame: the interior spans [0, inner_w] x [0, inner_d] from `base`.
        const Vec3f base(float(i) * kRoomWidth + kHalfWall, float(s) * kStorey,
                         float(k) * kRoomDepth + kHalfWall);
        Rng rng(hash_seed(seed, uint64_t(room)));

        // Walls: 0 at local z = 0, 1 at z = inner_d (along x); 2 at x = 0, 3 at x = inner_w
        // (along z). A wall shared with an existing neighbour has a door; a wall on the
        // building's outside has none. door[w] < 0: no door.
        float door[4];
        door[0] = room_exists(s, i, k - 1) ? door_start(seed, s, 0, i, k, inner_w) : -1;
        door[1] = room_exists(s, i, k + 1) ? door_start(seed, s, 0, i, k + 1, inner_w) : -1;
        door[2] = room_exists(s, i - 1, k) ? door_start(seed, s, 1, i, k, inner_d) : -1;
        door[3] = room_exists(s, i + 1, k) ? door_start(seed, s, 1, i + 1, k, inner_d) : -1;
        const uint32_t accent = rng.chance(0.5f) ? palette.red : palette.green;
        const int accent_wall = rng.below(4);
        for (int w = 0; w < 4; ++w) {
            const bool along_x = w < 2;
            const float len = along_x ? inner_w : inner_d;
            const Vec3f origin = base + (w == 1 ? Vec3f(0, 0, inner_d)
                                         : w == 3 ? Vec3f(inner_w, 0, 0) : Vec3f());
            const Vec3f dir = along_x ? Vec3f(1, 0, 0) : Vec3f(0, 0, 1);
            const Vec3f facing = w == 0 ? Vec3f(0, 0, 1) : w == 1 ? Vec3f(0, 0, -1)
                                 : w == 2 ? Vec3f(1, 0, 0) : Vec3f(-1, 0, 0);
            surfaces.push_back({"wall_" + tag + "_" + std::to_string(w),
                                w == accent_wall ? accent : palette.white});
            const uint32_t object = uint32_t(surfaces.size() - 1);
            const Vec3f up(0, kCeiling, 0);
            if (door[w] < 0) {
                rects.push_back({origin, dir * len, up, facing, object});
            } else {
                const float d0 = door[w], d1 = door[w] + kDoorWidth;
                rects.push_back({origin, dir * d0, up, facing, object});
                rects.push_back({origin + dir * d1, dir * (len - d1), up, facing, object});
                rects.push_back({origin + dir * d0 + Vec3f(0, kDoorHeight, 0), dir * kDoorWidth,
                                 Vec3f(0, kCeiling - kDoorHeight, 0), facing, object});
            }
        }
        surfaces.push_back({"floor_" + tag, floor_material});
        rects.push_back({base, {inner_w, 0, 0}, {0, 0, inner_d}, {0, 1, 0},
                         uint32_t(surfaces.size() - 1)});
        surfaces.push_back({"ceiling_" + tag, palette.white});
        rects.push_back({base + Vec3f(0, kCeiling, 0), {inner_w, 0, 0}, {0, 0, inner_d},
                         {0, -1, 0}, uint32_t(surfaces.size() - 1)});

        // Door jambs: the lower-index room of each pair closes the wall's thickness.
        for (int w : {1, 3}) {
            if (door[w] < 0) continue;
            b.use(palette.white);
            b.begin_object("door_" + tag + "_" + std::to_string(w));
            const Vec3f dir = w == 1 ? Vec3f(1, 0, 0) : Vec3f(0, 0, 1);
            const Vec3f normal = w == 1 ? Vec3f(0, 0, 1) : Vec3f(1, 0, 0);
            const Vec3f o = base + (w == 1 ? Vec3f(0, 0, inner_d) : Vec3f(inner_w, 0, 0)) +
                            dir * door[w];
            const Vec3f across = normal * (2 * kHalfWall), h(0, kDoorHeight, 0);
            const Vec3f e = dir * kDoorWidth;
            b.quad(o, o + across, o + across + h, o + h, dir);                  // start jamb
            b.quad(o + e, o + e + across, o + e + across + h, o + e + h, -dir);  // end jamb
            b.quad(o + h, o + h + across, o + h + across + e, o + h + e, {0, -1, 0});  // head
            b.end_object();
        }

        b.use(palette.light);
        b.begin_object("light_" + tag);
        const Vec3f lc = base + Vec3f(inner_w / 2, kCeiling - 0.01f, inner_d / 2);
        b.quad(lc + Vec3f(-0.6f, 0, -0.3f), lc + Vec3f(0.6f, 0, -0.3f), lc + Vec3f(0.6f, 0, 0.3f),
               lc + Vec3f(-0.6f, 0, 0.3f), {0, -1, 0});
        b.end_object();

        // ---- furniture, until this room's share of the budget is spent ----
        const size_t room_start = b.triangle_count();
        int piece = 0;
        auto has_budget = [&] {
            return b.triangle_count() - room_start < furniture_budget_per_room;
        };
        auto name = [&](const char* kind) { return std::string(kind) + "_" + tag + "_" +
                                                   std::to_string(piece++); };
        auto chair_at = [&](Vec3f local, Vec3f look_at) {
            if (!has_budget()) return;
            b.begin_object(name("chair"));
            add_chair(b, Xform::facing(base + local, look_at.x - local.x, look_at.z - local.z),
                      palette.metal, palette.fabric);
            b.end_object();
        };
        // Furniture against wall w, centred at `along` on it, `item_depth` deep: the frame's +z
        // faces into the room. False when the span would block that wall's door.
        auto wall_frame = [&](int w, float along, float item_width, float item_depth,
                              Xform& frame) {
            if (door[w] >= 0 && along + item_width / 2 > door[w] - 0.15f &&
                along - item_width / 2 < door[w] + kDoorWidth + 0.15f)
                return false;
            const float off = item_depth / 2 + 0.02f;
            const Vec3f local = w == 0 ? Vec3f(along, 0, off)
                                : w == 1 ? Vec3f(along, 0, inner_d - off)
                                : w == 2 ? Vec3f(off, 0, along) : Vec3f(inner_w - off, 0, along);
            const Vec3f into = w == 0 ? Vec3f(0, 0, 1) : w == 1 ? Vec3f(0, 0, -1)
                               : w == 2 ? Vec3f(1, 0, 0) : Vec3f(-1, 0, 0);
            frame = Xform::facing(base + local, into.x, into.z);
            return true;
        };
        auto shelves_along = [&](int w) {
            const float len = w < 2 ? inner_w : inner_d;
            const float shelf_w = rng.range(0.8f, 1.2f), shelf_d = 0.34f;
            const float shelf_h = rng.range(1.6f, 2.2f);
            const int boards = 4 + rng.below(2);
            for (float at = 0.3f + shelf_w / 2; at + shelf_w / 2 < len - 0.3f; at += shelf_w) {
                Xform frame;
                if (!has_budget()) return;
                if (!wall_frame(w, at, shelf_w, shelf_d, frame)) continue;
                b.use(palette.wood);
                b.begin_object(name("shelf"));
                const std::vector<float> tops =
                    add_shelf(b, frame, shelf_w, shelf_d, shelf_h, boards);
                b.end_object();
                if (!has_budget()) return;
                b.begin_object(name("books"));
                add_books(b, frame, shelf_w, shelf_d, tops, palette.books, rng);
                b.end_object();
            }
        };
        auto table_group = [&](Vec3f centre, float tw, float td) {
            if (!has_budget()) return;
            b.use(palette.wood);
            b.begin_object(name("table"));
            add_table(b, Xform{base + centre}, tw, td, 0.74f);
            b.end_object();
            const int per_side = std::max(1, int(tw / 0.65f));
            for (int c = 0; c < per_side; ++c) {
                const float x = centre.x - tw / 2 + tw * (float(c) + 0.5f) / float(per_side);
                for (float side : {-1.0f, 1.0f})
                    if (!rng.chance(0.15f))  // a missing chair now and then
                        chair_at({x + rng.range(-0.05f, 0.05f), 0,
                                  centre.z + side * (td / 2 + rng.range(0.2f, 0.35f))},
                                 {x, 0, centre.z});
            }
        };

        // A lamp first, so every room has one however small its budget. The first room is
        // always a meeting room, so even a one- or two-room building has a table and chairs.
        {
            const float cx = rng.chance(0.5f) ? 0.45f : inner_w - 0.45f;
            const float cz = rng.chance(0.5f) ? 0.45f : inner_d - 0.45f;
            b.begin_object(name("lamp"));
            add_floor_lamp(b, Xform{base + Vec3f(cx, 0, cz)}, palette.metal, palette.shade);
            b.end_object();
        }
        const int kind = room == 0 ? 0 : rng.below(3);
        if (kind == 0) {
            // Meeting room: a long table with chairs, shelves on one wall, cabinets on another.
            table_group({inner_w / 2 + rng.range(-0.3f, 0.3f), 0, inner_d / 2},
                        rng.range(1.8f, 3.2f), rng.range(0.9f, 1.2f));
            const int wall = rng.below(4);
            shelves_along(wall);
            for (float at : {0.9f, 2.2f}) {
                Xform frame;
                if (!has_budget() || !wall_frame(wall ^ 1, at, 1.0f, 0.45f, frame)) continue;
                b.begin_object(name("cabinet"));
                add_cabinet(b, frame, 1.0f, 0.45f, rng.range(0.8f, 1.2f), palette.wood, palette.metal);
                b.end_object();
            }
        } else if (kind == 1) {
            // Office: desks with monitors and chairs along the two long walls.
            for (int w : {0, 1}) {
                for (float at = 1.0f; at + 0.8f < inner_w; at += rng.range(1.6f, 2.0f)) {
                    Xform frame;
                    if (!has_budget()) break;
                    if (!wall_frame(w, at, 1.4f, 0.7f, frame)) continue;
                    b.use(palette.wood);
                    b.begin_object(name("desk"));
                    add_desk(b, frame, 1.4f, 0.7f);
                    b.end_object();
                    if (!has_budget()) break;
                    b.use(plastic);
                    b.begin_object(name("monitor"));
                    add_monitor(b, frame, 0.74f, 0.7f);
                    b.end_object();
                    // The chair stands in front of the desk, the sitter facing the wall.
                    const Vec3f seat = frame.point({rng.range(-0.1f, 0.1f), 0, 0.75f});
                    chair_at(seat - base, frame.point({0, 0, 0}) - base);
                }
            }
            shelves_along(2 + rng.below(2));
        } else {
            // Library: shelves on three walls, a reading table in the middle.
            const int skip = rng.below(4);
            for (int w = 0; w < 4; ++w)
                if (w != skip) shelves_along(w);
            table_group({inner_w / 2, 0, inner_d / 2}, 1.4f, 0.8f);
        }
    }

    // Grid the planned surfaces with the largest cell size whose triangle count still fits the
    // rest of the budget (the count is monotone in the cell size, so bisection finds it).
    const size_t used = b.triangle_count();
    const size_t remaining = target > used ? target - used : 0;
    float lo = 0.005f, hi = 100.0f;  // grid_triangles(hi) is the minimum, 2 per rect
    for (int iter = 0; iter < 60; ++iter) {
        const float mid = std::sqrt(lo * hi);
        if (grid_triangles(rects, mid) > remaining) lo = mid; else hi = mid;
    }
    // hi fits (or is the coarsest possible); lo may be closer to the target from above.
    const size_t count_hi = grid_triangles(rects, hi), count_lo = grid_triangles(rects, lo);
    const auto miss = [remaining](size_t count) {
        return count > remaining ? count - remaining : remaining - count;
    };
    const float cell = miss(count_lo) < miss(count_hi) ? lo : hi;

    size_t r = 0;
    for (uint32_t surface = 0; surface < surfaces.size(); ++surface) {
        b.use(surfaces[surface].material);
        b.begin_object(surfaces[surface].name);
        for (; r < rects.size() && rects[r].object == surface; ++r) {
            const PlannedRect& rect = rects[r];
            b.grid(rect.origin, rect.u, rect.v, grid_cells(length(rect.u), cell),
                   grid_cells(length(rect.v), cell), rect.facing);
        }
        b.end_object();
    }
    return scene;
}

namespace {

Scene furnace_scene(float reflectance, Vec3f emission, const char* name) {
    Scene scene;
    Material m;
    m.name = "furnace";
    m.reflectance = Vec3f(reflectance);
    m.emission = emission;
    scene.materials.push_back(m);
    SceneObject object;
    object.node = object.mesh = 0;
    object.name = name;
    scene.objects.push_back(object);
    return scene;
}

// Adds a triangle of object 0, its corners numbered 3t, 3t + 1, 3t + 2 (scene_generators.h).
void add_furnace_triangle(Scene& scene, Vec3f a, Vec3f b, Vec3f c) {
    const uint32_t t = uint32_t(scene.triangle_count());
    scene.add_triangle(a, b, c, 0, 0, {3 * t, 3 * t + 1, 3 * t + 2});
}

}  // namespace

Scene make_furnace_box(int cells, float reflectance, Vec3f emission) {
    cells = std::clamp(cells, 1, 64);
    Scene scene = furnace_scene(reflectance, emission, "furnace_box");
    const Vec3f o{0, 0, 0}, x{1, 0, 0}, y{0, 1, 0}, z{0, 0, 1};
    struct Face {
        Vec3f origin, u, v;  // front = u x v, into the cube
    };
    const Face faces[6] = {{o, x, y}, {o + z, y, x}, {o, y, z},
                           {o + x, z, y}, {o, z, x}, {o + y, x, z}};
    const float step = 1.0f / float(cells);
    for (const Face& f : faces)
        for (int i = 0; i < cells; ++i)
            for (int j = 0; j < cells; ++j) {
                const Vec3f a = f.origin + f.u * (float(i) * step) + f.v * (float(j) * step);
                const Vec3f b = a + f.u * step, c = b + f.v * step, d = a + f.v * step;
                add_furnace_triangle(scene, a, b, c);
                add_furnace_triangle(scene, a, c, d);
            }
    scene.objects[0].triangle_count = uint32_t(scene.triangle_count());
    return scene;
}

Scene make_furnace_sphere(int levels, float reflectance, Vec3f emission) {
    levels = std::clamp(levels, 0, 6);
    Scene scene = furnace_scene(reflectance, emission, "furnace_sphere");
    const Vec3f px{1, 0, 0}, nx{-1, 0, 0}, py{0, 1, 0}, ny{0, -1, 0}, pz{0, 0, 1}, nz{0, 0, -1};
    // The octahedron's faces, counter-clockwise seen from outside.
    std::vector<std::array<Vec3f, 3>> faces = {{px, py, pz}, {py, nx, pz}, {nx, ny, pz},
                                               {ny, px, pz}, {py, px, nz}, {nx, py, nz},
                                               {ny, nx, nz}, {px, ny, nz}};
    for (int l = 0; l < levels; ++l) {
        std::vector<std::array<Vec3f, 3>> finer;
        finer.reserve(faces.size() * 4);
        for (const auto& f : faces) {
            const Vec3f ab = normalize(f[0] + f[1]), bc = normalize(f[1] + f[2]),
                        ca = normalize(f[2] + f[0]);
            finer.push_back({f[0], ab, ca});
            finer.push_back({ab, f[1], bc});
            finer.push_back({ca, bc, f[2]});
            finer.push_back({ab, bc, ca});
        }
        faces = std::move(finer);
    }
    for (const auto& f : faces) add_furnace_triangle(scene, f[0], f[2], f[1]);  // facing in
    scene.objects[0].triangle_count = uint32_t(scene.triangle_count());
    return scene;
}

}  // namespace clusterbake
