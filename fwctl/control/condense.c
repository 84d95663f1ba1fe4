/* Full condensing of the NMPC's Gauss-Newton QP (part of fwctl; compiled once and cached by
 * fwctl.control.codegen).
 *
 * Shooting-gap recursion  dx_{k+1} = A_k dx_k + B_k du_k + d_k,  dx_0 = 0, gives
 * dx_{1..N} = G dU + a  with G block lower triangular.  With the stacked weights qbar2 = 2 Q-bar
 * and rbar2 = 2 R-bar (the Gauss-Newton Hessian of sum ||.||^2), the QP in dU is
 *     min 1/2 dU' H dU + g' dU,   H = G' qbar2 G + diag(rbar2),
 *     g = G' qbar2 (ex + a) + rbar2 eu,   g_red = G' qbar2 ex + rbar2 eu  (no gaps: stationarity)
 * where ex = x_{1..N} - xref_{1..N}, eu = u - uref.  cost = ex' qbar ex + eu' rbar eu + e0' q e0.
 *
 * Storage: A (nx x N nx), B (nx x N nu), gaps (nx x N), X, Xr (nx x N+1), U, Ur (nu x N) are
 * column-major (as CasADi and Fortran-ordered NumPy store them).  G (N nx x N nu) and H
 * (N nu x N nu) are written row-major (C-ordered NumPy); a, g, g_red are vectors.
 */
#include <string.h>

void fwctl_condense(int N, int nx, int nu, const double *A, const double *B, const double *gaps,
                    const double *X, const double *Xr, const double *U, const double *Ur,
                    const double *qbar2, const double *rbar2, const double *q0,
                    double *G, double *a, double *H, double *g, double *g_red, double *cost) {
    const int nU = N * nu, nXs = N * nx;
    /* G's blocks right of the diagonal stay zero: the caller zeroes G once, this writes only the
     * lower block triangle */
    for (int k = 0; k < N; ++k) {
        const double *Ak = A + (size_t)nx * nx * k;
        double *Gk = G + (size_t)k * nx * nU;
        const double *Gp = G + (size_t)(k - 1) * nx * nU;
        int ncol = k * nu; /* nonzero columns of the previous block row */
        for (int i = 0; i < nx; ++i) {
            double *row = Gk + (size_t)i * nU;
            if (k > 0) {
                memset(row, 0, sizeof(double) * (size_t)ncol);
                double ai = gaps[i + nx * k];
                for (int j = 0; j < nx; ++j) {
                    const double aij = Ak[i + nx * j];
                    const double *prow = Gp + (size_t)j * nU;
                    for (int c = 0; c < ncol; ++c) row[c] += aij * prow[c];
                    ai += aij * a[(k - 1) * nx + j];
                }
                a[k * nx + i] = ai;
            } else {
                a[i] = gaps[i];
            }
            for (int m = 0; m < nu; ++m) row[k * nu + m] = B[i + nx * (k * nu + m)];
        }
    }
    /* cost and gradients; node 0 is fixed, its cost term uses the unscaled Q (q0) */
    double c = 0.0;
    for (int i = 0; i < nx; ++i) {
        double e = X[i] - Xr[i];
        c += q0[i] * e * e;
    }
    memset(H, 0, sizeof(double) * (size_t)nU * nU);
    for (int c1 = 0; c1 < nU; ++c1) {
        g[c1] = 0.0;
        g_red[c1] = 0.0;
    }
    for (int r = 0; r < nXs; ++r) {
        const int k = r / nx, i = r % nx;
        const double ex = X[i + nx * (k + 1)] - Xr[i + nx * (k + 1)];
        const double w = qbar2[r];
        c += 0.5 * w * ex * ex;
        const double *Gr = G + (size_t)r * nU;
        const int ncol = (k + 1) * nu;
        const double wex = w * ex, wa = w * (ex + a[r]);
        for (int c1 = 0; c1 < ncol; ++c1) {
            const double v = w * Gr[c1];
            if (v == 0.0) continue;
            double *Hrow = H + (size_t)c1 * nU;
            for (int c2 = c1; c2 < ncol; ++c2) Hrow[c2] += v * Gr[c2];
            g_red[c1] += Gr[c1] * wex;
            g[c1] += Gr[c1] * wa;
        }
    }
    for (int k = 0; k < N; ++k)
        for (int m = 0; m < nu; ++m) {
            const int col = k * nu + m;
            const double eu = U[m + nu * k] - Ur[m + nu * k];
            H[(size_t)col * nU + col] += rbar2[col];
            g_red[col] += rbar2[col] * eu;
            g[col] += rbar2[col] * eu;
            c += 0.5 * rbar2[col] * eu * eu;
        }
    for (int c1 = 0; c1 < nU; ++c1)
        for (int c2 = 0; c2 < c1; ++c2) H[(size_t)c1 * nU + c2] = H[(size_t)c2 * nU + c1];
    *cost = c;
}
