// Lighting (clusterbake.h): validation, and its application to a scene (lit_scene.h).
#include <cmath>
#include <string>

#include "clusterbake/clusterbake.h"
#include "clusterbake/lit_scene.h"

namespace clusterbake {
namespace {

bool valid_rgb(Vec3f v) {
    for (int c = 0; c < 3; ++c)
        if (!std::isfinite(v[c]) || v[c] < 0.0f) return false;
    return true;
}

Status bad(const std::string& message) { return Status(StatusCode::kInvalidInput, message); }

std::string rgb_text(Vec3f v) {
    return std::to_string(v.x) + ", " + std::to_string(v.y) + ", " + std::to_string(v.z);
}

// Light that reaches the scene: a sky, a drawn emissive triangle, or a punctual light.
bool has_light(const Scene& scene, const std::vector<Material>& materials,
               const std::vector<PunctualLight>& lights, const Sky& sky) {
    if (sky.emits()) return true;
    for (const uint32_t m : scene.material)
        if (max_component(materials[m].emission) > 0.0f) return true;
    for (const PunctualLight& l : lights)
        if (l.intensity > 0.0f && max_component(l.color) > 0.0f) return true;
    return false;
}

Status no_light() {
    return Status(StatusCode::kNothingToBake,
                  "no light: no emissive material, no KHR_lights_punctual light and no sky; add "
                  "light with an emission override (--emission NAME=R,G,B naming a material of "
                  "the scene; \"emission\": {\"NAME\": [r, g, b]}), a sky (--sky R,G,B; "
                  "\"sky\": [r, g, b]) or a sky map (--sky-exr FILE)");
}

}  // namespace

Expected<Sky> apply_lighting(const Lighting& lighting, Scene& scene) {
    for (const Lighting::Emission& e : lighting.emission)
        if (!valid_rgb(e.radiance))
            return bad("emission '" + e.material + "': expected finite values >= 0, got " +
                       rgb_text(e.radiance));
    if (!valid_rgb(lighting.emission_scale))
        return bad("emission_scale: expected finite values >= 0, got " +
                   rgb_text(lighting.emission_scale));
    if (lighting.sky && !valid_rgb(*lighting.sky))
        return bad("sky: expected finite values >= 0, got " + rgb_text(*lighting.sky));
    if (!std::isfinite(lighting.light_scale) || lighting.light_scale < 0.0f)
        return bad("light_scale: expected a finite number >= 0, got " +
                   std::to_string(lighting.light_scale));

    std::vector<Material> materials = scene.materials;
    for (const Lighting::Emission& e : lighting.emission) {
        bool found = false;
        for (Material& m : materials) {
            if (m.name != e.material) continue;
            m.emission = e.radiance;
            found = true;
        }
        if (!found) {
            std::string names;
            for (const Material& m : materials)
                if (!m.name.empty()) names += (names.empty() ? "" : ", ") + m.name;
            return bad("emission: the scene has no material named '" + e.material +
                       "' (materials: " + (names.empty() ? "none named" : names) + ")");
        }
    }
    for (Material& m : materials) m.emission = m.emission * lighting.emission_scale;

    Sky sky;
    if (!lighting.sky_exr.empty()) {
        Expected<Sky> map = Sky::decode_exr(lighting.sky_exr, "sky map");
        if (!map) return map.status();
        sky = std::move(*map);
        if (lighting.sky) {
            std::vector<Vec3f> texels = sky.texels();
            for (Vec3f& t : texels) t = t * *lighting.sky;
            sky = Sky::map(sky.width(), sky.height(), std::move(texels));
        }
    } else if (lighting.sky) {
        sky = Sky::constant(*lighting.sky);
    }
    scene.materials = std::move(materials);
    for (PunctualLight& l : scene.lights) l.intensity *= lighting.light_scale;
    return sky;
}

Status validate(const Lighting& lighting, const Scene& scene) {
    Scene lit;  // the parts lighting changes: materials and lights
    lit.materials = scene.materials;
    lit.lights = scene.lights;
    Expected<Sky> sky = apply_lighting(lighting, lit);
    if (!sky) return sky.status();
    return has_light(scene, lit.materials, lit.lights, *sky) ? Status::ok() : no_light();
}

Status require_light(const Scene& lit_scene, const Sky& sky) {
    return has_light(lit_scene, lit_scene.materials, lit_scene.lights, sky) ? Status::ok()
                                                                             : no_light();
}

}  // namespace clusterbake
