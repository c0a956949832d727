"""A line's solved trajectory → channel weights in [0, 1] that engines and DCCs accept, as exact curves.

Blender's glTF and USD importers clamp shape-key values to [0, 1], so signed PC weights cannot be
exported as they are. Two bases:

- ``visemes`` (default): one channel per head blendshape the binding uses, as animators expect. The
  channels are what the joint solve (``trajectory.joint``) solved: each viseme weight is a cubic B-spline
  inside the convex hull of the artist's visemes, and each shape weight is a fixed linear blend of them
  (the binding's recipes), so a B-spline too, in [0, 1] at every t.
- ``pcs`` (exact per-PC): PC j becomes two targets ±κ s_j e_j, where u_j is the normalised trajectory
  (``targets``). Their weights are the B-splines of u_j's control points split by sign, max(0, ±X)/κ:
  both ≥ 0, smooth, and their difference is u_j/κ, so base + Σ = mean + E b(t) exactly.

Either way the keys are the curves' own values and derivatives (glTF CUBICSPLINE) at every knot and every
frame of ``fps``, so the spec's Hermite formula reproduces the B-spline exactly, and a consumer that drops
the tangents and sets its own handles (Blender's importer) lands within 1e-5 of it.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ExportError
from ..head.basis import Basis
from ..head.binding import BoundVisemes
from ..head.model import BlendShape, HeadRig
from ..head.visemes import VISEMES
from ..targets.build import LineTargets, normalisation
from ..trajectory.joint import ChannelSolution
from ..trajectory.solve import Trajectory
from ..trajectory.spline import basis_rows, derivative, evaluate, evaluate_rows
from .deviation import SimplexBound, blend_deviation

PCS_HEADROOM = 2.0  # κ: normalised |u| up to 2 (twice the viseme span) fits in [0, 1]
KEY_GAP = 0.5  # of a frame: the shortest distance between a frame key and a knot
DISTANCE_RESOLUTION_M = 1e-9  # deviations are reported to the nanometre
DISTANCE_ROWS = 2048  # keys a deviation check takes at once (a short line's all, in one product)


@dataclass(frozen=True)
class CurveOptions:
    """basis: 'visemes' or 'pcs'. fps: sample rate of sampled curves (visemes) and of USD time samples."""

    basis: str = "visemes"
    fps: float = 60.0


@dataclass(frozen=True)
class Curves:
    """Channel weights over time.

    channels : names of the morph targets / blendshapes driven, in order
    times : (T,) seconds of the keys (every knot and frame, see ``key_times``) or of the samples
    weights : (T, C) in [0, 1]
    in_tangents, out_tangents : (T, C) d/dt per second: the B-splines' own (exact CUBICSPLINE keys); None for
        samples (``resampled``, LINEAR keys)
    rig : the HeadRig whose shapes are ``channels`` (the head itself, or its ±PC rig)
    max_deviation_m : largest vertex distance between the weighted mesh and mean + E·b(t), metres
    clipped : largest amount a weight was clipped to [0, 1] (0 when none was)
    fit_deviation_m : the part of the deviation inside the basis: the weighted mesh's PC coordinates
        against b(t), as a vertex distance. The rest is the artist's shapes' own distance from their
        K-component reconstruction, which no choice of weights removes.
    breaks : the indices of the keys at the B-splines' distinct knots. Between two knots every channel is one
        cubic, so those keys' values and tangents alone give the curves exactly (a CUBICSPLINE file holds just
        them); None when a channel is not a spline on those knots (a gesture layer's smoothsteps, samples).
    """

    channels: tuple[str, ...]
    times: np.ndarray
    weights: np.ndarray
    in_tangents: np.ndarray | None
    out_tangents: np.ndarray | None
    rig: HeadRig
    max_deviation_m: float
    clipped: float
    fit_deviation_m: float = 0.0
    breaks: np.ndarray | None = None

    def sample(self, t: np.ndarray) -> np.ndarray:
        """(len(t), C) weights at arbitrary times: Hermite for exact keys, linear for samples; a time past the
        last key (USD's last frame may be) holds the last key, as players do."""
        t = np.clip(np.asarray(t, dtype=np.float64), self.times[0], self.times[-1])
        if self.in_tangents is None:
            return np.stack([np.interp(t, self.times, self.weights[:, c]) for c in range(len(self.channels))], axis=1)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        t0, t1 = self.times[k], self.times[k + 1]
        h = t1 - t0
        s = ((t - t0) / h)[:, None]
        p0, p1 = self.weights[k], self.weights[k + 1]
        m0, m1 = self.out_tangents[k] * h[:, None], self.in_tangents[k + 1] * h[:, None]
        return ((2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1
                + (s**3 - s**2) * m1)


def resampled(curves: Curves, fps: float) -> Curves:
    """The same curves as samples at ``fps`` (LINEAR keys), e.g. exact pcs keys for a linear-only consumer."""
    frames = int(np.floor((curves.times[-1] - curves.times[0]) * fps + 1e-9))
    times = curves.times[0] + np.arange(frames + 1) / fps
    if times[-1] < curves.times[-1] - 1e-9:
        times = np.append(times, curves.times[-1])
    return replace(curves, times=times, weights=np.clip(curves.sample(times), 0.0, 1.0), in_tangents=None, out_tangents=None,
                   breaks=None)


def key_times(knots: np.ndarray, fps: float) -> np.ndarray:
    """Every distinct knot and every frame at ``fps`` from the first knot;
    a frame within ``KEY_GAP`` frames of a knot yields to it, so no Hermite segment is so short that float32
    rounding of its keys shows in its second derivative. Strictly increasing in float32."""
    breaks = np.unique(knots)
    start, end = breaks[0], breaks[-1]
    frames = start + np.arange(int(np.floor((end - start) * fps + 1e-9)) + 1) / fps
    frames = frames.astype(np.float32).astype(np.float64)  # the times the file will hold, so values are taken there
    nearest = _distance_to_sorted(frames, breaks)
    times = np.unique(np.concatenate([breaks, frames[nearest >= KEY_GAP / fps]]))
    return times[np.concatenate([[True], np.diff(times.astype(np.float32)) > 0])]


def break_rows(times: np.ndarray, knots: np.ndarray) -> np.ndarray | None:
    """The indices of ``key_times(knots, fps)`` that are the distinct knots, or None if one is not a key (two knots
    one float32 apart)."""
    breaks = np.unique(knots)
    rows = np.minimum(np.searchsorted(times, breaks), len(times) - 1)
    return rows if np.array_equal(times[rows], breaks) else None


def _distance_to_sorted(t: np.ndarray, sorted_points: np.ndarray) -> np.ndarray:
    if len(sorted_points) == 1:
        return np.abs(t - sorted_points[0])
    i = np.clip(np.searchsorted(sorted_points, t), 1, len(sorted_points) - 1)
    return np.minimum(np.abs(t - sorted_points[i - 1]), np.abs(sorted_points[i] - t))


def pc_trajectory(trajectories: list[Trajectory], targets: LineTargets, t: np.ndarray, rows: tuple | None = None) -> np.ndarray:
    """(len(t), K) basis coordinates b(t) = rest + scale · u(t). ``rows``: (knots, ``basis_rows(t, knots)``) known
    already, used when the components' knots are those."""
    knots = trajectories[0].knots  # a line's components share one knot vector
    if all(np.array_equal(tr.knots, knots) for tr in trajectories):
        control = np.stack([tr.coefficients for tr in trajectories], axis=1)
        if rows is not None and np.array_equal(rows[0], knots):  # the same basis values evaluate would compute
            u = evaluate_rows(*rows[1], control)
        else:
            u = evaluate(knots, control, t)  # banded: O(len(t)) memory
    else:
        u = np.stack([evaluate(tr.knots, tr.coefficients, t) for tr in trajectories], axis=1)
    return targets.to_pc(u)


def build_pcs_rig(head: HeadRig, basis: Basis) -> HeadRig:
    """The head as mean + E·b_rest with two shapes per PC (±κ s_j e_j): the exact, clamp-safe basis.

    It depends on the head and its basis only: ``HeadContext.pcs_rig`` builds it once per head, so every
    line shares one object (one USD head layer, and the writers' per-head caches hold).
    """
    rest, scale = normalisation(basis)
    base = basis.reconstruct(rest)
    shapes = []
    for j in range(basis.components):
        delta = PCS_HEADROOM * scale[j] * basis.eigenvectors[j]
        shapes += [BlendShape.from_dense(f"pc{j + 1}_pos", delta), BlendShape.from_dense(f"pc{j + 1}_neg", -delta)]
    return HeadRig(points=base, faces=head.faces, shapes=tuple(shapes), normals=head.normals, uvs=head.uvs,
                   meters_per_unit=head.meters_per_unit, up_axis=head.up_axis, source=head.source, mesh_name=head.mesh_name)


def _pcs(trajectories: list[Trajectory], rig: HeadRig, fps: float) -> Curves:
    knots = trajectories[0].knots  # a line's components share one knot vector
    control = np.stack([tr.coefficients for tr in trajectories], axis=1) / PCS_HEADROOM  # (n, K) of u_j / κ
    # the control points split by sign: pc_pos = Σ max(X, 0) B, pc_neg = Σ max(−X, 0) B. Both are cubic
    # B-splines ≥ 0 (the convex hull again), with no kink where u crosses 0, and pos − neg = u / κ exactly
    split = np.stack([np.maximum(control, 0.0), np.maximum(-control, 0.0)], axis=2).reshape(len(control), -1)  # pc1_pos, pc1_neg, …
    times = key_times(knots, fps)
    raw = evaluate(knots, split, times)
    slopes = derivative(knots, split, times)
    clipped = float(max(raw.max(initial=0.0) - 1.0, 0.0))
    return Curves(tuple(rig.shape_names), times, np.clip(raw, 0.0, 1.0), slopes, slopes.copy(), rig, 0.0, clipped,
                  breaks=break_rows(times, knots))


def _shape_coords(head: HeadRig, basis: Basis, names: list[str]) -> np.ndarray:
    """(K, S) PC coordinates of each shape's deltas: P c is the PC displacement of Σ c_s Δ_s."""
    flat = basis.eigenvectors.reshape(basis.components, -1)
    return np.stack([flat @ head.shape(n).dense(len(head.points)).ravel() for n in names], axis=1)


def recipe_shapes(head: HeadRig, bound: BoundVisemes) -> list[str]:
    """The shapes the binding's recipes use, in the head's order: the ``visemes`` basis's channels."""
    return sorted({s for recipe in bound.recipes.values() for s, _ in recipe}, key=head.shape_names.index)


@dataclass(frozen=True)
class VisemeFit:
    """What turning a head's solved viseme channels into shape weights needs: ``HeadContext.viseme_fit``
    builds it once per head, binding and basis."""

    names: list[str]  # the shapes the recipes use, in the head's order
    p: np.ndarray  # (K, S) PC coordinates of each shape's deltas
    b_base: np.ndarray  # (K,) PC coordinates of the base mesh
    neutral: np.ndarray  # (S,) Neutral's recipe
    blend: np.ndarray  # (S, V) each channel's recipe minus Neutral's: shape weights = neutral + blend @ c
    # mesh − (mean + E b) = [1, c, b] @ offsets on the vertices that move at all (x, y, z apart), and
    # the distance of the still ones, which no weight changes
    offsets: "_Columns"  # x, y and z columns apart: (1+S+K, moving) each
    eigenvectors: "_Columns"  # (K, moving) each
    still: float
    simplex: SimplexBound  # the offsets' rows at Neutral and at each viseme alone, for ``blend_deviation``

    @staticmethod
    def build(head: HeadRig, basis: Basis, bound: BoundVisemes) -> "VisemeFit":
        names = recipe_shapes(head, bound)
        p = _shape_coords(head, basis, names)
        b_base = basis.eigenvectors.reshape(basis.components, -1) @ (head.points - basis.mean).ravel()
        recipes = np.array([[dict(bound.recipes[v]).get(n, 0.0) for n in names] for v in VISEMES])  # (15, S)
        n = len(head.points)
        moving = np.any(basis.eigenvectors != 0, axis=(0, 2))
        moving[np.concatenate([head.shape(nm).indices for nm in names] or [np.zeros(0, dtype=np.int64)])] = True
        eigen = basis.eigenvectors[:, moving].reshape(basis.components, -1)
        deltas = np.stack([head.shape(nm).dense(n)[moving].ravel() for nm in names]).reshape(len(names), -1)
        offsets = np.concatenate([(head.points[moving] - basis.mean[moving]).reshape(1, -1), deltas, -eigen])
        still = float(np.linalg.norm(head.points[~moving] - basis.mean[~moving], axis=1).max(initial=0.0))
        columns, blend = _Columns.of(offsets), (recipes[1:] - recipes[0]).T
        # a key's row [1, w, b] with w = Neutral's recipe + blend @ c and b = rest + Σ_v c_v (coords_v − rest)
        rest, _ = normalisation(basis)
        coords = np.array([basis.coords_of(v) for v in VISEMES[1:]])
        origin = np.concatenate([[1.0], recipes[0], rest])
        edges = np.concatenate([np.zeros((len(coords), 1)), blend.T, coords - rest], axis=1)
        return VisemeFit(names, p, b_base, recipes[0], blend, columns, _Columns.of(eigen), still,
                         SimplexBound.build(origin, edges, columns.wide))


@dataclass(frozen=True)
class _Columns:
    """A (rows, moving·3) matrix M as its x, y and z columns, contiguous: in float32 to search ``left @ M``
    for its largest vertex distance (half the bytes, half the time of the products), in float64 to
    compute that distance where it can be."""

    narrow: tuple[np.ndarray, np.ndarray, np.ndarray]
    wide: tuple[np.ndarray, np.ndarray, np.ndarray]
    largest: float  # max |M|
    reach: np.ndarray | None = None  # (rows,) each row's longest vertex offset: ‖l @ M‖ ≤ |l| @ reach at every vertex

    @staticmethod
    def of(a: np.ndarray) -> "_Columns":
        """Round-off entries (below 1e-9 of the largest) set to 0: an SVD leaves ~1e-20 where a vertex does
        not move, and float32 squares of those products are subnormals, which are slow."""
        a = np.array(a, dtype=np.float64)
        largest = float(np.abs(a).max(initial=0.0))
        a[np.abs(a) < 1e-9 * largest] = 0.0
        wide = tuple(np.ascontiguousarray(a[:, k::3]) for k in range(3))
        reach = np.sqrt(sum(np.square(w) for w in wide)).max(axis=1, initial=0.0)
        return _Columns(tuple(w.astype(np.float32) for w in wide), wide, largest, reach)


def _largest_distance(left: np.ndarray, columns: _Columns, resolution: float, at_least: float = 0.0) -> float:
    """Largest vertex distance of the offsets ``left @ M``, to ``resolution`` (head units), or ``at_least`` where
    it is no more than that.

    First a bound that costs one pass over ``left``: by the triangle inequality no vertex is farther than
    |l| @ reach. Where that proves the answer (below half the resolution: it reports as 0; below ``at_least``)
    the products are not needed; the fit inside the basis (round-off on every line) is proved so.
    Else float32 products (one per axis, squared in place, so no (T, moving·3) array is walked with a stride)
    find the times and vertices that can hold the largest; it is computed there in float64. So the figure
    does not depend on how a CPU's BLAS kernel rounds float32 sums, which moved its 7th digit.
    """
    left = np.asarray(left, dtype=np.float64)
    if columns.reach is not None and left.size:
        bound = float((np.abs(left) @ columns.reach).max()) * (1 + 1e-9)  # the bound's own rounding
        if bound < 0.5 * resolution:
            return max(0.0, at_least)
        if bound <= at_least:
            return at_least
    if not left.size or not columns.narrow[0].size:
        return max(0.0, at_least)
    narrow = np.ascontiguousarray(left, dtype=np.float32)
    # by stretches of DISTANCE_ROWS keys: a 10-minute line's (keys, vertices) squares were 0.5 GB at once
    row_max = np.empty(len(left), dtype=np.float32)
    col_max = np.zeros(columns.narrow[0].shape[1], dtype=np.float32)
    for first in range(0, len(left), DISTANCE_ROWS):
        square = None
        for part in columns.narrow:
            axis = narrow[first : first + DISTANCE_ROWS] @ part
            square = np.square(axis, out=axis) if square is None else np.add(square, np.square(axis, out=axis), out=square)
        row_max[first : first + DISTANCE_ROWS] = square.max(axis=1)
        np.maximum(col_max, square.max(axis=0), out=col_max)
    # a float32 sum of products is within ~terms·2⁻²³ of Σ|l||m| ≤ ‖l‖₁·max|M| of the exact one, per axis
    slack = 2.0 * np.sqrt(3.0) * 4 * left.shape[1] * 2.0**-23 * float(np.abs(left).sum(axis=1).max()) * columns.largest
    found = float(np.sqrt(row_max.max()))
    if found + slack < 0.5 * resolution:  # rounds to 0 whatever the exact value (e.g. a residual of round-off)
        return max(0.0, at_least)
    floor = np.float32(max(found - slack, 0.0) ** 2)
    rows, cols = np.flatnonzero(row_max >= floor), np.flatnonzero(col_max >= floor)
    exact = max(float(sum(np.square(left[rows[k : k + DISTANCE_ROWS]] @ part[:, cols]) for part in columns.wide).max())
                for k in range(0, len(rows), DISTANCE_ROWS))
    return max(float(np.sqrt(exact)), at_least)


def _metres(value: float, head: HeadRig) -> float:
    """A distance in head units as reported: metres, to the nanometre (no digit that rounding can move)."""
    return round(value * head.meters_per_unit, 9)


def _visemes(solution: ChannelSolution, head: HeadRig, fit: VisemeFit, targets: LineTargets, fps: float) -> Curves:
    # each shape weight's control points: Neutral's recipe plus the channels' blend (a partition of unity)
    control = fit.neutral + solution.control @ fit.blend.T
    times = key_times(solution.knots, fps)
    rows = basis_rows(times, solution.knots)  # the channels' and the PCs' curves share it
    raw = evaluate_rows(*rows, control)
    weights = np.clip(raw, 0.0, 1.0)  # the interior point's round-off, ≤ 1e-9
    slopes = derivative(solution.knots, control, times)
    b = pc_trajectory(solution.trajectories, targets, times, (solution.knots, rows))  # the PCs' own curves: the deviation at every key
    y = np.concatenate([np.ones((len(times), 1)), weights, b], axis=1)
    resolution = DISTANCE_RESOLUTION_M / head.meters_per_unit
    found = blend_deviation(y, evaluate_rows(*rows, solution.control), fit.simplex, fit.offsets.wide)
    if found is None:  # the blend's bound left many vertices: searched
        found = _largest_distance(y, fit.offsets, resolution, fit.still)
    elif found <= fit.still or found < 0.5 * resolution:  # as ``_largest_distance`` reports it
        found = fit.still
    deviation = _metres(found, head)
    inside = _metres(_largest_distance(fit.b_base + weights @ fit.p.T - b, fit.eigenvectors, resolution), head)
    clipped = float(max(raw.max(initial=0.0) - 1.0, -raw.min(initial=0.0), 0.0))
    return Curves(tuple(fit.names), times, weights, slopes, slopes.copy(), head, deviation, clipped, inside,
                  break_rows(times, solution.knots))


def line_curves(trajectories: list[Trajectory], context, targets: LineTargets, options: CurveOptions = CurveOptions(),
                channels: ChannelSolution | None = None) -> Curves:
    """Channel weights for a solved line in the chosen basis (``visemes`` needs the joint solve's ``channels``).

    ``context`` is the line's ``head.context.HeadContext``: the head, its binding and basis, and what is
    built from them once per head (the ±PC rig, the viseme fit).
    """
    if options.basis == "pcs":
        return _pcs(trajectories, context.pcs_rig, options.fps)
    if options.basis == "visemes":
        if channels is None:
            raise ExportError("the visemes basis needs the line's solved channels (trajectory.joint.solve_channels)")
        return _visemes(channels, context.head, context.viseme_fit, targets, options.fps)
    raise ExportError(f"unknown curve basis {options.basis!r}; use visemes or pcs")
