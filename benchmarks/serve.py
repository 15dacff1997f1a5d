"""Benchmark: the web designer, slider event to repainted panels, measured in the browser.

Starts ``strongarm serve`` (its own process, 127.0.0.1, stopped by PID), opens the page in
Debian's chromium with Playwright, and drags a slider with the mouse in N small steps, always
the same way (every value new: no answer can come from a cache).  For each event the page
records ``performance.now()`` when the request leaves, when each part of the reply to that
very request arrives and when it has been drawn (``window.__sa.perf``); the script prints the
median and p95 of those latencies per part (the verdict badges, poles and amplification first,
then the small-gain panel, the delay badge, the simulation) and for all cheap panels, and for the
two-delay map from the release of a key (first drawing: curves and stable set; then the
spectral grid).  The script waits for each reply on a page hook (``__sa.onPainted``), polling
nothing; ``--wait raf`` waits as earlier runs did, by Playwright's ``wait_for_function``, which
evaluates its predicate in every animation frame.  The machine's load (``uptime``) is printed
with the figures, and so is the CPU time per event of the server and of each chromium process,
and the time each panel takes to compute in one process (what the server's processes do, without
the browser and the pipes; load inflates it less).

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

from _procs import pct, processes, server_group, tree

ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def latencies(pg, op, table="painted", start="sent"):
    """``table[op][id] - start[op][id]`` (ms) for every request ``id`` in both."""
    return pg.evaluate("""([op, table, start]) => { const P = window.__sa.perf, out = [];
        const T = ((table === "painted" ? P.painted : P[table]) || {})[op] || {}, S0 = (P[start] || {})[op] || {};
        for (const id in T) if (S0[id] !== undefined) out.push(T[id] - S0[id]);
        return out; }""", [op, table, start])


def part_latencies(pg, part, table="parts"):
    """Event -> the cheap reply's part ``part`` drawn (ms); ``table="arrived"``: its message handled."""
    return pg.evaluate("""([part, table]) => { const P = window.__sa.perf, out = [], T = (P[table] || {})[part] || {};
        for (const id in T) if (P.sent.cheap[id] !== undefined) out.push(T[id] - P.sent.cheap[id]);
        return out; }""", [part, table])


def process_cpu(server_pid):
    """CPU seconds so far of the server and its children, of each kind of chromium process and of
    the harness (this script and Playwright's driver, which a person's mouse does not need), from
    /proc (Linux): ``{group: s}``, summed over the live processes of each group."""
    import os

    procs = processes()
    server = tree(procs, server_pid)  # side processes, fork server, children
    out: dict = {}
    for pid, (t, _, name, cmd) in procs.items():
        if pid in server:
            g = "server: " + server_group(pid, server_pid, name)
        elif "chromium" in cmd:
            g = "chromium " + (cmd.split("--type=")[1].split()[0] if "--type=" in cmd else "browser")
        elif pid == os.getpid() or ("playwright" in cmd and "run-driver" in cmd):
            g = "harness (this script, Playwright's driver)"
        else:
            continue
        out[g] = out.get(g, 0.0) + t
    return out


def load():
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip().split("load average:")[-1].strip()


#: How long the script waits for one reply before it stops with the page's state (ms).
WAIT_MS = 120_000

#: The page's state when a reply does not come: what was sent, what arrived and was drawn last.
STATE = """() => { const S = window.__sa, last = (t) => Object.fromEntries(Object.entries(t || {}).map(
        ([k, v]) => [k, Object.keys(v).slice(-3)]));
    return { latest: S.latest, inflight: S.inflight, frame: S.frame, toDraw: S.toDraw,
             cur: S.cur && { id: S.cur.id, parts: [...S.cur.parts] }, cheapId: S.cheapId,
             errors: Object.fromEntries(Object.entries(S.errors).map(([k, e]) => [k, e && e.text])),
             sent: last(S.perf.sent), arrived: last(S.perf.arrived), painted: last(S.perf.painted),
             hidden: document.hidden, ws: S.ws && S.ws.readyState }; }"""


class NoReply(RuntimeError):
    """A reply was not painted within :data:`WAIT_MS`: the message holds the page's state."""


def _no_reply(pg, what, exc):
    import json

    try:
        state = json.dumps(pg.evaluate(STATE))
    except Exception as e:  # noqa: BLE001 - the page itself may be gone
        state = f"(no state: {e})"
    errors = "; ".join(getattr(pg, "_sa_errors", [])) or "none"
    return NoReply(f"{what}: no reply painted in {WAIT_MS / 1e3:.0f} s ({exc}); page state {state}; "
                   f"JavaScript errors: {errors}")


def wait_painted(pg, op):
    try:
        pg.wait_for_function("""(op) => { const S = window.__sa; const id = S && S.latest[op];
            return id && S.perf.painted[op] && S.perf.painted[op][id]; }""", arg=op, timeout=WAIT_MS)
    except Exception as e:  # noqa: BLE001 - Playwright's timeout: say what the page was doing
        raise _no_reply(pg, f"wait_painted({op!r})", e) from None


#: The page's side of :func:`arm`: ``__sa.__arm(op)`` makes the promise (also called by
#: :func:`wait_armed` with ``rearm``, in the same round trip as the wait).
ARM = """(op) => { const S = window.__sa; S.__arm = S.__arm || ((op) => { S.__before = S.latest[op];
        S.__painted = new Promise((resolve) => { S.onPainted = (o, id) => { if (o === op && id === S.latest[op]) {
            S.onPainted = null; resolve(); } }; }); });
    S.__arm(op); }"""


def arm(pg, op):
    """Before an event: a promise in the page that resolves when the reply to the newest ``op``
    request sent from now on has been painted (the page calls ``__sa.onPainted``), so that waiting
    for it polls nothing.  Playwright's ``wait_for_function`` polls in every animation frame: a
    frame the page would not otherwise make, on the cores the page and the server share."""
    pg.evaluate(ARM, op)


def wait_armed(pg, op, timeout_ms=None, rearm=False):
    """After an event: wait for the promise of :func:`arm` (at once when the event sent nothing); a
    reply that is never painted (an error) fails after ``timeout_ms`` (:data:`WAIT_MS`), as
    :func:`wait_painted` does, with the page's state.  ``rearm``: then :func:`arm` for the next
    event, in the same round trip (one call to the page per event besides the mouse's: each costs
    the harness and Playwright's driver CPU on the cores the page and the server share)."""
    ms = WAIT_MS if timeout_ms is None else timeout_ms
    try:
        pg.evaluate("""async ([op, ms, rearm]) => { const S = window.__sa;
            const wait = () => { if (S.latest[op] === S.__before) { S.onPainted = null; return; }
                const P = S.perf.painted[op]; if (P && P[S.latest[op]]) { S.onPainted = null; return; }
                let timer;
                const late = new Promise((_, no) => { timer = setTimeout(() => no(new Error(`no ${op} reply painted in ${ms} ms`)), ms); });
                return Promise.race([S.__painted, late]).finally(() => clearTimeout(timer)); };
            await wait();
            if (rearm) S.__arm(op); }""", [op, ms, rearm])
    except Exception as e:  # noqa: BLE001
        raise _no_reply(pg, f"wait_armed({op!r})", e) from None


#: ``--drive page``: the drag of ``--drive mouse`` (positions from 10 % to 90 % of the track in
#: ``n`` equal steps, ``i0`` the first), made by the page itself: each step sets the slider's
#: position and fires its ``input`` event, as the browser does for a mouse move, and the next
#: step starts in a task after the frame that painted the reply (``setTimeout``: the new value's
#: frame is the next one, as after a mouse move).  No round trip to Playwright per event: its
#: driver and this script cost the page's two cores about 12 ms of CPU per event, which a
#: person's mouse does not.
DRIVE = """async ([key, i0, n, from, ms]) => {
    const S = window.__sa, el = document.querySelector(`.slider[data-key="${key}"] input[type=range]`);
    const top = +el.max, span = 0.8;
    for (let i = i0; i <= n; i++) {
        const before = S.latest.cheap;
        let timer;
        const painted = new Promise((resolve, no) => {
            S.onPainted = (o, id) => { if (o === "cheap" && id === S.latest.cheap) { S.onPainted = null; resolve(); } };
            timer = setTimeout(() => no(new Error(`no cheap reply painted in ${ms} ms`)), ms); });
        el.value = String(Math.round(top * (from + (n ? span * i / n : 0))));
        el.dispatchEvent(new Event("input", { bubbles: true }));
        if (S.latest.cheap !== before) await painted;
        S.onPainted = null; clearTimeout(timer);
        await new Promise((r) => setTimeout(r, 0));
    }
}"""


def in_process(config, key, values):
    """Per panel, the time (ms) each part of a cheap reply takes to compute in one process, the
    work of the server's processes without the browser, the pipes and the other processes'
    share of the cores: ``{part: [ms per value]}`` (``map`` is the map's first drawing)."""
    from strongarm.config import load_config
    from strongarm.serve import panels

    out: dict = {}
    for v in values:
        cfg = load_config(config, [(key, float(v))])
        for gen in (panels.cheap_parts(cfg, with_sim=False, delay=lambda: None), panels.side_parts(cfg)):
            t = time.perf_counter()
            for part, _ in gen:
                now = time.perf_counter()
                out.setdefault(part, []).append((now - t) * 1e3)
                t = now
        t = time.perf_counter()
        coarse = []  # the time of the first drawing's data (curves and stable set), before the grid
        panels.delay_map(cfg, n=4, curve_points=200, progress=lambda *_: coarse.append(time.perf_counter()))
        out.setdefault("map", []).append((coarse[0] - t) * 1e3)
    return out


def main():
    global WAIT_MS
    ap = argparse.ArgumentParser()
    ap.add_argument("--events", type=int, default=200)
    ap.add_argument("--config", default="gadi2013")
    ap.add_argument("--key", default="controller.KA")
    ap.add_argument("--maps", type=int, default=10, help="releases timed for the delay map")
    ap.add_argument("--in-process", type=int, default=40, help="values timed in one process, per panel")
    ap.add_argument("--drive", choices=("mouse", "page"), default="mouse",
                    help="who moves the slider: Playwright's mouse, one round trip per event (the harness's "
                         "CPU shares the cores), or the page's own loop of input events (DRIVE)")
    ap.add_argument("--timeout", type=float, default=WAIT_MS / 1e3,
                    help="seconds to wait for one reply before stopping with the page's state")
    ap.add_argument("--wait", choices=("hook", "raf"), default="hook",
                    help="how the script waits for each reply: the page's onPainted hook (no polling), or "
                         "Playwright's wait_for_function, which polls in every animation frame (the baseline "
                         "harness of earlier runs)")
    a = ap.parse_args()
    WAIT_MS = a.timeout * 1e3
    load0 = load()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from strongarm.config import get_path, load_config

        x = float(get_path(load_config(a.config).raw, a.key))
        values = [x * (0.5 + 1.5 * i / max(1, a.in_process)) for i in range(a.in_process + 2)]
        local = in_process(a.config, a.key, values[:2])  # warm (imports, caches of unchanged blocks)
        local = in_process(a.config, a.key, values[2:])
        load_local = load()
    srv = subprocess.Popen([sys.executable, "-m", "strongarm.cli", "serve", a.config, "--port", "0"],
                           stdout=subprocess.PIPE, text=True)
    url = srv.stdout.readline().strip()
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            pg = b.new_page(viewport={"width": 1400, "height": 1100})
            pg._sa_errors = []  # the page's JavaScript errors, printed with the figures (none expected)
            pg.on("pageerror", lambda e: pg._sa_errors.append(f"uncaught: {e}"))
            pg.on("console", lambda m: m.type == "error" and pg._sa_errors.append(f"console: {m.text}"))
            pg.goto(url)
            wait_painted(pg, "cheap")
            for op in ("map", "locus", "intervals", "analysis"):  # the page as it stays (and no core busy)
                if pg.evaluate("(op) => window.__sa.latest[op] > 0", op):
                    wait_painted(pg, op)
            slider = pg.locator(f'.slider[data-key="{a.key}"] input[type=range]')
            slider.scroll_into_view_if_needed()
            box = slider.bounding_box()
            y = box["y"] + box["height"] / 2
            x0 = box["x"] + 0.1 * box["width"]
            if a.drive == "mouse":
                # a drag: the button held down, one small move at a time, always rightwards (input
                # events only, as a person dragging a slider makes them); wait for each reply before
                # the next move, so each latency is one event's
                pg.mouse.move(x0, y)
                pg.mouse.down()
            else:  # the same positions, set by the page's own loop (see DRIVE)
                pg.evaluate(DRIVE, [a.key, 0, 0, 0.1, WAIT_MS])
            wait_painted(pg, "cheap")
            pg.evaluate("() => { const P = window.__sa.perf; P.painted.cheap = {}; P.parts = {}; }")
            cdp = pg.context.new_cdp_session(pg)
            cdp.send("Performance.enable")
            m0 = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
            c0 = process_cpu(srv.pid)
            if a.drive == "page":
                try:
                    pg.evaluate(DRIVE, [a.key, 1, a.events, 0.1, WAIT_MS])
                except Exception as e:  # noqa: BLE001
                    raise _no_reply(pg, "the page's drag", e) from None
            if a.drive == "mouse" and a.wait == "hook" and a.events:
                arm(pg, "cheap")
            for i in range(a.events if a.drive == "mouse" else 0):
                x0 += 0.8 * box["width"] / a.events
                if a.wait == "hook":  # the next event's promise made in the same call as this wait
                    pg.mouse.move(x0, y)
                    wait_armed(pg, "cheap", rearm=i + 1 < a.events)
                else:
                    pg.mouse.move(x0, y)
                    wait_painted(pg, "cheap")
            m1 = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
            moved = pg.evaluate("() => Object.keys(window.__sa.perf.painted.cheap || {}).length")
            if moved < a.events // 2:  # the mouse missed the slider (or the page sent nothing): no figures
                raise NoReply(f"only {moved} of {a.events} events were answered: did the drag move the slider?")
            c1 = process_cpu(srv.pid)
            procs = {k: 1e3 * (v - c0.get(k, 0.0)) / a.events for k, v in c1.items()}
            browser = {k: 1e3 * (m1[k] - m0[k]) / a.events for k in ("TaskDuration", "ScriptDuration", "LayoutDuration",
                                                                      "RecalcStyleDuration") if k in m1}
            cheap = latencies(pg, "cheap")
            parts = {k: part_latencies(pg, k) for k in ("stability", "small_gain", "delay", "simulation", "sampled")}
            arrived = {k: part_latencies(pg, k, "arrived") for k in ("stability", "small_gain", "delay", "simulation",
                                                                     "sampled", "final")}
            if a.drive == "mouse":
                pg.mouse.up()
            else:
                slider.dispatch_event("change")
            wait_painted(pg, "cheap")
            slider.focus()
            maps, coarse, maps_from_request = [], [], []
            for i in range(a.maps):
                pg.evaluate("() => { const P = window.__sa.perf; P.painted.map = {}; if (P.coarse) P.coarse.map = {}; }")
                pg.keyboard.press("ArrowRight")
                wait_painted(pg, "map")
                maps += latencies(pg, "map", "painted", "released")
                coarse += latencies(pg, "map", "coarse", "released")
                if not maps:  # a page without these stamps (an older designer): from the request
                    maps_from_request += latencies(pg, "map")
            errors = list(pg._sa_errors)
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
    def row(name, xs):
        if xs:
            print(f"{name:44s}{statistics.median(xs):10.1f}{pct(xs, 0.95):10.1f}{len(xs):6d}")
    print(f"designer latency, {a.config}, slider {a.key} (ms; measured in the browser; "
          f"{'moved by the mouse, waiting by ' + a.wait if a.drive == 'mouse' else 'moved by the page itself'}); "
          f"load average {load0} before, {load()} after")
    print(f"{'':44s}{'median':>10s}{'p95':>10s}{'n':>6s}")
    names = {"stability": "verdicts, poles, amplification", "small_gain": "small-gain badge and bound",
             "delay": "delay-margin badge", "simulation": "simulation", "sampled": "sampled-loop badge"}
    for k, xs in parts.items():
        if xs:
            row(f"  event -> {names[k]}", xs)
    row("cheap panels, all (event -> repainted)", cheap)
    if cheap:  # the latencies come in frames (60 Hz): where the tail lies
        two = 2 * 1000.0 / 60
        print("  event -> all cheap panels, percentiles 50 / 80 / 90 / 95 / 99: "
              + " / ".join(f"{pct(cheap, q):.1f}" for q in (0.5, 0.8, 0.9, 0.95, 0.99))
              + f"; within two frames ({two:.1f} ms) {sum(x <= two for x in cheap) / len(cheap):.0%}, within 50 ms "
              f"{sum(x < 50 for x in cheap) / len(cheap):.0%}")
    print("  event -> each part's message handled by the page (median / p95 ms): " + ", ".join(
        f"{k} {statistics.median(v):.1f} / {pct(v, 0.95):.1f}" for k, v in arrived.items() if v))
    row("delay map: release -> curves + stable set", coarse)
    row("delay map: release -> + spectral grid", maps)
    row("delay map: request -> repainted", maps_from_request)
    print("  the page's main thread per event (ms; Chrome's Performance metrics): "
          + ", ".join(f"{k.replace('Duration', '').lower()} {v:.1f}" for k, v in browser.items()))
    print("  CPU per event of each process group (ms; /proc, during the drag; on 2 cores the sum bounds the latency "
          "from below at half of it): " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(procs.items()) if v >= 0.05)
          + f"; server (all its processes) {sum(v for k, v in procs.items() if k.startswith('server')):.1f}; "
          f"sum {sum(procs.values()):.1f}")
    print(f"  JavaScript errors in the page: {'; '.join(errors) if errors else 'none'}")
    print(f"baseline: one `strongarm analyze --json` process per change: {statistics.median(base):.1f} ms median "
          f"({len(base)} runs)")
    print(f"in one process (ms; {a.in_process} values of {a.key}; load average {load_local} after):")
    local_names = {"stability": "verdicts, poles, amplification", "small_gain": "small-gain condition and curves",
                   "delay": "delay study (side process)", "simulation": "simulation (side process)",
                   "final": "final object", "map": "delay map: curves + stable set"}
    for k, xs in local.items():
        row(f"  {local_names.get(k, k)}", xs)
    first = parts["stability"] or cheap
    print(f"targets: cheap p95 < 50 ms: first paint {'met' if pct(first, 0.95) < 50 else 'NOT met'}, "
          f"all cheap panels {'met' if pct(cheap, 0.95) < 50 else 'NOT met'}; delay map p95 < 300 ms: "
          f"{'met' if coarse and pct(coarse, 0.95) < 300 else 'NOT met'} (first drawing), "
          f"{'met' if maps and pct(maps, 0.95) < 300 else 'NOT met'} (with the grid)")


if __name__ == "__main__":
    main()
