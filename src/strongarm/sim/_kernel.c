/*
 * strongarm simulation kernel: the RK4 loop of strongarm/sim/engine.py in C.
 *
 * It performs exactly the operations of the Python engine (same stage order,
 * same delay interpolation, same controller update order), so the two agree
 * to rounding; tests compare them.  The Python side prepares every matrix and
 * table (see strongarm/sim/native.py); this file only runs the loop.
 *
 * One call integrates samples [i0, i1) of a batch; samples are independent, so
 * Python runs several calls on threads (ctypes releases the GIL).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "_kernel.h"

/* y += M v, M is r x c row-major; accumulation left to right (like numpy for small sizes) */
static void matvec_add(double *y, const double *M, const double *v, int r, int c) {
    for (int i = 0; i < r; ++i) {
        double acc = 0.0;
        const double *row = M + (long)i * c;
        for (int j = 0; j < c; ++j) acc += row[j] * v[j];
        y[i] += acc;
    }
}

typedef struct {
    const double *Lx, *Ld, *LrK, *Lrnl, *Lru, *Ax, *Bd, *BrK, *Brnl, *Bru;
} sk_mats;

/* one signal row: S_i = Lx_i x + Ld_i Sd + LrK_i Rk (+ Lrnl_i f_nl added later) */
static double signal_row(const sk_problem *P, const sk_mats *M, int i, const double *x, const double *Sd,
                         const double *Rk) {
    double a = 0.0, b = 0.0, c = 0.0;
    const double *lx = M->Lx + (long)i * P->n;
    for (int j = 0; j < P->n; ++j) a += lx[j] * x[j];
    double v = 0.0 + a;
    if (P->nD) {
        const double *ld = M->Ld + (long)i * P->nD;
        for (int j = 0; j < P->nD; ++j) b += ld[j] * Sd[j];
        v += b;
    }
    if (P->nK) {
        const double *lr = M->LrK + (long)i * P->nK;
        for (int j = 0; j < P->nK; ++j) c += lr[j] * Rk[j];
        v += c;
    }
    return v;
}

/* Evaluate signals and derivatives (engine.py _Plant.evaluate).  With full == 0 only the
 * rows the derivative needs (the nonlinearity's and the continuous controller's inputs)
 * are formed; the others are left untouched. */
static void evaluate(const sk_problem *P, const sk_mats *M, const double *x, const double *xc,
                     const double *Sd, const double *Rk, double u_held, double u_prev, int have_prev,
                     double dt, double *S, double *xd, double *xcd, double *u_out, double *meas, int full) {
    int nS = P->nS, n = P->n;
    if (full == 1) {
        for (int i = 0; i < nS; ++i) S[i] = signal_row(P, M, i, x, Sd, Rk);
    } else if (full == 2) {
        /* the rows the loop reads between records: delayed channels' sources, and the
         * nonlinearity's and controller's inputs (the same values as full evaluation) */
        for (int j = 0; j < P->nD; ++j) S[P->cidx[j]] = signal_row(P, M, P->cidx[j], x, Sd, Rk);
        if (P->has_nl) {
            S[P->iy] = signal_row(P, M, P->iy, x, Sd, Rk);
            S[P->iv] = signal_row(P, M, P->iv, x, Sd, Rk);
        }
        for (int j = 0; j < P->nm; ++j) S[P->meas_idx[j]] = signal_row(P, M, P->meas_idx[j], x, Sd, Rk);
    } else {
        if (P->has_nl) {
            S[P->iy] = signal_row(P, M, P->iy, x, Sd, Rk);
            S[P->iv] = signal_row(P, M, P->iv, x, Sd, Rk);
        }
        if (P->cont_ctrl)
            for (int j = 0; j < P->nm; ++j) S[P->meas_idx[j]] = signal_row(P, M, P->meas_idx[j], x, Sd, Rk);
    }
    double fnl = 0.0;
    if (P->has_nl) {
        fnl = sk_f_nl(P, S[P->iy], S[P->iv]);
        if (full == 1) {
            for (int i = 0; i < nS; ++i) S[i] += M->Lrnl[i] * fnl;
        } else {
            if (full == 2)
                for (int j = 0; j < P->nD; ++j) S[P->cidx[j]] += M->Lrnl[P->cidx[j]] * fnl;
            if (full == 2 || P->cont_ctrl)  /* a measured row that is also a delay source has it already */
                for (int j = 0; j < P->nm; ++j)
                    if (full != 2 || !sk_listed(P->cidx, P->nD, P->meas_idx[j]))
                        S[P->meas_idx[j]] += M->Lrnl[P->meas_idx[j]] * fnl;
        }
    }
    double u = u_held;
    if (P->cont_ctrl) {
        for (int j = 0; j < P->nm; ++j) meas[j] = S[P->meas_idx[j]];
        double ucmd = 0.0;
        for (int j = 0; j < P->nc; ++j) ucmd += P->cC[j] * xc[j];
        for (int j = 0; j < P->nm; ++j) ucmd += P->cD[j] * meas[j];
        /* a measured signal that moves with the command at the same instant (its Lru): the loop
         * u = limit(cC xc + cD (meas + Lru u)) is solved as u = limit((cC xc + cD meas) / (1 - cD Lru))
         * (engine.py checks cD Lru < 1, where the solution is unique) */
        if (P->has_u) {
            double b = 0.0;
            for (int j = 0; j < P->nm; ++j) b += P->cD[j] * M->Lru[P->meas_idx[j]];
            if (b != 0.0) ucmd = ucmd / (1.0 - b);
        }
        u = sk_limit(P, ucmd, u_prev, dt, have_prev);
        if (P->has_u)
            for (int j = 0; j < P->nm; ++j)
                if (M->Lru[P->meas_idx[j]] != 0.0) meas[j] += M->Lru[P->meas_idx[j]] * u;
        memset(xcd, 0, sizeof(double) * P->nc);
        matvec_add(xcd, P->cA, xc, P->nc, P->nc);
        matvec_add(xcd, P->cB, meas, P->nc, P->nm);
    }
    if (P->has_u && full == 1)
        for (int i = 0; i < nS; ++i) S[i] += M->Lru[i] * u;
    else if (P->has_u && full == 2)
        for (int j = 0; j < P->nD; ++j) S[P->cidx[j]] += M->Lru[P->cidx[j]] * u;
    memset(xd, 0, sizeof(double) * n);
    matvec_add(xd, M->Ax, x, n, n);
    if (P->nD) matvec_add(xd, M->Bd, Sd, n, P->nD);
    if (P->nK) matvec_add(xd, M->BrK, Rk, n, P->nK);
    if (P->has_nl)
        for (int i = 0; i < n; ++i) xd[i] += M->Brnl[i] * fnl;
    if (P->has_u)
        for (int i = 0; i < n; ++i) xd[i] += M->Bru[i] * u;
    *u_out = u;
}

static double *zalloc(int count, void **list, int *nlist) {
    double *p = (double *)calloc((size_t)(count > 0 ? count : 1), sizeof(double));
    list[(*nlist)++] = p;
    return p;
}

/* The delayed values of stages st0 .. st1-1 at this step (offsets 0, dt/2, dt): cubic Lagrange on
 * the four stored samples dstart.. of each delayed signal, clamped to [0, step].  The engine's taps
 * for stage 0 end a step back; those of stages 1 and 2 may end at this step, so they are read after
 * this step's signal is stored. */
static void sk_delayed(const double *hist, const int *dstart, const double *dw, int nD, long step, long row,
                       int ring, long Lbuf, int st0, int st1, double *const *Sds) {
    for (int st = st0; st < st1; ++st) {
        for (int j = 0; j < nD; ++j) {
            int start = dstart[st * nD + j];
            const double *w = dw + (st * nD + j) * 4;
            double acc = 0.0;
            for (int q = 0; q < 4; ++q) {
                long idx = step + start + q;
                if (idx < 0) idx = 0;
                if (idx > step) idx = step;
                long r;
                if (ring) {
                    r = row - (step - idx);
                    if (r < 0) r += Lbuf;
                } else {
                    r = idx % Lbuf;
                }
                acc += hist[r * nD + j] * w[q];
            }
            Sds[st][j] = acc;
        }
    }
}

int sk_run(const sk_problem *P, int i0, int i1, double dt) {
    int n = P->n, nS = P->nS, nD = P->nD, nc = P->nc, nd = P->nd, nm = P->nm;
    void *mem[32];
    int nmem = 0;
    double *x = zalloc(n, mem, &nmem), *xt = zalloc(n, mem, &nmem);
    double *k1 = zalloc(n, mem, &nmem), *k2 = zalloc(n, mem, &nmem), *k3 = zalloc(n, mem, &nmem),
           *k4 = zalloc(n, mem, &nmem);
    double *xc = zalloc(nc, mem, &nmem), *xcs = zalloc(nc, mem, &nmem);
    double *kc1 = zalloc(nc, mem, &nmem), *kc2 = zalloc(nc, mem, &nmem), *kc3 = zalloc(nc, mem, &nmem),
           *kc4 = zalloc(nc, mem, &nmem);
    double *S = zalloc(nS, mem, &nmem), *St = zalloc(nS, mem, &nmem);
    double *Sd1 = zalloc(nD, mem, &nmem), *Sd2 = zalloc(nD, mem, &nmem), *Sd3 = zalloc(nD, mem, &nmem);
    double *meas = zalloc(nm, mem, &nmem), *dm = zalloc(nm, mem, &nmem);
    double *xdig = zalloc(nd, mem, &nmem), *xdn = zalloc(nd, mem, &nmem);
    double *hist = zalloc(P->Lbuf * (nD ? nD : 1), mem, &nmem);
    for (int i = 0; i < nmem; ++i)
        if (!mem[i]) {
            for (int j = 0; j < nmem; ++j) free(mem[j]);
            return SK_NOMEM;
        }
    int nK = P->nK;
    for (int s = i0; s < i1; ++s) {
        sk_mats M;
        M.Lx = P->Lx + s * P->s_Lx;
        M.Ld = P->Ld + s * P->s_Ld;
        M.LrK = P->LrK + s * P->s_LrK;
        M.Lrnl = P->Lrnl + s * P->s_Lrnl;
        M.Lru = P->Lru + s * P->s_Lru;
        M.Ax = P->Ax + s * P->s_Ax;
        M.Bd = P->Bd + s * P->s_Bd;
        M.BrK = P->BrK + s * P->s_BrK;
        M.Brnl = P->Brnl + s * P->s_Brnl;
        M.Bru = P->Bru + s * P->s_Bru;
        const int *dstart = P->dstart + s * P->s_delay * 3 * nD;
        const double *dw = P->dw + s * P->s_delay * 3 * nD * 4;
        /* the history is a ring of Lbuf rows; when every tap lies less than Lbuf steps back
         * (always, by the engine's choice of Lbuf), idx % Lbuf is the current row minus the
         * distance, wrapped once: no integer division in the loop (the same rows are read) */
        int ring = 1;
        for (int k = 0; k < 3 * nD; ++k)
            if (-(long)dstart[k] >= P->Lbuf) ring = 0;
        memcpy(x, P->x0 + (long)s * n, sizeof(double) * n);
        if (nc) memcpy(xc, P->xc0 + (long)s * nc, sizeof(double) * nc);
        if (nd) memcpy(xdig, P->xd0 + (long)s * nd, sizeof(double) * nd);
        for (int j = 0; j < nD; ++j) hist[j] = P->Sd0[(long)s * nD + j];
        double u = P->has_u ? P->u0[s] : 0.0, u_prev = u, pending = u;
        int have_prev = P->has_u ? 1 : 0;
        int k_out = 0;
        int row = 0; /* step % Lbuf */
        for (int step = 0; step <= P->steps; ++step, row = (row + 1 == P->Lbuf) ? 0 : row + 1) {
            const double *Rk0 = P->R + (long)(2 * step) * nK;
            /* delayed values at the three stage offsets: stage 0 now (its taps end a step
             * back), stages 1 and 2 once this step's signal is stored (theirs may end at it) */
            double *Sds[3] = {Sd1, Sd2, Sd3};
            sk_delayed(hist, dstart, dw, nD, step, row, ring, P->Lbuf, 0, 1, Sds);
            if (P->digital && step % P->ratio == 0) {
                double uu;
                evaluate(P, &M, x, xc, Sd1, Rk0, u, u_prev, have_prev, dt, St, k1, kc1, &uu, meas, 1);
                for (int j = 0; j < nm; ++j) dm[j] = St[P->meas_idx[j]];
                double ucmd = 0.0;
                for (int j = 0; j < nd; ++j) ucmd += P->dC[j] * xdig[j];
                for (int j = 0; j < nm; ++j) ucmd += P->dD[j] * dm[j];
                memset(xdn, 0, sizeof(double) * nd);
                matvec_add(xdn, P->dA, xdig, nd, nd);
                matvec_add(xdn, P->dB, dm, nd, nm);
                memcpy(xdig, xdn, sizeof(double) * nd);
                ucmd = sk_limit(P, ucmd, u_prev, dt * P->ratio, have_prev);
                double unew;
                if (P->comp_delay) {
                    unew = pending;
                    pending = ucmd;
                } else {
                    unew = ucmd;
                }
                u_prev = unew;
                have_prev = 1;
                u = unew;
            }
            double ucur;
            int rec_now = (step % P->record_every == 0) || (step == P->steps);
            evaluate(P, &M, x, xc, Sd1, Rk0, u, u_prev, have_prev, dt, S, k1, kc1, &ucur, meas, rec_now ? 1 : 2);
            if (P->cont_ctrl) {
                u_prev = ucur;
                have_prev = 1;
            }
            for (int j = 0; j < nD; ++j) hist[(long)row * nD + j] = S[P->cidx[j]];
            sk_delayed(hist, dstart, dw, nD, step, row, ring, P->Lbuf, 1, 3, Sds);
            if (step % P->record_every == 0 && k_out < P->T_out) {
                double *o = P->out + ((long)k_out * P->N + s) * P->nrec;
                for (int j = 0; j < P->nrec; ++j) o[j] = P->rec_cmd[j] ? ucur : S[P->rec_idx[j]];
                ++k_out;
            }
            if (step == P->steps) break;
            int finite = 1;
            for (int i = 0; i < n; ++i)
                if (!isfinite(x[i])) finite = 0;
            if (!finite) {
                for (; k_out < P->T_out; ++k_out) {
                    double *o = P->out + ((long)k_out * P->N + s) * P->nrec;
                    for (int j = 0; j < P->nrec; ++j) o[j] = NAN;
                }
                break;
            }
            const double *Rh = P->R + (long)(2 * step + 1) * nK;
            const double *Re = P->R + (long)(2 * step + 2) * nK;
            double h2 = 0.5 * dt, dummy;
            for (int i = 0; i < n; ++i) xt[i] = x[i] + h2 * k1[i];
            for (int i = 0; i < nc; ++i) xcs[i] = xc[i] + h2 * kc1[i];
            evaluate(P, &M, xt, nc ? xcs : xc, Sd2, Rh, u, u_prev, have_prev, dt, St, k2, kc2, &dummy, meas, 0);
            for (int i = 0; i < n; ++i) xt[i] = x[i] + h2 * k2[i];
            for (int i = 0; i < nc; ++i) xcs[i] = xc[i] + h2 * kc2[i];
            evaluate(P, &M, xt, nc ? xcs : xc, Sd2, Rh, u, u_prev, have_prev, dt, St, k3, kc3, &dummy, meas, 0);
            for (int i = 0; i < n; ++i) xt[i] = x[i] + dt * k3[i];
            for (int i = 0; i < nc; ++i) xcs[i] = xc[i] + dt * kc3[i];
            evaluate(P, &M, xt, nc ? xcs : xc, Sd3, Re, u, u_prev, have_prev, dt, St, k4, kc4, &dummy, meas, 0);
            double c6 = dt / 6.0;
            for (int i = 0; i < n; ++i) x[i] = x[i] + c6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
            for (int i = 0; i < nc; ++i) xc[i] = xc[i] + c6 * (kc1[i] + 2 * kc2[i] + 2 * kc3[i] + kc4[i]);
        }
    }
    for (int j = 0; j < nmem; ++j) free(mem[j]);
    return SK_OK;
}

/* for the Python side to check the struct layout */
unsigned long sk_sizeof_problem(void) { return (unsigned long)sizeof(sk_problem); }
