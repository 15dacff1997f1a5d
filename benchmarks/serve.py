"""Benchmark: the web designer, slider event to repainted panels, measured in the browser.

Starts ``strongarm serve`` (its own process, 127.0.0.1, stopped by PID), opens the page in
Debian's chromium with Playwright, and drags a slider with the mouse in N small steps.  For each
event the page records ``performance.now()`` when the request leaves and when the reply for
that very request has been drawn (``window.__sa.perf``); the script prints the median and p95
of those latencies for the cheap panels (verdicts, bound, amplification, one simulation), and
for the two-delay map after a release.

Baseline, side by side: what a user does without the designer, one
``strongarm analyze CONFIG --set ... --json`` process per change (median wall time).

Targets (issue 10): p95 under 50 ms for the cheap panels, the delay map under 300 ms after
release, on 2 cores.

    python benchmarks/serve.py [--events 200] [--config gadi2013] [--key controller.KA]
"""

import argparse
import statistics
import subprocess
import sys
import time

from playwright.sync_api import sync_playwright

ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def latencies(pg, op):
    return pg.evaluate("""(op) => { const P = window.__sa.perf, out = [];
        for (const id in (P.painted[op] || {})) if (P.sent[op][id] !== undefined) out.push(P.painted[op][id] - P.sent[op][id]);
        return out; }""", op)


def wait_painted(pg, op):
    pg.wait_for_function("""(op) => { const S = window.__sa; const id = S && S.latest[op];
        return id && S.perf.painted[op] && S.perf.painted[op][id]; }""", arg=op, timeout=600_000)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--events", type=int, default=200)
    ap.add_argument("--config", default="gadi2013")
    ap.add_argument("--key", default="controller.KA")
    ap.add_argument("--maps", type=int, default=10, help="releases timed for the delay map")
    a = ap.parse_args()
    srv = subprocess.Popen([sys.executable, "-m", "strongarm.cli", "serve", a.config, "--port", "0"],
                           stdout=subprocess.PIPE, text=True)
    url = srv.stdout.readline().strip()
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            pg = b.new_page(viewport={"width": 1400, "height": 1100})
            pg.goto(url)
            wait_painted(pg, "cheap")
            slider = pg.locator(f'.slider[data-key="{a.key}"] input[type=range]')
            box = slider.bounding_box()
            y = box["y"] + box["height"] / 2
            x0 = box["x"] + 0.5 * box["width"]
            # a drag: the button held down, one small move at a time (input events only, as a person
            # dragging a slider makes them); wait for each reply before the next move, so each
            # latency is one event's
            pg.mouse.move(x0, y)
            pg.mouse.down()
            pg.evaluate("() => { window.__sa.perf.painted.cheap = {}; }")
            for i in range(a.events):
                step = 1 if (i // 20) % 2 == 0 else -1
                x0 += step * box["width"] / 400
                pg.mouse.move(x0, y)
                wait_painted(pg, "cheap")
            pg.mouse.up()
            wait_painted(pg, "cheap")
            cheap = latencies(pg, "cheap")
            slider.focus()
            maps = []
            for i in range(a.maps):
                pg.evaluate("() => { window.__sa.perf.painted.map = {}; }")
                pg.keyboard.press("ArrowRight")
                wait_painted(pg, "map")
                maps += latencies(pg, "map")
            b.close()
    finally:
        srv.terminate()
        srv.wait(30)
    # baseline: one CLI process per change
    base = []
    for v in (100.0, 110.0, 120.0, 130.0, 140.0):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "strongarm.cli", "analyze", a.config, "--set", f"{a.key}={v}", "--json",
                        "--no-variants"], capture_output=True, check=True)
        base.append((time.perf_counter() - t) * 1e3)
    print(f"designer latency, {a.config}, slider {a.key} (ms; measured in the browser)")
    print(f"{'':38s}{'median':>10s}{'p95':>10s}{'n':>6s}   baseline: one `strongarm analyze --json` per change")
    print(f"{'cheap panels (event -> repainted)':38s}{statistics.median(cheap):10.1f}{pct(cheap, 0.95):10.1f}{len(cheap):6d}"
          f"   {statistics.median(base):8.1f} ms median ({len(base)} runs)")
    if maps:
        print(f"{'delay map (release -> repainted)':38s}{statistics.median(maps):10.1f}{pct(maps, 0.95):10.1f}{len(maps):6d}")
    print(f"targets: cheap p95 < 50 ms: {'met' if pct(cheap, 0.95) < 50 else 'NOT met'}; "
          f"map < 300 ms: {'met' if maps and pct(maps, 0.95) < 300 else 'NOT met'}")


if __name__ == "__main__":
    main()
