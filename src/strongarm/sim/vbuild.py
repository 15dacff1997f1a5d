"""The plant matrices of many samples at once: :func:`strongarm.sim.assemble.assemble` over a chunk.

Building one sample's model (:func:`strongarm.sim.run.config_model`) is mostly the assembly of
its signal equations (:mod:`strongarm.sim.assemble`): the algebraic loop ``S = Kx x + KS S + ...``
solved by an inverse and a dozen small matrix products.  The samples of a batch share the
structure of those equations (the same rows, channels, orders); only the coefficients move.
Here every sample's equations are recorded (its own config and system, the rows realised
per sample through the row cache, so a row a spread does not touch is realised once), and the
loop is solved for the whole chunk with stacked numpy arrays (``np.linalg.inv`` and ``@`` on
``(N, a, b)`` stacks run the same LAPACK/BLAS call per sample as on one sample's matrices).

Used where it applies and checked, not assumed: the reference sample's matrices must come out
equal to its own full build (:func:`chunk_plants` compares them), the controller must be part
of the plant (continuous, no limits: a cut controller is assembled from values that the rest of
the model build reads) and the environment linear; otherwise None, and the batch builds every
model on its own (its notes say which).
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError, NotSupportedError
from ..lti import as_tf
from . import assemble as A

__all__ = ["chunk_plants", "assemble_stacked"]


class _Recorder:
    """Stands in for ``assemble`` in one sample's model build: keeps its equations."""

    def __init__(self):
        self.calls = []

    def __call__(self, equations, external, delay_names=()):
        self.calls.append((equations, list(external), tuple(delay_names)))
        return _Pending()


class Tee(_Recorder):
    """``assemble`` that also keeps its equations (the chunk's first sample, built in full)."""

    def __call__(self, equations, external, delay_names=()):
        super().__call__(equations, external, delay_names)
        return A.assemble(equations, external, delay_names)


class _Pending:
    """The plant of a recorded build (assembled later, with the chunk)."""

    def __getattr__(self, name):
        raise _NotBatchable(f"the model build reads the plant ({name}) before the chunk is assembled")


class _NotBatchable(Exception):
    pass


def _same_terms(terms: dict, ref: dict) -> bool:
    """Are a row's terms those of the reference sample's row: the same objects (blocks the
    builds share) or equal plain numbers?  Then its realised row is the reference's."""
    if terms.keys() != ref.keys():
        return False
    for src, g in terms.items():
        r = ref[src]
        if g is r:
            continue
        if type(g) is not type(r) or not isinstance(g, (int, float)) or g != r:
            return False
    return True


def _rows(equations: dict, names: tuple, ref: tuple | None = None) -> dict:
    """The realised rows of one sample (the first loop of :func:`assemble`, its row cache);
    ``ref``: ``(equations, rows)`` of the chunk's first sample, whose realised row a row with
    the same terms (:func:`_same_terms`) takes without looking its terms up again."""
    rows = {}
    for name, terms in equations.items():
        if ref is not None and name in ref[0] and _same_terms(terms, ref[0][name]):
            rows[name] = ref[1][name]
            continue
        tfs = {}
        for src, g in terms.items():
            t = as_tf(g)
            if t.is_zero:
                continue
            if t.num.names and t.num.names != names:
                t = A.TF._raw(t.num.with_names(names), t.den)
            tfs[src] = t
        key = (name, names, tuple((src, A._qkey(t.num), A._qkey(t.den)) for src, t in tfs.items()))
        row = A._ROW_CACHE.get(key)
        if row is None:
            row = A._realize_row(name, tfs, names)
            if len(A._ROW_CACHE) > 4096:
                A._ROW_CACHE.clear()
            A._ROW_CACHE[key] = row
        rows[name] = row
    return rows


def _same_rows(rows: list) -> bool:
    r0 = rows[0]
    for r in rows[1:]:
        if list(r) != list(r0):
            return False
        for name, row in r.items():
            q = r0[name]
            if row.inputs != q.inputs or row.A.shape != q.A.shape or row.rel_degree != q.rel_degree:
                return False
    return True


def assemble_stacked(equations: list, external: list, delay_names: tuple = ()):
    """:func:`strongarm.sim.assemble.assemble` of ``N`` samples' equations that share one
    structure: ``(structure, mats)`` with ``mats`` the stacked ``Lx, Ld, Lr, Ax, Bd, Br`` of
    shape ``(N, a, b)`` and ``structure`` the sample-independent fields of the
    :class:`~strongarm.sim.assemble.LinearModel`; None when the samples' rows differ in
    structure or a sample's loop is singular (the per-sample build then says why)."""
    names = tuple(sorted(delay_names))
    N = len(equations)
    per = [_rows(equations[0], names)] if equations else []
    per += [_rows(eq, names, (equations[0], per[0])) for eq in equations[1:]]
    if not _same_rows(per):
        return None
    rows = per[0]
    known = set(rows) | set(external)
    for r in rows.values():
        for ch in r.inputs:
            if ch.src not in known:
                return None
    need: set = set()
    for r in rows.values():
        for ch in r.inputs:
            need.add(ch.current())
    for name in rows:
        need.add(A.Channel(name, 0))
    sig_channels = sorted({c for c in need if c.src in rows}, key=lambda c: (c.src, c.k))
    in_channels = sorted({c for c in need if c.src in external}, key=lambda c: (c.src, c.k))
    for c in sig_channels:
        if c.k > 0 and c.k > rows[c.src].rel_degree:
            return None
    delayed = sorted({ch for r in rows.values() for ch in r.inputs if ch.delayed}, key=lambda c: (c.src, c.k, c.exps))
    for ch in delayed:
        if ch.current() not in sig_channels and ch.current() not in in_channels:
            return None
        if ch.current() in in_channels:
            return None  # a delayed external input: assemble() refuses it
    offs, n, state_rows = {}, 0, []
    for name, r in rows.items():
        offs[name] = n
        state_rows.append((name, slice(n, n + r.A.shape[0])))
        n += r.A.shape[0]
    nS, nD, nR = len(sig_channels), len(delayed), len(in_channels)
    sidx = {c: i for i, c in enumerate(sig_channels)}
    didx = {c: i for i, c in enumerate(delayed)}
    ridx = {c: i for i, c in enumerate(in_channels)}

    def stack(name, field):
        return np.ascontiguousarray(np.stack([getattr(p[name], field) for p in per]))

    Ax = np.zeros((N, n, n))
    row_PS, row_Pd, row_Pr = A.row_input_maps(rows, sidx, didx, ridx)
    for name, r in rows.items():
        sl = slice(offs[name], offs[name] + r.A.shape[0])
        Ax[:, sl, sl] = stack(name, "A")
    Kx, KS = np.zeros((N, nS, n)), np.zeros((N, nS, nS))
    Kd, Kr = np.zeros((N, nS, nD)), np.zeros((N, nS, nR))
    for c, i in sidx.items():
        r = rows[c.src]
        sl = slice(offs[c.src], offs[c.src] + r.A.shape[0])
        C0 = np.ascontiguousarray(stack(c.src, "C")[:, 0, :])  # (N, nr)
        if c.k == 0:
            D = stack(c.src, "D")  # (N, m)
            Kx[:, i, sl] = C0
            KS[:, i] += D @ row_PS[c.src]
            Kd[:, i] += D @ row_Pd[c.src]
            Kr[:, i] += D @ row_Pr[c.src]
        else:
            As = stack(c.src, "A")
            CA = C0[:, None, :]
            for _ in range(c.k):
                CA = CA @ As
            Kx[:, i, sl] = CA[:, 0, :]
            if c.k == r.rel_degree:
                CAB = C0[:, None, :]
                for _ in range(c.k - 1):
                    CAB = CAB @ As
                fb = (CAB @ stack(c.src, "B"))[:, 0, :]
                KS[:, i] += fb @ row_PS[c.src]
                Kd[:, i] += fb @ row_Pd[c.src]
                Kr[:, i] += fb @ row_Pr[c.src]
    M = np.eye(nS)[None] - KS
    Minv = np.zeros((N, 0, 0))
    if nS:
        try:
            Minv = np.linalg.inv(M)
        except np.linalg.LinAlgError:
            return None
        cond = np.abs(M).sum(axis=-2).max(axis=-1) * np.abs(Minv).sum(axis=-2).max(axis=-1)
        if not np.all(np.isfinite(Minv)) or np.any(cond > 1e12):
            return None
    Lx, Ld, Lr = Minv @ Kx, Minv @ Kd, Minv @ Kr
    Bd, Br = np.zeros((N, n, nD)), np.zeros((N, n, nR))
    for name, r in rows.items():
        if not r.A.shape[0]:
            continue
        sl = slice(offs[name], offs[name] + r.A.shape[0])
        B = stack(name, "B")
        BPS = B @ row_PS[name]
        Ax[:, sl, :] += BPS @ Lx
        Bd[:, sl, :] += BPS @ Ld + B @ row_Pd[name]
        Br[:, sl, :] += BPS @ Lr + B @ row_Pr[name]
    structure = dict(n=n, signals=sig_channels, inputs=in_channels, delayed=delayed, delay_names=names,
                     state_rows=state_rows)
    return structure, (Lx, Ld, Lr, Ax, Bd, Br)


def chunk_plants(job: dict, ref, a: int, b: int, sample_config, ref_calls: list):
    """The models of samples ``[a, b)`` (``ref``: sample ``a``'s, built in full through a
    :class:`Tee` whose ``calls`` are ``ref_calls``) with their plants assembled together:
    ``(models, None)``, or ``(None, reason)`` where the batch build does not apply."""
    from .run import config_model

    if ref.controller is not None:
        return None, "the controller is cut out of the plant (sampled or limited)"
    if ref.nonlinear is not None:
        return None, "a nonlinear load"
    cfg, params = job["cfg"], job["params"]
    if len(ref_calls) != 1:
        return None, "the reference build assembled more than one model"
    eqs, models = [ref_calls[0]], [ref]
    try:
        for i in range(a + 1, b):
            rec = _Recorder()
            m = config_model(sample_config(cfg, params, i), job["Ts"], assembler=rec)
            if len(rec.calls) != 1 or m.controller is not None or m.nonlinear is not None:
                return None, "a sample's model has another structure"
            eqs.append(rec.calls[0])
            models.append(m)
    except _NotBatchable as e:
        return None, str(e)
    external, names = eqs[0][1], eqs[0][2]
    if any(e[1] != external or e[2] != names for e in eqs):
        return None, "the samples' models have other inputs or delays"
    try:
        out = assemble_stacked([e[0] for e in eqs], external, names)
    except (ModelError, NotSupportedError):
        out = None
    if out is None:
        return None, "the samples' equations do not share one structure"
    st, mats = out
    P = ref.plant
    if (st["signals"] != P.signals or st["inputs"] != P.inputs or st["delayed"] != P.delayed or st["n"] != P.n
            or not all(np.array_equal(M[0], getattr(P, k))
                       for M, k in zip(mats, ("Lx", "Ld", "Lr", "Ax", "Bd", "Br")))):
        return None, "the stacked assembly of the first sample differs from its own build"
    keys = ("Lx", "Ld", "Lr", "Ax", "Bd", "Br")
    for k, m in enumerate(models):
        m.plant = A.LinearModel(**st, **{name: mats[j][k] for j, name in enumerate(keys)})
    models[0] = ref
    return models, None
