/* Hardware-in-the-loop harness: the FAD test plant and the controller as two
 * processes on 127.0.0.1, one UDP datagram per sample and per command.
 * Memory for logs is allocated before the loops start; the loops themselves
 * do not allocate. */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE
#include "sa_posix.h"
#include "sa_scenario.h"
#include <arpa/inet.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define PKT_MAGIC_SAMPLE 0x53414D50u
#define PKT_MAGIC_CMD 0x434D4E44u
#define PKT_STOP 0x1u
#define PKT_WATCHDOG 0x2u

typedef struct {
    uint32_t magic, flags;
    uint32_t counter, valid;
    int64_t t_ns;
    double f_eh, f_en, y, v;
} sample_pkt_t;

typedef struct {
    uint32_t magic, flags;
    uint32_t ack; /* counter of the sample this command answers */
    uint32_t faults;
    int32_t mode, reserved;
    double cmd;
} cmd_pkt_t;

typedef struct {
    double t_s;
    uint32_t tick, counter;
    double f_eh, f_en, y, v, command, u_law;
    uint32_t faults, status;
    int32_t mode, reserved;
} log_row_t;

/* ---------------------------------------------------------------- sockets */
static int udp_socket(uint16_t *port)
{
    struct sockaddr_in a;
    socklen_t len = sizeof a;
    int s = socket(AF_INET, SOCK_DGRAM, 0);
    if (s < 0) return -1;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    if (bind(s, (struct sockaddr *)&a, sizeof a) != 0 || getsockname(s, (struct sockaddr *)&a, &len) != 0) {
        close(s);
        return -1;
    }
    *port = ntohs(a.sin_port);
    return s;
}

static int udp_connect(int s, uint16_t port)
{
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(port);
    return connect(s, (struct sockaddr *)&a, sizeof a);
}

static void set_rcv_timeout(int s, int64_t ns)
{
    struct timeval tv;
    tv.tv_sec = (time_t)(ns / 1000000000LL);
    tv.tv_usec = (suseconds_t)((ns % 1000000000LL) / 1000);
    setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
}

/* -------------------------------------------------------------- controller */
static sa_controller_t g_ctrl;

typedef struct {
    int sock;
    volatile int stop;
} wd_ctx_t;

static void *watchdog_thread(void *arg)
{
    wd_ctx_t *w = (wd_ctx_t *)arg;
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    while (!w->stop) {
        int32_t tripped = 0;
        double cmd = 0.0;
        next.tv_nsec += 1000000L;
        if (next.tv_nsec >= 1000000000L) {
            next.tv_nsec -= 1000000000L;
            next.tv_sec += 1;
        }
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR) {
        }
        sa_watchdog_tick(&g_ctrl, sa_now_ns(), &tripped, &cmd);
        if (tripped) {
            cmd_pkt_t c;
            memset(&c, 0, sizeof c);
            c.magic = PKT_MAGIC_CMD;
            c.flags = PKT_WATCHDOG;
            c.ack = 0xFFFFFFFFu;
            c.cmd = cmd;
            c.mode = SA_MODE_FAULT;
            c.faults = SA_FAULT_WATCHDOG;
            (void)send(w->sock, &c, sizeof c, 0);
        }
    }
    return NULL;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Sorts v[0..n-1] in place (n > 0): the nearest-rank median and 99.9th
 * percentile (sa_quantile_rank, the definition of every reported quantile) and
 * the maximum (max may be NULL). */
static void percentiles(double *v, size_t n, double *p50, double *p999, double *max)
{
    qsort(v, n, sizeof *v, cmp_double);
    *p50 = v[sa_quantile_rank(n, 0.5) - 1];
    *p999 = v[sa_quantile_rank(n, 0.999) - 1];
    if (max) *max = v[n - 1];
}

static int write_csv(const char *path, const log_row_t *rows, uint64_t n)
{
    FILE *f = fopen(path, "w");
    uint64_t i;
    if (!f) return -1;
    fprintf(f, "t_s,tick,f_eh,f_en,y,v,command,faults,mode,counter,u_law,status\n");
    for (i = 0; i < n; ++i) {
        const log_row_t *r = &rows[i];
        fprintf(f, "%.6f,%u,%.17g,%.17g,%.17g,%.17g,%.17g,%u,%d,%u,%.17g,%u\n", r->t_s, r->tick, r->f_eh, r->f_en,
                r->y, r->v, r->command, r->faults, r->mode, r->counter, r->u_law, r->status);
    }
    return fclose(f);
}

static int run_controller(int sock, const sa_hil_options_t *o, sa_hil_result_t *res)
{
    sa_fad_params_t p;
    sa_config_t cfg;
    wd_ctx_t w;
    pthread_t th;
    log_row_t *rows = NULL;
    double *step_ns = NULL;
    uint64_t cap = (uint64_t)(o->duration_s * 1000.0) + 2000u, n_rows = 0, n_steps = 0;
    int64_t prev_step = -1, t_start = -1;
    int rc;

    sa_fad_params_default(&p);
    sa_scenario_demo_config(&cfg, &p);
    /* the demo configuration is for a real-time target (0.5 ms tolerance,
     * 10 ms watchdog); on a general-purpose Linux host the harness defaults
     * to SA_HIL_DEADLINE_TOL_S / SA_HIL_WATCHDOG_S unless told otherwise */
    cfg.deadline_tol_s = o->deadline_tol_s > 0.0 ? o->deadline_tol_s : SA_HIL_DEADLINE_TOL_S;
    cfg.watchdog_timeout_s = o->watchdog_s > 0.0 ? o->watchdog_s : SA_HIL_WATCHDOG_S;
    rc = sa_configure(&g_ctrl, &cfg);
    if (rc != SA_OK) {
        fprintf(stderr, "sa_hil controller: configure: %s\n", sa_error_message(rc));
        return 2;
    }
    rows = (log_row_t *)calloc(cap, sizeof *rows);
    step_ns = (double *)calloc(cap, sizeof *step_ns);
    if (!rows || !step_ns) return 2;
    if (o->realtime) res->rt_ok_ctrl = sa_rt_setup(80) == 0;
    sa_loop_stats_init(&res->ctrl_interval, 1000000);
    set_rcv_timeout(sock, 100000000LL); /* 100 ms: only to notice the end */
    sa_activate(&g_ctrl, 0.0);
    w.sock = sock;
    w.stop = 0;
    if (pthread_create(&th, NULL, watchdog_thread, &w) != 0) return 2;
    for (;;) {
        sample_pkt_t s;
        sa_input_t in;
        sa_output_t out;
        cmd_pkt_t c;
        int64_t t0, t1;
        const ssize_t n = recv(sock, &s, sizeof s, 0);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
            break;
        }
        if (n != (ssize_t)sizeof s || s.magic != PKT_MAGIC_SAMPLE) continue;
        if (s.flags & PKT_STOP) break;
        t0 = sa_now_ns();
        if (t_start < 0) t_start = t0;
        in.f_eh = s.f_eh;
        in.f_en = s.f_en;
        in.y = s.y;
        in.v = s.v;
        in.t_ns = t0;
        in.counter = s.counter;
        in.valid = s.valid;
        sa_step(&g_ctrl, &in, &out);
        t1 = sa_now_ns();
        memset(&c, 0, sizeof c);
        c.magic = PKT_MAGIC_CMD;
        c.ack = s.counter;
        c.cmd = out.command;
        c.mode = out.mode;
        c.faults = out.faults;
        (void)send(sock, &c, sizeof c, 0);
        if (prev_step >= 0) sa_loop_stats_add(&res->ctrl_interval, t0 - prev_step);
        prev_step = t0;
        if (out.mode == SA_MODE_ACTIVE) res->reached_active = 1;
        if (n_steps < cap) step_ns[n_steps] = (double)(t1 - t0);
        n_steps++;
        if (n_rows < cap) {
            log_row_t *r = &rows[n_rows++];
            r->t_s = (double)(t0 - t_start) * 1e-9;
            r->tick = out.tick;
            r->counter = s.counter;
            r->f_eh = out.f_eh;
            r->f_en = out.f_en;
            r->y = out.y;
            r->v = out.v;
            r->command = out.command;
            r->u_law = out.u_law;
            r->faults = out.faults;
            r->status = out.status;
            r->mode = out.mode;
        }
    }
    w.stop = 1;
    pthread_join(th, NULL);
    res->steps = n_steps;
    res->faults_latched = g_ctrl.faults_latched;
    res->mode_end = g_ctrl.mode;
    {
        const uint64_t m = n_steps < cap ? n_steps : cap;
        if (m > 0) percentiles(step_ns, (size_t)m, &res->step_p50_ns, &res->step_p999_ns, &res->step_max_ns);
    }
    if (o->csv_path) {
        if (write_csv(o->csv_path, rows, n_rows) != 0) {
            fprintf(stderr, "sa_hil controller: cannot write %s\n", o->csv_path);
            return 3;
        }
        res->csv_rows = n_rows;
    }
    sa_deactivate(&g_ctrl);
    free(rows);
    free(step_ns);
    return 0;
}

/* ------------------------------------------------------------------- plant */
typedef struct {
    int sock;
    sa_fad_params_t p;
    sa_fad_state_t s;
    double u;
    int64_t last_ack;
    int64_t t_rel0_k;     /* tick at which the controller left TARE */
    int64_t *sent_ns;     /* send time per sample (for the round trip) */
    double *rtt_us;
    uint64_t n_rtt, cap;
    double y_attach;
    sa_hil_result_t *res;
} plant_ctx_t;

static int plant_tick(void *arg, int64_t k, int64_t now)
{
    plant_ctx_t *pc = (plant_ctx_t *)arg;
    const double dt = 1e-3;
    cmd_pkt_t c;
    sample_pkt_t smp;
    sa_fad_sensors_t sen;
    int got = 0;
    /* 1. commands that arrived during the last period */
    while (recv(pc->sock, &c, sizeof c, MSG_DONTWAIT) == (ssize_t)sizeof c) {
        if (c.magic != PKT_MAGIC_CMD) continue;
        pc->res->cmds_received++;
        if (c.flags & PKT_WATCHDOG) {
            pc->res->wd_cmds++;
            pc->u = c.cmd;
            continue;
        }
        if ((int64_t)c.ack > pc->last_ack) {
            pc->last_ack = (int64_t)c.ack;
            pc->u = c.cmd;
            if ((uint64_t)c.ack < pc->cap && pc->n_rtt < pc->cap)
                pc->rtt_us[pc->n_rtt++] = (double)(now - pc->sent_ns[c.ack]) * 1e-3;
        }
        if (c.ack == (uint32_t)(k - 1)) got = 1;
        if (pc->t_rel0_k < 0 && c.mode != SA_MODE_TARE) pc->t_rel0_k = k;
    }
    if (k > 0 && !got && pc->last_ack != k - 1) pc->res->late_cmds++;
    /* 2. the person, 3. the plant over one tick with the held command */
    sa_scenario_periodic_person(&pc->s, k, pc->t_rel0_k, dt, &pc->y_attach);
    if (k > 0) sa_fad_advance(&pc->p, &pc->s, pc->u, dt);
    /* 4. the sample */
    sa_fad_sense(&pc->p, &pc->s, &sen);
    memset(&smp, 0, sizeof smp);
    smp.magic = PKT_MAGIC_SAMPLE;
    smp.counter = (uint32_t)k;
    smp.valid = SA_IN_FEN_VALID | SA_IN_V_VALID;
    smp.t_ns = now;
    smp.f_eh = sen.f_eh;
    smp.f_en = sen.f_en;
    smp.y = sen.y;
    smp.v = sen.v;
    if ((uint64_t)k < pc->cap) pc->sent_ns[k] = sa_now_ns();
    if (send(pc->sock, &smp, sizeof smp, 0) == (ssize_t)sizeof smp) pc->res->samples_sent++;
    return 0;
}

int sa_hil_run(const sa_hil_options_t *o, sa_hil_result_t *r)
{
    uint16_t port_plant = 0, port_ctrl = 0;
    int sp, sc, status = 0;
    pid_t pid;
    sa_hil_result_t *shared;
    const int64_t n_ticks = (int64_t)llround(o->duration_s * 1000.0);

    memset(r, 0, sizeof *r);
    shared = (sa_hil_result_t *)mmap(NULL, sizeof *shared, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (shared == MAP_FAILED) {
        perror("sa_hil: mmap");
        return -1;
    }
    memset(shared, 0, sizeof *shared);
    sp = udp_socket(&port_plant);
    sc = udp_socket(&port_ctrl);
    if (sp < 0 || sc < 0 || udp_connect(sp, port_ctrl) != 0 || udp_connect(sc, port_plant) != 0) {
        perror("sa_hil: sockets");
        return -1;
    }
    fflush(stdout);
    fflush(stderr);
    pid = fork();
    if (pid < 0) {
        perror("sa_hil: fork");
        return -1;
    }
    if (pid == 0) {
        int rc;
        close(sp);
        rc = run_controller(sc, o, shared);
        close(sc);
        _exit(rc);
    }
    close(sc);
    {
        plant_ctx_t pc;
        sa_loop_stats_t *ls = &r->plant_loop;
        int i;
        memset(&pc, 0, sizeof pc);
        pc.sock = sp;
        pc.res = r;
        pc.last_ack = -1;
        pc.t_rel0_k = -1;
        pc.cap = (uint64_t)n_ticks + 16u;
        pc.sent_ns = (int64_t *)calloc(pc.cap, sizeof *pc.sent_ns);
        pc.rtt_us = (double *)calloc(pc.cap, sizeof *pc.rtt_us);
        if (!pc.sent_ns || !pc.rtt_us) return -1;
        sa_fad_params_default(&pc.p);
        sa_fad_init(&pc.p, &pc.s, 0.0);
        if (o->realtime) r->rt_ok_plant = sa_rt_setup(80) == 0;
        sa_loop_stats_init(ls, 1000000);
        usleep(20000); /* let the controller reach its recv */
        sa_loop_run(1000000, n_ticks, plant_tick, &pc, ls);
        for (i = 0; i < 5; ++i) { /* datagrams may be dropped: say it a few times */
            sample_pkt_t stop;
            memset(&stop, 0, sizeof stop);
            stop.magic = PKT_MAGIC_SAMPLE;
            stop.flags = PKT_STOP;
            (void)send(sp, &stop, sizeof stop, 0);
            usleep(2000);
        }
        if (pc.n_rtt > 0) percentiles(pc.rtt_us, (size_t)pc.n_rtt, &r->rtt_p50_us, &r->rtt_p999_us, NULL);
        free(pc.sent_ns);
        free(pc.rtt_us);
    }
    close(sp);
    if (waitpid(pid, &status, 0) < 0) {
        perror("sa_hil: waitpid");
        return -1;
    }
    /* merge the controller's half */
    r->ctrl_interval = shared->ctrl_interval;
    r->steps = shared->steps;
    r->csv_rows = shared->csv_rows;
    r->step_p50_ns = shared->step_p50_ns;
    r->step_p999_ns = shared->step_p999_ns;
    r->step_max_ns = shared->step_max_ns;
    r->faults_latched = shared->faults_latched;
    r->mode_end = shared->mode_end;
    r->reached_active = shared->reached_active;
    r->rt_ok_ctrl = shared->rt_ok_ctrl;
    r->ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    munmap(shared, sizeof *shared);
    return 0;
}

void sa_hil_print(const sa_hil_result_t *r, FILE *f)
{
    char faults[200];
    sa_fault_format(r->faults_latched, faults, sizeof faults);
    sa_loop_stats_print(&r->plant_loop, "plant loop (clock_nanosleep TIMER_ABSTIME)", f);
    sa_loop_stats_print(&r->ctrl_interval, "controller step interval (sample arrival)", f);
    fprintf(f, "samples sent %llu, commands received %llu, late commands %llu, watchdog commands %llu, steps %llu\n",
            (unsigned long long)r->samples_sent, (unsigned long long)r->cmds_received,
            (unsigned long long)r->late_cmds, (unsigned long long)r->wd_cmds, (unsigned long long)r->steps);
    fprintf(f, "sa_step in the loop: p50 %.0f ns, p99.9 %.0f ns, max %.0f ns; sample sent -> its command used by the plant: p50 %.0f us, p99.9 %.0f us\n",
            r->step_p50_ns, r->step_p999_ns, r->step_max_ns, r->rtt_p50_us, r->rtt_p999_us);
    fprintf(f, "controller: reached ACTIVE %s, final mode %s, faults latched %s; realtime plant %s, controller %s\n",
            r->reached_active ? "yes" : "no", sa_mode_name(r->mode_end), faults, r->rt_ok_plant ? "yes" : "no",
            r->rt_ok_ctrl ? "yes" : "no");
}
