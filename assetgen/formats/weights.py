"""A line file's weights animation as read back (``formats.read_weights``, glTF or USD): the keys an animator's DCC
wrote, played as the file says (``WeightKeys.at``). What ``assetgen edits`` compares."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class WeightKeys:
    """A file's weights animation: per key its time and every shape's weight, played as its interpolation says.

    names : the shapes, in the file's order
    times : (T,) seconds from the animation's first frame
    values : (T, S)
    in_tangents, out_tangents : (T, S) per second, for CUBICSPLINE; else None
    interpolation : "LINEAR", "STEP" or "CUBICSPLINE"
    """

    names: tuple[str, ...]
    times: np.ndarray
    values: np.ndarray
    in_tangents: np.ndarray | None = None
    out_tangents: np.ndarray | None = None
    interpolation: str = "LINEAR"

    def at(self, t: np.ndarray) -> np.ndarray:
        """(len(t), S) weights as a player plays them (glTF 2.0 Appendix C), holding the first and last keys."""
        t = np.clip(np.asarray(t, dtype=np.float64), self.times[0], self.times[-1])
        if len(self.times) == 1:
            return np.repeat(self.values[:1], len(t), axis=0)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        h = (self.times[k + 1] - self.times[k])[:, None]
        s = (t[:, None] - self.times[k][:, None]) / h
        p0, p1 = self.values[k], self.values[k + 1]
        if self.interpolation == "STEP":
            return np.where(s >= 1.0, p1, p0)
        if self.interpolation == "CUBICSPLINE":
            m0, m1 = self.out_tangents[k] * h, self.in_tangents[k + 1] * h
            return ((2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1
                    + (s**3 - s**2) * m1)
        return p0 + s * (p1 - p0)
