"""One QP per line over the viseme channels, so that what ships is what was solved.

The unknowns are the control points X[i, v] of each viseme weight c_v(t) on the line's knot vector;
Neutral is the remainder 1 − Σ_v c_v. The face's normalised PC coordinates are linear in them: u(t) = D c(t),
where column v of D holds viseme v's coordinates (``targets.normalisation``; Neutral is 0). So the paper's
problem is posed on the channels themselves:

    minimise   Σ_k w_k ‖D c(t_k) − V_k‖²              eq. (2), summed over the PCs
             + μ Σ_k w_k ‖c(t_k) − e(v_k)‖²           tie-breaker: toward the key's own viseme
             + ε Σ_v ∫ c_v″(t)² dt                    energy term, as per PC (``problem.ENERGY_RATIO``)
    s.t.       lo_k ≤ D c(t_k) ≤ hi_k                 eq. (3), on every PC
               |D_j c″(τ)| ≤ γ_j at every knot τ      eq. (4) on PC j, exact: c″ is piecewise linear
               X[i, v] ≥ 0,  Σ_v X[i, v] ≤ 1          the convex hull: every c(t) is a convex blend
               X = 0 on the first and last 3 points   rest at both ends, zero velocity and acceleration

By the convex hull property the face is a convex blend of the artist's visemes at every t, so every shape
weight stays in [0, 1] and the curves in the files are exactly these B-splines. The channels have 6 more
dimensions than the PCs; the tie-breaker (μ = ``TIE_BREAK`` of the data term's weight) makes a met target
the key's own viseme rather than another blend with the same PC coordinates.

Support: control point i carries ``SLOTS`` channels, the visemes of the keys nearest the middle of its basis
function's support (a cubic basis function spans 4 knot intervals, about 3 keys). Every other channel is 0
there. That keeps the Newton matrix a band of half-bandwidth 4·SLOTS − 1 in the point-major unknowns, and
the banded interior point linear in the line's length, as per PC.
"""
from __future__ import annotations

import bisect
import dataclasses
from dataclasses import dataclass

import numpy as np

from .problem import ENERGY_RATIO, FIXED
from .qp.banded import BandedRows, assemble_channels, channel_linear, choose_slots_compiled
from .spline import (
    DEGREE,
    add_blocks_to_band,
    basis_rows,
    energy_band,
    knot_vector,
    second_derivative_diagonals,
)

SLOTS = 4  # channels per control point
TIE_BREAK = 1e-2  # μ relative to the data term
ROW_KNOT_SPACING_S = 1 / 30  # a direction's rows add knots no closer than this (an edit has a row every frame)
FLOAT32_ROOM = 1e-6  # how far inside the ranges and Σ ≤ 1 the channels are solved: 10 float32 steps of a weight


@dataclass(frozen=True)
class LinearRows:
    """Directions as constraints on the channels: row r holds
    ``lower[r] ≤ Σ_v coefficients[r, v] · c_v(times[r]) ≤ upper[r]``, c_v the 14 channel weights (``VISEMES[1:]``
    order; Neutral is 1 − Σ_v c_v). A pin is one such row (a viseme's weight at a time), a seal bounds the lips'
    gap (linear in the channels), an edit holds a shape weight (linear in them too).

    times : (r,) seconds on the line's clock (``ChannelTargets.start`` … ``end``)
    coefficients : (r, V)
    lower, upper : (r,)
    labels : what each row is, for the report, e.g. ``"pin 0"``, ``"seal 3"``
    slot : (r,) the channel each row needs a slot for at its time (a pinned viseme, the channel an edited
        shape weight moves most), -1 for none (a seal: the channels that move the lips are the keys' own)
    """

    times: np.ndarray
    coefficients: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    labels: tuple[str, ...]
    slot: np.ndarray | None = None

    def slots(self) -> np.ndarray:
        return np.full(len(self.times), -1, dtype=np.int64) if self.slot is None else np.asarray(self.slot, dtype=np.int64)

    def __post_init__(self) -> None:
        r = len(self.times)
        if self.coefficients.ndim != 2 or self.coefficients.shape[0] != r or len(self.lower) != r or len(self.upper) != r \
                or len(self.labels) != r:
            raise ValueError(f"LinearRows: {r} times but coefficients {self.coefficients.shape}, {len(self.lower)} lower, "
                             f"{len(self.upper)} upper and {len(self.labels)} labels")

    def __len__(self) -> int:
        return len(self.times)

    @staticmethod
    def join(parts: "list[LinearRows]", channels: int) -> "LinearRows":
        parts = [p for p in parts if p is not None and len(p)]
        if not parts:
            return LinearRows(np.zeros(0), np.zeros((0, channels)), np.zeros(0), np.zeros(0), ())
        return LinearRows(np.concatenate([p.times for p in parts]), np.vstack([p.coefficients for p in parts]),
                          np.concatenate([p.lower for p in parts]), np.concatenate([p.upper for p in parts]),
                          tuple(label for p in parts for label in p.labels), np.concatenate([p.slots() for p in parts]))


@dataclass(frozen=True)
class ChannelTargets:
    """A line's targets for the joint solve. m keys, K PCs, V channels (the visemes other than Neutral).

    keys : (m,) the channel of each key's viseme, -1 for Neutral (a pause: the tie-breaker pulls to rest)
    values, lo, hi : (K, m) normalised PC targets and ranges
    gamma : (K,) acceleration bound per PC
    directions : (K, V) D, each channel's viseme in normalised PC coordinates
    rows : the line's directions as constraints on the channels (pins, seals, edits), or None
    """

    start: float
    end: float
    times: np.ndarray
    weights: np.ndarray
    keys: np.ndarray
    values: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    gamma: np.ndarray
    directions: np.ndarray
    rows: LinearRows | None = None


def _with_required_slots(slot: np.ndarray, knots: np.ndarray, rows: LinearRows, free: int, padded: int) -> np.ndarray:
    """Every point whose basis function is nonzero at a row's time holds the row's channel (a pinned viseme
    must reach its weight: c_v(t) is a blend of those four points' values). The channel replaces one no row
    there needs, the last in the point's order."""
    needs = rows.slots()
    if not (needs >= 0).any():
        return slot
    slot = slot.copy()
    first, _ = basis_rows(rows.times[needs >= 0], knots)
    required: dict[int, set[int]] = {}
    for p0, channel in zip(first - FIXED, needs[needs >= 0]):
        for point in range(p0, p0 + DEGREE + 1):
            if 0 <= point < free:
                required.setdefault(point, set()).add(int(channel))
    for point, channels in required.items():
        row = list(slot[point])
        for channel in sorted(channels - set(row)):
            spare = [k for k in range(len(row) - 1, -1, -1) if row[k] not in channels]
            if spare:
                row[spare[0]] = channel
        slot[point] = np.sort(row)
    return slot


def _with_row_knots(times: np.ndarray, row_times: np.ndarray, start: float, end: float) -> np.ndarray:
    """The targets' times and the rows' times, the rows' kept only where they are at least half
    ``ROW_KNOT_SPACING_S`` from every time kept before (and from the line's ends): knots too close together
    make pieces of no length."""
    kept = np.sort(np.asarray(times, dtype=np.float64)).tolist()  # a list: an insertion is not a copy of the array
    half = 0.5 * ROW_KNOT_SPACING_S
    for t in np.sort(np.asarray(row_times, dtype=np.float64)).tolist():
        if t - start < half or end - t < half:
            continue
        i = bisect.bisect_left(kept, t)  # np.searchsorted's side
        near = min(abs(t - kept[i - 1]) if i > 0 else np.inf, abs(kept[i] - t) if i < len(kept) else np.inf)
        if near >= half:
            kept.insert(i, t)
    return np.array(kept, dtype=np.float64)


def _frobenius(band: np.ndarray) -> float:
    return float(np.sqrt((band[0] ** 2).sum() + 2 * (band[1:] ** 2).sum()))


def choose_slots(knots: np.ndarray, free: int, padded: int, times: np.ndarray, keys: np.ndarray, channels: int,
                 slots: int) -> np.ndarray:
    """(padded, slots) channel of each free point's slots: the distinct visemes of the keys nearest the middle
    of its basis function, then the other channels in order (a line with few visemes still fills them)."""
    spoken = np.flatnonzero(keys >= 0)
    i = np.arange(padded) + FIXED
    middle = 0.5 * (knots[np.minimum(i, len(knots) - 1)] + knots[np.minimum(i + DEGREE + 1, len(knots) - 1)])
    compiled = choose_slots_compiled(middle, times[spoken], keys[spoken], channels, slots)
    if compiled is not None:
        return compiled
    order = np.zeros((padded, 0), dtype=np.int64)
    if len(spoken):
        window = 2 * slots
        position = np.searchsorted(times[spoken], middle)
        near = np.clip(position[:, None] + np.arange(-window, window), 0, len(spoken) - 1)  # (padded, 2·window)
        distance = np.abs(times[spoken][near] - middle[:, None])
        ranked = np.take_along_axis(near, np.argsort(distance, axis=1, kind="stable"), axis=1)
        order = keys[spoken][ranked]
    # then every channel, so each row holds at least ``slots`` distinct ones
    order = np.concatenate([order, np.broadcast_to(np.arange(channels), (padded, channels))], axis=1)
    # each channel's first place in its row (sort by channel, then place), the first ``slots`` of those places
    width = order.shape[1]
    by_channel = np.sort(order * width + np.arange(width), axis=1)
    channel, place = by_channel // width, by_channel % width
    first = np.concatenate([np.ones((padded, 1), dtype=bool), channel[:, 1:] != channel[:, :-1]], axis=1)
    places = np.sort(np.where(first, place, width), axis=1)[:, :slots]
    return np.sort(np.take_along_axis(order, places, axis=1), axis=1)  # one order per point, whatever the ties


def _rows(point_first: np.ndarray, coefficients: np.ndarray, free: int, padded: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows over points p0 … p0+A-1 (free-point indices, possibly outside the free points) with coefficients
    (R, A, L) → (first variable, (R, 4L) values) windows inside the padded points; points outside are fixed at 0."""
    r, width, slots = coefficients.shape
    new_first = np.clip(point_first, 0, padded - 4)
    values = np.zeros((r, 4, slots))
    # most rows lie inside the free points: their window is theirs as it is
    inner = (point_first >= 0) & (point_first + width <= free) & (point_first <= padded - 4)
    values[inner, :width] = coefficients[inner]
    edge = np.flatnonzero(~inner)
    if len(edge):
        points = point_first[edge, None] + np.arange(width)
        valid = (points >= 0) & (points < free)
        for a in range(width):
            destination = points[:, a] - new_first[edge]
            ok = valid[:, a] & (destination >= 0) & (destination < 4)
            values[edge[ok], destination[ok]] = coefficients[edge[ok], a]
    return (new_first * slots).astype(np.int64), values.reshape(r, 4 * slots)


@dataclass(frozen=True)
class ChannelProblem:
    """The joint QP in the free variables y (point-major: y[p·L + l] is slot l of free point p):
    min ½ yᵀHy + fᵀy  s.t.  lower ≤ G y ≤ upper,  box_lo ≤ y ≤ box_hi. G's rows: the ranges (PC-major,
    ``n_range``), the accelerations (PC-major, scaled to unit largest entry), the sums Σ_l y[p·L + l] ≤ 1."""

    targets: ChannelTargets
    knots: np.ndarray
    slot: np.ndarray  # (padded, L) channel of each slot
    n_points: int  # free control points (before padding)
    h_band: np.ndarray  # (4L, N) lower band of H
    f: np.ndarray  # (N,)
    rows: BandedRows
    lower: np.ndarray  # the rows' bounds at the requested γ
    upper: np.ndarray
    box_lo: np.ndarray
    box_hi: np.ndarray
    n_range: int
    accel_gamma: np.ndarray  # (rows of acceleration,) γ_j / the row's scale: the bound at the requested γ
    accel_pc: np.ndarray  # the PC of each acceleration row
    half_widths: np.ndarray  # (n_range,) of each range row
    n_extra: int = 0  # the directions' rows, last: after the ranges, the accelerations and the sums
    accel_time: np.ndarray | None = None  # (n_accel,) the knot each acceleration row bounds S″ at
    mu: float = 0.0  # the tie-breaker's weight
    epsilon: float = 0.0  # the energy term's weight
    target_basis: tuple[np.ndarray, np.ndarray] | None = None  # ``basis_rows`` at the targets' times, for the reports

    @classmethod
    def build(cls, targets: ChannelTargets, per_gap: int = 1, slots: int = SLOTS,
              terms: tuple[float, float] | None = None) -> "ChannelProblem":
        d = np.asarray(targets.directions, dtype=np.float64)
        pcs, channels = d.shape
        slots = min(slots, channels)
        extra = targets.rows if targets.rows is not None and len(targets.rows) else None
        breaks = targets.times if extra is None else _with_row_knots(targets.times, extra.times, targets.start, targets.end)
        knots = knot_vector(targets.start, targets.end, breaks, per_gap)  # a direction's times are knots too: room to meet it
        n = len(knots) - DEGREE - 1
        free = n - 2 * FIXED
        padded = max(free, 4)
        size = padded * slots
        slot_times, slot_keys = targets.times, targets.keys
        if extra is not None:  # a pinned viseme needs a slot where it is pinned, as a key's viseme has
            slot_times = np.concatenate([targets.times, extra.times])
            slot_keys = np.concatenate([targets.keys, extra.slots()])
            order = np.argsort(slot_times, kind="stable")
            slot_times, slot_keys = slot_times[order], slot_keys[order]
        slot = choose_slots(knots, free, padded, slot_times, slot_keys, channels, slots)
        if extra is not None:
            slot = _with_required_slots(slot, knots, extra, free, padded)
        # ranges: target t touches points first_t … first_t + 3
        first, basis = basis_rows(targets.times, knots)
        p0 = first - FIXED
        m = len(first)

        # accelerations: S″ coefficient r = Σ_a d_a X[r + a], free point r + a − FIXED
        d2 = np.stack(second_derivative_diagonals(knots), axis=1)  # (n - 2, 3)
        r = np.arange(n - 2)
        on_free = (r[:, None] + np.arange(3) >= FIXED) & (r[:, None] + np.arange(3) < n - FIXED)
        scale = np.abs(np.where(on_free, d2, 0.0)).max(axis=1)
        kept = np.flatnonzero(scale > 0)
        a0 = kept - FIXED
        accel = d2[kept] / scale[kept, None]
        scalar_energy = np.ascontiguousarray(energy_band(knots)[:, FIXED:])  # from the first free point on
        layout = (d, slot, free, padded, p0, basis, targets.weights, a0, accel, scalar_energy)
        assembled = assemble_channels(*layout)
        starts, values, data, tie, energy = assembled if assembled is not None else _assemble(*layout)
        if extra is not None:  # row r: Σ_v A[r, v] c_v(t_r), c_v(t) = Σ_a B_a(t) X[p0 + a, v] on the slotted channels
            e_first, e_basis = basis_rows(extra.times, knots)
            e_p0 = e_first - FIXED
            e_points = np.clip(e_p0[:, None] + np.arange(4), 0, padded - 1)
            a = np.asarray(extra.coefficients, dtype=np.float64)
            by_slot = np.take_along_axis(a[:, None, :], slot[e_points].reshape(len(a), -1)[:, None, :], axis=2)
            e_coefficients = e_basis[:, :, None] * by_slot.reshape(len(a), 4, slots)
            e_start, e_values = _rows(e_p0, e_coefficients, free, padded)
            starts.append(e_start)
            values.append(e_values)
        rows = BandedRows(np.concatenate(starts), np.ascontiguousarray(np.vstack(values)), size)
        accel_gamma = np.repeat(targets.gamma, len(kept)) / np.concatenate([scale[kept]] * pcs)  # np.tile's, without its overhead
        n_range = pcs * m

        # H = 2 (data + μ tie + ε energy), f from the data and the tie-breaker
        if terms is None and extra is not None and len(breaks) > len(targets.times):
            # the rows' knots must not re-weigh the tie-breaker and the energy term over the whole line (a pin
            # would move the face far from it): they are weighed as on the line's own knots
            base = ChannelProblem.build(dataclasses.replace(targets, rows=None), per_gap, slots)
            terms = (base.mu, base.epsilon)
        norm = _frobenius(data) if terms is None else 0.0
        mu = TIE_BREAK * norm / max(_frobenius(tie), 1e-300) if terms is None else terms[0]
        epsilon = ENERGY_RATIO * norm / max(_frobenius(energy), 1e-300) if terms is None else terms[1]
        h_band = 2.0 * (data + mu * tie + epsilon * energy)
        h_band[0, free * slots :] = 1.0  # padding points: unconstrained, no row touches them

        f = channel_linear(*layout[:7], targets.keys, targets.values, mu)
        if f is None:
            f = _linear(*layout[:7], targets.keys, targets.values, mu)

        # the ranges and the sums a float32 step inside: the files round each weight to float32
        middle = 0.5 * (targets.lo + targets.hi).ravel()
        lower = np.concatenate([np.minimum(targets.lo.ravel() + FLOAT32_ROOM, middle), -accel_gamma, np.full(free, -1.0),
                                np.zeros(0) if extra is None else np.asarray(extra.lower, dtype=np.float64)])
        upper = np.concatenate([np.maximum(targets.hi.ravel() - FLOAT32_ROOM, middle), accel_gamma, np.full(free, 1.0 - FLOAT32_ROOM),
                                np.zeros(0) if extra is None else np.asarray(extra.upper, dtype=np.float64)])
        box_lo = np.where(np.arange(size) < free * slots, 0.0, -1.0)
        box_hi = np.ones(size)
        half = np.maximum(0.5 * (targets.hi - targets.lo), 1e-3).ravel()
        return cls(targets, knots, slot, free, h_band, f, rows, lower, upper, box_lo, box_hi, n_range, accel_gamma,
                   np.repeat(np.arange(pcs), len(kept)), half, 0 if extra is None else len(extra),
                   np.concatenate([knots[np.minimum(kept + 3, len(knots) - 1)]] * pcs), mu, epsilon, (first, basis))

    @property
    def n_free(self) -> int:
        """Variables before padding (what the general backends see)."""
        return self.n_points * self.slot.shape[1]

    @property
    def n_accel(self) -> int:
        return len(self.accel_gamma)

    def bounds(self, gamma_scale: np.ndarray | float = 1.0, widening: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The rows' bounds with each PC's γ scaled (scalar or (K,)) and the ranges widened by ``widening``
        half-widths."""
        lower, upper = self.lower.copy(), self.upper.copy()
        r, a = self.n_range, self.n_range + self.n_accel
        scale = np.broadcast_to(np.asarray(gamma_scale, dtype=np.float64), (self.targets.values.shape[0],))[self.accel_pc]
        lower[r:a], upper[r:a] = -self.accel_gamma * scale, self.accel_gamma * scale
        lower[:r] -= widening * self.half_widths
        upper[:r] += widening * self.half_widths
        return lower, upper

    def control_points(self, y: np.ndarray) -> np.ndarray:
        """(n, V) every channel's control points, the fixed ones included."""
        channels = self.targets.directions.shape[1]
        slots = self.slot.shape[1]
        x = np.zeros((len(self.knots) - DEGREE - 1, channels))
        points = np.repeat(np.arange(self.n_points), slots)
        x[points + FIXED, self.slot[: self.n_points].ravel()] = np.asarray(y)[: self.n_free]
        return x

    def hessian_sparse(self):
        import scipy.sparse as sp

        k = self.n_free
        depth = self.h_band.shape[0]
        diagonals = [self.h_band[d, : k - d] for d in range(min(depth, k))]
        offsets = list(range(len(diagonals)))
        return sp.diags(diagonals + diagonals[1:], offsets + [-o for o in offsets[1:]], shape=(k, k), format="csc")

    def rows_sparse(self):
        import scipy.sparse as sp

        columns = self.rows.columns()
        keep = (self.rows.values != 0) & (columns < self.n_free)
        return sp.csr_matrix((self.rows.values[keep], (np.nonzero(keep)[0], columns[keep])), shape=(len(self.rows.start), self.n_free))

    def hessian(self) -> np.ndarray:
        return self.hessian_sparse().toarray()


def _assemble(d: np.ndarray, slot: np.ndarray, free: int, padded: int, p0: np.ndarray, basis: np.ndarray, weights: np.ndarray,
              a0: np.ndarray, accel: np.ndarray, scalar: np.ndarray) -> tuple[list, list, np.ndarray, np.ndarray, np.ndarray]:
    """The rows (ranges, accelerations, sums) as (starts, values) lists and the data, tie-breaker and energy bands,
    by numpy (``qp.banded.assemble_channels`` without the compiled library)."""
    pcs = d.shape[0]
    slots = slot.shape[1]
    m = len(p0)
    d_slot = d[:, slot]  # (K, padded, L)
    points = np.clip(p0[:, None] + np.arange(4), 0, padded - 1)  # (m, 4)
    range_coefficients = basis[None, :, :, None] * d_slot[:, points]  # (K, m, 4, L)
    range_start, range_values = _rows(np.tile(p0, pcs), range_coefficients.reshape(pcs * m, 4, slots), free, padded)
    apoints = np.clip(a0[:, None] + np.arange(3), 0, padded - 1)
    accel_coefficients = accel[None, :, :, None] * d_slot[:, apoints]  # (K, r, 3, L)
    accel_start, accel_values = _rows(np.tile(a0, pcs), accel_coefficients.reshape(pcs * len(a0), 3, slots), free, padded)
    sum_start, sum_values = _rows(np.arange(free), np.ones((free, 1, slots)), free, padded)  # Σ_l y[p, l] ≤ 1
    # per target, the basis at every slot of its window (c_t) and the slots' channels (s_t): the data term's
    # block is w_t c cᵀ ∘ (DᵀD)[s, s], the tie-breaker's w_t c cᵀ ∘ [s = s′] (a channel meets only itself)
    window_start, window, channel = _windows(slot, free, padded, p0, basis)
    outer = weights[:, None, None] * window[:, :, None] * window[:, None, :]
    data = np.zeros((4 * slots, padded * slots))
    add_blocks_to_band(data, window_start, outer * (d.T @ d)[channel[:, :, None], channel[:, None, :]])
    tie = np.zeros_like(data)
    add_blocks_to_band(tie, window_start, outer * (channel[:, :, None] == channel[:, None, :]))
    energy = _channel_energy(scalar, slot, free, slots)
    return [range_start, accel_start, sum_start], [range_values, accel_values, sum_values], data, tie, energy


def _windows(slot: np.ndarray, free: int, padded: int, p0: np.ndarray, basis: np.ndarray):
    """Each target's window: its first variable, the basis at every slot (0 on fixed points), the slots' channels."""
    slots = slot.shape[1]
    window_start, window = _rows(p0, np.repeat(basis[:, :, None], slots, axis=2), free, padded)
    window_points = window_start[:, None] // slots + np.arange(4)
    return window_start, window, slot[window_points].reshape(len(p0), 4 * slots)


def _linear(d: np.ndarray, slot: np.ndarray, free: int, padded: int, p0: np.ndarray, basis: np.ndarray, weights: np.ndarray,
            keys: np.ndarray, values: np.ndarray, mu: float) -> np.ndarray:
    """f of the data term and the tie-breaker, by numpy (``qp.banded.channel_linear`` without the library)."""
    window_start, window, channel = _windows(slot, free, padded, p0, basis)
    m = len(p0)
    pulled = (d.T @ values)[channel, np.arange(m)[:, None]]  # (m, 4L): Σ_j V_jt D_j at each slot's channel
    own = (channel == keys[:, None]) & (keys[:, None] >= 0)
    linear = -2.0 * weights[:, None] * window * (pulled + mu * own)
    return np.bincount((window_start[:, None] + np.arange(window.shape[1])).ravel(), weights=linear.ravel(),
                       minlength=padded * slot.shape[1])


def _channel_energy(scalar: np.ndarray, slot: np.ndarray, free: int, slots: int) -> np.ndarray:
    """Σ_v ∫ c_v″² in the slot variables: the scalar R (4, ·) from the first free point on, between points i and
    i + d wherever two slots hold the same channel."""
    padded = slot.shape[0]
    band = np.zeros((4 * slots, padded * slots))
    a, b = np.meshgrid(np.arange(slots), np.arange(slots), indexing="ij")
    for d in range(DEGREE + 1):
        i = np.arange(max(free - d, 0))
        pairs = (b >= a) if d == 0 else np.ones_like(a, dtype=bool)  # the lower band: row (i+d, b) ≥ column (i, a)
        pa, pb = a[pairs], b[pairs]
        same = slot[i + d][:, pb] == slot[i][:, pa]  # (i, pairs)
        rows = d * slots + pb - pa
        columns = i[:, None] * slots + pa[None, :]
        band[rows[None, :], columns] += np.where(same, scalar[d, i][:, None], 0.0)
    return band
