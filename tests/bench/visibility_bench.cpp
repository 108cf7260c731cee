// Visibility benchmark (issue: the radiosity solve, benchmarks): shadow rays per second through
// our Visibility interface (EmbreeVisibility) against a raw Embree rtcOccluded1 loop over the same
// segments, on the same Embree scene, in the same run, at 1 and 2 threads (TBB parallel_for over
// batches). Goal: ours / raw >= 0.6.
//
// Segments join two points drawn on the scene's surfaces (triangles chosen by area, points
// uniform on them; seeded splitmix64), in two workloads:
//   random - every segment between its own two points: incoherent rays, the worst case;
//   link   - each batch holds the samples of one link: B point pairs between the same two
//            triangles, as the solver asks them (coherent rays).
// The raw loop uses the plain segment with a fixed relative offset (tnear = 1e-4, tfar = 1 -
// 1e-4) and no filter: what the hardware gives without our robustness. Every time is the minimum
// of several runs (this machine is shared and noisy). Also printed: each query mode (kAuto, the
// default: packets for coherent groups, single rays otherwise; rtcOccluded16 packets always;
// rtcOccluded1 always; all with our offsets and filter), and BVH build time and ray speed for
// Embree's MEDIUM and HIGH build qualities.
//
//   build/visibility_bench [--quick] [--scenes DIR]
#include <embree3/rtcore.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "clusterbake/embree_device.h"
#include "clusterbake/embree_visibility.h"
#include "clusterbake/gltf_import.h"
#include "clusterbake/scene_generators.h"
#include "raw_embree_ray.h"

using namespace clusterbake;

namespace {

double now_seconds() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

double min_of(int runs, const std::function<double()>& fn) {
    double best = 1e300;
    for (int i = 0; i < runs; ++i) best = std::min(best, fn());
    return best;
}

uint64_t splitmix64(uint64_t& state) {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
float uniform(uint64_t& state) { return float(splitmix64(state) >> 40) * 0x1.0p-24f; }

// Area-weighted triangle choice by inverse CDF.
class SurfaceSampler {
public:
    explicit SurfaceSampler(const Scene& scene) : scene_(scene), cdf_(scene.triangle_count()) {
        double sum = 0;
        for (size_t t = 0; t < cdf_.size(); ++t) cdf_[t] = (sum += scene.area[t]);
    }
    uint32_t triangle(uint64_t& state) const {
        const double x = double(splitmix64(state) >> 11) * 0x1.0p-53 * cdf_.back();
        const size_t t = std::upper_bound(cdf_.begin(), cdf_.end(), x) - cdf_.begin();
        return uint32_t(std::min(t, cdf_.size() - 1));
    }
    Vec3f point(uint32_t t, uint64_t& state) const {
        float a = uniform(state), b = uniform(state);
        if (a + b > 1.0f) a = 1.0f - a, b = 1.0f - b;
        return scene_.p0[t] + (scene_.p1[t] - scene_.p0[t]) * a + (scene_.p2[t] - scene_.p0[t]) * b;
    }

private:
    const Scene& scene_;
    std::vector<double> cdf_;
};

// `count` segments; for the link workload every `group` consecutive ones share their triangles.
std::vector<ShadowSegment> make_segments(const Scene& scene, size_t count, size_t group,
                                         uint64_t seed) {
    const SurfaceSampler sampler(scene);
    uint64_t state = seed;
    std::vector<ShadowSegment> segments(count);
    uint32_t a = 0, b = 0;
    for (size_t i = 0; i < count; ++i) {
        if (i % group == 0) {
            do {
                a = sampler.triangle(state);
                b = sampler.triangle(state);
            } while (a == b);
        }
        segments[i] = {sampler.point(a, state), sampler.point(b, state), a, b};
    }
    return segments;
}

// Seconds for all segments in batches of `batch`, over `threads` TBB threads.
double time_ours(const Visibility& visibility, const std::vector<ShadowSegment>& segments,
                 size_t batch, unsigned threads, std::vector<uint8_t>& out) {
    tbb::task_arena arena(static_cast<int>(threads));
    const size_t batches = (segments.size() + batch - 1) / batch;
    double seconds = 0;
    arena.execute([&] {
        const double start = now_seconds();
        tbb::parallel_for(size_t(0), batches, [&](size_t b) {
            const size_t first = b * batch, count = std::min(batch, segments.size() - first);
            visibility.visible(std::span(segments).subspan(first, count),
                               std::span(out).subspan(first, count));
        });
        seconds = now_seconds() - start;
    });
    return seconds;
}

double time_raw(RTCScene scene, const std::vector<ShadowSegment>& segments, size_t batch,
                unsigned threads, std::vector<uint8_t>& out) {
    tbb::task_arena arena(static_cast<int>(threads));
    const size_t batches = (segments.size() + batch - 1) / batch;
    double seconds = 0;
    arena.execute([&] {
        const double start = now_seconds();
        tbb::parallel_for(size_t(0), batches, [&](size_t b) {
            RTCIntersectContext context;
            rtcInitIntersectContext(&context);
            const size_t first = b * batch, end = std::min(segments.size(), first + batch);
            for (size_t i = first; i < end; ++i) {
                const ShadowSegment& s = segments[i];
                RTCRay ray;
                testing::fill_raw_ray(ray, s);
                rtcOccluded1(scene, &context, &ray);
                out[i] = ray.tfar >= 0.0f ? 1 : 0;
            }
        });
        seconds = now_seconds() - start;
    });
    return seconds;
}

struct NamedScene {
    std::string name;
    Scene scene;
};

void run_scene(const NamedScene& named, const EmbreeDevice& device, size_t ray_count, int runs) {
    const Scene& scene = named.scene;
    std::printf("\n== %s: %zu triangles, %zu segments per measurement\n", named.name.c_str(),
                scene.triangle_count(), ray_count);

    // Build quality: BVH build time and rays/s (random workload, batches of 64, 2 threads).
    const std::vector<ShadowSegment> random = make_segments(scene, ray_count, 1, 1);
    std::vector<uint8_t> ours(ray_count), raw(ray_count);
    std::printf("%-8s %9s %12s %12s\n", "quality", "build s", "raw Mray/s", "ours Mray/s");
    std::unique_ptr<EmbreeVisibility> visibility;
    for (EmbreeBuildQuality quality : {EmbreeBuildQuality::kMedium, EmbreeBuildQuality::kHigh}) {
        double build = 1e300;
        Expected<EmbreeScene> embree_scene = Status(StatusCode::kInternal, "not built");
        for (int r = 0; r < runs; ++r) {
            embree_scene = EmbreeScene::create(device, scene, {quality, true});
            if (!embree_scene) {
                std::printf("embree scene: %s\n", embree_scene.status().to_string().c_str());
                return;
            }
            build = std::min(build, embree_scene->build_seconds());
        }
        auto created = EmbreeVisibility::create(std::move(*embree_scene));
        if (!created) {
            std::printf("visibility: %s\n", created.status().to_string().c_str());
            return;
        }
        const double t_raw = min_of(runs, [&] {
            return time_raw((*created)->embree_scene().native(), random, 64, 2, raw);
        });
        const double t_ours =
            min_of(runs, [&] { return time_ours(**created, random, 64, 2, ours); });
        std::printf("%-8s %9.3f %12.2f %12.2f\n",
                    quality == EmbreeBuildQuality::kHigh ? "high" : "medium", build,
                    ray_count / t_raw * 1e-6, ray_count / t_ours * 1e-6);
        if (quality == EmbreeSceneOptions{}.quality) visibility = std::move(*created);
    }

    // The three query modes share the default scene; EmbreeVisibility::create takes a scene, so
    // the other modes get their own copy of it (same build, same BVH).
    constexpr int kModes = 3;  // EmbreeQueryMode: auto, packet16, single
    std::unique_ptr<EmbreeVisibility> modes[kModes];
    for (int m = 0; m < kModes; ++m) {
        EmbreeVisibilityOptions options;
        options.mode = EmbreeQueryMode(m);
        Expected<EmbreeScene> copy = EmbreeScene::create(device, scene);
        if (!copy) return;
        auto created = EmbreeVisibility::create(std::move(*copy), options);
        if (!created) return;
        modes[m] = std::move(*created);
    }
    const EmbreeQueryMode default_mode = EmbreeVisibilityOptions{}.mode;
    std::printf("%-7s %5s %3s %10s %9s %9s %9s %8s %8s %9s\n", "load", "batch", "thr",
                "raw Mray/s", "auto", "packet16", "single", "ours/raw", "visible", "disagree");
    for (const char* load : {"random", "link"}) {
        for (size_t batch : {size_t(16), size_t(64), size_t(256)}) {
            const std::vector<ShadowSegment> segments =
                std::strcmp(load, "random") == 0 ? random
                                                 : make_segments(scene, ray_count, batch, 2);
            for (unsigned threads : {1u, 2u}) {
                const double t_raw = min_of(runs, [&] {
                    return time_raw(modes[0]->embree_scene().native(), segments, batch, threads,
                                    raw);
                });
                double rate[kModes];
                for (int m = 0; m < kModes; ++m) {
                    const double t = min_of(runs, [&] {
                        return time_ours(*modes[m], segments, batch, threads, ours);
                    });
                    rate[m] = ray_count / t * 1e-6;
                }
                // Answers of the default mode (the last measured run) against raw Embree's.
                time_ours(*modes[int(default_mode)], segments, batch, threads, ours);
                size_t visible = 0, disagree = 0;
                for (size_t i = 0; i < ray_count; ++i) {
                    visible += ours[i];
                    disagree += ours[i] != raw[i];
                }
                const double raw_rate = ray_count / t_raw * 1e-6;
                std::printf("%-7s %5zu %3u %10.2f %9.2f %9.2f %9.2f %8.2f %7.1f%% %8.3f%%\n",
                            load, batch, threads, raw_rate, rate[0], rate[1], rate[2],
                            rate[int(default_mode)] / raw_rate, 100.0 * visible / ray_count,
                            100.0 * disagree / ray_count);
            }
        }
    }
    for (auto& m : modes) {
        if (!m->status().is_ok()) std::printf("status: %s\n", m->status().to_string().c_str());
    }
}

}  // namespace

int main(int argc, char** argv) {
    bool quick = false;
    std::string scenes_dir = CLUSTERBAKE_SHARED_SCENES;
    for (int i = 1; i < argc; ++i) {
        if (std::strcmp(argv[i], "--quick") == 0) {
            quick = true;
        } else if (std::strcmp(argv[i], "--scenes") == 0 && i + 1 < argc) {
            scenes_dir = argv[++i];
        } else {
            std::fprintf(stderr, "usage: %s [--quick] [--scenes DIR]\n", argv[0]);
            return 2;
        }
    }
    const size_t ray_count = quick ? (size_t(1) << 15) : (size_t(1) << 18);
    const int runs = quick ? 1 : 3;

    EmbreeDeviceOptions device_options;
    device_options.threads = 2;
    Expected<EmbreeDevice> device = EmbreeDevice::create(device_options);
    if (!device) {
        std::fprintf(stderr, "%s\n", device.status().to_string().c_str());
        return 1;
    }
    std::printf("visibility bench: ours = EmbreeVisibility (default mode %s), raw = rtcOccluded1 "
                "loop, same scene, same segments\n",
                [] {
                    switch (EmbreeVisibilityOptions{}.mode) {
                        case EmbreeQueryMode::kAuto: return "auto";
                        case EmbreeQueryMode::kPacket16: return "packet16";
                        case EmbreeQueryMode::kSingle: return "single";
                    }
                    return "?";
                }());

    std::vector<NamedScene> scenes;
    scenes.push_back({"architectural 100k (seed 1)", make_architectural_scene(100'000, 1)});
    scenes.push_back({"furnished room", make_furnished_room()});
    const std::string gas = scenes_dir + "/gas_station/GasStation.gltf";
    if (std::filesystem::exists(gas)) {
        Expected<ImportResult> imported = import_gltf_file(gas);
        if (imported) {
            scenes.push_back({"gas station", std::move(imported->scene)});
        } else {
            std::printf("skipping the gas station: %s\n", imported.status().to_string().c_str());
        }
    } else {
        std::printf("skipping the gas station: %s not found\n", gas.c_str());
    }
    for (const NamedScene& named : scenes) run_scene(named, *device, ray_count, runs);
    return 0;
}
