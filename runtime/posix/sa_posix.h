/*
 * strongarm POSIX layer (NOT part of the bare-metal core): a periodic loop on
 * clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME), loop timing statistics,
 * and the hardware-in-the-loop harness (plant process + controller process
 * exchanging samples at 1 kHz over UDP on 127.0.0.1).
 */
#ifndef STRONGARM_POSIX_SA_POSIX_H
#define STRONGARM_POSIX_SA_POSIX_H

#include <stdint.h>
#include <stdio.h>
#include <time.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SA_STATS_BINS 20000 /* 1 us bins of |period - nominal| up to 20 ms */

typedef struct {
    int64_t nominal_ns;
    uint64_t n;              /* periods measured */
    uint64_t within_100us;   /* |period - nominal| <= 100 us */
    uint64_t missed;         /* wake-ups later than the next deadline (a whole period lost) */
    int64_t max_dev_ns;      /* max |period - nominal| */
    double sum_dev_ns;
    uint32_t hist[SA_STATS_BINS + 1]; /* last bin: overflow */
} sa_loop_stats_t;

/* THE quantile of every statistic the POSIX side reports (loop periods, step
 * cost, round trip, bench): the nearest-rank quantile, i.e. the k-th smallest
 * of n values with k = sa_quantile_rank(n, q) = max(1, ceil(q n)) (q taken to
 * 1e-6, computed in integers).  So p50 <= p99 <= p99.9 <= max always holds, and
 * at least a fraction q of the values are <= the q-quantile.  n = 0 gives 0. */
uint64_t sa_quantile_rank(uint64_t n, double q);

void sa_loop_stats_init(sa_loop_stats_t *s, int64_t nominal_ns);
void sa_loop_stats_add(sa_loop_stats_t *s, int64_t period_ns);
/* q in [0, 1]: the nearest-rank quantile of |period - nominal| in microseconds,
 * rounded UP to the histogram's 1 us grid and never above the exact maximum:
 * min((i + 1) us, max) where bin i = [i, i+1) us holds the k-th smallest
 * deviation (the overflow bin, > 20 ms, gives the maximum).  It is an upper
 * bound of the exact quantile, off by less than 1 us, and
 * p50 <= p99 <= p99.9 <= max by construction. */
double sa_loop_stats_quantile_us(const sa_loop_stats_t *s, double q);
/* The maximum |period - nominal| in microseconds (exact, ns resolution). */
double sa_loop_stats_max_us(const sa_loop_stats_t *s);
/* Prints the quantiles and the maximum to 0.001 us, i.e. exactly: the printed
 * figures keep the order of the values. */
void sa_loop_stats_print(const sa_loop_stats_t *s, const char *name, FILE *f);

int64_t sa_now_ns(void); /* CLOCK_MONOTONIC */

/* Absolute sleep to *t (CLOCK_MONOTONIC): clock_nanosleep to SA_SPIN_NS before it, then a
 * busy wait, so the timer's wake-up latency does not land in the period. */
void sa_sleep_until(const struct timespec *t);

/* Best effort: mlockall + SCHED_FIFO priority prio.  Returns 0 if both
 * worked, -1 otherwise (not fatal: the loop still runs). */
int sa_rt_setup(int prio);

/* Periodic loop: calls tick(ctx, k, now_ns) at k * period from now on, with
 * absolute sleeps; a tick returning non-zero stops the loop.  A wake-up later
 * than the following deadline counts as missed and the schedule skips ahead
 * (no burst of catch-up ticks).  Returns the number of ticks run. */
int64_t sa_loop_run(int64_t period_ns, int64_t n_ticks, int (*tick)(void *ctx, int64_t k, int64_t now_ns), void *ctx,
                    sa_loop_stats_t *stats);

/* ------------------------------------------------------------- HIL harness */
#define SA_HIL_DEADLINE_TOL_S 2e-3 /* default step-interval tolerance on a non-RT host */
#define SA_HIL_WATCHDOG_S 20e-3
typedef struct {
    double duration_s;       /* plant loop run time */
    const char *csv_path;    /* per-tick log of the controller (NULL: none) */
    double deadline_tol_s;   /* <= 0: SA_HIL_DEADLINE_TOL_S */
    double watchdog_s;       /* <= 0: SA_HIL_WATCHDOG_S */
    int realtime;            /* try SCHED_FIFO + mlockall in both processes */
} sa_hil_options_t;

typedef struct {
    sa_loop_stats_t plant_loop;   /* plant process: period of its 1 kHz loop */
    sa_loop_stats_t ctrl_interval;/* controller process: interval between steps */
    uint64_t samples_sent;
    uint64_t cmds_received;
    uint64_t late_cmds;           /* plant ticks without the response to the previous sample */
    uint64_t wd_cmds;             /* watchdog commands received by the plant */
    uint64_t steps;
    uint64_t csv_rows;
    double step_p50_ns, step_p999_ns, step_max_ns; /* compute time of sa_step in the loop */
    double rtt_p50_us, rtt_p999_us; /* sample sent -> its command received (plant clock) */
    uint32_t faults_latched;
    int32_t mode_end;
    int32_t reached_active;
    int32_t rt_ok_plant, rt_ok_ctrl;
    int32_t ok;                   /* both processes ran to the end */
} sa_hil_result_t;

/* Forks: the child runs the controller, the parent the plant.  Returns 0 on
 * a complete run (see r->ok), -1 on a setup error (errno-style message on
 * stderr). */
int sa_hil_run(const sa_hil_options_t *o, sa_hil_result_t *r);
void sa_hil_print(const sa_hil_result_t *r, FILE *f);

#ifdef __cplusplus
}
#endif
#endif
