"""The web designer in a real browser: Debian's chromium driven by Playwright.

``strongarm serve`` runs as its own process on a free port of 127.0.0.1 and is
stopped by its PID.  The tests move sliders with the keyboard and the mouse,
drag a pole along the root locus and the (d1, d2) point of the delay map,
check what the page shows against ``strongarm analyze --json`` for the values
shown, save a config and analyse it, and fail on any JavaScript error.  Each
panel's screenshot goes to the test's output folder.

The waits are long because CI shares its cores: they wait for a reply, they
assert nothing about time.
"""

import contextlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sync_api = pytest.importorskip("playwright.sync_api")
pytest.importorskip("fastapi")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
if not Path(CHROMIUM).exists():
    pytest.skip("Debian's chromium is not installed (.ci/run installs it)", allow_module_level=True)

import strongarm  # noqa: E402
from strongarm.cli import main  # noqa: E402

WAIT_MS = 300_000
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def cli_json(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(list(argv)) == 0
    return json.loads(out.getvalue())


#: The strongarm these tests import, for the server too (it runs in another folder, where a relative
#: PYTHONPATH such as ``src`` would find another, installed, strongarm and its page).
SOURCE_ROOT = str(Path(strongarm.__file__).resolve().parents[1])


class Server:
    def __init__(self, config, cwd, *extra):
        path = os.pathsep.join([SOURCE_ROOT] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
        self.proc = subprocess.Popen([sys.executable, "-m", "strongarm.cli", "serve", config, "--port", "0", *extra],
                                     cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env=dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=path))
        self.url = self.proc.stdout.readline().strip()
        assert self.url.startswith("http://127.0.0.1:"), self.proc.stderr.read()
        self.cwd = cwd

    def stop(self):
        self.proc.terminate()  # by its PID
        self.proc.wait(30)


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def part2_server(tmp_path_factory):
    s = Server("kazerooni_part2", tmp_path_factory.mktemp("part2"))
    yield s
    s.stop()


@pytest.fixture(scope="module")
def gadi_server(tmp_path_factory):
    s = Server("gadi2013", tmp_path_factory.mktemp("gadi"))
    yield s
    s.stop()


@pytest.fixture(scope="module")
def strut_server(tmp_path_factory):
    s = Server("kazerooni_part2", tmp_path_factory.mktemp("strut"), "--variant", "constrained")
    yield s
    s.stop()


@pytest.fixture
def page_of(browser, tmp_path):
    pages = []

    def open_(server, query=""):
        pg = browser.new_page(viewport={"width": 1400, "height": 1100})
        pg.errors = []
        pg.on("console", lambda m: pg.errors.append(m.text) if m.type == "error" else None)
        pg.on("pageerror", lambda e: pg.errors.append(str(e)))
        pg.goto(server.url + query)
        wait_painted(pg, "cheap")
        pages.append(pg)
        return pg

    yield open_
    for pg in pages:
        assert pg.errors == [], pg.errors
        pg.close()


def wait_painted(pg, op):
    pg.wait_for_function(
        """(op) => { const S = window.__sa; const id = S && S.latest[op];
                     return id && S.perf.painted[op] && S.perf.painted[op][id]; }""", arg=op, timeout=WAIT_MS)


def shown(pg, key):
    return float(pg.locator(f'.slider[data-key="{key}"] input[type=number]').input_value())


def badge(pg, name):
    return pg.locator(f"#badge-{name}").inner_text()


def numbers(text):
    return [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", text)]


def check_against_cli(pg, config, keys):
    values = {k: shown(pg, k) for k in keys}
    argv = ["analyze", config, "--json", "--no-variants"]
    for k, v in values.items():
        argv += ["--set", f"{k}={v!r}"]
    cli = cli_json(*argv)
    st = badge(pg, "stable")
    assert ("UNSTABLE" if not cli["stable"] else "STABLE") in st.split("\n")[1]
    re_, im_ = cli["rightmost_root"]
    got = numbers(st.split("rightmost root")[1])
    assert abs(got[0] - re_) <= 1e-3 * max(1.0, abs(re_)) and abs(got[1] - abs(im_)) <= 1e-3 * max(1.0, abs(im_))
    sg = cli["small_gain"]
    assert ("HOLDS" if sg["holds"] else "FAILS") in badge(pg, "sg")
    ratio = numbers(badge(pg, "sg").split("sup LHS/RHS")[1])[0]
    assert abs(ratio - sg["worst_ratio"]) <= 1e-3 * sg["worst_ratio"]
    return cli


def test_keyboard_moves_a_slider_and_the_verdicts_follow(page_of, gadi_server, tmp_path):
    pg = page_of(gadi_server)
    before = shown(pg, "controller.KA")
    slider = pg.locator('.slider[data-key="controller.KA"] input[type=range]')
    slider.focus()
    for _ in range(40):
        pg.keyboard.press("ArrowRight")
    wait_painted(pg, "cheap")
    after = shown(pg, "controller.KA")
    assert after > before
    cli = check_against_cli(pg, "gadi2013", ["controller.KA"])
    assert cli["delay"]["critical_delay_s"] is not None
    assert numbers(badge(pg, "delay"))[0] == pytest.approx(cli["delay"]["critical_delay_s"], rel=1e-3)
    assert "--set controller.KA=" in pg.locator("#cli-line").inner_text()
    assert "controller.KA=" in pg.url
    pg.locator("#badges").screenshot(path=str(tmp_path / "badges.png"))
    pg.locator("#panel-sim").screenshot(path=str(tmp_path / "simulation.png"))
    # axis ticks: two significant digits unless two ticks would then read the same (the force axis
    # of a run near a constant force showed "1.6" twice)
    assert pg.evaluate("() => tickFmt(null, [1.55, 1.6, 1.65, null])") == ["1.55", "1.6", "1.65", ""]
    assert pg.evaluate("() => tickFmt(null, [0.01, 0.1, 1, 10, 150])") == ["0.01", "0.1", "1", "10", "150"]
    for op in ("map", "intervals", "locus", "analysis"):  # every panel drawn for the values shown
        wait_painted(pg, op)
    assert shown(pg, "controller.KA") == after
    pg.screenshot(path=str(tmp_path / "page.png"), full_page=True)  # the README's picture
    # on release, the full analysis adds the square of independent delays (the CLI's) to the badge
    sq = cli["delay"]["unequal_delays"]["stable_square_s"]
    text = badge(pg, "delay").split("independent:")[1]
    assert numbers(text)[-1] == pytest.approx(sq, rel=1e-3), text
    # for values other than those the full analysis is for, the square is not shown
    assert pg.evaluate("""() => { const S = window.__sa, k = "controller.KA", v = S.values[k];
        S.values[k] = v * 1.01; const t = independentDelays(S.cheap.analysis.delay); S.values[k] = v; return t; }""") \
        == "; independent delays: on release"
    pg.keyboard.press("ArrowRight")  # a new value, released: its own square
    wait_painted(pg, "cheap")
    wait_painted(pg, "analysis")
    again = cli_json("analyze", "gadi2013", "--set", f"controller.KA={shown(pg, 'controller.KA')!r}", "--json",
                     "--no-variants")["delay"]["unequal_delays"]["stable_square_s"]
    assert again != sq and numbers(badge(pg, "delay").split("independent:")[1])[-1] == pytest.approx(again, rel=1e-3)


def test_sliders_stay_put_when_their_intervals_arrive(page_of, part2_server):
    """A slider never moves under the mouse: its interval line has one height whatever it holds
    (nothing yet, "computing", intervals too long for the column: cut, the whole in its title).
    Before, the rows grew as the intervals arrived, and a drag begun then missed its slider."""
    pg = page_of(part2_server)
    wait_painted(pg, "intervals")
    where = """() => [...document.querySelectorAll('.slider input[type=range]')].map(e => e.getBoundingClientRect().top)"""
    drawn = pg.evaluate(where)
    pg.evaluate("""() => { for (const e of document.querySelectorAll('.slider .iv')) e.textContent = ""; }""")
    assert pg.evaluate(where) == drawn
    long = "stable: (-0.142173, 0.110883) · small gain: (-0.0434558, 0.0521234) · " * 3
    pg.evaluate("""(t) => { for (const e of document.querySelectorAll('.slider .iv')) e.textContent = t; }""", long)
    assert pg.evaluate(where) == drawn
    # the intervals themselves: each line's whole text is its title
    pg.evaluate("() => paintIntervals()")
    first = pg.locator(".slider .iv").first
    assert first.get_attribute("title") == first.inner_text() and "stable:" in first.inner_text()


def drag_slider(pg, key, start, stops):
    """Press the mouse on ``key``'s slider at the fraction ``start`` of its track and drag it
    through the fractions ``stops``, waiting for each reply to be painted; the button stays held."""
    track = pg.locator(f'.slider[data-key="{key}"] input[type=range]')
    track.scroll_into_view_if_needed()
    box = track.bounding_box()
    y = box["y"] + box["height"] / 2
    pg.mouse.move(box["x"] + start * box["width"], y)
    pg.mouse.down()
    for f in stops:
        pg.mouse.move(box["x"] + f * box["width"], y)
        wait_painted(pg, "cheap")


def test_nothing_moves_as_answers_arrive_and_values_change(page_of, gadi_server):
    """No layout shift at all (the browser's own record of them, PerformanceObserver
    ``layout-shift``) from the first answer on, through a drag, its heavy panels, a long CLI line, a
    field's error and its repair: before, the CLI line and the badges grew as answers came, and a
    drag begun then missed its slider."""
    pg = page_of(gadi_server)
    for op in ("map", "locus", "intervals", "analysis"):
        wait_painted(pg, op)
    pg.evaluate("""() => { window.__shifts = [];
        window.__keep = (entries) => { for (const e of entries)
            window.__shifts.push([e.value, e.sources.map((s) => s.node && (s.node.id || s.node.className))]); };
        window.__shiftObs = new PerformanceObserver((l) => window.__keep(l.getEntries()));
        window.__shiftObs.observe({ type: "layout-shift" }); }""")
    drag_slider(pg, "controller.KA", 0.2, [0.2 + 0.05 * i for i in range(12)])
    pg.mouse.up()
    for op in ("cheap", "map", "intervals", "analysis"):
        wait_painted(pg, op)
    for key in [t for t in pg.evaluate("() => window.__sa.init.tunables.map(t => t.key)") if "KA" not in t][:14]:
        num = pg.locator(f'.slider[data-key="{key}"] input[type=number]')  # a long CLI line: many --set
        num.fill(str(float(num.input_value()) * 1.01))
        num.press("Enter")
        wait_painted(pg, "cheap")
    num = pg.locator('.slider[data-key="controller.KA"] input[type=number]')
    num.fill("-5")
    num.press("Enter")
    pg.wait_for_function("() => document.querySelector('.slider[data-key=\"controller.KA\"] .err').textContent",
                         timeout=WAIT_MS)
    num.fill("150")
    num.press("Enter")
    wait_painted(pg, "cheap")
    assert pg.evaluate("() => { const c = document.getElementById('cli'); return c.scrollWidth > c.clientWidth; }")
    # a panel's note of any length (the map's grows when its grid comes, by how many points differ)
    pg.evaluate("() => { for (const id of ['note-map', 'note-locus', 'note-amp', 'note-bound']) setLine(id, 'word '.repeat(300)); }")
    # every frame so far laid out (two more frames), and the shifts not yet delivered taken too
    assert pg.evaluate("""async () => { await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
        window.__keep(window.__shiftObs.takeRecords()); return window.__shifts; }""") == []


def test_a_drag_writes_the_url_once_the_values_rest(page_of, gadi_server):
    """During a drag the page does not write the URL on every event (each write costs the browser
    process CPU on the cores that compute the reply): a write comes only 250 ms after the last
    value, and the URL then holds the value shown, the button still held."""
    pg = page_of(gadi_server)
    pg.evaluate("""() => { window.__writes = []; window.__inputs = [];
        const orig = history.replaceState.bind(history);
        history.replaceState = (...a) => { window.__writes.push(performance.now()); return orig(...a); };
        document.addEventListener("input", () => window.__inputs.push(performance.now()), true); }""")
    drag_slider(pg, "controller.KA", 0.2, [0.25 + 0.04 * i for i in range(10)])
    pg.wait_for_function("""() => new URLSearchParams(location.search).get("controller.KA")
        === String(window.__sa.values["controller.KA"])""", timeout=WAIT_MS)
    writes, inputs = pg.evaluate("() => [window.__writes, window.__inputs]")
    pg.mouse.up()
    # a write before the drag's first value comes from the page's load (its timer the drag replaces)
    assert len(inputs) >= 10
    during = [w for w in writes if w >= inputs[0]]
    assert during
    for w in during:  # each write at least 250 ms after the newest value before it
        assert w - max(t for t in inputs if t <= w) >= 249.0


def test_mouse_click_on_a_slider_track(page_of, part2_server):
    pg = page_of(part2_server)
    track = pg.locator('.slider[data-key="compensator.Kh"] input[type=range]')
    track.scroll_into_view_if_needed()  # as a person scrolls to it (the page is taller than the window)
    box = track.bounding_box()
    pg.mouse.click(box["x"] + 0.8 * box["width"], box["y"] + box["height"] / 2)
    wait_painted(pg, "cheap")
    assert shown(pg, "compensator.Kh") > 15.0
    check_against_cli(pg, "kazerooni_part2", ["compensator.Kh"])


def test_stable_interval_is_painted_and_written_beside_the_slider(page_of, part2_server, tmp_path):
    pg = page_of(part2_server)
    pg.wait_for_function("() => { const S = window.__sa; return S.intervals && S.intervals['compensator.Kh']; }",
                         timeout=WAIT_MS)
    text = pg.locator('.slider[data-key="compensator.Kh"] .iv').inner_text()
    cli = cli_json("analyze", "kazerooni_part2", "--gain", "compensator.Kh", "--json", "--no-variants")
    hi = cli["exact"]["range"][1]
    assert "stable:" in text and numbers(text.split("stable:")[1])[1] == pytest.approx(hi, rel=1e-5)
    sg_hi = cli["small_gain"]["range"][1]
    assert numbers(text.split("small gain:")[1])[1] == pytest.approx(sg_hi, rel=1e-5)
    assert "linear-gradient" in pg.locator('.slider[data-key="compensator.Kh"] input[type=range]').evaluate(
        "e => e.style.background")
    pg.locator("#sliders-panel").screenshot(path=str(tmp_path / "sliders.png"))


def test_dragging_a_pole_along_the_locus_sets_the_gain(page_of, part2_server, tmp_path):
    pg = page_of(part2_server)
    wait_painted(pg, "locus")
    # a current pole and a locus point near the top of the range, in page coordinates
    start, target, value = pg.evaluate("""() => {
        const S = window.__sa, v = S.locusView, r = document.getElementById('locus').getBoundingClientRect();
        const cv = document.getElementById('locus'), sx = r.width / cv.width, sy = r.height / cv.height;
        const poles = S.cheap.analysis.poles;
        const z = poles.reduce((a, b) => (b[0] > a[0] ? b : a));   // the rightmost pole
        const i = Math.round(0.8 * (S.locus.values.length - 1));
        const cand = S.locus.roots[i].reduce((a, b) => (Math.hypot(b[0]-z[0], b[1]-z[1]) < Math.hypot(a[0]-z[0], a[1]-z[1]) ? b : a));
        const P = (w) => [r.left + v.px(w[0]) * sx, r.top + v.py(w[1]) * sy];
        return [P(z), P(cand), S.locus.values[i]];
    }""")
    pg.mouse.move(*start)
    pg.mouse.down()
    pg.mouse.move((start[0] + target[0]) / 2, (start[1] + target[1]) / 2, steps=4)
    pg.mouse.move(*target, steps=4)
    pg.mouse.up()
    wait_painted(pg, "cheap")
    kh = shown(pg, "compensator.Kh")
    values = pg.evaluate("() => window.__sa.locus.values")
    assert kh != 15.0 and min(abs(kh - v) for v in values) <= 1e-5 * kh
    assert kh == pytest.approx(value, rel=0.2)
    check_against_cli(pg, "kazerooni_part2", ["compensator.Kh"])
    wait_painted(pg, "locus")
    pg.locator("#panel-locus").screenshot(path=str(tmp_path / "locus.png"))
    pg.locator("#panel-bound").screenshot(path=str(tmp_path / "bound.png"))


def test_dragging_the_delay_point_sets_both_delays(page_of, gadi_server, tmp_path):
    pg = page_of(gadi_server)
    wait_painted(pg, "map")
    map_id = pg.evaluate("() => window.__sa.latest.map")
    start, target = pg.evaluate("""() => {
        const S = window.__sa, v = S.mapView, cv = document.getElementById('map'), r = cv.getBoundingClientRect();
        const sx = r.width / cv.width, sy = r.height / cv.height;
        const P = (a, b) => [r.left + v.px(a) * sx, r.top + v.py(b) * sy];
        return [P(S.values['human.d1'], S.values['human.d2']), P(0.3 * S.map.d1_max, 0.5 * S.map.d2_max)];
    }""")
    pg.mouse.move(*start)
    pg.mouse.down()
    pg.mouse.move(*target, steps=6)
    pg.mouse.up()
    wait_painted(pg, "cheap")
    d1, d2 = shown(pg, "human.d1"), shown(pg, "human.d2")
    # the URL holds the values shown once the point is let go (during the drag: once they rest)
    q = pg.evaluate("() => Object.fromEntries(new URLSearchParams(location.search))")
    assert float(q["human.d1"]) == d1 and float(q["human.d2"]) == d2
    m = pg.evaluate("() => [window.__sa.map.d1_max, window.__sa.map.d2_max]")
    assert d1 == pytest.approx(0.3 * m[0], rel=0.05) and d2 == pytest.approx(0.5 * m[1], rel=0.05)
    cli = check_against_cli(pg, "gadi2013", ["human.d1", "human.d2"])
    assert ("UNSTABLE" in badge(pg, "delay").upper()) == (not cli["delay"]["stable_at_configured_delays"])
    # the map does not depend on the delays: the one shown is kept, not computed again
    wait_painted(pg, "intervals")
    assert pg.evaluate("() => window.__sa.latest.map") == map_id
    assert "stable set of the root counts" in pg.locator("#note-map").inner_text()
    pg.locator("#panel-map").screenshot(path=str(tmp_path / "map.png"))


def test_save_then_analyze_the_saved_config(page_of, part2_server):
    pg = page_of(part2_server)
    slider = pg.locator('.slider[data-key="compensator.tau"] input[type=range]')
    slider.focus()
    for _ in range(30):
        pg.keyboard.press("ArrowLeft")
    wait_painted(pg, "cheap")
    pg.fill("#save-name", "from_page.toml")
    pg.click("#save")
    pg.wait_for_function("() => document.getElementById('save-status').textContent.startsWith('saved')", timeout=WAIT_MS)
    saved = part2_server.cwd / "from_page.toml"
    a = cli_json("analyze", str(saved), "--json", "--no-variants")
    tau = shown(pg, "compensator.tau")
    b = cli_json("analyze", "kazerooni_part2", "--set", f"compensator.tau={tau!r}", "--json", "--no-variants")
    assert a["poles"] == b["poles"] and a["stable"] == b["stable"]
    # saving again to the same name asks first; declining leaves the file alone
    text = saved.read_text()
    pg.once("dialog", lambda d: d.dismiss())
    pg.click("#save")
    pg.wait_for_function("() => document.getElementById('save-status').textContent === 'not saved'", timeout=WAIT_MS)
    assert saved.read_text() == text


def test_undo_redo_and_a_link_reopen_the_design(page_of, part2_server):
    pg = page_of(part2_server)
    slider = pg.locator('.slider[data-key="compensator.Kh"] input[type=range]')
    slider.focus()
    for _ in range(25):
        pg.keyboard.press("ArrowRight")
    slider.dispatch_event("change")
    wait_painted(pg, "cheap")
    moved = shown(pg, "compensator.Kh")
    assert moved > 15.0
    link = pg.url
    pg.click("#undo")
    wait_painted(pg, "cheap")
    assert shown(pg, "compensator.Kh") == 15.0
    pg.click("#redo")
    wait_painted(pg, "cheap")
    assert shown(pg, "compensator.Kh") == moved
    other = page_of(part2_server, "?" + link.split("?", 1)[1])
    assert shown(other, "compensator.Kh") == moved
    check_against_cli(other, "kazerooni_part2", ["compensator.Kh"])


def test_a_bad_typed_value_shows_the_cli_message_on_its_field(page_of, part2_server):
    pg = page_of(part2_server)
    # every text the field's message shows from now on
    pg.evaluate("""() => { const el = document.querySelector('.slider[data-key="compensator.tau"] .err');
        window.__texts = []; new MutationObserver(() => window.__texts.push(el.textContent))
            .observe(el, { childList: true, characterData: true, subtree: true }); }""")
    num = pg.locator('.slider[data-key="compensator.tau"] input[type=number]')
    num.fill("-0.3")
    num.press("Enter")
    pg.wait_for_function("() => document.querySelector('.slider[data-key=\"compensator.tau\"] .err').textContent",
                         timeout=WAIT_MS)
    msg = pg.locator('.slider[data-key="compensator.tau"] .err').inner_text()
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["analyze", "kazerooni_part2", "--set", "compensator.tau=-0.3"]) == 2
    assert msg == err.getvalue().strip().removeprefix("strongarm: error: ")
    # the heavy panels asked for on the change answer with errors too, in any order: the field keeps
    # its message throughout, never blanked by one of them
    pg.wait_for_function("() => ['map', 'locus', 'intervals', 'analysis'].every(op => !window.__sa.inflight[op])",
                         timeout=WAIT_MS)
    texts = pg.evaluate("() => window.__texts")
    assert texts[texts.index(msg):] == [msg] * (len(texts) - texts.index(msg)), texts
    assert pg.locator('.slider[data-key="compensator.tau"] .err').inner_text() == msg


def test_design_panel_runs_in_the_background_and_applies_its_design(page_of, strut_server, tmp_path):
    pg = page_of(strut_server)
    pg.fill("#design-tune", "compensator.Kh=1:200")
    pg.click("#design-run")
    pg.wait_for_function("() => window.__sa.design || document.getElementById('design-result').textContent.includes(':')",
                         timeout=WAIT_MS)
    assert pg.evaluate("() => window.__sa.design !== undefined && window.__sa.design !== null"), \
        pg.locator("#design-result").inner_text()
    found = pg.evaluate("() => window.__sa.design.design['compensator.Kh']")
    cli = cli_json("design", "kazerooni_part2", "--variant", "constrained", "--tune", "compensator.Kh=1:200",
                   "--objective", "static", "--seed", "0", "--samples", "16", "--json")
    assert found == cli["design"]["compensator.Kh"]
    assert "holds" in pg.locator("#design-result").inner_text()
    pg.locator("#panel-design").screenshot(path=str(tmp_path / "design.png"))
    pg.click("#design-apply")
    wait_painted(pg, "cheap")
    assert shown(pg, "compensator.Kh") == pytest.approx(found, rel=1e-9)
    # a second run, cancelled: the panel says so and the buttons come back
    pg.click("#design-run")
    pg.click("#design-cancel")
    pg.wait_for_function("() => document.getElementById('design-result').textContent === 'cancelled' || "
                         "!document.getElementById('design-run').disabled", timeout=WAIT_MS)
    assert not pg.locator("#design-run").is_disabled()


# ---------------------------------------------------------------- what the page shows is for the values on screen
# Replies of different ops arrive in any order; some of these tests hand the page a reply of their
# own (``onReply`` with the newest id of its op), so that the order that matters is certain.

CHEAP_ELS = ["badge-stable", "badge-sg", "badge-delay", "badge-sampled", "badge-amp", "panel-amp", "panel-bound",
             "panel-sim", "panel-locus"]


def stale(pg):
    return set(pg.evaluate("() => [...document.querySelectorAll('.stale')].map(e => e.id)"))


def field_message(pg, key):
    return pg.locator(f'.slider[data-key="{key}"] .err').inner_text()


def type_value(pg, key, value):
    num = pg.locator(f'.slider[data-key="{key}"] input[type=number]')
    num.fill(str(value))
    num.press("Enter")


def wait_heavy_done(pg):
    pg.wait_for_function("() => ['map', 'locus', 'intervals', 'analysis'].every(op => !window.__sa.inflight[op])",
                         timeout=WAIT_MS)


def test_a_bad_value_keeps_the_old_answer_greyed(page_of, part2_server):
    pg = page_of(part2_server)
    wait_painted(pg, "locus")  # the locus panel is greyed while its locus is computed, too
    assert not stale(pg) & set(CHEAP_ELS)
    type_value(pg, "compensator.Kh", -5)
    pg.wait_for_function("() => document.querySelector('.slider[data-key=\"compensator.Kh\"] .err').textContent",
                         timeout=WAIT_MS)
    wait_heavy_done(pg)
    # the badges still say what they said for Kh = 15: greyed, never shown as the verdict for -5
    assert set(CHEAP_ELS) <= stale(pg)
    assert "STABLE" in badge(pg, "stable")
    type_value(pg, "compensator.Kh", 20)
    wait_painted(pg, "cheap")  # the locus is over Kh: not asked again
    assert not stale(pg) & set(CHEAP_ELS)
    assert field_message(pg, "compensator.Kh") == ""
    check_against_cli(pg, "kazerooni_part2", ["compensator.Kh"])


def test_a_message_stays_until_its_own_op_answers(page_of, part2_server):
    pg = page_of(part2_server)
    wait_painted(pg, "locus")
    # a bad value: the cheap reply's message on the field; the locus (over Kh itself) is not asked again
    type_value(pg, "compensator.Kh", -5)
    pg.wait_for_function("() => document.querySelector('.slider[data-key=\"compensator.Kh\"] .err').textContent",
                         timeout=WAIT_MS)
    msg = field_message(pg, "compensator.Kh")
    wait_heavy_done(pg)
    # an answer of the locus that was still running (for the other values, which did not change)
    pg.evaluate("() => onReply({ id: window.__sa.latest.locus, op: 'locus', ok: true, data: window.__sa.locus })")
    assert field_message(pg, "compensator.Kh") == msg
    # a message without a field (above the panels) from one op, then another op's answer
    pg.evaluate("""() => { const S = window.__sa; S.latest.analysis = 10**9;
        onReply({ id: 10**9, op: 'analysis', ok: false, error: { field: null, text: 'the verdicts contradict' } });
        onReply({ id: S.latest.locus, op: 'locus', ok: true, data: S.locus }); }""")
    assert pg.locator("#global-error").is_visible()
    assert pg.locator("#global-error").inner_text() == "the verdicts contradict"
    pg.evaluate("() => onReply({ id: 10**9, op: 'analysis', ok: true, data: { analysis: {} } })")
    assert not pg.locator("#global-error").is_visible()
    assert field_message(pg, "compensator.Kh") == msg
    type_value(pg, "compensator.Kh", 15)
    wait_painted(pg, "cheap")
    assert field_message(pg, "compensator.Kh") == ""


def test_intervals_are_greyed_while_another_value_differs(page_of, part2_server):
    pg = page_of(part2_server)
    # the intervals come key by key, the moved key first, then in the sliders' order
    first, second = pg.evaluate("() => window.__sa.init.tunables.slice(0, 2).map(t => t.key)")
    pg.wait_for_function("([a, b]) => { const S = window.__sa; return S.intervals && a in S.intervals && b in S.intervals; }",
                         arg=[first, second], timeout=WAIT_MS)
    rows = "() => [...document.querySelectorAll('.slider.iv-stale')].map(r => r.dataset.key)"
    assert not {first, second} & set(pg.evaluate(rows))
    value = pg.evaluate("(k) => window.__sa.values[k]", second) * 1.1
    pg.evaluate("([k, v]) => { window.__sa.values[k] = v; onChange(); }", [second, value])
    greyed = set(pg.evaluate(rows))
    keys = set(pg.evaluate("() => window.__sa.init.tunables.map(t => t.key)"))
    # the moved key's own interval holds (the others did not change); every other one was computed
    # for its old value (or is not computed yet)
    assert greyed == keys - {second}
    assert pg.locator(f'.slider[data-key="{first}"] input[type=range]').evaluate(
        "e => getComputedStyle(e).backgroundImage") == "none"
    pg.evaluate("() => release()")
    pg.wait_for_function("""([a, b, v]) => { const S = window.__sa; return S.intervalsValues && S.intervalsValues[b] === v
        && a in S.intervals && b in S.intervals; }""", arg=[first, second, value], timeout=WAIT_MS)
    assert not {first, second} & set(pg.evaluate(rows))


def test_store_for_compare_stores_the_answer_for_the_values_on_screen(page_of, part2_server):
    pg = page_of(part2_server)
    num = pg.locator('.slider[data-key="compensator.Kr"] input[type=number]')
    num.fill("0.004")
    pg.click("#store")  # the field's change (on blur) sends the request; the click comes before its reply
    pg.wait_for_function("() => window.__sa.compare", timeout=WAIT_MS)
    got = pg.evaluate("() => [window.__sa.compare.values['compensator.Kr'], window.__sa.compare.cheap.analysis.rightmost_root,"
                      " window.__sa.cheap.analysis.rightmost_root]")
    assert got[0] == 0.004
    cli = cli_json("analyze", "kazerooni_part2", "--set", "compensator.Kr=0.004", "--json", "--no-variants")
    assert got[1] == pytest.approx(cli["rightmost_root"], rel=1e-9) and got[1] == got[2]


def test_panels_without_an_answer_to_wait_for_are_not_greyed(page_of, part2_server):
    pg = page_of(part2_server)  # two delays are needed for a map: this config has none
    type_value(pg, "compensator.Kr", 0.003)
    wait_painted(pg, "cheap")
    assert "panel-map" not in stale(pg)
    # a locus error, then the locus for good values: the note is the panel's own again
    type_value(pg, "human.gamma", -1)
    pg.wait_for_function("() => document.getElementById('note-locus').textContent.includes('human.gamma')",
                         timeout=WAIT_MS)
    type_value(pg, "human.gamma", 0.36)
    wait_painted(pg, "locus")
    wait_painted(pg, "cheap")
    assert pg.locator("#note-locus").inner_text() == "Drag a red pole along the locus to set the gain."


def test_a_frame_never_draws_a_newer_reply_before_its_final_part(page_of, part2_server):
    pg = page_of(part2_server)
    shown_root = badge(pg, "stable")
    # reply N complete (its frame requested), then the first part of N+1 before that frame runs
    pg.evaluate("""() => { const S = window.__sa, a = S.cheap.analysis;
        S.latest.cheap = 10**9;
        onCheapPart({ id: 10**9, op: 'cheap', ok: true, part: 'final', data: { analysis: a } });
        S.latest.cheap = 10**9 + 1;
        onCheapPart({ id: 10**9 + 1, op: 'cheap', ok: true, part: 'stability',
                      data: { analysis: Object.assign({}, a, { rightmost_root: [-123.0, 0.0] }) } }); }""")
    pg.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    assert "-123" not in badge(pg, "stable") and badge(pg, "stable") == shown_root
    assert pg.evaluate("() => (window.__sa.perf.painted.cheap || {})[10**9 + 1] === undefined")


def test_a_cancelled_map_lets_the_other_heavy_panels_start(page_of, gadi_server):
    pg = page_of(gadi_server)
    started = pg.evaluate("""() => { const S = window.__sa; let ran = false; S.afterMap = () => { ran = true; };
        S.latest.map = 10**9; onReply({ id: 10**9, op: 'map', ok: false, cancelled: true }); return ran; }""")
    assert started


def test_a_design_for_other_values_is_greyed(page_of, strut_server):
    pg = page_of(strut_server)
    pg.fill("#design-tune", "compensator.Kh=1:200")
    pg.click("#design-run")
    type_value(pg, "environment.K", 2500)  # while it runs, most likely: a value it does not tune
    pg.wait_for_function("() => window.__sa.design", timeout=WAIT_MS)
    assert "panel-design" in stale(pg)
    type_value(pg, "environment.K", 2100)  # back to the values it ran for
    assert "panel-design" not in stale(pg)
    type_value(pg, "compensator.Kh", 40)  # a value it tunes: the design still holds
    assert "panel-design" not in stale(pg)
    # a second run, cancelled: nothing of the first design is left to apply
    pg.click("#design-run")
    assert pg.locator("#design-apply").is_hidden()
    pg.click("#design-cancel")
    pg.wait_for_function("() => !document.getElementById('design-run').disabled", timeout=WAIT_MS)
    assert pg.locator("#design-apply").is_hidden()
