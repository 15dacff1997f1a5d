"""A real Dask cluster for the tests: ``dask scheduler`` and single-threaded ``dask worker``
processes (no nanny: a killed worker stays dead) on 127.0.0.1, stopped by their PIDs."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")
DASK = str(Path(sys.executable).with_name("dask"))


def env(**extra) -> dict:
    """The environment of a subprocess that imports this checkout's strongarm."""
    e = dict(os.environ, PYTHONPATH=SRC, OPENBLAS_NUM_THREADS="1")
    e.pop("STRONGARM_SCHEDULER", None)
    e.update(extra)
    return e


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(procs) -> None:
    """SIGTERM each process still running, then SIGKILL any that has not ended within 30 s."""
    for p in procs:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()


def start_worker(addr: str, log: Path, name: str) -> subprocess.Popen:
    """One single-threaded ``dask worker`` without a nanny (the caller stops it by PID)."""
    return subprocess.Popen([DASK, "worker", addr, "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1",
                             "--no-dashboard", "--name", name],
                            env=env(), stdout=(log / f"{name}.log").open("w"), stderr=subprocess.STDOUT)


@contextlib.contextmanager
def cluster(log: Path, workers: int = 2):
    """Yield ``(address, [worker Popen])`` once every worker has joined; stop all on exit."""
    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                      env=env(), stdout=(log / "s.log").open("w"), stderr=subprocess.STDOUT))
        ws = []
        for i in range(workers):
            w = start_worker(addr, log, f"w{i}")
            procs.append(w)
            ws.append(w)
        from distributed import Client

        with Client(addr, timeout=120, set_as_default=False) as c:
            c.wait_for_workers(workers, timeout=300)
        yield addr, ws
    finally:
        stop(procs[::-1])


def cli(args, **kw) -> subprocess.CompletedProcess:
    """``python -m strongarm.cli ARGS`` in a subprocess with :func:`env`."""
    return subprocess.run([sys.executable, "-m", "strongarm.cli", *args], env=env(), capture_output=True, text=True,
                          timeout=600, **kw)
