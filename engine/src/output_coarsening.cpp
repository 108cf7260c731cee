#include "clusterbake/output_coarsening.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

namespace clusterbake {
namespace {

class Coarsening {
public:
    Coarsening(ElementHierarchy& output, const RadiositySolution& solved, double tolerance,
               double floor)
        : output_(output), solved_(solved.elements), h_(solved.irradiance),
          tolerance_(tolerance), floor_(floor) {}

    // Post-order over e's solved subtree: whether it ends as one output leaf. The solved leaves
    // below e are left on leaves_ when it does.
    bool visit(uint32_t e) {
        if (solved_.child_count(e) == 0) {
            leaves_.push_back(e);
            return true;
        }
        const size_t begin = leaves_.size();
        bool all = true;
        for (uint32_t k = 0; k < 4; ++k) all = visit(solved_.child(e, k)) && all;
        if (!all || !linear(e, begin)) {
            leaves_.resize(begin);  // an ancestor cannot merge either
            return false;
        }
        output_.merge(e);
        ++merged_;
        return true;
    }
    size_t merged() const { return merged_; }
    void clear() { leaves_.clear(); }

private:
    // Whether the leaves from `begin` on lie within the tolerance of their linear fit over e.
    bool linear(uint32_t e, size_t begin) const {
        const std::array<Vec3f, 3>& c = solved_.corners(e);
        const Vec3d o = to_double(solved_.centroid(e));
        const Vec3d u = normalize(to_double(c[1] - c[0]));
        const Vec3d v = normalize(cross(to_double(solved_.normal(e)), u));
        // Normal equations of the fit a + b s + c t, area-weighted, one right-hand side per
        // channel.
        std::array<std::array<double, 3>, 3> m{};
        std::array<std::array<double, 3>, 3> rhs{};  // [channel][row]
        for (size_t i = begin; i < leaves_.size(); ++i) {
            const uint32_t l = leaves_[i];
            const Vec3d d = to_double(solved_.centroid(l)) - o;
            const std::array<double, 3> basis = {1.0, dot(d, u), dot(d, v)};
            const double w = solved_.area(l);
            for (int r = 0; r < 3; ++r) {
                for (int k = 0; k < 3; ++k) m[r][k] += w * basis[r] * basis[k];
                for (int ch = 0; ch < 3; ++ch) rhs[ch][r] += w * basis[r] * h_[l][ch];
            }
        }
        const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        if (!(std::abs(det) > 0.0)) return false;
        // Cramer's rule per channel.
        std::array<std::array<double, 3>, 3> fit{};  // [channel][coefficient]
        for (int ch = 0; ch < 3; ++ch)
            for (int k = 0; k < 3; ++k) {
                std::array<std::array<double, 3>, 3> a = m;
                for (int r = 0; r < 3; ++r) a[r][k] = rhs[ch][r];
                fit[ch][k] = (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                              a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                              a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])) /
                             det;
            }
        for (size_t i = begin; i < leaves_.size(); ++i) {
            const uint32_t l = leaves_[i];
            const Vec3d d = to_double(solved_.centroid(l)) - o;
            const double s = dot(d, u), t = dot(d, v);
            for (int ch = 0; ch < 3; ++ch) {
                const double h = h_[l][ch];
                const double f = fit[ch][0] + fit[ch][1] * s + fit[ch][2] * t;
                if (std::abs(f - h) > tolerance_ * std::max(h, floor_)) return false;
            }
        }
        return true;
    }

    ElementHierarchy& output_;
    const ElementHierarchy& solved_;
    const std::vector<Vec3f>& h_;
    double tolerance_, floor_;
    std::vector<uint32_t> leaves_;
    size_t merged_ = 0;
};

// The area-weighted mean of the largest channel of H over the solved leaves below `roots`.
double mean_leaf_irradiance(const RadiositySolution& solved, std::span<const uint32_t> roots) {
    const ElementHierarchy& elements = solved.elements;
    double sum = 0.0, area = 0.0;
    std::vector<uint32_t> stack;
    for (uint32_t root : roots) {
        if (root == ElementHierarchy::kNone) continue;
        stack.push_back(root);
        while (!stack.empty()) {
            const uint32_t e = stack.back();
            stack.pop_back();
            const uint32_t k = elements.child_count(e);
            for (uint32_t i = 0; i < k; ++i) stack.push_back(elements.child(e, i));
            if (k == 0) {
                sum += double(elements.area(e)) * max_component(solved.irradiance[e]);
                area += elements.area(e);
            }
        }
    }
    return area > 0.0 ? sum / area : 0.0;
}

}  // namespace

size_t coarsen_for_output(ElementHierarchy& output, const RadiositySolution& solved,
                          std::span<const uint32_t> roots,
                          const OutputCoarseningSettings& settings) {
    const double floor = settings.floor * mean_leaf_irradiance(solved, roots);
    Coarsening coarsening(output, solved, settings.tolerance, floor);
    for (uint32_t root : roots) {
        if (root == ElementHierarchy::kNone) continue;
        coarsening.visit(root);
        coarsening.clear();
    }
    return coarsening.merged();
}

}  // namespace clusterbake
