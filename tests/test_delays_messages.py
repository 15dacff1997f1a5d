"""Messages and figures of the delay analyses (issue 12 item 14, the delay parts).

* A delay given in ms (``d1 = 30``) failed with "max_size ... raise max_size", which the command
  line cannot set: the refusal names the delay, says it is implausibly long for a reflex (the unit
  is seconds) and gives the size a Python call would need.
* A map sweep with no crossing printed a matplotlib warning on stderr, its legend dropped the
  values without crossings silently, and with none it drew empty axes with an empty legend.
"""

import subprocess
import sys
import warnings

import numpy as np
import pytest

from strongarm.analysis.delays import critical_delay_sweep, rightmost_roots, stability_grid, two_delay_sweep
from strongarm.delay import QPoly
from strongarm.errors import AnalysisError
from test_delays_region import ELBOW

s = QPoly([1.0, 0.0])
E = QPoly.delay("tau")
d1, d2 = QPoly.delay("d1"), QPoly.delay("d2")


def run(*args):
    p = subprocess.run([sys.executable, "-m", "strongarm.cli", *args], capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


@pytest.mark.parametrize("command", ["delays", "analyze"])
def test_a_delay_in_ms_is_refused_as_implausible_with_the_size_it_needs(tmp_path, command):
    path = tmp_path / "ms.toml"
    path.write_text(ELBOW.replace("d1 = 0.03", "d1 = 30"))
    rc, out, err = run(command, str(path))
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    msg = lines[0]
    assert msg.startswith("strongarm: error: human.d1: 30 s is implausibly long for a reflex delay")  # its config key
    assert "delays are in seconds" in msg and "0.03" in msg
    assert "raise max_size" not in msg
    need = int(msg.split("max_size=")[1].split(")")[0])
    assert need > 1200 and f"size {need}" in msg


def test_size_refusals_from_python_name_the_delay_and_the_size():
    P = s * s + 0.4 * s + 1.0 + 0.5 * d1 + 0.3 * s * d2
    # a plausible delay with a small budget: no talk of reflexes, the size to ask for
    with pytest.raises(AnalysisError, match=r"max_size=\d+") as ei:
        rightmost_roots(P, {"d1": 0.9, "d2": 0.2}, max_size=12)
    assert ei.value.field == "d1" and "implausibly" not in str(ei.value)
    with pytest.raises(AnalysisError, match=r"implausibly long for a reflex.*stability_grid\(\.\.\., max_size=\d+\)") as ei:
        stability_grid(P, [0.0, 0.5], [0.0, 2000.0])
    assert ei.value.field == "d2"


def _legend_texts(ax):
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg is not None else []


def test_map_sweep_figure_names_values_without_crossings_and_never_warns():
    from strongarm.report.figures import draw_map_sweep, new_figure

    # a >= 2: stable for all delays (|a| > |1| + |1|), no crossing; a < 2: crossing curves
    sw = two_delay_sweep(lambda a: s + a + 1.0 * d1 + 1.0 * d2, [0.5, 1.0, 3.0, 4.0], d1_max=3.0, d2_max=3.0)
    assert [bool(m.curves) for m in sw.maps] == [True, True, False, False]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _fig, (ax,) = new_figure()
        draw_map_sweep(ax, sw, "a", every=1)
    texts = _legend_texts(ax)
    assert "a = 0.5" in texts and "a = 1" in texts
    assert any("no crossing" in t and "a = 3, 4" in t for t in texts)
    # none with a crossing: said in the title and the legend, no warning
    sw = two_delay_sweep(lambda a: s + a + 1.0 * d1 + 1.0 * d2, [3.0, 4.0], d1_max=3.0, d2_max=3.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _fig, (ax,) = new_figure()
        draw_map_sweep(ax, sw, "a", every=1)
    assert "no crossing curve in the box" in ax.get_title()
    assert any("a = 3, 4" in t for t in _legend_texts(ax))


def test_delay_map_figure_without_curves_never_warns_and_says_so():
    from strongarm.analysis.delays import two_delay_map
    from strongarm.report.figures import draw_delay_map, new_figure

    m = two_delay_map(s + 3.0 + 1.0 * d1 + 1.0 * d2, d1_max=1.0, d2_max=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _fig, (ax,) = new_figure()
        draw_delay_map(ax, m)
    assert "no crossing curve in the box" in ax.get_title() and "stable throughout" in ax.get_title()


def test_critical_sweep_figure_names_values_without_a_critical_delay():
    from strongarm.report.figures import draw_critical_sweep, new_figure

    # a = -2: unstable without delay; a = 0.5: critical delay; a = 3: stable for every delay
    sw = critical_delay_sweep(lambda a: s + a + 1.0 * E, [-2.0, 0.5, 3.0])
    assert np.isfinite(sw.critical_delay_s).tolist() == [False, True, False]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _fig, (ax,) = new_figure()
        draw_critical_sweep(ax, sw, "a")
    texts = _legend_texts(ax)
    assert any("stable for every delay" in t and "a = 3" in t for t in texts)
    assert any("unstable without delay" in t and "a = -2" in t for t in texts)


def test_map_sweep_cli_without_crossings_writes_no_warning(tmp_path):
    png = tmp_path / "maps.png"
    rc, _out, err = run("delays", "gadi2013", "--sweep", "controller.KA=50:200:3", "--maps", "--d1-max", "0.01",
                        "--d2-max", "0.01", "--png", str(png))
    assert rc == 0 and png.exists()
    assert "Warning" not in err and "legend" not in err
