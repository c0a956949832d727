"""An animator's edits as the joint solve's constraints: each sample of an edited shape weight is one row of
``trajectory.channels.LinearRows``.

A shape weight is affine in the 14 viseme channels (``line.curves.VisemeFit``: w = neutral + blend @ c), so
"w_s(t) = value" is the row ``blend[s] · c(t) = value − neutral[s]``, held within ``EDIT_TOLERANCE``. An
*owned* sample gives the value itself; an *offset* sample rides on the solve without edits:
value = clamp(solved w_s(t) + offset, 0, 1). The spans come from ``line.edits.resolve``, which maps an edits
file's phone anchors onto the line's phones as they are timed now.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ExportError
from ..trajectory.channels import LinearRows

KINDS = ("owned", "offset")  # FaceFX's two: the edited values replace the solve there, or ride on it
EDIT_TOLERANCE = 0.005  # how far the solved weight may stand from an edited one: half the capture's threshold


@dataclass(frozen=True, eq=False)
class ResolvedSpan:
    """One edited span on the line's clock, ready to become rows.

    Parameters
    ----------
    shape : str
        The morph target / blendshape the edit changes.
    kind : str
        "owned" (``values`` are weights) or "offset" (``values`` are added to the solve without edits).
    times : (n,) float
        Seconds on the line's animation clock, increasing.
    values : (n,) float
        The weights (owned) or the changes (offset) at ``times``.
    span : int
        The span's index in its edits file, for the rows' labels.
    """

    shape: str
    kind: str
    times: np.ndarray
    values: np.ndarray
    span: int = 0

    def __post_init__(self) -> None:
        times, values = np.asarray(self.times, dtype=np.float64), np.asarray(self.values, dtype=np.float64)
        if self.kind not in KINDS:
            raise ValueError(f"edit of {self.shape!r}: kind {self.kind!r} is not one of {', '.join(KINDS)}")
        if times.ndim != 1 or times.shape != values.shape or not len(times):
            raise ValueError(f"edit of {self.shape!r}: {times.shape} times for {values.shape} values")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values)) and np.all(np.diff(times) > 0)):
            raise ValueError(f"edit of {self.shape!r}: times must be finite and increase, values finite")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)


def edit_rows(resolved: Sequence[ResolvedSpan], fit, channel_names: Sequence[str],
              solved_weights: Callable[[np.ndarray], np.ndarray] | None = None, tolerance: float = EDIT_TOLERANCE,
              window: tuple[float, float] | None = None) -> LinearRows:
    """The rows that hold each resolved span's shape weight at its samples.

    Parameters
    ----------
    resolved : sequence of ResolvedSpan
        From ``line.edits.resolve`` (its ``spans``; the unresolved ones are reported there).
    fit : line.curves.VisemeFit
        The head's fit (``HeadContext.viseme_fit``): ``names`` (S shapes), ``neutral`` (S,), ``blend`` (S, 14),
        columns in ``VISEMES[1:]`` order, the order of the rows' coefficients.
    channel_names : sequence of str
        The shape names of ``solved_weights``' columns (``Curves.channels``; for the visemes basis ``fit.names``).
    solved_weights : callable, optional
        times (n,) → (n, len(channel_names)) weights of the solve without edits, e.g. ``Curves.sample``; needed
        by offset spans only.
    tolerance : float
        Each row holds the weight within ± this.
    window : (start, end), optional
        The line's clock; samples outside it (a span anchored in a rest that re-timing shortened) are left out.

    Returns
    -------
    LinearRows
        ``lower ≤ blend[s] · c(t) ≤ upper`` per sample, the rows of a span labelled alike (``"edit 0 mouth_A"``),
        each with a slot for the channel that moves the weight furthest the way the edit goes. A value the
        channels cannot reach (each c_v ≥ 0, Σ c_v ≤ 1) is moved to the nearest weight they can.

    Raises
    ------
    ExportError
        A span's shape is not one the channels drive, or an offset span comes without ``solved_weights``.
    """
    names = list(fit.names)
    blend, neutral = np.asarray(fit.blend, dtype=np.float64), np.asarray(fit.neutral, dtype=np.float64)
    columns = list(channel_names)
    parts = []
    for span in resolved:
        if span.shape not in names:
            raise ExportError(f"edit {span.span} changes '{span.shape}', which this line's channels do not drive "
                              f"({', '.join(names)}); resolve with shapes= to report it instead")
        s = names.index(span.shape)
        keep = np.ones(len(span.times), dtype=bool) if window is None else \
            (span.times >= window[0] - 1e-9) & (span.times <= window[1] + 1e-9)
        times, values = span.times[keep], span.values[keep]
        if not len(times):
            continue
        if span.kind == "offset":
            if solved_weights is None:
                raise ExportError(f"edit {span.span} of '{span.shape}' is an offset: it needs the solve without edits "
                                  "(solved_weights)")
            if span.shape not in columns:
                raise ExportError(f"edit {span.span}: the solved weights hold no '{span.shape}' ({', '.join(columns)})")
            solved = np.asarray(solved_weights(times), dtype=np.float64)[:, columns.index(span.shape)]
            values = np.clip(solved + values, 0.0, 1.0)
        # w_s = neutral + blend[s] · c over c ≥ 0, Σ c ≤ 1 (the simplex's corners: 0 and each channel alone)
        reachable = neutral[s] + min(0.0, blend[s].min(initial=0.0)), neutral[s] + max(0.0, blend[s].max(initial=0.0))
        change = np.clip(values, *reachable) - neutral[s]
        # the channel a row needs a slot for: the one that moves the weight furthest the way the edit goes
        slot = np.where(change >= 0, int(np.argmax(blend[s])), int(np.argmin(blend[s])))
        parts.append(LinearRows(times, np.tile(blend[s], (len(times), 1)), change - tolerance, change + tolerance,
                                (f"edit {span.span} {span.shape}",) * len(times), slot=slot.astype(np.int64)))
    return LinearRows.join(parts, blend.shape[1])
