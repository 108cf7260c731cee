// A probe: a world-space point and a normal at which a bake's irradiance is read (probes.h
// evaluates it on a solution, path_tracer.h traces the reference there).
#pragma once

#include "clusterbake/vec.h"

namespace clusterbake {

struct Probe {
    Vec3d position{};
    Vec3d normal{0, 0, 1};  // unit length (the parser normalizes it)
};

}  // namespace clusterbake
