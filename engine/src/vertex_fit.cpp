// The L2 fit (vertex_fit.h): conjugate gradients on the consistent mass matrix, applied
// matrix-free per triangle, one solve per colour channel.
#include "clusterbake/vertex_fit.h"

#include <algorithm>
#include <cmath>

#include "clusterbake/check.h"
#include "clusterbake/scene.h"

namespace clusterbake {

std::vector<Vec3f> fit_vertex_values(size_t vertex_count,
                                     std::span<const std::array<uint32_t, 3>> triangles,
                                     std::span<const float> triangle_areas,
                                     std::span<const std::array<Vec3f, 3>> corner_values,
                                     FitStats* stats) {
    CB_CHECK_EQ(triangles.size(), triangle_areas.size());
    CB_CHECK_EQ(triangles.size(), corner_values.size());
    const size_t n = vertex_count, nt = triangles.size();
    // M is applied matrix-free: per triangle, (M x)_i += a/12 * (2 x_i + x_j + x_k)
    // = a/12 * (x_i + (x_i + x_j + x_k)). Its diagonal d_i = sum a/6 is the Jacobi
    // preconditioner; for P1 mass matrices D^-1 M has its spectrum in [1/2, 2] on any
    // triangulation (Wathen 1987), so CG needs a few dozen iterations whatever the mesh size.
    std::vector<double> w(nt), diag(n, 0.0);
    for (size_t t = 0; t < nt; ++t) {
        CB_CHECK(triangle_areas[t] > 0 && std::isfinite(triangle_areas[t]));
        w[t] = double(triangle_areas[t]) / 12.0;
        for (uint32_t v : triangles[t]) {
            CB_CHECK_LT(v, n);
            diag[v] += 2.0 * w[t];
        }
    }
    auto apply = [&](const std::vector<double>& x, std::vector<double>& y) {
        std::fill(y.begin(), y.end(), 0.0);
        for (size_t t = 0; t < nt; ++t) {
            const auto& tri = triangles[t];
            const double s = x[tri[0]] + x[tri[1]] + x[tri[2]];
            for (uint32_t v : tri) y[v] += w[t] * (x[v] + s);
        }
    };

    std::vector<Vec3f> out(n, Vec3f(0.0f));
    FitStats st;
    const int max_iterations = int(std::min<size_t>(2 * n + 10, 100000));
    std::vector<double> b(n), x(n), r(n), z(n), p(n), q(n);
    for (int c = 0; c < 3; ++c) {
        // b_i = integral phi_i f: for f linear over the triangle with corner values f_k,
        // area/12 * (2 f_i + f_j + f_k), the same element matrix as M.
        std::fill(b.begin(), b.end(), 0.0);
        for (size_t t = 0; t < nt; ++t) {
            const auto& f = corner_values[t];
            CB_CHECK(is_finite(f[0]) && is_finite(f[1]) && is_finite(f[2]));
            const double s = double(f[0][c]) + double(f[1][c]) + double(f[2][c]);
            for (int k = 0; k < 3; ++k) b[triangles[t][size_t(k)]] += w[t] * (f[size_t(k)][c] + s);
        }
        double b_norm = 0;
        for (size_t i = 0; i < n; ++i) b_norm += b[i] * b[i];
        b_norm = std::sqrt(b_norm);
        // Start from the lumped-mass solution b_i / sum_j M_ij (an area-weighted average,
        // sum_j M_ij = d_i * 3/2): already close, and exact for a constant field.
        for (size_t i = 0; i < n; ++i) x[i] = diag[i] > 0 ? b[i] / (1.5 * diag[i]) : 0.0;
        apply(x, q);
        for (size_t i = 0; i < n; ++i) r[i] = b[i] - q[i];
        auto precondition = [&] {
            for (size_t i = 0; i < n; ++i) z[i] = diag[i] > 0 ? r[i] / diag[i] : 0.0;
        };
        precondition();
        p = z;
        double rz = 0, r_norm = 0;
        for (size_t i = 0; i < n; ++i) rz += r[i] * z[i], r_norm += r[i] * r[i];
        r_norm = std::sqrt(r_norm);
        int it = 0;
        const double tolerance = 1e-7 * b_norm;
        while (r_norm > tolerance && it < max_iterations) {
            apply(p, q);
            double pq = 0;
            for (size_t i = 0; i < n; ++i) pq += p[i] * q[i];
            if (!(pq > 0)) break;  // exact solution reached (p = 0) or rounding
            const double alpha = rz / pq;
            double rz_new = 0;
            r_norm = 0;
            for (size_t i = 0; i < n; ++i) {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
                r_norm += r[i] * r[i];
            }
            r_norm = std::sqrt(r_norm);
            precondition();
            for (size_t i = 0; i < n; ++i) rz_new += r[i] * z[i];
            const double beta = rz_new / rz;
            rz = rz_new;
            for (size_t i = 0; i < n; ++i) p[i] = z[i] + beta * p[i];
            ++it;
        }
        st.iterations = std::max(st.iterations, it);
        st.relative_residual =
            std::max(st.relative_residual, b_norm > 0 ? r_norm / b_norm : 0.0);
        for (size_t i = 0; i < n; ++i) out[i][c] = float(x[i]);
    }
    if (stats) *stats = st;
    return out;
}

std::vector<Vec3f> fit_object_vertex_values(const Scene& scene, size_t object,
                                            size_t vertex_count,
                                            std::span<const std::array<Vec3f, 3>> corner_values,
                                            FitStats* stats) {
    CB_CHECK_LT(object, scene.objects.size());
    const SceneObject& o = scene.objects[object];
    CB_CHECK_EQ(corner_values.size(), size_t(o.triangle_count));
    CB_CHECK_LE(size_t(o.first_triangle) + o.triangle_count, scene.source_vertices.size());
    return fit_vertex_values(
        vertex_count, std::span(scene.source_vertices).subspan(o.first_triangle, o.triangle_count),
        std::span(scene.area).subspan(o.first_triangle, o.triangle_count), corner_values, stats);
}

}  // namespace clusterbake
