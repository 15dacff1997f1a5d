"""Private helpers for real polynomials stored highest power first.

The convention is numpy's and python-control's: ``c[0] s^n + ... + c[n]``.
Everything here is exact arithmetic on float coefficients (no tolerance, no
cancellation) except :func:`roots`, which scales the variable before solving
the companion eigenvalue problem and polishes each root by Newton steps on the
unscaled polynomial.
"""

from __future__ import annotations

import numpy as np

ZERO = np.zeros(1)


def as_poly(c) -> np.ndarray:
    """Coefficient array (float or complex), highest first, leading zeros removed."""
    a = np.atleast_1d(np.asarray(c))
    if a.ndim != 1:
        raise ValueError("polynomial coefficients must be a 1-D sequence")
    if a.dtype.kind not in "fc":
        a = a.astype(float)
    return trim(a)


def trim(c: np.ndarray) -> np.ndarray:
    """Remove exact leading zeros; the zero polynomial is ``[0.]``."""
    nz = np.flatnonzero(c)
    if nz.size == 0:
        return np.zeros(1, dtype=c.dtype)
    return c[nz[0]:]


def is_zero(c: np.ndarray) -> bool:
    return not c.any()


def degree(c: np.ndarray) -> int:
    """Degree; the zero polynomial has degree -1."""
    c = trim(c)
    return -1 if is_zero(c) else len(c) - 1


def add(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    if len(a) < len(b):
        a, b = b, a
    out = a.astype(np.result_type(a, b), copy=True)
    out[len(a) - len(b):] += b
    return trim(out)


def sub(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return add(a, -b)


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return trim(np.convolve(a, b))


def polyval(c: np.ndarray, s):
    """Horner evaluation, vectorised over ``s``."""
    s = np.asarray(s)
    out = np.zeros(s.shape, dtype=np.result_type(c, s, complex) if np.iscomplexobj(s) else np.result_type(c, s))
    for ck in c:
        out = out * s + ck
    return out


def derivative(c: np.ndarray) -> np.ndarray:
    n = len(c) - 1
    if n <= 0:
        return np.zeros(1, dtype=c.dtype)
    return trim(c[:-1] * np.arange(n, 0, -1))


def trailing_zeros(c: np.ndarray) -> int:
    """Number of exact roots at ``s = 0`` (exact zero trailing coefficients)."""
    c = trim(c)
    if is_zero(c):
        return 0
    k = 0
    while c[len(c) - 1 - k] == 0:
        k += 1
    return k


def scale_factor(c: np.ndarray) -> float:
    """A ``rho`` such that ``p(rho t)`` has coefficients of similar size.

    ``rho`` is the geometric mean of the root magnitudes,
    ``(|c_n| / |c_0|)^(1/n)``, computed after removing roots at zero.
    """
    c = trim(c)
    c = c[: len(c) - trailing_zeros(c)]
    n = len(c) - 1
    if n <= 0:
        return 1.0
    return float((abs(c[-1]) / abs(c[0])) ** (1.0 / n))


def roots(c, polish: int = 2) -> np.ndarray:
    """Roots of a real or complex polynomial, robust to wide coefficient ranges.

    Exact zero trailing coefficients give exact roots at 0.  The variable is
    scaled by :func:`scale_factor` so the companion matrix is well balanced,
    its eigenvalues are computed by LAPACK (which balances once more), and
    each root is refined by ``polish`` Newton steps on the unscaled
    polynomial (a step is kept only if it reduces ``|p|``).
    """
    c = as_poly(c)
    if is_zero(c):
        raise ValueError("the zero polynomial has no finite set of roots")
    nz = trailing_zeros(c)
    core = c[: len(c) - nz]
    n = len(core) - 1
    if n == 0:
        return np.zeros(nz, dtype=complex)
    rho = scale_factor(core)
    # p(rho t) = sum_k c_k rho^(n-k) t^(n-k); the factor rho^(-n/2) keeps it in range
    scaled = core * rho ** (np.arange(n, -1, -1) - n / 2.0)
    scaled = scaled / scaled[0]
    r = np.roots(scaled).astype(complex) * rho
    if polish:
        dc = derivative(core)
        for _ in range(polish):
            p = polyval(core, r)
            dp = polyval(dc, r)
            ok = dp != 0
            step = np.zeros_like(r)
            step[ok] = p[ok] / dp[ok]
            cand = r - step
            better = np.abs(polyval(core, cand)) < np.abs(p)
            r = np.where(better, cand, r)
    return np.concatenate([r, np.zeros(nz, dtype=complex)])


def from_roots(r, k: float = 1.0) -> np.ndarray:
    """Real polynomial ``k * prod(s - r_i)``; complex roots must come in pairs."""
    r = np.asarray(r, dtype=complex)
    c = np.poly(r) if r.size else np.ones(1)
    if np.iscomplexobj(c):
        if np.max(np.abs(c.imag), initial=0.0) > 1e-9 * max(np.max(np.abs(c.real)), 1.0):
            raise ValueError("complex roots must come in conjugate pairs")
        c = c.real
    return trim(np.asarray(c, dtype=float) * k)


def to_str(c: np.ndarray, var: str = "s", fmt: str = ".6g") -> str:
    """``"0.18 s^2 - 5.886 s + 1"``: zero terms (also ``-0.0``) left out, each sign written once
    (never ``"+ -"`` or ``"-0"``); the zero polynomial is ``"0"``."""
    c = trim(np.asarray(c))
    n = len(c) - 1
    parts = []
    for i, ck in enumerate(c):
        if ck == 0 and n > 0:
            continue
        p = n - i
        mag = format(abs(ck), fmt) if np.isrealobj(c) else format(ck, fmt)
        term = mag if p == 0 else (f"{mag} {var}" if p == 1 else f"{mag} {var}^{p}")
        sign = "-" if np.isrealobj(c) and ck < 0 else "+"
        parts.append((sign, term))
    if not parts:
        return "0"
    s = ("-" if parts[0][0] == "-" else "") + parts[0][1]
    for sign, term in parts[1:]:
        s += f" {sign} {term}"
    return s
