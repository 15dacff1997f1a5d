"""A config with the fitted block replaced (``--into CONFIG -o fitted.toml``).

The given config's table (``cfg.raw``, after ``--set`` and ``--variant``) is copied, the
fitted block is replaced (``[human]`` for the human models, the actuator's
``Kq_over_Dm, omega_e, zeta_e`` for ``actuator`` and ``primary_loop``), and the
result is validated and built with the config loader before it is written, so
a file that is written always loads and analyses.  Comments of the original
are not kept; a header says where the numbers came from.  Variants are
dropped (they were written against the old block).
"""

from __future__ import annotations

import copy
from pathlib import Path

from ..errors import InputError
from .fit import FitResult

__all__ = ["fitted_block", "fitted_raw", "write_fitted_config"]


def _v(result: FitResult, k: str) -> float:
    return float(result.parameters[k].value)


def fitted_block(result: FitResult, raw: dict) -> tuple[str, dict]:
    """``(path, table)``: where the fitted parameters go in ``raw`` and the new table."""
    name = result.model
    if name == "human.impedance":
        spec = {"num": [_v(result, "I"), _v(result, "B"), _v(result, "K")]}
        if "delay" in result.parameters and _v(result, "delay") > 0:
            spec["delay"] = _v(result, "delay")
        return "human", {"type": "impedance", "S_h": spec}
    if name == "human.flesh_muscle":
        return "human", {"type": "flesh_muscle", **{k: _v(result, k) for k in ("I_m1", "gamma", "phi", "kappa")}}
    if name == "human.servo_reflex":
        return "human", {"type": "servo_reflex",
                         **{k: _v(result, k) for k in ("J", "B", "K", "Gp", "Gv", "E", "la", "d1", "d2")}}
    if name in ("actuator", "actuator.G_d", "primary_loop", "primary_loop.S_en"):
        ext = raw.get("extender")
        if not isinstance(ext, dict) or not isinstance(ext.get("actuator"), dict):
            raise InputError("the config has no [extender.actuator] to put the fitted actuator into", "--into")
        old = dict(ext["actuator"])
        if old.get("form", "fitted") == "physical":
            # the physical form cannot hold fitted K_q/D_m, omega_e, zeta_e: switch to the fitted form
            old = {"form": "fitted", "Kp_over_Dm2": old["K_p"] / old["D_m"] ** 2, "D_m": old["D_m"],
                   "V_t": old["V_t"], "beta_e": old["beta_e"], "l_eh": old["l_eh"], "l_en": old["l_en"]}
        if name == "actuator.G_d":
            if "Kq_over_Dm" not in old:
                old["Kq_over_Dm"] = ext["actuator"]["K_q"] / ext["actuator"]["D_m"]
            old.update({k: _v(result, k) for k in ("Kp_over_Dm2", "omega_e", "zeta_e")})
            # tau_d = V_t / (4 beta_e K_p), K_p = Kp_over_Dm2 D_m^2: V_t from the fitted tau_d, beta_e and D_m kept
            old["V_t"] = 4.0 * old["beta_e"] * _v(result, "Kp_over_Dm2") * old["D_m"] ** 2 * _v(result, "tau_d")
            return "extender.actuator", old
        old.update({k: _v(result, k) for k in ("Kq_over_Dm", "omega_e", "zeta_e")})
        return "extender.actuator", old
    raise InputError(f"a {name} model has no block in a strongarm config to replace; --into applies to the human "
                     "models, actuator and primary_loop", "--into")


def fitted_raw(result: FitResult, raw: dict, source: str = "") -> dict:
    """A copy of ``raw`` with the fitted block in place (variants dropped)."""
    out = copy.deepcopy(raw)
    out.pop("variants", None)
    path, table = fitted_block(result, out)
    if path == "human" and out.get("model") == "fad" and table["type"] != "servo_reflex":
        raise InputError('model = "fad" needs a servo-reflex human; fit --model human.servo_reflex', "--into")
    node = out
    parts = path.split(".")
    for p in parts[:-1]:
        node = node[p]
    node[parts[-1]] = table
    title = out.get("title", "")
    out["title"] = (title + " " if title else "") + f"(identified {result.model})"
    if out.get("analysis", {}).get("gain", "").startswith(path + "."):
        gain_key = out["analysis"]["gain"].split(".")[-1]
        if gain_key not in table:
            out["analysis"] = {k: v for k, v in out["analysis"].items() if k != "gain"}
    return out


def write_fitted_config(result: FitResult, cfg, path: Path) -> Path:
    """Write ``cfg`` with the fitted block to ``path`` (already checked for overwriting by the
    CLI) after checking that it loads and builds (:func:`strongarm.configfile.write`)."""
    from ..config import build_system, validate
    from ..configfile import write

    raw = fitted_raw(result, cfg.raw)
    build_system(validate(raw, str(path)))
    header = (f"written by strongarm identify: {result.model} fitted to {result.data.source if result.data else ''}\n"
              f"from the config {cfg.source}; intervals and notes are in the identify report")
    return write(raw, path, force=True, header=header)
