/*
 * strongarm simulation kernels: the problem both kernels run (the Python side fills it,
 * strongarm/sim/native.py mirrors it with ctypes).  _kernel.c integrates one sample after
 * another; _lanes.c integrates SK_LANES samples per pass through the step loop.
 */
#ifndef SK_KERNEL_H
#define SK_KERNEL_H

#include <math.h>

#define SK_OK 0
#define SK_NOMEM 1

/* samples per pass of the batch kernel (_lanes.c), a multiple of 4: 16 measured fastest on the
 * Gadi batch (a chunk's whole CPU per sample, build and summary included, before the sums were
 * written with vector types: 8 lanes 2.0, 16: 1.82, 24: 2.67, 32: 2.3 ms) */
#ifndef SK_LANES
#define SK_LANES 16
#endif

typedef struct {
    /* sizes */
    int N, n, nS, nD, nK, nc, nm, nd, nrec;
    int has_nl, has_u, cont_ctrl, digital, comp_delay;
    int steps, ratio, record_every, Lbuf;
    /* per-sample strides of the plant matrices (0: shared) */
    long s_Lx, s_Ld, s_LrK, s_Lrnl, s_Lru, s_Ax, s_Bd, s_BrK, s_Brnl, s_Bru;
    const double *Lx, *Ld, *LrK, *Lrnl, *Lru;   /* nS x n, nS x nD, nS x nK, nS, nS */
    const double *Ax, *Bd, *BrK, *Brnl, *Bru;   /* n x n, n x nD, n x nK, n, n */
    /* controller (shared) */
    const double *cA, *cB, *cC, *cD;            /* continuous: nc x nc, nc x nm, nc, nm */
    const double *dA, *dB, *dC, *dD;            /* digital:    nd x nd, nd x nm, nd, nm */
    const int *meas_idx;                        /* nm indices into S */
    /* known inputs at half steps: (2 steps + 1) x nK */
    const double *R;
    /* delays: per stage (3) and channel: start offset and 4 weights; per sample if s_delay */
    long s_delay;
    const int *dstart;                          /* [sample][3][nD] */
    const double *dw;                           /* [sample][3][nD][4] */
    const int *cidx;                            /* nD indices into S */
    /* nonlinearity: 0 none, 1 gravity (p0 = m g l), 2 contact (K, C, y_c) */
    int nl_kind;
    double nl_p0, nl_p1, nl_p2;
    int iy, iv;
    /* command limits */
    double lo, hi, rate;
    int limits_active;
    /* recording */
    const int *rec_idx;                         /* nrec indices into S (ignored where rec_cmd) */
    const int *rec_cmd;                         /* nrec flags: record the command */
    /* initial conditions, per sample */
    const double *x0, *xc0, *xd0, *Sd0, *u0;    /* N x n, N x nc, N x nd, N x nD, N */
    /* output: T_out x N x nrec */
    double *out;
    int T_out;
} sk_problem;

/* Operations both kernels perform (_kernel.c one sample, _lanes.c each lane): written once, and
 * inlined where they are used (so the AVX2 clone of the lane kernel runs them AVX2 throughout). */
#if defined(__GNUC__)
#define SK_INLINE static inline __attribute__((always_inline))
#else
#define SK_INLINE static inline
#endif

SK_INLINE double sk_clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* the command limits: saturation, then the rate limit against the previous command */
SK_INLINE double sk_limit(const sk_problem *P, double u, double u_prev, double dt, int have_prev) {
    if (!P->limits_active) return u;
    u = sk_clamp(u, P->lo, P->hi);
    if (isfinite(P->rate) && have_prev) {
        double step = P->rate * dt;
        u = sk_clamp(u, u_prev - step, u_prev + step);
    }
    return u;
}

/* the nonlinear load: gravity (1) or one-sided contact (2) */
SK_INLINE double sk_f_nl(const sk_problem *P, double y, double v) {
    if (P->nl_kind == 1) return -P->nl_p0 * cos(y);
    if (P->nl_kind == 2) {
        double pen = y - P->nl_p2;
        double push = P->nl_p0 * pen + P->nl_p1 * v;
        if (pen > 0) return -(push > 0 ? push : 0.0);
        return 0.0;
    }
    return 0.0;
}

/* is v one of a[0..n-1]? (n is a handful of delay channels) */
SK_INLINE int sk_listed(const int *a, int n, int v) {
    for (int j = 0; j < n; ++j)
        if (a[j] == v) return 1;
    return 0;
}

#endif
