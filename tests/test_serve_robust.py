"""The designer's server under what a page should never send, and under several pages at once.

Each message here gets an error naming its field (the socket stays usable), a request costs what
its limits say, one page's work is never stopped by another's, and an answer is always for the
config file as it is on disk now.  Found by a review of the server; each test failed before the fix.
"""

import asyncio
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")
websockets = pytest.importorskip("websockets")

import warnings  # noqa: E402

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    from fastapi.testclient import TestClient  # noqa: E402

import strongarm  # noqa: E402
from strongarm.serve import panels  # noqa: E402
from strongarm.serve.app import create_app  # noqa: E402
from test_serve_api import ORIGIN, EXAMPLES, ask, cli_error, cli_json  # noqa: E402


@pytest.fixture(scope="module")
def part2(tmp_path_factory):
    with TestClient(create_app("kazerooni_part2", root=tmp_path_factory.mktemp("robust"))) as c:
        yield c


def still_answers(ws):
    r = ask(ws, {"id": 99, "op": "cheap", "params": {"compensator.Kh": 16.0}})
    assert r["ok"] and r["parts"][-1] == "final"


@pytest.mark.parametrize("frame,field", [
    (b"\x00\x01binary", "message"),
    ("{not json", "message"),
    ("1" * 5000, "message"),  # an integer longer than Python's JSON reader takes
    ("[" * 5000 + "]" * 5000, "message"),  # nesting deeper than it takes
    (json.dumps({"id": 2 ** 64, "op": "cheap", "params": {"compensator.Kh": -1.0}}), "id"),
    ('{"id": 1, "op": ' + "[" * 300 + '"cheap"' + "]" * 300 + ', "params": {}}', "op"),  # too deep to echo
])
def test_a_malformed_frame_gets_an_error_and_the_socket_goes_on(part2, frame, field):
    with part2.websocket_connect("/ws", headers=ORIGIN) as ws:
        if isinstance(frame, bytes):
            ws.send_bytes(frame)
        else:
            ws.send_text(frame)
        r = ws.receive_json()
        assert r["ok"] is False and r["error"]["field"] == field, r
        assert r["id"] is None or (isinstance(r["id"], int) and r["id"] < 2 ** 53)
        still_answers(ws)


@pytest.mark.parametrize("value", ["abc", True, None])
def test_a_value_that_is_not_a_number_gets_the_cli_message(part2, value):
    with part2.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 3, "op": "cheap", "params": {"compensator.Kh": value}})
    assert r["ok"] is False and r["error"]["field"] == "compensator.Kh"
    if value is not None:  # what the CLI says of the same --set value
        text = "abc" if value == "abc" else "true"
        assert r["error"]["text"] == cli_error("analyze", "kazerooni_part2", "--set", f"compensator.Kh={text}")


def test_the_cli_line_and_saved_header_name_the_variant(tmp_path):
    with TestClient(create_app("kazerooni_part2", "constrained", root=tmp_path)) as c:
        r = c.get("/api/cli", params={"params": json.dumps({"compensator.Kh": 40.0})}).json()
        assert r["line"] == "strongarm analyze kazerooni_part2 --variant constrained --set compensator.Kh=40.0"
        assert c.post("/api/save", json={"params": {"compensator.Kh": 40.0}, "path": "v.toml"},
                      headers=ORIGIN).json()["ok"]
    assert "--variant constrained" in (tmp_path / "v.toml").read_text()


@pytest.mark.parametrize("query,field", [
    ({"params": json.dumps({"compensator.Kh": "abc"})}, "compensator.Kh"),
    ({"params": json.dumps({"compensator.Kh": None})}, "compensator.Kh"),
    ({"params": "{}", "rate_hz": "nan"}, "--rate"),
    ({"params": "{}", "rate_hz": "-5"}, "--rate"),
])
def test_the_cli_line_refuses_bad_values_naming_the_field(part2, query, field):
    r = part2.get("/api/cli", params=query)
    assert r.status_code == 422 and r.json()["error"]["field"] == field


def test_a_nul_in_a_file_name_is_refused(part2):
    r = part2.get("/api/exists", params={"path": "a\0b.toml"})
    assert r.status_code == 422 and r.json()["error"]["field"] == "path"
    r = part2.post("/api/save", json={"params": {}, "path": "a\0b.toml"}, headers=ORIGIN)
    assert r.status_code == 422 and r.json()["error"]["field"] == "path"


def test_zero_points_are_refused_not_taken_for_the_default(part2):
    with part2.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 4, "op": "locus", "params": {}, "key": "compensator.Kh", "lo": 1.0, "hi": 2.0, "points": 0})
    assert r["ok"] is False and r["error"]["field"] == "points"


def test_a_design_rate_beyond_the_limit_is_refused(tmp_path):
    with TestClient(create_app("kazerooni_part2", "constrained", root=tmp_path)) as c, \
            c.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 5, "op": "design", "params": {},
                     "options": ["--tune", "compensator.Kh=1:200", "--rate", "1e12"]})
    assert r["ok"] is False and r["error"]["field"] == "--rate", r


def test_on_loopback_http_answers_only_its_own_host_and_page(tmp_path):
    with TestClient(create_app("kazerooni_part2", root=tmp_path), base_url="http://127.0.0.1:8765") as c:
        assert c.get("/api/init").status_code == 200
        # a page of another site whose name resolves to 127.0.0.1 (DNS rebinding)
        r = c.get("/api/init", headers={"host": "evil.example:8765"})
        assert r.status_code == 403 and r.json()["error"]["field"] == "Host"
        r = c.post("/api/save", json={"params": {}, "path": "x.toml"}, headers={"host": "evil.example:8765"})
        assert r.status_code == 403 and not (tmp_path / "x.toml").exists()
        r = c.post("/api/save", json={"params": {}, "path": "x.toml"}, headers={"origin": "http://evil.example"})
        assert r.status_code == 403 and r.json()["error"]["field"] == "Origin"
        assert not (tmp_path / "x.toml").exists()
        r = c.post("/api/save", json={"params": {}, "path": "x.toml"}, headers={"origin": "http://127.0.0.1:8765"})
        assert r.json()["ok"] and (tmp_path / "x.toml").exists()


def test_one_pages_heavy_task_is_not_cancelled_by_another_page(tmp_path):
    with TestClient(create_app("gadi2013", root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as a:
        a.send_json({"id": 1, "op": "map", "params": {}, "points": 40})
        with c.websocket_connect("/ws", headers=ORIGIN) as b:  # another tab: its own map, then it closes
            b.send_json({"id": 1, "op": "map", "params": {"controller.KA": 90.0}, "points": 8})
        while True:
            r = a.receive_json()
            if not r.get("progress"):
                break
    assert r["ok"] and not r.get("cancelled"), r


def test_an_answer_is_for_the_config_file_as_it_is_now(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text((EXAMPLES / "gadi2013.toml").read_text())
    with TestClient(create_app(str(path), root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as ws:
        first = ask(ws, {"id": 1, "op": "cheap", "params": {"human.K": 4.0}})
        assert first["ok"]
        # the file changes on disk (saved over from the page, or edited): K = 40 there now
        text = path.read_text().replace("K = 4.0 ", "K = 40.0")
        assert "K = 40.0" in text
        path.write_text(text)
        st = path.stat()
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10 ** 9))
        again = ask(ws, {"id": 2, "op": "cheap", "params": {"human.K": 4.0}})
    cli = cli_json("analyze", str(path), "--set", "human.K=4.0", "--json", "--no-variants")
    assert again["ok"]
    assert again["data"]["analysis"]["rightmost_root"] == pytest.approx(cli["rightmost_root"], rel=1e-9)
    assert again["data"]["analysis"]["rightmost_root"] == pytest.approx(first["data"]["analysis"]["rightmost_root"],
                                                                       rel=1e-9)
    assert "human.K=4.0" in again["data"]["analysis"]["overrides"]


def test_many_pages_at_once_are_all_answered(tmp_path):
    """Eight pages each asking at the same moment: every one gets its whole reply (the server's
    threads waiting for the delay study once left none to read it: no reply ever again)."""
    source = str(Path(strongarm.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([source, os.environ.get("PYTHONPATH", "")]))
    srv = subprocess.Popen([sys.executable, "-m", "strongarm.cli", "serve", "gadi2013", "--port", "0"], cwd=tmp_path,
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    try:
        url = srv.stdout.readline().strip()
        host = url.split("//")[1].rstrip("/")

        async def page(i):
            async with websockets.connect(f"ws://{host}/ws", origin=f"http://{host}") as ws:
                await ws.send(json.dumps({"id": 1, "op": "cheap", "params": {"controller.KA": 100.0 + i}}))
                while True:
                    r = json.loads(await ws.recv())
                    if r.get("part") == "final" or not r.get("ok"):
                        return r

        async def all_pages():
            return await asyncio.wait_for(asyncio.gather(*(page(i) for i in range(8))), timeout=600)

        replies = asyncio.run(all_pages())
    finally:
        srv.terminate()  # by its PID
        srv.wait(30)
    assert all(r["ok"] and r["part"] == "final" for r in replies), replies


def test_a_heavy_task_whose_process_dies_is_an_error_not_cancelled(tmp_path):
    import signal
    import time

    with TestClient(create_app("gadi2013", root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as ws:
        bg = c.app.state.background
        ws.send_json({"id": 1, "op": "map", "params": {}, "points": 80})
        for _ in range(6000):  # until its child runs
            running = [p for slot, p in list(bg._procs.items()) if slot.endswith(":map")]
            if running:
                break
            time.sleep(0.01)
        os.kill(running[0].pid, signal.SIGKILL)
        while True:
            r = ws.receive_json()
            if not r.get("progress"):
                break
    assert r["ok"] is False and not r.get("cancelled"), r
    assert "background process stopped" in r["error"]["text"]


@pytest.mark.parametrize("box,field", [((1e4, 1e4), "map.d1_max"), ((-1.0, 0.2), "map.d1_max"),
                                       ((0.2, 0.0), "map.d2_max")])
def test_the_cost_of_a_map_box_is_bounded(tmp_path, box, field):
    """A box the page may ask for is checked, and one so large that its crossing curves would take
    minutes (the library's own bound is 2e7 points) is refused by the designer's smaller bound
    before any curve is traced."""
    with TestClient(create_app("gadi2013", root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as ws:
        t0 = time.perf_counter()
        r = ask(ws, {"id": 1, "op": "map", "params": {}, "points": 8, "d1_max": box[0], "d2_max": box[1]})
        elapsed = time.perf_counter() - t0
        ok = ask(ws, {"id": 2, "op": "map", "params": {}, "points": 8, "d1_max": 1.0, "d2_max": 0.5})
    assert r["ok"] is False and r["error"]["field"] == field, r
    if box[0] > 1:
        assert f"{panels.LIMITS['map_trace_points']:.3g}" in r["error"]["message"], r
        assert elapsed < 60, elapsed  # refused from the estimate, never traced (loose: a loaded machine)
    assert ok["ok"] and ok["data"]["d1_max"] == 1.0 and ok["data"]["curves"], ok


def test_a_design_delay_box_too_large_to_map_is_refused(tmp_path):
    with TestClient(create_app("gadi2013", root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 5, "op": "design", "params": {},
                     "options": ["--tune", "controller.KA=50:150", "--delay-box", "1e4,1e4", "--samples", "1"]})
    from strongarm.design.cli import MAP_POINTS

    assert r["ok"] is False and r["error"]["field"] == "--delay-box", r
    assert f"{min(panels.LIMITS['map_trace_points'], MAP_POINTS):.3g}" in r["error"]["message"], r


def _ws_ok(client, base, origin, host=None) -> bool:
    headers = {"origin": origin} | ({"host": host} if host else {})
    try:
        with client.websocket_connect(base.replace("http://", "ws://") + "/ws", headers=headers) as ws:
            ws.send_json({"id": 1, "op": "cli", "params": {}})
            ws.receive_json()
        return True
    except Exception:  # noqa: BLE001 - refused: closed before accept
        return False


@pytest.mark.parametrize("base,good,bad", [
    # loopback on a port: its address and the loopback names; never another site's name (rebinding)
    ("http://127.0.0.1:8765", [("http://127.0.0.1:8765", None), ("http://localhost:8765", "localhost:8765")],
     [("http://127.0.0.1:8766", None), ("http://evil.example:8765", "evil.example:8765"),
      ("http://127.0.0.1:8765", "evil.example:8765")]),
    # port 80: a browser's origin has no port
    ("http://127.0.0.1", [("http://127.0.0.1", None), ("http://localhost", "localhost")],
     [("http://evil.example", "evil.example"), ("https://127.0.0.1", None)]),
    # beyond loopback (--host): the page's origin is the host it was asked by
    ("http://192.0.2.7:8765", [("http://192.0.2.7:8765", None), ("http://lab-pc.local:8765", "lab-pc.local:8765")],
     [("http://evil.example:8765", "lab-pc.local:8765"), ("http://192.0.2.7:8766", None)]),
])
def test_the_websocket_takes_its_own_page_only_wherever_it_listens(tmp_path, base, good, bad):
    with TestClient(create_app("kazerooni_part2", root=tmp_path), base_url=base) as c:
        assert [_ws_ok(c, base, o, h) for o, h in good] == [True] * len(good)
        assert [_ws_ok(c, base, o, h) for o, h in bad] == [False] * len(bad)


def test_the_cost_of_a_stiff_run_is_bounded_by_its_internal_steps(tmp_path):
    """A stiff model sub-steps RK4 (human.J = 1e-5: 418 steps per output step, 4.2e6 in all, which
    the CLI runs): the designer refuses runs past its own bound on those steps, naming the
    parameter, and its verdicts still come."""
    with TestClient(create_app("gadi2013", root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 1, "op": "cheap", "params": {"human.J": 1e-5}})
    assert r["ok"] and "simulation" not in r["data"] and "stable" in r["data"]["analysis"], r
    err = r["data"]["simulation_error"]
    assert err.startswith("human.J: stiff model") and f"{panels.LIMITS['sim_internal_steps']:.3g}" in err, err


def test_a_design_over_a_box_of_people_runs_from_the_page(tmp_path):
    """Its certificate simulates a batch of people (64 > one chunk): on the design's own serial
    executor, since the designer's background process is daemonic and may start no pool (it
    answered 'daemonic processes are not allowed to have children')."""
    opts = ["--tune", "controller.KA=1:200", "--human", "human.K=-50%:50%", "--samples", "64"]
    with TestClient(create_app("gadi2013", root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 1, "op": "design", "params": {}, "options": opts})
    assert r["ok"], r
    v = r["data"]["verified"]
    assert v["simulated"]["samples"] == 64 and "batch simulation" in v["simulated"]["method"], v


def test_a_cancel_is_answered_and_names_a_bad_slot(tmp_path):
    with TestClient(create_app("gadi2013", root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as ws:
        ws.send_json({"id": 1, "op": "map", "params": {}, "points": 80})
        ws.send_json({"id": 2, "op": "cancel", "key": "map"})
        got = {}
        while 1 not in got or 2 not in got:
            m = ws.receive_json()
            if not m.get("progress"):
                got[m["id"]] = m
        idle = ask(ws, {"id": 3, "op": "cancel", "key": "locus"})  # nothing of that slot running
        bad = ask(ws, {"id": 4, "op": "cancel", "key": "nope"})
        none = ask(ws, {"id": 5, "op": "cancel"})
    assert got[2]["ok"] and got[2]["key"] == "map" and isinstance(got[2]["cancelled"], bool), got
    assert got[2]["cancelled"] or not got[1].get("cancelled"), got  # a map it cancelled was running
    assert idle["ok"] and idle["cancelled"] is False, idle
    assert bad["ok"] is False and bad["error"]["field"] == "key" and none["error"]["field"] == "key", (bad, none)


@pytest.mark.parametrize("params", ["notjson", '{"controller.KA": 1' + "0" * 5000 + "}", "[" * 3000 + "]" * 3000])
def test_cli_line_refuses_params_that_are_not_a_json_object(tmp_path, params):
    with TestClient(create_app("gadi2013", root=tmp_path)) as c:
        r = c.get("/api/cli", params={"params": params})
    assert r.status_code == 422 and r.json()["error"]["field"] == "params", r.text


def test_save_refuses_a_name_the_file_system_refuses_and_a_loose_overwrite(tmp_path):
    with TestClient(create_app("gadi2013", root=tmp_path)) as c:
        r = c.post("/api/save", json={"params": {}, "path": "a" * 300 + ".toml"})
        assert r.status_code == 422 and r.json()["error"]["field"] == "path", r.text
        assert c.get("/api/exists", params={"path": "a" * 300 + ".toml"}).status_code == 422
        assert c.post("/api/save", json={"params": {}, "path": "x.toml"}).status_code == 200
        before = (tmp_path / "x.toml").read_text()
        r = c.post("/api/save", json={"params": {"controller.KA": 50.0}, "path": "x.toml", "overwrite": "yes"})
        assert r.status_code == 422 and r.json()["error"]["field"] == "overwrite", r.text
        assert (tmp_path / "x.toml").read_text() == before


@pytest.mark.parametrize("op", ["cheap", "analysis"])
def test_a_rate_too_slow_for_the_loop_is_refused_on_the_rate(tmp_path, op):
    """1e-300 Hz passes the rate's own check (> 0) but its discretisation overflows: the CLI's
    message (analyze --rate), on the page's rate field, not a numerical failure without a field."""
    text = cli_error("analyze", "gadi2013", "--rate", "1e-300")
    with TestClient(create_app("gadi2013", root=tmp_path)) as c, c.websocket_connect("/ws", headers=ORIGIN) as ws:
        r = ask(ws, {"id": 1, "op": op, "params": {}, "rate_hz": 1e-300})
    assert r["ok"] is False and r["error"]["field"] == "--rate" and r["error"]["text"] == text, (r, text)
