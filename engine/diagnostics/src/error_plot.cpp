#include "clusterbake/error_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "easy_font.h"

namespace clusterbake {
namespace {

constexpr Rgb8 kWhite{255, 255, 255};
constexpr Rgb8 kInk{20, 20, 20};
constexpr Rgb8 kGrid{215, 215, 215};
constexpr Rgb8 kMinorGrid{238, 238, 238};
constexpr int kTextScale = 2;

void fill(ImageRgb8& image, int x0, int y0, int x1, int y1, Rgb8 color) {
    for (int y = std::max(0, y0); y < std::min(image.height, y1); ++y)
        for (int x = std::max(0, x0); x < std::min(image.width, x1); ++x) image.at(x, y) = color;
}

int text_width(const std::string& text) {
    std::string copy = text;
    return stb_easy_font_width(copy.data()) * kTextScale;
}
constexpr int kTextHeight = 7 * kTextScale;

// Text with its top-left corner at (x, y); `vertical` turns it 90 degrees counter-clockwise
// (reading bottom to top) about that corner, for the y axis label.
void draw_text(ImageRgb8& image, int x, int y, const std::string& text, Rgb8 color,
               bool vertical = false) {
    static thread_local std::vector<char> buffer(64 * 1024);
    std::string copy = text;
    const int quads =
        stb_easy_font_print(0, 0, copy.data(), nullptr, buffer.data(), int(buffer.size()));
    for (int q = 0; q < quads; ++q) {
        // Each quad is 4 vertices of 16 bytes (x, y, z float; rgba); corners 0 and 2 are
        // opposite.
        float v0[2], v2[2];
        std::memcpy(v0, buffer.data() + size_t(q) * 64, 8);
        std::memcpy(v2, buffer.data() + size_t(q) * 64 + 32, 8);
        const int u0 = int(std::lround(std::min(v0[0], v2[0]) * kTextScale));
        const int u1 = int(std::lround(std::max(v0[0], v2[0]) * kTextScale));
        const int w0 = int(std::lround(std::min(v0[1], v2[1]) * kTextScale));
        const int w1 = int(std::lround(std::max(v0[1], v2[1]) * kTextScale));
        if (vertical)
            fill(image, x + w0, y - u1, x + w1, y - u0, color);
        else
            fill(image, x + u0, y + w0, x + u1, y + w1, color);
    }
}

// "0.001" .. "1000" for the decades near 1, "1e-5" beyond: short labels that read at a glance.
std::string decade_label(int exponent) {
    if (exponent >= 0 && exponent <= 3) return "1" + std::string(size_t(exponent), '0');
    if (exponent < 0 && exponent >= -3) return "0." + std::string(size_t(-exponent - 1), '0') + "1";
    return "1e" + std::to_string(exponent);
}

bool drawable(const PlotPoint& p) {
    return std::isfinite(p.x) && std::isfinite(p.y) && p.x > 0.0 && p.y > 0.0;
}

// Whole decades [lo, hi] around [min, max] (log10 values); a single value gets one on each side.
void decade_range(double min_log, double max_log, int& lo, int& hi) {
    lo = int(std::floor(min_log));
    hi = int(std::ceil(max_log));
    if (hi <= lo) {
        --lo;
        ++hi;
    }
}

// A line `thickness` pixels wide from (x0, y0) to (x1, y1), clipped to the clip rectangle.
struct Clip {
    int x0, y0, x1, y1;
};
void draw_line(ImageRgb8& image, double x0, double y0, double x1, double y1, Rgb8 color,
               int thickness, const Clip& clip) {
    const int steps = std::max(1, int(std::ceil(std::max(std::fabs(x1 - x0), std::fabs(y1 - y0)))));
    for (int i = 0; i <= steps; ++i) {
        const double t = double(i) / steps;
        const int x = int(std::lround(x0 + (x1 - x0) * t)) - thickness / 2;
        const int y = int(std::lround(y0 + (y1 - y0) * t)) - thickness / 2;
        fill(image, std::max(x, clip.x0), std::max(y, clip.y0), std::min(x + thickness, clip.x1),
             std::min(y + thickness, clip.y1), color);
    }
}

}  // namespace

Status ErrorPlotOptions::validate() const {
    if (width < 200 || width > 8192 || height < 200 || height > 8192)
        return {StatusCode::kInvalidInput, "error plot: size " + std::to_string(width) + " x " +
                                               std::to_string(height) +
                                               " is outside [200, 8192]"};
    return Status::ok();
}

Expected<ImageRgb8> draw_error_plot(std::span<const PlotSeries> series,
                                    const ErrorPlotOptions& options) {
    if (Status s = options.validate(); !s) return s;
    ImageRgb8 image(options.width, options.height, kWhite);

    double min_x = HUGE_VAL, max_x = -HUGE_VAL, min_y = HUGE_VAL, max_y = -HUGE_VAL;
    for (const PlotSeries& s : series)
        for (const PlotPoint& p : s.points) {
            if (!drawable(p)) continue;
            min_x = std::min(min_x, std::log10(p.x));
            max_x = std::max(max_x, std::log10(p.x));
            min_y = std::min(min_y, std::log10(p.y));
            max_y = std::max(max_y, std::log10(p.y));
        }
    if (min_x > max_x) min_x = max_x = min_y = max_y = -1.0;  // nothing drawable: 0.01 .. 1
    int x_lo, x_hi, y_lo, y_hi;
    decade_range(min_x, max_x, x_lo, x_hi);
    decade_range(min_y, max_y, y_lo, y_hi);

    // The plot area: room on the left for the y labels, below for the x labels.
    // On the right, room for half of a last decade label such as "1000".
    const int left = 40 + text_width("0.001") + 10;
    const int right = options.width - 20 - text_width("1000") / 2;
    const int top = options.title.empty() ? 20 : 20 + kTextHeight + 10;
    const int bottom = options.height - (kTextHeight * 2 + 30);
    const auto px = [&](double log_x) { return left + (log_x - x_lo) / (x_hi - x_lo) * (right - left); };
    const auto py = [&](double log_y) { return bottom - (log_y - y_lo) / (y_hi - y_lo) * (bottom - top); };

    // Grid: decades, and 2..9 within each while they are far enough apart to read.
    const bool x_minor = (right - left) / (x_hi - x_lo) >= 60;
    const bool y_minor = (bottom - top) / (y_hi - y_lo) >= 60;
    for (int k = x_lo; k <= x_hi; ++k) {
        if (x_minor && k < x_hi)
            for (int m = 2; m <= 9; ++m) {
                const int x = int(std::lround(px(k + std::log10(double(m)))));
                fill(image, x, top, x + 1, bottom, kMinorGrid);
            }
        const int x = int(std::lround(px(k)));
        fill(image, x, top, x + 1, bottom, kGrid);
        fill(image, x, bottom, x + 1, bottom + 6, kInk);
        const std::string label = decade_label(k);
        draw_text(image, x - text_width(label) / 2, bottom + 10, label, kInk);
    }
    for (int k = y_lo; k <= y_hi; ++k) {
        if (y_minor && k < y_hi)
            for (int m = 2; m <= 9; ++m) {
                const int y = int(std::lround(py(k + std::log10(double(m)))));
                fill(image, left, y, right, y + 1, kMinorGrid);
            }
        const int y = int(std::lround(py(k)));
        fill(image, left, y, right, y + 1, kGrid);
        fill(image, left - 6, y, left, y + 1, kInk);
        const std::string label = decade_label(k);
        draw_text(image, left - 10 - text_width(label), y - kTextHeight / 2, label, kInk);
    }
    // Axes, then the labels and title.
    fill(image, left, top, left + 2, bottom + 1, kInk);
    fill(image, left, bottom, right, bottom + 2, kInk);
    draw_text(image, (left + right - text_width(options.x_label)) / 2,
              options.height - kTextHeight - 10, options.x_label, kInk);
    draw_text(image, 10, (top + bottom + text_width(options.y_label)) / 2, options.y_label, kInk,
              /*vertical=*/true);
    // Centred on the image, not the plot area, and never starting left of the margin: a long
    // title was cut at both ends.
    if (!options.title.empty())
        draw_text(image, std::max(4, (options.width - text_width(options.title)) / 2), 12,
                  options.title, kInk);

    // The series: polylines with a square marker on every point.
    const Clip clip{left + 2, top, right, bottom};
    for (const PlotSeries& s : series) {
        bool have_previous = false;
        double last_x = 0.0, last_y = 0.0;
        for (const PlotPoint& p : s.points) {
            if (!drawable(p)) continue;
            const double x = px(std::log10(p.x)), y = py(std::log10(p.y));
            if (have_previous) draw_line(image, last_x, last_y, x, y, s.color, 3, clip);
            fill(image, std::max(int(std::lround(x)) - 4, clip.x0),
                 std::max(int(std::lround(y)) - 4, clip.y0),
                 std::min(int(std::lround(x)) + 5, clip.x1),
                 std::min(int(std::lround(y)) + 5, clip.y1), s.color);
            have_previous = true;
            last_x = x;
            last_y = y;
        }
    }

    // The legend, top right inside the plot area, on a white box so the grid does not cross it.
    if (!series.empty()) {
        int widest = 0;
        for (const PlotSeries& s : series) widest = std::max(widest, text_width(s.name));
        const int row = kTextHeight + 8, swatch = 24;
        const int box_w = widest + swatch + 30, box_h = int(series.size()) * row + 12;
        const int bx = right - box_w - 10, by = top + 10;
        fill(image, bx - 1, by - 1, bx + box_w + 1, by + box_h + 1, kInk);
        fill(image, bx, by, bx + box_w, by + box_h, kWhite);
        for (size_t i = 0; i < series.size(); ++i) {
            const int y = by + 8 + int(i) * row;
            fill(image, bx + 8, y + kTextHeight / 2 - 1, bx + 8 + swatch, y + kTextHeight / 2 + 2,
                 series[i].color);
            draw_text(image, bx + 16 + swatch, y, series[i].name, kInk);
        }
    }
    return image;
}

}  // namespace clusterbake
