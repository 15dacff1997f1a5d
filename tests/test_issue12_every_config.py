"""Issue 12 item 7, the class of defect: every kind of config the loader accepts is analysed (and
delayed, plotted, simulated) or refused with exit 2 and one line, never an internal error (exit 1).

The configs are generated: each built-in example and its variants, then the Part II base with one
block swapped for every type (and form) the schema declares, plus the force augmenting device and
quasi-polynomials.  A test checks that the set covers every ``type``/``form``/``geometry`` tag of
the schema, so a new block type cannot be added without being run here.
"""

import copy
import typing

import pytest

from strongarm.cli import main
from strongarm.config import Config, example_names, get_path, load_config, validate
from strongarm.configfile import dumps
from strongarm.errors import ConfigError

BASE = "kazerooni_part2"

TF3 = {"num": [0.02], "den": [0.0004, 0.016, 1.0, 0.0]}

# one spec per block type (and per form of the extender's actuator, per arm geometry)
BLOCKS = {
    "extender": {
        "velocity_pd/fitted": None,  # the base's own
        "velocity_pd/physical": {"type": "velocity_pd", "loop": "base", "actuator": {
            "form": "physical", "K_q": 4000.0, "K_p": 0.0008, "D_m": 7.62, "J": 0.5, "beta_e": 1e5, "V_t": 13.3,
            "l_eh": 12.0, "l_en": 36.0}},
        "position_pd/fitted": "kazerooni1990",
        "transfer/num_den": {"type": "transfer", "G_e": TF3, "S_eh": {"num": [0.01], "den": TF3["den"]},
                             "S_en": {"num": [0.01], "den": TF3["den"]}},
        "transfer/zpk_delay": {"type": "transfer",
                               "G_e": {"zeros": [], "poles": [0.0, [-20.0, 40.0], [-20.0, -40.0]], "gain": 40.0,
                                       "delay": 0.002},
                               "S_eh": {"zeros": [], "poles": [0.0, [-20.0, 40.0], [-20.0, -40.0]], "gain": 20.0},
                               "S_en": 0.0},
    },
    "human": {
        "flesh_muscle": None,
        "impedance": {"type": "impedance", "S_h": {"num": [0.143, 1.0, 5.0]}},
        "servo_reflex/linear": {"type": "servo_reflex", "J": 0.05, "B": 1.5, "K": 10.0, "Gp": 3.0, "Gv": 0.05,
                                "E": 2000.0, "la": 0.3, "d1": 0.03, "d2": 0.03},
        "servo_reflex/rotary": {"type": "servo_reflex", "geometry": "rotary", "J": 0.05, "B": 1.5, "K": 10.0,
                                "Gp": 3.0, "Gv": 0.05, "E": 200.0},
    },
    "environment": {
        "free": None,
        "spring_damper": {"type": "spring_damper", "C": 200.0, "K": 2100.0},
        "contact": {"type": "contact", "C": 20.0, "K": 500.0, "y_c": 0.1},
        "lifted_mass": {"type": "lifted_mass", "m": 2.0, "l": 0.3},
        "transfer": {"type": "transfer", "E_n": {"num": [20.0, 500.0]}},
    },
    "compensator": {
        "first_order": None,
        "force_shaping": {"type": "force_shaping", "alpha": 0.5},
        "force_shaping/constrained": ({"type": "force_shaping", "alpha": 0.5},
                                      {"environment": {"type": "spring_damper", "C": 200.0, "K": 2100.0}}),
        "impedance_shaping": {"type": "impedance_shaping", "masses": [0.5]},
        "transfer": ({"type": "transfer", "H1": {"num": [30.0], "den": [0.1, 1.0]}},
                     {"analysis": {"gain": "compensator.H1.num[0]"}}),
    },
}


def _base_raw():
    raw = copy.deepcopy(load_config(BASE).raw)
    raw.pop("variants", None)
    return raw


def generated() -> dict[str, dict]:
    """name -> raw config."""
    out = {}
    for name in example_names():
        cfg = load_config(name)
        out[name] = copy.deepcopy(cfg.raw)
        for v in cfg.variants():
            out[f"{name}[{v}]"] = copy.deepcopy(cfg.with_variant(v).raw)
    base = _base_raw()
    for table, specs in BLOCKS.items():
        for kind, spec in specs.items():
            raw = copy.deepcopy(base)
            spec, extra = spec if isinstance(spec, tuple) else (spec, {})
            if spec is None:
                pass
            elif isinstance(spec, str):  # a block of another example
                raw[table] = copy.deepcopy(load_config(spec).raw[table])
            else:
                spec = copy.deepcopy(spec)
                if spec.get("loop") == "base":
                    spec["loop"] = copy.deepcopy(base[table]["loop"])
                raw[table] = spec
            raw.update(copy.deepcopy(extra))
            gain = raw.get("analysis", {}).get("gain")
            if gain is not None:  # the base's gain (compensator.Kh) may not exist in the swapped block
                try:
                    get_path(raw, gain)
                except ConfigError:
                    del raw["analysis"]["gain"]
            raw["title"] = f"{table} = {kind}"
            out[f"{table}={kind}"] = raw
    gadi = copy.deepcopy(load_config("gadi2013").raw)
    gadi["human"].update(d1=0.05, d2=0.02)
    out["fad/delayed"] = gadi
    for name, delays, terms in (
        ("quasipolynomial/delay_free", {"tau": 1.0}, [{"coeffs": [1.0, 2.0, 1.0]}]),
        ("quasipolynomial/delayed", {"tau": 0.5},
         [{"coeffs": [1.0, 2.0, 1.0]}, {"coeffs": [0.5], "multiples": {"tau": 1}}]),
        ("quasipolynomial/unused_delay", {"tau": 0.5, "h": 0.1},
         [{"coeffs": [1.0, 0.0, -1.0]}, {"coeffs": [1.0], "multiples": {"tau": 2}}]),
    ):
        out[name] = {"model": "quasipolynomial", "title": name,
                     "quasipolynomial": {"delays": delays, "terms": terms}}
    return out


CONFIGS = generated()


def _tags(ann, seen=None) -> set[str]:
    """Every value of a ``type``/``form``/``geometry`` literal reachable from a schema annotation."""
    seen = set() if seen is None else seen
    out: set[str] = set()
    origin = typing.get_origin(ann)
    if origin in (typing.Annotated, typing.Union) or type(ann).__name__ == "UnionType" or origin in (list, dict):
        for a in typing.get_args(ann):
            if not isinstance(a, (str, int, float)) and a is not None:
                out |= _tags(a, seen)
        return out
    if isinstance(ann, type) and hasattr(ann, "model_fields") and ann not in seen:
        seen.add(ann)
        for name, f in ann.model_fields.items():
            if name in ("type", "form", "geometry") and typing.get_origin(f.annotation) is typing.Literal:
                out |= {f"{ann.__name__}.{name}={v}" for v in typing.get_args(f.annotation)}
            else:
                out |= _tags(f.annotation, seen)
    return out


def _used_tags(raw) -> set[str]:
    cfg = validate(copy.deepcopy(raw))
    out = {f"Config.model={cfg.model}"}

    def walk(node):
        if hasattr(type(node), "model_fields"):
            for name in ("type", "form", "geometry"):
                if name in type(node).model_fields:
                    out.add(f"{type(node).__name__}.{name}={getattr(node, name)}")
            for name in type(node).model_fields:
                walk(getattr(node, name))
        elif isinstance(node, (list, tuple)):
            for x in node:
                walk(x)
        elif isinstance(node, dict):
            for x in node.values():
                walk(x)

    walk(cfg)
    return out


def test_the_generated_configs_cover_every_block_type_of_the_schema():
    declared = _tags(Config) | {f"Config.model={m}" for m in typing.get_args(Config.model_fields["model"].annotation)}
    used = set().union(*(_used_tags(r) for r in CONFIGS.values()))
    assert declared - used == set(), f"no generated config uses {sorted(declared - used)}: add one to BLOCKS"


def _commands(tmp_path):
    yield ("analyze", "--no-variants")
    yield ("delays",)
    for what in ("bound", "rootlocus", "amplification"):
        yield ("plot", "--what", what, "-o", str(tmp_path / f"{what}.png"), "--force")
    yield ("simulate", "--duration", "0.2", "--input", "smooth:to=0.5,t0=0,t1=0.1")


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_every_command_analyses_or_refuses_in_one_line(name, tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(dumps(CONFIGS[name]))
    assert load_config(str(path)).raw == CONFIGS[name]  # the file says what was generated
    failures = []
    for cmd in _commands(tmp_path):
        args = [cmd[0], str(path), *cmd[1:]]
        code = main(args)
        _, err = capsys.readouterr()
        lines = err.strip().splitlines()
        if code not in (0, 2) or (code == 2 and len(lines) != 1):
            failures.append(f"{' '.join(cmd)} -> exit {code}: {err.strip()[:300]}")
        elif cmd[0] == "analyze" and (code == 0) == (name in ANALYZE_REFUSED):
            failures.append(f"analyze -> exit {code} ({'expected a refusal' if code == 0 else err.strip()[:300]})")
    assert not failures, "\n".join(failures)


#: The generated configs that analyze must refuse (every other one it must analyse).
ANALYZE_REFUSED = {"compensator=force_shaping"}  # force shaping divides by E_n, zero in free space
