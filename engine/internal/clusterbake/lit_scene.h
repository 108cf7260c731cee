// Lighting (clusterbake.h) applied to a scene: the emission overrides and scales written into
// its materials, the punctual lights scaled, and the sky made. The bake does this to its own
// copy of the scene; the diagnostics (the path tracer's reference) do it to theirs, so one
// request means the same light in the solver and in the reference.
#pragma once

#include "clusterbake/clusterbake.h"
#include "clusterbake/scene.h"
#include "clusterbake/sky.h"
#include "clusterbake/status.h"

namespace clusterbake {

// Errors as validate(Lighting, Scene) but for "no light"; `scene` is left changed only on
// success.
Expected<Sky> apply_lighting(const Lighting& lighting, Scene& scene);

// kNothingToBake, saying how to add light, when a lit scene (apply_lighting's) has none: no
// drawn emissive triangle, no punctual light with intensity, no sky. validate(Lighting, Scene)
// is apply_lighting on a copy and then this.
Status require_light(const Scene& lit_scene, const Sky& sky);

}  // namespace clusterbake
