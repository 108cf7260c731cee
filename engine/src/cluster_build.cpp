// The paper's builder (section 2.2); see cluster_build.h for the contract.
#include "clusterbake/cluster_build.h"

#include <tbb/blocked_range.h>
#include <tbb/task_arena.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <limits>
#include <optional>

#include "clusterbake/check.h"
#include "scratch_buffer.h"

namespace clusterbake {
namespace {

// One primitive in a sorted list: its box in two SSE lanes-of-four, 32 bytes, with the id in
// the spare lane of the lower corner, so a sweep walks memory strictly sequentially and grows a
// box with one min and one max instruction.
struct alignas(32) Prim {
    float lower[4];  // x, y, z, id bits
    float upper[4];  // x, y, z, unused

    uint32_t id() const { return std::bit_cast<uint32_t>(lower[3]); }
    void set_id(uint32_t id) { lower[3] = std::bit_cast<float>(id); }
};
static_assert(sizeof(Prim) == 32);

// A growing box. The fourth lanes carry junk (ids) and never reach an area.
struct Box {
    __m128 lo = _mm_set1_ps(std::numeric_limits<float>::infinity());
    __m128 hi = _mm_set1_ps(-std::numeric_limits<float>::infinity());

    void grow(const Prim& p) {
        lo = _mm_min_ps(lo, _mm_load_ps(p.lower));
        hi = _mm_max_ps(hi, _mm_load_ps(p.upper));
    }
    Box with(const Prim& p) const {
        Box b = *this;
        b.grow(p);
        return b;
    }
    Box with(const Box& other) const {
        Box b;
        b.lo = _mm_min_ps(lo, other.lo);
        b.hi = _mm_max_ps(hi, other.hi);
        return b;
    }
    static Box of(const Prim& a, const Prim& b) {
        Box box;
        box.lo = _mm_min_ps(_mm_load_ps(a.lower), _mm_load_ps(b.lower));
        box.hi = _mm_max_ps(_mm_load_ps(a.upper), _mm_load_ps(b.upper));
        return box;
    }
    // Half the surface area, xy + yz + zx: the factor 2 cancels in every cost comparison.
    float half_area() const {
        const __m128 e = _mm_sub_ps(hi, lo);
        const __m128 m = _mm_mul_ps(e, _mm_shuffle_ps(e, e, _MM_SHUFFLE(3, 0, 2, 1)));
        __m128 sum = _mm_add_ss(m, _mm_shuffle_ps(m, m, _MM_SHUFFLE(3, 3, 3, 1)));
        sum = _mm_add_ss(sum, _mm_movehl_ps(m, m));
        return _mm_cvtss_f32(sum);
    }
    Bounds3f bounds() const {
        alignas(16) float l[4], h[4];
        _mm_store_ps(l, lo);
        _mm_store_ps(h, hi);
        return {{l[0], l[1], l[2]}, {h[0], h[1], h[2]}};
    }
};

// Maps a float to an unsigned key with the same order (IEEE sign-magnitude to two's complement).
inline uint32_t order_key(float f) {
    const uint32_t bits = std::bit_cast<uint32_t>(f + 0.0f);  // -0 -> +0
    return (bits & 0x80000000u) ? ~bits : bits | 0x80000000u;
}

struct Split {
    double cost = std::numeric_limits<double>::infinity();
    uint32_t left_count = 0;  // primitives of [begin, end) that go left, in the axis' order
    int axis = 0;
    uint32_t balance = std::numeric_limits<uint32_t>::max();  // |left - right|, for ties
};

// Prefers the cheaper split; on equal cost the more balanced one, then the lower axis. This
// keeps piles of identical boxes from degenerating into a list, and the choice deterministic.
inline bool better(const Split& a, const Split& b) {
    if (a.cost != b.cost) return a.cost < b.cost;
    if (a.balance != b.balance) return a.balance < b.balance;
    return a.axis < b.axis;
}

class Builder {
public:
    Builder(std::span<const Bounds3f> boxes, const BuildSettings& settings,
            const Progress* progress)
        : boxes_(boxes), settings_(settings), progress_(progress), n_(boxes.size()) {}

    Expected<ClusterTree> run() {
        presort();
        tree_.nodes.resize(2 * n_ - 1);
        tree_.triangle_order.resize(n_);
        build_parallel(0, 0, uint32_t(n_));
        if (cancelled_.load()) return Status(StatusCode::kCancelled, "hierarchy build cancelled");
        tbb::parallel_for(size_t(0), n_, [&](size_t i) { tree_.triangle_order[i] = lists_[0][i].id(); });
        report(1.0);
        return std::move(tree_);
    }

private:
    // Sorts the centroids once per axis. A stable LSD radix sort over primitives that start in
    // id order, so ties on equal centroids break on the id and the lists (and thus the tree)
    // are the same for every thread count.
    void presort() {
        for (int axis = 0; axis < 3; ++axis) {
            lists_[axis] = detail::ScratchBuffer<Prim>(n_);
            suffix_[axis] = detail::ScratchBuffer<float>(n_);
        }
        for (auto& spill : spill_) spill = detail::ScratchBuffer<Prim>(n_);
        goes_left_.assign(n_, 0);
        // The spill buffers are idle until the first partition: they hold the radix sort's six
        // key arrays (6 x 8n bytes <= 2 x 32n), so the presort touches no memory of its own.
        static_assert(6 * sizeof(uint64_t) <= 2 * sizeof(Prim));
        uint64_t* keys = reinterpret_cast<uint64_t*>(spill_[0].data());
        uint64_t* more_keys = reinterpret_cast<uint64_t*>(spill_[1].data());
        tbb::parallel_invoke([&] { sort_axis(0, keys, keys + n_); },
                             [&] { sort_axis(1, keys + 2 * n_, keys + 3 * n_); },
                             [&] { sort_axis(2, more_keys, more_keys + n_); });
    }

    // Sorts axis' list; items and spare are scratch arrays of n_ keys each.
    void sort_axis(int axis, uint64_t* items, uint64_t* spare) {
        // (key, id) pairs; the key is the sum of the box bounds: the centroid's order, one
        // operation less.
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n_, 16384), [&](const auto& range) {
            for (size_t i = range.begin(); i < range.end(); ++i) {
                const uint32_t key = order_key(boxes_[i].lower[axis] + boxes_[i].upper[axis]);
                items[i] = (uint64_t(key) << 32) | i;
            }
        });
        radix_sort_by_high_word(items, spare);
        Prim* list = lists_[axis].data();
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n_, 16384), [&](const auto& range) {
            for (size_t i = range.begin(); i < range.end(); ++i) {
                const uint32_t id = uint32_t(items[i]);
                const Bounds3f& b = boxes_[id];
                Prim& p = list[i];
                p.lower[0] = b.lower.x, p.lower[1] = b.lower.y, p.lower[2] = b.lower.z;
                p.upper[0] = b.upper.x, p.upper[1] = b.upper.y, p.upper[2] = b.upper.z;
                p.upper[3] = 0.0f;
                p.set_id(id);
            }
        });
    }

    // Stable LSD radix sort of items on their upper 32 bits: four 8-bit passes, each a parallel
    // counting sort over fixed chunks (per-chunk histograms, then a scatter at offsets that
    // keep chunk order), so the output is the stable order whatever the thread count. Items
    // start in id order, so equal keys stay sorted by id.
    void radix_sort_by_high_word(uint64_t*& items, uint64_t*& spare) const {
        constexpr size_t kChunks = 16;
        const size_t chunk_size = (n_ + kChunks - 1) / kChunks;
        for (int digit = 0; digit < 4; ++digit) {
            const int shift = 32 + 8 * digit;
            size_t counts[kChunks][256] = {};
            tbb::parallel_for(size_t(0), kChunks, [&](size_t c) {
                const size_t end = std::min(n_, (c + 1) * chunk_size);
                for (size_t i = c * chunk_size; i < end; ++i) ++counts[c][(items[i] >> shift) & 0xff];
            });
            size_t offset = 0;
            for (int d = 0; d < 256; ++d) {
                for (size_t c = 0; c < kChunks; ++c) {
                    const size_t count = counts[c][d];
                    counts[c][d] = offset;
                    offset += count;
                }
            }
            tbb::parallel_for(size_t(0), kChunks, [&](size_t c) {
                size_t* at = counts[c];
                const size_t end = std::min(n_, (c + 1) * chunk_size);
                for (size_t i = c * chunk_size; i < end; ++i) {
                    const uint64_t item = items[i];
                    spare[at[(item >> shift) & 0xff]++] = item;
                }
            });
            std::swap(items, spare);
        }
    }

    // Evaluates every split position of [begin, end) on one axis. suffix_[axis][i] holds the
    // half area of the box of [i, end); the left box grows as the sweep advances.
    Split sweep(int axis, uint32_t begin, uint32_t end, Box* whole) {
        const Prim* list = lists_[axis].data();
        float* suffix = suffix_[axis].data();
        // Both passes go two primitives a step: the box of the pair is grown off the chain,
        // so the loop-carried min/max dependency advances two elements per latency. The boxes
        // (and so the result) are exactly those of the one-at-a-time loop.
        Box right;
        uint32_t i = end - 1;
        for (; i > begin + 1; i -= 2) {
            const Box one = right.with(list[i]);
            const Box two = right.with(Box::of(list[i], list[i - 1]));
            suffix[i] = one.half_area();
            suffix[i - 1] = two.half_area();
            right = two;
        }
        for (; i > begin; --i) {
            right.grow(list[i]);
            suffix[i] = right.half_area();
        }
        right.grow(list[begin]);
        if (whole) *whole = right;

        Split best;
        best.axis = axis;
        const uint32_t count = end - begin;
        // Splitting after position `last` puts [begin, last] on the left.
        const auto consider = [&](uint32_t last, const Box& left_box) {
            const uint32_t nl = last - begin + 1, nr = count - nl;
            const double cost = double(left_box.half_area()) * nl + double(suffix[last + 1]) * nr;
            const uint32_t balance = nl > nr ? nl - nr : nr - nl;
            if (cost < best.cost || (cost == best.cost && balance < best.balance)) {
                best.cost = cost;
                best.left_count = nl;
                best.balance = balance;
            }
        };
        Box left;
        uint32_t k = begin;
        for (; k + 2 < end; k += 2) {
            const Box one = left.with(list[k]);
            const Box two = left.with(Box::of(list[k], list[k + 1]));
            consider(k, one);
            consider(k + 1, two);
            left = two;
        }
        for (; k + 1 < end; ++k) {
            left.grow(list[k]);
            consider(k, left);
        }
        return best;
    }

    // Stable partition of one axis' list so the primitives flagged in goes_left_ come first;
    // the right part waits in `spill` meanwhile.
    void partition_axis(int axis, uint32_t begin, uint32_t end, Prim* spill) {
        Prim* list = lists_[axis].data();
        uint32_t write = begin, spilled = begin;
        for (uint32_t i = begin; i < end; ++i) {
            if (goes_left_[list[i].id()])
                list[write++] = list[i];
            else
                spill[spilled++] = list[i];
        }
        std::copy(spill + begin, spill + spilled, list + write);
    }

    // Splits node `node` over [begin, end) and returns the left count; fills the node record.
    // parallel: evaluate the three axes (and partitions) as separate tasks.
    uint32_t split_node(uint32_t node, uint32_t begin, uint32_t end, bool parallel) {
        Split best[3];
        Box whole;
        if (parallel) {
            tbb::parallel_invoke([&] { best[0] = sweep(0, begin, end, &whole); },
                                 [&] { best[1] = sweep(1, begin, end, nullptr); },
                                 [&] { best[2] = sweep(2, begin, end, nullptr); });
        } else {
            best[0] = sweep(0, begin, end, &whole);
            best[1] = sweep(1, begin, end, nullptr);
            best[2] = sweep(2, begin, end, nullptr);
        }
        Split chosen = best[0];
        for (int axis = 1; axis < 3; ++axis)
            if (better(best[axis], chosen)) chosen = best[axis];
        CB_DCHECK(chosen.left_count > 0 && chosen.left_count < end - begin);

        ClusterNode& record = tree_.nodes[node];
        record.bounds = whole.bounds();
        record.first_triangle = begin;
        record.triangle_count = end - begin;

        const uint32_t mid = begin + chosen.left_count;
        const Prim* chosen_list = lists_[chosen.axis].data();
        for (uint32_t i = begin; i < end; ++i) goes_left_[chosen_list[i].id()] = i < mid;
        const int other_a = (chosen.axis + 1) % 3, other_b = (chosen.axis + 2) % 3;
        if (parallel) {
            tbb::parallel_invoke([&] { partition_axis(other_a, begin, end, spill_[0].data()); },
                                 [&] { partition_axis(other_b, begin, end, spill_[1].data()); });
        } else {
            partition_axis(other_a, begin, end, spill_[0].data());
            partition_axis(other_b, begin, end, spill_[1].data());
        }
        return chosen.left_count;
    }

    void make_leaf(uint32_t node, uint32_t position) {
        ClusterNode& record = tree_.nodes[node];
        const Prim& p = lists_[0][position];
        record.bounds = {{p.lower[0], p.lower[1], p.lower[2]}, {p.upper[0], p.upper[1], p.upper[2]}};
        record.first_triangle = position;
        record.triangle_count = 1;
    }

    // Large subtrees: split here, then build both children as parallel tasks.
    void build_parallel(uint32_t node, uint32_t begin, uint32_t end) {
        if (end - begin < std::max<size_t>(settings_.parallel_cutoff, 2)) {
            build_sequential(node, begin, end);
            return;
        }
        if (poll_cancel()) return;
        const uint32_t left = split_node(node, begin, end, /*parallel=*/true);
        tbb::parallel_invoke([&] { build_parallel(node + 1, begin, begin + left); },
                             [&] { build_parallel(node + 2 * left, begin + left, end); });
    }

    // Small subtrees: an explicit stack, so degenerate (list-like) trees cannot overflow it.
    void build_sequential(uint32_t root_node, uint32_t root_begin, uint32_t root_end) {
        struct Task { uint32_t node, begin, end; };
        std::vector<Task> stack{{root_node, root_begin, root_end}};
        uint32_t since_poll = 0;
        while (!stack.empty()) {
            const Task task = stack.back();
            stack.pop_back();
            if (task.end - task.begin == 1) {
                make_leaf(task.node, task.begin);
                if (++since_poll == 4096) {
                    since_poll = 0;
                    finished(4096);
                    if (poll_cancel()) return;
                }
                continue;
            }
            const uint32_t left = split_node(task.node, task.begin, task.end, false);
            stack.push_back({task.node + 2 * left, task.begin + left, task.end});
            stack.push_back({task.node + 1, task.begin, task.begin + left});
        }
        finished(since_poll);
    }

    bool poll_cancel() {
        if (progress_ && progress_->cancelled()) cancelled_.store(true);
        return cancelled_.load(std::memory_order_relaxed);
    }
    void finished(uint32_t leaves) {
        const size_t done = leaves_done_.fetch_add(leaves) + leaves;
        // Report roughly every 1/64 of the work, from whichever thread crosses the mark.
        const size_t step = std::max<size_t>(n_ / 64, 1);
        if (done / step != (done - leaves) / step) report(double(done) / double(n_));
    }
    void report(double fraction) const {
        if (progress_) progress_->report("build", std::min(fraction, 1.0));
    }

    std::span<const Bounds3f> boxes_;
    BuildSettings settings_;
    const Progress* progress_;
    size_t n_;
    detail::ScratchBuffer<Prim> lists_[3];
    detail::ScratchBuffer<Prim> spill_[2];  // one per axis partitioned at a node (the two not chosen)
    detail::ScratchBuffer<float> suffix_[3];
    std::vector<uint8_t> goes_left_;  // by primitive id; subtrees touch disjoint ids
    std::atomic<size_t> leaves_done_{0};
    std::atomic<bool> cancelled_{false};
    ClusterTree tree_;
};

}  // namespace

Status BuildSettings::validate() const {
    if (parallel_cutoff < 2)
        return {StatusCode::kInvalidInput, "build settings: parallel_cutoff must be >= 2"};
    return Status::ok();
}

Expected<ClusterTree> build_cluster_topology(std::span<const Bounds3f> boxes,
                                             const BuildSettings& settings,
                                             const Progress* progress) {
    if (Status s = settings.validate(); !s) return s;
    if (boxes.empty())
        return Status(StatusCode::kInvalidInput, "cannot build a hierarchy over zero triangles");
    // Ids travel in a float lane (Prim): keep them below the first NaN bit pattern so that no
    // id can ever be a signalling NaN, whatever moves it.
    if (boxes.size() >= size_t(0x7f800000))
        return Status(StatusCode::kTooLarge, "more than 2,139,095,039 primitives");
    for (size_t i = 0; i < boxes.size(); ++i) {
        if (!is_finite(boxes[i].lower) || !is_finite(boxes[i].upper) || boxes[i].empty())
            return Status(StatusCode::kInvalidInput,
                          "primitive " + std::to_string(i) + " has an empty or non-finite box");
    }
    // A task arena of its own, not a process-wide limit: two builds at once in one process (the
    // server's jobs) each get the threads they asked for.
    if (settings.threads == 0) return Builder(boxes, settings, progress).run();
    tbb::task_arena arena(int(settings.threads));
    return arena.execute([&] { return Builder(boxes, settings, progress).run(); });
}

namespace {

void combine_children(ClusterTree& tree, uint32_t i) {
    const uint32_t l = tree.left_child(i), r = tree.right_child(i);
    tree.area[i] = tree.area[l] + tree.area[r];
    tree.cone[i] = merge(tree.cone[l], tree.cone[r]);
}

// Post-order over the subtree at `node`. A subtree over k triangles occupies the node ids
// [node, node + 2k - 1) in depth-first order, so small subtrees are one reverse loop.
void node_attributes(const Scene& scene, ClusterTree& tree, uint32_t node, size_t cutoff) {
    const uint32_t count = tree.nodes[node].triangle_count;
    if (count < cutoff) {
        for (uint32_t k = node + 2 * count - 1; k-- > node;) {
            if (tree.is_leaf(k)) {
                const uint32_t t = tree.leaf_triangle(k);
                tree.area[k] = scene.area[t];
                tree.cone[k] = NormalCone{scene.normal[t], 1.0f};
            } else {
                combine_children(tree, k);
            }
        }
        return;
    }
    tbb::parallel_invoke([&] { node_attributes(scene, tree, tree.left_child(node), cutoff); },
                         [&] { node_attributes(scene, tree, tree.right_child(node), cutoff); });
    combine_children(tree, node);
}

}  // namespace

void compute_node_attributes(const Scene& scene, ClusterTree& tree) {
    tree.area.assign(tree.node_count(), 0.0f);
    tree.cone.assign(tree.node_count(), NormalCone{});
    if (!tree.empty()) node_attributes(scene, tree, 0, 4096);
}

Expected<ClusterTree> build_cluster_tree(const Scene& scene, const BuildSettings& settings,
                                         const Progress* progress) {
    auto build = [&]() -> Expected<ClusterTree> {
        const std::vector<Bounds3f> boxes = scene.all_triangle_bounds();
        BuildSettings inside = settings;
        inside.threads = 0;  // already in the arena
        Expected<ClusterTree> tree = build_cluster_topology(boxes, inside, progress);
        if (!tree) return tree;
        compute_node_attributes(scene, *tree);
        return tree;
    };
    if (settings.threads == 0) return build();
    tbb::task_arena arena(int(settings.threads));
    return arena.execute(build);
}

}  // namespace clusterbake
