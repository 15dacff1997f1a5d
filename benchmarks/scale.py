"""Benchmark: batches on the local pool, an embedded Dask cluster and a separate scheduler; scaling
from 1 to 2 workers; a projection to 1,000,000 people on 50 workers; peak memory against N.

Figures printed side by side with their baseline (the local process pool, today's executor):

1. The batch (default 10,000 people x 10 s at 1 kHz of the Gadi system with delays d1 = 0.12 s,
   d2 = 0.1 s; human.K +-30 %, d1 in [0.08, 0.12] s) on the local pool, on the embedded
   LocalCluster (with and without its start-up) and on a separate `dask scheduler` with two
   `dask worker` processes on 127.0.0.1: wall time, and the overhead against the local pool per
   task and per sample (the workers import strongarm before the clock starts; the embedded
   cluster's start-up, imports included, is shown apart and added in its second line).
2. Throughput per worker with 1 and 2 workers on the separate scheduler (scaling efficiency).
3. From those figures, the projected time of 1,000,000 people on 50 workers -- a projection from
   this host's per-worker throughput and efficiency, not a measurement.
4. ``--kernel``: the batch kernel (SK_LANES = 16 samples per pass through the step loop) against the previous
   per-sample path (the baseline: every sample through the one-sample C kernel; run on
   ``--baseline-samples`` of the batch and extrapolated, labelled so) and the issue's target; first
   the CPU time per sample of one chunk on each path (building, kernel, summary), the figure a
   shared host disturbs least, with its 2-core projection.
5. ``--memory-1e6``: the peak resident memory of a real streamed batch of 10^4, 10^5 and 10^6
   samples (0.05 s runs, a delay spread, serial executor, a fresh process each): it must not grow
   with N.
6. ``--memory``: the peak resident memory (ru_maxrss of a fresh process) of a streamed batch
   (``-o``, serial executor, chunks of CHUNK_MAX samples) for growing N with a tiny run (0.02 s),
   and of the streaming pipeline
   alone (executor, ordered table writer, exact streamed statistics) up to 1,000,000 rows fed
   with synthetic chunk results.

    python benchmarks/scale.py [--samples 10000] [--duration 10] [--memory] [--skip-dask]
    python benchmarks/scale.py --kernel [--baseline-samples 2000] [--cpu-only]
    python benchmarks/scale.py --memory-1e6

Every server started here binds to 127.0.0.1 and is stopped by its PID.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")
SPREADS = ["human.K=30%", "human.d1=0.08:0.12"]


def _env():
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""), OPENBLAS_NUM_THREADS="1")
    env.pop("STRONGARM_SCHEDULER", None)
    return env


def _batch(executor, samples, duration, out, chunk=None, kernel="lanes", spreads=SPREADS):
    from strongarm.config import load_example
    from strongarm.sim.batch import run_batch

    cfg = load_example("gadi2013", sets=["human.d1=0.12", "human.d2=0.1"])
    t = time.perf_counter()
    res = run_batch(cfg, samples, spreads, seed=1, duration=duration, executor=executor, out=out, chunk=chunk,
                    kernel=kernel)
    return time.perf_counter() - t, res.summary["chunks"]


def _load():
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg()) + f" on {os.cpu_count()} core(s)"


#: The issue's target for the 10,000-person batch on 2 cores (s).
TARGET_S = 10.0


def _chunk_cpu(N, duration, chunk):
    """CPU ms per sample of the first chunk of the batch on each path: building, kernel, summary."""
    from strongarm.config import load_example
    from strongarm.sim import batch as B
    from strongarm.sim import native

    cfg = load_example("gadi2013", sets=["human.d1=0.12", "human.d2=0.1"])
    job = B._plan(cfg, N, SPREADS, 1, duration, None, None, None, chunk, 5)["job"]
    out = {}
    run, summ = native.run_native, B.summarize_batch
    # each path four times, alternating: the first (cold) is dropped, of the warm ones the run with
    # the least total CPU is kept (on a shared host, other processes only ever add to it)
    for n, key in enumerate(("single", "lanes") * 4):
        T = {"kernel": 0.0, "summary": 0.0}

        def timed(f, k):
            def g(*x, **kw):
                t = time.process_time()
                r = f(*x, **kw)
                T[k] += time.process_time() - t
                return r
            return g

        native.run_native, B.summarize_batch = timed(run, "kernel"), timed(summ, "summary")
        try:
            j = dict(job, engine="auto" if key == "lanes" else "native-single", stacked=key == "lanes")
            t = time.process_time()
            B._chunk_task(j, 0, chunk, 1)
            tot = time.process_time() - t
        finally:
            native.run_native, B.summarize_batch = run, summ
        run_ms = {k: 1e3 * v / chunk for k, v in dict(T, build=tot - T["kernel"] - T["summary"], total=tot).items()}
        if n >= 2 and (key not in out or run_ms["total"] < out[key]["total"]):
            out[key] = run_ms
    return out


def kernel_speed(a):
    """The batch kernel against the previous per-sample path (the named baseline), same batch."""
    from strongarm.sim.batch import chunk_size

    tmp = Path(tempfile.mkdtemp(prefix="strongarm-kernel-"))
    N, nb = a.samples, min(a.samples, a.baseline_samples)
    chunk = chunk_size(N, a.duration, 1e-3)
    print(f"batch kernel: {N} people x {a.duration:g} s at 1 kHz, Gadi system with delays (human.K +-30 %, "
          f"d1 in [0.08, 0.12] s), local process pool, chunks of {chunk}")
    print(f"  before: {_load()}")
    cpu = _chunk_cpu(N, a.duration, chunk)
    print(f"  CPU time per sample, one chunk of {chunk} in this process (time.process_time, the least of 3 warm runs: "
          "the figure a shared host disturbs least)")
    print(f"  {'path':<58} {'build':>7} {'kernel':>7} {'summary':>8} {'total':>7}  ms/sample   2-core projection")
    for name, key in (("lane kernel, models built together", "lanes"),
                      ("baseline: one sample at a time (the previous path)", "single")):
        c = cpu[key]
        print(f"  {name:<58} {c['build']:7.2f} {c['kernel']:7.2f} {c['summary']:8.2f} {c['total']:7.2f}"
              f"              {N * c['total'] / 1e3 / 2:6.1f} s")
    print(f"  CPU speed-up {cpu['single']['total'] / cpu['lanes']['total']:.2f}x (kernel alone "
          f"{cpu['single']['kernel'] / cpu['lanes']['kernel']:.2f}x, build {cpu['single']['build'] / cpu['lanes']['build']:.2f}x)"
          f"; target {TARGET_S:g} s on 2 cores")
    if a.cpu_only:
        print(f"  after: {_load()}")
        return
    load_new = _load()
    t_new, cpu_new = _pool_batch(N, a.duration, tmp / "lanes.csv", chunk, "lanes")
    load_old = _load()
    t_old, cpu_old = _pool_batch(nb, a.duration, tmp / "single.csv", chunk, "single")
    t_old_n = t_old * N / nb
    how = "measured" if nb == N else f"{nb} samples measured ({t_old:.2f} s), extrapolated x {N / nb:g}"
    print("  the whole batch on the local pool: wall time, and the CPU time of every process (the workers' and this "
          "one's: building, kernel, summary and all overheads) per sample, with its 2-core projection")
    print(f"  {'path':<58} {'wall s':>8} {'ms/sample':>10} {'CPU ms/sample':>14} {'2-core proj.':>13}")
    from strongarm.sim.batch import _lanes

    print(f"  {f'lane kernel ({_lanes()} samples per pass)':<58} {t_new:8.2f} {1e3 * t_new / N:10.3f} {1e3 * cpu_new / N:14.3f}"
          f" {cpu_new / 2:11.1f} s   ({load_new} before)")
    print(f"  {'baseline: one sample at a time (the previous path), ' + ('measured' if nb == N else 'extrap.'):<58} "
          f"{t_old_n:8.2f} {1e3 * t_old / nb:10.3f} {1e3 * cpu_old / nb:14.3f} {cpu_old * N / nb / 2:11.1f} s   ({how}; "
          f"{load_old} before)")
    print(f"  {'target (issue 11, 2 cores)':<58} {TARGET_S:8.2f}")
    print(f"  speed-up {t_old_n / t_new:.2f}x wall, {cpu_old * N / nb / cpu_new:.2f}x CPU; the wall time "
          f"{'meets' if t_new < TARGET_S else 'misses'} the target, the CPU's 2-core projection "
          f"{'meets' if cpu_new / 2 < TARGET_S else 'misses'} it")
    print(f"  after: {_load()}")


def _pool_batch(n, duration, out, chunk, kernel):
    """``(wall s, CPU s)`` of a batch on a fresh local pool: the CPU time of this process and of the
    pool's workers (counted when the pool has joined them: ``RUSAGE_CHILDREN``)."""
    import resource

    from strongarm.executors import PoolExecutor

    def cpu():
        c = resource.getrusage(resource.RUSAGE_CHILDREN)
        return time.process_time() + c.ru_utime + c.ru_stime

    c0 = cpu()
    with PoolExecutor() as ex:
        t, _ = _batch(ex, n, duration, out, chunk=chunk, kernel=kernel)
    return t, cpu() - c0


def _warm(ex):
    """Import strongarm and load the C kernel on every worker (a one-off per worker, timed apart)."""
    t = time.perf_counter()
    ex.client.run(lambda: [__import__("importlib").import_module(m) for m in ("strongarm.sim.batch", "strongarm.native")]
                  [1].library() and None)
    return time.perf_counter() - t


def _port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Servers:
    """A `dask scheduler` and `n` single-threaded `dask worker` processes on 127.0.0.1."""

    def __init__(self, n):
        dask = str(Path(sys.executable).with_name("dask"))
        port = _port()
        self.address = f"tcp://127.0.0.1:{port}"
        logs = Path(tempfile.mkdtemp(prefix="strongarm-dask-"))
        self.logs = logs
        self.procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                        "--no-dashboard"], env=_env(), stdout=subprocess.DEVNULL,
                                       stderr=(logs / "scheduler.log").open("w"))]
        # as the README advises for a cluster of one's own (and as the embedded cluster does): glibc's
        # malloc thresholds, not Dask's MALLOC_TRIM_THRESHOLD_ (30 % slower chunks)
        (logs / "dask.yaml").write_text("distributed:\n  nanny:\n    pre-spawn-environ:\n"
                                        "      MALLOC_TRIM_THRESHOLD_: null\n")
        worker_env = dict(_env(), DASK_CONFIG=str(logs))
        for i in range(n):
            self.procs.append(subprocess.Popen([dask, "worker", self.address, "--nthreads", "1", "--host", "127.0.0.1",
                                                "--no-dashboard", "--name", f"w{i}"], env=worker_env,
                                               stdout=subprocess.DEVNULL, stderr=(logs / f"w{i}.log").open("w")))
        from distributed import Client

        with Client(self.address, timeout=120, set_as_default=False) as c:
            c.wait_for_workers(n, timeout=300)

    def stop(self):
        for p in self.procs[::-1]:
            if p.poll() is None:
                os.kill(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)


def speed(a):
    from strongarm.executors import DaskExecutor, PoolExecutor

    tmp = Path(tempfile.mkdtemp(prefix="strongarm-scale-"))
    N = a.samples
    print(f"batch: {N} people x {a.duration:g} s at 1 kHz, Gadi system with delays, {os.cpu_count()} core(s)")
    rows = []
    with PoolExecutor() as ex:
        t_local, tasks = _batch(ex, N, a.duration, tmp / "local.csv")
    rows.append(("local process pool (baseline)", t_local, ex.workers))
    ref = (tmp / "local.csv").read_bytes()
    thr = {}
    if not a.skip_dask:
        t0 = time.perf_counter()
        ex = DaskExecutor(None)
        with ex:
            t_imp = _warm(ex)
            t_start = time.perf_counter() - t0
            t_emb, _ = _batch(ex, N, a.duration, tmp / "emb.csv")
        print(f"  embedded cluster start-up {t_start:.2f} s, of which importing strongarm on the workers {t_imp:.2f} s")
        rows.append(("embedded LocalCluster, run", t_emb, ex.workers))
        rows.append(("embedded LocalCluster, with start-up", t_emb + t_start, ex.workers))
        assert (tmp / "emb.csv").read_bytes() == ref, "embedded cluster table differs from the local one"
        for n in (1, 2):
            srv = Servers(n)
            try:
                with DaskExecutor(srv.address) as ex:
                    _warm(ex)
                    t, _ = _batch(ex, N, a.duration, tmp / f"sched{n}.csv")
            finally:
                srv.stop()
                print(f"  (servers' logs for {n} worker(s): {srv.logs})")
            assert (tmp / f"sched{n}.csv").read_bytes() == ref, "scheduler table differs from the local one"
            thr[n] = N / t / n
            if n == 2:
                rows.append(("separate scheduler, 2 workers", t, 2))
    print(f"  {'executor':<40} {'wall s':>8} {'workers':>8} {'vs local':>9} {'ovh/task ms':>12} {'ovh/sample ms':>14}")
    for name, t, w in rows:
        ovh = t - t_local
        print(f"  {name:<40} {t:8.2f} {w:8d} {t / t_local:8.2f}x {1e3 * ovh / tasks:12.1f} {1e3 * ovh / N:14.3f}")
    print(f"  ({tasks} tasks; every table equal byte for byte to the local one)")
    if thr:
        eff = thr[2] / thr[1]
        print(f"scaling: throughput per worker {thr[1]:.1f} samples/s (1 worker), {thr[2]:.1f} samples/s "
              f"(2 workers): efficiency {100 * eff:.0f} %")
        per_task = max(0.0, (rows[-1][1] - t_local) / tasks)
        big, W = 1_000_000, 50
        from strongarm.sim.batch import chunk_size

        ntask = -(-big // chunk_size(big, a.duration, 1e-3))
        proj = big / (thr[1] * W * eff) + per_task * ntask / W
        print(f"projection (not a measurement): 1,000,000 people x {a.duration:g} s on {W} workers like this "
              f"host's at {100 * eff:.0f} % efficiency: about {proj:.0f} s ({proj / 60:.1f} min), "
              f"{ntask} tasks")


def _rss_mb():
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _child_real(n, out):
    from strongarm.executors import SerialExecutor

    # chunk fixed at CHUNK_MAX, the size every batch of N >= 16,000 uses (smaller N get smaller chunks,
    # whose models and series take less memory): what is left to grow with N is the streaming
    from strongarm.sim.batch import CHUNK_MAX

    _batch(SerialExecutor(), n, 0.02, out, chunk=CHUNK_MAX)
    print(f"{_rss_mb():.1f}")


def _child_pipeline(n, out):
    import numpy as np

    from strongarm.executors import SerialExecutor
    from strongarm.sim import batch as B

    chunk = 250
    names = ["y_e_peak", "y_e_final", "f_eh_peak", "f_eh_final", "growth_rate_per_s", "bounded",
             "steady_ratio_f_en_f_eh"]

    def task(job, a, b, threads):
        rng = np.random.default_rng(a)
        return {"p": np.arange(a, b, dtype=float)}, {k: rng.standard_normal(b - a) for k in names}

    acc, w = B._Accumulator(False), B._TableWriter(Path(out))
    bounds = B.chunk_bounds(n, chunk)
    for (a, b), (p, c) in zip(bounds, SerialExecutor().imap(task, [(a, b, 1) for a, b in bounds], shared={})):
        w.write(a, p, c)
        acc.add(p, c)
    w.finish()
    acc.growth.stats(), acc.ratio.stats()
    acc.close()
    print(f"{_rss_mb():.1f}")


def _child_million(n, out):
    from strongarm.executors import SerialExecutor
    from strongarm.sim.batch import CHUNK_MAX

    t = time.perf_counter()
    _batch(SerialExecutor(), n, MILLION_DURATION, out, chunk=CHUNK_MAX, spreads=MILLION_SPREADS)
    print(f"{_rss_mb():.1f} {time.perf_counter() - t:.1f}")


#: The 1,000,000-sample batch spreads a delay only (one model per chunk: the build of every
#: sample's model, about 2-4 ms, would take an hour of CPU for 10^6 samples on this host).
MILLION_SPREADS = ["human.d1=0.08:0.12"]
MILLION_DURATION = 0.05


def memory_million(a):
    """Peak RSS of a real streamed batch of 10^4, 10^5 and 10^6 samples (fresh process each)."""
    tmp = Path(tempfile.mkdtemp(prefix="strongarm-mem1e6-"))
    print(f"peak resident memory of a real streamed batch (-o), Gadi system, {' '.join(MILLION_SPREADS)}, "
          f"{MILLION_DURATION:g} s at 1 kHz, serial executor, chunks of CHUNK_MAX; a fresh process per N")
    print(f"  before: {_load()}")
    base = None
    for n in a.million_sizes:
        r = subprocess.run([sys.executable, __file__, "--_child", "million", str(n), str(tmp / f"{n}.csv")],
                           env=_env(), capture_output=True, text=True, check=True)
        rss, wall = (float(v) for v in r.stdout.strip().splitlines()[-1].split())
        rows = sum(1 for _ in (tmp / f"{n}.csv").open()) - 1
        base = rss if base is None else base
        print(f"  N={n:>9,d}: peak RSS {rss:7.1f} MB ({rss / base:5.2f}x the first N's)   wall {wall:7.1f} s   "
              f"{rows:,d} rows streamed")
        (tmp / f"{n}.csv").unlink()
    print(f"  after: {_load()}")


def memory(a):
    tmp = Path(tempfile.mkdtemp(prefix="strongarm-mem-"))
    print("peak resident memory (ru_maxrss of a fresh process), streamed to -o, serial executor")
    for kind, ns in (("real batch, 0.02 s runs", a.memory_real), ("pipeline, synthetic chunks", a.memory_pipe)):
        line = []
        for n in ns:
            r = subprocess.run([sys.executable, __file__, "--_child", kind.split()[0], str(n), str(tmp / f"{n}.csv")],
                               env=_env(), capture_output=True, text=True, check=True)
            line.append(f"N={n:.0e}: {float(r.stdout.strip().splitlines()[-1]):.1f} MB")
        print(f"  {kind:<28} " + "   ".join(line))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--skip-dask", action="store_true")
    ap.add_argument("--memory", action="store_true", help="only the peak-memory figures")
    ap.add_argument("--memory-real", type=int, nargs="*", default=[500, 2000, 8000])
    ap.add_argument("--memory-pipe", type=int, nargs="*", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--kernel", action="store_true",
                    help="only the batch kernel against the previous per-sample path (baseline) and the target")
    ap.add_argument("--cpu-only", action="store_true", help="with --kernel: only the CPU time per sample")
    ap.add_argument("--baseline-samples", type=int, default=2000,
                    help="samples the baseline runs (its figure is extrapolated to --samples)")
    ap.add_argument("--memory-1e6", action="store_true",
                    help="only the peak memory of real streamed batches of 1e4, 1e5 and 1e6 samples")
    ap.add_argument("--million-sizes", type=int, nargs="*", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--_child", nargs=3, help=argparse.SUPPRESS)
    a = ap.parse_args()
    sys.path.insert(0, SRC)
    if a._child:
        kind, n, out = a._child
        {"real": _child_real, "million": _child_million, "pipeline": _child_pipeline}[kind.rstrip(",")](int(n), out)
        return
    if a.kernel:
        kernel_speed(a)
    elif a.memory_1e6:
        memory_million(a)
    elif a.memory:
        memory(a)
    else:
        speed(a)


if __name__ == "__main__":
    main()
