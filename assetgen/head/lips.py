"""The lips a /p b m/ closes (``LipPairs``): vertex pairs of the upper and lower lip that the head's own B.M.P
brings together, and their gap as an affine function of the shape weights.

A vertex is linear in the shape weights, so the gap between two vertices measured along a fixed direction is
too: ``gap(w) = g0 + G @ w`` exactly, in metres. The pairs come from the binding's recipes, not from names or
landmarks, so any head that binds B.M.P has them:

1. Candidates: each vertex the visemes move far from B.M.P, with the vertices near it in the B.M.P pose.
2. Each candidate's distance in the 15 viseme poses (the binding's recipes). The viseme that holds the pair
   furthest apart opens it, and the pair's closing direction is the vector from its lower vertex to its upper
   one in that pose. Which one is lower comes from the jaw: the opening visemes move the lower lip most, and
   the mean of that motion is the way the mouth opens, whatever the file's up axis or node transforms.
3. What B.M.P leaves of the pair: its distance at B.M.P or, for lips pressed past each other, where they
   meet on the way there from the widest pose (a pair that meets head on leaves nothing). B.M.P brings the pair together when that is within a tenth of its
   widest distance (lips touch; the teeth, the cheeks inside and the skin around only come nearer) and the
   pair parts within 60° of the jaw's way (up and down, not sideways at the corners). Its closure is its
   widest distance less what B.M.P leaves; the strong pairs are closed at least half as much as the most.
4. The mouth's width is the strong pairs' principal axis. Cut into ``LipOptions.slices`` equal slices, each
   slice keeps the pair B.M.P leaves nearest to touching for how far apart the visemes hold it and, of
   those as near, the one that parts most: pairs along the whole lip line, so the corners, where vertices
   crowd, do not outnumber the middle.

Comparing B.M.P with every viseme, not with Neutral alone, matters: an ARKit or VRM head rests with its lips
closed (VRM's B.M.P is the base mesh itself), so B.M.P brings nothing together that the rest had apart, yet
every vowel opens what a /p b m/ must close.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..errors import BindingError
from .binding import BoundVisemes
from .model import HeadRig
from .visemes import VISEMES

CLOSING_VISEME = "B.M.P"
TOUCH_TIE = 0.001  # of a pair's widest distance: pairs left this near to touching count as touching alike
MAX_CANDIDATES = 2_000_000  # vertex pairs looked at, at most (a face's lips: some thousands)
MIN_CLOSURE_M = 0.5e-3  # B.M.P "closes nothing" when it brings no pair this much nearer than a viseme holds it


@dataclass(frozen=True)
class LipOptions:
    """How lip pairs are found (``find_lips``).

    slices : pairs along the mouth's width, one per equal slice of it (fewer when the lips have fewer
        vertices). Default 7.
    strong : a pair counts when B.M.P closes it at least this fraction of the most any pair is closed.
        Default 0.5.
    together : B.M.P brings a pair together when it leaves it within this fraction of its widest distance in
        any viseme (the lips touch; the teeth, the cheeks inside and the skin around only come nearer).
        Default 0.1.
    """

    slices: int = 7
    strong: float = 0.5
    together: float = 0.1


def _frozen(array: np.ndarray, dtype) -> np.ndarray:
    array = np.ascontiguousarray(array, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class LipPairs:
    """P vertex pairs, upper and lower lip, and their gap as an affine function of the S shape weights.

    upper, lower : (P,) int64 vertex indices, in order along the mouth's width
    direction : (P, 3) unit vectors from the lower vertex to the upper one (head axes): the closing direction,
        as the viseme that opens the pair most holds them
    names : (S,) the head's shape names, in the head's order: the columns of ``G``
    g0 : (P,) gap at the base mesh, metres: ``direction · (upper − lower)``
    G : (P, S) metres per unit of each shape's weight: ``gap(w) = g0 + G @ w``, exactly (positions are linear
        in the weights and the direction is fixed); negative gaps are lips pressed into each other
    closed : (P,) gap at the binding's B.M.P, metres: the best the head's own closure gives
    across : (P,) each pair's place along the mouth's width, metres from its middle
    meters_per_unit : the head's, for ``measure`` on positions in its units
    """

    upper: np.ndarray
    lower: np.ndarray
    direction: np.ndarray
    names: tuple[str, ...]
    g0: np.ndarray
    G: np.ndarray
    closed: np.ndarray
    across: np.ndarray
    meters_per_unit: float = 1.0

    def __post_init__(self) -> None:
        p, s = len(self.upper), len(self.names)
        shapes = {"lower": (np.shape(self.lower), (p,)), "direction": (np.shape(self.direction), (p, 3)),
                  "g0": (np.shape(self.g0), (p,)), "G": (np.shape(self.G), (p, s)), "closed": (np.shape(self.closed), (p,)),
                  "across": (np.shape(self.across), (p,))}
        for name, (have, want) in shapes.items():
            if have != want:
                raise ValueError(f"LipPairs: {name} must be {want} for {p} pairs and {s} shapes, not {have}")
        if p == 0:
            raise ValueError("LipPairs: no pairs")
        for name in ("upper", "lower"):
            object.__setattr__(self, name, _frozen(getattr(self, name), np.int64))
        for name in ("direction", "g0", "G", "closed", "across"):
            object.__setattr__(self, name, _frozen(getattr(self, name), np.float64))
        object.__setattr__(self, "names", tuple(self.names))

    def __len__(self) -> int:
        return len(self.upper)

    def columns(self, names) -> np.ndarray:
        """(P, len(names)) the columns of ``G`` for these shapes (e.g. ``VisemeFit.names``), in that order."""
        index = {n: k for k, n in enumerate(self.names)}
        missing = [n for n in names if n not in index]
        if missing:
            raise KeyError(f"the lips know no shape {', '.join(map(repr, missing))}; they were found on shapes {', '.join(self.names)}")
        return self.G[:, [index[n] for n in names]] if len(names) else np.zeros((len(self), 0))

    def gaps(self, weights: np.ndarray, names=None) -> np.ndarray:
        """(T, P) gap of every pair, metres, for (T, S) shape weights whose columns are ``names`` (default: the
        head's shapes, ``self.names``); a shape left out weighs 0."""
        weights = np.atleast_2d(np.asarray(weights, dtype=np.float64))
        G = self.G if names is None else self.columns(list(names))
        if weights.shape[1] != G.shape[1]:
            raise ValueError(f"weights have {weights.shape[1]} columns, the shapes named are {G.shape[1]}")
        return self.g0 + weights @ G.T

    def measure(self, points: np.ndarray) -> np.ndarray:
        """(..., P) gap of every pair measured on posed vertex positions (..., N, 3) in head units, metres."""
        points = np.asarray(points, dtype=np.float64)
        apart = points[..., self.upper, :] - points[..., self.lower, :]
        return np.einsum("...pk,pk->...p", apart, self.direction) * self.meters_per_unit


def _near_pairs(points: np.ndarray, queries: np.ndarray, radius: float) -> np.ndarray | None:
    """(p, 2) distinct vertex pairs (i < j), one of them in ``queries``, at most ``radius`` apart: a grid of
    cells ``radius`` wide, each query against its own cell and the 26 around it (numpy only: a re-bake imports
    no scipy). None when more than ``MAX_CANDIDATES`` pairs would be looked at: the mesh is collapsed (a damaged
    file's vertices all in one place), and no lips can be told apart on it."""
    cell = np.floor((points - points.min(axis=0)) / radius).astype(np.int64) + 1
    dims = cell.max(axis=0) + 2
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    found, looked = [], 0
    for dx, dy, dz in itertools.product((-1, 0, 1), repeat=3):
        target = key[queries] + (dx * dims[1] + dy) * dims[2] + dz
        first = np.searchsorted(sorted_key, target, side="left")
        count = np.searchsorted(sorted_key, target, side="right") - first
        total = int(count.sum())
        looked += total
        if looked > MAX_CANDIDATES:
            return None
        if total:  # every query's run of the sorted keys, laid end to end
            starts = np.repeat(first - (np.cumsum(count) - count), count)
            found.append(np.stack([np.repeat(queries, count), order[np.arange(total) + starts]], axis=1))
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.concatenate(found)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    pairs = pairs[np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1) <= radius]
    return np.unique(np.sort(pairs, axis=1), axis=0)


def find_lips(head: HeadRig, bound: BoundVisemes, options: LipOptions = LipOptions()) -> LipPairs:
    """The lip pairs the binding's B.M.P brings together (see the module's docstring), with their gap model.

    Raises ``BindingError`` when the binding has no B.M.P, or when its B.M.P closes nothing the other visemes
    open (every pair stays within ``MIN_CLOSURE_M`` of its widest).
    """
    if CLOSING_VISEME not in bound.recipes:
        raise BindingError(f"{head.label}: binding '{bound.binding.name}' binds no {CLOSING_VISEME}, so no lips are known to "
                           f"close at /p b m/; bind it (see templates/visemes/)")
    poses = np.stack([head.points + bound.viseme_deltas(head, v) if v in bound.recipes else head.points for v in VISEMES])
    closing = poses[VISEMES.index(CLOSING_VISEME)]
    motion = np.linalg.norm(poses - closing, axis=2).max(axis=0)  # (N,) how far any viseme takes a vertex from B.M.P
    nothing = BindingError(
        f"{head.label}: the B.M.P of binding '{bound.binding.name}' ({', '.join(s for s, _ in bound.recipes[CLOSING_VISEME]) or 'the base mesh'}) "
        f"closes nothing the other visemes open (no two vertices come {MIN_CLOSURE_M * 1e3:g} mm nearer), so the lips a /p b m/ "
        f"seals cannot be found; give B.M.P the head's closed-lips shape, or bake without the seal rule (--no-seal)")
    largest = float(motion.max(initial=0.0))
    if largest * head.meters_per_unit < MIN_CLOSURE_M:  # nothing moves far enough to part anything
        raise nothing
    # a strong pair parts about as far as anything moves, so one of its vertices moves at least a quarter of
    # that, and B.M.P leaves it within a tenth of it (half as much again: the upper lip may part the other way)
    pairs = _near_pairs(closing, np.flatnonzero(motion >= 0.5 * options.strong * largest), 1.5 * options.together * largest)
    if pairs is None:
        raise nothing
    distance = np.stack([np.linalg.norm(pose[pairs[:, 0]] - pose[pairs[:, 1]], axis=1) for pose in poses])  # (15, p)
    apart_somewhere = distance.max(axis=0, initial=0.0) > 0  # vertices split at a seam stay together in every pose
    pairs, distance = pairs[apart_somewhere], distance[:, apart_somewhere]
    if not len(pairs):
        raise nothing
    widest = np.argmax(distance, axis=0)
    wide = distance.max(axis=0)
    # the jaw: of the pairs the visemes part most, the vertex the opening moves more, and the mean of its motion
    nearer = wide - distance[VISEMES.index(CLOSING_VISEME)]
    parting = nearer >= options.strong * nearer.max()
    moved = poses[widest[parting, None], pairs[parting]] - closing[pairs[parting]]  # (p', 2, 3)
    first_more = np.linalg.norm(moved[:, 0], axis=1) >= np.linalg.norm(moved[:, 1], axis=1)
    opening = np.where(first_more[:, None], moved[:, 0], moved[:, 1]).mean(axis=0)
    if not np.linalg.norm(opening) > 0:
        raise nothing
    opening /= np.linalg.norm(opening)
    direction = (poses[widest, pairs[:, 0]] - poses[widest, pairs[:, 1]]) / wide[:, None]  # first − second, widest
    flip = direction @ opening > 0  # upper − lower points against the jaw's opening
    direction[flip] *= -1
    upper = np.where(flip, pairs[:, 1], pairs[:, 0])
    lower = np.where(flip, pairs[:, 0], pairs[:, 1])
    # how far B.M.P leaves them from touching: their distance at B.M.P or, for lips pressed past each other,
    # where they meet on the way there from the widest pose (the gap along the direction is 0, the offset across
    # it is what is left: a pair that meets head on leaves nothing)
    at_widest = wide[:, None] * direction  # upper − lower where widest
    at_b = closing[upper] - closing[lower]
    gap_b = np.einsum("pk,pk->p", at_b, direction)
    meet = np.where(gap_b < 0, wide / np.where(gap_b < 0, wide - gap_b, 1.0), 1.0)
    left = np.linalg.norm(at_widest + meet[:, None] * (at_b - at_widest), axis=1)
    # brought together: within a fraction of their widest (lips touch; teeth, the cheeks inside, the skin
    # around only come nearer), and parting up and down (within 60° of the jaw's way), not sideways
    together = (left <= options.together * wide) & (-(direction @ opening) >= 0.5)
    closure = np.where(together, wide - left, 0.0)
    if closure.max() * head.meters_per_unit < MIN_CLOSURE_M:
        raise nothing
    strong = closure >= options.strong * closure.max()
    upper, lower, direction, left, closure = upper[strong], lower[strong], direction[strong], left[strong], closure[strong]
    # one pair per slice of the mouth's width
    middle = 0.5 * (closing[upper] + closing[lower])
    centre = middle.mean(axis=0)
    _, _, axes = np.linalg.svd(middle - centre, full_matrices=False)
    across = (middle - centre) @ axes[0]
    if np.sum(axes[0]) < 0:  # a fixed sign, so the order along the width does not hang on the SVD's
        across = -across
    slices = max(int(options.slices), 1)
    cuts = np.linspace(across.min(), across.max(), slices + 1)
    slice_of = np.clip(np.searchsorted(cuts, across, side="right") - 1, 0, slices - 1)
    # in each slice the pair B.M.P leaves nearest to touching for how far apart the visemes hold it; of pairs as
    # near (within TOUCH_TIE of the widest), the one that parts most
    ratio = left / (closure + left)
    chosen = []
    for s in range(slices):
        members = np.flatnonzero(slice_of == s)
        if len(members):
            touching = members[ratio[members] <= ratio[members].min() + TOUCH_TIE]
            chosen.append(int(touching[np.argmax(closure[touching])]))
    chosen = np.array(sorted(chosen, key=lambda c: across[c]), dtype=np.int64)
    upper, lower, direction = upper[chosen], lower[chosen], direction[chosen]
    return lip_model(head, bound, upper, lower, direction, across[chosen] * head.meters_per_unit)


def lip_model(head: HeadRig, bound: BoundVisemes, upper: np.ndarray, lower: np.ndarray, direction: np.ndarray,
              across: np.ndarray | None = None) -> LipPairs:
    """``LipPairs`` for given pairs and closing directions: the gap model over every shape of the head."""
    upper, lower = np.asarray(upper, dtype=np.int64), np.asarray(lower, dtype=np.int64)
    direction = np.asarray(direction, dtype=np.float64)
    direction = direction / np.linalg.norm(direction, axis=1, keepdims=True)
    mpu = head.meters_per_unit
    g0 = np.einsum("pk,pk->p", head.points[upper] - head.points[lower], direction) * mpu
    n = len(head.points)
    G = np.zeros((len(upper), len(head.shapes)))
    for s, shape in enumerate(head.shapes):
        lookup = np.zeros((n, 3))
        lookup[shape.indices] = shape.offsets
        G[:, s] = np.einsum("pk,pk->p", lookup[upper] - lookup[lower], direction) * mpu
    closing = head.points + bound.viseme_deltas(head, CLOSING_VISEME)
    closed = np.einsum("pk,pk->p", closing[upper] - closing[lower], direction) * mpu
    return LipPairs(upper, lower, direction, tuple(head.shape_names), g0, G, closed,
                    np.zeros(len(upper)) if across is None else across, mpu)
