"""TOML configs -> validated models -> a :class:`~strongarm.system.CoupledSystem`.

The schema (every table and key, with units and seed equations) is in
:mod:`strongarm.config_schema`; its reference is ``docs/config.md``.

A config names the paper's symbols as keys (``compensator.Kh``,
``controller.KA``, ``human.d1``).  Every table is validated strictly: unknown
keys, wrong types (a string or a boolean where a number is expected), NaN or
infinite numbers, negative masses, delays or gains where they must be positive
are rejected with a :class:`~strongarm.errors.ConfigError` whose text names the
field, e.g. ``compensator.tau: must be >= 0 (got -0.1)``.

Two model families (top-level ``model``):

``"extender"``
    ``[extender]`` (``type = "velocity_pd" | "position_pd" | "transfer"``),
    ``[human]``, ``[environment]``, ``[compensator]``.
``"fad"``
    The force augmenting device of Gadi et al.: ``[human]`` (servo-reflex),
    ``[device]`` (``M, Kf, g``), ``[controller]`` (``KA, Kd, Kp``).
``"quasipolynomial"``
    A characteristic function given directly: ``[quasipolynomial]`` with
    ``delays = {d1 = 0.1, ...}`` (values, s) and ``terms = [{coeffs = [...],
    multiples = {d1 = 1}}, ...]``; only the stability and delay analyses apply.

Optional: ``[runtime]`` (fields of the C runtime's ``sa_config_t`` that describe
the device: its real limits, sensor ranges, release force...; checked by
``strongarm export-c``), ``[analysis]`` (``gain``: the default ``--gain`` parameter;
``excitation``: ``"u_h"`` or ``"f_ext"``), and ``[variants.NAME]`` tables that
are merged over the base config (a sub-table whose ``type`` differs from the
base's replaces it).  Any value can be overridden: ``--set controller.KA=77``, and a list
entry by its index: ``--set human.S_h.num[2]=80`` (:func:`split_path`).
"""

from __future__ import annotations

import copy
import math
import pickle
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Union

from pydantic import BaseModel, ValidationError

from .config_schema import Config, TFSpec  # the schema: one source for validation and docs/config.md
from .errors import ConfigError, StrongarmError

__all__ = [
    "Config",
    "LoadedConfig",
    "load_config",
    "load_example",
    "example_names",
    "example_path",
    "parse_set",
    "apply_override",
    "validate",
    "build_system",
    "get_path",
    "param_domain",
    "split_path",
    "join_path",
    "PATH_RE",
]

# ----------------------------------------------------------- error messages
_MESSAGES = {
    "extra_forbidden": "unknown key",
    "missing": "missing key",
    "finite_number": "must be a finite number (NaN and inf are not allowed)",
    "float_type": "must be a number",
    "int_type": "must be an integer",
    "string_type": "must be a string",
    "list_type": "must be a list",
    "dict_type": "must be a table",
    "model_type": "must be a table",
    "bool_type": "must be true or false",
}


def _loc_to_path(raw: Any, loc: tuple) -> str:
    """Turn a pydantic location into a config path, dropping union tags."""
    parts: list[str] = []
    node = raw
    for item in loc:
        if isinstance(item, str) and not (isinstance(node, dict) and item in node):
            if isinstance(node, dict) and (node.get("type") == item or node.get("form") == item):
                continue  # discriminated-union tag
            if item in ("TFSpec", "float") or "[" in item or item.startswith("function-"):
                continue  # pydantic's label of a union member
        if isinstance(item, int):
            parts[-1:] = [f"{parts[-1]}[{item}]"] if parts else [f"[{item}]"]
        else:
            parts.append(str(item))
        if isinstance(node, dict):
            node = node.get(item) if isinstance(item, str) else None
        elif isinstance(node, list) and isinstance(item, int) and item < len(node):
            node = node[item]
        else:
            node = None
    return ".".join(parts)


def _members(ann) -> list:
    """The concrete types an annotation allows (``Annotated``, ``Optional`` and unions unwrapped)."""
    import typing

    origin = typing.get_origin(ann)
    if origin is Annotated:
        return _members(typing.get_args(ann)[0])
    if origin is Union or type(ann).__name__ == "UnionType":
        return [m for a in typing.get_args(ann) for m in _members(a)]
    return [] if ann is type(None) else [ann]


def _tables_at(loc: tuple) -> list[type[BaseModel]]:
    """The schema tables a pydantic error location points into (union tags followed)."""
    import typing

    current: list = [Config]
    for item in loc:
        nxt: list = []
        for t in current:
            for m in _members(t):
                origin = typing.get_origin(m)
                if isinstance(m, type) and issubclass(m, BaseModel):
                    fields = m.model_fields
                    if isinstance(item, str) and item in fields:
                        nxt.append(fields[item].annotation)
                    elif any(item in typing.get_args(fields[tag].annotation) for tag in ("type", "form") if tag in fields):
                        nxt.append(m)  # the tag of a discriminated union: stay on this member
                    elif isinstance(item, str) and m.__name__ in item:
                        nxt.append(m)  # pydantic's label of a union member ("function-after[..., TFSpec]")
                elif origin is list and isinstance(item, int):
                    nxt.append(typing.get_args(m)[0])
                elif origin is dict and isinstance(item, str):
                    nxt.append(typing.get_args(m)[1])
                elif origin is list and isinstance(item, str) and item.startswith("list["):
                    nxt.append(m)
        current = nxt
    return [m for t in current for m in _members(t) if isinstance(m, type) and issubclass(m, BaseModel)]


def _unknown_key_message(loc: tuple) -> str:
    """"unknown key" with the nearest allowed key of the same table (difflib), or the allowed keys."""
    import difflib

    bad = str(loc[-1])
    allowed = sorted({f for m in _tables_at(loc[:-1]) for f in m.model_fields})
    if not allowed:
        return "unknown key"
    lower = {a.lower(): a for a in allowed}
    near = difflib.get_close_matches(bad.lower(), list(lower), n=1, cutoff=0.6)
    if near:
        return f"unknown key (did you mean {lower[near[0]]!r}?)"
    return f"unknown key; this table takes {', '.join(allowed)}"


def _format_error(err: ValidationError, raw: dict, origin: str) -> ConfigError:
    errors = err.errors()
    # prefer the most specific message (deepest location); at equal depth an unknown key
    # before the "missing key" it usually causes (a typo: Khh given, Kh missing)
    e = max(errors, key=lambda x: (len(x["loc"]), x["type"] == "extra_forbidden"))
    path = _loc_to_path(raw, e["loc"]) or "config"
    kind = e["type"]
    ctx = e.get("ctx", {}) or {}
    if kind == "extra_forbidden":
        msg = _unknown_key_message(tuple(e["loc"]))
    elif kind in _MESSAGES:
        msg = _MESSAGES[kind]
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = next(iter(ctx.values())) if ctx else "?"
        msg = f"must be {op} {bound}"
    elif kind == "literal_error":
        msg = f"must be one of {ctx.get('expected', '?')}"
    elif kind in ("union_tag_invalid",):
        msg = f"unknown type {ctx.get('tag')!r}; expected one of {ctx.get('expected_tags')}"
        path = path + "." + str(ctx.get("discriminator", "type")).strip("'")
    elif kind == "union_tag_not_found":
        msg = f"missing key ({ctx.get('discriminator', 'type')})".replace("'", "")
    elif kind == "value_error":
        msg = str(ctx.get("error", e["msg"]))
    else:
        msg = e["msg"][0].lower() + e["msg"][1:]
    if "input" in e and kind not in ("missing", "extra_forbidden", "union_tag_not_found") and not isinstance(e["input"], dict):
        got = e["input"]
        if isinstance(got, (int, float, str, bool)) or got is None:
            msg += f" (got {got!r})"
    where = f"{origin}: " if origin else ""
    return ConfigError(f"{where}{msg}" if path == "config" else msg, None if path == "config" else path)


# ------------------------------------------------------------------ loading
@dataclass(frozen=True)
class LoadedConfig:
    """A validated config and the raw mapping it came from (after variant and overrides)."""

    raw: dict
    model: Config
    source: str
    variant: str | None = None
    sets: tuple = ()

    def with_value(self, path: str, value: Any) -> "LoadedConfig":
        raw = copy.deepcopy(self.raw)
        apply_override(raw, path, value)
        return LoadedConfig(raw, validate(raw, self.source), self.source, self.variant, self.sets)

    @property
    def label(self) -> str:
        """The title with the variant and ``--set`` overrides, for reports and figures."""
        label = self.model.title or Path(self.source).name
        extra = ([f"variant {self.variant}"] if self.variant else []) + [
            s if isinstance(s, str) else f"{s[0]}={s[1]}" for s in self.sets
        ]
        return label + (f" [{', '.join(extra)}]" if extra else "")

    def key_of(self, field: str | None) -> str | None:
        """The config key a model-level field of an error stands for: a human model's reflex delay
        ``d1`` (how the analyses name it) is ``human.d1`` here, a quasi-polynomial's delay ``tau``
        is ``quasipolynomial.delays.tau``; any other field is returned as it is."""
        if not field or any(c in field for c in ".[- "):
            return field
        for table in ("human", "quasipolynomial.delays"):
            path = f"{table}.{field}"
            try:
                v = get_path(self.raw, path)
            except (ConfigError, KeyError, TypeError, IndexError):
                continue
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                return path
        return field

    def raw_value(self, path: str):
        """The value at a dotted config path (raises :class:`ConfigError` if unknown)."""
        return get_path(self.raw, path)

    def with_variant(self, name: str) -> "LoadedConfig":
        """The same file and overrides with variant ``name`` merged."""
        return load_config(self.source, self.sets, name)

    def variants(self) -> list[str]:
        return sorted(self.model.variants)


def _deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            b = out[k]
            for tag in ("type", "form"):
                if tag in v and b.get(tag) != v[tag]:
                    out[k] = copy.deepcopy(v)
                    break
            else:
                out[k] = _deep_merge(b, v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def parse_set(text: str, field: str = "--set") -> tuple[str, Any]:
    """``"controller.KA=77"`` -> ``("controller.KA", 77)``; values use TOML syntax
    (a bare word is taken as a string).  ``field`` names the option in errors."""
    if "=" not in text:
        raise ConfigError(f"expected KEY=VALUE, got {text!r}", field)
    key, _, val = text.partition("=")
    key = key.strip()
    val = val.strip()
    if not key or any(not p for p in key.split(".")):
        raise ConfigError(f"bad key {key!r}", field)
    if not val:
        raise ConfigError(f"no value given for {key}", field)
    try:
        value = tomllib.loads(f"v = {val}")["v"]
    except tomllib.TOMLDecodeError:
        if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.\-]*", val):  # a bare word (a name, a config path) is a string
            value = val
        else:
            raise ConfigError(f"cannot parse value {val!r} for {key}", field) from None
    return key, value


_PART = re.compile(r"([^.\[\]]+)((?:\[\d+\])*)")
#: A config path as options write it (``human.K``, ``extender.G_e.num[0]``), for option parsers.
PATH_RE = r"[A-Za-z_][\w\-]*(?:\[\d+\])*(?:\.[A-Za-z_][\w\-]*(?:\[\d+\])*)*"


def split_path(path: str) -> list:
    """``"human.S_h.num[2]"`` -> ``["human", "S_h", "num", 2]``: a config path.

    Table keys are joined by dots; ``[i]`` indexes a list (0-based), so a
    transfer function's coefficients (``extender.G_e.num[0]``, highest power
    first), a pole (``human.S_h.poles[1]``), an entry of a matrix
    (``extender.G_e[0][1].den[2]``) or a term of a quasi-polynomial
    (``quasipolynomial.terms[0].coeffs[1]``) can be set, spread and swept.
    """
    out: list = []
    for part in path.split("."):
        m = _PART.fullmatch(part)
        if m is None:
            raise ConfigError("bad key: a part is empty or its [index] is not a whole number >= 0", path)
        out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return out


def join_path(parts) -> str:
    """Inverse of :func:`split_path`."""
    text = ""
    for p in parts:
        text += f"[{p}]" if isinstance(p, int) else (f".{p}" if text else str(p))
    return text


def _step(node, p, parts, i):
    """``node[p]`` for the walk of a config path, or a ConfigError naming the path so far."""
    here = join_path(parts[: i + 1])
    if isinstance(p, int):
        if not isinstance(node, list):
            raise ConfigError("is not a list, so it cannot be indexed", join_path(parts[:i]))
        if p >= len(node):
            raise ConfigError(f"index {p} is out of range: {join_path(parts[:i])} has {len(node)} entries "
                              f"(0 to {len(node) - 1})", here)
        return node[p]
    if not isinstance(node, dict) or p not in node:
        raise ConfigError("unknown key", here)
    return node[p]


def get_path(raw: dict, path: str):
    """The value at a config path (see :func:`split_path`); raises :class:`ConfigError` if unknown."""
    parts = split_path(path)
    node: Any = raw
    for i, p in enumerate(parts):
        node = _step(node, p, parts, i)
    return node


def apply_override(raw: dict, path: str, value: Any, create: bool = False) -> None:
    """Set ``path`` (see :func:`split_path`) in ``raw``; intermediate tables must exist unless
    ``create`` (then missing ones are made, and validation decides whether they are allowed).
    A list index must name an existing entry (lists are never grown)."""
    parts = split_path(path)
    node = raw
    for i, p in enumerate(parts[:-1]):
        if create and isinstance(node, dict) and p not in node and isinstance(parts[i + 1], str):
            node[p] = {}
        node = _step(node, p, parts, i)
        if not isinstance(node, (dict, list)):
            raise ConfigError("is a value, not a table or a list", join_path(parts[: i + 1]))
    last = parts[-1]
    if isinstance(last, int):
        _step(node, last, parts, len(parts) - 1)  # checks the index
        node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ConfigError("is a list: give an [index]", join_path(parts[:-1]))


def validate(raw: dict, origin: str = "") -> Config:
    """Validate a raw mapping into a :class:`Config` (raises :class:`ConfigError`)."""
    if not isinstance(raw, dict):
        raise ConfigError("a config must be a table", "config")
    raw = dict(raw)
    if raw.get("model") == "fad" and isinstance(raw.get("human"), dict) and "type" not in raw["human"]:
        raw["human"] = {**raw["human"], "type": "servo_reflex"}
    try:
        cfg = Config.model_validate(raw)
    except ValidationError as e:
        raise _format_error(e, raw, origin) from None
    if cfg.simulation is not None:
        from .sim.inputs import from_mapping

        for name in ("input", "load"):
            table = getattr(cfg.simulation, name)
            if table is not None:  # the signal's keys and values, now rather than at the first run
                try:
                    from_mapping(table, f"simulation.{name}", read_file=False)
                except StrongarmError as e:
                    raise ConfigError(e.message, e.field) from None
    return cfg


#: The parsed TOML of the config files read lately, by resolved path, modification time (ns) and
#: size: the designer's server and its side processes load the same file again at every slider
#: event.  A file changed since is parsed again; each caller gets its own copy.
_TOML: dict = {}


#: The deepest nesting of tables and arrays a config may have (the examples' is 4).
MAX_DEPTH = 32


def _depth(node) -> int:
    """How deep ``node``'s dicts and lists nest (iteratively: no recursion limit to meet)."""
    deepest, stack = 0, [(node, 0)]
    while stack:
        n, d = stack.pop()
        deepest = max(deepest, d)
        if d > MAX_DEPTH:
            break
        if isinstance(n, dict):
            stack.extend((v, d + 1) for v in n.values())
        elif isinstance(n, list):
            stack.extend((v, d + 1) for v in n)
    return deepest


def _read_toml(path: Path) -> dict:
    from .textfile import read_text

    try:
        st = path.stat()
        key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    except OSError:
        key = None  # read_text says what is wrong
    if key is not None and key in _TOML:
        return pickle.loads(_TOML[key])
    text = read_text(path, "CONFIG", "config file", ConfigError)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path} is not valid TOML: {e}", "CONFIG") from None
    except RecursionError:  # tomllib's parser recurses per level of nesting
        raise ConfigError(f"{path} nests its tables or arrays too deeply to read", "CONFIG") from None
    if _depth(raw) > MAX_DEPTH:  # what reads it next (validation, merging, the cache) recurses too
        raise ConfigError(f"{path} nests its tables or arrays more than {MAX_DEPTH} deep", "CONFIG")
    if key is not None:
        if len(_TOML) >= 64:
            _TOML.clear()
        _TOML[key] = pickle.dumps(raw)
    return raw


def _part_message(e: ConfigError, key: str) -> str:
    """The message of an error about (a part of) an overridden ``key``, naming the part."""
    if e.field in (None, key):
        return e.message
    if e.message.startswith("unknown key"):  # "unknown key compensatr (did you mean 'compensator'?)"
        return f"unknown key {e.field}{e.message[len('unknown key'):]}"
    return f"{e.field}: {e.message}"


def load_config(path, sets=(), variant: str | None = None) -> LoadedConfig:
    """Read, merge a variant, apply ``--set`` overrides and validate.

    Parameters
    ----------
    path : str or Path
        A TOML file, or the name of a built-in example (``"kazerooni_part2"``).
    sets : sequence of str or (key, value)
        Overrides ``"key=value"``; an unknown key is an error.
    variant : str, optional
        Name of a ``[variants.NAME]`` table to merge over the base.
    """
    p = Path(path)
    if not p.exists():
        if str(path) in example_names():
            p = example_path(str(path))
        elif p.suffix != ".toml" and len(p.parts) == 1:  # meant as an example's name
            raise ConfigError(f"no config file and no built-in example {str(path)!r}; built-in examples: "
                              f"{', '.join(example_names())}", "CONFIG")
    raw = _read_toml(p)
    base_variants = raw.get("variants", {})
    if variant is not None:
        if not isinstance(base_variants, dict) or variant not in base_variants:
            known = sorted(base_variants) if isinstance(base_variants, dict) else []
            raise ConfigError(f"no variant {variant!r} in {p.name}; known: {known}", "--variant")
        raw = _deep_merge({k: v for k, v in raw.items() if k != "variants"}, base_variants[variant])
        raw["variants"] = base_variants
    seen: set[str] = set()
    for item in sets:
        key, value = parse_set(item) if isinstance(item, str) else item
        if key in seen:
            raise ConfigError("given more than once", f"--set {key}")
        seen.add(key)
        if key.split(".")[0] == "variants":
            raise ConfigError("cannot override variants with --set; use --variant", key)
        try:
            get_path(raw, key)
        except ConfigError:
            # a key absent from the file may still be a valid optional field:
            # set it and let validation decide (unknown keys are rejected there)
            failed = None
            try:
                apply_override(raw, key, value, create=True)
            except ConfigError as e:
                failed = e
            try:  # with the tables made so far: is one of them unknown to the schema?
                validate(raw, str(p))
            except ConfigError as e:
                inside = e.field is not None and (key == e.field or key.startswith(e.field + ".")
                                                  or key.startswith(e.field + "["))
                if inside and e.message.startswith("unknown key"):
                    raise ConfigError(_part_message(e, key), f"--set {key}") from None
                if failed is None:
                    raise
            if failed is not None:
                raise ConfigError(_part_message(failed, key), f"--set {key}") from None
            continue
        apply_override(raw, key, value)
    model = validate(raw, str(p))
    for name, v in model.variants.items():
        if not isinstance(v, dict):
            raise ConfigError("a variant must be a table", f"variants.{name}")
    return LoadedConfig(raw=raw, model=model, source=str(p), variant=variant, sets=tuple(sets))


def example_names() -> list[str]:
    return sorted(
        f.name[:-5] for f in resources.files("strongarm.examples").iterdir() if f.name.endswith(".toml")
    )


def example_path(name: str) -> Path:
    f = resources.files("strongarm.examples") / f"{name}.toml"
    if not f.is_file():
        raise ConfigError(f"no built-in example {name!r}; known: {example_names()}", "example")
    return Path(str(f))


def load_example(name: str = "kazerooni_part2", sets=(), variant=None) -> LoadedConfig:
    return load_config(example_path(name), sets, variant)


def _flatten_metadata(meta):
    out = []
    for m in meta:
        if hasattr(m, "metadata"):  # a FieldInfo inside Annotated
            out.extend(m.metadata)
        else:
            out.append(m)
    return out


def domain_text(lo: float, hi: float, lo_open: bool) -> str:
    """``(0, inf)``, ``[0, 1]``: a parameter domain as interval notation."""
    return f"{'(' if lo_open or math.isinf(lo) else '['}{lo:g}, {hi:g}{')' if math.isinf(hi) else ']'}"


def param_domain(cfg: LoadedConfig, path: str) -> tuple[float, float, bool]:
    """``(lo, hi, lo_open)``: the values a scalar parameter may take.

    Read from the field's constraints (``> 0`` -> ``(0, inf)`` open at 0,
    ``>= 0`` -> ``[0, inf)``, unconstrained -> ``(-inf, inf)``).  ``path`` may
    index lists (:func:`split_path`): a transfer-function coefficient
    ``human.S_h.num[2]`` is unconstrained.
    """
    import typing

    value = get_path(cfg.raw, path)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError("is not a scalar number, so it cannot be varied", path)
    node: Any = cfg.model
    ann: Any = None
    for p in split_path(path):
        if isinstance(node, BaseModel):
            if not isinstance(p, str) or p not in type(node).model_fields:
                raise ConfigError("cannot be varied (not a model parameter)", path)
            info = type(node).model_fields[p]
            ann = Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation
            node = getattr(node, p)
        elif isinstance(node, (dict, list)):
            want = dict if isinstance(node, dict) else list
            inner = [m for m in _members(ann) if typing.get_origin(m) is want]
            if not inner:
                raise ConfigError("cannot be varied (not a model parameter)", path)
            ann = typing.get_args(inner[0])[-1]  # dict[str, X] or list[X] -> X
            node = node[p]
        else:
            raise ConfigError("cannot be varied (not a model parameter)", path)
    # the scalar member of the annotation (a TF entry may be a table or a number) and its bounds
    metadata: list = []
    for m in [ann] + ([] if typing.get_origin(ann) is Annotated else _flat_annotated(ann)):
        if typing.get_origin(m) is Annotated and typing.get_args(m)[0] in (float, int):
            metadata = list(typing.get_args(m)[1:])
            break
    lo, hi, lo_open = float("-inf"), float("inf"), True
    for m in _flatten_metadata(metadata):
        if getattr(m, "gt", None) is not None:
            lo, lo_open = float(m.gt), True
        if getattr(m, "ge", None) is not None:
            lo, lo_open = float(m.ge), False
        if getattr(m, "lt", None) is not None:
            hi = float(m.lt)
        if getattr(m, "le", None) is not None:
            hi = float(m.le)
    return lo, hi, lo_open


def _flat_annotated(ann) -> list:
    """The ``Annotated`` members of a union annotation (unwrapped no further)."""
    import typing

    if typing.get_origin(ann) is Union or type(ann).__name__ == "UnionType":
        return [m for a in typing.get_args(ann) for m in ([a] if typing.get_origin(a) is Annotated else _flat_annotated(a))]
    return []


# ----------------------------------------------------------------- building
def _tf(spec, path: str, delay_name: str | None = None):
    from .lti import TF, TFMatrix, as_tf

    if isinstance(spec, list):
        rows = []
        for i, row in enumerate(spec):
            rows.append([_tf(e, f"{path}[{i}][{j}]") for j, e in enumerate(row)])
        try:
            return TFMatrix(rows)
        except StrongarmError as e:
            raise ConfigError(e.message, path) from None
    if isinstance(spec, (int, float)):
        return as_tf(float(spec))
    try:
        if spec.num is not None:
            t = TF(spec.num, spec.den if spec.den is not None else [1.0])
        else:
            def cplx(v):
                return complex(v[0], v[1]) if isinstance(v, list) else complex(v)

            t = TF.from_zpk([cplx(z) for z in spec.zeros or []], [cplx(p) for p in spec.poles or []], spec.gain)
    except StrongarmError as e:
        raise ConfigError(e.message, path) from None
    if spec.delay:
        t = t * TF([1.0], delay=path + ".delay")
    return t


def _tf_delays(spec, path: str) -> dict:
    out = {}
    if isinstance(spec, list):
        for i, row in enumerate(spec):
            for j, e in enumerate(row):
                out.update(_tf_delays(e, f"{path}[{i}][{j}]"))
    elif isinstance(spec, TFSpec) and spec.delay:
        out[path + ".delay"] = float(spec.delay)
    return out


_BLOCK_CACHE: dict[tuple[str, str], Any] = {}


def _cached(kind: str, spec: BaseModel, make):
    """Build a block once per distinct validated spec (parameter sweeps rebuild the
    system for each value; the blocks that do not depend on it are reused)."""
    key = (kind, spec.model_dump_json())
    if key not in _BLOCK_CACHE:
        if len(_BLOCK_CACHE) > 256:
            _BLOCK_CACHE.clear()
        _BLOCK_CACHE[key] = make()
    return _BLOCK_CACHE[key]


#: The tables whose numbers make the model (what an overflow can come from).
_MODEL_TABLES = ("extender", "human", "environment", "compensator", "device", "controller", "quasipolynomial")


def extreme_parameter(model: Config) -> tuple[str, float] | None:
    """The model parameter farthest from 1 in magnitude (``|log10 |x||`` largest; zeros skipped):
    the likely cause when the model's numbers overflow."""
    best: tuple[float, str, float] | None = None

    def walk(node, path):
        nonlocal best
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{path}.{k}" if path else k)
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, f"{path}[{i}]")
        elif isinstance(node, (int, float)) and not isinstance(node, bool) and node != 0 and math.isfinite(node):
            score = abs(math.log10(abs(node)))
            if best is None or score > best[0]:
                best = (score, path, float(node))

    dump = model.model_dump(exclude_none=True)
    for t in _MODEL_TABLES:
        if t in dump:
            walk(dump[t], t)
    return None if best is None else (best[1], best[2])


def extreme_hint(model: Config, decades: float = 0.0) -> tuple[str, str] | None:
    """``(key, hint)`` naming :func:`extreme_parameter` as the likely cause of a numerical failure,
    when it lies more than ``decades`` decades from 1; None otherwise."""
    ext = extreme_parameter(model)
    if ext is None or abs(math.log10(abs(ext[1]))) <= decades:
        return None
    return ext[0], f"the most extreme parameter is {ext[0]} = {ext[1]:g}: is it in a physical range, in the config's units?"


def _raise_overflow(model: Config, what: str):
    culprit = extreme_parameter(model)
    where, value = (culprit[0], f" = {culprit[1]:g}") if culprit else ("config", "")
    raise ConfigError(f"building the model overflows floating point ({what}); the most extreme parameter is "
                      f"{where}{value}: outside any physical range? check the value and its units", where)


def build_system(cfg: LoadedConfig | Config, name: str | None = None):
    """Build the :class:`~strongarm.system.CoupledSystem` a config describes."""
    from .models import compensators as C
    from .models import environment as En
    from .models import extender as X
    from .models import fad
    from .models import human as Hm
    from .system import CoupledSystem

    from .system import check_representable

    loaded = cfg if isinstance(cfg, LoadedConfig) else None
    m = cfg.model if isinstance(cfg, LoadedConfig) else cfg

    def blame():
        return extreme_parameter(m)

    label = name or m.title or (loaded.source if loaded else "")
    try:
        if m.model == "quasipolynomial":
            from .system import QuasiPolynomialSystem

            q = m.quasipolynomial
            qs = QuasiPolynomialSystem.from_terms(
                [(t.coeffs, dict(t.multiples)) for t in q.terms], dict(q.delays), name=label
            )
            check_representable(qs.characteristic, blame)
            return qs
        if m.model == "fad":
            return fad.build(
                human=dict(m.human.model_dump(exclude={"type"})),
                device=m.device.model_dump(),
                controller=m.controller.model_dump(),
                name=label,
                excitation=m.analysis.excitation or "f_ext",
                blame=blame,
            )
        delays: dict[str, float] = {}
        # extender
        e = m.extender
        if e.type in ("velocity_pd", "position_pd"):
            def make_ext():
                a = e.actuator
                if a.form == "fitted":
                    act = X.HydraulicActuator.fitted(**a.model_dump(exclude={"form"}))
                else:
                    act = X.HydraulicActuator.physical(**a.model_dump(exclude={"form"}))
                if e.type == "velocity_pd":
                    return X.velocity_loop(act, **e.loop.model_dump())
                return X.position_loop(act, **e.loop.model_dump())

            ext = _cached("extender", e, make_ext)
        else:
            ext = X.from_transfer(
                _tf(e.G_e, "extender.G_e"), _tf(e.S_eh, "extender.S_eh"), _tf(e.S_en, "extender.S_en")
            )
            for k in ("G_e", "S_eh", "S_en"):
                delays.update(_tf_delays(getattr(e, k), f"extender.{k}"))
        n = ext.n
        # human
        h = m.human
        if h.type == "impedance":
            hum = _cached("human", h, lambda: Hm.impedance(_tf(h.S_h, "human.S_h")))
            delays.update(_tf_delays(h.S_h, "human.S_h"))
        elif h.type == "flesh_muscle":
            hum = _cached("human", h, lambda: Hm.flesh_muscle(h.I_m1, h.gamma, h.phi, h.kappa))
        else:
            hum = _cached("human", h, lambda: Hm.servo_reflex(**h.model_dump(exclude={"type"})))
        # environment
        v = m.environment
        if v.type == "free":
            env = _cached("environment", v, En.free)
        elif v.type == "spring_damper":
            env = _cached("environment", v, lambda: En.spring_damper(v.C, v.K))
        elif v.type == "contact":
            env = _cached("environment", v, lambda: En.contact(v.C, v.K, v.y_c))
        elif v.type == "lifted_mass":
            env = _cached("environment", v, lambda: En.lifted_mass(v.m, v.l, v.g, v.y0))
        else:
            env = _cached("environment", v, lambda: En.transfer(_tf(v.E_n, "environment.E_n")))
            delays.update(_tf_delays(v.E_n, "environment.E_n"))
        # compensator
        c = m.compensator
        if c.type == "first_order":
            comp = C.first_order(c.Kh, c.Kr, c.Kad, c.tau)
        elif c.type == "force_shaping":
            if n != 1:
                raise ConfigError("force shaping is implemented for one degree of freedom", "compensator")
            comp = C.force_shaping(
                c.alpha,
                ext.G_e[0, 0],
                env.E_n if not isinstance(env.E_n, X.TFMatrix) else env.E_n[0, 0],
                c.M_cutoff_rad_s,
                c.realization.n,
                c.realization.frequency_rad_s,
            )
        elif c.type == "impedance_shaping":
            from .lti import TFMatrix

            En_m = None
            if not env.is_free:
                En_m = env.E_n if isinstance(env.E_n, TFMatrix) else TFMatrix.diag([env.E_n] * n)
            comp = C.impedance_shaping(c.masses, ext.G_e, En_m, c.realization.n, c.realization.frequency_rad_s)
        else:
            comp = C.transfer(_tf(c.H1, "compensator.H1"), _tf(c.H2, "compensator.H2"), n=n)
            delays.update(_tf_delays(c.H1, "compensator.H1"))
            delays.update(_tf_delays(c.H2, "compensator.H2"))
        excitation = m.analysis.excitation or "u_h"
        sys = CoupledSystem(
            ext, hum, env, comp, name=label, delays=delays, load=env.f_ext0, excitation=excitation, blame=blame
        )
        sys.well_posed()  # computes Delta, so an overflow is refused here, naming the parameter
        return sys
    except ConfigError:
        raise
    except StrongarmError as e:
        raise ConfigError(e.message, e.field) from None
    except (ArithmeticError, ValueError) as e:  # LinAlgError is a ValueError; OverflowError an ArithmeticError
        import numpy as np

        if not isinstance(e, (ArithmeticError, np.linalg.LinAlgError)) and "inf" not in str(e).lower():
            raise
        _raise_overflow(m, f"{type(e).__name__}: {e}")
