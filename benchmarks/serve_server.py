"""Benchmark: the designer's server alone, slider value to the last part of its reply.

Starts ``strongarm serve`` (its own process, 127.0.0.1, stopped by PID) and sends ``--requests``
cheap requests over one WebSocket, in sequence, each for a new value of ``--key`` (no answer can
come from the server's cache), waiting for each reply's ``final`` part: what the page waits for
before it draws, without the browser on the cores.  Prints, per request, the median and p95 of
the time to each part, the CPU time of each server process (the side processes name themselves),
and the final part's median over the server's CPU per request: how well its three processes
overlap on the cores.  The host's speed moves every figure, that ratio too (0.7 in slow periods
of this project's shared machines, 1.0 in fast ones): compare trees by runs made alternately.

Baseline, side by side: one ``strongarm analyze CONFIG --set ... --json`` process per change
(median wall time), what a user does without the designer.

    python benchmarks/serve_server.py [--requests 150] [--config gadi2013] [--key controller.KA]
"""

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import time

from _procs import pct, processes, server_group, tree


def cpu_by_process(root: int) -> dict:
    """CPU seconds so far of the server ``root`` and its descendants, by group (:func:`server_group`)."""
    procs = processes()
    out: dict = {}
    for pid in tree(procs, root):
        if pid in procs:
            g = server_group(pid, root, procs[pid][2])
            out[g] = out.get(g, 0.0) + procs[pid][0]
    return out


async def drive(url: str, key: str, x0: float, n: int, warm: int, server_pid: int):
    import websockets

    host = url.split("//")[1].rstrip("/")
    parts: dict = {}
    async with websockets.connect(f"ws://{host}/ws", origin=f"http://{host}", max_size=None) as ws:
        c0 = t_start = None
        for i in range(n + warm):
            if i == warm:
                c0, t_start = cpu_by_process(server_pid), time.perf_counter()
            value = x0 * (0.5 + 1.5 * i / (n + warm))  # every value new
            t0 = time.perf_counter()
            await ws.send(json.dumps({"id": i + 1, "op": "cheap", "params": {key: value}}))
            while True:
                m = json.loads(await ws.recv())
                if m.get("id") != i + 1:
                    continue
                if not m.get("ok"):
                    raise SystemExit(f"request {i + 1} ({key}={value:g}) failed: {m.get('error')}")
                if i >= warm:
                    parts.setdefault(m["part"], []).append((time.perf_counter() - t0) * 1e3)
                if m.get("part") == "final":
                    break
        c1, wall = cpu_by_process(server_pid), time.perf_counter() - t_start
    cpu = {k: 1e3 * (v - c0.get(k, 0.0)) / n for k, v in c1.items() if v - c0.get(k, 0.0) > 0}
    return parts, cpu, wall * 1e3 / n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--requests", type=int, default=150)
    ap.add_argument("--config", default="gadi2013")
    ap.add_argument("--key", default="controller.KA")
    a = ap.parse_args()
    from strongarm.config import get_path, load_config

    x0 = float(get_path(load_config(a.config).raw, a.key))
    srv = subprocess.Popen([sys.executable, "-m", "strongarm.cli", "serve", a.config, "--port", "0"],
                           stdout=subprocess.PIPE, text=True)
    try:
        url = srv.stdout.readline().strip()
        time.sleep(3)  # the fork server and the side processes start
        parts, cpu, wall = asyncio.run(drive(url, a.key, x0, a.requests, 10, srv.pid))
    finally:
        srv.terminate()
        srv.wait(30)
    base = []
    for v in (0.9, 1.0, 1.1):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "strongarm.cli", "analyze", a.config, "--set", f"{a.key}={x0 * v}",
                        "--json", "--no-variants"], capture_output=True, check=True)
        base.append((time.perf_counter() - t) * 1e3)
    load = open("/proc/loadavg").read().split()[:3] if os.path.exists("/proc/loadavg") else "?"
    print(f"designer server alone, {a.config}, {a.requests} cheap requests of {a.key} in sequence "
          f"(ms; load average {' '.join(load)} after)")
    print(f"{'':36s}{'median':>10s}{'p95':>10s}")
    for part, xs in parts.items():
        print(f"  request -> {part:24s}{statistics.median(xs):10.1f}{pct(xs, 0.95):10.1f}")
    total = sum(cpu.values())
    print("  CPU per request (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(cpu.items()))
          + f"; all {total:.1f}; wall per request {wall:.1f}")
    print(f"  final part's median over the server's CPU per request: {statistics.median(parts['final']) / total:.2f} "
          "(the lower, the more its processes overlap)")
    print(f"baseline: one `strongarm analyze --json` process per change: {statistics.median(base):.1f} ms median")


if __name__ == "__main__":
    main()
