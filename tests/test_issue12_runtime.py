"""Issue 12, item 16: the runtime's configuration refuses NaN and infinity in every field.

The exported Gadi design (force augmenting, no load cell, no sensor low-pass, no load check) leaves
``f_lp_cutoff_hz``, the ``load_*`` fields and the ``f_en_*`` fields unused; a NaN there used to be
accepted.  From Python, ``config_from_dict`` raised a bare ``ValueError``/``OverflowError`` for NaN
or infinity in an integer field.
"""

import ctypes as C
import math

import pytest

from strongarm import runtime as rt
from strongarm.config import load_example
from strongarm.errors import StrongarmError
from strongarm.export import design_from_config

NONFINITE = (math.nan, math.inf, -math.inf)


@pytest.fixture(scope="module")
def gadi():
    return design_from_config(load_example("gadi2013"), 1000.0)


@pytest.fixture(scope="module")
def gadi_cfg(gadi):
    return gadi.runtime_config()


def _copy(cfg):
    out = rt.Config()
    C.memmove(C.byref(out), C.byref(cfg), C.sizeof(rt.Config))
    return out


def _names(field, name):
    """The error's field names ``name`` (pairs are reported as ``y_min/y_max``, ``f_eh_raw_min/max``)."""
    return name in field or (name.endswith("_max") and f"{name[:-4]}_min/max" in field)


def test_the_gadi_design_leaves_fields_unused(gadi_cfg):
    # the premise of the regression: these fields are not used by this configuration
    assert gadi_cfg.f_lp_order == 0 and gadi_cfg.load_check == 0 and gadi_cfg.f_en_sensor == rt.SENSOR_ABSENT


@pytest.mark.parametrize("name", rt.CONFIG_DOUBLES)
def test_nonfinite_double_is_refused_naming_the_field(gadi_cfg, name):
    for bad in NONFINITE:
        cfg = _copy(gadi_cfg)
        setattr(cfg, name, bad)
        with pytest.raises(rt.ControllerError) as e:
            rt.validate_config(cfg)
        assert _names(e.value.field, name), (name, bad, str(e.value))
        with pytest.raises(rt.ControllerError) as e2:
            rt.Controller(cfg)
        assert e2.value.code == e.value.code


def test_nonfinite_entry_of_an_unused_law_block_is_refused(gadi_cfg):
    # Gadi's law is the force augmenting one: h1, h2 and ss are not used
    for bad in NONFINITE:
        for blk, code in (("h1", "SA_ERR_CFG_H1"), ("h2", "SA_ERR_CFG_H2")):
            cfg = _copy(gadi_cfg)
            getattr(cfg, blk).sos[rt.MAX_SOS - 1][0] = bad
            with pytest.raises(rt.ControllerError) as e:
                rt.validate_config(cfg)
            assert e.value.error_name == code and e.value.field == blk
        cfg = _copy(gadi_cfg)
        cfg.ss.b[3][2] = bad
        with pytest.raises(rt.ControllerError) as e:
            rt.validate_config(cfg)
        assert e.value.error_name == "SA_ERR_CFG_SS"


@pytest.mark.parametrize("name", [n for n, _ in rt.CONFIG_INTS] + list(rt.CONFIG_DOUBLES))
def test_config_from_dict_refuses_nonfinite_with_the_projects_error(gadi_cfg, name):
    for bad in NONFINITE:
        with pytest.raises(StrongarmError) as e:
            rt.config_from_dict({name: bad}, gadi_cfg)
        assert e.value.field == name, (name, bad)
        assert "finite" in e.value.message or "integer" in e.value.message


def test_config_from_dict_refuses_what_ctypes_would_wrap_or_misread(gadi_cfg):
    for name, value, what in (("law", 2**32 + 2, r"\[-2147483648, 2147483647\]"),
                              ("tare_on_activate", -1, r"\[0, 4294967295\]"),
                              ("counter_jump_max", 2**32, r"\[0, 4294967295\]"),
                              ("cmd_kind", 10**400, "range"),
                              ("cmd_kind", "3", "must be a number"),
                              ("u_max", "257", "must be a number"),
                              ("u_max", None, "must be a number"),
                              ("k_a", True, "must be a number"),
                              ("k_a", 10**400, "finite"),
                              ("law", 2.5, "must be an integer")):
        with pytest.raises(StrongarmError, match=rf"^{name}: .*{what}") as e:
            rt.config_from_dict({name: value}, gadi_cfg)
        assert e.value.field == name
    for rows, field in (([[1, 0, "x", 1, 0, 0]], "h1"), ([[1, 0, math.nan, 1, 0, 0]], "h2")):
        with pytest.raises(StrongarmError) as e:
            rt.config_from_dict({field: rows}, gadi_cfg)
        assert e.value.field == field
    with pytest.raises(StrongarmError) as e:
        rt.config_from_dict({"ss": {"a": [[math.inf]], "b": [[0.0] * 4], "c": [[1.0]], "d": [[0.0] * 4]}}, gadi_cfg)
    assert e.value.field == "ss.a"
    # whole numbers of any numeric type are still taken
    import numpy as np

    cfg = rt.config_from_dict({"stale_max": np.int64(4), "tare_samples": 100.0, "u_max": np.float32(250.0)}, gadi_cfg)
    assert (cfg.stale_max, cfg.tare_samples, cfg.u_max) == (4, 100, 250.0)


def _drive(ctrl, cfg, n=300):
    """Step a configured controller through a push/pull with bad samples; every command is checked."""
    u0 = min(max(227.725, cfg.u_min), cfg.u_max) if math.isfinite(cfg.u_min + cfg.u_max) else 0.0
    try:
        ctrl.activate(u0)
    except rt.ControllerError:
        pass  # not activated: the step still writes the safe command
    cmds = []
    for k in range(n):
        t = k * 1e-3
        f_eh = 1.5 * math.sin(2 * math.pi * 1.0 * t)
        y = 0.05 * math.sin(2 * math.pi * 0.5 * t)
        v = 0.05 * math.pi * math.cos(2 * math.pi * 0.5 * t)
        if k in (120, 121):
            f_eh = math.nan
        if k == 200:
            y = math.inf
        try:
            out = ctrl.step(f_eh, y, v=v, f_en=229.5)
        except rt.ControllerError as e:
            out = e.output
        cmds.append(out.command)
    return cmds


def test_fuzzed_single_field_corruptions_never_give_a_nonfinite_command(gadi_cfg):
    """576 single-field corruptions (64 fields x 9 values) of the exported Gadi design: each is refused
    (always when the value is not finite) or every command is finite and within [u_min, u_max]."""
    dbl = (math.nan, math.inf, -math.inf, 0.0, -1.0, 1e300, -1e300, 1e-300, 2.0)
    ints = (-1, 0, 1, 2, 3, 4, 2**31 - 1, -2**31, 1_000_001)
    cases = [(n, v) for n in rt.CONFIG_DOUBLES for v in dbl] + \
            [(n, v if t is C.c_int32 else v & 0xFFFFFFFF) for n, t in rt.CONFIG_INTS for v in ints]
    assert len(cases) == 576
    accepted = 0
    for name, value in cases:
        cfg = _copy(gadi_cfg)
        setattr(cfg, name, value)
        try:
            ctrl = rt.Controller(cfg)
        except rt.ControllerError:
            continue
        assert not (isinstance(value, float) and not math.isfinite(value)), f"{name} = {value} accepted"
        accepted += 1
        cmds = _drive(ctrl, cfg)
        assert all(math.isfinite(u) and cfg.u_min <= u <= cfg.u_max for u in cmds), (name, value)
    assert accepted > 0  # the property is exercised on runs, not only on refusals


# ---- item 18 (part 2): cosim.py and export.py imported each other -------------------------------
def _import_graph():
    """``{module: modules it imports}`` over the package's sources, imports inside functions included."""
    import ast
    from pathlib import Path

    import strongarm

    root = Path(strongarm.__file__).resolve().parent
    files = {}
    for p in root.rglob("*.py"):
        parts = ("strongarm",) + p.relative_to(root).with_suffix("").parts
        files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    graph = {}
    for mod, p in files.items():
        pkg = mod if p.name == "__init__.py" else mod.rsplit(".", 1)[0]
        deps = set()
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for a in node.names:
                    deps.add(f"{target}.{a.name}" if f"{target}.{a.name}" in files else target)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        graph[mod] = {d for d in deps if d in files and d != mod}
    return graph


def test_the_package_has_no_import_cycle():
    graph = _import_graph()
    assert {"strongarm.cosim", "strongarm.export", "strongarm.safety"} <= set(graph)
    # depth-first search for a back edge; the cycle found is reported
    state, stack = {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(d):] + [d]))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    # the direction: the report of both imports cosim, cosim imports export, export neither
    assert "strongarm.export" in graph["strongarm.cosim"] and "strongarm.cosim" in graph["strongarm.safety"]
    assert not graph["strongarm.export"] & {"strongarm.cosim", "strongarm.safety"}
