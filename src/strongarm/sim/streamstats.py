"""Exact statistics of a column that is streamed, in memory that does not grow with its length.

A batch of a million samples writes its rows to a file as they come; its
summary still needs the minimum, median and maximum of some columns.
:class:`StreamColumn` keeps the count, min and max, and spills the finite
values to a temporary binary file; the median is then found *exactly* (the
value ``numpy.median`` would return) by bisection on the order-preserving
integer image of the doubles, each step one pass over the file in blocks of
:data:`BLOCK` values (at most 64 passes).
"""

from __future__ import annotations

import os
import tempfile

import numpy as np

__all__ = ["StreamColumn", "BLOCK"]

#: Values read per block when scanning the spill file (8 bytes each).
BLOCK = 1 << 16

_LOW63 = np.int64(0x7FFFFFFFFFFFFFFF)


def _keys(v: np.ndarray) -> np.ndarray:
    """int64 keys ordered like the float64 values (finite values; -0.0 just below 0.0)."""
    b = np.ascontiguousarray(v, np.float64).view(np.int64)
    return b ^ ((b >> 63) & _LOW63)


def _value(k: int) -> float:
    k = np.int64(k)
    b = k ^ ((k >> np.int64(63)) & _LOW63)
    return float(np.array([b], np.int64).view(np.float64)[0])


class StreamColumn:
    """Count, min, median and max of the finite values appended to it (NaN and inf are skipped).

    ``add(values)`` appends a block; ``stats()`` returns ``dict(min=, median=, max=)`` (None
    when no finite value was seen); ``close()`` removes the spill file.
    """

    def __init__(self, folder: str | None = None):
        self.n = 0
        self.min = np.inf
        self.max = -np.inf
        fd, self._path = tempfile.mkstemp(prefix="strongarm-col-", suffix=".f8", dir=folder)
        self._fh = os.fdopen(fd, "wb")

    def add(self, values) -> None:
        v = np.asarray(values, np.float64).ravel()
        v = v[np.isfinite(v)]
        if v.size:
            self.n += int(v.size)
            self.min = min(self.min, float(v.min()))
            self.max = max(self.max, float(v.max()))
            self._fh.write(v.tobytes())

    def _count_le(self, key: int) -> int:
        c = 0
        with open(self._path, "rb") as fh:
            while True:
                buf = fh.read(8 * BLOCK)
                if not buf:
                    return c
                c += int(np.count_nonzero(_keys(np.frombuffer(buf, np.float64)) <= key))

    def kth(self, k: int) -> float:
        """The ``k``-th smallest finite value (0-based)."""
        if not 0 <= k < self.n:
            raise IndexError(k)
        self._fh.flush()
        lo, hi = int(_keys(np.array([self.min]))[0]), int(_keys(np.array([self.max]))[0])
        while lo < hi:  # smallest key with count(<= key) > k
            mid = lo + (hi - lo) // 2
            if self._count_le(mid) > k:
                hi = mid
            else:
                lo = mid + 1
        return _value(lo)

    def median(self) -> float | None:
        if self.n == 0:
            return None
        m = self.n // 2
        if self.n % 2:
            return self.kth(m)
        a, b = self.kth(m - 1), self.kth(m)
        return float(np.mean([a, b]))

    def stats(self) -> dict:
        if self.n == 0:
            return dict(min=None, median=None, max=None)
        return dict(min=self.min, median=self.median(), max=self.max)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
            try:
                os.remove(self._path)
            except OSError:
                pass

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
