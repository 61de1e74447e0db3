"""Series of any length in bounded memory, for plotting a bag as it streams by.

- :class:`Envelope`: the min/max envelope of each column over buckets of consecutive
  samples (the M4 idea): at most ``capacity`` buckets; when they are full, neighbours merge
  and a bucket holds twice as many samples. Every extreme survives (a torque spike of one
  sample is still drawn); with fewer samples than ``capacity`` the samples are exact.
- :class:`Thinned`: every ``stride``-th sample, at most ``capacity`` of them (the stride
  doubles when full): whole rows at nearly even times, for stick figures and paths.

Both take samples in time order, one at a time; memory is O(capacity x columns).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class Envelope:
    """Min/max envelope of ``(t, row)`` samples (module docstring). NaN values are gaps:
    a bucket whose column is NaN throughout draws as a gap."""

    def __init__(self, capacity: int = 2000) -> None:
        if capacity < 2 or capacity % 2:
            raise ValueError(f"capacity {capacity}: must be an even number >= 2")
        self.capacity = capacity
        self.width = 1                          # samples per bucket
        self.count = 0
        self._pending_t: list[float] = []
        self._pending: list[Array] = []
        self._cols: int | None = None
        self._buckets = 0
        self._tmin = self._vmin = self._tmax = self._vmax = np.zeros((0, 0))

    def __bool__(self) -> bool:
        return self.count > 0

    @property
    def columns(self) -> int:
        return self._cols or 0

    def add(self, t: float, row: Array | list[float]) -> None:
        r = np.asarray(row, dtype=float)
        if self._cols is None:
            self._cols = r.size
            shape = (self.capacity, r.size)
            self._tmin, self._vmin = np.empty(shape), np.empty(shape)
            self._tmax, self._vmax = np.empty(shape), np.empty(shape)
        if r.size != self._cols:
            return                               # a sample of another shape: not this series
        self._pending_t.append(t)
        self._pending.append(r)
        self.count += 1
        if len(self._pending) >= self.width:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        t = np.asarray(self._pending_t)
        v = np.vstack(self._pending)
        self._pending_t, self._pending = [], []
        lo = np.where(np.isnan(v), np.inf, v)
        hi = np.where(np.isnan(v), -np.inf, v)
        i_lo, i_hi = lo.argmin(axis=0), hi.argmax(axis=0)
        cols = np.arange(v.shape[1])
        k = self._buckets
        self._tmin[k], self._vmin[k] = t[i_lo], lo[i_lo, cols]
        self._tmax[k], self._vmax[k] = t[i_hi], hi[i_hi, cols]
        self._buckets += 1
        if self._buckets == self.capacity:
            self._merge()

    def _merge(self) -> None:
        half = self.capacity // 2
        for tt, vv, pick in ((self._tmin, self._vmin, np.argmin),
                             (self._tmax, self._vmax, np.argmax)):
            v2 = vv.reshape(half, 2, -1)
            t2 = tt.reshape(half, 2, -1)
            i = pick(v2, axis=1)[:, None, :]
            vv[:half] = np.take_along_axis(v2, i, axis=1)[:, 0, :]
            tt[:half] = np.take_along_axis(t2, i, axis=1)[:, 0, :]
        self._buckets = half
        self.width *= 2

    def column(self, j: int) -> tuple[Array, Array]:
        """(t, value) of column ``j``: two points per bucket in time order (the samples
        themselves while every bucket holds one); NaN where the series has a gap."""
        self._flush()
        k = self._buckets
        tmin, vmin = self._tmin[:k, j], self._vmin[:k, j]
        tmax, vmax = self._tmax[:k, j], self._vmax[:k, j]
        first_min = tmin <= tmax
        t = np.empty(2 * k)
        v = np.empty(2 * k)
        t[0::2] = np.where(first_min, tmin, tmax)
        t[1::2] = np.where(first_min, tmax, tmin)
        v[0::2] = np.where(first_min, vmin, vmax)
        v[1::2] = np.where(first_min, vmax, vmin)
        v[~np.isfinite(v)] = np.nan
        if self.width == 1:                      # exact: one point per sample
            return t[0::2], v[0::2]
        return t, v

    def first_time(self) -> float:
        """The time of the first sample (nan when empty)."""
        self._flush()
        if not self._buckets:
            return float("nan")
        return float(min(self._tmin[0].min(), self._tmax[0].min()))


class Thinned:
    """Every ``stride``-th sample of a series, at most ``capacity`` rows (module docstring)."""

    def __init__(self, capacity: int = 2000) -> None:
        if capacity < 2:
            raise ValueError(f"capacity {capacity}: must be >= 2")
        self.capacity = capacity
        self.stride = 1
        self._seen = 0
        self._t: list[float] = []
        self._rows: list[Array] = []
        self.last: tuple[float, Array] | None = None

    def __bool__(self) -> bool:
        return bool(self._rows)

    def add(self, t: float, row: Array | list[float]) -> None:
        r = np.asarray(row, dtype=float)
        self.last = (t, r)
        if self._seen % self.stride == 0:
            self._t.append(t)
            self._rows.append(r)
            if len(self._rows) == self.capacity:
                self._t, self._rows = self._t[::2], self._rows[::2]
                self.stride *= 2
        self._seen += 1

    def arrays(self) -> tuple[Array, Array]:
        """(t (K,), rows (K, n)) kept, with the last sample always included."""
        t, rows = list(self._t), list(self._rows)
        if self.last is not None and (not t or t[-1] != self.last[0]):
            t.append(self.last[0])
            rows.append(self.last[1])
        return np.asarray(t), np.vstack(rows) if rows else np.zeros((0, 0))
