// Test helper: the irradiance a baked GLB itself carries at given surface points, read from the
// file alone (no solver state), so a test can judge the product's output the way a renderer of
// the file sees it.
//
// The GLB is imported with the engine's importer (world-space triangles and, per corner, the
// primitive's vertex index), and each baked primitive's `_IRRADIANCE` accessor (FLOAT VEC3, one
// value per vertex) is read with tinygltf from the same bytes. For each probe the nearest output
// triangle that faces it is found by brute force (every triangle, exact in double), and its
// three corner values are interpolated barycentrically at the closest point on it (the probe's
// projection onto the triangle when that falls inside).
//
// "Faces" means dot(triangle normal, probe normal) > 0.5: a probe on a floor never takes the
// wall it touches, however close. A triangle of a doubleSided material carries one value for
// both of its sides (a bake with double_sided "brighter": the side it judged brighter,
// two_sided.h), and a renderer shows that value on both, so it faces a probe on either side
// (|dot| > 0.5); at equal distance a triangle whose front faces the probe wins. (With "both",
// each side is its own single-sided triangle.) A probe that no triangle faces gets NaN and is counted.
//
// Brute force costs probes x triangles closest-point tests: fine for tests (a few hundred probes,
// tens of thousands of triangles), not for a product path.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "clusterbake/probe.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake::testing {

struct GlbIrradianceAt {
    std::vector<Vec3f> irradiance;  // H per probe, W/m^2 per RGB channel; NaN when unmatched
    size_t unmatched = 0;           // probes that no output triangle faces
    size_t triangles = 0;           // triangles searched (the imported output's)
};

// kInvalidInput when the bytes do not import (the importer's message), or a triangle's
// primitive has no `_IRRADIANCE`, or it is not FLOAT VEC3 with one value per POSITION, or its
// bytes lie outside its buffer (each named by mesh and primitive).
Expected<GlbIrradianceAt> glb_irradiance_at(std::span<const uint8_t> glb,
                                            std::span<const Probe> probes);

}  // namespace clusterbake::testing
