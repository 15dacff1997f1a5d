/*
 * strongarm batch kernel: the RK4 loop of _kernel.c (sk_run) over SK_LANES samples per pass
 * through the step loop.
 *
 * Why lanes rather than one sample after another: one sample's step is a chain of short dot
 * products (4 states and 11 signals for the Gadi system), each addition waiting for the one
 * before; with SK_LANES independent samples side by side every operation becomes a loop over
 * the lanes (innermost, unit stride), done four lanes per vector instruction (see v4 below)
 * and pipelined by the processor.  The samples of a group share the time grid, the known inputs, the
 * controller (the Python side checks it) and the step count; their plant matrices, delays
 * (ring-buffer taps and weights), initial states and commands are per lane.
 *
 * Each lane performs exactly the operations of sk_run on its sample, in the same order (no
 * reassociation: -ffp-contract=off, no fast-math), so the results are the single-run kernel's
 * bit for bit (one exception: the terms of a load channel without a nonlinearity, which add
 * zeros, are skipped, so a -0.0 of sk_run may be +0.0 here); tests compare them.  A group shorter than SK_LANES (the end of a range) repeats
 * its last sample in the spare lanes, which write nothing.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "_kernel.h"

#pragma GCC optimize("O3")

#define W SK_LANES
#define LANE for (int l = 0; l < W; ++l)
/* inlined into each build of sk_run_lanes (so the AVX2 one runs AVX2 throughout) */
#define HOT static inline __attribute__((always_inline))

/* plant matrices of a group, element-major: M[e * W + lane] */
typedef struct {
    double *Lx, *Ld, *LrK, *Lrnl, *Lru, *Ax, *Bd, *BrK, *Brnl, *Bru;
    /* the columns of each row that are nonzero in some lane of the group (nz_build) */
    int *zLx, *zLd, *zLrK, *zAx, *zBd, *zBrK;
} lane_mats;

/* The nonzero pattern of a group's r x c matrix M (element-major, M[e * W + lane]): z[i] is the
 * number of columns of row i that are nonzero (or NaN) in some lane, z[r + i * c + t] the t-th
 * of them, ascending.  The products below visit only those: a term skipped is 0 x v, which adds
 * +-0 to a sum, so the sums are the same numbers in the same order (at most a zero's sign differs,
 * as for the nonlinear load's zero terms); the single-run kernel's sums visit every column. */
static void nz_build(int *z, const double *M, int r, int c) {
    for (int i = 0; i < r; ++i) {
        int k = 0;
        for (int j = 0; j < c; ++j) {
            int any = 0;
            LANE if (M[((long)i * c + j) * W + l] != 0.0 || isnan(M[((long)i * c + j) * W + l])) any = 1;
            if (any) z[r + i * c + k++] = j;
        }
        z[i] = k;
    }
}

/* The sums below work on the lanes four at a time: a vector of 4 doubles where the compiler has
 * vector types (GCC, Clang: one AVX2 instruction, or two SSE2 ones, per operation), else a struct
 * the helpers loop over.  Both perform the same IEEE operation on each lane (no contraction:
 * -ffp-contract=off), so the results do not depend on which is used.  Written out because GCC
 * does not vectorise the lane loops of these short sums by itself (it unrolls them into scalar
 * operations, with the accumulators on the stack). */
#if W % 4
#error "SK_LANES must be a multiple of 4"
#endif
#define NC (W / 4)
#define CH for (int k = 0; k < NC; ++k)
#if defined(__GNUC__) && !defined(SK_PORTABLE_LANES) /* the tests build the other branch too */
typedef double v4 __attribute__((vector_size(4 * sizeof(double))));
HOT v4 add4(v4 a, v4 b) { return a + b; }
HOT v4 mul4(v4 a, v4 b) { return a * b; }
HOT v4 muls4(v4 a, double s) { return a * s; }
HOT v4 zero4(void) { v4 v = {0.0, 0.0, 0.0, 0.0}; return v; }
#else
typedef struct { double e[4]; } v4;
HOT v4 add4(v4 a, v4 b) { for (int q = 0; q < 4; ++q) a.e[q] += b.e[q]; return a; }
HOT v4 mul4(v4 a, v4 b) { for (int q = 0; q < 4; ++q) a.e[q] *= b.e[q]; return a; }
HOT v4 muls4(v4 a, double s) { for (int q = 0; q < 4; ++q) a.e[q] *= s; return a; }
HOT v4 zero4(void) { v4 v = {{0.0, 0.0, 0.0, 0.0}}; return v; }
#endif
HOT v4 ld4(const double *p) { v4 v; memcpy(&v, p, sizeof v); return v; }
HOT void st4(double *p, v4 v) { memcpy(p, &v, sizeof v); }

/* acc[k] += m[k] * v[k] for the W lanes (the product rounded, then the sum: as the scalar code) */
HOT void mac_ll(v4 *acc, const double *m, const double *v) { CH acc[k] = add4(acc[k], mul4(ld4(m + 4 * k), ld4(v + 4 * k))); }
/* acc[k] += m[k] * s (s shared by the lanes) */
HOT void mac_ls(v4 *acc, const double *m, double s) { CH acc[k] = add4(acc[k], muls4(ld4(m + 4 * k), s)); }
/* y[k] += acc[k] */
HOT void add_to(double *y, const v4 *acc) { CH st4(y + 4 * k, add4(ld4(y + 4 * k), acc[k])); }

/* y[i] += (sum_j M[i][j] v[j]) per lane; M per lane (r x c elements), v per lane */
HOT void mv_ll(double *y, const double *M, const int *z, const double *v, int r, int c) {
    for (int i = 0; i < r; ++i) {
        v4 acc[NC];
        CH acc[k] = zero4();
        const double *row = M + (long)i * c * W;
        const int *zi = z + r + i * c;
        for (int t = 0; t < z[i]; ++t) mac_ll(acc, row + (long)zi[t] * W, v + (long)zi[t] * W);
        add_to(y + (long)i * W, acc);
    }
}

/* M per lane, v shared (the known inputs) */
HOT void mv_ls(double *y, const double *M, const int *z, const double *v, int r, int c) {
    for (int i = 0; i < r; ++i) {
        v4 acc[NC];
        CH acc[k] = zero4();
        const double *row = M + (long)i * c * W;
        const int *zi = z + r + i * c;
        for (int t = 0; t < z[i]; ++t) mac_ls(acc, row + (long)zi[t] * W, v[zi[t]]);
        add_to(y + (long)i * W, acc);
    }
}

/* M shared (the controller, r x c row-major), v per lane (row[j] * v: the product commutes exactly) */
HOT void mv_sl(double *y, const double *M, const double *v, int r, int c) {
    for (int i = 0; i < r; ++i) {
        v4 acc[NC];
        CH acc[k] = zero4();
        const double *row = M + (long)i * c;
        for (int j = 0; j < c; ++j) mac_ls(acc, v + (long)j * W, row[j]);
        add_to(y + (long)i * W, acc);
    }
}

/* one signal row per lane (_kernel.c signal_row) into out[W]: (0 + x part) + Sd part + R part */
HOT void row_v(const sk_problem *P, const lane_mats *M, int i, const double *x, const double *Sd,
                  const double *Rk, double *out) {
    int n = P->n, nD = P->nD, nK = P->nK;
    v4 v[NC], b[NC];
    CH v[k] = zero4();
    const double *lx = M->Lx + (long)i * n * W;
    const int *zx = M->zLx + P->nS + i * n;
    for (int t = 0; t < M->zLx[i]; ++t) mac_ll(v, lx + (long)zx[t] * W, x + (long)zx[t] * W);
    CH v[k] = add4(zero4(), v[k]);
    if (nD) {
        CH b[k] = zero4();
        const double *ld = M->Ld + (long)i * nD * W;
        const int *zd = M->zLd + P->nS + i * nD;
        for (int t = 0; t < M->zLd[i]; ++t) mac_ll(b, ld + (long)zd[t] * W, Sd + (long)zd[t] * W);
        CH v[k] = add4(v[k], b[k]);
    }
    if (nK) {
        CH b[k] = zero4();
        const double *lr = M->LrK + (long)i * nK * W;
        const int *zr = M->zLrK + P->nS + i * nK;
        for (int t = 0; t < M->zLrK[i]; ++t) mac_ls(b, lr + (long)zr[t] * W, Rk[zr[t]]);
        CH v[k] = add4(v[k], b[k]);
    }
    CH st4(out + 4 * k, v[k]);
}

/* S[r] += L[r] * f per lane */
HOT void add_row(double *S, const double *L, int r, const double *f) {
    double *s = S + (long)r * W;
    const double *m = L + (long)r * W;
    CH st4(s + 4 * k, add4(ld4(s + 4 * k), mul4(ld4(m + 4 * k), ld4(f + 4 * k))));
}

/* _kernel.c evaluate(), per lane: the same rows, the same operations in the same order */
HOT void evaluate_v(const sk_problem *P, const lane_mats *M, const double *x, const double *xc,
                       const double *Sd, const double *Rk, const double *u_held, const double *u_prev,
                       int have_prev, double dt, double *S, double *xd, double *xcd, double *u_out,
                       double *meas, int full) {
    int nS = P->nS, n = P->n;
    /* the load's channel without a nonlinearity (nl_kind 0) carries f_nl = 0: its rows and terms
     * add zeros and are skipped (the values are the same; at most a zero's sign differs) */
    int nl = P->has_nl && P->nl_kind != 0;
    if (full == 1) {
        for (int i = 0; i < nS; ++i) row_v(P, M, i, x, Sd, Rk, S + (long)i * W);
    } else if (full == 2) {
        for (int j = 0; j < P->nD; ++j) row_v(P, M, P->cidx[j], x, Sd, Rk, S + (long)P->cidx[j] * W);
        if (nl) {
            row_v(P, M, P->iy, x, Sd, Rk, S + (long)P->iy * W);
            row_v(P, M, P->iv, x, Sd, Rk, S + (long)P->iv * W);
        }
        for (int j = 0; j < P->nm; ++j) row_v(P, M, P->meas_idx[j], x, Sd, Rk, S + (long)P->meas_idx[j] * W);
    } else {
        if (nl) {
            row_v(P, M, P->iy, x, Sd, Rk, S + (long)P->iy * W);
            row_v(P, M, P->iv, x, Sd, Rk, S + (long)P->iv * W);
        }
        if (P->cont_ctrl)
            for (int j = 0; j < P->nm; ++j) row_v(P, M, P->meas_idx[j], x, Sd, Rk, S + (long)P->meas_idx[j] * W);
    }
    double fnl[W];
    LANE fnl[l] = 0.0;
    if (nl) {
        LANE fnl[l] = sk_f_nl(P, S[P->iy * W + l], S[P->iv * W + l]);
        if (full == 1) {
            for (int i = 0; i < nS; ++i) add_row(S, M->Lrnl, i, fnl);
        } else {
            if (full == 2)
                for (int j = 0; j < P->nD; ++j) add_row(S, M->Lrnl, P->cidx[j], fnl);
            if (full == 2 || P->cont_ctrl)  /* a measured row that is also a delay source has it already */
                for (int j = 0; j < P->nm; ++j)
                    if (full != 2 || !sk_listed(P->cidx, P->nD, P->meas_idx[j]))
                        add_row(S, M->Lrnl, P->meas_idx[j], fnl);
        }
    }
    double u[W];
    LANE u[l] = u_held[l];
    if (P->cont_ctrl) {
        int nm = P->nm, nc = P->nc;
        for (int j = 0; j < nm; ++j) LANE meas[j * W + l] = S[P->meas_idx[j] * W + l];
        double ucmd[W];
        LANE ucmd[l] = 0.0;
        for (int j = 0; j < nc; ++j) LANE ucmd[l] += P->cC[j] * xc[j * W + l];
        for (int j = 0; j < nm; ++j) LANE ucmd[l] += P->cD[j] * meas[j * W + l];
        if (P->has_u) {
            double b[W];
            LANE b[l] = 0.0;
            for (int j = 0; j < nm; ++j) LANE b[l] += P->cD[j] * M->Lru[P->meas_idx[j] * W + l];
            LANE if (b[l] != 0.0) ucmd[l] = ucmd[l] / (1.0 - b[l]);
        }
        LANE u[l] = sk_limit(P, ucmd[l], u_prev[l], dt, have_prev);
        if (P->has_u)
            for (int j = 0; j < nm; ++j) {
                const double *lru = M->Lru + (long)P->meas_idx[j] * W;
                LANE if (lru[l] != 0.0) meas[j * W + l] += lru[l] * u[l];
            }
        for (int i = 0; i < nc * W; ++i) xcd[i] = 0.0;
        mv_sl(xcd, P->cA, xc, nc, nc);
        mv_sl(xcd, P->cB, meas, nc, nm);
    }
    if (P->has_u && full == 1)
        for (int i = 0; i < nS; ++i) add_row(S, M->Lru, i, u);
    else if (P->has_u && full == 2)
        for (int j = 0; j < P->nD; ++j) add_row(S, M->Lru, P->cidx[j], u);
    for (int i = 0; i < n * W; ++i) xd[i] = 0.0;
    mv_ll(xd, M->Ax, M->zAx, x, n, n);
    if (P->nD) mv_ll(xd, M->Bd, M->zBd, Sd, n, P->nD);
    if (P->nK) mv_ls(xd, M->BrK, M->zBrK, Rk, n, P->nK);
    if (nl)
        for (int i = 0; i < n; ++i) add_row(xd, M->Brnl, i, fnl);
    if (P->has_u)
        for (int i = 0; i < n; ++i) add_row(xd, M->Bru, i, u);
    LANE u_out[l] = u[l];
}

/* The delayed values of stages st0 .. st1-1 of every lane at this step, as sk_delayed: with
 * `fast` (every tap in the past, no clamping) from rows base .. base + 3 of the doubled ring,
 * base = row + start wrapped once (the rows sk_run reads, the same sums) */
HOT void lanes_delayed(const double *hist, const int *dsl, const double *dwl, int nD, long step, long row,
                       long Lbuf, long hstride, int fast, const int *ring, double *const *Sds, int st0, int st1) {
    if (fast) {
        for (int st = st0; st < st1; ++st)
            for (int j = 0; j < nD; ++j) {
                const int *start = dsl + (st * nD + j) * W;
                const double *w = dwl + (long)(st * nD + j) * 4 * W;
                LANE {
                    long base = row + start[l];
                    if (base < 0) base += Lbuf;
                    const double *h = hist + (base * nD + j) * W + l;
                    double acc = 0.0;
                    acc += h[0] * w[l];
                    acc += h[hstride] * w[W + l];
                    acc += h[2 * hstride] * w[2 * W + l];
                    acc += h[3 * hstride] * w[3 * W + l];
                    Sds[st][j * W + l] = acc;
                }
            }
    } else {
        for (int st = st0; st < st1; ++st)
            for (int j = 0; j < nD; ++j) {
                const int *start = dsl + (st * nD + j) * W;
                const double *w = dwl + (long)(st * nD + j) * 4 * W;
                LANE {
                    double acc = 0.0;
                    for (int q = 0; q < 4; ++q) {
                        long idx = step + start[l] + q;
                        if (idx < 0) idx = 0;
                        if (idx > step) idx = step;
                        long r;
                        if (ring[l]) {
                            r = row - (step - idx);
                            if (r < 0) r += Lbuf;
                        } else {
                            r = idx % Lbuf;
                        }
                        acc += hist[(r * nD + j) * W + l] * w[q * W + l];
                    }
                    Sds[st][j * W + l] = acc;
                }
            }
    }
}

static void *lalloc(size_t count, size_t size, void **list, int *nlist) {
    void *p = calloc(count > 0 ? count : 1, size);
    list[(*nlist)++] = p;
    return p;
}

/* dst[e * W + l] = src[sid[l] * stride + e] for e < count (stride 0: one set for every lane) */
static void gather(double *dst, const double *src, long stride, long count, const int *sid) {
    for (long e = 0; e < count; ++e) LANE dst[e * W + l] = src[(long)sid[l] * stride + e];
}

/* Where the compiler and the C library can dispatch at load time (GCC, x86-64 Linux), the loop
 * is also built for AVX2 (four lanes per instruction instead of two) and the processor's best
 * is chosen.  AVX2 without FMA performs the same IEEE operations: the results do not change. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && !defined(SK_NO_CLONES)
#define SK_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SK_CLONES
#endif

/* Samples [i0, i1) of the batch, SK_LANES at a time; fills P->out like sk_run. */
SK_CLONES int sk_run_lanes(const sk_problem *P, int i0, int i1, double dt) {
    int n = P->n, nS = P->nS, nD = P->nD, nc = P->nc, nd = P->nd, nm = P->nm, nK = P->nK;
    void *mem[48];
    int nmem = 0;
#define DBL(count) ((double *)lalloc((size_t)(count) * W, sizeof(double), mem, &nmem))
    double *x = DBL(n), *xt = DBL(n), *k1 = DBL(n), *k2 = DBL(n), *k3 = DBL(n), *k4 = DBL(n);
    double *xc = DBL(nc), *xcs = DBL(nc), *kc1 = DBL(nc), *kc2 = DBL(nc), *kc3 = DBL(nc), *kc4 = DBL(nc);
    double *S = DBL(nS), *St = DBL(nS), *Sd1 = DBL(nD), *Sd2 = DBL(nD), *Sd3 = DBL(nD);
    double *meas = DBL(nm), *dm = DBL(nm), *xdig = DBL(nd), *xdn = DBL(nd);
    /* the history ring, its Lbuf rows stored twice (row r and r + Lbuf): four consecutive
     * taps never wrap */
    double *hist = DBL(2 * (long)P->Lbuf * (nD ? nD : 1));
    double *dwl = DBL(3 * nD * 4);
    int *dsl = (int *)lalloc((size_t)(3 * nD) * W, sizeof(int), mem, &nmem);
    lane_mats M;
    long cnt[10] = {(long)nS * n, (long)nS * nD, (long)nS * nK, P->has_nl ? nS : 0, P->has_u ? nS : 0,
                    (long)n * n, (long)n * nD, (long)n * nK, P->has_nl ? n : 0, P->has_u ? n : 0};
    const double *src[10] = {P->Lx, P->Ld, P->LrK, P->Lrnl, P->Lru, P->Ax, P->Bd, P->BrK, P->Brnl, P->Bru};
    long str[10] = {P->s_Lx, P->s_Ld, P->s_LrK, P->s_Lrnl, P->s_Lru, P->s_Ax, P->s_Bd, P->s_BrK, P->s_Brnl, P->s_Bru};
    double **dst[10] = {&M.Lx, &M.Ld, &M.LrK, &M.Lrnl, &M.Lru, &M.Ax, &M.Bd, &M.BrK, &M.Brnl, &M.Bru};
    for (int k = 0; k < 10; ++k) *dst[k] = DBL(cnt[k]);
#undef DBL
    int zr[6] = {nS, nS, nS, n, n, n}, zc[6] = {n, nD, nK, n, nD, nK};
    int **zdst[6] = {&M.zLx, &M.zLd, &M.zLrK, &M.zAx, &M.zBd, &M.zBrK};
    for (int k = 0; k < 6; ++k) *zdst[k] = (int *)lalloc((size_t)zr[k] * (1 + zc[k]), sizeof(int), mem, &nmem);
    for (int i = 0; i < nmem; ++i)
        if (!mem[i]) {
            for (int j = 0; j < nmem; ++j) free(mem[j]);
            return SK_NOMEM;
        }
    long Lbuf = P->Lbuf, hstride = (long)nD * W;
    for (int g = i0; g < i1; g += W) {
        int sid[W], alive[W], ring[W];
        LANE {
            sid[l] = g + l < i1 ? g + l : i1 - 1;
            alive[l] = g + l < i1; /* spare lanes write nothing */
        }
        for (int k = 0; k < 10; ++k) gather(*dst[k], src[k], str[k], cnt[k], sid);
        {
            double *zm[6] = {M.Lx, M.Ld, M.LrK, M.Ax, M.Bd, M.BrK};
            for (int k = 0; k < 6; ++k) nz_build(*zdst[k], zm[k], zr[k], zc[k]);
        }
        long sdel = P->s_delay;
        for (int k = 0; k < 3 * nD; ++k) LANE dsl[k * W + l] = P->dstart[(long)sid[l] * sdel * 3 * nD + k];
        for (int k = 0; k < 3 * nD * 4; ++k) LANE dwl[k * W + l] = P->dw[(long)sid[l] * sdel * 3 * nD * 4 + k];
        /* the ring shortcut of sk_run, decided per sample as there */
        int fast = 1, minstart = 0;
        LANE {
            ring[l] = 1;
            for (int k = 0; k < 3 * nD; ++k) {
                if (-(long)dsl[k * W + l] >= Lbuf) ring[l] = 0;
                if (dsl[k * W + l] < minstart) minstart = dsl[k * W + l];
                if (dsl[k * W + l] > -3) fast = 0; /* the engine's taps end 3 rows back or more */
            }
            if (!ring[l]) fast = 0;
        }
        gather(x, P->x0, n, n, sid);
        if (nc) gather(xc, P->xc0, nc, nc, sid);
        if (nd) gather(xdig, P->xd0, nd, nd, sid);
        for (int j = 0; j < nD; ++j) LANE hist[j * W + l] = hist[(Lbuf * nD + j) * W + l] = P->Sd0[(long)sid[l] * nD + j];
        double u[W], u_prev[W], pending[W], ucur[W], uu[W];
        LANE u[l] = P->has_u ? P->u0[sid[l]] : 0.0;
        LANE u_prev[l] = pending[l] = u[l];
        int have_prev = P->has_u ? 1 : 0;
        int k_out = 0;
        long row = 0; /* step % Lbuf */
        double *Sds[3] = {Sd1, Sd2, Sd3};
        for (int step = 0; step <= P->steps; ++step, row = (row + 1 == Lbuf) ? 0 : row + 1) {
            const double *Rk0 = P->R + (long)(2 * step) * nK;
            /* stage 0 now (its taps end a step back); stages 1 and 2 once this step's signal is
             * stored (theirs may end at it), as sk_run */
            int fastnow = fast && step + minstart >= 0;
            lanes_delayed(hist, dsl, dwl, nD, step, row, Lbuf, hstride, fastnow, ring, Sds, 0, 1);
            if (P->digital && step % P->ratio == 0) {
                evaluate_v(P, &M, x, xc, Sd1, Rk0, u, u_prev, have_prev, dt, St, k1, kc1, uu, meas, 1);
                for (int j = 0; j < nm; ++j) LANE dm[j * W + l] = St[P->meas_idx[j] * W + l];
                double ucmd[W];
                LANE ucmd[l] = 0.0;
                for (int j = 0; j < nd; ++j) LANE ucmd[l] += P->dC[j] * xdig[j * W + l];
                for (int j = 0; j < nm; ++j) LANE ucmd[l] += P->dD[j] * dm[j * W + l];
                for (int i = 0; i < nd * W; ++i) xdn[i] = 0.0;
                mv_sl(xdn, P->dA, xdig, nd, nd);
                mv_sl(xdn, P->dB, dm, nd, nm);
                memcpy(xdig, xdn, sizeof(double) * nd * W);
                LANE {
                    double c = sk_limit(P, ucmd[l], u_prev[l], dt * P->ratio, have_prev);
                    double unew;
                    if (P->comp_delay) {
                        unew = pending[l];
                        pending[l] = c;
                    } else {
                        unew = c;
                    }
                    u_prev[l] = unew;
                    u[l] = unew;
                }
                have_prev = 1;
            }
            int rec_now = (step % P->record_every == 0) || (step == P->steps);
            evaluate_v(P, &M, x, xc, Sd1, Rk0, u, u_prev, have_prev, dt, S, k1, kc1, ucur, meas, rec_now ? 1 : 2);
            if (P->cont_ctrl) {
                LANE u_prev[l] = ucur[l];
                have_prev = 1;
            }
            for (int j = 0; j < nD; ++j)
                LANE hist[(row * nD + j) * W + l] = hist[((row + Lbuf) * nD + j) * W + l] = S[P->cidx[j] * W + l];
            lanes_delayed(hist, dsl, dwl, nD, step, row, Lbuf, hstride, fastnow, ring, Sds, 1, 3);
            if (step % P->record_every == 0 && k_out < P->T_out) {
                LANE if (alive[l]) {
                    double *o = P->out + ((long)k_out * P->N + g + l) * P->nrec;
                    for (int j = 0; j < P->nrec; ++j) o[j] = P->rec_cmd[j] ? ucur[l] : S[P->rec_idx[j] * W + l];
                }
                ++k_out;
            }
            if (step == P->steps) break;
            int live = 0;
            LANE if (alive[l]) {
                int finite = 1;
                for (int i = 0; i < n; ++i)
                    if (!isfinite(x[i * W + l])) finite = 0;
                if (!finite) {
                    /* as sk_run: the rest of this sample's record is NaN, and it writes no more */
                    for (int k = k_out; k < P->T_out; ++k) {
                        double *o = P->out + ((long)k * P->N + g + l) * P->nrec;
                        for (int j = 0; j < P->nrec; ++j) o[j] = NAN;
                    }
                    alive[l] = 0;
                } else {
                    ++live;
                }
            }
            if (!live) break;
            const double *Rh = P->R + (long)(2 * step + 1) * nK;
            const double *Re = P->R + (long)(2 * step + 2) * nK;
            double h2 = 0.5 * dt;
            for (int i = 0; i < n * W; ++i) xt[i] = x[i] + h2 * k1[i];
            for (int i = 0; i < nc * W; ++i) xcs[i] = xc[i] + h2 * kc1[i];
            evaluate_v(P, &M, xt, nc ? xcs : xc, Sd2, Rh, u, u_prev, have_prev, dt, St, k2, kc2, uu, meas, 0);
            for (int i = 0; i < n * W; ++i) xt[i] = x[i] + h2 * k2[i];
            for (int i = 0; i < nc * W; ++i) xcs[i] = xc[i] + h2 * kc2[i];
            evaluate_v(P, &M, xt, nc ? xcs : xc, Sd2, Rh, u, u_prev, have_prev, dt, St, k3, kc3, uu, meas, 0);
            for (int i = 0; i < n * W; ++i) xt[i] = x[i] + dt * k3[i];
            for (int i = 0; i < nc * W; ++i) xcs[i] = xc[i] + dt * kc3[i];
            evaluate_v(P, &M, xt, nc ? xcs : xc, Sd3, Re, u, u_prev, have_prev, dt, St, k4, kc4, uu, meas, 0);
            double c6 = dt / 6.0;
            for (int i = 0; i < n * W; ++i) x[i] = x[i] + c6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
            for (int i = 0; i < nc * W; ++i) xc[i] = xc[i] + c6 * (kc1[i] + 2 * kc2[i] + 2 * kc3[i] + kc4[i]);
        }
    }
    for (int j = 0; j < nmem; ++j) free(mem[j]);
    return SK_OK;
}

/* for the Python side: the number of lanes */
int sk_lanes(void) { return W; }
