"""The lips a /p b m/ closes (``LipPairs``): vertex pairs of the upper and lower lip that the head's own B.M.P
brings together, and their gap as an affine function of the shape weights.

A vertex is linear in the shape weights, so the gap between two vertices measured along a fixed direction is
too: ``gap(w) = g0 + G @ w`` exactly, in metres. The pairs come from the binding's recipes, not from names or
landmarks, so any head that binds B.M.P has them:

1. Candidates: each vertex some viseme moves relative to B.M.P, with its nearest vertices in the B.M.P pose,
   except those a few edges from it on the mesh (the lips meet across the mouth's slit, not along the skin).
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

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..errors import BindingError
from .binding import BoundVisemes
from .model import HeadRig
from .visemes import VISEMES

CLOSING_VISEME = "B.M.P"
TOUCH_TIE = 0.001  # of a pair's widest distance: pairs left this near to touching count as touching alike
MIN_CLOSURE_M = 0.5e-3  # B.M.P "closes nothing" when no pair comes nearer than this, of what a viseme opens


@dataclass(frozen=True)
class LipOptions:
    """How lip pairs are found (``find_lips``).

    slices : pairs along the mouth's width, one per equal slice of it (fewer when the lips have fewer
        vertices). Default 7.
    neighbours : candidates per moving vertex: its nearest vertices in the B.M.P pose. Default 12.
    strong : a pair counts when B.M.P closes it at least this fraction of the most any pair is closed.
        Default 0.5.
    together : B.M.P brings a pair together when it holds it within this fraction of its widest distance in
        any viseme (the lips touch; the teeth, the cheeks inside and the skin around only come nearer).
        Default 0.1.
    min_steps : pairs closer than this many edges on the mesh are the same lip, not upper and lower.
        Default 3.
    """

    slices: int = 7
    neighbours: int = 12
    strong: float = 0.5
    together: float = 0.1
    min_steps: int = 3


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


def _steps_apart(faces: np.ndarray, n: int, steps: int) -> sparse.csr_matrix:
    """(n, n) non-zero where two vertices are at most ``steps`` edges apart on the mesh."""
    rows = faces[:, [0, 1, 2, 1, 2, 0]].ravel()
    cols = faces[:, [1, 2, 0, 0, 1, 2]].ravel()
    near = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)) + sparse.eye(n, format="csr")
    near.data[:] = 1.0
    reach = near
    for _ in range(steps - 1):
        reach = reach @ near
        reach.data[:] = 1.0
    return reach.tocsr()


def find_lips(head: HeadRig, bound: BoundVisemes, options: LipOptions = LipOptions()) -> LipPairs:
    """The lip pairs the binding's B.M.P brings together (see the module's docstring), with their gap model.

    Raises ``BindingError`` when the binding has no B.M.P, or when its B.M.P closes nothing the other visemes
    open (every pair stays within ``MIN_CLOSURE_M`` of its widest).
    """
    if CLOSING_VISEME not in bound.recipes:
        raise BindingError(f"{head.label}: binding '{bound.binding.name}' binds no {CLOSING_VISEME}, so no lips are known to "
                           f"close at /p b m/; bind it (see templates/visemes/)")
    n = len(head.points)
    poses = np.stack([head.points + bound.viseme_deltas(head, v) if v in bound.recipes else head.points for v in VISEMES])
    closing = poses[VISEMES.index(CLOSING_VISEME)]
    motion = np.linalg.norm(poses - closing, axis=2).max(axis=0)  # (N,) how far any viseme takes a vertex from B.M.P
    nothing = BindingError(
        f"{head.label}: the B.M.P of binding '{bound.binding.name}' ({', '.join(s for s, _ in bound.recipes[CLOSING_VISEME]) or 'the base mesh'}) "
        f"closes nothing the other visemes open (no two vertices come {MIN_CLOSURE_M * 1e3:g} mm nearer), so the lips a /p b m/ "
        f"seals cannot be found; give B.M.P the head's closed-lips shape, or bake without the seal rule")
    moving = np.flatnonzero(motion > 1e-3 * max(motion.max(initial=0.0), 1e-300))
    if not len(moving) or len(head.faces) == 0:
        raise nothing
    k = min(options.neighbours + 1, n)
    _, near = cKDTree(closing).query(closing[moving], k=k)
    near = np.asarray(near).reshape(len(moving), k)
    pairs = np.sort(np.stack([np.repeat(moving, k), near.ravel()], axis=1), axis=1)
    pairs = np.unique(pairs[pairs[:, 0] != pairs[:, 1]], axis=0)
    if len(pairs):
        reach = _steps_apart(head.faces, n, options.min_steps)
        pairs = pairs[np.asarray(reach[pairs[:, 0], pairs[:, 1]]).ravel() == 0]
    if not len(pairs):
        raise nothing
    apart = poses[:, pairs[:, 0]] - poses[:, pairs[:, 1]]  # (15, p, 3): first − second
    distance = np.linalg.norm(apart, axis=2)
    apart_somewhere = distance.max(axis=0) > 0  # vertices split at a seam stay together in every pose
    pairs, apart, distance = pairs[apart_somewhere], apart[:, apart_somewhere], distance[:, apart_somewhere]
    if not len(pairs):
        raise nothing
    widest = np.argmax(distance, axis=0)
    wide = distance.max(axis=0)
    columns = np.arange(len(pairs))
    # the jaw: of the pairs the visemes part most, the vertex the opening moves more, and the mean of its motion
    nearer = wide - distance[VISEMES.index(CLOSING_VISEME)]
    parting = nearer >= options.strong * nearer.max()
    moved = poses[widest[parting, None], pairs[parting]] - closing[pairs[parting]]  # (p', 2, 3)
    first_more = np.linalg.norm(moved[:, 0], axis=1) >= np.linalg.norm(moved[:, 1], axis=1)
    opening = np.where(first_more[:, None], moved[:, 0], moved[:, 1]).mean(axis=0)
    if not np.linalg.norm(opening) > 0:
        raise nothing
    opening /= np.linalg.norm(opening)
    direction = apart[widest, columns] / wide[:, None]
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
