/* The loop timing statistics of the POSIX harness: one quantile definition (nearest rank), the
 * histogram's quantiles never above the exact maximum, p50 <= p99 <= p99.9 <= max for any data.
 * Checked against an independent computation: the exact deviations sorted with qsort. */
#define _POSIX_C_SOURCE 200809L
#include "sa_posix.h"
#include "sa_test.h"
#include <stdlib.h>

static int cmp_i64(const void *a, const void *b)
{
    const int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static uint64_t lcg = 12345u;
static uint64_t next_u(void)
{
    lcg = lcg * 6364136223846793005ull + 1442695040888963407ull;
    return lcg >> 33;
}

#define NMAX 5000
static int64_t devs[NMAX];

/* feeds n periods nominal + d_i (alternating sign) and checks every reported figure */
static void check_case(const char *what, size_t n, int64_t (*gen)(size_t))
{
    static const double qs[] = {0.0, 0.001, 0.25, 0.5, 0.9, 0.99, 0.999, 1.0};
    sa_loop_stats_t s;
    size_t i, j;
    double prev = -1.0;
    const int64_t nominal = 1000000;
    sa_loop_stats_init(&s, nominal);
    for (i = 0; i < n; ++i) {
        devs[i] = gen(i);
        sa_loop_stats_add(&s, (i % 2) ? nominal - devs[i] : nominal + devs[i]);
    }
    qsort(devs, n, sizeof devs[0], cmp_i64);
    CHECK_EQ_INT(s.n, n);
    CHECK_NEAR(sa_loop_stats_max_us(&s), (double)devs[n - 1] * 1e-3, 0.0);
    for (j = 0; j < sizeof qs / sizeof qs[0]; ++j) {
        const uint64_t k = sa_quantile_rank(n, qs[j]);
        const int64_t exact = devs[k - 1]; /* the nearest-rank quantile, ns */
        const int64_t bin = exact / 1000;
        double want = bin >= SA_STATS_BINS ? (double)devs[n - 1] * 1e-3 : (double)(bin + 1);
        const double got = sa_loop_stats_quantile_us(&s, qs[j]);
        if (want > (double)devs[n - 1] * 1e-3) want = (double)devs[n - 1] * 1e-3;
        sa_test_checks++;
        if (got != want || got < (double)exact * 1e-3 || got > sa_loop_stats_max_us(&s) || got < prev) {
            sa_test_failures++;
            fprintf(stderr, "%s: q %g: got %.3f us, want %.3f us (exact %lld ns, max %.3f us)\n", what, qs[j], got,
                    want, (long long)exact, sa_loop_stats_max_us(&s));
        }
        prev = got;
    }
    /* the printed line keeps the order */
    {
        char buf[512];
        double p50, p99, p999, mx;
        FILE *f = tmpfile();
        CHECK(f != NULL);
        if (!f) return;
        sa_loop_stats_print(&s, "x", f);
        rewind(f);
        CHECK(fgets(buf, sizeof buf, f) != NULL);
        fclose(f);
        CHECK(sscanf(strstr(buf, "p50"), "p50 %lf us, p99 %lf us, p99.9 %lf us, max %lf us", &p50, &p99, &p999, &mx) == 4);
        sa_test_checks++;
        if (!(p50 <= p99 && p99 <= p999 && p999 <= mx)) {
            sa_test_failures++;
            fprintf(stderr, "%s: printed %s", what, buf);
        }
    }
}

/* the case of issue 12: every deviation below 1 us (the old quantile said 1 us, the max 0 us) */
static int64_t sub_us(size_t i) { (void)i; return (int64_t)(next_u() % 700u); }
static int64_t mixed(size_t i) { return (i % 50 == 0) ? (int64_t)(next_u() % 3000000u) : (int64_t)(next_u() % 40000u); }
static int64_t overflow(size_t i) { return (i % 3 == 0) ? 20000000 + (int64_t)(next_u() % 9000000u) : (int64_t)(next_u() % 900u); }
static int64_t on_edges(size_t i) { return (int64_t)((i % 7) * 1000); }
static int64_t zero(size_t i) { (void)i; return 0; }

int main(void)
{
    CHECK_EQ_INT(sa_quantile_rank(0, 0.5), 0);
    CHECK_EQ_INT(sa_quantile_rank(1, 0.999), 1);
    CHECK_EQ_INT(sa_quantile_rank(2000, 0.5), 1000);
    CHECK_EQ_INT(sa_quantile_rank(2000, 0.999), 1998); /* 0.999 * 2000 = 1998 exactly, not 1999 */
    CHECK_EQ_INT(sa_quantile_rank(1999, 0.999), 1998);
    CHECK_EQ_INT(sa_quantile_rank(1999, 0.99), 1980);
    CHECK_EQ_INT(sa_quantile_rank(10, 0.0), 1);
    CHECK_EQ_INT(sa_quantile_rank(10, 1.0), 10);
    CHECK_EQ_INT(sa_quantile_rank(3, 0.5), 2);
    check_case("all below 1 us", 1999, sub_us);
    check_case("1 in 50 up to 3 ms", NMAX, mixed);
    check_case("a third beyond the 20 ms histogram", 1000, overflow);
    check_case("exactly on the 1 us edges", 700, on_edges);
    check_case("all zero", 10, zero);
    check_case("one period", 1, sub_us);
    return sa_test_report("test_loop_stats");
}
