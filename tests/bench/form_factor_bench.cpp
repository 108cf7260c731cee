// Form-factor benchmark: the link evaluator's kernel, the exact point-to-triangle form factor at
// each of a receiver's sample points (4, or 16 for near pairs), called point by point
// (point_to_triangle_form_factor) against the batched call that prepares the sender and the
// normal once (point_to_triangle_form_factors), in the same run, one thread. Both must agree bit
// for bit. Each time is the minimum of several runs (the machine is shared and noisy).
//
// Pairs are random triangles in a 1 m box facing random ways, some near (the sender within the
// receiver's size), seeded splitmix64.
//
//   build/form_factor_bench [--quick]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <vector>

#include "clusterbake/form_factor.h"
#include "clusterbake/sampling.h"

using namespace clusterbake;

namespace {

struct SplitMix64 {
    uint64_t state;
    uint64_t next() {
        uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        return z ^ (z >> 31);
    }
    float uniform() { return float(next() >> 40) * 0x1p-24f; }
    Vec3f point(float size) { return {uniform() * size, uniform() * size, uniform() * size}; }
};

struct Pair {
    std::vector<Vec3f> points;  // on the receiver
    Vec3f normal;
    Vec3f a, b, c;              // the sender
};

std::vector<Pair> make_pairs(size_t count, int samples) {
    SplitMix64 rng{2026};
    const std::vector<TriangleSample> pattern = triangle_samples(samples);
    std::vector<Pair> pairs;
    while (pairs.size() < count) {
        const Vec3f r0 = rng.point(1.0f), r1 = r0 + rng.point(0.1f), r2 = r0 + rng.point(0.1f);
        const bool near = pairs.size() % 4 == 0;
        const Vec3f s0 = near ? r0 + rng.point(0.1f) : rng.point(1.0f);
        const Vec3f s1 = s0 + rng.point(0.1f), s2 = s0 + rng.point(0.1f);
        const Vec3f n = cross(r1 - r0, r2 - r0);
        if (!(dot(n, n) > 0.0f)) continue;
        Pair p{{}, normalize(n), s0, s1, s2};
        for (const TriangleSample& w : pattern)
            p.points.push_back(r0 * w.w0 + r1 * w.w1 + r2 * w.w2);
        pairs.push_back(std::move(p));
    }
    return pairs;
}

template <typename F>
double min_seconds(int runs, F&& f) {
    double best = 1e30;
    for (int i = 0; i < runs; ++i) {
        const auto start = std::chrono::steady_clock::now();
        f();
        best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                                            start).count());
    }
    return best;
}

}  // namespace

int main(int argc, char** argv) {
    const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
    const size_t count = quick ? 20000 : 200000;
    const int runs = quick ? 2 : 5;
    std::printf("form factors, one thread, %zu pairs, minimum of %d runs\n", count, runs);
    std::printf("%8s %14s %14s %8s %10s\n", "points", "per point ns", "batched ns", "ratio",
                "identical");
    bool all_identical = true;
    for (int samples : {4, 16}) {
        const std::vector<Pair> pairs = make_pairs(count, samples);
        std::vector<double> one(count * size_t(samples)), many(one.size());
        const double t_one = min_seconds(runs, [&] {
            size_t k = 0;
            for (const Pair& p : pairs)
                for (const Vec3f& x : p.points)
                    one[k++] = point_to_triangle_form_factor(x, p.normal, p.a, p.b, p.c,
                                                             Sidedness::kOneSided);
        });
        const double t_many = min_seconds(runs, [&] {
            for (size_t i = 0; i < pairs.size(); ++i)
                point_to_triangle_form_factors(
                    pairs[i].points, pairs[i].normal, pairs[i].a, pairs[i].b, pairs[i].c,
                    Sidedness::kOneSided, std::span<double>(many.data() + i * size_t(samples),
                                                             size_t(samples)));
        });
        const bool identical =
            std::memcmp(one.data(), many.data(), one.size() * sizeof(double)) == 0;
        all_identical = all_identical && identical;
        const double evaluations = double(one.size());
        std::printf("%8d %14.1f %14.1f %8.3f %10s\n", samples, t_one / evaluations * 1e9,
                    t_many / evaluations * 1e9, t_one / t_many, identical ? "yes" : "NO");
    }
    return all_identical ? 0 : 1;
}
