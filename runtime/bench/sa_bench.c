/* sa_bench: cost of one sa_step and the HIL loop's period jitter.
 *   sa_bench [--steps N] [--hil-seconds S] [--no-rt]
 * defaults: 1000000 steps, 60 s of HIL at 1 kHz (CI: --hil-seconds 2).
 * Exit status 1 if the replay (method B) does not reproduce the closed-loop
 * outputs bit for bit, 2 on a setup error. */
#define _POSIX_C_SOURCE 200809L
#include "sa_posix.h"
#include "sa_scenario.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static sa_controller_t ca, cb;

static int cmp_i64(const void *a, const void *b)
{
    const int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

/* the nearest-rank quantile of sorted v (sa_quantile_rank: the harness's one definition) */
static int64_t q_of(int64_t *v, size_t n, double q) { return v[sa_quantile_rank(n, q) - 1]; }

int main(int argc, char **argv)
{
    long steps = 1000000;
    double hil_s = 60.0;
    int rt = 1, i;
    sa_fad_params_t p;
    sa_fad_state_t s;
    sa_config_t cfg;
    sa_input_t *inputs;
    double *cmds;
    int64_t *cost, *bcost, overhead, dt_ns;
    long k, n_active = 0, mismatches = 0;
    size_t nb = 0;
    const int batch = 1000;
    double y_attach = 0.0;
    long k_rel0 = -1;

    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--steps") && i + 1 < argc) steps = atol(argv[++i]);
        else if (!strcmp(argv[i], "--hil-seconds") && i + 1 < argc) hil_s = atof(argv[++i]);
        else if (!strcmp(argv[i], "--no-rt")) rt = 0;
        else {
            fprintf(stderr, "usage: %s [--steps N] [--hil-seconds S] [--no-rt]\n", argv[0]);
            return 2;
        }
    }
    if (steps < 1000) steps = 1000;
    inputs = (sa_input_t *)malloc((size_t)steps * sizeof *inputs);
    cmds = (double *)malloc((size_t)steps * sizeof *cmds);
    cost = (int64_t *)malloc((size_t)steps * sizeof *cost);
    bcost = (int64_t *)malloc((size_t)(steps / batch + 1) * sizeof *bcost);
    if (!inputs || !cmds || !cost || !bcost) return 2;
    if (rt && sa_rt_setup(80) != 0) rt = 0;

    /* empty-bracket overhead */
    {
        static int64_t e[100000];
        for (k = 0; k < 100000; ++k) {
            const int64_t a = sa_now_ns();
            e[k] = sa_now_ns() - a;
        }
        qsort(e, 100000, sizeof *e, cmp_i64);
        overhead = e[50000];
    }
    /* method A: closed loop, each step bracketed */
    sa_fad_params_default(&p);
    sa_scenario_demo_config(&cfg, &p);
    dt_ns = llround(cfg.dt_s * 1e9);
    sa_configure(&ca, &cfg);
    sa_activate(&ca, 0.0);
    sa_fad_init(&p, &s, 0.0);
    for (k = 0; k < steps; ++k) {
        sa_fad_sensors_t sen;
        sa_output_t out;
        sa_input_t *in = &inputs[k];
        int64_t t0, t1;
        if (k_rel0 < 0 && ca.mode != SA_MODE_TARE && k > 0) k_rel0 = k;
        sa_scenario_periodic_person(&s, k, k_rel0, cfg.dt_s, &y_attach);
        sa_fad_sense(&p, &s, &sen);
        in->f_eh = sen.f_eh;
        in->f_en = sen.f_en;
        in->y = sen.y;
        in->v = sen.v;
        in->t_ns = (int64_t)k * dt_ns;
        in->counter = (uint32_t)k;
        in->valid = SA_IN_FEN_VALID | SA_IN_V_VALID;
        t0 = sa_now_ns();
        sa_step(&ca, in, &out);
        t1 = sa_now_ns();
        cost[k] = t1 - t0 - overhead;
        cmds[k] = out.command;
        if (out.mode == SA_MODE_ACTIVE) n_active++;
        sa_fad_advance(&p, &s, out.command, cfg.dt_s);
    }
    /* method B: replay the same inputs through a second controller in batches */
    sa_configure(&cb, &cfg);
    sa_activate(&cb, 0.0);
    for (k = 0; k + batch <= steps; k += batch) {
        int j;
        sa_output_t out[1];
        const int64_t t0 = sa_now_ns();
        for (j = 0; j < batch; ++j) {
            sa_step(&cb, &inputs[k + j], out);
            if (out[0].command != cmds[k + j]) mismatches++;
        }
        bcost[nb++] = (sa_now_ns() - t0) / batch;
    }
    qsort(cost, (size_t)steps, sizeof *cost, cmp_i64);
    qsort(bcost, nb, sizeof *bcost, cmp_i64);
    {
        const int64_t med = q_of(cost, (size_t)steps, 0.5), p999 = q_of(cost, (size_t)steps, 0.999);
        char faults[160];
        sa_fault_format(ca.faults_latched, faults, sizeof faults);
        printf("== sa_step cost (conditioning + control law + supervisor + black box)\n");
        printf("   %ld steps in closed loop with the FAD test plant (plant time not counted); ACTIVE in %.1f %% of the "
               "steps; faults latched: %s\n",
               steps, 100.0 * (double)n_active / (double)steps, faults);
        printf("   compiler %s, %s, -ffp-contract=off; SCHED_FIFO %s\n", __VERSION__,
#ifdef __OPTIMIZE__
               "optimised build",
#else
               "NOT optimised (build with CMAKE_BUILD_TYPE=Release)",
#endif
               rt ? "yes" : "no (not permitted)");
        printf("   method A: clock_gettime(CLOCK_MONOTONIC) before and after each step, minus the median cost of an\n"
               "             empty pair of calls (%lld ns)\n", (long long)overhead);
        printf("   %-28s %-14s %-14s %s\n", "", "measured", "target", "");
        printf("   %-28s %8lld ns    %-14s %s\n", "median", (long long)med, "< 200 ns", med < 200 ? "MET" : "NOT MET");
        printf("   %-28s %8lld ns    %-14s\n", "99.9th percentile", (long long)p999, "(none)");
        printf("   %-28s %8lld ns\n", "max", (long long)cost[steps - 1]);
        printf("   method B: clock_gettime around batches of %d steps replaying the recorded inputs through a second\n"
               "             controller (mean per step of each batch); outputs identical to method A: %s\n",
               batch, mismatches == 0 ? "yes (bitwise)" : "NO");
        printf("   %-28s %8lld ns    %-14s %s\n", "median of batch means", (long long)q_of(bcost, nb, 0.5), "< 200 ns",
               q_of(bcost, nb, 0.5) < 200 ? "MET" : "NOT MET");
        printf("   %-28s %8lld ns\n", "99.9th pct of batch means", (long long)q_of(bcost, nb, 0.999));
    }
    free(inputs);
    free(cmds);
    free(cost);
    free(bcost);
    if (hil_s > 0.0) {
        sa_hil_options_t o;
        sa_hil_result_t r;
        double within;
        memset(&o, 0, sizeof o);
        o.duration_s = hil_s;
        o.realtime = rt;
        if (sa_hil_run(&o, &r) != 0) return 2;
        within = r.plant_loop.n ? 100.0 * (double)r.plant_loop.within_100us / (double)r.plant_loop.n : 0.0;
        printf("== HIL loop: %.1f s at 1 kHz, plant and controller processes on UDP 127.0.0.1\n", hil_s);
        printf("   %-44s %-14s %-14s %s\n", "", "measured", "target", "");
        printf("   %-44s %9.3f %%    %-14s %s\n", "plant periods within 100 us of 1 ms", within, ">= 99.9 %",
               within >= 99.9 ? "MET" : "NOT MET");
        printf("   %-44s %9.3f %%\n", "controller step intervals within 100 us",
               r.ctrl_interval.n ? 100.0 * (double)r.ctrl_interval.within_100us / (double)r.ctrl_interval.n : 0.0);
        printf("   %-44s %9llu\n", "plant missed deadlines (whole periods)", (unsigned long long)r.plant_loop.missed);
        printf("   %-44s %9llu\n", "plant ticks without the previous command", (unsigned long long)r.late_cmds);
        sa_hil_print(&r, stdout);
    }
    if (mismatches != 0) {
        fprintf(stderr, "sa_bench: method B outputs differ from method A in %ld of %ld steps\n", mismatches, steps);
        return 1;
    }
    return 0;
}
