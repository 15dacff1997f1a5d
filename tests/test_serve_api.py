"""The web designer's server (``strongarm serve``): HTTP and WebSocket API.

Every number a panel shows must be what the CLI prints for the same
parameters, so each test here asks the server and runs ``strongarm ... --json``
in-process with the same ``--set`` overrides, and compares.
"""

import contextlib
import io
import json
import math
import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

import warnings  # noqa: E402

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    from fastapi.testclient import TestClient  # noqa: E402
from starlette.websockets import WebSocketDisconnect  # noqa: E402

from strongarm.cli import main  # noqa: E402
from strongarm.errors import StrongarmError  # noqa: E402
from strongarm.serve.app import create_app  # noqa: E402

ORIGIN = {"origin": "http://testserver:80"}


def cli_json(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(list(argv))
    assert rc == 0
    return json.loads(out.getvalue())


def cli_error(*argv):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(list(argv))
    assert rc == 2
    line = err.getvalue().strip()
    assert line.startswith("strongarm: error: ")
    return line[len("strongarm: error: "):]


def sets(params):
    out = []
    for k, v in params.items():
        out += ["--set", f"{k}={v!r}"]
    return out


@pytest.fixture(scope="module")
def part2_client(tmp_path_factory):
    root = tmp_path_factory.mktemp("serve_root")
    with TestClient(create_app("kazerooni_part2", root=root)) as c:
        c.root = root
        yield c


@pytest.fixture(scope="module")
def gadi_client(tmp_path_factory):
    with TestClient(create_app("gadi2013", root=tmp_path_factory.mktemp("serve_gadi"))) as c:
        yield c


def ask(ws, msg):
    """Send one request and return the final reply to it (progress messages skipped; the parts of
    a cheap reply merged, in ``parts`` the order they came in)."""
    ws.send_json(msg)
    data, parts = {}, []
    while True:
        r = ws.receive_json()
        if r.get("id") != msg["id"] or r.get("progress"):
            continue
        if r.get("part") and r["ok"]:
            parts.append(r["part"])
            data |= r["data"]
            if r["part"] != "final":
                continue
            return dict(r, data=data, parts=parts)
        return r


EXAMPLES = Path(__file__).resolve().parents[1] / "src/strongarm/examples"


def without_gain(name, folder):
    """A copy of an example config without its ``[analysis] gain`` (what the cheap path leaves out)."""
    text = (EXAMPLES / f"{name}.toml").read_text()
    out = folder / f"{name}_nogain.toml"
    out.write_text("\n".join(line for line in text.splitlines() if not line.startswith("gain =")) + "\n")
    return str(out)


def same_but_source(a, b):
    """Two ``analyze --json`` objects equal but for the config they name."""
    return {k: v for k, v in a.items() if k != "config"} == {k: v for k, v in b.items() if k != "config"}


def cheap_equals_cli(served, cli):
    """The cheap reply's final object is ``cli`` (``analyze --json`` without the gain intervals)
    but for the config it names and, with two delays, the stable square of independent delays:
    None, its note saying it was not mapped in the quick pass (the ``analysis`` op maps it)."""
    from strongarm.analysis.delay_study import UNEQUAL_SKIPPED

    served, cli = dict(served), dict(cli)
    if cli.get("delay") is not None and len(cli["delay"]["delays"]) == 2:
        d = served["delay"] = dict(served["delay"])
        assert d.pop("unequal_delays") is None and d.pop("unequal_delays_note") == UNEQUAL_SKIPPED, d
        cli["delay"] = {k: v for k, v in cli["delay"].items() if k not in ("unequal_delays", "unequal_delays_note")}
    return same_but_source(served, cli)


def test_init_lists_every_model_parameter_with_its_domain(part2_client):
    r = part2_client.get("/api/init")
    assert r.status_code == 200
    init = r.json()
    keys = {t["key"] for t in init["tunables"]}
    assert {"compensator.Kh", "compensator.tau", "human.I_m1", "extender.actuator.omega_e"} <= keys
    kh = next(t for t in init["tunables"] if t["key"] == "compensator.Kh")
    assert kh["value"] == 15.0 and kh["min"] < 15.0 < kh["max"] and kh["domain"][0] == 0.0
    assert init["gain"] == "compensator.Kh"
    assert "NaN" not in r.text and "Infinity" not in r.text


def test_page_and_vendored_plot_library_are_served_offline(part2_client):
    page = part2_client.get("/")
    assert page.status_code == 200 and "<script src=\"/static/app.js\">" in page.text
    assert part2_client.get("/static/canvases.js").status_code == 200  # the locus and the map
    assert "http" not in page.text.split("<body>")[0].replace('href="data:,"', "")  # no CDN
    lib = part2_client.get("/static/vendor/uPlot.iife.min.js")
    assert lib.status_code == 200 and "uPlot" in lib.text
    lic = part2_client.get("/static/vendor/uPlot.LICENSE")
    assert lic.status_code == 200 and "MIT" in lic.text


@pytest.mark.parametrize("params,rate", [({"compensator.Kh": 40.0}, None), ({"compensator.Kh": 130.0}, None),
                                         ({"compensator.Kh": 20.0, "compensator.tau": 0.05}, 500.0)])
def test_cheap_verdicts_equal_the_cli_json(part2_client, params, rate, tmp_path):
    with part2_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 1, "op": "cheap", "params": params, "rate_hz": rate})
        full = ask(ws, {"id": 2, "op": "analysis", "params": params, "rate_hz": rate})
    assert r["ok"] and full["ok"], (r, full)
    assert r["parts"][-1] == "final" and sorted(r["parts"]) == sorted(["stability", "small_gain", "simulation", "final"]
                                                                       + (["sampled"] if rate else []))
    rate_arg = ["--rate", str(rate)] if rate else []
    # the cheap path: analyze without the [analysis] gain intervals; on release, analyze in full
    nogain = cli_json("analyze", without_gain("kazerooni_part2", tmp_path), *sets(params), "--json", "--no-variants",
                      *rate_arg)
    assert cheap_equals_cli(r["data"]["analysis"], nogain)
    assert full["data"]["analysis"] == cli_json("analyze", "kazerooni_part2", *sets(params), "--json", "--no-variants",
                                                *rate_arg)
    # the plotted small-gain sides are the analysis' own: the worst ratio is on the curves
    b = r["data"]["bound"]
    ratio = np.array([l / h for l, h in zip(b["lhs"], b["rhs"]) if l is not None and h])
    assert ratio.max() <= r["data"]["analysis"]["small_gain"]["worst_ratio"] * (1 + 1e-9)


def test_cheap_on_the_fad_with_delays_and_a_rate_equals_the_cli(gadi_client, tmp_path):
    params = {"human.d1": 0.05, "human.d2": 0.04, "controller.KA": 100.0}
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 7, "op": "cheap", "params": params, "rate_hz": 1000.0})
    assert r["ok"], r
    assert r["parts"][-1] == "final"  # the others as each is computed (here or in the side process)
    assert sorted(r["parts"]) == sorted(["stability", "small_gain", "delay", "simulation", "sampled", "final"])
    cli = cli_json("analyze", without_gain("gadi2013", tmp_path), *sets(params), "--json", "--no-variants",
                   "--rate", "1000")
    assert cheap_equals_cli(r["data"]["analysis"], cli)
    assert r["data"]["analysis"]["delay"]["critical_delay_s"] is not None
    sim = r["data"]["simulation"]
    assert len(sim["t"]) <= 1500 and set(sim["signals"]) >= {"f_eh", "y_e"}


def test_the_square_of_independent_delays_comes_with_the_analysis_on_release(gadi_client):
    """The slider path leaves out the stable square of independent delays (two thirds of the delay
    study); the ``analysis`` op, which the page sends on release, has it: the CLI's numbers."""
    params = {"controller.KA": 100.0}
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        quick = ask(ws, {"id": 1, "op": "cheap", "params": params})
        full = ask(ws, {"id": 2, "op": "analysis", "params": params})
    assert quick["ok"] and full["ok"], (quick, full)
    cli = cli_json("analyze", "gadi2013", *sets(params), "--json", "--no-variants")
    sq = cli["delay"]["unequal_delays"]
    assert sq is not None and sq["stable_square_s"] > 0
    assert full["data"]["analysis"]["delay"]["unequal_delays"] == sq
    assert quick["data"]["analysis"]["delay"]["unequal_delays"] is None
    # what the badge shows in both: the equal-delay margin, the same
    assert quick["data"]["analysis"]["delay"]["critical_delay_s"] == cli["delay"]["critical_delay_s"]


def test_simulation_panel_is_the_cli_run(gadi_client):
    params = {"controller.KA": 90.0, "human.d1": 0.02}
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 9, "op": "cheap", "params": params})
    assert r["ok"], r
    sim = r["data"]["simulation"]
    cli = cli_json("simulate", "gadi2013", *sets(params), "--json")
    for k in ("bounded", "verdict", "growth_rate_per_s", "rightmost_root"):
        assert sim["summary"][k] == cli[k], k
    # the drawn samples are the run's own: the end of the record and the peak of f_eh agree
    assert sim["t"][-1] == pytest.approx(cli["duration_s"])
    peak = max(abs(v) for v in sim["signals"]["f_eh"])
    assert peak <= abs(cli["signals"]["f_eh"]["peak"]) * (1 + 1e-12)


def test_intervals_equal_analyze_gain(part2_client):
    params = {"compensator.tau": 0.12}
    with part2_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 3, "op": "intervals", "params": params, "key": "compensator.Kh",
                     "keys": ["human.gamma", "compensator.Kh"]})
    assert r["ok"], r
    for key in ("compensator.Kh", "human.gamma"):
        cli = cli_json("analyze", "kazerooni_part2", *sets(params), "--gain", key, "--json", "--no-variants")
        assert r["data"][key]["exact"] == cli["exact"]["interval"]
        assert r["data"][key]["small_gain"] == cli["small_gain"]["interval"]


def test_intervals_stream_key_by_key_moved_key_first(part2_client):
    with part2_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        ws.send_json({"id": 4, "op": "intervals", "params": {}, "key": "compensator.tau",
                      "keys": ["compensator.Kh", "human.phi", "compensator.tau"]})
        first = ws.receive_json()
        assert first["progress"] == [1, 3] and list(first["partial"]) == ["compensator.tau"]
        seen = set(first["partial"])
        while True:
            m = ws.receive_json()
            if not m.get("progress"):
                break
            seen |= set(m["partial"])
        assert m["ok"] and set(m["data"]) == seen == {"compensator.Kh", "human.phi", "compensator.tau"}


def test_locus_points_are_the_poles_the_cli_reports(part2_client):
    with part2_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 5, "op": "locus", "params": {}, "key": "compensator.Kh", "lo": 10.0, "hi": 90.0,
                     "points": 3, "scale": "linear"})
    assert r["ok"], r
    assert r["data"]["values"] == [10.0, 50.0, 90.0]
    cli = cli_json("analyze", "kazerooni_part2", "--set", "compensator.Kh=50.0", "--json", "--no-variants")
    order = lambda z: (round(z.real, 6), round(z.imag, 6))  # noqa: E731
    got = sorted((complex(*z) for z in r["data"]["roots"][1]), key=order)
    want = sorted((complex(*z) for z in cli["poles"]), key=order)
    assert len(got) == len(want)
    assert max(abs(a - b) for a, b in zip(got, want)) < 1e-9 * max(1, max(map(abs, want)))


def test_delay_map_shading_agrees_with_the_cli_at_its_grid_points(gadi_client):
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 6, "op": "map", "params": {}, "points": 8})
    assert r["ok"], r
    g = r["data"]["grid"]
    assert len(g["d1_s"]) == 8 and len(g["stable"]) == 8 and len(r["data"]["curves"]) > 0
    for i, j in [(1, 1), (3, 5), (6, 2), (7, 7)]:
        d1, d2 = g["d1_s"][i], g["d2_s"][j]
        cli = cli_json("analyze", "gadi2013", "--set", f"human.d1={d1!r}", "--set", f"human.d2={d2!r}", "--json",
                       "--no-variants")
        assert g["stable"][i][j] == cli["stable"], (d1, d2)


def test_a_bad_value_gets_the_cli_message_on_its_field(part2_client):
    with part2_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 8, "op": "cheap", "params": {"compensator.tau": -0.5}})
    assert not r["ok"]
    assert r["error"]["field"] == "compensator.tau"
    assert r["error"]["text"] == cli_error("analyze", "kazerooni_part2", "--set", "compensator.tau=-0.5")


@pytest.mark.parametrize("msg,field", [
    ({"id": 1, "op": "eval", "params": {}}, "op"),
    ({"id": 1, "op": "cheap", "params": {"compensator.Kh": "import os"}}, "compensator.Kh"),
    ({"id": 1, "op": "cheap", "params": {"no.such.key": 1.0}}, "no.such.key"),
    ({"id": 1, "op": "cheap", "params": {}, "extra": 1}, "extra"),
    ({"id": 1, "op": "locus", "params": {}, "key": "compensator.Kh", "lo": 1.0, "hi": 2.0, "points": 100000}, "locus.points"),
    ({"id": 1, "op": "map", "params": {}, "points": 100000}, "map.points"),
    ({"id": 1, "op": "map", "params": {}, "curve_points": 100000}, "map.curve_points"),
    ({"id": 1, "op": "cheap", "params": {}, "rate_hz": -3.0}, "--rate"),
    ({"id": 1, "op": "intervals", "params": {}, "keys": ["runtime.u_max"]}, "runtime.u_max"),
])
def test_bad_messages_are_refused_naming_the_field(part2_client, gadi_client, msg, field):
    client = gadi_client if msg["op"] == "map" else part2_client
    with client.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, msg)
    assert r["ok"] is False and r["error"]["field"] == field, r


def test_simulation_cost_is_bounded(tmp_path):
    cfg = tmp_path / "long.toml"
    text = Path(__file__).resolve().parents[1].joinpath("src/strongarm/examples/gadi2013.toml").read_text()
    cfg.write_text(text.replace("duration = 10.0", "duration = 500.0"))
    with TestClient(create_app(str(cfg), root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 1, "op": "cheap", "params": {}})
    assert r["ok"] and "simulation" not in r["data"]
    assert r["data"]["simulation_error"].startswith("simulation.duration:")


@pytest.mark.parametrize("origin", [None, "http://evil.example:80", "http://testserver:81"])
def test_websocket_from_another_origin_is_refused(part2_client, origin):
    headers = {} if origin is None else {"origin": origin}
    with pytest.raises(WebSocketDisconnect):
        with part2_client.websocket_connect("/ws", headers=headers) as ws:
            ws.receive_json()


def test_newer_heavy_request_cancels_the_older(gadi_client):
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        ws.send_json({"id": 10, "op": "map", "params": {}, "points": 60})
        ws.send_json({"id": 11, "op": "map", "params": {"controller.KA": 90.0}, "points": 8})
        replies = {}
        while 11 not in replies:
            m = ws.receive_json()
            replies[m["id"]] = m
    assert replies[11]["ok"]
    if 10 in replies:  # cancelled, unless it finished first
        assert replies[10].get("cancelled") or replies[10]["ok"]


def test_queued_cheap_requests_are_superseded_by_the_newest(part2_client):
    with part2_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        for i in range(1, 9):
            ws.send_json({"id": i, "op": "cheap", "params": {"compensator.Kh": 10.0 + i}})
        ids = []
        while not ids or ids[-1] != 8:
            m = ws.receive_json()
            assert m["ok"]
            ids.append(m["id"])
    assert ids == sorted(ids) and len(ids) <= 8 and ids[-1] == 8


def test_save_writes_a_new_config_that_analyze_takes(part2_client):
    params = {"compensator.Kh": 33.0, "compensator.tau": 0.2}
    r = part2_client.post("/api/save", json={"params": params, "path": "mine.toml"})
    assert r.status_code == 200 and r.json()["ok"], r.text
    saved = part2_client.root / "mine.toml"
    text = saved.read_text()
    assert text.startswith("# Saved by the strongarm designer")
    assert "--set compensator.Kh=33.0" in text
    a = cli_json("analyze", str(saved), "--json", "--no-variants")
    b = cli_json("analyze", "kazerooni_part2", *sets(params), "--json", "--no-variants")
    assert a["poles"] == b["poles"] and a["small_gain"] == b["small_gain"]
    # never overwritten without confirmation; confirmed, it is
    again = part2_client.post("/api/save", json={"params": {"compensator.Kh": 34.0}, "path": "mine.toml"})
    assert again.status_code == 409 and saved.read_text() == text
    ok = part2_client.post("/api/save", json={"params": {"compensator.Kh": 34.0}, "path": "mine.toml", "overwrite": True})
    assert ok.status_code == 200 and "Kh = 34.0" in saved.read_text()


@pytest.mark.parametrize("path,field", [("../escape.toml", "path"), ("/tmp/abs.toml", "path"), ("x.txt", "path"),
                                        ("nodir/x.toml", "path")])
def test_save_refuses_paths_outside_its_folder_and_non_toml(part2_client, path, field):
    r = part2_client.post("/api/save", json={"params": {}, "path": path})
    assert r.status_code == 422 and r.json()["error"]["field"] == field
    assert not Path("/tmp/abs.toml").exists()


def test_save_refuses_a_bad_value_like_the_cli(part2_client):
    r = part2_client.post("/api/save", json={"params": {"compensator.tau": -1.0}, "path": "bad.toml"})
    assert r.status_code == 422
    assert r.json()["error"]["text"] == cli_error("analyze", "kazerooni_part2", "--set", "compensator.tau=-1.0")
    assert not (part2_client.root / "bad.toml").exists()


def test_cli_line_reproduces_the_design(part2_client):
    r = part2_client.get("/api/cli", params={"params": json.dumps({"compensator.Kh": 20.0, "compensator.tau": 0.1}),
                                             "rate_hz": 800})
    assert r.json()["line"] == "strongarm analyze kazerooni_part2 --set compensator.Kh=20.0 --rate 800.0"


def _start(args, cwd):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen([sys.executable, "-m", "strongarm.cli", "serve", *args], cwd=cwd, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env)
    url = p.stdout.readline().strip()
    return p, url


def test_serve_command_prints_its_url_first_and_stops_by_pid(tmp_path):
    p, url = _start(["gadi2013", "--port", "0"], tmp_path)
    try:
        assert url.startswith("http://127.0.0.1:") and url.endswith("/"), url
        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(url + "api/init", timeout=10) as r:
                    init = json.loads(r.read())
                break
            except OSError:
                assert time.monotonic() < deadline
                time.sleep(0.2)
        assert init["source"] == "gadi2013"
    finally:
        p.terminate()
        p.wait(30)
    assert p.stderr.read() == ""


def test_serve_bad_input_exits_2_with_one_line(tmp_path):
    for args in (["no_such_example"], ["--port", "70000"], ["gadi2013", "--set", "controller.KA=3"]):
        r = subprocess.run([sys.executable, "-m", "strongarm.cli", "serve", *args], cwd=tmp_path,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("strongarm: error: ")


def test_host_other_than_loopback_warns():
    from strongarm.serve.cli import host_warning

    assert host_warning("127.0.0.1") is None and host_warning("localhost") is None
    assert "other machines" in host_warning("0.0.0.0")


def test_accepted_connections_have_nagle_off():
    """The listening socket gives asyncio's transports (uvicorn's) TCP_NODELAY: with Nagle on, a
    small reply sent just after a large one waited for the page's delayed ACK (40 ms on Linux)."""
    import asyncio
    import socket

    from strongarm.serve.cli import listen_socket

    sock = listen_socket("127.0.0.1", 0)
    assert sock.proto == socket.IPPROTO_TCP
    port = sock.getsockname()[1]
    seen = []

    class Report(asyncio.Protocol):
        def connection_made(self, transport):
            s = transport.get_extra_info("socket")
            seen.append(s.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY))
            transport.close()

    async def go():
        server = await asyncio.get_running_loop().create_server(Report, sock=sock)
        async with server:
            _, w = await asyncio.open_connection("127.0.0.1", port)
            for _ in range(200):
                if seen:
                    break
                await asyncio.sleep(0.01)
            w.close()

    asyncio.run(go())
    assert seen and seen[0] != 0


def test_limits_are_finite_and_positive():
    from strongarm.serve.panels import LIMITS

    assert all(math.isfinite(v) and v > 0 for v in LIMITS.values())


def test_design_panel_runs_strongarm_design_with_progress(tmp_path):
    opts = ["--tune", "compensator.Kh=1:200", "--samples", "4"]
    with TestClient(create_app("kazerooni_part2", "constrained", root=tmp_path)) as c, \
            c.websocket_connect("/ws", headers=ORIGIN) as ws:
        ws.send_json({"id": 1, "op": "design", "params": {"compensator.tau": 0.12}, "options": opts})
        progress = 0
        while True:
            m = ws.receive_json()
            if m.get("progress"):
                progress += 1
                continue
            break
    assert m["ok"], m
    cli = cli_json("design", "kazerooni_part2", "--variant", "constrained", "--set", "compensator.tau=0.12", *opts,
                   "--json")
    assert m["data"]["design"] == cli["design"] and m["data"]["objective"] == cli["objective"]
    assert [r["margin"] for r in m["data"]["requirements"]] == [r["margin"] for r in cli["requirements"]]
    assert progress >= 1


@pytest.mark.parametrize("opts,field", [(["-o", "x.toml"], "design"), (["--people", "p.csv"], "design"),
                                        (["--tune", "compensator.Kh=1:200", "--samples", "1000"], "--samples"),
                                        (["--tune", "nope=1:2"], "--tune nope")])
def test_design_panel_refuses_file_options_and_bad_requests(tmp_path, opts, field):
    with TestClient(create_app("kazerooni_part2", "constrained", root=tmp_path)) as c, \
            c.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 1, "op": "design", "params": {}, "options": opts})
    assert r["ok"] is False and r["error"]["field"] == field, r
    assert not (tmp_path / "x.toml").exists()


def test_cheap_parts_come_verdicts_first_and_each_is_the_final_objects(gadi_client):
    params = {"controller.KA": 120.0, "human.d1": 0.03}
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        ws.send_json({"id": 1, "op": "cheap", "params": params})
        msgs = []
        while not msgs or msgs[-1].get("part") != "final":
            msgs.append(ws.receive_json())
    assert all(m["ok"] and m["id"] == 1 for m in msgs)
    parts = [m["part"] for m in msgs]
    assert sorted(parts) == sorted(["stability", "small_gain", "delay", "simulation", "final"])
    assert parts.index("stability") < parts.index("small_gain")  # computed one after the other here
    final = msgs[-1]["data"]["analysis"]
    from strongarm.serve.panels import PART_KEYS

    for m in msgs[:-1]:
        if m["part"] in PART_KEYS:
            assert m["data"]["analysis"] == {k: final[k] for k in PART_KEYS[m["part"]]}, m["part"]
    # the intervals of [analysis] gain are not in the cheap path (the analysis op brings them)
    assert final["exact"]["interval"] is None and final["small_gain"]["interval"] is None
    # curves thinned for drawing: at most LIMITS['plot_points'] samples, the grid's peak kept
    from strongarm.analysis.small_gain import small_gain
    from strongarm.config import build_system, load_config

    sg = small_gain(build_system(load_config("gadi2013", list(params.items()))))
    bound = msgs[parts.index("small_gain")]["data"]["bound"]
    assert len(bound["x"]) <= 500 < len(sg.omega)
    assert max(v for v in bound["lhs"] if v is not None) == float(np.nanmax(sg.lhs))
    assert min(v for v in bound["rhs"] if v is not None) == float(np.nanmin(sg.rhs))


def test_delay_map_sends_curves_and_stable_set_before_the_grid(gadi_client):
    from strongarm.analysis import delay_study
    from strongarm.config import build_system, load_config

    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        ws.send_json({"id": 1, "op": "map", "params": {"controller.KA": 110.0}, "points": 8, "curve_points": 100})
        first = ws.receive_json()
        last = ws.receive_json()
    assert first["progress"] == [1, 2] and "grid" not in first["partial"] and last["ok"] and "grid" in last["data"]
    coarse = first["partial"]
    m = delay_study.delay_map(build_system(load_config("gadi2013", [("controller.KA", 110.0)])), points=100)
    assert coarse["d1_max"] == m.d1_max and coarse["d2_max"] == m.d2_max and len(coarse["curves"]) == len(m.curves)
    assert coarse["region"]["stable"] == [list(t) for t in m.region.stable_intervals()]
    # the spectral grid agrees with the stable set except where it says so (next to a curve)
    g = last["data"]["grid"]
    differs = {tuple(p) for p in g["differs"]}
    assert len(differs) <= 4
    for i in range(8):
        for j in range(8):
            shade = bool(m.region.stable_at(g["d1_s"][i], g["d2_s"][j]))
            assert (shade == g["stable"][i][j]) != ((i, j) in differs)


def test_the_same_values_get_the_same_reply_and_a_new_rate_a_new_one(part2_client):
    params = {"compensator.Kh": 27.5}
    with part2_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        a = ask(ws, {"id": 1, "op": "cheap", "params": params})
        b = ask(ws, {"id": 2, "op": "cheap", "params": dict(params)})
        c = ask(ws, {"id": 3, "op": "cheap", "params": params, "rate_hz": 400.0})
        d = ask(ws, {"id": 4, "op": "cheap", "params": {"compensator.Kh": 27.5000001}})
    assert (a["id"], b["id"], c["id"], d["id"]) == (1, 2, 3, 4)
    assert b["data"] == a["data"] and sorted(b["parts"]) == sorted(a["parts"])
    assert "sampled" in c["parts"] and c["data"]["analysis"]["sampled"]["rate_hz"] == 400.0
    assert a["data"]["analysis"]["sampled"] is None
    assert d["data"]["analysis"]["poles"] != a["data"]["analysis"]["poles"]


def test_a_sequence_of_slider_moves_gets_the_cli_numbers_each_time(gadi_client, tmp_path, monkeypatch):
    """The fast path's memos (roots by coefficients, compiled responses, replies by values) never
    carry one design's numbers into another's: after each move, there and back, the served
    objects are ``analyze --json`` of the values on screen, computed without any memo."""
    from strongarm import _poly
    from strongarm.analysis import _freqgrid
    from strongarm.analysis.small_gain import small_gain
    from strongarm.config import build_system, load_config

    nogain = without_gain("gadi2013", tmp_path)
    moves = [{"controller.KA": 100.0}, {"controller.KA": 140.0}, {"controller.KA": 100.0},
             {"controller.KA": 100.5}, {"controller.KA": 100.5, "human.d1": 0.02},
             {"controller.KA": 150.0, "human.d1": 0.02}, {"human.d1": 0.02}, {}]
    served = []
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        for i, params in enumerate(moves):
            r = ask(ws, {"id": i + 1, "op": "cheap", "params": params})
            assert r["ok"] and r["id"] == i + 1, r
            served.append(r["data"])
    monkeypatch.setattr(_freqgrid, "_roots", lambda c: _poly.roots(c, polish=0))  # the CLI's numbers, unmemoised
    for params, data in zip(moves, served):
        cli = cli_json("analyze", nogain, *sets(params), "--json", "--no-variants")
        assert cheap_equals_cli(data["analysis"], cli), params
        sg = small_gain(build_system(load_config("gadi2013", list(params.items()))))
        assert max(v for v in data["bound"]["lhs"] if v is not None) == float(np.nanmax(sg.lhs))
    assert served[0] == served[2]  # the same values, the same reply
    assert served[3]["analysis"]["poles"] != served[0]["analysis"]["poles"]


def test_a_bad_rate_is_refused_before_any_part_of_its_request(gadi_client):
    """The request is checked whole before any work starts: a bad rate gets the designer's error
    on the CLI's field and no part at all (the delay study and the run, which start with the
    request, never start), and the next request gets its whole reply."""
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        ws.send_json({"id": 1, "op": "cheap", "params": {"controller.KA": 110.0}, "rate_hz": -5.0})
        bad = ws.receive_json()
        good = ask(ws, {"id": 2, "op": "cheap", "params": {"controller.KA": 111.0}})
    assert bad["id"] == 1 and bad["ok"] is False and bad["error"]["field"] == "--rate", bad
    assert "got -5" in bad["error"]["message"], bad
    assert good["ok"] and good["id"] == 2 and "simulation" in good["parts"], good


def test_a_request_that_fails_before_its_verdicts_leaves_the_next_one_answered(gadi_client, monkeypatch):
    """The run starts with the request and waits for the verdicts' reference root only when it is
    done: a request whose verdicts fail (injected here, after its side parts have started) still
    lets its run end, nothing of it follows its error, and the next request gets its whole reply."""
    from strongarm.serve import panels

    real, calls = panels.cheap_parts, []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise StrongarmError("injected failure of the verdicts")
        return real(*args, **kwargs)

    monkeypatch.setattr(panels, "cheap_parts", failing)
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        ws.send_json({"id": 1, "op": "cheap", "params": {"controller.KA": 110.5}})
        first = []  # request 1's messages up to its error (a side part may come before it)
        while not first or first[-1].get("ok"):
            first.append(ws.receive_json())
        good = ask(ws, {"id": 2, "op": "cheap", "params": {"controller.KA": 111.5}})
        late = []  # nothing more of request 1 after its error (its run went on meanwhile)
        ws.send_json({"id": 3, "op": "cheap", "params": {"controller.KA": 112.5}})
        while not late or late[-1].get("part") != "final":
            late.append(ws.receive_json())
    bad = first[-1]
    assert len(calls) >= 2, calls
    assert bad["id"] == 1 and bad["ok"] is False and "injected" in bad["error"]["message"], bad
    assert all(m["id"] == 1 and m.get("part") in ("delay", "simulation") for m in first[:-1]), first
    assert good["ok"] and good["id"] == 2 and "simulation" in good["parts"], good
    assert {m["id"] for m in late} == {3}


def test_a_reflex_delays_error_is_on_its_slider_with_the_clis_text(gadi_client):
    """The analyses name a human model's delay ``d1``; the CLI and the page name the config key
    that sets it, ``human.d1``, so the message lands on that slider."""
    text = cli_error("analyze", "gadi2013", "--set", "human.d1=1e9")
    assert text.startswith("human.d1: ") and "implausibly long" in text
    with gadi_client.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 1, "op": "cheap", "params": {"human.d1": 1e9}})
    assert r["ok"] is False and r["error"]["field"] == "human.d1" and r["error"]["text"] == text, r
