"""Figures (matplotlib, Agg): the small-gain bound, root locus and amplification.

* ``bound`` — Part II Figs 5-6 (``|H1|`` against its bound, for the config and
  each variant) or, when ``H2 != 0``, Part I Fig. 12 (both sides of ineq. 34).
* ``rootlocus`` — Part II Fig. 11: force-loop poles as the gain varies.
* ``amplification`` — Part II Fig. 12: static ``|f_en/f_eh|`` against the
  gain, and ``|f_en/f_eh|`` over frequency.

Each function draws on the axes it is given and returns nothing; :func:`plot`
makes a file.  Numbers come from :mod:`strongarm.analysis`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError

__all__ = ["config_label", "plot", "plot_run", "plot_delay_map", "draw_delay_map", "plot_critical_sweep", "draw_critical_sweep", "plot_map_sweep", "draw_map_sweep", "draw_run", "draw_bound", "draw_rootlocus", "draw_amplification", "new_figure", "save"]


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def new_figure(ncols: int = 1, width: float = 6.4, height: float = 4.2, nrows: int = 1, sharex: bool = False):
    """A figure of ``nrows`` x ``ncols`` panels, each ``width`` x ``height`` inches, and its axes
    as a flat list in row-major order."""
    plt = _mpl()
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), squeeze=False, sharex=sharex)
    return fig, [ax for row in axes for ax in row]


def save(fig, path: Path) -> None:
    plt = _mpl()
    fig.tight_layout()
    kw = {"metadata": {"Software": None}} if str(path).endswith(".png") else {}
    fig.savefig(path, dpi=110, **kw)
    plt.close(fig)


def config_label(cfg) -> str:
    """The config's title with its variant and ``--set`` overrides, for figure titles."""
    return cfg.label


def _gain(cfg, gain):
    from ..config import param_domain

    g = gain or cfg.model.analysis.gain
    if not g:
        raise ConfigError("no parameter to vary: give --gain KEY or set [analysis] gain", "--gain")
    param_domain(cfg, g)  # an unknown key or a non-scalar field is rejected, naming it
    return g


def draw_bound(ax, cfg, gain: str | None = None) -> None:
    """|H1| against its small-gain bound, or both sides of Part I ineq. 34."""
    from ..analysis.small_gain import h1_bound, small_gain, small_gain_interval
    from ..config import build_system

    system = build_system(cfg)
    sg = small_gain(system)
    w = np.logspace(math.log10(sg.omega[0]), math.log10(sg.omega[-1]), 600)
    H2zero = system.n == 1 and system.blocks["H2"][0, 0].is_zero
    g = _gain(cfg, gain) if (gain or cfg.model.analysis.gain) else None
    if H2zero:
        h1, b = h1_bound(system, w)
        ax.loglog(w, b, "k-", lw=1.6, label=f"bound ({cfg.variant or system.environment.kind})")
        for name in cfg.variants() if cfg.variant is None else []:
            vs = build_system(cfg.with_variant(name))
            _, bv = h1_bound(vs, w)
            ax.loglog(w, bv, "k--", lw=1.2, label=f"bound ({name})")
        label = f"|H1| ({g} = {cfg.raw_value(g):g})" if g else "|H1|"
        ax.loglog(w, h1, "C0-", lw=1.4, label=label)
        if g:
            iv = small_gain_interval(cfg, g)
            if iv.range is not None and iv.range[1] is not None:
                h1b, _ = h1_bound(build_system(cfg.with_value(g, iv.range[1])), w)
                ax.loglog(w, h1b, "C3:", lw=1.4, label=f"|H1| at the limit {g} = {iv.range[1]:.4g}")
        ax.set_ylabel("magnitude")
        ax.set_title("Small-gain bound on |H1|")
    else:
        ax.loglog(sg.omega, sg.lhs, "C0-", label="LHS " + ("|G_e H1 S_h + G_e H2 E_n|" if sg.form == "siso" else "sigma_max"))
        ax.loglog(sg.omega, sg.rhs, "k-", label="RHS " + ("|1 + S_eh S_h + S_en E_n|" if sg.form == "siso" else "sigma_min"))
        if g:
            iv = small_gain_interval(cfg, g)
            if iv.range is not None:
                for end, style in zip(iv.range, ("C3:", "C2:")):
                    if end is not None and end > 0:
                        s2 = small_gain(build_system(cfg.with_value(g, end)))
                        ax.loglog(s2.omega, s2.lhs, style, label=f"LHS at {g} = {end:.4g}")
        ax.set_ylabel("magnitude")
        ax.set_title("Small-gain condition: LHS < RHS")
    ax.set_xlabel("frequency (rad/s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)


def draw_rootlocus(ax, cfg, gain: str | None = None, values=None) -> None:
    """Force-loop poles against the gain (Part II Fig. 11), crossings marked."""
    from ..analysis.exact import root_locus, stable_interval

    from ..config import build_system

    g = _gain(cfg, gain)
    base = build_system(cfg)
    if g.split(".")[-1] in base.force_characteristic.names:
        raise ConfigError("is a delay: a root locus follows polynomial roots; see `strongarm delays`, or "
                          f"`strongarm analyze --gain {g}` for its stable interval", g)
    active = {k: v for k, v in base.delays.items() if v}
    if active:
        raise ConfigError("a root locus is drawn for a delay-free system; the config has "
                          + ", ".join(f"{k} = {v:g} s" for k, v in active.items()), g)
    p0 = cfg.raw_value(g)
    iv = stable_interval(cfg, g)
    hi = iv.range[1] if iv.range is not None and iv.range[1] is not None else None
    if values is None:
        top = 2.0 * hi if hi else 10.0 * (abs(p0) if p0 else 1.0)
        lo = iv.range[0] if iv.range is not None and iv.range[0] is not None else 0.0
        base = max(lo, top * 1e-3) if lo <= 0 else lo
        values = np.unique(np.concatenate([np.linspace(0.0 if lo <= 0 else base, top, 300), [p0]]))
        from ..config import param_domain

        dlo, dhi, lo_open = param_domain(cfg, g)
        values = values[(values > dlo) | ((values == dlo) & (not lo_open))]
        values = values[values <= dhi]
    rl = root_locus(cfg, g, values)
    pts = np.concatenate([np.column_stack([np.full(r.size, v), r.real, r.imag]) for v, r in zip(rl.values, rl.roots)])
    sc = ax.scatter(pts[:, 1], pts[:, 2], c=pts[:, 0], s=4, cmap="viridis")
    ax.figure.colorbar(sc, ax=ax, label=g)
    r0 = [r for v, r in zip(rl.values, rl.roots) if v == p0]
    if r0:
        ax.plot(r0[0].real, r0[0].imag, "kx", ms=7, label=f"{g} = {p0:g}")
    if hi:
        w = iv.crossing_frequency_rad_s[1]
        if w:
            ax.plot([0, 0], [w, -w], "ro", ms=6, label=f"crossing at {g} = {hi:.4g}, {w:.4g} rad/s")
    ax.axvline(0.0, color="k", lw=0.8)
    re = pts[:, 1]
    span = np.percentile(np.abs(re), 90) if re.size else 1.0
    ax.set_xlim(-1.5 * span, max(0.5 * span, float(np.max(re)) * 1.2 if re.size else 1.0))
    ax.set_xlabel("real part (1/s)")
    ax.set_ylabel("imaginary part (rad/s)")
    ax.set_title(f"Root locus of the force loop against {g}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")


def draw_amplification(axes, cfg, gain: str | None = None) -> None:
    """Static |f_en/f_eh| against the gain (Part II Fig. 12) and over frequency."""
    from ..analysis.amplification import AFFINE_TOL, amplification, stable_range_values, static_slope
    from ..analysis.exact import stable_interval
    from ..config import build_system

    g = _gain(cfg, gain)
    p0 = cfg.raw_value(g)
    iv = stable_interval(cfg, g)
    if iv.range is None:
        raise ConfigError(f"the system is unstable at {g} = {p0:g}: no stable range to draw the "
                          "static amplification over", g)
    vals = stable_range_values(p0, iv, 40)
    sl = static_slope(cfg, g, vals)
    # over frequency: drawn on the second axes, and it tells a zero static ratio from free space
    amp = amplification(build_system(cfg)) if len(axes) > 1 or not np.any(sl.static) else None
    if not np.any(sl.static):
        if not np.any(amp.ratio):
            raise ConfigError(
                "f_en / f_eh is zero at every frequency (free space: E_n = 0, there is no environment force to "
                "amplify); use a constrained environment (e.g. --variant constrained) or [analysis] "
                'excitation = "f_ext" (a held load)', "--what")
    ax0 = axes[0]
    ax0.plot(sl.values, sl.static, "C0o", ms=3, label="static |f_en / f_eh|")
    if sl.max_deviation <= AFFINE_TOL:  # the line is drawn only where the dependence is affine (Part II eq. 14)
        ax0.plot(sl.values, sl.slope * sl.values + sl.intercept, "k-", lw=0.8,
                 label=f"affine: slope {sl.slope:.4g}, intercept {sl.intercept:.3g}")
    ax0.set_xlabel(g)
    ax0.set_ylabel("static |f_en / f_eh|")
    ax0.set_title(f"Static amplification over the stable range of {g}")
    ax0.grid(True, alpha=0.3)
    ax0.legend(fontsize=8)
    if len(axes) > 1:
        ax1 = axes[1]
        ax1.loglog(amp.omega, np.maximum(amp.ratio, 1e-300), "C0-")
        ax1.set_xlabel("frequency (rad/s)")
        ax1.set_ylabel("|f_en / f_eh|")
        ax1.set_title(f"Amplification over frequency ({g} = {p0:g})")
        ax1.grid(True, which="both", alpha=0.3)


def plot(cfg, what: str, path: Path, gain: str | None = None) -> None:
    """Draw figure ``what`` for a loaded config into ``path``."""
    if what == "bound":
        fig, (ax,) = new_figure()
        draw_bound(ax, cfg, gain)
    elif what == "rootlocus":
        fig, (ax,) = new_figure(width=6.8)
        draw_rootlocus(ax, cfg, gain)
    elif what == "amplification":
        fig, axes = new_figure(ncols=2, width=5.2)
        draw_amplification(axes, cfg, gain)
    else:
        raise ConfigError(f"unknown figure {what!r}", "--what")
    fig.suptitle(config_label(cfg), fontsize=9)
    save(fig, path)


def draw_run(axes, run, title: str = "", force_unit: str = "") -> None:
    """Forces and motion of a simulated run (Part II Figs 7-10, Gadi et al. Figs 6-8).

    ``axes`` holds three axes: ``f_eh`` (the person's force), ``f_en`` (the
    load's force; often a hundred times larger, hence its own axis) and the
    extender's motion ``y_e``, ``v_e``.
    """
    r = run.result
    ax_h, ax_n, ax_y = axes
    unit = f" ({force_unit})" if force_unit else ""
    for ax, name, style, what in ((ax_h, "f_eh", "C0-", "person"), (ax_n, "f_en", "C3-", "environment")):
        if name in r.signals:
            ax.plot(r.t, r.signals[name], style, lw=1.0, label=name)
            ax.legend(fontsize=8, loc="upper right")
        else:
            ax.text(0.5, 0.5, f"{name} is not an output of this model", transform=ax.transAxes,
                    ha="center", va="center", fontsize=8)
        ax.set_ylabel(f"{name}, {what}{unit}", fontsize=8)
        ax.grid(True, alpha=0.3)
    if title:
        ax_h.set_title(title, fontsize=10)
    ax_y.plot(r.t, r.signals["y_e"], "k-", lw=1.0, label="y_e")
    ax_v = ax_y.twinx()
    ax_v.plot(r.t, r.signals["v_e"], "C2-", lw=0.8, label="v_e")
    ax_y.set_xlabel("time (s)")
    ax_y.set_ylabel("y_e, position", fontsize=8)
    ax_v.set_ylabel("v_e, velocity", color="C2", fontsize=8)
    ax_y.grid(True, alpha=0.3)


def plot_run(run, path: Path, title: str = "", force_unit: str = "") -> None:
    plt = _mpl()
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.6), sharex=True)
    draw_run(axes, run, title, force_unit)
    save(fig, path)


def draw_delay_map(ax, m, points=None, title: str = "") -> None:
    """Two-delay crossing curves (colour: crossing frequency), the stable set shaded from the
    map's root counts (every region with no unstable root, whether or not connected to the
    origin), and optional labelled points (Gadi et al. Fig. 4)."""
    import matplotlib
    import matplotlib.colors as mcolors
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = []
    rc = m.region
    if rc is not None:
        mask = rc.stable_mask(rows=800)
        if mask.any():
            img = np.ma.masked_where(~mask, np.ones(mask.shape))
            ax.imshow(img, origin="lower", extent=(0.0, m.d1_max, 0.0, m.d2_max), aspect="auto",
                      cmap=mcolors.ListedColormap(["C2"]), alpha=0.2, interpolation="nearest", zorder=0)
            handles.append(Patch(color="C2", alpha=0.2, label="stable (no root in Re s > 0)"))
    ws = np.concatenate([c.points[:, 2] for c in m.curves]) if m.curves else np.array([1.0])
    norm = mcolors.Normalize(vmin=float(np.min(ws)), vmax=float(np.max(ws)))
    sc = None
    for c in m.curves:
        sc = ax.scatter(c.points[:, 0], c.points[:, 1], c=c.points[:, 2], s=2, cmap="plasma", norm=norm)
    if sc is not None:
        ax.figure.colorbar(sc, ax=ax, label="crossing frequency (rad/s)")
        handles.append(Line2D([], [], ls="", marker="o", ms=3, color=matplotlib.colormaps["plasma"](0.5),
                              label="crossing curves (roots on the imaginary axis)"))
    if m.stable_at_origin and m.curves:
        from ..analysis.delays import stable_square

        sq = stable_square(m)
        if sq.d_s is not None:
            d = sq.d_s
            (ln,) = ax.plot([0, d, d, 0], [d, d, 0, 0], "k--", lw=0.8,
                            label=f"stable for every {m.names[0]}, {m.names[1]} <= {d:.4g} s")
            handles.append(ln)
    if points:
        for name, (a, b) in points.items():
            ok = bool(m.stable(a, b))
            ax.plot(a, b, "o" if ok else "x", color="k", ms=5)
            ax.annotate(name, (a, b), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlim(0, m.d1_max)
    ax.set_ylim(0, m.d2_max)
    ax.set_xlabel(f"{m.names[0]} (s)")
    ax.set_ylabel(f"{m.names[1]} (s)")
    head = title or "Stability crossing curves"
    if not m.curves:
        head += ("\n" if title else " ") + "(no crossing curve in the box: " + (
            "stable throughout)" if rc is not None and mask.all() else "stability does not change in it)")
    ax.set_title(head, fontsize=10)
    ax.grid(True, alpha=0.3)
    if handles:
        ax.legend(handles=handles, fontsize=8, loc="upper right")


def plot_delay_map(m, path: Path, system=None, points=None, title: str = "") -> None:
    fig, (ax,) = new_figure(width=6.8)
    if points is None and system is not None:
        conf = {n: system.delays.get(n, 0.0) for n in m.names}
        points = {"configured": (conf[m.names[0]], conf[m.names[1]])}
    draw_delay_map(ax, m, points, title)
    save(fig, path)


def _values_text(key: str, vals) -> str:
    vals = [f"{v:g}" for v in vals]
    return f"{key} = " + (", ".join(vals) if len(vals) <= 6 else ", ".join(vals[:5]) + f", ... ({len(vals)} values)")


def draw_critical_sweep(ax, sw, key: str, title: str = "") -> None:
    """Critical delay (``d1 = d2``) against the swept parameter (Gadi et al. Fig. 3); ``key`` names it
    on the axis.  Values without a critical delay (stable for every delay, or not stable without
    delay) are marked on the axis and named in the legend."""
    y = np.asarray(sw.critical_delay_s, float)
    has = np.isfinite(y)
    if np.any(has):
        ax.plot(sw.values, y, "C0-", label="critical delay, d1 = d2")
    every = np.array([r.stable_for_all_delays for r in sw.results], dtype=bool)
    unstable0 = ~np.asarray(sw.stable_at_zero, bool)
    for sel, mark, what in ((every & ~has, "C2^", "stable for every delay"),
                            (unstable0 & ~has, "C3v", "unstable without delay"),
                            (~has & ~every & ~unstable0, "kx", "no crossing found")):
        if np.any(sel):
            ax.plot(sw.values[sel], np.zeros(int(sel.sum())), mark, ms=4, clip_on=False,
                    label=f"no critical delay ({what}): {_values_text(key, sw.values[sel])}")
    ax.set_xlabel(key)
    ax.set_ylabel("critical delay, d1 = d2 (s)")
    head = title or f"Critical delay against {key}"
    if not np.any(has):
        head += "\n(no value has a critical delay)"
        ax.set_ylim(0.0, 1.0)
    ax.set_title(head, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)


def plot_critical_sweep(sw, key: str, path: Path, title: str = "") -> None:
    fig, (ax,) = new_figure()
    draw_critical_sweep(ax, sw, key, title)
    save(fig, path)


def draw_map_sweep(ax, sw, key: str, title: str = "", every: int | None = None) -> None:
    """Two-delay crossing curves for every ``every``-th swept value (Gadi et al. Fig. 5); ``key`` names
    the parameter in the legend.  Values drawn without a crossing curve in the box are named in the
    legend (and in the title when none has one)."""
    import matplotlib
    from matplotlib.lines import Line2D

    vals = sw.values
    every = every or max(1, len(vals) // 8)
    cmap = matplotlib.colormaps["viridis"]
    shown = list(range(0, len(vals), every))
    none = []
    for i in shown:
        m = sw.maps[i]
        color = cmap(i / max(1, len(vals) - 1))
        if not m.curves:
            none.append(vals[i])
        for j, c in enumerate(m.curves):
            ax.plot(c.points[:, 0], c.points[:, 1], "-", color=color, lw=1.0, label=f"{key} = {vals[i]:g}" if j == 0 else None)
    ax.set_xlabel(f"{sw.maps[0].names[0]} (s)")
    ax.set_ylabel(f"{sw.maps[0].names[1]} (s)")
    ax.set_xlim(0, sw.maps[0].d1_max)
    ax.set_ylim(0, sw.maps[0].d2_max)
    head = title or f"Crossing curves against {key}"
    if len(none) == len(shown):
        head += "\n(no crossing curve in the box for any value shown)"
    ax.set_title(head, fontsize=10)
    ax.grid(True, alpha=0.3)
    handles, _labels = ax.get_legend_handles_labels()
    if none:
        handles.append(Line2D([], [], ls="", label=f"no crossing in the box: {_values_text(key, none)}"))
    if handles:
        ax.legend(handles=handles, fontsize=7)


def plot_map_sweep(sw, key: str, path: Path, title: str = "", every: int | None = None) -> None:
    fig, (ax,) = new_figure(width=6.8)
    draw_map_sweep(ax, sw, key, title, every)
    save(fig, path)
