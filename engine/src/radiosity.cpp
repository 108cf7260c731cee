// Hierarchical radiosity with clustering; see radiosity.h for the model.
#include "clusterbake/radiosity.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <optional>
#include <span>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "clusterbake/check.h"
#include "clusterbake/direct_light.h"
#include "clusterbake/form_factor.h"
#include "clusterbake/sampling.h"
#include "link_evaluator.h"
#include "sweep_links.h"

namespace clusterbake {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Links involving a cluster are kept only where the upper bound of their form factor is below
// this. Without such a bound, near cluster links (kept before the first solve, when their
// senders are still dark) made the architectural 10k scene diverge to infinity. Measured on it
// (eps 0.01, 2 cores, with the bound A_s / (pi d^2)): 0.1 -> 588k links, 12.5 s; 0.3 -> 369k
// links, 7.7 s; 0.9 -> 249k links, 4.6 s; the mean white-wall irradiance moved by 4% between
// 0.1 and 0.9.
constexpr double kMaxClusterFormFactor = 0.03;
// The error-driven oracle weighs a link's bound gap by the receiver's reflectance (its error in
// B is rho times its error in H) but never by less than this: the bake outputs H itself
// ("lighting" = H / pi), which must be right on a black floor too.
constexpr double kMinReceiverWeight = 0.25;
// The energy normalisation (see radiosity.h) raises an enclosed leaf's gathered irradiance by
// at most this factor; beyond it the links are too far off for a rescale to be trusted.
constexpr double kMaxNormalisation = 1.5;
// Sharp changes below the minimum element area (radiosity.h, "Sharp changes"). A leaf's
// siblings differ sharply when their B spans more than kSharpRelative of the largest and more
// than kSharpAbsolute times the refinement threshold; a leaf straddles a near contact when
// segments along its normal, kContactReach times its size long, from its corners and centre
// disagree on whether something blocks them. Measured on the Cornell box of ../shared (eps
// 0.01, docs/report/cornell's probes against a 65536-path reference): relative 0.2 gave 1.8%
// RMS, 0.5 gave 2.4%; an absolute floor of 30 or 100 gave the same (1.8%), and keeps small
// differences of dim surfaces from splitting them.
constexpr float kSharpRelative = 0.2f;
constexpr double kSharpAbsolute = 30.0;
constexpr float kContactReach = 2.0f;
// Refinement stops after a round that split fewer than this fraction of the links. Measured on
// the Cornell box of ../shared with --sharp: at eps 0.03 round 5 split 661 links of 1.02M and
// round 6 then 6 more; at eps 0.05 round 6 split 220 of 551k and round 7 one. Each such round
// costs 0.04-0.05 s (re-examining, packing and solving) for nothing the probes can see.
constexpr double kNegligibleSplits = 1e-3;

// The cost of preparing and solving one link relative to evaluating one pair, for max_seconds
// before a first solve has measured it (a ratio, so it holds on a slow machine or under the
// sanitizers as well). Measured 0.61 on a generated building (2.46 us a link, 4.02 us a pair);
// the prior takes 1, so that a first round cut short still ends in time.
constexpr double kPriorSolvedLinkPerEvaluatedPair = 1.0;

// Light that a receiving cluster passes down to its surfaces: an intensity (W/sr) leaving a
// point. Each surface below weighs it by its own cosine and distance.
struct PendingLight {
    Vec3f intensity;
    Vec3f position;
};

using Clock = std::chrono::steady_clock;

}  // namespace

struct SolvedLinks {
    ElementHierarchy elements;
    std::vector<std::vector<Link>> links;  // by receiver element
    std::vector<int8_t> near_contact;      // by element (Solver::near_contact_)
    std::vector<Vec3f> radiosity, irradiance;  // by element: where a re-lit solve starts
    // The settings that shaped the links.
    double eps;
    RadiositySettings::Oracle oracle;
    RadiositySettings::ClusterTransfer cluster_transfer;
    RadiositySettings::InitialLinking initial_linking;
    int sharp_change_levels;
    double min_area_fraction;
    int form_factor_samples;
};

bool compatible_start(const SolvedLinks& links, const ClusterTree& tree,
                      const RadiositySettings& s, std::string* why) {
    auto no = [&](const char* reason) {
        if (why) *why = reason;
        return false;
    };
    if (&links.elements.tree() != &tree) return no("solved over another hierarchy");
    if (links.eps != s.eps) return no("another eps");
    if (links.oracle != s.oracle) return no("another oracle");
    if (links.cluster_transfer != s.cluster_transfer) return no("another cluster transfer");
    if (links.initial_linking != s.initial_linking) return no("another initial linking");
    if (links.sharp_change_levels != s.sharp_change_levels) return no("other sharp settings");
    if (links.min_area_fraction != s.min_area_fraction) return no("another minimum area");
    if (links.form_factor_samples != s.form_factor_samples) return no("other form factor samples");
    return true;
}

size_t link_count(const SolvedLinks& links) {
    size_t n = 0;
    for (const auto& list : links.links) n += list.size();
    return n;
}

size_t linked_sender_count(const SolvedLinks& links, uint32_t e) {
    return e < links.links.size() ? links.links[e].size() : 0;
}

uint32_t linked_sender(const SolvedLinks& links, uint32_t e, size_t i) {
    return links.links[e][i].sender;
}

namespace {

class Solver {
public:
    Solver(const Scene& scene, const ClusterTree& tree, const RadiositySettings& settings,
           const Progress* progress)
        : scene_(scene), tree_(tree), settings_(settings), progress_(progress),
          elements_(settings.start ? settings.start->elements : ElementHierarchy(scene, tree)),
          direct_light_(scene, settings.sky, settings.visibility, settings.sky_samples),
          evaluator_(elements_, settings.visibility, settings.form_factor_samples),
          start_(Clock::now()) {}

    Expected<RadiositySolution> run() {
        elements_.rebind(scene_);
        initialise();
        if (settings_.start) {
            // Re-lighting: the links and their coefficients stay; the direct light, the
            // normalisation and the solve are done again for the new light.
            links_ = settings_.start->links;
            near_contact_ = settings_.start->near_contact;
            stats_.reused_links = link_count();
            // The sweeps start from the earlier solution rather than from the direct light:
            // Gauss-Seidel converges from any start, and the same light again then starts at
            // the fixed point and gives the earlier result (a start from the direct light
            // stopped up to 0.6% away on the furnished room, the tolerance being relative to
            // the lamps' B).
            radiosity_ = settings_.start->radiosity;
            irradiance_ = settings_.start->irradiance;
            has_solved_ = true;
        }
        if (Status s = prepare_leaves(); !s) return s;
        const uint32_t root = 0;
        // A solve that only guides the next round's refinement need not go to the final
        // tolerance (RadiositySettings::guiding_tolerance_per_eps); the last one does.
        const double guiding =
            std::max(settings_.tolerance, settings_.guiding_tolerance_per_eps * settings_.eps);
        double solved_to = 0.0;  // the tolerance of the last solve
        for (int round = 0; round < settings_.max_refine_rounds; ++round) {
            scale_ = refinement_scale();
            // A re-lit solve refines further only where the new light asks for more than a
            // negligible share of its links, the rule a cold solve stops by: the same light
            // again then gives the cold solve's result.
            if (round == 1 && settings_.start &&
                double(count_wanted()) < kNegligibleSplits * double(link_count()))
                break;
            ++stats_.refine_rounds;
            round_ = round;
            level_ = 0;
            if (progress_) progress_->report("refine", double(round) / settings_.max_refine_rounds);
            links_kept_ = 0;
            size_t refined = round > 0 ? refine_all() : settings_.start ? 0 : initial_links(root);
            if (round > 0 && !out_of_time()) refined += refine_direct_light();
            if (cancelled_) return Status(StatusCode::kCancelled, "radiosity refinement cancelled");
            if (settings_.visibility) {
                // The backend's errors are sticky; a failed pass's links cannot be trusted.
                if (Status s = settings_.visibility->status(); !s) return s;
            }
            if (round > 0 && refined == 0) break;
            const auto solve_start = Clock::now();
            if (Status s = prepare_leaves(); !s) return s;
            sweep_links_.build(elements_, links_);
            normalise();
            solved_to = guiding;
            if (Status s = solve(solved_to); !s) return s;
            seconds_per_solved_link_ =
                std::chrono::duration<double>(Clock::now() - solve_start).count() /
                double(std::max<size_t>(link_count(), 1));
            if (out_of_time()) break;
            // A round that split only a handful of links moved the solution too little for the
            // next to find more (kNegligibleSplits).
            if (round > 0 && double(refined) < kNegligibleSplits * double(link_count())) break;
        }
        // The links have not changed since the last solve: it goes on to the final tolerance.
        if (solved_to > settings_.tolerance) {
            if (Status s = solve(settings_.tolerance); !s) return s;
        }
        count_statistics();
        estimate_error();
        std::shared_ptr<const SolvedLinks> kept;
        if (settings_.keep_links)
            kept = std::make_shared<const SolvedLinks>(SolvedLinks{
                elements_, std::move(links_), std::move(near_contact_), radiosity_, irradiance_,
                settings_.eps,
                settings_.oracle, settings_.cluster_transfer, settings_.initial_linking,
                settings_.sharp_change_levels, settings_.min_area_fraction,
                settings_.form_factor_samples});
        RadiositySolution solution{std::move(elements_), std::move(radiosity_),
                                   std::move(irradiance_), stats_, std::move(kept)};
        return solution;
    }

private:
    void initialise() {
        double total_area = 0.0;
        for (float a : scene_.area) total_area += a;
        min_area_ = float(settings_.min_area_fraction * total_area);
        finest_area_ = std::ldexp(min_area_, -2 * settings_.sharp_change_levels);
        max_reflectance_ = 0.0;
        for (const Material& m : scene_.materials)
            max_reflectance_ = std::max(max_reflectance_, double(max_component(m.reflectance)));
        const size_t n = elements_.size();
        radiosity_.assign(n, Vec3f{});
        irradiance_.assign(n, Vec3f{});
        b_lower_.assign(n, Vec3f{});
        b_upper_.assign(n, Vec3f{});
        direct_.assign(n, Vec3f{});
        direct_spread_.assign(n, 0.0f);
        enclosed_.assign(n, 0);
        normaliser_.assign(n, 1.0);
        inherited_normaliser_.assign(n, 1.0);
        near_contact_.assign(n, kUnknown);
        lit_.assign(n, 0);
        links_.assign(n, {});
    }

    // Whether refinement must stop now for the bake to end within max_seconds: the time spent,
    // plus the evaluation of the pairs queued so far, plus the round's closing solve of the links
    // they and the kept links make, each at the rate this solve has measured.
    bool out_of_time() {
        if (settings_.max_seconds <= 0.0 || cut_short_) return cut_short_;
        const double spent = std::chrono::duration<double>(Clock::now() - start_).count();
        const double per_pair =
            pairs_evaluated_ > 0 ? evaluation_seconds_ / double(pairs_evaluated_) : 0.0;
        const double evaluation = double(queued_pairs_) * per_pair;
        const double per_link = seconds_per_solved_link_ > 0.0
                                    ? seconds_per_solved_link_
                                    : kPriorSolvedLinkPerEvaluatedPair * per_pair;
        const double closing_solve = double(links_kept_ + queued_pairs_) * per_link;
        if (spent + evaluation + closing_solve > settings_.max_seconds) cut_short_ = true;
        return cut_short_;
    }

    Vec3f emission(uint32_t e) const {
        return scene_.materials[elements_.material(e)].emission * float(kPi);
    }
    Vec3f reflectance(uint32_t e) const {
        return scene_.materials[elements_.material(e)].reflectance;
    }
    bool is_leaf_surface(uint32_t e) const {
        return elements_.is_surface(e) && elements_.child_count(e) == 0;
    }

    // The direct light (punctual lights, sky) of every leaf that has none yet, and whether it
    // is enclosed, in parallel: each leaf's rays depend only on the leaf. Leaves start at
    // B = E + rho * H_direct, so the first refinement already sees the sunlit surfaces as
    // senders. Then the B bounds of every cluster, bottom-up.
    Status prepare_leaves() {
        std::vector<uint32_t> todo;
        for (uint32_t e = 0; e < elements_.size(); ++e)
            if (is_leaf_surface(e) && !lit_[e]) todo.push_back(e);
        std::vector<DirectLightSample> samples(todo.size());
        std::atomic<size_t> done{0};
        tbb::parallel_for(tbb::blocked_range<size_t>(0, todo.size(), 64),
                          [&](const tbb::blocked_range<size_t>& range) {
                              for (size_t i = range.begin(); i < range.end(); ++i) {
                                  const uint32_t e = todo[i];
                                  samples[i] = direct_light_.evaluate(
                                      elements_.corners(e), elements_.normal(e),
                                      elements_.triangle(e), mix_bits(e));
                              }
                              done += range.size();
                          });
        if (settings_.visibility)
            if (Status s = settings_.visibility->status(); !s) return s;
        for (size_t i = 0; i < todo.size(); ++i) {
            const uint32_t e = todo[i];
            direct_[e] = samples[i].irradiance;
            direct_spread_[e] = samples[i].spread;
            enclosed_[e] = settings_.visibility && samples[i].escaped == 0.0f;
            lit_[e] = 1;
            stats_.direct_rays += samples[i].rays;
            if (!has_solved_) {
                radiosity_[e] = emission(e) + reflectance(e) * direct_[e];
                irradiance_[e] = direct_[e];
            }
        }
        pull_all(0);
        return Status::ok();
    }

    // Grows the per-element arrays after subdivisions; new surfaces inherit their parent's state.
    void grow_state() {
        const size_t old = radiosity_.size(), n = elements_.size();
        for (auto* v : {&radiosity_, &irradiance_, &b_lower_, &b_upper_, &direct_}) v->resize(n);
        direct_spread_.resize(n);
        enclosed_.resize(n);
        normaliser_.resize(n);
        inherited_normaliser_.resize(n);
        near_contact_.resize(n, kUnknown);
        lit_.resize(n, 0);
        links_.resize(n);
        for (size_t e = old; e < n; ++e) {
            const uint32_t p = elements_.parent(uint32_t(e));
            radiosity_[e] = radiosity_[p];
            irradiance_[e] = irradiance_[p];
            b_lower_[e] = radiosity_[p];
            b_upper_[e] = radiosity_[p];
            direct_[e] = direct_[p];
            direct_spread_[e] = 0.0f;
            enclosed_[e] = enclosed_[p];
            normaliser_[e] = normaliser_[p];
            inherited_normaliser_[e] = inherited_normaliser_[p];
        }
    }

    bool splittable(uint32_t e) const {
        if (elements_.is_cluster(e) || elements_.area(e) * 0.25f >= min_area_) return true;
        // Below the minimum area only where light changes sharply at the leaf's own scale.
        if (elements_.area(e) * 0.25f < finest_area_) return false;
        return siblings_differ_sharply(e) || straddles_near_contact(e);
    }

    // Whether the B of e and its siblings spans a sharp change (kSharpRelative, kSharpAbsolute).
    bool siblings_differ_sharply(uint32_t e) const {
        if (e == 0) return false;
        const uint32_t p = elements_.parent(e);
        if (!elements_.is_surface(p)) return false;
        float lo = INFINITY, hi = 0.0f;
        for (uint32_t k = 0; k < elements_.child_count(p); ++k) {
            const float b = max_component(radiosity_[elements_.child(p, k)]);
            lo = std::min(lo, b);
            hi = std::max(hi, b);
        }
        const float spread = hi - lo;
        return spread > kSharpRelative * hi && spread > kSharpAbsolute * settings_.eps * scale_;
    }

    // Whether a surface lies close in front of part of e but not of all of it: the outline of
    // a lamp hanging just below a ceiling, of a slab over a cavity, of a box standing on a
    // floor. On one side of it the leaf is in a cavity, on the other open, and its B jumps
    // there by as much as the cavity's inter-reflection makes. Computed once per element (its
    // geometry never changes), on the refinement's serial path.
    bool straddles_near_contact(uint32_t e) const {
        if (!settings_.visibility) return false;
        if (near_contact_[e] != kUnknown) return near_contact_[e] == 1;
        const std::array<Vec3f, 3>& c = elements_.corners(e);
        const Vec3f n = elements_.normal(e);
        const Vec3f centre = (c[0] + c[1] + c[2]) * (1.0f / 3.0f);
        const Vec3f reach = n * (kContactReach * std::sqrt(elements_.area(e)));
        const uint32_t t = elements_.triangle(e);
        std::array<ShadowSegment, 4> segments;
        for (int k = 0; k < 3; ++k) {
            const Vec3f x = c[size_t(k)] + (centre - c[size_t(k)]) * 0.1f;  // just inside
            segments[size_t(k)] = {x, x + reach, t, kNoTriangle};
        }
        segments[3] = {centre, centre + reach, t, kNoTriangle};
        std::array<uint8_t, 4> open{};
        settings_.visibility->visible(segments, open);
        const int count = open[0] + open[1] + open[2] + open[3];
        near_contact_[e] = (count > 0 && count < 4) ? 1 : 0;
        return near_contact_[e] == 1;
    }

    double largest_radiosity() const {
        return std::max(double(max_component(b_upper_[0])), 1e-30);
    }

    // The scale eps is relative to: the area-weighted mean B of the reflecting (non-emitting)
    // leaves once any is lit, so that neither a small bright lamp nor a hot spot right next to
    // it makes every other surface coarse; until then the brightest B of all (the emitters').
    double refinement_scale() const {
        double sum = 0.0, area = 0.0;
        for (uint32_t e = 0; e < elements_.size(); ++e)
            if (is_leaf_surface(e) && max_component(emission(e)) == 0.0f) {
                sum += double(elements_.area(e)) * max_component(radiosity_[e]);
                area += elements_.area(e);
            }
        return sum > 0.0 ? sum / area : largest_radiosity();
    }

    // The gap between the upper and lower bound of the irradiance a link may carry to any
    // point of its receiver, per channel, the largest.
    double transport_gap(const Link& l) const {
        const Vec3f hi = b_upper_[l.sender] * l.t_upper, lo = b_lower_[l.sender] * l.t_lower;
        return double(max_component(hi - lo));
    }

    // The refinement oracle (DESIGN.md 5), relative to the largest radiosity in the scene.
    //   kBf: the irradiance the link may carry, F * B_s, F the largest unoccluded point form
    //        factor over the receiver's samples for two surfaces, the upper bound where a
    //        cluster takes part (so a link whose samples are all blocked is still refined). As
    //        in classic BF the receiver's reflectance is not a factor.
    //   kError: the gap between the link's upper and lower transport bounds, weighted by the
    //        receiver's reflectance (at least kMinReceiverWeight).
    bool should_refine(uint32_t r, const Link& l) const {
        const double threshold = settings_.eps * scale_;
        if (settings_.oracle == RadiositySettings::Oracle::kBf)
            return double(max_component(b_upper_[l.sender])) * l.t_upper > threshold;
        const double weight = elements_.is_surface(r)
                                  ? std::max(kMinReceiverWeight, double(max_component(reflectance(r))))
                                  : 1.0;
        return weight * transport_gap(l) > threshold;
    }

    // Refinement, breadth first: all pairs of a level are evaluated in parallel batches (the
    // costly part: form factors and shadow rays, reading the hierarchy only), then kept or split
    // one by one in order, which subdivides elements and yields the next level's pairs. So the
    // links, and the bake, are the same for any thread count.
    size_t refine_pairs(std::vector<ElementPair> pairs) {
        size_t split = 0;
        std::vector<std::optional<Link>> links;
        std::vector<uint8_t> wanted;
        std::vector<ElementPair> next;
        while (!pairs.empty() && !cancelled_) {
            // How many levels a round takes is not known ahead: each one moves the bar half
            // of the way to the round's end, so a long round still shows progress.
            // Within a level, the evaluation's batches move the bar from this level's start
            // toward its end: the deep levels of a large scene take minutes each.
            const double level_start =
                (round_ + 1 - std::ldexp(1.0, -level_)) / settings_.max_refine_rounds;
            const double level_end =
                (round_ + 1 - std::ldexp(1.0, -++level_)) / settings_.max_refine_rounds;
            if (progress_) progress_->report("refine", level_start);
            evaluate(pairs, links, wanted, level_start, level_end);
            next.clear();
            // The time limit may have run out since the evaluation asked the oracle.
            for (size_t i = 0; i < pairs.size() && !poll_cancelled(); ++i)
                if (links[i])
                    split += keep_or_split(pairs[i].receiver, *links[i], wanted[i] && !cut_short_,
                                           next);
            pairs.swap(next);
        }
        return split;
    }

    // Evaluates the pairs' links in parallel batches, and asks the oracle about each there too
    // (`wanted`, wants_refinement): it reads only what the serial pass that follows does not
    // change, so that pass only keeps or splits.
    void evaluate(const std::vector<ElementPair>& pairs, std::vector<std::optional<Link>>& links,
                  std::vector<uint8_t>& wanted, double progress_from, double progress_to) {
        constexpr size_t kPairsPerBatch = 64;
        const auto evaluation_start = Clock::now();
        links.assign(pairs.size(), std::nullopt);
        wanted.assign(pairs.size(), 0);
        std::atomic<uint64_t> segments{0};
        std::atomic<bool> cancelled{false};
        std::atomic<size_t> evaluated{0};
        // A report every 1% of the level's pairs, at most, and never a fraction below one
        // already reported (batches finish in any order).
        const size_t report_every = std::max<size_t>(pairs.size() / 100, 4096);
        std::mutex report_mutex;
        double reported = progress_from;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, pairs.size(), kPairsPerBatch),
                          [&](const tbb::blocked_range<size_t>& range) {
                              if (cancelled.load(std::memory_order_relaxed)) return;
                              if (progress_ && progress_->cancelled()) {
                                  cancelled = true;
                                  return;
                              }
                              segments += evaluator_.evaluate(
                                  std::span(pairs).subspan(range.begin(), range.size()),
                                  std::span(links).subspan(range.begin(), range.size()));
                              for (size_t i = range.begin(); i < range.end(); ++i)
                                  if (links[i])
                                      wanted[i] = wants_refinement(pairs[i].receiver, *links[i]);
                              const size_t before = evaluated.fetch_add(range.size());
                              const size_t after = before + range.size();
                              if (progress_ && after / report_every != before / report_every) {
                                  const double f = progress_from + (progress_to - progress_from) *
                                                                       double(after) /
                                                                       double(pairs.size());
                                  const std::lock_guard<std::mutex> lock(report_mutex);
                                  if (f > reported) {
                                      reported = f;
                                      progress_->report("refine", f);
                                  }
                              }
                          });
        stats_.shadow_rays += segments;
        if (cancelled) cancelled_ = true;
        queued_pairs_ = 0;
        pairs_evaluated_ += pairs.size();
        evaluation_seconds_ += std::chrono::duration<double>(Clock::now() - evaluation_start).count();
    }

    // Refinement can run for seconds: polls for cancellation and the time limit every few
    // thousand links. Once cancelled, no more links are made (the result is discarded).
    bool poll_cancelled() {
        if (++links_examined_ % 4096 == 0) {
            if (progress_ && progress_->cancelled()) cancelled_ = true;
            out_of_time();
        }
        return cancelled_;
    }

    // Queues the link r <- s for evaluation. A cluster's self-link becomes the links between all
    // pairs of its children at once (a planar surface does not see itself). Returns how many
    // self-links were split.
    size_t enqueue(uint32_t r, uint32_t s, std::vector<ElementPair>& pairs) const {
        if (r != s) {
            pairs.push_back({r, s});
            return 0;
        }
        if (elements_.is_surface(r)) return 0;
        size_t split = 1;
        const uint32_t c[2] = {elements_.child(r, 0), elements_.child(r, 1)};
        for (uint32_t a : c)
            for (uint32_t b : c) split += enqueue(a, b, pairs);
        return split;
    }

    // The first links: the root's self-link, or (InitialLinking::kQuadratic) every pair of input
    // triangles, each then refined as the oracle asks.
    size_t initial_links(uint32_t root) {
        std::vector<ElementPair> pairs;
        if (settings_.initial_linking == RadiositySettings::InitialLinking::kRootSelfLink) {
            const size_t split = enqueue(root, root, pairs);
            return split + refine_pairs(std::move(pairs));
        }
        // In slices of rows, so that the pairs of a large scene never all wait at once.
        constexpr size_t kPairsPerSlice = size_t(1) << 20;
        size_t split = 0;
        const uint32_t n = uint32_t(scene_.triangle_count());
        for (uint32_t a = 0; a < n && !cancelled_; ++a) {
            for (uint32_t b = 0; b < n; ++b)
                if (a != b)
                    pairs.push_back({elements_.element_of_triangle(a), elements_.element_of_triangle(b)});
            if (pairs.size() >= kPairsPerSlice || a + 1 == n) {
                split += refine_pairs(std::move(pairs));
                pairs.clear();
            }
        }
        return split;
    }

    // Whether the link r <- link.sender is to be split (if a side can split). It reads only
    // the last solve's state, so refine_all asks it for all links in parallel.
    bool wants_refinement(uint32_t r, const Link& link) const {
        if (cut_short_) return false;
        const bool both_surfaces = elements_.is_surface(r) && elements_.is_surface(link.sender);
        // A cluster's oriented-point transfer is only an approximation at a distance: however
        // little light a near cluster link carries now (nothing yet, before the first solve),
        // it could carry unbounded gain later, so near links are always refined.
        const bool near_cluster_link =
            !both_surfaces && link.coefficient > 0.0f &&
            link.t_upper > kMaxClusterFormFactor * link.coefficient;
        return near_cluster_link || should_refine(r, link);
    }

    // Keeps the link, or splits it if the oracle asks (`wanted`: what wants_refinement(r, link)
    // says) and a side can split, queueing the children's links in `pairs`.
    size_t keep_or_split(uint32_t r, const Link& link, bool wanted,
                         std::vector<ElementPair>& pairs) {
        const uint32_t s = link.sender;
        if (!wanted || (!splittable(r) && !splittable(s))) {
            // A link whose samples all missed may still carry light (its upper bound says how
            // much): it is kept, carrying nothing, so that a later round, with the scene lit
            // and the threshold lower, can refine it. Dropping it would lose that light for good.
            if (link.coefficient > 0.0f || link.t_upper > 0.0f) {
                links_[r].push_back(link);
                ++links_kept_;
            }
            return 0;
        }
        // Split the larger side (by area), if it can be split.
        const bool split_receiver =
            splittable(r) && (!splittable(s) || elements_.area(r) >= elements_.area(s));
        const uint32_t side = split_receiver ? r : s;
        const uint32_t count = children_of(side);
        size_t split = 1;
        for (uint32_t k = 0; k < count; ++k) {
            const uint32_t c = elements_.child(side, k);
            split += split_receiver ? enqueue(c, s, pairs) : enqueue(r, c, pairs);
        }
        queued_pairs_ = pairs.size();
        return split;
    }

    // Makes sure a surface element has its 4 children; returns the child count.
    uint32_t children_of(uint32_t e) {
        if (elements_.is_cluster(e)) return 2;
        if (elements_.child_count(e) == 0) {
            elements_.subdivide(e);
            grow_state();
        }
        return 4;
    }

    // Re-examines every link with the current radiosities; returns how many were split. Links
    // that stay keep their coefficient, so no form factor or visibility is computed twice.
    // Which links the oracle wants split is decided for all receivers in parallel, each list
    // partitioned stably into the links it keeps and, at its end, the candidates; only these
    // are then kept or split one by one in order, since splitting grows the hierarchy. In a
    // late round most links stay, and this serial pass over all 1M links of the Cornell box
    // with --sharp had cost 0.07 s a round.
    size_t refine_all() {
        const uint32_t n = uint32_t(links_.size());
        std::vector<uint32_t> kept(n);
        tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n, 256),
                          [&](const tbb::blocked_range<uint32_t>& range) {
                              for (uint32_t r = range.begin(); r < range.end(); ++r) {
                                  std::vector<Link>& list = links_[r];
                                  const auto stays = std::stable_partition(
                                      list.begin(), list.end(), [&](const Link& l) {
                                          return !wants_refinement(r, l);
                                      });
                                  kept[r] = uint32_t(stays - list.begin());
                              }
                          });
        for (const uint32_t k : kept) links_kept_ += k;
        size_t split = 0;
        std::vector<ElementPair> pairs;
        std::vector<Link> candidates;
        for (uint32_t r = 0; r < n; ++r) {
            if (kept[r] == links_[r].size()) continue;
            candidates.assign(links_[r].begin() + kept[r], links_[r].end());
            links_[r].resize(kept[r]);
            // keep_or_split may grow links_, so links_[r] is looked up again for every link.
            // The candidates are the links the oracle wanted split above, and nothing it reads
            // changes here (new elements only), unless the time limit has run out since.
            for (const Link& l : candidates) {
                if (poll_cancelled()) return split;
                split += keep_or_split(r, l, !cut_short_, pairs);
            }
        }
        return split + refine_pairs(std::move(pairs));
    }

    // How many links the oracle would split now (refine_all's parallel pass, without the
    // splitting).
    size_t count_wanted() const {
        const uint32_t n = uint32_t(links_.size());
        return tbb::parallel_reduce(
            tbb::blocked_range<uint32_t>(0, n, 256), size_t(0),
            [&](const tbb::blocked_range<uint32_t>& range, size_t sum) {
                for (uint32_t r = range.begin(); r < range.end(); ++r)
                    for (const Link& l : links_[r])
                        sum += wants_refinement(r, l) && (splittable(r) || splittable(l.sender));
                return sum;
            },
            std::plus<size_t>());
    }

    // Splits leaves across which the punctual light changes by more than the threshold (a
    // shadow edge, a spot's rim); their children get their own direct light.
    size_t refine_direct_light() {
        if (!direct_light_.has_lights()) return 0;
        const double threshold = settings_.eps * scale_;
        size_t split = 0;
        const size_t n = elements_.size();
        for (uint32_t e = 0; e < n; ++e) {
            if (!is_leaf_surface(e) || !splittable(e) || elements_.is_cluster(e)) continue;
            if (elements_.area(e) * 0.25f < min_area_) continue;
            const double weight = std::max(kMinReceiverWeight, double(max_component(reflectance(e))));
            if (weight * direct_spread_[e] <= threshold) continue;
            children_of(e);
            ++split;
        }
        return split;
    }

    // The intensity (W/sr) leaving sender s toward direction d (unit): sum of B * A * cos / pi
    // over its triangles, each counted only on its front side (paper 3.2).
    Vec3f intensity(const Vec3f* b, uint32_t s, Vec3f d) const {
        if (elements_.is_surface(s)) {
            const float c = dot(elements_.normal(s), d);
            return c > 0.0f ? b[s] * (elements_.area(s) * c / float(kPi)) : Vec3f{};
        }
        Vec3f sum{};
        const ClusterNode& node = tree_.nodes[s];
        const bool isotropic =
            settings_.cluster_transfer == RadiositySettings::ClusterTransfer::kIsotropic;
        for (uint32_t p = node.first_triangle; p < node.first_triangle + node.triangle_count; ++p) {
            const uint32_t t = tree_.triangle_order[p];
            // Isotropic: the mean of max(0, cos) over all directions, 1/4.
            const float c = isotropic ? 0.25f : dot(scene_.normal[t], d);
            if (c > 0.0f)
                sum += b[elements_.element_of_triangle(t)] * (scene_.area[t] * c / float(kPi));
        }
        return sum;
    }

    // Irradiance at point x with normal n from light of intensity I leaving `from`.
    static Vec3f received(const PendingLight& light, Vec3f x, Vec3f n) {
        const Vec3f to = light.position - x;
        const float d2 = dot(to, to);
        if (!(d2 > 0.0f)) return {};
        const float c = dot(n, to) / std::sqrt(d2);
        return c > 0.0f ? light.intensity * (c / d2) : Vec3f{};
    }

    static Vec3f direction(Vec3f from, Vec3f to) { return normalize(to - from); }

    // What a sweep does at the leaves: update B (Gauss-Seidel), or only record the gathered
    // irradiance of unit radiosity everywhere (the coverage that normalise() needs).
    enum class Pass { kSolve, kCoverage };

    // One sweep over the whole hierarchy, on one thread; returns the largest change of B.
    // (Running the root's two halves in parallel, each reading the other's B as the sweep
    // began, halved the sweeps' time on the Cornell box of ../shared, but the closed sphere
    // furnace at rho 0.9999 then needed 138 sweeps instead of 15: the ambient term's estimate
    // of the light still under way is off when half of the hierarchy reads the other a sweep
    // late.)
    double sweep(Pass pass) {
        if (pass == Pass::kSolve) change_.assign(elements_.size(), Vec3f{});
        const Vec3f* b = unit_.data();
        if (pass == Pass::kSolve) {
            b = radiosity_.data();
            if (settings_.iteration == RadiositySettings::Iteration::kJacobi) {
                previous_ = radiosity_;  // every gather of this sweep reads the last sweep's B
                b = previous_.data();
            }
        }
        std::vector<PendingLight> pending;
        return sweep_node(b, pass, 0, Vec3d{}, true, pending);
    }

    // Gathers at e, pushes the irradiance down, and pulls B up, updating B in place; returns
    // the largest change of a leaf's B below. `b` is the radiosity senders are read from
    // (radiosity_ itself, the last sweep's with Jacobi iteration, or unit_). from_above is the
    // irradiance gathered by e's surface ancestors (with isotropic clusters, also by its
    // clusters); `pending` holds the light of the receiving clusters above, and take_pending
    // says whether it is still to be weighed here (only at the first surface below a cluster:
    // its sub-elements receive it through from_above).
    double sweep_node(const Vec3f* b, Pass pass, uint32_t e, Vec3d from_above, bool take_pending,
                      std::vector<PendingLight>& pending) {
        if (elements_.is_cluster(e)) {
            // First traversal: each link's sender intensity toward this cluster, once.
            const size_t mark = pending.size();
            const Vec3f centre = elements_.centroid(e);
            const bool isotropic =
                settings_.cluster_transfer == RadiositySettings::ClusterTransfer::kIsotropic;
            Vec3d at_centre = from_above;  // isotropic: one irradiance for all below
            for (const SweepLinks::Entry& l : sweep_links_.senders(e)) {
                const Vec3f source = elements_.centroid(l.sender);
                const Vec3f i = intensity(b, l.sender, direction(source, centre)) * l.coefficient;
                if (isotropic) {
                    const Vec3f d = source - centre;
                    const float d2 = dot(d, d);
                    if (d2 > 0.0f) at_centre += to_double(i * (0.25f / d2));
                } else {
                    pending.push_back({i, source});
                }
            }
            // Child 0 first (two calls in one expression could run in either order).
            double change = sweep_node(b, pass, elements_.child(e, 0), at_centre, true, pending);
            change = std::max(change,
                              sweep_node(b, pass, elements_.child(e, 1), at_centre, true, pending));
            pending.resize(mark);
            if (pass == Pass::kSolve) pull(e);
            return change;
        }
        // In double: a furnace at rho 0.999 amplifies a difference of 1e-6 between the sums of
        // the coverage pass and of a solve (float rounds them differently) to 1e-3.
        Vec3d h = from_above;
        const Vec3f x = elements_.centroid(e), n = elements_.normal(e);
        // Second traversal: the light saved by the clusters above, weighed by each leaf below
        // (the light of a near cluster changes across an input triangle).
        const bool leaf = elements_.child_count(e) == 0;
        if (take_pending && leaf)
            for (const PendingLight& light : pending) h += to_double(received(light, x, n));
        // At a leaf, its own links' light is summed apart from what its ancestors' links
        // bring, so that the two normalisation factors apply without cancellation.
        Vec3d own{};
        for (const SweepLinks::Entry& l : sweep_links_.surface_senders(e))
            own += to_double(b[l.sender]) * double(l.coefficient);
        for (const SweepLinks::Entry& l : sweep_links_.cluster_senders(e)) {
            const Vec3f source = elements_.centroid(l.sender);
            own += to_double(received(
                {intensity(b, l.sender, direction(source, x)) * l.coefficient, source}, x, n));
        }
        if (leaf) {
            if (pass == Pass::kCoverage) {
                own_coverage_[e] = own.x;
                inherited_coverage_[e] = h.x;
                return 0.0;
            }
            const double k_own = normaliser_[e], k_inherited = inherited_normaliser_[e];
            const Vec3d g = own * k_own + h * k_inherited;
            const Vec3f gathered{float(g.x), float(g.y), float(g.z)};
            const Vec3f total = gathered + direct_[e];
            const Vec3f bn = emission(e) + reflectance(e) * total;
            const Vec3f change = bn - radiosity_[e];
            change_[e] = change;
            radiosity_[e] = bn;
            b_lower_[e] = bn;
            b_upper_[e] = bn;
            irradiance_[e] = total;
            return double(max_component(max(change, -change)));
        }
        h += own;
        double change = 0.0;
        for (uint32_t k = 0; k < 4; ++k)
            change = std::max(change,
                              sweep_node(b, pass, elements_.child(e, k), h, take_pending, pending));
        if (pass == Pass::kSolve) pull(e);
        return change;
    }

    // Energy normalisation (radiosity.h): from one coverage pass (every sender at B = 1), the
    // factors that make each enclosed leaf's links gather exactly all of its hemisphere, and
    // that cap every other leaf's at all of it: one for the leaf's own links, one for those it
    // inherits from its ancestors.
    void normalise() {
        unit_.assign(elements_.size(), Vec3f(1.0f));
        own_coverage_.assign(elements_.size(), 0.0);
        inherited_coverage_.assign(elements_.size(), 0.0);
        row_sum_.assign(elements_.size(), 0.0f);
        sweep(Pass::kCoverage);
        const bool inherited_first =
            settings_.normalisation == RadiositySettings::Normalisation::kInheritedFirst;
        float lo = INFINITY, hi = 0.0f;
        size_t enclosed = 0;
        for (uint32_t e = 0; e < elements_.size(); ++e) {
            if (!is_leaf_surface(e)) continue;
            const double own = own_coverage_[e], inherited = inherited_coverage_[e];
            const double c = own + inherited;
            double k_own = 1.0, k_inherited = 1.0;
            if (c > 0.0) {
                // Over-coverage is always removed in full (a leaf gathering more than its
                // hemisphere is what lets a stiff or coarsely linked scene diverge), and an
                // enclosed leaf's under-coverage made up by at most kMaxNormalisation: either
                // from the inherited links first, which are coarser than the leaf's own, or
                // from all alike.
                if (c > 1.0) {
                    if (!inherited_first) {
                        k_own = k_inherited = 1.0 / c;
                    } else if (own >= 1.0) {
                        k_own = 1.0 / own;
                        k_inherited = 0.0;
                    } else {
                        k_inherited = (1.0 - own) / inherited;
                    }
                } else if (enclosed_[e]) {
                    if (!inherited_first || inherited == 0.0) {
                        k_own = k_inherited = std::min(1.0 / c, kMaxNormalisation);
                    } else {
                        k_inherited = std::min((1.0 - own) / inherited, kMaxNormalisation);
                        const double rest = 1.0 - k_inherited * inherited;
                        if (rest > own && own > 0.0)
                            k_own = std::min(rest / own, kMaxNormalisation);
                    }
                }
                if (enclosed_[e]) ++enclosed;
            }
            normaliser_[e] = k_own;
            inherited_normaliser_[e] = k_inherited;
            const float k = c > 0.0 ? float((k_own * own + k_inherited * inherited) / c) : 1.0f;
            row_sum_[e] = float(std::min(1.0, k * c));
            lo = std::min(lo, k);
            hi = std::max(hi, k);
        }
        stats_.normalisation_min = lo == INFINITY ? 1.0 : lo;
        stats_.normalisation_max = hi == 0.0f ? 1.0 : hi;
        stats_.enclosed_elements = enclosed;
        unit_.clear();
        unit_.shrink_to_fit();
    }

    // Area-weighted average of the children (push-pull's pull) and the B bounds below.
    void pull(uint32_t e) {
        const uint32_t count = elements_.child_count(e);
        if (count == 0) {
            b_lower_[e] = radiosity_[e];
            b_upper_[e] = radiosity_[e];
            return;
        }
        Vec3f b{}, h{}, b_hi{}, b_lo(INFINITY);
        float area = 0.0f;
        for (uint32_t k = 0; k < count; ++k) {
            const uint32_t c = elements_.child(e, k);
            const float a = elements_.area(c);
            b += radiosity_[c] * a;
            h += irradiance_[c] * a;
            b_hi = max(b_hi, b_upper_[c]);
            b_lo = min(b_lo, b_lower_[c]);
            area += a;
        }
        radiosity_[e] = area > 0.0f ? b / area : Vec3f{};
        irradiance_[e] = area > 0.0f ? h / area : Vec3f{};
        b_upper_[e] = b_hi;
        b_lower_[e] = b_lo;
    }

    Status solve(double tolerance) {
        has_solved_ = true;
        double largest = std::max(max_emission(), 1e-30);
        for (int s = 0; s < settings_.max_sweeps; ++s) {
            if (progress_ && progress_->cancelled())
                return Status(StatusCode::kCancelled, "radiosity solve cancelled");
            const double change = sweep(Pass::kSolve);
            ++stats_.sweeps;
            largest = std::max(largest, largest_radiosity());
            stats_.final_change = change / largest;
            // A small change is not a small error in a stiff scene: a sweep there removes only
            // about (1 - rho) of the error. The ambient term estimates the light still under
            // way, so the solve stops only when both are small. Measured: a closed sphere at
            // rho 0.9999 stopped 27% short after 3 sweeps on the change alone.
            const Vec3f h = ambient_term();
            const double ahead = double(max_component(max(h, -h))) * max_reflectance_;
            if (std::max(change, ahead) / largest < tolerance) break;
            if (settings_.ambient_correction) apply_ambient(h);
        }
        return Status::ok();
    }

    // Stiff scenes (rho near 1 in closed rooms) converge like rho^k under plain Gauss-Seidel:
    // the slow mode is the near-uniform "ambient" light. After each sweep, the light that is
    // still on its way is estimated from the sweep's change of B and added at once, as Cohen
    // et al.'s (1988) ambient term: an irradiance h common to all leaves with
    //     h = sum_i A_i c_i dB_i / sum_i A_i (1 - rho_i c_i)      (per channel)
    // (c_i the leaf's normalised link coverage, the share of its hemisphere its links see), and
    // B_i += rho_i h. It is exact for a closed box of one reflectance (the change of a sweep is
    // (1 - rho) of the remaining error there) and otherwise removes the uniform part of the
    // error, which is the part that decays slowly; Gauss-Seidel removes the rest.
    Vec3f ambient_term() const {
        Vec3d numerator{}, denominator{};
        for (uint32_t e = 0; e < elements_.size(); ++e) {
            if (!is_leaf_surface(e)) continue;
            const double a = elements_.area(e), c = row_sum_[e];
            const Vec3f rho = reflectance(e);
            for (int k = 0; k < 3; ++k) {
                numerator[k] += a * c * change_[e][k];
                denominator[k] += a * (1.0 - rho[k] * c);
            }
        }
        Vec3f h{};
        for (int k = 0; k < 3; ++k)
            if (denominator[k] > 0.0) h[k] = float(numerator[k] / denominator[k]);
        return h;
    }

    void apply_ambient(Vec3f h) {
        if (max_component(max(h, -h)) == 0.0f) return;
        ++stats_.ambient_corrections;
        for (uint32_t e = 0; e < elements_.size(); ++e) {
            if (!is_leaf_surface(e)) continue;
            radiosity_[e] = max(radiosity_[e] + reflectance(e) * h, emission(e));
        }
        pull_all(0);
    }

    double max_emission() const {
        double e = 0.0;
        for (const Material& m : scene_.materials)
            e = std::max(e, kPi * double(max_component(m.emission)));
        return e;
    }

    void pull_all(uint32_t e) {
        const uint32_t count = elements_.child_count(e);
        for (uint32_t k = 0; k < count; ++k) pull_all(elements_.child(e, k));
        pull(e);
    }

    size_t link_count() const {
        size_t n = 0;
        for (const auto& list : links_) n += list.size();
        return n;
    }

    void count_statistics() {
        stats_.links = link_count();
        stats_.elements = 0;
        for (uint32_t e = 0; e < elements_.size(); ++e)
            if (is_leaf_surface(e)) ++stats_.elements;
        stats_.cut_short = cut_short_;
    }

    // The error estimate from the bounds: at each leaf, the sum of the transport gaps of the
    // links that reach it (its own, its surface ancestors' and its clusters'), relative to the
    // area-weighted mean irradiance.
    void estimate_error() {
        double gap_area = 0.0, h_area = 0.0, area = 0.0, worst = 0.0;
        auto walk = [&](auto&& self, uint32_t e, double above) -> void {
            double g = above;
            for (const Link& l : links_[e]) g += transport_gap(l);
            const uint32_t count = elements_.child_count(e);
            if (count == 0 && elements_.is_surface(e)) {
                const double a = elements_.area(e);
                gap_area += a * g;
                h_area += a * double(max_component(irradiance_[e]));
                area += a;
                worst = std::max(worst, g);
                return;
            }
            for (uint32_t k = 0; k < count; ++k) self(self, elements_.child(e, k), g);
        };
        walk(walk, 0, 0.0);
        const double mean_h = area > 0.0 ? h_area / area : 0.0;
        stats_.error_estimate = mean_h > 0.0 ? gap_area / area / mean_h : 0.0;
        stats_.error_estimate_max = mean_h > 0.0 ? worst / mean_h : 0.0;
    }

    const Scene& scene_;
    const ClusterTree& tree_;
    RadiositySettings settings_;
    const Progress* progress_;
    ElementHierarchy elements_;
    DirectLight direct_light_;
    LinkEvaluator evaluator_;
    // Per element id.
    std::vector<Vec3f> radiosity_, irradiance_;
    std::vector<Vec3f> b_lower_, b_upper_;  // bounds of B over the leaves below
    std::vector<Vec3f> direct_;             // leaves: H from punctual lights and the sky
    std::vector<float> direct_spread_;      // leaves: its spread over the element
    std::vector<uint8_t> enclosed_;         // leaves: no escape direction found
    std::vector<uint8_t> lit_;              // leaves: direct_ computed
    std::vector<double> normaliser_;         // leaves: the energy normalisation of own links
    std::vector<double> inherited_normaliser_;  // leaves: that of the ancestors' links
    std::vector<double> own_coverage_;       // leaves: the last coverage pass, their own links
    std::vector<double> inherited_coverage_; // leaves: its share from the ancestors' links
    // Elements: whether they straddle a near contact (straddles_near_contact), or kUnknown.
    static constexpr int8_t kUnknown = -1;
    mutable std::vector<int8_t> near_contact_;
    std::vector<float> row_sum_;            // leaves: coverage after normalisation, <= 1
    std::vector<Vec3f> unit_;               // B = 1 everywhere, during a coverage pass
    std::vector<Vec3f> previous_;           // Jacobi: the B a sweep reads
    double max_reflectance_ = 0.0;          // of any material
    std::vector<Vec3f> change_;             // leaves: the change of B in the last sweep
    std::vector<std::vector<Link>> links_;  // by receiver element
    SweepLinks sweep_links_;                // links_ packed for the sweeps of a round
    float min_area_ = 0.0f;
    float finest_area_ = 0.0f;  // below min_area_ only at sharp changes (sharp_change_levels)
    double scale_ = 1.0;  // refinement_scale() of the current round
    int round_ = 0;       // the current refine <-> solve round
    int level_ = 0;       // link levels evaluated in this round (for progress)
    size_t links_examined_ = 0;
    // What out_of_time() projects from: this round's kept links and queued pairs, and the rates
    // measured so far (0 until measured; before the first solve, its cost per link is a prior).
    size_t links_kept_ = 0;
    size_t queued_pairs_ = 0;
    size_t pairs_evaluated_ = 0;
    double evaluation_seconds_ = 0.0;
    double seconds_per_solved_link_ = 0.0;
    bool cancelled_ = false;
    bool cut_short_ = false;
    bool has_solved_ = false;
    Clock::time_point start_;
    RadiosityStats stats_;
};

}  // namespace

Status RadiositySettings::validate() const {
    if (!(eps > 0.0 && eps <= 1.0)) return {StatusCode::kInvalidInput, "eps must be in (0, 1]"};
    if (!(min_area_fraction > 0.0 && min_area_fraction <= 1.0))
        return {StatusCode::kInvalidInput, "min_area_fraction must be in (0, 1]"};
    if (!(tolerance > 0.0 && tolerance < 1.0))
        return {StatusCode::kInvalidInput, "tolerance must be in (0, 1)"};
    if (!(guiding_tolerance_per_eps >= 0.0 && guiding_tolerance_per_eps <= 1.0))
        return {StatusCode::kInvalidInput, "guiding_tolerance_per_eps must be in [0, 1]"};
    if (max_sweeps < 1 || max_sweeps > 1'000'000)
        return {StatusCode::kInvalidInput, "max_sweeps must be in [1, 1e6]"};
    if (max_refine_rounds < 1 || max_refine_rounds > 100)
        return {StatusCode::kInvalidInput, "max_refine_rounds must be in [1, 100]"};
    if (sky_samples < 1 || sky_samples > 4096)
        return {StatusCode::kInvalidInput, "sky_samples must be in [1, 4096]"};
    if (!(max_seconds >= 0.0 && max_seconds <= 1e9))
        return {StatusCode::kInvalidInput, "max_seconds must be in [0, 1e9]"};
    if (sharp_change_levels < 0 || sharp_change_levels > 8)
        return {StatusCode::kInvalidInput, "sharp_change_levels must be in [0, 8]"};
    if (!is_valid_triangle_sample_count(form_factor_samples))
        return {StatusCode::kInvalidInput,
                "form_factor_samples must be r * 4^k for r in {1, 3, 7, 12} (see sampling.h)"};
    return Status::ok();
}

Vec3f RadiositySolution::triangle_radiosity(uint32_t triangle) const {
    return radiosity[elements.element_of_triangle(triangle)];
}

Vec3f RadiositySolution::triangle_irradiance(uint32_t triangle) const {
    return irradiance[elements.element_of_triangle(triangle)];
}

std::vector<Vec3f> RadiositySolution::triangle_irradiances() const {
    std::vector<Vec3f> h(elements.scene().triangle_count());
    for (uint32_t t = 0; t < h.size(); ++t) h[t] = triangle_irradiance(t);
    return h;
}

Expected<RadiositySolution> solve_radiosity(const Scene& scene, const ClusterTree& tree,
                                            const RadiositySettings& settings,
                                            const Progress* progress) {
    if (Status s = settings.validate(); !s) return s;
    if (tree.empty() || tree.triangle_count() != scene.triangle_count())
        return Status(StatusCode::kInvalidInput, "the hierarchy does not belong to the scene");
    bool lights = false;
    for (const PunctualLight& l : scene.lights)
        lights |= l.intensity > 0.0f && max_component(l.color) > 0.0f;
    if (!scene.has_emission() && !lights && !(settings.sky && settings.sky->emits()))
        return Status(StatusCode::kInvalidInput,
                      "the scene has no light: give a material an emissive factor, add a "
                      "punctual light, or pass emission overrides or a sky");
    if (settings.start) {
        std::string why;
        if (!compatible_start(*settings.start, tree, settings, &why))
            return Status(StatusCode::kInvalidInput, "cannot start from these links: " + why);
    }
    if (settings.initial_linking == RadiositySettings::InitialLinking::kQuadratic &&
        scene.triangle_count() > RadiositySettings::kMaxQuadraticTriangles)
        return Status(StatusCode::kInvalidInput,
                      "quadratic initial linking is for scenes of at most " +
                          std::to_string(RadiositySettings::kMaxQuadraticTriangles) +
                          " triangles; this one has " + std::to_string(scene.triangle_count()));
    return Solver(scene, tree, settings, progress).run();
}

}  // namespace clusterbake
