// Bake (radiosity solve) benchmark (issue: the radiosity solve, benchmarks). Plain executable
// printing tables; every comparison is against a baseline measured in the same process.
//
//   a) visibility rays per second inside a bake: the EmbreeVisibility is wrapped in a timing
//      decorator (TimedVisibility) that forwards visible(), sums the time spent in it over all
//      threads (atomic counter) and records a sample of the segments the solver asked for (the
//      first kRecordCap). The rate inside the bake (segments / summed time in the backend) is
//      compared with raw Embree on the same scene (same RTCScene) replaying the recorded segments
//      on one thread: a plain rtcOccluded1 loop and rtcOccluded16 packets (fixed tnear = 1e-4,
//      tfar = 1 - 1e-4, no filter; what the hardware gives without our robustness, as in
//      visibility_bench.cpp), and EmbreeVisibility::visible replayed in batches of 16.
//      Goal: ours (in the bake) >= 60% of raw (the faster of the two raw loops).
//   b) time share per stage (cluster build, visibility setup = Embree scene, solve; within the
//      solve the fraction spent in the visibility backend, thread-seconds / wall seconds, so it
//      can exceed 100% where the TBB-parallel direct light runs), peak RSS per input triangle
//      (getrusage ru_maxrss: the process-wide peak, so each row is the peak up to that run; the
//      scenes run in increasing size, so it is that run's).
//   c) scaling at the default eps on make_architectural_scene(n, 1), n = 10k, 30k, 100k (and 1M
//      with CLUSTERBAKE_BENCH_1M=1), lit by its ceiling lights (no sky); goal: the growth
//      t(100k) / t(10k), and t(1M) / t(10k), no worse than n log n's ratio.
//   d) the gas station of ../shared under Sky::constant({1,1,1}) (skipped when absent).
//
//   build-bench/bake_bench [--eps X] [--scenes DIR]
// --eps overrides RadiositySettings::eps for every bake (default: the solver's default, 0.002;
// the figures below were measured when it was 0.01).
// Measured on a loaded 2-core machine, before refinement ran in parallel: at the default eps the
// 10k scene alone took 87 s, so the default run does NOT fit in 5 minutes; --eps 0.1 is the
// quick run.
#include <embree3/rtcore.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "clusterbake/cluster_build.h"
#include "clusterbake/embree_device.h"
#include "clusterbake/embree_visibility.h"
#include "clusterbake/gltf_import.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/scene_generators.h"
#include "clusterbake/sky.h"
#include "clusterbake/two_sided.h"
#include "raw_embree_ray.h"

using namespace clusterbake;

namespace {

using Clock = std::chrono::steady_clock;

double now_seconds() {
    return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
}

constexpr size_t kRecordCap = size_t(2) << 20;  // segments recorded per bake (2M)

// Forwards to an inner Visibility, summing the nanoseconds spent in it (all threads) and keeping
// the first kRecordCap segments asked for (slots reserved by an atomic counter, copied outside
// the timed region).
class TimedVisibility final : public Visibility {
public:
    explicit TimedVisibility(const Visibility& inner) : inner_(inner), recorded_(kRecordCap) {}

    using Visibility::visible;
    void visible(std::span<const ShadowSegment> segments, std::span<uint8_t> out) const override {
        const auto start = Clock::now();
        inner_.visible(segments, out);
        const auto stop = Clock::now();
        nanoseconds_.fetch_add(
            uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(stop - start).count()),
            std::memory_order_relaxed);
        segments_.fetch_add(segments.size(), std::memory_order_relaxed);
        calls_.fetch_add(1, std::memory_order_relaxed);
        if (next_.load(std::memory_order_relaxed) < kRecordCap) {
            const size_t first = next_.fetch_add(segments.size(), std::memory_order_relaxed);
            if (first < kRecordCap) {
                const size_t n = std::min(segments.size(), kRecordCap - first);
                std::copy_n(segments.begin(), n, recorded_.begin() + first);
            }
        }
    }
    Status status() const override { return inner_.status(); }
    VisibilityStats stats() const override { return inner_.stats(); }
    std::string_view name() const override { return "timed"; }

    double seconds() const { return nanoseconds_.load() * 1e-9; }
    uint64_t segments() const { return segments_.load(); }
    uint64_t calls() const { return calls_.load(); }
    std::vector<ShadowSegment> recorded() const {
        std::vector<ShadowSegment> r(recorded_.begin(),
                                     recorded_.begin() + std::min(next_.load(), kRecordCap));
        return r;
    }

private:
    const Visibility& inner_;
    mutable std::vector<ShadowSegment> recorded_;
    mutable std::atomic<size_t> next_{0};
    mutable std::atomic<uint64_t> nanoseconds_{0}, segments_{0}, calls_{0};
};

double time_raw1(RTCScene scene, const std::vector<ShadowSegment>& segments, size_t& visible) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    visible = 0;
    const double start = now_seconds();
    for (const ShadowSegment& s : segments) {
        RTCRay ray;
        testing::fill_raw_ray(ray, s);
        rtcOccluded1(scene, &context, &ray);
        visible += ray.tfar >= 0.0f;
    }
    return now_seconds() - start;
}

double time_raw16(RTCScene scene, const std::vector<ShadowSegment>& segments, size_t& visible) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    visible = 0;
    alignas(64) RTCRay16 packet;
    alignas(64) int valid[16];
    const double start = now_seconds();
    for (size_t first = 0; first < segments.size(); first += 16) {
        const size_t n = std::min<size_t>(16, segments.size() - first);
        for (size_t k = 0; k < 16; ++k) {
            valid[k] = k < n ? -1 : 0;
            if (k >= n) continue;
            const ShadowSegment& s = segments[first + k];
            packet.org_x[k] = s.origin.x;
            packet.org_y[k] = s.origin.y;
            packet.org_z[k] = s.origin.z;
            packet.dir_x[k] = s.target.x - s.origin.x;
            packet.dir_y[k] = s.target.y - s.origin.y;
            packet.dir_z[k] = s.target.z - s.origin.z;
            packet.tnear[k] = 1e-4f;
            packet.tfar[k] = 1.0f - 1e-4f;
            packet.time[k] = 0.0f;
            packet.mask[k] = 0xFFFFFFFFu;
            packet.id[k] = 0;
            packet.flags[k] = 0;
        }
        rtcOccluded16(valid, scene, &context, &packet);
        for (size_t k = 0; k < n; ++k) visible += packet.tfar[k] >= 0.0f;
    }
    return now_seconds() - start;
}

double time_ours16(const Visibility& visibility, const std::vector<ShadowSegment>& segments,
                   size_t& visible) {
    std::vector<uint8_t> out(segments.size());
    const double start = now_seconds();
    for (size_t first = 0; first < segments.size(); first += 16) {
        const size_t n = std::min<size_t>(16, segments.size() - first);
        visibility.visible(std::span(segments).subspan(first, n), std::span(out).subspan(first, n));
    }
    const double seconds = now_seconds() - start;
    visible = 0;
    for (uint8_t v : out) visible += v;
    return seconds;
}

double peak_rss_bytes() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return double(usage.ru_maxrss) * 1024.0;  // Linux: kilobytes
}

struct BakeResult {
    bool ok = false;
    std::string error;
    size_t triangles = 0;          // input triangles
    double build = 0, setup = 0, solve = 0, total = 0;
    double vis_seconds = 0;        // summed over threads, inside the solve
    uint64_t vis_segments = 0, vis_calls = 0;
    RadiosityStats stats;
    double peak_rss = 0;
    std::vector<ShadowSegment> recorded;
    std::unique_ptr<EmbreeVisibility> visibility;  // kept for the replay
};

double g_eps = RadiositySettings{}.eps;

BakeResult bake(const Scene& input, const Sky* sky, bool keep) {
    BakeResult r;
    r.triangles = input.triangle_count();
    const double t0 = now_seconds();
    const TwoSidedScene two_sided = make_two_sided_scene(input);
    const Scene& scene = two_sided.scene;
    Expected<ClusterTree> tree = build_cluster_tree(scene, BuildSettings{});
    const double t1 = now_seconds();
    if (!tree) {
        r.error = tree.status().to_string();
        return r;
    }
    Expected<std::unique_ptr<EmbreeVisibility>> visibility = EmbreeVisibility::create(scene);
    const double t2 = now_seconds();
    if (!visibility) {
        r.error = visibility.status().to_string();
        return r;
    }
    TimedVisibility timed(**visibility);
    RadiositySettings settings;
    settings.visibility = &timed;
    settings.sky = sky;
    settings.eps = g_eps;
    Expected<RadiositySolution> solution = solve_radiosity(scene, *tree, settings);
    const double t3 = now_seconds();
    if (!solution) {
        r.error = solution.status().to_string();
        return r;
    }
    if (Status s = (*visibility)->status(); !s) {
        r.error = s.to_string();
        return r;
    }
    r.ok = true;
    r.build = t1 - t0;
    r.setup = t2 - t1;
    r.solve = t3 - t2;
    r.total = t3 - t0;
    r.vis_seconds = timed.seconds();
    r.vis_segments = timed.segments();
    r.vis_calls = timed.calls();
    r.stats = solution->stats;
    r.peak_rss = peak_rss_bytes();
    if (keep) {
        r.recorded = timed.recorded();
        r.visibility = std::move(*visibility);
    }
    return r;
}

void print_stage_header() {
    std::printf("%-22s %9s | %8s %8s %8s %8s | %6s %6s %6s | %7s | %9s\n", "scene", "tris",
                "total s", "build s", "vis s", "solve s", "build%", "vis%", "solve%", "inVis%",
                "RSS B/tri");
}

void print_stage_row(const std::string& name, const BakeResult& r) {
    std::printf("%-22s %9zu | %8.3f %8.3f %8.3f %8.3f | %5.1f%% %5.1f%% %5.1f%% | %6.1f%% | %9.0f\n",
                name.c_str(), r.triangles, r.total, r.build, r.setup, r.solve,
                100 * r.build / r.total, 100 * r.setup / r.total, 100 * r.solve / r.total,
                100 * r.vis_seconds / r.solve, r.peak_rss / double(r.triangles));
}

void print_solve_header() {
    std::printf("%-22s %9s | %8s %10s %10s %12s %12s %10s %8s\n", "scene", "tris", "seconds",
                "links", "elements", "shadow rays", "direct rays", "error est", "sweeps");
}

void print_solve_row(const std::string& name, const BakeResult& r) {
    std::printf("%-22s %9zu | %8.3f %10zu %10zu %12zu %12zu %10.4f %8zu\n", name.c_str(),
                r.triangles, r.total, r.stats.links, r.stats.elements, r.stats.shadow_rays,
                r.stats.direct_rays, r.stats.error_estimate, r.stats.sweeps);
}

// a) the rate inside the bake against raw Embree on the recorded segments, one thread.
void replay(const std::string& name, const BakeResult& r) {
    const std::vector<ShadowSegment>& segs = r.recorded;
    std::printf("\n== a) visibility inside the bake: %s (%zu segments recorded of %llu asked, "
                "%llu calls, %.1f segments/call)\n",
                name.c_str(), segs.size(), (unsigned long long)r.vis_segments,
                (unsigned long long)r.vis_calls,
                r.vis_calls ? double(r.vis_segments) / double(r.vis_calls) : 0.0);
    if (segs.empty() || r.vis_seconds <= 0) {
        std::printf("no segments recorded\n");
        return;
    }
    RTCScene native = r.visibility->embree_scene().native();
    double raw1 = 1e300, raw16 = 1e300, ours16 = 1e300;
    size_t vis1 = 0, vis16 = 0, vis_ours = 0;
    for (int run = 0; run < 3; ++run) {
        raw1 = std::min(raw1, time_raw1(native, segs, vis1));
        raw16 = std::min(raw16, time_raw16(native, segs, vis16));
        ours16 = std::min(ours16, time_ours16(*r.visibility, segs, vis_ours));
    }
    const double n = double(segs.size());
    const double in_bake = double(r.vis_segments) / r.vis_seconds;
    const double rate1 = n / raw1, rate16 = n / raw16, rate_ours = n / ours16;
    const double raw_best = std::max(rate1, rate16);
    std::printf("%-44s %12s %9s %9s\n", "", "Mseg/s", "/raw", "visible");
    std::printf("%-44s %12.2f %9.2f %9s\n", "ours inside the bake (summed thread time)",
                in_bake * 1e-6, in_bake / raw_best, "-");
    std::printf("%-44s %12.2f %9.2f %8.1f%%\n", "ours replayed, EmbreeVisibility batches of 16",
                rate_ours * 1e-6, rate_ours / raw_best, 100.0 * vis_ours / n);
    std::printf("%-44s %12.2f %9.2f %8.1f%%\n", "raw rtcOccluded1 loop, 1 thread", rate1 * 1e-6,
                rate1 / raw_best, 100.0 * vis1 / n);
    std::printf("%-44s %12.2f %9.2f %8.1f%%\n", "raw rtcOccluded16 packets, 1 thread",
                rate16 * 1e-6, rate16 / raw_best, 100.0 * vis16 / n);
    std::printf("GOAL ours in bake >= 60%% of raw: %.2f Mseg/s vs %.2f Mseg/s = %.0f%%: %s\n",
                in_bake * 1e-6, raw_best * 1e-6, 100 * in_bake / raw_best,
                in_bake >= 0.6 * raw_best ? "met" : "NOT MET");
}

}  // namespace

int main(int argc, char** argv) {
    std::setvbuf(stdout, nullptr, _IOLBF, 0);  // a run cut off by a timeout keeps its lines
    std::string scenes_dir = CLUSTERBAKE_SHARED_SCENES;
    std::string command_line;
    for (int i = 0; i < argc; ++i) command_line += (i ? " " : "") + std::string(argv[i]);
    for (int i = 1; i < argc; ++i) {
        if (std::strcmp(argv[i], "--scenes") == 0 && i + 1 < argc) {
            scenes_dir = argv[++i];
        } else if (std::strcmp(argv[i], "--eps") == 0 && i + 1 < argc) {
            g_eps = std::atof(argv[++i]);
        } else {
            std::fprintf(stderr, "usage: %s [--eps X] [--scenes DIR]   (env CLUSTERBAKE_BENCH_1M=1 adds 1M)\n",
                         argv[0]);
            return 2;
        }
    }
    const char* env_1m = std::getenv("CLUSTERBAKE_BENCH_1M");
    const bool with_1m = env_1m && std::strcmp(env_1m, "1") == 0;
    std::printf("command: %s%s\n", with_1m ? "CLUSTERBAKE_BENCH_1M=1 " : "", command_line.c_str());
    std::printf("bake bench: RadiositySettings eps %g (default %g), EmbreeVisibility wrapped in a "
                "timing decorator; all threads\n",
                g_eps, RadiositySettings{}.eps);

    // c) scaling (and b) per scene).
    std::vector<size_t> sizes = {10'000, 30'000, 100'000};
    if (with_1m) sizes.push_back(1'000'000);
    std::vector<std::pair<std::string, BakeResult>> results;
    for (size_t target : sizes) {
        const Scene scene = make_architectural_scene(target, 1);
        const std::string name = "architectural " + std::to_string(target / 1000) + "k";
        BakeResult r = bake(scene, nullptr, target == 100'000);
        if (!r.ok) {
            std::printf("%s: bake failed: %s\n", name.c_str(), r.error.c_str());
            return 1;
        }
        std::fprintf(stderr, "%s: %.2f s\n", name.c_str(), r.total);
        results.emplace_back(name, std::move(r));
    }

    std::printf("\n== c) scaling, make_architectural_scene(n, seed 1), ceiling lights, no sky\n");
    print_solve_header();
    for (const auto& [name, r] : results) print_solve_row(name, r);
    // The growth from the 10k room to each larger one (the 1M one with CLUSTERBAKE_BENCH_1M=1).
    const BakeResult& small = results[0].second;
    for (size_t i = 2; i < results.size(); ++i) {
        const BakeResult& large = results[i].second;
        const double n0 = double(small.triangles), n1 = double(large.triangles);
        const double growth = large.total / small.total;
        const double nlogn = (n1 * std::log(n1)) / (n0 * std::log(n0));
        const char* label = results[i].first.c_str() + std::strlen("architectural ");
        std::printf("growth t(%s)/t(10k) = %.2f (total bake), solve only %.2f; n log n ratio %.2f, "
                    "n ratio %.2f\n",
                    label, growth, large.solve / small.solve, nlogn, n1 / n0);
        std::printf("GOAL growth no worse than n log n: %.2f <= %.2f: %s\n", growth, nlogn,
                    growth <= nlogn ? "met" : "NOT MET");
    }

    // d) the gas station.
    const std::string gas = scenes_dir + "/gas_station/GasStation.gltf";
    if (std::filesystem::exists(gas)) {
        Expected<ImportResult> imported = import_gltf_file(gas);
        if (imported) {
            const Sky sky = Sky::constant({1, 1, 1});
            BakeResult r = bake(imported->scene, &sky, false);
            std::printf("\n== d) gas station (%s), Sky::constant(1,1,1)\n", gas.c_str());
            if (r.ok) {
                print_solve_header();
                print_solve_row("gas station", r);
                results.emplace_back("gas station", std::move(r));
            } else {
                std::printf("bake failed: %s\n", r.error.c_str());
            }
        } else {
            std::printf("\nskipping the gas station: %s\n", imported.status().to_string().c_str());
        }
    } else {
        std::printf("\nskipping the gas station: %s not found\n", gas.c_str());
    }

    std::printf("\n== b) time share per stage; inVis%% = time in the visibility backend (summed "
                "over threads) / solve wall time\n");
    std::printf("   RSS B/tri = peak RSS of the process so far / input triangles\n");
    print_stage_header();
    for (const auto& [name, r] : results) print_stage_row(name, r);

    replay(results[2].first, results[2].second);
    return 0;
}
