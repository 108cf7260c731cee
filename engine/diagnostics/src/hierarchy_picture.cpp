#include "clusterbake/hierarchy_picture.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include <tbb/parallel_for.h>

#include "clusterbake/check.h"
#include "easy_font.h"
#include "rasterizer.h"


namespace clusterbake {

Status HierarchyPictureOptions::validate() const {
    for (size_t i = 0; i < levels.size(); ++i)
        if (levels[i] < 0 || levels[i] > 65535)
            return {StatusCode::kInvalidInput, "hierarchy picture: levels[" + std::to_string(i) +
                                                   "] = " + std::to_string(levels[i]) +
                                                   " is outside [0, 65535]"};
    if (panel_width < 16 || panel_width > 8192 || panel_height < 16 || panel_height > 8192)
        return {StatusCode::kInvalidInput, "hierarchy picture: panel size " +
                                               std::to_string(panel_width) + " x " +
                                               std::to_string(panel_height) +
                                               " is outside [16, 8192]"};
    if (columns < 0 || columns > 64)
        return {StatusCode::kInvalidInput, "hierarchy picture: columns = " +
                                               std::to_string(columns) + " is outside [0, 64]"};
    if (levels.empty() && !shaded_panel)
        return {StatusCode::kInvalidInput, "hierarchy picture: no panels (no levels, no shaded)"};
    if (!(wash_out >= 0 && wash_out <= 1))
        return {StatusCode::kInvalidInput, "hierarchy picture: wash_out is outside [0, 1]"};
    if (!(line_width >= 0.5f && line_width <= 16))
        return {StatusCode::kInvalidInput, "hierarchy picture: line_width is outside [0.5, 16]"};
    if (!(hidden_edge_opacity >= 0 && hidden_edge_opacity <= 1))
        return {StatusCode::kInvalidInput,
                "hierarchy picture: hidden_edge_opacity is outside [0, 1]"};
    if (view && (!is_finite(view->eye) || length(view->forward) == 0 ||
                 !(view->yfov > 0.01f && view->yfov < 3.1f)))
        return {StatusCode::kInvalidInput,
                "hierarchy picture: view needs a finite eye, a forward direction and yfov in "
                "(0.01, 3.1) rad"};
    return Status::ok();
}

std::vector<uint32_t> hierarchy_cut(const ClusterTree& tree, int level) {
    std::vector<uint32_t> cut;
    if (tree.empty()) return cut;
    std::vector<std::pair<uint32_t, int>> stack{{0u, 0}};
    while (!stack.empty()) {
        const auto [node, depth] = stack.back();
        stack.pop_back();
        if (depth >= level || tree.is_leaf(node)) {
            cut.push_back(node);
            continue;
        }
        // Right first so the left subtree comes out first: depth-first order.
        stack.push_back({tree.right_child(node), depth + 1});
        stack.push_back({tree.left_child(node), depth + 1});
    }
    return cut;
}

namespace {

using detail::Frame;
using detail::View;

constexpr Vec3f kBackground{0.80f, 0.80f, 0.80f};

Vec3f shade(const Scene& scene, size_t t, const View& v, bool cull, bool& visible) {
    visible = true;
    const uint32_t mi = scene.material[t];
    const Material* m = mi < scene.materials.size() ? &scene.materials[mi] : nullptr;
    Vec3f n = scene.normal[t];
    const bool back = detail::is_back_face(scene, t, v);
    const bool double_sided = m && m->double_sided;
    if (back && !double_sided) {
        if (cull) {
            visible = false;
            return {};
        }
        return Vec3f(0.04f);  // the unlit back of a one-sided surface
    }
    if (back) n = -n;
    if (m && max_component(m->emission) > 0) return m->emission / max_component(m->emission);
    const Vec3f rho = m ? m->reflectance : Vec3f(0.8f);
    // A key light from the viewer's upper left plus a weak headlight and ambient: every face
    // orientation gets its own brightness, so flat shading shows the shapes.
    const Vec3f key = normalize(v.up * 0.8f - v.right * 0.45f - v.forward * 0.5f);
    const float light = 0.22f + 0.63f * std::max(0.0f, dot(n, key)) +
                        0.15f * std::max(0.0f, -dot(n, v.forward));
    return rho * light;
}

Frame render_scene(const Scene& scene, const View& v, bool cull) {
    Frame f(v.width, v.height, kBackground);
    for (size_t t = 0; t < scene.triangle_count(); ++t) {
        const Vec3f cam[3] = {v.to_camera(scene.p0[t]), v.to_camera(scene.p1[t]),
                              v.to_camera(scene.p2[t])};
        if (cam[0].z < v.near && cam[1].z < v.near && cam[2].z < v.near) continue;
        bool visible;
        const Vec3f colour = shade(scene, t, v, cull, visible);
        if (!visible) continue;
        detail::draw_triangle(v, cam, colour, f);
    }
    return f;
}

// Liang-Barsky: clips the segment a + t (b - a) to the rectangle; false when nothing is left.
bool clip_segment(Vec3f& a, Vec3f& b, float x0, float y0, float x1, float y1) {
    float t0 = 0, t1 = 1;
    const float dx = b.x - a.x, dy = b.y - a.y;
    const float p[4] = {-dx, dx, -dy, dy};
    const float q[4] = {a.x - x0, x1 - a.x, a.y - y0, y1 - a.y};
    for (int i = 0; i < 4; ++i) {
        if (p[i] == 0) {
            if (q[i] < 0) return false;
            continue;
        }
        const float r = q[i] / p[i];
        if (p[i] < 0) t0 = std::max(t0, r); else t1 = std::min(t1, r);
        if (t0 > t1) return false;
    }
    const Vec3f d = b - a;
    b = a + d * t1;
    a = a + d * t0;
    return true;
}

struct LineStyle {
    Vec3f colour;
    float half_width;
    float hidden_opacity;
};

void blend(Vec3f& dst, Vec3f src, float alpha) { dst = dst * (1 - alpha) + src * alpha; }

// An antialiased line of constant width from camera-space a to b, composited over `out`; pixels
// behind the surface in `frame` are drawn at hidden_opacity.
void draw_line(Vec3f a, Vec3f b, const View& v, const Frame& frame, const LineStyle& style,
               std::vector<Vec3f>& out) {
    if (a.z < v.near && b.z < v.near) return;
    if (a.z < v.near) a = a + (b - a) * ((v.near - a.z) / (b.z - a.z));
    if (b.z < v.near) b = b + (a - b) * ((v.near - b.z) / (a.z - b.z));
    Vec3f sa = v.project(a), sb = v.project(b);
    const float pad = style.half_width + 2;
    if (!clip_segment(sa, sb, -pad, -pad, float(v.width) + pad, float(v.height) + pad)) return;
    const bool x_major = std::fabs(sb.x - sa.x) >= std::fabs(sb.y - sa.y);
    // Step along the major axis; across it, coverage falls off with the perpendicular distance.
    if (!x_major) {
        std::swap(sa.x, sa.y);
        std::swap(sb.x, sb.y);
    }
    if (sa.x > sb.x) std::swap(sa, sb);
    const float dx = sb.x - sa.x, dy = sb.y - sa.y;
    const float slope = dx > 1e-6f ? dy / dx : 0.0f;
    const float cos_angle = 1.0f / std::sqrt(1.0f + slope * slope);
    const int major_size = x_major ? v.width : v.height;
    const int minor_size = x_major ? v.height : v.width;
    const int m0 = std::max(0, int(std::floor(sa.x))), m1 = std::min(major_size - 1,
                                                                         int(std::floor(sb.x)));
    const float reach = style.half_width / cos_angle + 1;
    for (int m = m0; m <= m1; ++m) {
        const float t = dx > 1e-6f ? std::clamp((float(m) + 0.5f - sa.x) / dx, 0.0f, 1.0f) : 0.0f;
        const float centre = sa.y + dy * t;
        const float iz = sa.z + (sb.z - sa.z) * t;
        const int n0 = std::max(0, int(std::floor(centre - reach)));
        const int n1 = std::min(minor_size - 1, int(std::floor(centre + reach)));
        for (int n = n0; n <= n1; ++n) {
            const float distance = std::fabs(float(n) + 0.5f - centre) * cos_angle;
            const float coverage = std::clamp(style.half_width + 0.5f - distance, 0.0f, 1.0f);
            if (coverage <= 0) continue;
            const int x = x_major ? m : n, y = x_major ? n : m;
            const size_t i = size_t(y) * v.width + x;
            // Box edges lie on the surfaces they bound: allow 2% of depth before calling an edge
            // hidden, or flat boxes would flicker in and out of their own walls.
            const bool hidden = iz < frame.inv_depth[i] * 0.98f;
            blend(out[i], style.colour, coverage * (hidden ? style.hidden_opacity : 1.0f));
        }
    }
}

using detail::linear_to_srgb8;
using detail::srgb_to_linear;

// A saturated colour per node, from a hash of its id, so neighbouring boxes differ.
Vec3f box_colour(uint32_t node) {
    uint64_t h = node * 0x9E3779B97F4A7C15ull;
    h ^= h >> 31;
    h *= 0xBF58476D1CE4E5B9ull;
    h ^= h >> 29;
    const float hue = float(h & 0xFFFF) / 65536.0f * 6.0f;
    const float sat = 0.75f + 0.25f * float((h >> 16) & 0xFF) / 255.0f;
    const float val = 0.70f + 0.25f * float((h >> 24) & 0xFF) / 255.0f;
    const int sector = int(hue) % 6;
    const float frac = hue - std::floor(hue);
    const float p = val * (1 - sat), q = val * (1 - sat * frac), r = val * (1 - sat * (1 - frac));
    Vec3f c;
    switch (sector) {
        case 0: c = {val, r, p}; break;
        case 1: c = {q, val, p}; break;
        case 2: c = {p, val, r}; break;
        case 3: c = {p, q, val}; break;
        case 4: c = {r, p, val}; break;
        default: c = {val, p, q}; break;
    }
    return {srgb_to_linear(c.x), srgb_to_linear(c.y), srgb_to_linear(c.z)};
}

void draw_box(const Bounds3f& b, const View& v, const Frame& frame, const LineStyle& style,
              std::vector<Vec3f>& out) {
    Vec3f c[8];
    int behind = 0;
    for (int i = 0; i < 8; ++i) {
        c[i] = v.to_camera({(i & 1) ? b.upper.x : b.lower.x, (i & 2) ? b.upper.y : b.lower.y,
                            (i & 4) ? b.upper.z : b.lower.z});
        behind += c[i].z < v.near;
    }
    if (behind == 8) return;
    static constexpr int kEdges[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                          {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
    for (const auto& e : kEdges) draw_line(c[e[0]], c[e[1]], v, frame, style, out);
}

// "level 12 (1893 boxes)" in black on a light box, at 2x the stb_easy_font size.
void draw_label(ImageRgb8& image, const std::string& text) {
    static thread_local std::vector<char> buffer(64 * 1024);
    std::string copy = text;
    const int scale = 2, margin = 6;
    const int quads = stb_easy_font_print(0, 0, copy.data(), nullptr, buffer.data(),
                                          int(buffer.size()));
    const int text_w = stb_easy_font_width(copy.data()) * scale;
    const int text_h = 7 * scale;
    for (int y = 0; y < text_h + 2 * margin && y < image.height; ++y)
        for (int x = 0; x < text_w + 2 * margin && x < image.width; ++x) {
            Rgb8& p = image.at(x, y);
            p = {uint8_t(p.r / 5 + 204), uint8_t(p.g / 5 + 204), uint8_t(p.b / 5 + 204)};
        }
    for (int q = 0; q < quads; ++q) {
        // Each quad is 4 vertices of 16 bytes (x, y, z float; rgba); its corners 0 and 2 are
        // opposite.
        float v0[2], v2[2];
        std::memcpy(v0, buffer.data() + size_t(q) * 64, 8);
        std::memcpy(v2, buffer.data() + size_t(q) * 64 + 32, 8);
        const int x0 = margin + int(std::lround(std::min(v0[0], v2[0]) * scale));
        const int x1 = margin + int(std::lround(std::max(v0[0], v2[0]) * scale));
        const int y0 = margin + int(std::lround(std::min(v0[1], v2[1]) * scale));
        const int y1 = margin + int(std::lround(std::max(v0[1], v2[1]) * scale));
        for (int y = std::max(0, y0); y < std::min(image.height, y1); ++y)
            for (int x = std::max(0, x0); x < std::min(image.width, x1); ++x)
                image.at(x, y) = {20, 20, 20};
    }
}

ImageRgb8 to_image(const std::vector<Vec3f>& linear, int width, int height) {
    ImageRgb8 image(width, height);
    for (size_t i = 0; i < linear.size(); ++i)
        image.pixels[i] = {linear_to_srgb8(linear[i].x), linear_to_srgb8(linear[i].y),
                           linear_to_srgb8(linear[i].z)};
    return image;
}

}  // namespace

Expected<HierarchyPicture> render_hierarchy_image(const Scene& scene, const ClusterTree& tree,
                                                  const HierarchyPictureOptions& options) {
    if (Status s = options.validate(); !s) return s;
    if (tree.empty())
        return Status(StatusCode::kInvalidInput, "hierarchy picture: the tree is empty");
    if (tree.triangle_count() != scene.triangle_count())
        return Status(StatusCode::kInvalidInput,
                      "hierarchy picture: the tree holds " + std::to_string(tree.triangle_count()) +
                          " triangles but the scene has " +
                          std::to_string(scene.triangle_count()));

    // The tree is trusted to be a build or a validated cache load; these O(n) checks only keep
    // a mismatched pair from reading out of bounds.
    if (tree.node_count() != 2 * tree.triangle_count() - 1)
        return Status(StatusCode::kInvalidInput, "hierarchy picture: the tree has " +
                                                     std::to_string(tree.node_count()) +
                                                     " nodes, expected 2 * triangles - 1");
    for (uint32_t t : tree.triangle_order)
        if (t >= scene.triangle_count())
            return Status(StatusCode::kInvalidInput,
                          "hierarchy picture: the tree names triangle " + std::to_string(t) +
                              " of a scene with " + std::to_string(scene.triangle_count()));

    const int w = options.panel_width, h = options.panel_height;
    const Camera camera = detail::choose_camera(scene, options.view ? &*options.view : nullptr,
                                                options.use_scene_camera, w, h);
    const View view = detail::make_view(camera, scene.bounds(), w, h);
    const Frame frame = render_scene(scene, view, options.cull_back_faces);

    // Per node: does any triangle below face the eye (or is double-sided)? Children follow their
    // parent in depth-first order, so one backward pass fills it bottom-up.
    std::vector<uint8_t> drawn(tree.node_count(), 1);
    if (options.cull_back_faces && options.skip_culled_boxes) {
        for (size_t i = tree.node_count(); i-- > 0;) {
            const uint32_t node = uint32_t(i);
            if (tree.is_leaf(node)) {
                const uint32_t t = tree.leaf_triangle(node);
                const uint32_t m = scene.material[t];
                const bool double_sided = m < scene.materials.size() &&
                                          scene.materials[m].double_sided;
                drawn[i] = double_sided || dot(scene.normal[t], scene.p0[t] - view.eye) <= 0;
            } else {
                drawn[i] = drawn[tree.left_child(node)] | drawn[tree.right_child(node)];
            }
        }
    }

    // The washed-out background for the box panels: desaturated and pulled towards light grey.
    std::vector<Vec3f> washed(frame.colour.size());
    for (size_t i = 0; i < washed.size(); ++i) {
        const Vec3f c = frame.colour[i];
        const float luma = 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z;
        const Vec3f grey = c * 0.4f + Vec3f(luma) * 0.6f;
        washed[i] = grey * (1 - options.wash_out) + Vec3f(0.85f) * options.wash_out;
    }

    const size_t panels = options.levels.size() + (options.shaded_panel ? 1 : 0);
    const int columns = options.columns > 0 ? options.columns : int(std::min<size_t>(3, panels));
    const int rows = int((panels + size_t(columns) - 1) / size_t(columns));
    const int gap = 4;
    HierarchyPicture result;
    result.view = camera;
    result.box_counts.resize(options.levels.size());
    result.image = ImageRgb8(columns * w + (columns + 1) * gap, rows * h + (rows + 1) * gap,
                             Rgb8{70, 70, 70});
    const LineStyle base_style{{}, 0.5f * options.line_width, options.hidden_edge_opacity};

    std::vector<ImageRgb8> images(panels);
    tbb::parallel_for(size_t(0), panels, [&](size_t p) {
        if (p == options.levels.size()) {
            images[p] = to_image(frame.colour, w, h);
            if (options.labels)
                draw_label(images[p], "shaded scene (" + std::to_string(scene.triangle_count()) +
                                          " triangles)");
            return;
        }
        const int level = options.levels[p];
        const std::vector<uint32_t> cut = hierarchy_cut(tree, level);
        result.box_counts[p] = cut.size();
        std::vector<Vec3f> canvas = washed;
        for (uint32_t node : cut) {
            if (!drawn[node]) continue;
            LineStyle style = base_style;
            style.colour = box_colour(node);
            draw_box(tree.nodes[node].bounds, view, frame, style, canvas);
        }
        images[p] = to_image(canvas, w, h);
        if (options.labels) {
            std::string label = "level " + std::to_string(level) + " (" +
                                std::to_string(cut.size()) + " boxes";
            if (cut.size() == tree.triangle_count()) label += ": all leaves";
            draw_label(images[p], label + ")");
        }
    });
    for (size_t p = 0; p < panels; ++p)
        result.image.blit(images[p], gap + int(p % size_t(columns)) * (w + gap),
                          gap + int(p / size_t(columns)) * (h + gap));
    return result;
}

Status render_hierarchy_picture(const Scene& scene, const ClusterTree& tree,
                                const HierarchyPictureOptions& options,
                                const std::string& png_path) {
    Expected<HierarchyPicture> picture = render_hierarchy_image(scene, tree, options);
    if (!picture) return picture.status();
    return write_png(picture->image, png_path);
}

}  // namespace clusterbake
