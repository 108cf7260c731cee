// The scene options that every lighting command shares (bake, reference, report): emission
// overrides per material name, a per-channel emission scale, and the sky. Parsed the same way
// everywhere, so one scene description means the same light in the solver and in the reference.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "cli.h"
#include "clusterbake/clusterbake.h"
#include "clusterbake/scene.h"
#include "clusterbake/sky.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake::cli {

struct EmissionOverride {
    std::string material;
    Vec3f radiance;
};

struct SceneOptions {
    std::vector<EmissionOverride> emission;  // --emission NAME=R,G,B, repeatable
    Vec3f emission_scale{1.0f};              // --emission-scale R,G,B
    bool has_sky = false;                    // --sky R,G,B
    Vec3f sky{0.0f};
    std::string sky_exr;                     // --sky-exr FILE
};

// The usage lines of these options, for a command's --help.
extern const std::string_view kSceneOptionsUsage;  // for commands beside bake

// If `arg` is one of the scene options, takes its value from `args` into `options` and returns
// true (a bad value sets `error`); otherwise returns false and touches nothing.
bool parse_scene_option(const std::string& arg, Args& args, SceneOptions& options, Status& error);

// The Lighting these options describe (clusterbake.h), the sky map's file read.
Expected<Lighting> lighting_of(const SceneOptions& options);

// Applies the emission overrides and scale to `scene` and builds its sky (lit_scene.h), for
// the commands that work on a Scene of their own (reference, report). kInvalidInput, prefixed
// by the scene's path, for a material that no name matches and for a scene without any light.
struct SceneLight {
    Sky sky;
};
Expected<SceneLight> apply_scene_options(Scene& scene, const std::string& scene_path,
                                         const SceneOptions& options);

// A finite number in [lo, hi], or in (lo, hi] when lo_open; the message names `what`.
Expected<double> parse_number(std::string_view text, std::string_view what, double lo, double hi,
                              bool lo_open);
// "R,G,B": three finite numbers >= 0.
Expected<Vec3f> parse_rgb(std::string_view text, std::string_view what);

}  // namespace clusterbake::cli
