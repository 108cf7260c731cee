// Hierarchical radiosity with clustering (paper section 3; DESIGN.md section 5).
//
// Radiometry (DESIGN.md 3): per RGB channel, emitted exitance E = pi * Le, irradiance H,
// radiosity B = E + rho * H, and H_p = sum_q F_pq V_pq B_q. The solver starts from a single
// self-link on the root cluster, refines links where the refinement oracle asks for it
// (replacing a link by links to the children of its larger side: cluster children, or the 4
// midpoint sub-triangles of a surface element), and solves by Gauss-Seidel sweeps that gather,
// push down and pull up in one recursive pass. Refinement and solving alternate until a round
// refines no link, or fewer than 0.1% of them.
//
// Transport on a link:
//   - surface <- surface: the analytic point-to-triangle form factor averaged over sample points
//     of the receiver (form_factor.h), times visibility;
//   - anything involving a cluster: directional (paper 3.2). The sender's intensity toward the
//     receiver sums its triangles' B * A * cos / pi; a receiving cluster passes the (intensity,
//     position) pairs of its links down to its surfaces, each of which weighs them by its own
//     cosine and distance (the paper's two-traversal gather).
//
// Refinement oracles (RadiositySettings::oracle): error-driven (default) and BF. Each link keeps
// bounds [t_lower, t_upper] on its transport coefficient (form-factor range times a visibility
// interval, radiosity.cpp says how); with the sender's B bounds (min and max B of the leaves
// below, propagated like B) they bound the irradiance the link carries, and a link whose gap,
// weighted by the receiver's reflectance (at least 0.25), exceeds eps times the brightest
// reflecting surface's B is refined. The same gaps summed per leaf give the error estimate.
//
// Direct light (direct_light.h): punctual lights and the sky are evaluated per leaf with shadow
// rays and added to its gathered irradiance, so they bounce; leaves across which punctual light
// changes by more than the threshold are split.
//
// Energy normalisation. Coarse links, the receiver-sampled form factors and the cluster
// transfers' oriented-point approximation do not sum exactly to the hemisphere a point sees;
// measured on a closed unit box, the raw transport over-delivered by 0.3% (one bounce) to 1.1%
// per bounce, which a stiff scene amplifies by 1 / (1 - rho) (12% at rho 0.9). So after each
// refinement a coverage pass gathers with B = 1 everywhere: each leaf's coverage c is what its
// links see of its hemisphere. A leaf none of whose escape rays (direct_light.h) leaves the
// scene is enclosed, its true coverage is 1, and its gathered irradiance is scaled by 1 / c
// (raised by at most 1.5); any other leaf is only capped at c <= 1. No leaf can then gather more
// than its hemisphere, which keeps stiff scenes stable, and a closed furnace comes out exact
// (B = E / (1 - rho) to 1e-5 at rho 0.9999). One factor for all of a leaf's links
// (Normalisation::kProportional) has a cost: where coarse links from surfaces that never carry
// light (black walls) over-cover a leaf, it takes a little from the leaf's real light too. Worst
// in the shared Cornell box's 1 cm gap between lamp and ceiling: a ceiling leaf there has own
// links covering 0.997 of its hemisphere (to the lamp) and inherits 0.02 to 0.17 more from its
// ancestors' links (to walls the lamp hides from it), so the rescale takes up to 15% of the
// lamp's light, and the gap's inter-reflection (amplification 3.4) makes it 15-20% dark.
// Normalisation::kInheritedFirst (the default) takes over-coverage from the inherited links
// first (they are the coarser ones) and fixes the gap (sharp_changes_test.cpp: -26% with
// proportional normalisation, -3% with both defaults). Alone it raises the Cornell box's RMS error
// (2.2% to 3.6%): it uncovers a surplus of about 3% that came from elements straddling the lamp's
// edge, half in the bright gap and half in the room, which the dark gap was hiding. With the
// sharp-change subdivision below, which removes those, the two together bring the Cornell box to
// 1.3% at eps 0.01 against 3.0% with neither (docs/report/cornell). An enclosed leaf's
// under-coverage, likewise, is made up from its inherited links first: scaling up its own
// links as well, which are the accurate ones, created energy where the coarse links under-cover
// (a closed box with black walls absorbed 1.012 of the emitted power, against 1.0014 now and
// 1.0023 with proportional normalisation; the room with a 1e6 dynamic range 1.015, now 0.997).
// A leaf's gather is summed in double, its own links apart from its ancestors', and the two
// factors applied in double: 1 / (1 - rho) amplifies any difference between the coverage
// pass's sums and a solve's, which float rounds differently (by about 1e-6 over hundreds of
// links); in float a sphere furnace at rho 0.999 was 2.8e-3 off with inherited-first, and a box
// at 0.9999 1.2e-3 (now 1.3e-5 and 3.5e-4; the float B itself bounds the latter).
// RadiositySettings::ignore_sharp_changes gives the earlier defaults back, for comparison.
//
// Sharp changes. The minimum element area bounds the cost, but where B jumps across a leaf it
// also bounds the accuracy, however small eps is. With sharp_change_levels > 0 a leaf at the
// minimum area may still split (a quarter of the area each time) when its siblings' B differ by
// more than 20% and by far more than the threshold, or when it straddles a near contact: short
// segments along its normal from its corners and centre disagree on whether something blocks
// them (the outline of a lamp hanging 1 cm below a ceiling, of a slab over a cavity). Both are
// decided at refinement time, on the serial path, so the result does not depend on the thread
// count. Without inherited-first normalisation they make the Cornell box darker (its gap loses
// more light over more leaves), so the two go together.
//
// Stiff convergence: after each Gauss-Seidel sweep an ambient term (Cohen et al. 1988) adds the
// light still under way, estimated from the sweep's change (radiosity.cpp, ambient_term), and a
// solve stops only when that estimate, like the change itself, is below the tolerance: a closed
// box at rho 0.999 converges in 10 sweeps, 0.9999 in 36; a closed sphere at 0.9999 in 15.
//
// Scope: one-sided surfaces only (front = CCW); two_sided.h makes twins of double-sided ones
// before the solve. Threads: refinement evaluates each level's links in parallel (form factors
// and shadow rays, link_evaluator.h) and decides them in order; the direct light is TBB-parallel;
// the sweeps are single-threaded (radiosity.cpp, sweep(), says why). The result
// does not depend on the thread count.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "clusterbake/cluster_tree.h"
#include "clusterbake/element_hierarchy.h"
#include "clusterbake/progress.h"
#include "clusterbake/scene.h"
#include "clusterbake/sky.h"
#include "clusterbake/status.h"
#include "clusterbake/visibility.h"

namespace clusterbake {

// What a solve leaves that does not depend on the light: the element subdivision, the links with
// their transport coefficients and bounds (form factors and visibility), and which elements
// straddle a near contact. A later solve of the same geometry and tree under other emission,
// sky, punctual lights or reflectances starts from it (RadiositySettings::start): it computes
// the direct light again, solves over these links, then refines further only where the new
// light makes the oracle ask for it. Opaque; defined in radiosity.cpp. It points at the tree it
// was solved over, which must outlive it.
struct SolvedLinks;

struct RadiositySettings {
    // How links are judged (DESIGN.md 5): kError, the error-driven oracle (bounds on each link's
    // transport; the default), or kBf, BF refinement (Hanrahan et al. 1991), for comparison.
    enum class Oracle { kError, kBf };
    Oracle oracle = Oracle::kError;
    // The methods the error report (issue "error against run time") compares; the defaults are
    // the product's. kIsotropic: a cluster sends one average intensity, sum B A / (4 pi), in
    // every direction, and receives one irradiance at its centre (its surfaces' mean cosine, 1/4,
    // for every surface below), as Smits et al.'s (1994) isotropic clusters; kDirectional sums
    // its triangles' cosines toward each receiver and lets each receiving surface weigh the light
    // by its own (paper 3.2).
    enum class ClusterTransfer { kDirectional, kIsotropic };
    ClusterTransfer cluster_transfer = ClusterTransfer::kDirectional;
    // kGaussSeidel: each sweep reads the radiosities it has already updated; kJacobi: each sweep
    // reads those of the previous sweep only (its gather, push and pull see no value of its own).
    enum class Iteration { kGaussSeidel, kJacobi };
    Iteration iteration = Iteration::kGaussSeidel;
    // The ambient-term correction after each sweep (radiosity.cpp, ambient_term), with
    // either iteration; off only to measure the plain iterations.
    bool ambient_correction = true;
    // kRootSelfLink: one self-link on the root cluster (the paper's point: no quadratic phase);
    // kQuadratic: first a link between every pair of input triangles that face each other
    // (Hanrahan et al. 1991), refined from there; for scenes of at most
    // kMaxQuadraticTriangles triangles.
    enum class InitialLinking { kRootSelfLink, kQuadratic };
    InitialLinking initial_linking = InitialLinking::kRootSelfLink;
    static constexpr size_t kMaxQuadraticTriangles = 4096;
    // Refinement threshold, relative to the B of the brightest reflecting surface (of the
    // emitters' before any is lit): the error-driven oracle refines a link while its weighted
    // bound gap exceeds eps times that, BF while F_upper * B_sender does. Range (0, 1].
    // Default 0.002. On the Cornell box of ../shared (docs/report/cornell: 300 probes gathered
    // at their points, against a 262144-path reference, its noise removed) the RMS error is
    // 1.7%, 1.36%, 1.26%, 1.25% and 1.14% at eps 0.03, 0.01, 0.003, 0.002 and 0.001, in 0.72,
    // 1.75, 4.1, 5.3 and 7.8 s; with ignore_sharp_changes() 4.5%, 3.0%, 1.9%, 2.0% and 2.2%,
    // where below 0.003 the minimum element area, not eps, bounded it. (It was
    // chosen as the coarsest eps within 5% when dark probes and the reference's noise still
    // counted and probes on double-sided blocks gathered their own twins: eps 0.01 then
    // measured 7.5%.)
    double eps = 0.002;
    // Surface elements are not split below this fraction of the scene's total area, except at
    // sharp changes (below). (0, 1].
    double min_area_fraction = 1e-5;
    // How many more times (a quarter of the area each) a leaf at the minimum area may still
    // split where the light changes sharply at its own scale: its siblings' B differ sharply,
    // or it straddles a near contact (see "Sharp changes" above). 0 = never. Range [0, 8].
    static constexpr int kSharpLevels = 2;
    int sharp_change_levels = kSharpLevels;
    // How a leaf's over- and under-coverage is removed (see "Energy normalisation" above):
    // kInheritedFirst (the default) from its ancestors' links before its own; kProportional
    // from all of its links alike.
    enum class Normalisation { kInheritedFirst, kProportional };
    Normalisation normalisation = Normalisation::kInheritedFirst;
    // The earlier defaults, for comparison (`clusterbake bake --no-sharp`, the report's
    // "no_sharp" line): proportional normalisation, no split below the minimum area.
    void ignore_sharp_changes() {
        normalisation = Normalisation::kProportional;
        sharp_change_levels = 0;
    }
    // Gauss-Seidel: a solve ends when the largest change of B in a sweep falls below
    // tolerance times the largest B. Range (0, 1). Default 1e-4.
    double tolerance = 1e-4;
    // The tolerance of the solves between refinement rounds, per unit of eps (never below
    // `tolerance`): they only feed the oracle, which compares link errors with eps times the
    // scene's B, so B known to a tenth of that steers it as well as B fully converged; the last
    // solve goes on to `tolerance`. Measured on ../shared's subpass scene under a sky at eps 0.3:
    // 351 sweeps and a 49 s solve with every solve to 1e-4, 205 and 36 s with 0.1, the links
    // within 0.3%. 0: every solve to `tolerance`. Range [0, 1].
    double guiding_tolerance_per_eps = 0.1;
    int max_sweeps = 500;           // per solve; range [1, 1e6]
    int max_refine_rounds = 8;      // refine <-> solve alternations; range [1, 100]
    int form_factor_samples = 4;    // receiver points per surface link (sampling.h patterns)
    // Shadow rays (visibility.h), not owned; null: everything sees everything (convex scenes,
    // tests). A link's visibility is the fraction of its sample segments found unoccluded.
    const Visibility* visibility = nullptr;
    // Light from outside the geometry (sky.h), not owned; null or Kind::kNone: no sky.
    const Sky* sky = nullptr;
    // Sky rays per leaf element (cosine-weighted, stratified); also estimate which directions
    // escape the scene. Range [1, 4096].
    int sky_samples = 64;
    // An anytime bake: once this many seconds have passed since the solve began, no link is
    // refined any more; the current links are solved and the result is returned with its error
    // estimate (stats.cut_short). 0 = no limit. Range [0, 1e9].
    double max_seconds = 0.0;
    // Re-lighting: start from a solve of the same tree (not owned; null = from the root's
    // self-link). Its eps, oracle, cluster transfer, initial linking and sharp-change settings
    // must be these (compatible_start says whether they are).
    const SolvedLinks* start = nullptr;
    // Return this solve's links in RadiositySolution::links, to re-light from later.
    bool keep_links = false;

    Status validate() const;
};

// Whether `links` can start a solve of `tree` with `settings` (the same tree and the settings
// that shape the links); `why` says why not.
bool compatible_start(const SolvedLinks& links, const ClusterTree& tree,
                      const RadiositySettings& settings, std::string* why = nullptr);
size_t link_count(const SolvedLinks& links);
// The senders that receiver element e gathers from over its own links (not its ancestors'):
// over e and its ancestors, the solver's partition of everything that sends e light. Elements
// beyond those of the solve (split later) have none.
size_t linked_sender_count(const SolvedLinks& links, uint32_t e);
uint32_t linked_sender(const SolvedLinks& links, uint32_t e, size_t i);

struct RadiosityStats {
    size_t links = 0;
    size_t elements = 0;            // surface elements that are leaves of the element tree
    size_t sweeps = 0;              // Gauss-Seidel sweeps over all solves
    size_t ambient_corrections = 0; // ambient-term corrections of stiff solves
    size_t refine_rounds = 0;
    size_t shadow_rays = 0;         // segments sent to the Visibility backend
    double final_change = 0.0;      // largest relative change of B in the last sweep
    size_t direct_rays = 0;         // shadow and sky segments of the direct light
    size_t enclosed_elements = 0;   // leaves no escape direction left (normalised to 1)
    double normalisation_min = 1.0; // the range of the energy normalisation factors
    double normalisation_max = 1.0;
    // The error estimate from the link bounds: the area-weighted mean over the leaves of the
    // summed transport gaps of the links reaching them, relative to the mean irradiance; and
    // the largest leaf's gap, relative to the same mean.
    double error_estimate = 0.0;
    double error_estimate_max = 0.0;
    bool cut_short = false;         // max_seconds ran out: refinement stopped early
    size_t reused_links = 0;        // links the solve started from (RadiositySettings::start)
};

struct RadiositySolution {
    ElementHierarchy elements;
    std::vector<Vec3f> radiosity;   // B per element id (leaves solved, inner nodes pulled)
    std::vector<Vec3f> irradiance;  // H per element id (leaves; inner nodes area averages)
    RadiosityStats stats;
    std::shared_ptr<const SolvedLinks> links;  // with RadiositySettings::keep_links

    // Area-weighted averages over one input triangle's elements.
    Vec3f triangle_radiosity(uint32_t triangle) const;
    Vec3f triangle_irradiance(uint32_t triangle) const;
    // triangle_irradiance of every scene triangle, in order.
    std::vector<Vec3f> triangle_irradiances() const;
};

Expected<RadiositySolution> solve_radiosity(const Scene& scene, const ClusterTree& tree,
                                            const RadiositySettings& settings = {},
                                            const Progress* progress = nullptr);

}  // namespace clusterbake
