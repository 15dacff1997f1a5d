"""Batches on Dask: a real scheduler and two workers (separate processes on 127.0.0.1), and the
embedded LocalCluster; the tables equal the local one byte for byte, also when a worker is killed
mid-run.  Every server is started here and stopped by its PID.  Nothing here asserts a time."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")
psutil = pytest.importorskip("psutil")

from daskcluster import cluster as dask_cluster  # noqa: E402
from daskcluster import env as _env  # noqa: E402
from daskcluster import free_port as _free_port  # noqa: E402
from daskcluster import SRC  # noqa: E402
from daskcluster import cli as _cli  # noqa: E402
from daskcluster import start_worker, stop  # noqa: E402

PY = sys.executable

# 15 tasks of 8 samples (chunk_size for 120 samples), a few seconds of work on 2 cores
BATCH = ["simulate", "gadi2013", "--set", "human.d1=0.12", "--set", "human.d2=0.1", "--samples", "120",
         "--spread", "human.K=30%", "--spread", "human.d1=0.08:0.12", "--duration", "1.5", "--seed", "11"]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``dask scheduler`` and two single-threaded ``dask worker`` processes (no nanny: a killed
    worker stays dead) on 127.0.0.1; yields (address, [worker Popen])."""
    with dask_cluster(tmp_path_factory.mktemp("dask")) as c:
        yield c


def _api_table(args, path: Path, executor) -> bytes:
    """The table of the CLI arguments ``args`` written by run_batch (the CLI's call) on ``executor``."""
    from strongarm.config import load_example
    from strongarm.sim.batch import run_batch

    opt = {k: v for k, v in zip(args[2::2], args[3::2])}
    sets = [v for k, v in zip(args[2::2], args[3::2]) if k == "--set"]
    spreads = [v for k, v in zip(args[2::2], args[3::2]) if k == "--spread"]
    cfg = load_example(args[1], sets=sets)
    run_batch(cfg, int(opt["--samples"]), spreads, seed=int(opt["--seed"]), duration=float(opt["--duration"]),
              executor=executor, out=path)
    return path.read_bytes()


@pytest.fixture(scope="module")
def local_table(tmp_path_factory):
    """The reference table, from this process's serial executor."""
    from strongarm.executors import SerialExecutor

    t = _api_table(BATCH, tmp_path_factory.mktemp("local") / "batch.csv", SerialExecutor())
    assert t.count(b"\n") == 121
    return t


def _run_and_kill(args, out: Path, victims):
    """Start the batch, wait until its first rows are streamed (its other tasks are then in flight),
    SIGKILL one worker by PID; return (CompletedProcess-like, killed_mid_run)."""
    part = out.with_name(out.name + ".part")
    p = subprocess.Popen([PY, "-m", "strongarm.cli", *args, "-o", str(out)], env=_env(),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed_mid_run = False
    try:
        while p.poll() is None:
            if part.exists() and part.read_bytes().count(b"\n") >= 2:
                pids = victims(p)
                if pids:
                    os.kill(pids[0], signal.SIGKILL)
                    killed_mid_run = p.poll() is None
                    break
            time.sleep(0.05)
        so, se = p.communicate(timeout=600)
    finally:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
    return p.returncode, so, se, killed_mid_run


def test_scheduler_batch_equals_local(cluster, local_table, tmp_path):
    """In this process, through the same executor the CLI makes from --scheduler."""
    from strongarm.executors import make_executor

    addr, _ = cluster
    with make_executor(addr) as ex:
        assert (ex.name, ex.workers) == (addr, 2)
        assert _api_table(BATCH, tmp_path / "b.csv", ex) == local_table


def test_scheduler_from_environment(cluster, monkeypatch):
    from strongarm.executors import make_executor

    addr, _ = cluster
    monkeypatch.setenv("STRONGARM_SCHEDULER", addr)
    with make_executor(None, tasks=5) as ex:
        assert ex.name == addr
    with make_executor("serial") as ex:  # --scheduler wins over the environment
        assert ex.name == "serial"


def test_scheduler_sweeps_equal_local(cluster, tmp_path):
    """`delays --sweep` through --scheduler writes the local file; a --maps sweep gives the same maps."""
    import numpy as np

    from strongarm.analysis import delay_study as DS
    from strongarm.config import load_example
    from strongarm.executors import SerialExecutor, make_executor

    addr, _ = cluster
    files = {}
    for name in ("serial", addr):
        files[name] = tmp_path / f"{len(files)}.csv"
        r = _cli(["delays", "gadi2013", "--sweep", "controller.KA=50:200:9", "-o", str(files[name]), "--scheduler", name])
        assert r.returncode == 0, r.stderr
    assert files["serial"].read_bytes() == files[addr].read_bytes()
    assert files["serial"].read_text().count("\n") == 10
    cfg = load_example("gadi2013")
    vals = np.linspace(60, 200, 5)
    with make_executor(addr) as ex:
        far = DS.sweep_maps(cfg, "controller.KA", vals, 1.0, 0.5, 100, executor=ex)
    near = DS.sweep_maps(cfg, "controller.KA", vals, 1.0, 0.5, 100, executor=SerialExecutor())
    assert len(far.maps) == 5 and sum(len(m.curves) for m in near.maps) > 0
    for a, b in zip(far.maps, near.maps):
        assert np.array_equal(a.rows(), b.rows())
        assert a.notes == b.notes


def test_scheduler_worker_killed_mid_run_table_complete(cluster, local_table, tmp_path):
    """Runs last in this module: it leaves the scheduler with one worker."""
    addr, workers = cluster
    out = tmp_path / "batch.csv"
    rc, so, se, mid = _run_and_kill(BATCH + ["--scheduler", addr], out, lambda p: [workers[0].pid])
    assert rc == 0, se
    assert mid, "the worker was killed after the batch had finished: the test did not test a failure"
    assert workers[0].wait(timeout=60) == -signal.SIGKILL
    # every sample exactly once, in order, with the local values
    assert f"ran on                   {addr} (2 worker(s)" in so
    assert out.read_bytes() == local_table
    assert not out.with_name(out.name + ".part").exists()


def _spawned_workers(p):
    """The embedded cluster's worker processes: children of the CLI started by multiprocessing spawn."""
    try:
        kids = psutil.Process(p.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    return [k.pid for k in kids if "spawn_main" in " ".join(k.cmdline()) and "resource_tracker" not in " ".join(k.cmdline())]


def test_embedded_cluster_is_the_default_and_survives_a_killed_worker(local_table, tmp_path):
    out = tmp_path / "batch.csv"
    rc, so, se, mid = _run_and_kill(BATCH, out, _spawned_workers)  # no --scheduler, no STRONGARM_SCHEDULER
    assert rc == 0, se
    assert "ran on                   cluster (" in so
    assert mid, "the worker was killed after the batch had finished: the test did not test a failure"
    assert out.read_bytes() == local_table


def test_shared_inputs_survive_the_death_of_the_only_worker_holding_them(tmp_path):
    """The inputs common to every task live on one worker at first.  Kill that worker once a
    second one has joined: the tasks still to run need the inputs again, and the scheduler must
    recompute them (scattered data would be lost, and every remaining task cancelled)."""
    import operator

    from distributed import Client

    from strongarm.executors import DaskExecutor

    shared = {f"k{i}": i * i for i in range(40)}
    with dask_cluster(tmp_path, workers=1) as (addr, (w0,)):
        ex = DaskExecutor(addr)
        extra = None
        try:
            it = ex.imap(operator.getitem, [(f"k{i}",) for i in range(40)], shared=shared, window=2)
            got = [next(it)]
            extra = start_worker(addr, tmp_path, "w1")
            with Client(addr, timeout=60, set_as_default=False) as c:
                c.wait_for_workers(2, timeout=300)
                holders = {w for ws in c.who_has().values() for w in ws}
                assert len(holders) == 1  # only w0 has run anything yet
            os.kill(w0.pid, signal.SIGKILL)
            assert w0.wait(timeout=60) == -signal.SIGKILL
            got += list(it)
        finally:
            ex.close()
            if extra is not None:
                stop([extra])
    assert got == [i * i for i in range(40)]


def test_scheduler_errors(tmp_path, monkeypatch):
    from strongarm.errors import ConfigError
    from strongarm.executors import DaskExecutor, make_executor

    port = _free_port()  # nothing listens there
    with pytest.raises(ConfigError, match=r"^--scheduler: cannot reach the Dask scheduler at tcp://127.0.0.1"):
        DaskExecutor(f"tcp://127.0.0.1:{port}", timeout_s=1.0)
    with pytest.raises(ConfigError, match=r"^--scheduler: expected tcp://HOST:PORT, 'cluster'"):
        make_executor("http://x:1")
    monkeypatch.setenv("STRONGARM_SCHEDULER", "bogus")
    with pytest.raises(ConfigError, match=r"^STRONGARM_SCHEDULER: expected tcp://HOST:PORT"):
        make_executor(None)
    r = _cli(["simulate", "gadi2013", "--samples", "24", "--spread", "human.K=30%", "--scheduler", "tcp://x"])
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith("strongarm: error: --scheduler: expected tcp://HOST:PORT"), r.stderr


def test_without_dask_the_local_pool_and_one_note(local_table, tmp_path):
    """``distributed`` made unimportable: the process pool runs the batch and says so once."""
    block = tmp_path / "block"
    block.mkdir()
    (block / "distributed.py").write_text("raise ImportError('blocked for the test')\n")
    out = tmp_path / "batch.csv"
    r = subprocess.run([PY, "-m", "strongarm.cli", *BATCH, "-o", str(out)],
                       env=_env(PYTHONPATH=f"{block}{os.pathsep}{SRC}"), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (r.stdout + r.stderr).count("dask extra is not installed") == 1  # once, in the summary
    assert "ran on                   local (" in r.stdout
    assert out.read_bytes() == local_table


@pytest.mark.skipif("MALLOC_TRIM_THRESHOLD_" in os.environ, reason="set in this environment: every process inherits it")
def test_embedded_cluster_workers_keep_the_default_malloc_thresholds():
    """Dask gives its workers MALLOC_TRIM_THRESHOLD_=65536 (each large array a fresh mmap: chunks
    about 30 % slower); the embedded cluster's workers go without it, also once restarted."""
    from strongarm.executors import DaskExecutor

    with DaskExecutor(None, 1) as ex:
        got = ex.client.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_")
        assert len(got) == 1 and list(got.values()) == [None]
        assert list(ex.client.run(os.environ.get, "OMP_NUM_THREADS").values()) == ["1"]  # Dask's other settings stay
        ex.client.restart()
        got = ex.client.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_")
        assert len(got) == 1 and list(got.values()) == [None]
