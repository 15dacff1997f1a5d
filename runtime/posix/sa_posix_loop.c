/* POSIX periodic loop and timing statistics. */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE
#include "sa_posix.h"
#include <errno.h>
#include <math.h>
#include <sched.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

int64_t sa_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + (int64_t)ts.tv_nsec;
}

void sa_loop_stats_init(sa_loop_stats_t *s, int64_t nominal_ns)
{
    memset(s, 0, sizeof *s);
    s->nominal_ns = nominal_ns;
}

void sa_loop_stats_add(sa_loop_stats_t *s, int64_t period_ns)
{
    int64_t dev = period_ns - s->nominal_ns;
    int64_t bin;
    if (dev < 0) dev = -dev;
    s->n++;
    if (dev <= 100000) s->within_100us++;
    if (dev > s->max_dev_ns) s->max_dev_ns = dev;
    s->sum_dev_ns += (double)dev;
    bin = dev / 1000;
    if (bin > SA_STATS_BINS) bin = SA_STATS_BINS;
    s->hist[bin]++;
}

uint64_t sa_quantile_rank(uint64_t n, double q)
{
    uint64_t qm, k;
    if (n == 0) return 0;
    if (!(q > 0.0)) return 1; /* also NaN */
    if (q >= 1.0) return n;
    qm = (uint64_t)llround(q * 1e6); /* parts per million: ceil in integers, no rounding surprise */
    /* ceil(qm * n / 1e6) without overflow for n < 2^44 */
    k = (qm * n + 999999u) / 1000000u;
    if (k < 1) k = 1;
    if (k > n) k = n;
    return k;
}

double sa_loop_stats_max_us(const sa_loop_stats_t *s) { return (double)s->max_dev_ns * 1e-3; }

double sa_loop_stats_quantile_us(const sa_loop_stats_t *s, double q)
{
    const uint64_t need = sa_quantile_rank(s->n, q);
    const double max_us = sa_loop_stats_max_us(s);
    uint64_t acc = 0;
    int i;
    if (s->n == 0) return 0.0;
    for (i = 0; i < SA_STATS_BINS; ++i) {
        acc += s->hist[i];
        if (acc >= need) return (double)(i + 1) < max_us ? (double)(i + 1) : max_us;
    }
    return max_us; /* the overflow bin: above 20 ms, bounded by the maximum */
}

void sa_loop_stats_print(const sa_loop_stats_t *s, const char *name, FILE *f)
{
    fprintf(f,
            "%s: %llu periods, %.3f %% within 100 us of %.3f ms; |dev| p50 %.3f us, p99 %.3f us, p99.9 %.3f us, "
            "max %.3f us; missed %llu\n",
            name, (unsigned long long)s->n, s->n ? 100.0 * (double)s->within_100us / (double)s->n : 0.0,
            (double)s->nominal_ns * 1e-6, sa_loop_stats_quantile_us(s, 0.5), sa_loop_stats_quantile_us(s, 0.99),
            sa_loop_stats_quantile_us(s, 0.999), sa_loop_stats_max_us(s), (unsigned long long)s->missed);
}

int sa_rt_setup(int prio)
{
    int ok = 0;
    struct sched_param sp;
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) ok = -1;
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = prio;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) ok = -1;
    return ok;
}

/* Sleep until the absolute time *t, then spin for the last SA_SPIN_NS: the kernel's timer wake-up
 * latency (tens to hundreds of microseconds on a loaded or virtual machine) is taken out of the
 * period at the price of a short busy wait. */
#ifndef SA_SPIN_NS
#define SA_SPIN_NS 250000LL
#endif
static void add_ns(struct timespec *t, int64_t ns);
static int64_t ts_ns(const struct timespec *t);

void sa_sleep_until(const struct timespec *t)
{
    struct timespec early = *t;
    const int64_t target = ts_ns(t);
    add_ns(&early, -SA_SPIN_NS);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &early, NULL) == EINTR) {
    }
    while (sa_now_ns() < target) {
    }
}

static void add_ns(struct timespec *t, int64_t ns)
{
    int64_t total = (int64_t)t->tv_nsec + ns;
    t->tv_sec += (time_t)(total / 1000000000LL);
    t->tv_nsec = (long)(total % 1000000000LL);
    if (t->tv_nsec < 0) {
        t->tv_nsec += 1000000000L;
        t->tv_sec -= 1;
    }
}

static int64_t ts_ns(const struct timespec *t) { return (int64_t)t->tv_sec * 1000000000LL + (int64_t)t->tv_nsec; }

int64_t sa_loop_run(int64_t period_ns, int64_t n_ticks, int (*tick)(void *ctx, int64_t k, int64_t now_ns), void *ctx,
                    sa_loop_stats_t *stats)
{
    struct timespec next;
    int64_t k, prev_wake = -1;
    clock_gettime(CLOCK_MONOTONIC, &next);
    add_ns(&next, period_ns);
    for (k = 0; k < n_ticks; ++k) {
        int64_t now;
        sa_sleep_until(&next);
        now = sa_now_ns();
        if (stats && prev_wake >= 0) sa_loop_stats_add(stats, now - prev_wake);
        prev_wake = now;
        if (tick(ctx, k, now)) {
            ++k;
            break;
        }
        add_ns(&next, period_ns);
        /* woke up after the following deadline: count it, skip ahead */
        {
            const int64_t late = sa_now_ns() - ts_ns(&next);
            if (late > 0) {
                const int64_t skip = late / period_ns + 1;
                if (stats) stats->missed += (uint64_t)skip;
                add_ns(&next, skip * period_ns);
            }
        }
    }
    return k;
}
