#include "scene_options.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>

#include "clusterbake/lit_scene.h"

namespace clusterbake::cli {

const std::string_view kSceneOptionsUsage =
    "  --emission        set the emitted radiance Le (glTF nits, linear RGB) of every material\n"
    "                    named NAME; repeatable\n"
    "  --emission-scale  multiply every material's emission per channel (after --emission)\n"
    "  --sky             a constant sky radiance R,G,B (nits) arriving from every direction\n"
    "                    that no geometry blocks\n"
    "  --sky-exr         an equirectangular OpenEXR sky map (+Y up; row 0 = zenith; the left\n"
    "                    edge looks along -Z); with --sky, the map is multiplied by R,G,B\n";

Expected<double> parse_number(std::string_view text, std::string_view what, double lo, double hi,
                              bool lo_open) {
    double value = 0.0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    const bool in_range = std::isfinite(value) && (lo_open ? value > lo : value >= lo) &&
                          value <= hi;
    if (text.empty() || error != std::errc() || end != text.data() + text.size() || !in_range) {
        char range[96];
        std::snprintf(range, sizeof range, "%c%g, %g]", lo_open ? '(' : '[', lo, hi);
        return Status(StatusCode::kInvalidInput, std::string(what) + ": expected a number in " +
                                                     range + ", got '" + std::string(text) + "'");
    }
    return value;
}

Expected<Vec3f> parse_rgb(std::string_view text, std::string_view what) {
    Vec3f rgb;
    size_t start = 0;
    for (int c = 0; c < 3; ++c) {
        const size_t comma = c < 2 ? text.find(',', start) : text.size();
        if (comma == std::string_view::npos)
            return Status(StatusCode::kInvalidInput, std::string(what) +
                                                         ": expected R,G,B, got '" +
                                                         std::string(text) + "'");
        Expected<double> v = parse_number(text.substr(start, comma - start), what, 0.0, 1e30,
                                          /*lo_open=*/false);
        if (!v) return v.status();
        rgb[c] = float(*v);
        start = comma + 1;
    }
    return rgb;
}

bool parse_scene_option(const std::string& arg, Args& args, SceneOptions& o, Status& error) {
    if (arg != "--emission" && arg != "--emission-scale" && arg != "--sky" && arg != "--sky-exr")
        return false;
    Expected<std::string> v = args.value_of(arg);
    if (!v) {
        error = v.status();
        return true;
    }
    if (arg == "--sky-exr") {
        o.sky_exr = *v;
    } else if (arg == "--sky" || arg == "--emission-scale") {
        Expected<Vec3f> rgb = parse_rgb(*v, arg);
        if (!rgb) {
            error = rgb.status();
            return true;
        }
        if (arg == "--sky") {
            o.has_sky = true;
            o.sky = *rgb;
        } else {
            o.emission_scale = *rgb;
        }
    } else {
        // The last '=' splits, so a material name may itself contain '='.
        const size_t eq = v->rfind('=');
        if (eq == std::string::npos || eq == 0) {
            error = Status(StatusCode::kInvalidInput,
                           "--emission: expected NAME=R,G,B, got '" + *v + "'");
            return true;
        }
        Expected<Vec3f> rgb =
            parse_rgb(std::string_view(*v).substr(eq + 1), "--emission " + v->substr(0, eq));
        if (!rgb) {
            error = rgb.status();
            return true;
        }
        o.emission.push_back({v->substr(0, eq), *rgb});
    }
    return true;
}

Expected<Lighting> lighting_of(const SceneOptions& o) {
    Lighting lighting;
    for (const EmissionOverride& e : o.emission) lighting.emission.push_back({e.material, e.radiance});
    lighting.emission_scale = o.emission_scale;
    if (o.has_sky) lighting.sky = o.sky;
    if (!o.sky_exr.empty()) {
        std::ifstream in(o.sky_exr, std::ios::binary);
        if (!in) return Status(StatusCode::kInvalidInput, "--sky-exr: cannot open " + o.sky_exr);
        lighting.sky_exr.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
        if (in.bad())
            return Status(StatusCode::kIoError, "--sky-exr: cannot read " + o.sky_exr);
        if (lighting.sky_exr.empty())
            return Status(StatusCode::kInvalidInput, "--sky-exr: " + o.sky_exr + " is empty");
    }
    return lighting;
}

Expected<SceneLight> apply_scene_options(Scene& scene, const std::string& scene_path,
                                         const SceneOptions& o) {
    Expected<Lighting> lighting = lighting_of(o);
    if (!lighting) return lighting.status();
    auto located = [&](const Status& s) {
        return Status(s.code(), scene_path + ": " + s.message());
    };
    Expected<Sky> sky = apply_lighting(*lighting, scene);
    if (!sky) return located(sky.status());
    if (Status s = require_light(scene, *sky); !s) return located(s);
    return SceneLight{std::move(*sky)};
}

}  // namespace clusterbake::cli
