// The volumetric visibility estimate for cluster-to-cluster links (DESIGN.md section 5, after
// Sillion 1995, "A unified hierarchical algorithm for global illumination with scattering
// volumes and object clusters"): the scene's surfaces, seen from afar, act as an absorbing medium
// whose extinction coefficient kappa is the projected area of surface per unit volume, and the
// transmittance between two points is exp(-integral of kappa along the segment).
//
// The grid: a box over the scene, res.x * res.y * res.z voxels, each with
//     kappa = area_to_extinction * (triangle area inside the voxel) / (voxel volume)   [1/m]
// Area inside a voxel is exact: every triangle is clipped against the voxel slabs.
// area_to_extinction defaults to 1/4, Sillion's factor, from Cauchy's formula: a convex body of
// surface area S, in uniformly random orientation, casts a shadow of mean area S / 4. The
// surfaces of our scenes bound solids (furniture, walls of some thickness), so every silhouette
// is covered by two layers of surface, front and back, and 1/4 of the area is what blocks. (A
// single open sheet of area A casts A/2 on average, the mean of |cos|: use 1/2 for scenes of thin
// two-sided sheets such as foliage.)
//
// Transmittance walks the voxels along the segment (3D-DDA, Amanatides and Woo 1987) and sums
// kappa_i * l_i, l_i the length inside voxel i. The sender's and receiver's own volumes may be
// excluded (pass their cluster boxes): their self-occlusion is already part of the isotropic
// cluster model that sends and receives through their projected area, so counting their own
// extinction again would darken every cluster link twice. That exclusion is the usual practice
// for clusters; with no boxes given, the whole segment counts.
//
// Thread safety: a built grid is immutable; transmittance() may be called from any thread.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "clusterbake/bounds.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake {

struct ExtinctionGridOptions {
    // Voxels per axis; 0 = chosen from the triangle count: cubic voxels, about
    // cells_per_triangle * triangles of them in all (so ~ n^(1/3) per axis for a cube-shaped
    // scene), each axis clamped to [1, max_resolution]. Explicit values must be in [1, 1024].
    std::array<int, 3> resolution = {0, 0, 0};
    float cells_per_triangle = 1.0f;  // default 1: as many voxels as triangles; range (0, 64]
    int max_resolution = 128;         // default 128 (2M voxels, 8 MiB at most); range [1, 1024]
    // Projected area per unit of surface area (see above). Default 0.25; range (0, 1].
    float area_to_extinction = 0.25f;
    // The grid's box; default (empty): the scene's bounds, grown by 1e-4 of the diagonal (and at
    // least that much on flat axes) so that every triangle lies strictly inside.
    Bounds3f bounds;
};

class ExtinctionGrid {
public:
    // Builds the grid over all of `scene`'s triangles. kInvalidInput for out-of-range options,
    // kTooLarge when the voxels do not fit in memory. An empty scene gives an empty grid whose
    // transmittance is 1 everywhere. Parallel (TBB) and deterministic: the same scene and
    // options give the same bits whatever the thread count.
    static Expected<ExtinctionGrid> build(const Scene& scene,
                                          const ExtinctionGridOptions& options = {});

    // exp(-optical_depth(a, b, excluded)), in [0, 1]; 1 for a == b. Symmetric bit for bit.
    float transmittance(Vec3f a, Vec3f b, std::span<const Bounds3f> excluded = {}) const;

    // The integral of kappa along the segment a-b (dimensionless), leaving out the parts of the
    // segment inside any of the `excluded` boxes (at most 8; usually the sender's and the
    // receiver's cluster boxes). Parts outside the grid contribute nothing. Non-finite ends give
    // +inf (nothing gets through an undefined path). Computed in double; independent of the
    // direction of travel (a-b and b-a give the same bits).
    double optical_depth(Vec3f a, Vec3f b, std::span<const Bounds3f> excluded = {}) const;

    const Bounds3f& bounds() const { return bounds_; }
    std::array<int, 3> resolution() const { return resolution_; }
    Vec3f voxel_size() const { return voxel_size_; }
    size_t voxel_count() const { return kappa_.size(); }
    bool empty() const { return kappa_.empty(); }
    // kappa of voxel (x, y, z), 1/m; indices must be in range.
    float kappa(int x, int y, int z) const {
        return kappa_[(size_t(z) * resolution_[1] + y) * resolution_[0] + x];
    }
    // Sum of voxel areas (kappa * volume / area_to_extinction), m^2: equals the scene's total
    // triangle area up to rounding, since clipping conserves area.
    double total_area() const;

private:
    Bounds3f bounds_;
    std::array<int, 3> resolution_ = {0, 0, 0};
    Vec3f voxel_size_;
    float area_to_extinction_ = 0.25f;
    std::vector<float> kappa_;  // x fastest, then y, then z
};

// Builds the grid on first use, so scenes without cluster-to-cluster links never pay for it
// (DESIGN.md section 6). get() may be called from any number of threads; one builds, the others
// wait. The scene must outlive the first get().
class LazyExtinctionGrid {
public:
    LazyExtinctionGrid(const Scene& scene, ExtinctionGridOptions options = {});

    // The grid, or why it could not be built (the same Status on every call).
    Expected<const ExtinctionGrid*> get() const;
    // Whether get() has run (for the bake report: "extinction grid: not needed").
    bool built() const;

private:
    const Scene* scene_;
    ExtinctionGridOptions options_;
    mutable std::once_flag once_;
    mutable std::optional<Expected<ExtinctionGrid>> grid_;
    mutable std::atomic<bool> built_{false};
};

}  // namespace clusterbake
