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

/* cholesky() of a matrix held point by point, a[j*W + d] = A[j+d][j] (the Newton matrix is assembled so: a
 * row's updates are then contiguous); the same operations in the same order, so the same factor, band-major. */
INLINE int cholesky_by_point(int W, int n, const double *a, double *l) {
    for (int j = 0; j < n; j++) {
        int reach = j < W - 1 ? j : W - 1;
        double s = a[(size_t)j * W];
        for (int d = 1; d <= reach; d++) s -= l[d * n + j - d] * l[d * n + j - d];
        if (!(s > 0.0)) return 0;
        double root = sqrt(s);
        l[j] = root;
        for (int i = 1; i < W; i++) {
            if (j + i >= n) { l[i * n + j] = 0.0; continue; }
            double v = a[(size_t)j * W + i];
            int top = reach < W - i - 1 ? reach : W - i - 1;
            for (int d = 1; d <= top; d++) v -= l[(i + d) * n + j - d] * l[d * n + j - d];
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
INLINE int ipm(int W, int n, int m, const double *h, const long *start, const double *vals, const double *f,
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
            const double *v = vals + W * i, *x = y + start[i];
            double sum = 0.0;
            for (int a = 0; a < W; a++) sum += v[a] * x[a];
            gy[i] = sum;
            double dz = z_u[i] - z_l[i];
            double *o = r_d + start[i];
            for (int a = 0; a < W; a++) o[a] += v[a] * dz;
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
            double w = w_u[i] + w_l[i], vw[W];
            const double *v = vals + W * i;
            int width = W; /* the rows' zero tails (a sum row is a quarter of its width) add nothing */
            while (width > 0 && v[width - 1] == 0.0) width--;
            for (int a = 0; a < width; a++) vw[a] = v[a] * w;
            double *first = band + (size_t)start[i] * W;
            for (int b = 0; b < width; b++) { /* column c0 + b, levels a − b: contiguous */
                double *column = first + (size_t)b * (W - 1);
                for (int a = b; a < width; a++) column[a] += vw[a] * v[b];
            }
        }
        for (int j = 0; j < n; j++) {
            wb_u[j] = zb_u[j] / sb_u[j];
            wb_l[j] = zb_l[j] / sb_l[j];
            band[(size_t)j * W] += wb_u[j] + wb_l[j];
        }
        /* near the optimum W spans many decades and the factorisation can lose definiteness to rounding:
           regularise the diagonal a little more each time (an inexact Newton step still converges) */
        int factored = cholesky_by_point(W, n, band, lfac);
        double largest = 0.0;
        for (int j = 0; j < n && !factored; j++) largest = max2(largest, band[(size_t)j * W]);
        for (double delta = 1e-14 * largest; !factored && delta < 1e-4 * largest; delta *= 100.0) {
            for (int j = 0; j < n; j++) band[(size_t)j * W] += delta;
            factored = cholesky_by_point(W, n, band, lfac);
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
            cho_solve(W, n, lfac, kg);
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
                const double *v = vals + W * i;
                double *o = tmp_n + start[i];
                for (int a = 0; a < W; a++) o[a] += v[a] * dv;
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
            cho_solve(W, n, lfac, dy);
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
                const double *v = vals + W * i, *x = dy + start[i];
                double g = 0.0;
                for (int q = 0; q < W; q++) g += v[q] * x[q];
                double eu = has_t ? e_u[i] : 0.0, el = has_t ? e_l[i] : 0.0;
                double a = -r_u[i] - g + eu * dt, b = -r_l[i] + g + el * dt;
                double c = dzu[i] + w_u[i] * (g - eu * dt), d = dzl[i] + w_l[i] * (-g - el * dt); /* dz = v + W (a·dy + b dt) */
                dsu[i] = a; dsl[i] = b; dzu[i] = c; dzl[i] = d;
                if (a < 0.0 && -s_u[i] > alpha * a) alpha = -s_u[i] / a;
                if (b < 0.0 && -s_l[i] > alpha * b) alpha = -s_l[i] / b;
                if (c < 0.0 && -z_u[i] > alpha * c) alpha = -z_u[i] / c;
                if (d < 0.0 && -z_l[i] > alpha * d) alpha = -z_l[i] / d;
            }
            for (int j = 0; j < n; j++) {
                double a = -rb_u[j] - dy[j], b = -rb_l[j] + dy[j];
                double c = dzbu[j] + wb_u[j] * dy[j], d = dzbl[j] - wb_l[j] * dy[j];
                dsbu[j] = a; dsbl[j] = b; dzbu[j] = c; dzbl[j] = d;
                if (a < 0.0 && -sb_u[j] > alpha * a) alpha = -sb_u[j] / a;
                if (b < 0.0 && -sb_l[j] > alpha * b) alpha = -sb_l[j] / b;
                if (c < 0.0 && -zb_u[j] > alpha * c) alpha = -zb_u[j] / c;
                if (d < 0.0 && -zb_l[j] > alpha * d) alpha = -zb_l[j] / d;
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

INLINE void solve_all(int W, int p, int n, int m, const double *h, const long *start, const double *vals, const double *f,
                      const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                      const double *e_l, const double *e_u, int has_t, double cost, double tol, int max_it,
                      double *y, double *t, double *z_l, double *z_u, double *zb_l, double *zb_u, int *iterations, double *work) {
    for (int k = 0; k < p; k++)
        iterations[k] = ipm(W, n, m, h, start, vals, f + (size_t)k * n, lower + (size_t)k * m, upper + (size_t)k * m,
                            box_lo + (size_t)k * n, box_hi + (size_t)k * n, has_t ? e_l + (size_t)k * m : NULL,
                            has_t ? e_u + (size_t)k * m : NULL, has_t, cost, tol, max_it, y + (size_t)k * n, t + k,
                            z_l + (size_t)k * m, z_u + (size_t)k * m, zb_l + (size_t)k * n, zb_u + (size_t)k * n, work);
}

/* W: the rows' width (the consecutive variables a row touches) = the band's levels (H's half-bandwidth + 1).
 * Width 4, a cubic B-spline's rows, and 16, the viseme channels' (4 points × 4 slots), are compiled on their
 * own so that their loops unroll. */
int assetgen_banded_solve(int W, int p, int n, int m, const double *h, const long *start, const double *vals, const double *f,
                          const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                          const double *e_l, const double *e_u, int has_t, double cost, double tol, int max_it,
                          double *y, double *t, double *z_l, double *z_u, double *zb_l, double *zb_u, int *iterations) {
    double *work = malloc(sizeof(double) * (19 * (size_t)m + 27 * (size_t)n + 3 * W * (size_t)n));
    if (!work) return 0;
    if (W == 4)
        solve_all(4, p, n, m, h, start, vals, f, lower, upper, box_lo, box_hi, e_l, e_u, has_t, cost, tol, max_it, y, t, z_l, z_u, zb_l, zb_u, iterations, work);
    else if (W == 16)
        solve_all(16, p, n, m, h, start, vals, f, lower, upper, box_lo, box_hi, e_l, e_u, has_t, cost, tol, max_it, y, t, z_l, z_u, zb_l, zb_u, iterations, work);
    else
        solve_all(W, p, n, m, h, start, vals, f, lower, upper, box_lo, box_hi, e_l, e_u, has_t, cost, tol, max_it, y, t, z_l, z_u, zb_l, zb_u, iterations, work);
    free(work);
    return 1;
}

int assetgen_banded_factor_solve(int W, int n, const double *h, int p, double *rhs) {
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
    for (int step = 0; step < 16; step++) {
        for (int i = 0; i < m; i++) tmp_m[i] = side[i] ? mu[i] - rho * target[i] : 0.0;
        gt_times(W, n, m, start, vals, tmp_m, rhs);
        for (int j = 0; j < n; j++) rhs[j] = -f[j] - rhs[j] - (sideb[j] ? mub[j] - rho * targetb[j] : 0.0);
        cho_solve(W, n, lfac, rhs);
        memcpy(y, rhs, sizeof(double) * n);
        g_times(W, m, start, vals, y, gy);
        for (int i = 0; i < m; i++)
            if (side[i]) mu[i] += rho * (gy[i] - target[i]);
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

int assetgen_banded_polish(int W, int p, int n, int m, const double *h, const long *start, const double *vals, const double *f,
                           const double *lower, const double *upper, const double *box_lo, const double *box_hi,
                           signed char *side, signed char *sideb, int rounds,
                           double *y, double *z_l, double *z_u, double *zb_l, double *zb_u, int *ok) {
    size_t used = 4 * (size_t)m + 3 * (size_t)n + 2 * W * (size_t)n;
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
