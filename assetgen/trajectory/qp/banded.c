/* The banded interior point of banded.py, compiled: every loop is O(n) in the line's length.
 *
 * min ½ yᵀHy + fᵀy + c t  s.t.  lower − e_l t ≤ G y ≤ upper + e_u t,  box_lo ≤ y ≤ box_hi,  t ≥ 0
 * (t only when has_t; c = cost). H: lower band storage h[d*n + j] = H[j+d][j], d < 4. G: row r has the values
 * vals[4r .. 4r+3] at columns start[r] .. start[r]+3. Mehrotra predictor-corrector, infeasible start.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define INLINE static inline __attribute__((always_inline))

/* The solver's entry points are also compiled for AVX2, and the loader picks that clone on a CPU that has it (GCC or
 * Clang on x86-64 with glibc, whose loader resolves ifuncs; musl's does not): the same operations in the same order,
 * on wider registers. Without contraction (-ffp-contract=off) or reassociation, a lane computes what a scalar does,
 * so every answer has the same bits on any CPU (tests/test_banded_clones.py compares them), about a tenth sooner. */
#if defined(__x86_64__) && defined(__GLIBC__) && defined(__GNUC__) && !defined(ASSETGEN_NO_CLONES)
#define CLONES __attribute__((target_clones("avx2", "default")))
#else
#define CLONES
#endif

INLINE int cholesky(int W, int n, const double *a, double *l) {
    for (int j = 0; j < n; j++) {
        double s = a[j];
        for (int d = 1; d < W; d++)
            if (j - d >= 0) s -= l[d * n + j - d] * l[d * n + j - d];
        if (!(s > 0.0)) return 0;
        double root = sqrt(s);
        l[j] = root;
        for (int i = 1; i < W; i++) {
            if (j + i >= n) { l[i * n + j] = 0.0; continue; }
            double v = a[i * n + j];
            for (int d = 1; d < W - i; d++)
                if (j - d >= 0) v -= l[(i + d) * n + j - d] * l[d * n + j - d];
            l[i * n + j] = v / root;
        }
    }
    return 1;
}

INLINE void cho_solve(int W, int n, const double *l, double *b) {
    for (int j = 0; j < n; j++) {
        double v = b[j];
        int reach = j < W - 1 ? j : W - 1; /* the terms with j − d ≥ 0, in the same order */
        for (int d = 1; d <= reach; d++) v -= l[d * n + j - d] * b[j - d];
        b[j] = v / l[j];
    }
    for (int j = n - 1; j >= 0; j--) {
        double v = b[j];
        int reach = n - 1 - j < W - 1 ? n - 1 - j : W - 1; /* j + d < n */
        for (int d = 1; d <= reach; d++) v -= l[d * n + j] * b[j + d];
        b[j] = v / l[j];
    }
}

/* cholesky() of a matrix held point by point, a[j*W + d] = A[j+d][j], into a factor held the same way,
 * l[j*W + d] = L[j+d][j] (the Newton matrix is assembled so: a row's updates are then contiguous). Each entry
 * takes the same operations in the same order as in cholesky(), so the same factor; the earlier columns are
 * walked one at a time, so the updates of a column's entries are independent and contiguous. */
/* column j's updates by the reach earlier columns (the interior columns take the full reach, their loops unrolled) */
INLINE void column_updates(int W, int reach, int j, const double *a, const double *l, double *v) {
    _Pragma("GCC unroll 16") for (int i = 0; i < W; i++) v[i] = a[(size_t)j * W + i];
    _Pragma("GCC unroll 16") for (int d = 1; d <= reach; d++) {
        const double *column = l + (size_t)(j - d) * W; /* L[j - d + k][j - d] */
        double c = column[d];
        v[0] -= c * c;
        _Pragma("GCC unroll 16") for (int i = 1; i < W - d; i++) v[i] -= column[i + d] * c;
    }
}

INLINE int cholesky_points(int W, int n, const double *a, double *l) {
    for (int j = 0; j < n; j++) {
        double v[W];
        int interior = j >= W - 1 && j + W <= n;
        if (interior) column_updates(W, W - 1, j, a, l, v);
        else column_updates(W, j < W - 1 ? j : W - 1, j, a, l, v);
        if (!(v[0] > 0.0)) return 0;
        double root = sqrt(v[0]);
        double *out = l + (size_t)j * W;
        out[0] = root;
        if (interior) {
            _Pragma("GCC unroll 16") for (int i = 1; i < W; i++) out[i] = v[i] / root;
        } else
            for (int i = 1; i < W; i++) out[i] = j + i < n ? v[i] / root : 0.0;
    }
    return 1;
}

/* cho_solve() on a factor of cholesky_points(), the same operations in the same order */
INLINE void cho_solve_points(int W, int n, const double *l, double *b) {
    int head = n < W - 1 ? n : W - 1; /* the first columns reach back fewer than W − 1 */
    for (int j = 0; j < head; j++) {
        double v = b[j];
        for (int d = 1; d <= j; d++) v -= l[(size_t)(j - d) * W + d] * b[j - d];
        b[j] = v / l[(size_t)j * W];
    }
    for (int j = head; j < n; j++) {
        double v = b[j];
        _Pragma("GCC unroll 16") for (int d = 1; d <= W - 1; d++) v -= l[(size_t)(j - d) * W + d] * b[j - d];
        b[j] = v / l[(size_t)j * W];
    }
    for (int j = n - 1; j >= n - head; j--) {
        double v = b[j];
        const double *column = l + (size_t)j * W;
        for (int d = 1; d <= n - 1 - j; d++) v -= column[d] * b[j + d];
        b[j] = v / column[0];
    }
    for (int j = n - head - 1; j >= 0; j--) {
        double v = b[j];
        const double *column = l + (size_t)j * W;
        _Pragma("GCC unroll 16") for (int d = 1; d <= W - 1; d++) v -= column[d] * b[j + d];
        b[j] = v / column[0];
    }
}

/* A row's values past its last nonzero add nothing to v·x or to o += v s (x + 0 is x, bit for bit), so the
 * row passes stop there: an acceleration row is 3 points of 4, a sum row 1. Widths 4, 12 and 16 unroll. */
INLINE double row_dot(int W, int width, const double *v, const double *x) {
    double sum = 0.0;
#define ROW_DOT(K) for (int a = 0; a < (K); a++) sum += v[a] * x[a]
    if (width == W) ROW_DOT(W);
    else if (W == 16 && width == 12) ROW_DOT(12);
    else if (W == 16 && width == 4) ROW_DOT(4);
    else if (W == 4 && width == 3) ROW_DOT(3);
    else ROW_DOT(width);
#undef ROW_DOT
    return sum;
}

INLINE void row_add(int W, int width, const double *v, double s, double *o) {
#define ROW_ADD(K) for (int a = 0; a < (K); a++) o[a] += v[a] * s
    if (width == W) ROW_ADD(W);
    else if (W == 16 && width == 12) ROW_ADD(12);
    else if (W == 16 && width == 4) ROW_ADD(4);
    else if (W == 4 && width == 3) ROW_ADD(3);
    else ROW_ADD(width);
#undef ROW_ADD
}

/* band += w v vᵀ for a row of ``width`` values at the band's point ``first`` (held point by point) */
INLINE void row_outer(int W, int width, const double *v, double w, double *first) {
#define ROW_OUTER(K)                                                                             \
    do {                                                                                         \
        double vw[K];                                                                            \
        _Pragma("GCC unroll 16") for (int a = 0; a < (K); a++) vw[a] = v[a] * w;                 \
        _Pragma("GCC unroll 16") for (int b = 0; b < (K); b++) { /* column c0 + b, levels a − b */ \
            double *column = first + (size_t)b * (W - 1);                                        \
            _Pragma("GCC unroll 16") for (int a = b; a < (K); a++) column[a] += vw[a] * v[b];    \
        }                                                                                        \
    } while (0)
    if (width <= 0) return; /* a row on fixed points only */
    if (width == W) ROW_OUTER(W);
    else if (W == 16 && width == 12) ROW_OUTER(12);
    else if (W == 16 && width == 4) ROW_OUTER(4);
    else if (W == 4 && width == 3) ROW_OUTER(3);
    else ROW_OUTER(width);
#undef ROW_OUTER
}

static void row_widths(int W, int m, const double *vals, int *width) {
    for (int i = 0; i < m; i++) {
        const double *v = vals + (size_t)W * i;
        int w = W;
        while (w > 0 && v[w - 1] == 0.0) w--;
        width[i] = w;
    }
}

/* The longest step x + alpha dx keeps x > 0. Both tests are made and one branch taken, rarely: dx < 0 alone
 * holds on about half the rows, a branch the processor cannot guess. */
INLINE double shorter(double alpha, double dx, double minus_x) {
    if ((dx < 0.0) & (minus_x > alpha * dx)) alpha = minus_x / dx;
    return alpha;
}

INLINE void g_times(int W, int m, const long *start, const double *vals, const double *y, double *out) {
    for (int r = 0; r < m; r++) {
        const double *v = vals + W * r;
        const double *x = y + start[r];
        double sum = 0.0;
        for (int a = 0; a < W; a++) sum += v[a] * x[a];
        out[r] = sum;
    }
}

INLINE void gt_times(int W, int n, int m, const long *start, const double *vals, const double *z, double *out) {
    memset(out, 0, sizeof(double) * n);
    for (int r = 0; r < m; r++) {
        const double *v = vals + W * r;
        double *o = out + start[r];
        for (int a = 0; a < W; a++) o[a] += v[a] * z[r];
    }
}

INLINE void h_times(int W, int n, const double *h, const double *y, double *out) {
    for (int j = 0; j < n; j++) out[j] = h[j] * y[j];
    for (int d = 1; d < W; d++)
        for (int j = 0; j + d < n; j++) {
            out[j + d] += h[d * n + j] * y[j];
            out[j] += h[d * n + j] * y[j + d];
        }
}

static inline double max2(double a, double b) { return a > b ? a : b; }
static inline double max3(double a, double b, double c) { return max2(a, max2(b, c)); }

#define STALL 4 /* iterations a relatively converged iterate waits for the absolute tolerance */

/* One problem; returns iterations (negative when it did not converge). */
INLINE int ipm(int W, int n, int m, const double *h, const long *start, const double *vals, const int *width, const double *f,
               const double *lower, const double *upper, const double *box_lo, const double *box_hi,
               const double *e_l, const double *e_u, int has_t, double cost, double tol, int max_it,
               double *y, double *t_out, double *z_l, double *z_u, double *zb_l, double *zb_u, double *work) {
    double *gy = work, *r_u = gy + m, *r_l = r_u + m, *s_u = r_l + m, *s_l = s_u + m, *w_u = s_l + m, *w_l = w_u + m,
           *tmp_m = w_l + m, *dsu = tmp_m + m, *dsl = dsu + m, *dzu = dsl + m, *dzl = dzu + m, *asu = dzl + m,
           *asl = asu + m, *azu = asl + m, *azl = azu + m, *gdy = azl + m;
    double *rb_u = gdy + m, *rb_l = rb_u + n, *sb_u = rb_l + n, *sb_l = sb_u + n, *r_d = sb_l + n, *tmp_n = r_d + n,
           *hy = tmp_n + n, *wb_u = hy + n, *wb_l = wb_u + n, *gcol = wb_l + n, *kg = gcol + n, *dy = kg + n,
           *dsbu = dy + n, *dsbl = dsbu + n, *dzbu = dsbl + n, *dzbl = dzbu + n, *asbu = dzbl + n, *asbl = asbu + n,
           *azbu = asbl + n, *azbl = azbu + n, *band = azbl + n, *lfac = band + W * n, *kept = lfac + W * n, /* kept: 2m + 3n, the stalled answer (below) */
           *h_points = kept + 2 * m + 3 * n; /* H point by point, as the Newton matrix is assembled */
    for (int d = 0; d < W; d++)
        for (int j = 0; j < n; j++) h_points[(size_t)j * W + d] = h[d * n + j];
    memset(asu, 0, sizeof(double) * m * 4);
    memset(asbu, 0, sizeof(double) * n * 4);
    for (int j = 0; j < n; j++) y[j] = fmin(max2(0.0, box_lo[j]), box_hi[j]);
    g_times(W, m, start, vals, y, gy);
    double t = 0.0;
    if (has_t) { /* start where every widened row holds: only the box and the fixed rows start infeasible */
        for (int i = 0; i < m; i++) {
            if (e_u[i] > 0.0) t = max2(t, (gy[i] - upper[i]) / e_u[i]);
            if (e_l[i] > 0.0) t = max2(t, (lower[i] - gy[i]) / e_l[i]);
        }
        t += 1.0;
    }
    double s_t = has_t ? t : 1.0, z_t = has_t ? 1.0 : 0.0; /* t ≥ 0 as  -t + s_t = 0, s_t ≥ 0 */
    double scale_p = 1.0, scale_d = has_t ? 1.0 + fabs(cost) : 1.0;
    for (int i = 0; i < m; i++) {
        double eu = has_t ? e_u[i] : 0.0, el = has_t ? e_l[i] : 0.0;
        s_u[i] = max2(upper[i] + eu * t - gy[i], 1.0);
        s_l[i] = max2(gy[i] - lower[i] + el * t, 1.0);
        z_u[i] = z_l[i] = 1.0;
        scale_p = max3(scale_p, 1.0 + fabs(lower[i]), 1.0 + fabs(upper[i]));
    }
    for (int j = 0; j < n; j++) {
        sb_u[j] = max2(box_hi[j] - y[j], 1.0);
        sb_l[j] = max2(y[j] - box_lo[j], 1.0);
        zb_u[j] = zb_l[j] = 1.0;
        scale_p = max3(scale_p, 1.0 + fabs(box_lo[j]), 1.0 + fabs(box_hi[j]));
        scale_d = max2(scale_d, 1.0 + fabs(f[j]));
    }
    double count = 2.0 * (m + n) + (has_t ? 1.0 : 0.0), kept_t = 0.0;
    int kept_at = -1;
    for (int iteration = 1; iteration <= max_it; iteration++) {
        h_times(W, n, h, y, hy);
        memset(r_d, 0, sizeof(double) * n);
        for (int i = 0; i < m; i++) { /* G y and Gᵀ(z_u − z_l) in one pass */
            const double *v = vals + W * i;
            gy[i] = row_dot(W, width[i], v, y + start[i]);
            row_add(W, width[i], v, z_u[i] - z_l[i], r_d + start[i]);
        }
        double primal = 0.0, gap = 0.0, worst_pair = 0.0, r_t = has_t ? cost - z_t : 0.0, r_pt = has_t ? -t + s_t : 0.0;
        if (has_t) {
            primal = fabs(r_pt);
            gap += s_t * z_t;
            worst_pair = s_t * z_t;
        }
        for (int i = 0; i < m; i++) {
            double eu = has_t ? e_u[i] : 0.0, el = has_t ? e_l[i] : 0.0;
            r_u[i] = gy[i] - eu * t + s_u[i] - upper[i];
            r_l[i] = -gy[i] - el * t + s_l[i] + lower[i];
            primal = max3(primal, fabs(r_u[i]), fabs(r_l[i]));
            gap += s_u[i] * z_u[i] + s_l[i] * z_l[i];
            worst_pair = max3(worst_pair, s_u[i] * z_u[i], s_l[i] * z_l[i]);
            r_t -= eu * z_u[i] + el * z_l[i];
        }
        double dual = fabs(r_t), terms = 0.0;
        for (int j = 0; j < n; j++) {
            terms = max3(terms, fabs(r_d[j]), fabs(hy[j]));
            r_d[j] += hy[j] + f[j] + zb_u[j] - zb_l[j];
            rb_u[j] = y[j] + sb_u[j] - box_hi[j];
            rb_l[j] = -y[j] + sb_l[j] + box_lo[j];
            primal = max3(primal, fabs(rb_u[j]), fabs(rb_l[j]));
            dual = max2(dual, fabs(r_d[j]));
            gap += sb_u[j] * zb_u[j] + sb_l[j] * zb_l[j];
            worst_pair = max3(worst_pair, sb_u[j] * zb_u[j], sb_l[j] * zb_l[j]);
        }
        if (primal <= tol * scale_p && dual <= tol * scale_d && worst_pair <= tol * scale_d * scale_p) {
            *t_out = t;
            return iteration;
        }
        /* Where the multipliers are large (a line a hair inside its γ), rounding in Gᵀz keeps the absolute dual
         * residual just above tol, and the iterates then drift off (measured: 1.9e-9 against 1.6e-9 from the 18th
         * iteration on, then up to 1e-2). The first iterate that meets the tolerance relative to Hy and Gᵀz as
         * well (kkt.py's stationarity) is kept; STALL iterations later, without the absolute one met, it is the
         * answer. Lines that meet the absolute tolerance are answered exactly as before. */
        double scale_r = max2(scale_d, 1.0 + terms);
        if (kept_at < 0 && primal <= tol * scale_p && dual <= tol * scale_r && worst_pair <= tol * scale_r * scale_p) {
            kept_at = iteration;
            kept_t = t;
            memcpy(kept, y, sizeof(double) * n);
            memcpy(kept + n, zb_l, sizeof(double) * n);
            memcpy(kept + 2 * n, zb_u, sizeof(double) * n);
            memcpy(kept + 3 * n, z_l, sizeof(double) * m);
            memcpy(kept + 3 * n + m, z_u, sizeof(double) * m);
        }
        if (kept_at > 0 && (iteration - kept_at >= STALL || iteration == max_it)) {
            memcpy(y, kept, sizeof(double) * n);
            memcpy(zb_l, kept + n, sizeof(double) * n);
            memcpy(zb_u, kept + 2 * n, sizeof(double) * n);
            memcpy(z_l, kept + 3 * n, sizeof(double) * m);
            memcpy(z_u, kept + 3 * n + m, sizeof(double) * m);
            *t_out = kept_t;
            return kept_at;
        }
        double mu = gap / count;
        /* Newton matrix K = H + Gᵀ W G + W_box and its factor */
        memcpy(band, h_points, sizeof(double) * W * n);
        for (int i = 0; i < m; i++) {
            w_u[i] = z_u[i] / s_u[i];
            w_l[i] = z_l[i] / s_l[i];
            row_outer(W, width[i], vals + W * i, w_u[i] + w_l[i], band + (size_t)start[i] * W);
        }
        for (int j = 0; j < n; j++) {
            wb_u[j] = zb_u[j] / sb_u[j];
            wb_l[j] = zb_l[j] / sb_l[j];
            band[(size_t)j * W] += wb_u[j] + wb_l[j];
        }
        /* near the optimum W spans many decades and the factorisation can lose definiteness to rounding:
           regularise the diagonal a little more each time (an inexact Newton step still converges) */
        int factored = cholesky_points(W, n, band, lfac);
        double largest = 0.0;
        for (int j = 0; j < n && !factored; j++) largest = max2(largest, band[(size_t)j * W]);
        for (double delta = 1e-14 * largest; !factored && delta < 1e-4 * largest; delta *= 100.0) {
            for (int j = 0; j < n; j++) band[(size_t)j * W] += delta;
            factored = cholesky_points(W, n, band, lfac);
        }
        if (!factored) { *t_out = t; return -iteration; }
        double d_tt = 0.0;
        if (has_t) {
            for (int i = 0; i < m; i++) {
                tmp_m[i] = -w_u[i] * e_u[i] + w_l[i] * e_l[i];
                d_tt += w_u[i] * e_u[i] * e_u[i] + w_l[i] * e_l[i] * e_l[i];
            }
            gt_times(W, n, m, start, vals, tmp_m, gcol);
            memcpy(kg, gcol, sizeof(double) * n);
            cho_solve_points(W, n, lfac, kg);
            d_tt += z_t / s_t;
            for (int j = 0; j < n; j++) d_tt -= gcol[j] * kg[j];
        }
        double sigma_mu = 0.0, alpha = 1.0, dt = 0.0, dst = 0.0, dzt = 0.0, ast = 0.0, azt = 0.0;
        for (int corrector = 0; corrector < 2; corrector++) {
            /* complementarity targets: s z (predictor), s z + Δs Δz − σμ (corrector) */
            memset(tmp_n, 0, sizeof(double) * n);
            for (int i = 0; i < m; i++) { /* v = S⁻¹(−c + Z r), and Gᵀ(v_u − v_l) accumulated in the same pass */
                double cu = s_u[i] * z_u[i] + (corrector ? asu[i] * azu[i] - sigma_mu : 0.0);
                double cl = s_l[i] * z_l[i] + (corrector ? asl[i] * azl[i] - sigma_mu : 0.0);
                dzu[i] = (-cu + z_u[i] * r_u[i]) / s_u[i];
                dzl[i] = (-cl + z_l[i] * r_l[i]) / s_l[i];
                double dv = dzu[i] - dzl[i];
                row_add(W, width[i], vals + W * i, dv, tmp_n + start[i]);
            }
            double rhs_t = -r_t, v_t = 0.0;
            if (has_t) {
                for (int i = 0; i < m; i++) rhs_t += e_u[i] * dzu[i] + e_l[i] * dzl[i];
                double ct = s_t * z_t + (corrector ? ast * azt - sigma_mu : 0.0);
                v_t = (-ct + z_t * r_pt) / s_t;
                rhs_t += v_t;
            }
            for (int j = 0; j < n; j++) {
                double cbu = sb_u[j] * zb_u[j] + (corrector ? asbu[j] * azbu[j] - sigma_mu : 0.0);
                double cbl = sb_l[j] * zb_l[j] + (corrector ? asbl[j] * azbl[j] - sigma_mu : 0.0);
                dzbu[j] = (-cbu + zb_u[j] * rb_u[j]) / sb_u[j];
                dzbl[j] = (-cbl + zb_l[j] * rb_l[j]) / sb_l[j];
                dy[j] = -r_d[j] - tmp_n[j] - (dzbu[j] - dzbl[j]);
            }
            cho_solve_points(W, n, lfac, dy);
            dt = 0.0;
            if (has_t) {
                double gdot = 0.0;
                for (int j = 0; j < n; j++) gdot += gcol[j] * dy[j];
                dt = (rhs_t - gdot) / d_tt;
                for (int j = 0; j < n; j++) dy[j] -= kg[j] * dt;
            }
            if (has_t) {
                dst = -r_pt + dt;
                dzt = v_t - (z_t / s_t) * dt;
            }
            /* ds, dz and the longest step that keeps s, z > 0, in one pass over the rows and one over the box */
            alpha = 1.0;
            for (int i = 0; i < m; i++) {
                double g = row_dot(W, width[i], vals + W * i, dy + start[i]);
                double eu = has_t ? e_u[i] : 0.0, el = has_t ? e_l[i] : 0.0;
                double a = -r_u[i] - g + eu * dt, b = -r_l[i] + g + el * dt;
                double c = dzu[i] + w_u[i] * (g - eu * dt), d = dzl[i] + w_l[i] * (-g - el * dt); /* dz = v + W (a·dy + b dt) */
                dsu[i] = a; dsl[i] = b; dzu[i] = c; dzl[i] = d;
                alpha = shorter(alpha, a, -s_u[i]);
                alpha = shorter(alpha, b, -s_l[i]);
                alpha = shorter(alpha, c, -z_u[i]);
                alpha = shorter(alpha, d, -z_l[i]);
            }
            for (int j = 0; j < n; j++) {
                double a = -rb_u[j] - dy[j], b = -rb_l[j] + dy[j];
                double c = dzbu[j] + wb_u[j] * dy[j], d = dzbl[j] - wb_l[j] * dy[j];
                dsbu[j] = a; dsbl[j] = b; dzbu[j] = c; dzbl[j] = d;
                alpha = shorter(alpha, a, -sb_u[j]);
                alpha = shorter(alpha, b, -sb_l[j]);
                alpha = shorter(alpha, c, -zb_u[j]);
                alpha = shorter(alpha, d, -zb_l[j]);
            }
            if (has_t) {
                if (dst < 0.0 && -s_t / dst < alpha) alpha = -s_t / dst;
                if (dzt < 0.0 && -z_t / dzt < alpha) alpha = -z_t / dzt;
            }
            if (corrector == 0) {
                double gap_aff = has_t ? (s_t + alpha * dst) * (z_t + alpha * dzt) : 0.0;
                ast = dst; azt = dzt;
                for (int i = 0; i < m; i++) {
                    gap_aff += (s_u[i] + alpha * dsu[i]) * (z_u[i] + alpha * dzu[i]) + (s_l[i] + alpha * dsl[i]) * (z_l[i] + alpha * dzl[i]);
                    asu[i] = dsu[i]; asl[i] = dsl[i]; azu[i] = dzu[i]; azl[i] = dzl[i];
                }
                for (int j = 0; j < n; j++) {
                    gap_aff += (sb_u[j] + alpha * dsbu[j]) * (zb_u[j] + alpha * dzbu[j]) + (sb_l[j] + alpha * dsbl[j]) * (zb_l[j] + alpha * dzbl[j]);
                    asbu[j] = dsbu[j]; asbl[j] = dsbl[j]; azbu[j] = dzbu[j]; azbl[j] = dzbl[j];
                }
                double ratio = fmin(max2(gap_aff / max2(gap, 1e-300), 0.0), 1.0);
                sigma_mu = ratio * ratio * ratio * mu;
            }
        }
        alpha = fmin(1.0, 0.995 * alpha);
        for (int j = 0; j < n; j++) {
            y[j] += alpha * dy[j];
            sb_u[j] += alpha * dsbu[j]; sb_l[j] += alpha * dsbl[j];
            zb_u[j] += alpha * dzbu[j]; zb_l[j] += alpha * dzbl[j];
        }
        for (int i = 0; i < m; i++) {
            s_u[i] += alpha * dsu[i]; s_l[i] += alpha * dsl[i];
            z_u[i] += alpha * dzu[i]; z_l[i] += alpha * dzl[i];
        }
        t += alpha * dt;
        s_t += alpha * dst;
        z_t += alpha * dzt;
    }
    *t_out = t;
    return -max_it;
}

INLINE void solve_all(int W, int p, int n, int m, const double *h, const long *start, const double *vals, const int *width, const double *f,
                      const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                      const double *e_l, const double *e_u, int has_t, double cost, double tol, int max_it,
                      double *y, double *t, double *z_l, double *z_u, double *zb_l, double *zb_u, int *iterations, double *work) {
    for (int k = 0; k < p; k++)
        iterations[k] = ipm(W, n, m, h, start, vals, width, f + (size_t)k * n, lower + (size_t)k * m, upper + (size_t)k * m,
                            box_lo + (size_t)k * n, box_hi + (size_t)k * n, has_t ? e_l + (size_t)k * m : NULL,
                            has_t ? e_u + (size_t)k * m : NULL, has_t, cost, tol, max_it, y + (size_t)k * n, t + k,
                            z_l + (size_t)k * m, z_u + (size_t)k * m, zb_l + (size_t)k * n, zb_u + (size_t)k * n, work);
}

/* W: the rows' width (the consecutive variables a row touches) = the band's levels (H's half-bandwidth + 1).
 * Width 4, a cubic B-spline's rows, and 16, the viseme channels' (4 points × 4 slots), are compiled on their
 * own so that their loops unroll. */
CLONES int assetgen_banded_solve(int W, int p, int n, int m, const double *h, const long *start, const double *vals, const double *f,
                          const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                          const double *e_l, const double *e_u, int has_t, double cost, double tol, int max_it,
                          double *y, double *t, double *z_l, double *z_u, double *zb_l, double *zb_u, int *iterations) {
    double *work = malloc(sizeof(double) * (19 * (size_t)m + 27 * (size_t)n + 3 * W * (size_t)n));
    int *width = malloc(sizeof(int) * ((size_t)m + 1));
    if (!work || !width) { free(work); free(width); return 0; }
    row_widths(W, m, vals, width);
    if (W == 4)
        solve_all(4, p, n, m, h, start, vals, width, f, lower, upper, box_lo, box_hi, e_l, e_u, has_t, cost, tol, max_it, y, t, z_l, z_u, zb_l, zb_u, iterations, work);
    else if (W == 16)
        solve_all(16, p, n, m, h, start, vals, width, f, lower, upper, box_lo, box_hi, e_l, e_u, has_t, cost, tol, max_it, y, t, z_l, z_u, zb_l, zb_u, iterations, work);
    else
        solve_all(W, p, n, m, h, start, vals, width, f, lower, upper, box_lo, box_hi, e_l, e_u, has_t, cost, tol, max_it, y, t, z_l, z_u, zb_l, zb_u, iterations, work);
    free(work);
    free(width);
    return 1;
}

CLONES int assetgen_banded_factor_solve(int W, int n, const double *h, int p, double *rhs) {
    double *l = malloc(sizeof(double) * W * (size_t)n);
    if (!l) return 0;
    int ok = cholesky(W, n, h, l);
    if (ok)
        for (int k = 0; k < p; k++) cho_solve(W, n, l, rhs + (size_t)k * n);
    free(l);
    return ok;
}

/* Polish an answer to the exact optimum of an active set: the rows (and box sides) with side ±1 are held at
 * their upper/lower bounds, and the equality-constrained QP is solved by
 * the method of multipliers on  K = H + ρ JᵀJ  (banded like the Newton matrix): y = K⁻¹(−f − Jᵀμ + ρ Jᵀb),
 * μ += ρ (J y − b), which converges in a few steps for a large ρ. The caller checks the result (signs of
 * the multipliers, feasibility of the other rows) and keeps the interior-point answer otherwise.
 * On return: y and the multipliers of the polished answer; 0 if K could not be factorised. */
INLINE int polish(int W, int n, int m, const double *h, const long *start, const double *vals, const double *f,
                  const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                  const signed char *side, const signed char *sideb,
                  double *y, double *z_l, double *z_u, double *zb_l, double *zb_u, double *work) {
    double *gy = work, *mu = gy + m, *target = mu + m, *tmp_m = target + m;
    double *rhs = tmp_m + m, *mub = rhs + n, *targetb = mub + n, *band = targetb + n, *lfac = band + W * n;  /* 4m + 3n + 8n */
    long *active = (long *)(lfac + W * n), count = 0; /* the rows held (m more): the others add nothing below */
    for (int i = 0; i < m; i++)
        if (side[i]) active[count++] = i;
    double scale = 0.0;
    for (int j = 0; j < n; j++) scale = max2(scale, fabs(h[j]));
    double rho = 1e7 * max2(scale, 1e-300);
    for (int i = 0; i < m; i++) {
        mu[i] = side[i] ? z_u[i] - z_l[i] : 0.0;
        target[i] = side[i] > 0 ? upper[i] : lower[i];
    }
    for (int j = 0; j < n; j++) {
        mub[j] = sideb[j] ? zb_u[j] - zb_l[j] : 0.0;
        targetb[j] = sideb[j] > 0 ? box_hi[j] : box_lo[j];
    }
    memcpy(band, h, sizeof(double) * W * n);
    for (int i = 0; i < m; i++) {
        if (!side[i]) continue;
        const double *v = vals + W * i;
        for (int a = 0; a < W; a++)
            for (int b = 0; b <= a; b++) band[(a - b) * n + start[i] + b] += rho * v[a] * v[b];
    }
    for (int j = 0; j < n; j++)
        if (sideb[j]) band[j] += rho;
    if (!cholesky(W, n, band, lfac)) return 0;
    /* Gᵀ(μ − ρ b) and G y over the held rows only: a free row's term is v · 0 = ±0, which leaves every sum as
     * it is (a sum from +0 is never −0), so the answer is the one of the passes over all the rows */
    for (int step = 0; step < 16; step++) {
        memset(rhs, 0, sizeof(double) * n);
        for (long k = 0; k < count; k++) {
            long i = active[k];
            const double *v = vals + W * i;
            double *o = rhs + start[i], z = mu[i] - rho * target[i];
            for (int a = 0; a < W; a++) o[a] += v[a] * z;
        }
        for (int j = 0; j < n; j++) rhs[j] = -f[j] - rhs[j] - (sideb[j] ? mub[j] - rho * targetb[j] : 0.0);
        cho_solve(W, n, lfac, rhs);
        memcpy(y, rhs, sizeof(double) * n);
        for (long k = 0; k < count; k++) {
            long i = active[k];
            const double *v = vals + W * i, *x = y + start[i];
            double sum = 0.0;
            for (int a = 0; a < W; a++) sum += v[a] * x[a];
            mu[i] += rho * (sum - target[i]);
        }
        for (int j = 0; j < n; j++)
            if (sideb[j]) mub[j] += rho * (y[j] - targetb[j]);
    }
    for (int i = 0; i < m; i++) { /* a wrong sign stays visible as a negative multiplier */
        z_u[i] = side[i] > 0 ? mu[i] : 0.0;
        z_l[i] = side[i] < 0 ? -mu[i] : 0.0;
    }
    for (int j = 0; j < n; j++) {
        zb_u[j] = sideb[j] > 0 ? mub[j] : 0.0;
        zb_l[j] = sideb[j] < 0 ? -mub[j] : 0.0;
    }
    return 1;
}

/* Rounds of polish: after each, the most violated bound joins the active set, or else the active bound
 * whose multiplier pulls the wrong way hardest leaves it (one change a round, as a primal active-set method
 * makes). Returns 1 when a round's answer is feasible with rightly signed multipliers. */
INLINE int polish_rounds(int W, int n, int m, const double *h, const long *start, const double *vals, const double *f,
                         const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                         signed char *side, signed char *sideb, double *y, double *z_l, double *z_u, double *zb_l,
                         double *zb_u, int rounds, double *work, double *gy) {
    for (int round = 0; round < rounds; round++) {
        if (!polish(W, n, m, h, start, vals, f, lower, upper, box_lo, box_hi, side, sideb, y, z_l, z_u, zb_l, zb_u, work)) return 0;
        g_times(W, m, start, vals, y, gy);
        double worst = 1e-10;
        int at = -1, up = 0;
        for (int i = 0; i < m; i++) {
            double above = (gy[i] - upper[i]) / (1.0 + fabs(upper[i])), below = (lower[i] - gy[i]) / (1.0 + fabs(lower[i]));
            if (above > worst) { worst = above; at = i; up = 1; }
            if (below > worst) { worst = below; at = i; up = -1; }
        }
        for (int j = 0; j < n; j++) {
            double above = (y[j] - box_hi[j]) / (1.0 + fabs(box_hi[j])), below = (box_lo[j] - y[j]) / (1.0 + fabs(box_lo[j]));
            if (above > worst) { worst = above; at = m + j; up = 1; }
            if (below > worst) { worst = below; at = m + j; up = -1; }
        }
        if (at >= 0) {
            if (at < m) side[at] = (signed char)up; else sideb[at - m] = (signed char)up;
            continue;
        }
        double largest = 0.0;
        for (int i = 0; i < m; i++) largest = max3(largest, fabs(z_u[i]), fabs(z_l[i]));
        for (int j = 0; j < n; j++) largest = max3(largest, fabs(zb_u[j]), fabs(zb_l[j]));
        double wrong = -1e-9 * (1.0 + largest);
        for (int i = 0; i < m; i++) {
            double z = side[i] > 0 ? z_u[i] : (side[i] < 0 ? z_l[i] : 0.0);
            if (z < wrong) { wrong = z; at = i; }
        }
        for (int j = 0; j < n; j++) {
            double z = sideb[j] > 0 ? zb_u[j] : (sideb[j] < 0 ? zb_l[j] : 0.0);
            if (z < wrong) { wrong = z; at = m + j; }
        }
        if (at < 0) return 1;
        if (at < m) side[at] = 0; else sideb[at - m] = 0;
    }
    return 0;
}

INLINE void polish_all(int W, int p, int n, int m, const double *h, const long *start, const double *vals, const double *f,
                       const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                       signed char *side, signed char *sideb, int rounds,
                       double *y, double *z_l, double *z_u, double *zb_l, double *zb_u, int *ok, double *work, double *gy) {
    for (int k = 0; k < p; k++)
        ok[k] = polish_rounds(W, n, m, h, start, vals, f + (size_t)k * n, lower + (size_t)k * m, upper + (size_t)k * m,
                              box_lo + (size_t)k * n, box_hi + (size_t)k * n, side + (size_t)k * m, sideb + (size_t)k * n,
                              y + (size_t)k * n, z_l + (size_t)k * m, z_u + (size_t)k * m, zb_l + (size_t)k * n,
                              zb_u + (size_t)k * n, rounds, work, gy);
}

CLONES int assetgen_banded_polish(int W, int p, int n, int m, const double *h, const long *start, const double *vals, const double *f,
                           const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                           signed char *side, signed char *sideb, int rounds,
                           double *y, double *z_l, double *z_u, double *zb_l, double *zb_u, int *ok) {
    size_t used = 5 * (size_t)m + 3 * (size_t)n + 2 * W * (size_t)n; /* polish(): 4m + 3n + 2Wn, its rows held m */
    double *work = malloc(sizeof(double) * (used + (size_t)m));
    if (!work) return 0;
    double *gy = work + used;
    if (W == 4)
        polish_all(4, p, n, m, h, start, vals, f, lower, upper, box_lo, box_hi, side, sideb, rounds, y, z_l, z_u, zb_l, zb_u, ok, work, gy);
    else if (W == 16)
        polish_all(16, p, n, m, h, start, vals, f, lower, upper, box_lo, box_hi, side, sideb, rounds, y, z_l, z_u, zb_l, zb_u, ok, work, gy);
    else
        polish_all(W, p, n, m, h, start, vals, f, lower, upper, box_lo, box_hi, side, sideb, rounds, y, z_l, z_u, zb_l, zb_u, ok, work, gy);
    free(work);
    return 1;
}

/* The viseme channels' QP (channels.py), assembled point by point: the same rows and bands as the numpy
 * assembly, without its (targets × 16 × 16) temporaries. L slots a point, K PCs, V channels; d is (K, V),
 * slot (padded, L). A row over points p0 … p0 + A − 1 lands in the window of 4 points from
 * clip(p0, 0, padded − 4); the points outside the free ones are fixed at 0 and left out. */
INLINE long window_first(long p0, int padded) { return p0 < 0 ? 0 : (p0 > padded - 4 ? padded - 4 : p0); }

/* One row per PC: coefficient (a, l) = c[a] · d[j, slot[p0 + a, l]] for a < A. */
static void channel_rows(int K, int V, int L, int points, int padded, const double *d, const long *slot, int count,
                         int A, const long *p0, const double *c, long *start, double *vals) {
    int width = 4 * L;
    for (int j = 0; j < K; j++)
        for (int t = 0; t < count; t++) {
            long row = (long)j * count + t, first = window_first(p0[t], padded);
            double *out = vals + row * width;
            memset(out, 0, sizeof(double) * width);
            start[row] = first * L;
            for (int a = 0; a < A; a++) {
                long point = p0[t] + a, at = point - first;
                if (point < 0 || point >= points || at < 0 || at >= 4) continue;
                for (int l = 0; l < L; l++) out[at * L + l] = c[t * A + a] * d[j * V + slot[point * L + l]];
            }
        }
}

/* Each target's window: the basis at every slot (0 where the point is fixed) and the slots' channels. */
static void target_window(int L, int points, int padded, const long *slot, long p0, const double *basis, double *window,
                          long *channel) {
    long first = window_first(p0, padded);
    for (int a = 0; a < 4; a++)
        for (int l = 0; l < L; l++) {
            window[a * L + l] = 0.0;
            channel[a * L + l] = slot[(first + a) * L + l];
        }
    for (int a = 0; a < 4; a++) {
        long point = p0 + a, at = point - first;
        if (point < 0 || point >= points || at < 0 || at >= 4) continue;
        for (int l = 0; l < L; l++) window[at * L + l] = basis[a];
    }
}

/* data += w c cᵀ ∘ (DᵀD)[s, s′] and tie += w c cᵀ ∘ [s = s′] over each target's window, lower band storage,
 * each entry's terms added in the numpy assembly's order (the answers are reproduced bit for bit) */
static void channel_terms(int V, int L, int m, int points, int padded, const double *gram, const long *slot,
                          const long *p0, const double *basis, const double *weights, double *data, double *tie) {
    int width = 4 * L;
    long size = (long)padded * L;
    double window[width];
    long channel[width];
    for (int t = 0; t < m; t++) {
        target_window(L, points, padded, slot, p0[t], basis + 4 * t, window, channel);
        long first = window_first(p0[t], padded) * L;
        for (int a = 0; a < width; a++) {
            if (first + a >= size) break;
            for (int b = 0; b <= a; b++) {
                double outer = weights[t] * window[a] * window[b];
                long at = (long)(a - b) * size + first + b;
                data[at] += outer * gram[channel[a] * V + channel[b]];
                tie[at] += channel[a] == channel[b] ? outer : 0.0;
            }
        }
    }
}

/* Σ_v ∫ c_v″²: the scalar energy band R (4, n, from the first free point on) between points i and i + e wherever
 * two slots hold one channel */
static void channel_energy(int L, int points, int padded, int n, const long *slot, const double *energy, double *band) {
    long size = (long)padded * L;
    for (int e = 0; e < 4; e++)
        for (int i = 0; i + e < points; i++)
            for (int a = 0; a < L; a++)
                for (int b = e ? 0 : a; b < L; b++)
                    if (slot[(i + e) * L + b] == slot[i * L + a])
                        band[(long)(e * L + b - a) * size + (long)i * L + a] += energy[e * n + i];
}

CLONES int assetgen_channel_assemble(int K, int V, int L, int m, int r, int points, int padded, int n, const double *d,
                              const double *gram, const long *slot, const long *p0, const double *basis, const double *weights, const long *a0,
                              const double *accel, const double *energy, long *start, double *vals, double *data, double *tie,
                              double *energy_band) {
    int width = 4 * L;
    channel_rows(K, V, L, points, padded, d, slot, m, 4, p0, basis, start, vals);
    long done = (long)K * m;
    channel_rows(K, V, L, points, padded, d, slot, r, 3, a0, accel, start + done, vals + done * width);
    done += (long)K * r;
    for (long p = 0; p < points; p++) { /* Σ_l y[p, l] ≤ 1 */
        long first = window_first(p, padded);
        double *out = vals + (done + p) * width;
        memset(out, 0, sizeof(double) * width);
        start[done + p] = first * L;
        for (int l = 0; l < L; l++) out[(p - first) * L + l] = 1.0;
    }
    channel_terms(V, L, m, points, padded, gram, slot, p0, basis, weights, data, tie);
    channel_energy(L, points, padded, n, slot, energy, energy_band);
    return 1;
}

/* f = −2 w_t c ((DᵀV)[s, t] + μ [s = the key's channel]) over each target's window; pulled = DᵀV (V, m) */
CLONES int assetgen_channel_linear(int L, int m, int points, int padded, const double *pulled, const long *slot,
                            const long *p0, const double *basis, const double *weights, const long *keys, double mu,
                            double *f) {
    int width = 4 * L;
    double window[width];
    long channel[width];
    for (int t = 0; t < m; t++) {
        target_window(L, points, padded, slot, p0[t], basis + 4 * t, window, channel);
        long first = window_first(p0[t], padded) * L;
        for (int q = 0; q < width; q++) {
            double own = keys[t] >= 0 && channel[q] == keys[t] ? 1.0 : 0.0;
            f[first + q] += -2.0 * weights[t] * window[q] * (pulled[channel[q] * m + t] + mu * own);
        }
    }
    return 1;
}

/* The relative KKT residuals of kkt.py (primal, dual, complementarity, stationarity) of P answers to problems
 * sharing H (lower band storage, the answers' units) and G; the multipliers are multiplied by ``sigma`` first
 * (the solver's are in the units of H / sigma). out: (P, 4). */
static void kkt_one(int W, int n, int m, const double *h, const long *start, const double *vals, const int *width,
                    const double *f, const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                    const double *y, const double *z_l, const double *z_u, const double *zb_l, const double *zb_u,
                    double sigma, double *gy, double *grad, double *hy, double *out) {
    double bound = 0.0, violation = 0.0, largest = 0.0, smallest = 0.0;
    for (int i = 0; i < m; i++) {
        gy[i] = row_dot(W, width[i], vals + (size_t)W * i, y + start[i]);
        bound = max3(bound, fabs(lower[i]), fabs(upper[i]));
        violation = max3(violation, (lower[i] - gy[i]) / (1.0 + fabs(lower[i])), (gy[i] - upper[i]) / (1.0 + fabs(upper[i])));
        largest = max3(largest, fabs(sigma * z_l[i]), fabs(sigma * z_u[i]));
        smallest = fmin(smallest, fmin(sigma * z_l[i], sigma * z_u[i]));
    }
    for (int j = 0; j < n; j++) {
        bound = max3(bound, fabs(box_lo[j]), fabs(box_hi[j]));
        violation = max3(violation, (box_lo[j] - y[j]) / (1.0 + fabs(box_lo[j])), (y[j] - box_hi[j]) / (1.0 + fabs(box_hi[j])));
        largest = max3(largest, fabs(sigma * zb_l[j]), fabs(sigma * zb_u[j]));
        smallest = fmin(smallest, fmin(sigma * zb_l[j], sigma * zb_u[j]));
    }
    bound += 1.0;
    largest += 1.0;
    double pairs = 0.0; /* max |max(z, 0) · slack| */
    for (int i = 0; i < m; i++)
        pairs = max3(pairs, fabs(max2(sigma * z_l[i], 0.0) * (gy[i] - lower[i])), fabs(max2(sigma * z_u[i], 0.0) * (upper[i] - gy[i])));
    for (int j = 0; j < n; j++)
        pairs = max3(pairs, fabs(max2(sigma * zb_l[j], 0.0) * (y[j] - box_lo[j])), fabs(max2(sigma * zb_u[j], 0.0) * (box_hi[j] - y[j])));
    h_times(W, n, h, y, hy);
    memset(grad, 0, sizeof(double) * n);
    for (int i = 0; i < m; i++) row_add(W, width[i], vals + (size_t)W * i, sigma * z_u[i] - sigma * z_l[i], grad + start[i]);
    double terms = 0.0, worst = 0.0;
    for (int j = 0; j < n; j++) {
        terms = max3(terms, fabs(hy[j]), max2(fabs(f[j]), fabs(grad[j])));
        worst = max2(worst, fabs(hy[j] + f[j] + grad[j] + sigma * zb_u[j] - sigma * zb_l[j]));
    }
    out[0] = violation;
    out[1] = max2(-smallest, 0.0) / largest;
    out[2] = pairs / (largest * bound);
    out[3] = worst / (1.0 + terms);
    int broken = 0; /* a NaN anywhere fails every check, as numpy's max would carry it */
    for (int i = 0; i < m; i++) broken |= isnan(gy[i]) || isnan(z_l[i]) || isnan(z_u[i]);
    for (int j = 0; j < n; j++) broken |= isnan(y[j]) || isnan(zb_l[j]) || isnan(zb_u[j]) || isnan(hy[j]) || isnan(f[j]);
    if (broken)
        for (int k = 0; k < 4; k++) out[k] = NAN;
}

CLONES int assetgen_banded_kkt(int W, int p, int n, int m, const double *h, const long *start, const double *vals, const double *f,
                        const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                        const double *y, const double *z_l, const double *z_u, const double *zb_l, const double *zb_u,
                        double sigma, double *out) {
    double *work = malloc(sizeof(double) * ((size_t)m + 2 * (size_t)n + 1));
    int *width = malloc(sizeof(int) * ((size_t)m + 1));
    if (!work || !width) { free(work); free(width); return 0; }
    row_widths(W, m, vals, width);
    for (int k = 0; k < p; k++)
        kkt_one(W, n, m, h, start, vals, width, f + (size_t)k * n, lower + (size_t)k * m, upper + (size_t)k * m,
                box_lo + (size_t)k * n, box_hi + (size_t)k * n, y + (size_t)k * n, z_l + (size_t)k * m, z_u + (size_t)k * m,
                zb_l + (size_t)k * n, zb_u + (size_t)k * n, sigma, work, work + m, work + m + n, out + 4 * (size_t)k);
    free(work);
    free(width);
    return 1;
}

/* band += Rᵀ diag(weights) R for rows of ``width`` values at columns first[r] …, lower band storage (levels,
 * n): spline.add_to_band's numpy form bit for bit, whose sums per entry run in the rows' order from 0 and are
 * then added to the band. */
CLONES int assetgen_add_to_band(int levels, int n, int count, int width, const long *first, const double *values,
                         const double *weights, double *band) {
    double *sum = calloc((size_t)levels * n, sizeof(double));
    if (!sum) return 0;
    for (int r = 0; r < count; r++) {
        const double *v = values + (size_t)r * width;
        for (int a = 0; a < width; a++)
            for (int b = 0; b <= a; b++) {
                long column = first[r] + b;
                if (first[r] + a >= n || column < 0 || a - b >= levels) continue;
                sum[(size_t)(a - b) * n + column] += weights[r] * v[a] * v[b];
            }
    }
    for (size_t k = 0; k < (size_t)levels * n; k++) band[k] += sum[k];
    free(sum);
    return 1;
}

/* channels.choose_slots compiled (the same choice, an integer one): each point's ``slots`` channels are the
 * distinct visemes of the 2·window spoken keys around the middle of its basis function, nearest first (ties
 * in the keys' order), then the other channels in order; sorted. middle: (padded,); times, keys: the spoken
 * keys' (count,). */
int assetgen_choose_slots(int padded, int count, int channels, int slots, const double *middle, const double *times,
                          const long *keys, long *out) {
    int window = 2 * slots, width = 2 * window;
    long near[width], chosen[slots];
    double distance[width];
    for (int p = 0; p < padded; p++) {
        int found = 0;
        if (count > 0) {
            long low = 0, high = count; /* the first key at or after the middle (numpy's searchsorted, side left) */
            while (low < high) {
                long mid = low + (high - low) / 2;
                if (times[mid] < middle[p]) low = mid + 1; else high = mid;
            }
            for (int q = 0; q < width; q++) {
                long k = low - window + q;
                near[q] = k < 0 ? 0 : (k > count - 1 ? count - 1 : k);
                distance[q] = fabs(times[near[q]] - middle[p]);
            }
            for (int q = 1; q < width; q++) { /* a stable sort by distance */
                long key = near[q];
                double at = distance[q];
                int r = q - 1;
                for (; r >= 0 && distance[r] > at; r--) { distance[r + 1] = distance[r]; near[r + 1] = near[r]; }
                distance[r + 1] = at;
                near[r + 1] = key;
            }
            for (int q = 0; q < width && found < slots; q++) {
                long channel = keys[near[q]], seen = 0;
                for (int s = 0; s < found; s++) seen |= chosen[s] == channel;
                if (!seen) chosen[found++] = channel;
            }
        }
        for (long channel = 0; channel < channels && found < slots; channel++) {
            long seen = 0;
            for (int s = 0; s < found; s++) seen |= chosen[s] == channel;
            if (!seen) chosen[found++] = channel;
        }
        for (int q = 1; q < found; q++) { /* ascending */
            long key = chosen[q];
            int r = q - 1;
            for (; r >= 0 && chosen[r] > key; r--) chosen[r + 1] = chosen[r];
            chosen[r + 1] = key;
        }
        for (int s = 0; s < slots; s++) out[(size_t)p * slots + s] = chosen[s];
    }
    return 1;
}

/* spline.energy_band compiled, bit for bit: R = D2ᵀ G D2 (4, n) of the clamped cubic knots (n + 4 of them), G
 * the hat functions' Gram matrix, added as numpy adds it (four passes, each summed apart, then added). */
int assetgen_energy_band(int n, const double *knots, double *band) {
    if (n < 3) return 1;
    double *work = malloc(sizeof(double) * (10 * (size_t)n + 8)); /* h, d2 (3), g, pair (4), off */
    long *first = malloc(sizeof(long) * ((size_t)n + 1));
    if (!work || !first) { free(work); free(first); return 0; }
    double *h = work, *d2 = h + n, *g = d2 + 3 * (size_t)n, *pair = g + n, *off = pair + 4 * (size_t)n - 4;
    int distinct = 0; /* the gaps between the distinct knots of knots[2 : n + 2] */
    double last = knots[2];
    for (int k = 3; k < n + 2; k++)
        if (knots[k] != last) { h[distinct++] = knots[k] - last; last = knots[k]; }
    for (int j = 0; j < n - 2; j++) { /* second_derivative_diagonals */
        double s1 = 3.0 / (knots[j + 4] - knots[j + 1]), s1n = 3.0 / (knots[j + 5] - knots[j + 2]);
        double s2 = 2.0 / (knots[j + 4] - knots[j + 2]);
        d2[3 * j] = s2 * s1;
        d2[3 * j + 1] = -s2 * (s1 + s1n);
        d2[3 * j + 2] = s2 * s1n;
        g[j] = (j < distinct ? h[j] : 0.0) / 3 + (j >= 1 && j - 1 < distinct ? h[j - 1] : 0.0) / 3;
        first[j] = j;
    }
    for (int j = 0; j < n - 3; j++) {
        pair[4 * j] = d2[3 * j];
        pair[4 * j + 1] = d2[3 * j + 1] + d2[3 * j + 3];
        pair[4 * j + 2] = d2[3 * j + 2] + d2[3 * j + 4];
        pair[4 * j + 3] = d2[3 * j + 5];
        off[j] = h[j] / 6;
    }
    int ok = assetgen_add_to_band(4, n, n - 2, 3, first, d2, g, band);
    ok = ok && assetgen_add_to_band(4, n, n - 3, 4, first, pair, off, band);
    for (int j = 0; j < n - 3; j++) off[j] = -off[j];
    ok = ok && assetgen_add_to_band(4, n, n - 3, 3, first, d2, off, band);
    ok = ok && assetgen_add_to_band(4, n, n - 3, 3, first + 1, d2 + 3, off, band);
    free(work);
    free(first);
    return ok;
}

/* spline.basis_rows compiled, bit for bit: each t's knot interval (numpy's searchsorted, side right, clipped to
 * [degree, n − 1]) and the degree + 1 basis values by The NURBS Book's A2.2, the same operations in the same
 * order. first: (m,), values: (m, degree + 1). */
int assetgen_basis_rows(int count, const double *knots, int degree, int m, const double *t, long *first, double *values) {
    int n = count - degree - 1, width = degree + 1;
    double left[width], right[width];
    for (int k = 0; k < m; k++) {
        double x = t[k];
        long low = 0, high = count; /* the first knot above x: NaN sorts last, as numpy has it */
        while (low < high) {
            long mid = low + (high - low) / 2;
            if (x < knots[mid]) high = mid; else low = mid + 1;
        }
        long i = low - 1;
        i = i < degree ? degree : (i > n - 1 ? n - 1 : i);
        for (int j = 0; j < width; j++) {
            left[j] = x - knots[i + 1 - j];
            right[j] = knots[i + j] - x;
        }
        double *v = values + (size_t)k * width;
        v[0] = 1.0;
        for (int j = 1; j < width; j++) v[j] = 0.0;
        for (int j = 1; j <= degree; j++) {
            double saved = 0.0;
            for (int r = 0; r < j; r++) {
                double temp = v[r] / (right[r + 1] + left[j - r]);
                v[r] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            v[j] = saved;
        }
        first[k] = i - degree;
    }
    return 1;
}

static int ascending(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* spline.knot_vector compiled, bit for bit, for finite times: the distinct breaks (start, the times, end), per_gap
 * knots evenly inside every gap, sorted, rounded to float32 where that keeps them increasing, the ends 4 times.
 * knots: room for 8 + (m + 2)(per_gap + 1); returns how many were written (0: out of memory, −1: a time not
 * finite). */
int assetgen_knot_vector(double start, double end, int m, const double *times, int per_gap, double *knots) {
    int finite = isfinite(start) && isfinite(end);
    for (int k = 0; k < m; k++) finite &= isfinite(times[k]) != 0;
    if (!finite) return -1; /* numpy's order of NaN and inf is the numpy form's to keep */
    double *breaks = malloc(sizeof(double) * ((size_t)m + 2) * ((size_t)per_gap + 2));
    if (!breaks) return 0;
    breaks[0] = start;
    memcpy(breaks + 1, times, sizeof(double) * m);
    breaks[m + 1] = end;
    qsort(breaks, (size_t)m + 2, sizeof(double), ascending);
    int b = 0; /* np.unique: the sorted values, each once */
    for (int k = 0; k < m + 2; k++)
        if (k == 0 || breaks[k] != breaks[b - 1]) breaks[b++] = breaks[k];
    double *inner = breaks + b;
    int count = 0;
    for (int k = 1; k < b - 1; k++) inner[count++] = breaks[k];
    for (int k = 0; k + 1 < b; k++) {
        double gap = breaks[k + 1] - breaks[k];
        for (int q = 1; q <= per_gap; q++) inner[count++] = breaks[k] + gap * ((double)q / (double)(per_gap + 1));
    }
    qsort(inner, (size_t)count, sizeof(double), ascending);
    int rounded = 1; /* every step of start, the rounded knots, end positive */
    double last = start;
    for (int k = 0; k < count; k++) {
        double r = (double)(float)inner[k];
        rounded &= r - last > 0.0;
        last = r;
    }
    rounded &= end - last > 0.0;
    for (int k = 0; k < 4; k++) knots[k] = start;
    for (int k = 0; k < count; k++) knots[4 + k] = rounded ? (double)(float)inner[k] : inner[k];
    for (int k = 0; k < 4; k++) knots[4 + count + k] = end;
    free(breaks);
    return count + 8;
}

/* banded.band_times compiled, bit for bit: M x for the symmetric matrix in lower band storage (levels, n) and p
 * vectors x (p, n), each entry's terms added as numpy adds them (h_times' order). */
CLONES int assetgen_band_times(int levels, int n, const double *band, int p, const double *x, double *out) {
    for (int k = 0; k < p; k++) h_times(levels, n, band, x + (size_t)k * n, out + (size_t)k * n);
    return 1;
}

/* kkt.residuals_without_multipliers compiled, bit for bit: the primal and stationarity residuals of P answers
 * whose multipliers are all 0, G y given (gy, (p, m)); NaN where numpy's max would carry one. out: (p, 2). */
static inline double max_nan(double a, double b) { return isnan(a) || isnan(b) ? NAN : (a >= b ? a : b); } /* np.maximum's */

CLONES int assetgen_residuals_at_zero(int W, int p, int n, int m, const double *h, const double *f, const double *lower,
                               const double *upper, const double *box_lo, const double *box_hi, const double *y,
                               const double *gy, double *out) {
    double *hy = malloc(sizeof(double) * ((size_t)n + 1));
    if (!hy) return 0;
    for (int k = 0; k < p; k++) {
        const double *lo = lower + (size_t)k * m, *hi = upper + (size_t)k * m, *g = gy + (size_t)k * m;
        const double *blo = box_lo + (size_t)k * n, *bhi = box_hi + (size_t)k * n, *x = y + (size_t)k * n, *fk = f + (size_t)k * n;
        double violation = 0.0;
        for (int i = 0; i < m; i++) violation = max_nan(violation, (lo[i] - g[i]) / (1.0 + fabs(lo[i])));
        for (int i = 0; i < m; i++) violation = max_nan(violation, (g[i] - hi[i]) / (1.0 + fabs(hi[i])));
        for (int j = 0; j < n; j++) violation = max_nan(violation, (blo[j] - x[j]) / (1.0 + fabs(blo[j])));
        for (int j = 0; j < n; j++) violation = max_nan(violation, (x[j] - bhi[j]) / (1.0 + fabs(bhi[j])));
        h_times(W, n, h, x, hy);
        double largest_hy = fabs(hy[0]), largest_f = fabs(fk[0]), worst = fabs(hy[0] + fk[0]);
        for (int j = 1; j < n; j++) {
            largest_hy = max_nan(largest_hy, fabs(hy[j]));
            largest_f = max_nan(largest_f, fabs(fk[j]));
            worst = max_nan(worst, fabs(hy[j] + fk[j]));
        }
        out[2 * (size_t)k] = violation;
        out[2 * (size_t)k + 1] = worst / (1.0 + max_nan(largest_hy, largest_f));
    }
    free(hy);
    return 1;
}
