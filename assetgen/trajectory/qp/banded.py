"""A primal-dual interior-point method for a line's trajectory problems, linear in the line's length.

Every constraint row touches at most 4 consecutive control points (a cubic B-spline value or S″ at a
knot) and H is banded too, so the Newton matrix H + Gᵀ W G is a band matrix of half-bandwidth 3: each
iteration is one banded Cholesky factorisation and a few passes over the rows, O(n) work. The loops are C
(``banded.c``, built with the package into ``_banded.so``): numpy's per-call overhead on a line's short
vectors cost more than the arithmetic, and numba's start-up (1.7 s per process) more than a short line.

Solved, for P problems sharing H and the rows G (each with its own f, bounds and widening coefficients):

    min  ½ yᵀ H y + fᵀ y + c t
    s.t. lower − e_l t ≤ G y ≤ upper + e_u t,      box_lo ≤ y ≤ box_hi,      t ≥ 0

t is an optional scalar per problem that relaxes rows: in the policies' LPs it scales the acceleration
bound or widens the ranges (c = 1 prices it). (Pricing it high in the QP instead, an exact penalty that
keeps t at 0 wherever γ holds, was measured: t matched the LP's to 8 digits, but at prices safe for every
line the solve took 30–60 iterations, more than the LP and the QP together.) Mehrotra's predictor-corrector from an infeasible start;
every bound must be finite. The answer comes with its multipliers, so the caller can check the KKT
conditions.
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import SolverUnavailableError

BANDWIDTH = 3
WIDTH = BANDWIDTH + 1  # columns a row may touch


@dataclass(frozen=True)
class BandedRows:
    """G's rows as (first column, ``width`` consecutive values, zero-padded); shared by the problems of a
    line. A cubic B-spline's rows are 4 wide; the solver takes any width, with H's band as deep."""

    start: np.ndarray  # (R,) int64
    values: np.ndarray  # (R, 4)
    n: int

    @classmethod
    def from_dense(cls, a: np.ndarray) -> "BandedRows":
        nonzero = a != 0
        start = np.where(nonzero.any(axis=1), nonzero.argmax(axis=1), 0)
        stop = np.where(nonzero.any(axis=1), a.shape[1] - nonzero[:, ::-1].argmax(axis=1), 0)
        if (stop - start).max(initial=0) > WIDTH:
            raise ValueError(f"a row spans more than {WIDTH} columns")
        start = np.minimum(start, a.shape[1] - WIDTH).astype(np.int64)
        columns = start[:, None] + np.arange(WIDTH)
        return cls(start, np.ascontiguousarray(np.take_along_axis(a, columns, axis=1)), a.shape[1])

    @property
    def width(self) -> int:
        return self.values.shape[1]

    def columns(self) -> np.ndarray:
        """(R, width) each row's columns; made once (the rows do not change), not to be written to."""
        cached = self.__dict__.get("_columns")
        if cached is None:
            cached = self.start[:, None] + np.arange(self.width)
            cached.flags.writeable = False
            object.__setattr__(self, "_columns", cached)
        return cached

    def dense(self) -> np.ndarray:
        out = np.zeros((len(self.start), self.n))
        np.put_along_axis(out, self.columns(), self.values, axis=1)
        return out

    def times(self, y: np.ndarray) -> np.ndarray:
        """G y for y (n,) or (P, n)."""
        return np.einsum("...rk,rk->...r", np.asarray(y)[..., self.columns()], self.values)

    def transpose_times(self, z: np.ndarray) -> np.ndarray:
        """Gᵀ z for z (R,)."""
        return np.bincount(self.columns().ravel(), weights=(z[:, None] * self.values).ravel(), minlength=self.n)


def band_times(band: np.ndarray, x: np.ndarray) -> np.ndarray:
    """M x for the symmetric matrix in lower band storage (band[d, j] = M[j + d, j]) and x (n,) or (P, n). Compiled
    where the library is built (the same sums in the same order)."""
    lib = _library()
    if lib is not None and band.ndim == 2 and np.ndim(x) in (1, 2) and np.shape(x)[-1] == band.shape[1]:
        band = np.ascontiguousarray(band, dtype=np.float64)
        x = np.ascontiguousarray(x, dtype=np.float64)
        out = np.empty_like(x)
        lib.assetgen_band_times(band.shape[0], band.shape[1], *_pointers(band), 1 if x.ndim == 1 else x.shape[0], *_pointers(x, out))
        return out
    out = band[0] * x
    for d in range(1, band.shape[0]):
        out[..., d:] += band[d, :-d] * x[..., :-d]
        out[..., :-d] += band[d, :-d] * x[..., d:]
    return out


def band_dense(band: np.ndarray) -> np.ndarray:
    """The symmetric matrix of a lower band storage, dense (for the dense reference solvers)."""
    k = band.shape[1]
    out = np.diag(band[0])
    for d in range(1, band.shape[0]):
        idx = np.arange(k - d)
        out[idx + d, idx] = out[idx, idx + d] = band[d, : k - d]
    return out


@dataclass(frozen=True)
class BandedResult:
    y: np.ndarray  # (P, n)
    t: np.ndarray  # (P,)
    z_lower: np.ndarray  # (P, R) multipliers (≥ 0) of  lower − e_l t ≤ G y
    z_upper: np.ndarray  # (P, R) multipliers (≥ 0) of  G y ≤ upper + e_u t
    zb_lower: np.ndarray  # (P, n) of the box
    zb_upper: np.ndarray
    converged: np.ndarray  # (P,) bool
    iterations: np.ndarray  # (P,)


LIBRARY = Path(__file__).with_name("_banded.so")


def available() -> bool:
    """Whether the compiled solver was built (``pip install`` builds it; without a C compiler it is not)."""
    return _library() is not None


_LIB: list = []


def _library():
    if not _LIB:
        _LIB.append(load(LIBRARY))
    return _LIB[0]


def load(path: Path):
    """The compiled solver at ``path`` with its functions' signatures, or None where it cannot be loaded."""
    try:
        lib = ctypes.CDLL(str(path))
    except OSError:
        lib = None
    if lib is not None:
        pointer = ctypes.c_void_p  # arrays go as their data pointers: the callers make them contiguous
        lib.assetgen_banded_solve.restype = ctypes.c_int
        lib.assetgen_banded_solve.argtypes = [ctypes.c_int] * 4 + [pointer] * 10 + [ctypes.c_int, ctypes.c_double, ctypes.c_double,
                                                                                   ctypes.c_int] + [pointer] * 7
        lib.assetgen_banded_polish.restype = ctypes.c_int
        lib.assetgen_banded_polish.argtypes = [ctypes.c_int] * 4 + [pointer] * 10 + [ctypes.c_int] + [pointer] * 6
        lib.assetgen_banded_factor_solve.restype = ctypes.c_int
        lib.assetgen_banded_factor_solve.argtypes = [ctypes.c_int, ctypes.c_int, pointer, ctypes.c_int, pointer]
        lib.assetgen_choose_slots.restype = ctypes.c_int
        lib.assetgen_choose_slots.argtypes = [ctypes.c_int] * 4 + [pointer] * 4
        lib.assetgen_energy_band.restype = ctypes.c_int
        lib.assetgen_energy_band.argtypes = [ctypes.c_int, pointer, pointer]
        lib.assetgen_add_to_band.restype = ctypes.c_int
        lib.assetgen_add_to_band.argtypes = [ctypes.c_int] * 4 + [pointer] * 4
        lib.assetgen_banded_kkt.restype = ctypes.c_int
        lib.assetgen_banded_kkt.argtypes = [ctypes.c_int] * 4 + [pointer] * 13 + [ctypes.c_double, pointer]
        lib.assetgen_channel_assemble.restype = ctypes.c_int
        lib.assetgen_channel_assemble.argtypes = [ctypes.c_int] * 8 + [pointer] * 14
        lib.assetgen_residuals_at_zero.restype = ctypes.c_int
        lib.assetgen_residuals_at_zero.argtypes = [ctypes.c_int] * 4 + [pointer] * 9
        lib.assetgen_band_times.restype = ctypes.c_int
        lib.assetgen_band_times.argtypes = [ctypes.c_int, ctypes.c_int, pointer, ctypes.c_int, pointer, pointer]
        lib.assetgen_basis_rows.restype = ctypes.c_int
        lib.assetgen_basis_rows.argtypes = [ctypes.c_int, pointer, ctypes.c_int, ctypes.c_int, pointer, pointer, pointer]
        lib.assetgen_knot_vector.restype = ctypes.c_int
        lib.assetgen_knot_vector.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.c_int, pointer, ctypes.c_int, pointer]
        lib.assetgen_channel_linear.restype = ctypes.c_int
        lib.assetgen_channel_linear.argtypes = [ctypes.c_int] * 4 + [pointer] * 6 + [ctypes.c_double, pointer]
    return lib


def solve_banded(h_band: np.ndarray, rows: BandedRows, f: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 box_lo: np.ndarray, box_hi: np.ndarray, widen: tuple[np.ndarray, np.ndarray] | None = None,
                 tolerance: float = 1e-9, max_iterations: int = 100, cost: float = 1.0) -> BandedResult:
    """Solve P problems (rows of f, lower, upper, box_lo, box_hi); ``widen`` = (e_l, e_u), each (P, R),
    adds the variable t ≥ 0 priced at ``cost``. Scale the problem so H's entries are O(1) before calling."""
    lib = _library()
    if lib is None:
        raise SolverUnavailableError(f"the banded solver is not built ({LIBRARY.name} missing); reinstall assetgen with a C compiler")
    f, lower, upper, box_lo, box_hi = (np.ascontiguousarray(np.atleast_2d(v), dtype=np.float64) for v in (f, lower, upper, box_lo, box_hi))
    p, n = f.shape
    r = lower.shape[1]
    keep: list = []
    if widen is not None:
        keep = [np.ascontiguousarray(np.atleast_2d(v), dtype=np.float64) for v in widen]
        e_l, e_u = _pointers(*keep)
    else:
        e_l = e_u = None
    y, t = np.zeros((p, n)), np.zeros(p)
    z_l, z_u, zb_l, zb_u = np.zeros((p, r)), np.zeros((p, r)), np.zeros((p, n)), np.zeros((p, n))
    iterations = np.zeros(p, dtype=np.int32)
    inputs = [np.ascontiguousarray(h_band, dtype=np.float64), np.ascontiguousarray(rows.start, dtype=np.int64),
              np.ascontiguousarray(rows.values, dtype=np.float64), f, lower, upper, box_lo, box_hi]
    outputs = [y, t, z_l, z_u, zb_l, zb_u, iterations]
    if not lib.assetgen_banded_solve(rows.values.shape[1], p, n, r, *_pointers(*inputs), e_l, e_u, int(widen is not None), cost,
                                     tolerance, max_iterations, *_pointers(*outputs)):
        raise MemoryError("the banded solver could not allocate its workspace")
    return BandedResult(y, t, z_l, z_u, zb_l, zb_u, iterations > 0, np.abs(iterations))


def polish(h_band: np.ndarray, rows: BandedRows, f, lower, upper, box_lo, box_hi, result: BandedResult,
           side: np.ndarray, side_box: np.ndarray, rounds: int = 8) -> BandedResult:
    """The exact optimum of each problem's active set, from a first guess (``side`` (P, R) and ``side_box``
    (P, n): +1 held at the upper bound, -1 at the lower, 0 free) corrected one change a round while a round's
    answer breaks a bound or pulls the wrong way (up to ``rounds``). Each round solves the equality-constrained
    QP by the method of multipliers on banded matrices. ``converged`` says which problems settled; the caller
    still checks the answers and keeps whichever passes."""
    lib = _library()
    f, lower, upper, box_lo, box_hi = (np.ascontiguousarray(np.atleast_2d(v), dtype=np.float64) for v in (f, lower, upper, box_lo, box_hi))
    outputs = [np.array(v, dtype=np.float64, order="C") for v in (result.y, result.z_lower, result.z_upper, result.zb_lower, result.zb_upper)]
    ok = np.zeros(len(f), dtype=np.int32)
    inputs = [np.ascontiguousarray(h_band, dtype=np.float64), np.ascontiguousarray(rows.start, dtype=np.int64),
              np.ascontiguousarray(rows.values, dtype=np.float64), f, lower, upper, box_lo, box_hi,
              np.array(side, dtype=np.int8, order="C"), np.array(side_box, dtype=np.int8, order="C")]
    if not lib.assetgen_banded_polish(rows.values.shape[1], len(f), f.shape[1], lower.shape[1], *_pointers(*inputs), rounds,
                                      *_pointers(*outputs, ok)):
        raise MemoryError("the banded solver could not allocate its workspace")
    y, z_l, z_u, zb_l, zb_u = outputs
    return BandedResult(y, result.t, z_l, z_u, zb_l, zb_u, ok > 0, result.iterations)


def kkt_residuals(h_band: np.ndarray, rows: BandedRows, f, lower, upper, box_lo, box_hi, y, z_l, z_u, zb_l, zb_u,
                  sigma: float = 1.0) -> np.ndarray | None:
    """(P, 4) the relative KKT residuals of ``kkt.residuals`` (primal, dual, complementarity, stationarity) of P
    answers, the multipliers times ``sigma``, compiled; None without the library."""
    lib = _library()
    if lib is None or h_band.shape[0] != rows.values.shape[1]:
        return None
    arrays = [np.ascontiguousarray(np.atleast_2d(v), dtype=np.float64) for v in (f, lower, upper, box_lo, box_hi, y, z_l, z_u, zb_l, zb_u)]
    p, n = arrays[0].shape
    out = np.empty((p, 4))
    inputs = [np.ascontiguousarray(h_band, dtype=np.float64), np.ascontiguousarray(rows.start, dtype=np.int64),
              np.ascontiguousarray(rows.values, dtype=np.float64)]
    if not lib.assetgen_banded_kkt(rows.values.shape[1], p, n, arrays[1].shape[1], *_pointers(*inputs, *arrays), float(sigma), *_pointers(out)):
        raise MemoryError("the banded solver could not allocate its workspace")
    return out


def residuals_at_zero(h_band: np.ndarray, f, lower, upper, box_lo, box_hi, y, gy) -> np.ndarray | None:
    """(P, 2) the primal and stationarity residuals of answers whose multipliers are 0 (``kkt.residuals_without_multipliers``),
    compiled; None without the library."""
    lib = _library()
    if lib is None:
        return None
    arrays = [np.ascontiguousarray(v, dtype=np.float64) for v in (h_band, f, lower, upper, box_lo, box_hi, y, gy)]
    p, n = arrays[1].shape
    out = np.empty((p, 2))
    if not lib.assetgen_residuals_at_zero(h_band.shape[0], p, n, arrays[2].shape[1], *_pointers(*arrays, out)):
        raise MemoryError("the banded solver could not allocate its workspace")
    return out


def unconstrained(h_band: np.ndarray, f: np.ndarray) -> np.ndarray | None:
    """y = -H⁻¹ f for f (P, n), by one banded Cholesky factorisation; None if H is not positive definite."""
    lib = _library()
    y = -np.array(np.atleast_2d(f), dtype=np.float64)
    if lib is None:
        from scipy.linalg import cho_solve_banded, cholesky_banded

        try:
            factor = cholesky_banded(h_band, lower=True)
        except np.linalg.LinAlgError:
            return None
        return cho_solve_banded((factor, True), y.T).T
    h = np.ascontiguousarray(h_band, dtype=np.float64)
    if not lib.assetgen_banded_factor_solve(h_band.shape[0], h_band.shape[1], *_pointers(h), y.shape[0], *_pointers(y)):
        return None
    return y


def _pointers(*arrays: np.ndarray) -> list[int]:
    """The arrays' data pointers: through ctypes' view of a writable buffer (a fifth of the time of numpy's
    ``__array_interface__``, which builds a dict each time), else numpy's (read-only or empty arrays)."""
    out = []
    for a in arrays:
        try:
            out.append(_address(_view(a)))
        except (TypeError, ValueError, BufferError):
            out.append(a.__array_interface__["data"][0])
    return out


_view, _address = ctypes.c_char.from_buffer, ctypes.addressof


def _window_inputs(slot, p0, basis, weights) -> list[np.ndarray]:
    return [np.ascontiguousarray(slot, dtype=np.int64), np.ascontiguousarray(p0, dtype=np.int64),
            np.ascontiguousarray(basis, dtype=np.float64), np.ascontiguousarray(weights, dtype=np.float64)]


def assemble_channels(d: np.ndarray, slot: np.ndarray, free: int, padded: int, p0: np.ndarray, basis: np.ndarray,
                      weights: np.ndarray, a0: np.ndarray, accel: np.ndarray, scalar: np.ndarray):
    """The viseme channels' rows and bands (``scalar``: the energy band from the first free point on), compiled
    (``channels._assemble`` is the numpy form, and the answer without the library): ([starts], [values], data,
    tie, energy), bit for bit the numpy form's; None without the library."""
    lib = _library()
    if lib is None:
        return None
    d = np.ascontiguousarray(d, dtype=np.float64)
    (pcs, channels), slots, m, r = d.shape, slot.shape[1], len(p0), len(a0)
    gram = np.ascontiguousarray(d.T @ d)  # as numpy multiplies it (the order of its sums is the library's)
    slot, p0, basis, weights = _window_inputs(slot, p0, basis, weights)
    a0, accel, scalar = (np.ascontiguousarray(a0, dtype=np.int64), np.ascontiguousarray(accel, dtype=np.float64),
                         np.ascontiguousarray(scalar, dtype=np.float64))
    count = pcs * (m + r) + free
    start, values = np.empty(count, dtype=np.int64), np.empty((count, 4 * slots))
    data, tie, energy = (np.zeros((4 * slots, padded * slots)) for _ in range(3))
    lib.assetgen_channel_assemble(pcs, channels, slots, m, r, free, padded, scalar.shape[1],
                                  *_pointers(d, gram, slot, p0, basis, weights, a0, accel, scalar, start, values, data, tie, energy))
    return [start], [values], data, tie, energy


def channel_linear(d: np.ndarray, slot: np.ndarray, free: int, padded: int, p0: np.ndarray, basis: np.ndarray,
                   weights: np.ndarray, keys: np.ndarray, values: np.ndarray, mu: float) -> np.ndarray | None:
    """f of the viseme channels' data term and tie-breaker, compiled (``channels._linear``, bit for bit); None
    without the library."""
    lib = _library()
    if lib is None:
        return None
    pulled = np.ascontiguousarray(np.asarray(d, dtype=np.float64).T @ values)  # (V, m), as numpy multiplies it
    f = np.zeros(padded * slot.shape[1])
    lib.assetgen_channel_linear(slot.shape[1], len(p0), free, padded,
                                *_pointers(pulled, *_window_inputs(slot, p0, basis, weights), np.ascontiguousarray(keys, dtype=np.int64)),
                                float(mu), *_pointers(f))
    return f


def add_to_band_compiled(band: np.ndarray, rows_first: np.ndarray, rows_values: np.ndarray, weights: np.ndarray) -> bool:
    """``spline.add_to_band`` compiled, bit for bit; False (band untouched) without the library."""
    lib = _library()
    if lib is None or not (band.flags.c_contiguous and band.dtype == np.float64):
        return False
    first = np.ascontiguousarray(rows_first, dtype=np.int64)
    values = np.ascontiguousarray(rows_values, dtype=np.float64)
    w = np.ascontiguousarray(weights if np.shape(weights) == first.shape else np.broadcast_to(weights, first.shape), dtype=np.float64)
    if not lib.assetgen_add_to_band(band.shape[0], band.shape[1], len(first), values.shape[1], *_pointers(first, values, w, band)):
        raise MemoryError("the banded solver could not allocate its workspace")
    return True


def choose_slots_compiled(middle: np.ndarray, times: np.ndarray, keys: np.ndarray, channels: int, slots: int) -> np.ndarray | None:
    """``channels.choose_slots`` compiled from each point's middle and the spoken keys' times and channels; None
    without the library."""
    lib = _library()
    if lib is None:
        return None
    middle, times = (np.ascontiguousarray(v, dtype=np.float64) for v in (middle, times))
    keys = np.ascontiguousarray(keys, dtype=np.int64)
    out = np.empty((len(middle), slots), dtype=np.int64)
    lib.assetgen_choose_slots(len(middle), len(times), channels, slots, *_pointers(middle, times, keys, out))
    return out


def energy_band_compiled(knots: np.ndarray) -> np.ndarray | None:
    """``spline.energy_band`` compiled, bit for bit; None without the library."""
    lib = _library()
    if lib is None:
        return None
    knots = np.ascontiguousarray(knots, dtype=np.float64)
    band = np.zeros((4, len(knots) - 4))
    if not lib.assetgen_energy_band(band.shape[1], *_pointers(knots, band)):
        raise MemoryError("the banded solver could not allocate its workspace")
    return band


def basis_rows_compiled(t: np.ndarray, knots: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``spline.basis_rows`` compiled, bit for bit; None without the library."""
    lib = _library()
    if lib is None:
        return None
    t = np.ascontiguousarray(t, dtype=np.float64)
    knots = np.ascontiguousarray(knots, dtype=np.float64)
    first, values = np.empty(len(t), dtype=np.int64), np.empty((len(t), degree + 1))
    knots_at, t_at, first_at, values_at = _pointers(knots, t, first, values)
    lib.assetgen_basis_rows(len(knots), knots_at, degree, len(t), t_at, first_at, values_at)
    return first, values


def knot_vector_compiled(start: float, end: float, times: np.ndarray, per_gap: int) -> np.ndarray | None:
    """``spline.knot_vector`` compiled, bit for bit; None without the library or for a time that is not finite."""
    lib = _library()
    if lib is None:
        return None
    times = np.ascontiguousarray(times, dtype=np.float64)
    knots = np.empty(8 + (len(times) + 2) * (per_gap + 1))
    times_at, knots_at = _pointers(times, knots)
    count = lib.assetgen_knot_vector(float(start), float(end), len(times), times_at, int(per_gap), knots_at)
    if count == 0:
        raise MemoryError("the banded solver could not allocate its workspace")
    return knots[:count].copy() if count > 0 else None
