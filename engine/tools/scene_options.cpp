#include "scene_options.h"

#include <charconv>
#include <cmath>
#include <cstdio>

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

Expected<SceneLight> apply_scene_options(Scene& scene, const std::string& scene_path,
                                         const SceneOptions& o) {
    for (const EmissionOverride& e : o.emission) {
        bool found = false;
        for (Material& m : scene.materials) {
            if (m.name != e.material) continue;
            m.emission = e.radiance;
            found = true;
        }
        if (!found) {
            std::string names;
            for (const Material& m : scene.materials)
                if (!m.name.empty()) names += (names.empty() ? "" : ", ") + m.name;
            return Status(StatusCode::kInvalidInput,
                          "--emission: " + scene_path + " has no material named '" + e.material +
                              "' (materials: " + (names.empty() ? "none named" : names) + ")");
        }
    }
    for (Material& m : scene.materials) m.emission = m.emission * o.emission_scale;
    SceneLight light;
    if (!o.sky_exr.empty()) {
        Expected<Sky> sky = Sky::load_exr(o.sky_exr);
        if (!sky) return sky.status();
        light.sky = std::move(*sky);
        if (o.has_sky) {
            std::vector<Vec3f> texels = light.sky.texels();
            for (Vec3f& t : texels) t = t * o.sky;
            light.sky = Sky::map(light.sky.width(), light.sky.height(), std::move(texels));
        }
    } else if (o.has_sky) {
        light.sky = Sky::constant(o.sky);
    }
    return light;
}

Status check_scene_has_light(const Scene& scene, const Sky& sky, const std::string& scene_path) {
    if (sky.emits()) return Status::ok();
    for (size_t t = 0; t < scene.triangle_count(); ++t)
        if (max_component(scene.materials[scene.material[t]].emission) > 0.0f) return Status::ok();
    for (const PunctualLight& l : scene.lights)
        if (l.intensity > 0.0f && max_component(l.color) > 0.0f) return Status::ok();
    return Status(StatusCode::kInvalidInput,
                  scene_path +
                      ": no light: no emissive material, no KHR_lights_punctual light and no "
                      "sky; add light with --emission NAME=R,G,B (naming a material of the "
                      "scene), --sky R,G,B or --sky-exr FILE");
}

}  // namespace clusterbake::cli
