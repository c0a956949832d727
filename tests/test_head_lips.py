"""head.lips: the lip pairs a head's B.M.P brings together, and their gap as an affine function of the shape
weights, on the sample head and on avatars of every convention built in code from its geometry (the shapes
renamed, split and re-based as ARKit, Oculus, VRM and Rocketbox heads carry them)."""
from functools import lru_cache

import numpy as np
import pytest
from conftest import REPO, SAMPLE_SHAPES, tiny_head

from assetgen.errors import BindingError
from assetgen.head.basis import BasisOptions, compute_basis
from assetgen.head.binding import require_complete, resolve_binding
from assetgen.head.context import HeadContext, prepare_head
from assetgen.head.lips import LipOptions, LipPairs, find_lips
from assetgen.head.model import BlendShape, HeadRig, vertex_normals
from assetgen.sample.head import SampleHeadOptions, build_sample_head, sample_head_parts

SMALL = SampleHeadOptions(around=24, mouth_spacing_m=0.0025, face_spacing_m=0.012, eye_segments=8, eyelid_segments=12,
                          tongue_segments=8)  # 1,536 vertices
KINDS = ("arkit", "oculus", "vrm", "rocketbox")
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # (x, y, z) → (x, −z, y)


@lru_cache(maxsize=1)
def sample_context() -> HeadContext:
    return prepare_head(REPO / "sample_heads" / "mara.glb")


@lru_cache(maxsize=2)
def _sample(options: SampleHeadOptions):
    head = build_sample_head(options)
    return head, {name: head.shape(name).dense(len(head.points)) for name in head.shape_names}


def _halves(deltas: np.ndarray, side: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The deltas split between two shapes by a (N,) weight in [0, 1] and its complement (they sum back)."""
    return deltas * side[:, None], deltas * (1.0 - side[:, None])


def avatar_rig(kind: str, options: SampleHeadOptions = SMALL) -> HeadRig:
    """The sample head's mouth as a ``kind`` avatar carries it: ARKit (lips closed at rest, B.M.P a blend of jaw,
    close, press and roll), Oculus (in centimetres, Z up), VRM (lips closed at rest, B.M.P the base mesh itself,
    five vowels) or Rocketbox (B.M.P split into an upper and a lower shape, names behind a prefix)."""
    head, d = _sample(options)
    x, y = head.points[:, 0], head.points[:, 1]
    left = np.where(x > 0, 1.0, np.where(x < 0, 0.0, 0.5))
    above = (y >= -0.052).astype(float)  # the stomion's height: upper and lower lip and face
    closed_rest = kind in ("arkit", "vrm")
    rest = d["mouth_BMP"] if closed_rest else d["mouth_sil"]

    def rel(name):
        return d[name] - rest

    if kind == "oculus":
        shapes = {f"viseme_{o}": rel(f"mouth_{s}") for o, s in (("PP", "BMP"), ("FF", "F"), ("TH", "DST"), ("DD", "DST"),
                  ("kk", "K"), ("CH", "CHY"), ("SS", "DST"), ("nn", "N"), ("RR", "R"), ("aa", "A"), ("E", "E"), ("I", "I"),
                  ("O", "O"), ("U", "W"))}
        shapes = {"viseme_sil": 0.1 * rel("mouth_A"), **shapes}
    elif kind == "rocketbox":
        up, down = _halves(rel("mouth_BMP"), above)
        shapes = {f"h_expressions.{r}_h": rel(f"mouth_{s}") for r, s in (("AE_AA", "A"), ("Ax_E", "E"), ("TD_I", "I"), ("AO_a", "O"),
                  ("UW_U", "W"), ("FV", "F"), ("S", "DST"), ("KG", "K"), ("SH_CH", "CHY"))}
        shapes.update({"h_expressions.MPB_Up_h": up, "h_expressions.MPB_Down_h": down, "h_expressions.LeyeClose_h": 0.2 * rel("mouth_I")})
    elif kind == "vrm":
        shapes = {v: rel(f"mouth_{s}") for v, s in (("A", "A"), ("I", "I"), ("U", "W"), ("E", "E"), ("O", "O"))}
        shapes["Blink"] = 0.3 * rel("mouth_E")  # one the binding leaves alone
    elif kind == "arkit":
        jaw = rel("mouth_A")
        press_l, press_r = _halves(0.2 * (d["mouth_BMP"] - d["mouth_sil"]), left)  # past closed: the lips press
        lower_l, lower_r = _halves(0.4 * jaw * (1 - above[:, None]), left)
        upper_l, upper_r = _halves(rel("mouth_I") * above[:, None], left)
        stretch_l, stretch_r = _halves(rel("mouth_E") - 0.4 * jaw, left)
        smile_l, smile_r = _halves(0.5 * rel("mouth_I"), left)
        shapes = {"jawOpen": jaw, "mouthClose": -jaw, "mouthPress_L": 2 * press_l, "mouthPress_R": 2 * press_r,
                  "mouthRollLower": 0.3 * press_l + 0.3 * press_r, "mouthRollUpper": 0.2 * (press_l + press_r),
                  "mouthLowerDown_L": lower_l, "mouthLowerDown_R": lower_r, "mouthUpperUp_L": upper_l, "mouthUpperUp_R": upper_r,
                  "mouthStretch_L": stretch_l, "mouthStretch_R": stretch_r, "mouthSmile_L": smile_l, "mouthSmile_R": smile_r,
                  "mouthFunnel": rel("mouth_O") - 0.4 * jaw, "mouthPucker": rel("mouth_W") - 0.15 * jaw,
                  "eyeBlinkLeft": 0.1 * rel("mouth_I")}
    else:
        raise ValueError(kind)
    points = head.points + rest
    scale, rotation, up, unit = 1.0, np.eye(3), "Y", 1.0
    if kind == "oculus":  # centimetres, Z up: the gaps must still come out in metres, the lips still upper over lower
        scale, rotation, up, unit = 100.0, Y_UP_TO_Z_UP, "Z", 0.01
    points = points @ rotation.T * scale
    blend = tuple(BlendShape.from_dense(name, delta @ rotation.T * scale) for name, delta in shapes.items())
    return HeadRig(points=points, faces=head.faces, shapes=blend, normals=vertex_normals(points, head.faces),
                   meters_per_unit=unit, up_axis=up, mesh_name=f"{kind}_head")


@lru_cache(maxsize=8)
def avatar(kind: str) -> HeadContext:
    """A small ``kind`` avatar bound by its shipped binding (found automatically) and reduced, as ``prepare_head``
    would have it."""
    rig = avatar_rig(kind)
    bound = require_complete(resolve_binding(rig), rig, tried_auto=True)
    assert bound.binding.name == kind
    return HeadContext(rig, bound, compute_basis(rig, bound, BasisOptions(up_to=True)))


def _lip_rings() -> np.ndarray:
    """The small head's lips: the ring where they meet and the rings either side of it (inner lip, vermilion).
    The sheet's rings are consecutive runs of ``around`` vertices."""
    edge = sample_head_parts(SMALL).lip_edge
    return np.concatenate([edge - SMALL.around, edge, edge + SMALL.around])


def _up(head: HeadRig) -> np.ndarray:
    return np.array([0.0, 1.0, 0.0]) if head.up_axis == "Y" else np.array([0.0, 0.0, 1.0])


def _weights(bound, names, viseme):
    recipe = dict(bound.recipes[viseme])
    return np.array([recipe.get(n, 0.0) for n in names])


def test_sample_head_pairs_lie_on_the_lips():
    """Seven pairs of the ring where the lips meet, upper over lower, one per slice of the mouth's width: across
    most of it and symmetric about the middle, corners not crowding in."""
    context = sample_context()
    lips = context.lips
    parts = sample_head_parts()
    edge = list(parts.lip_edge)
    n = len(edge)
    assert len(lips) == LipOptions().slices
    for u, l in zip(lips.upper, lips.lower):
        j = edge.index(u)
        assert 0 < j < n // 2 and edge.index(l) == n - j  # upper lip edge j faces lower lip edge n − j
    points = context.head.points
    assert np.all(points[lips.upper, 1] > points[lips.lower, 1])
    assert np.all(lips.direction[:, 1] > 0.9)  # the closing direction: up, tilted only by the jaw's arc
    width = np.ptp(points[parts.mouth_corners, 0])
    x = points[lips.upper, 0]
    assert np.all(np.diff(x) > 0) and np.ptp(x) >= 0.7 * width
    np.testing.assert_allclose(x, -x[::-1], atol=1e-9)
    np.testing.assert_allclose(lips.across, x, atol=0.1e-3)  # metres from the middle, along the width
    # the head's own B.M.P seals every pair (its edges meet 0.05 mm past each other), every vowel opens them
    assert np.all(lips.closed < 0) and np.all(lips.closed > -0.2e-3)
    fit = context.viseme_fit
    assert np.all(lips.gaps(_weights(context.bound, fit.names, "A"), fit.names) > 20e-3)


def test_context_finds_the_lips_once():
    context = sample_context()
    assert context.lips is context.lips and isinstance(context.lips, LipPairs)


def _random_weights(count, shapes, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.5, 1.5, size=(count, shapes))  # past [0, 1] too: the model is affine everywhere


@pytest.mark.parametrize("kind", ("sample",) + KINDS)
def test_gap_model_matches_the_mesh(kind):
    """gap(w) = g0 + G @ w is the mesh's own gap along each pair's direction: pose the head with random weights of
    every shape and measure the pairs on the vertices."""
    context = sample_context() if kind == "sample" else avatar(kind)
    head, lips = context.head, context.lips
    weights = _random_weights(12, len(head.shapes), seed=len(kind))
    n = len(head.points)
    dense = np.stack([s.dense(n) for s in head.shapes])  # (S, N, 3)
    posed = head.points + np.einsum("ts,snk->tnk", weights, dense)
    apart = posed[:, lips.upper] - posed[:, lips.lower]
    measured = np.einsum("tpk,pk->tp", apart, lips.direction) * head.meters_per_unit
    assert np.abs(lips.gaps(weights) - measured).max() <= 1e-9
    assert np.abs(lips.measure(posed) - measured).max() <= 1e-12
    # by name, in another order, a shape left out weighing 0
    names = list(reversed(head.shape_names[1:]))
    columns = [head.shape_names.index(name) for name in names]
    kept = weights.copy()
    kept[:, 0] = 0.0
    assert np.abs(lips.gaps(kept[:, columns], names) - lips.gaps(kept)).max() <= 1e-12


@pytest.mark.parametrize("kind", KINDS)
def test_every_convention_finds_its_lips(kind):
    """ARKit and VRM rest with the lips closed (VRM's B.M.P is the base mesh), Oculus is in centimetres with Z up,
    Rocketbox splits B.M.P in two: each finds pairs of the lip ring, upper over lower in its own up axis, that
    its B.M.P seals and its A opens."""
    context = avatar(kind)
    head, lips, bound = context.head, context.lips, context.bound
    assert 5 <= len(lips) <= LipOptions().slices
    assert np.all(np.isin(np.concatenate([lips.upper, lips.lower]), _lip_rings()))
    around = SMALL.around
    for u, l in zip(lips.upper, lips.lower):  # the sheet's columns: upper lip's c faces lower lip's around − c
        assert 0 < (u - 1) % around < around // 2 and (u - 1) % around + (l - 1) % around == around
    up = _up(head)
    opened = lips.gaps(_weights(bound, head.shape_names, "A"))
    assert np.all(lips.direction @ up > 0.9)
    assert np.all(opened > 10e-3)  # metres, whatever the file's unit
    assert np.all(lips.closed <= 0.05e-3)
    if kind in ("arkit", "vrm"):
        assert np.all(lips.g0 <= 0.3e-3)  # closed at rest: Neutral alone would find nothing
    np.testing.assert_allclose(lips.closed, lips.gaps(_weights(bound, head.shape_names, "B.M.P"))[0], atol=1e-12)


def test_the_full_size_avatar_finds_the_same_lips_as_the_sample_head():
    """The Oculus avatar of the full-resolution mesh: the sample head's pairs, the same gaps in metres."""
    rig = avatar_rig("oculus", SampleHeadOptions())
    bound = resolve_binding(rig)
    lips = find_lips(rig, bound)
    sample = sample_context().lips
    assert list(lips.upper) == list(sample.upper) and list(lips.lower) == list(sample.lower)
    np.testing.assert_allclose(lips.closed, sample.closed, atol=1e-8)  # mara.glb holds float32 positions


@pytest.mark.parametrize("slices", (1, 5, 9))
def test_one_pair_per_slice(slices):
    lips = find_lips(sample_context().head, sample_context().bound, LipOptions(slices=slices))
    assert len(lips) == slices and len(set(lips.upper)) == slices


def test_a_b_m_p_that_closes_nothing_is_a_binding_error():
    """Every viseme the same shape: nothing opens that B.M.P could close. And a binding without B.M.P."""
    base = avatar_rig("oculus")
    same = base.shape("viseme_aa")
    rig = HeadRig(points=base.points, faces=base.faces, shapes=tuple(BlendShape(s.name, same.indices, same.offsets) for s in base.shapes),
                  meters_per_unit=base.meters_per_unit, up_axis=base.up_axis, mesh_name="still")
    bound = resolve_binding(rig)
    with pytest.raises(BindingError, match="B.M.P .*closes nothing"):
        find_lips(rig, bound)
    flat = tiny_head(SAMPLE_SHAPES)
    still = HeadRig(points=flat.points, faces=flat.faces, shapes=tuple(BlendShape(s.name, s.indices, 0 * s.offsets) for s in flat.shapes))
    with pytest.raises(BindingError, match="closes nothing"):
        find_lips(still, resolve_binding(still))
    bound = resolve_binding(base)
    missing = type(bound)(bound.binding, {v: r for v, r in bound.recipes.items() if v != "B.M.P"}, {"B.M.P": ("viseme_PP",)})
    with pytest.raises(BindingError, match="binds no B.M.P"):
        find_lips(base, missing)


def test_lip_pairs_check_their_shapes():
    lips = sample_context().lips
    with pytest.raises(ValueError, match="G must be"):
        LipPairs(lips.upper, lips.lower, lips.direction, lips.names, lips.g0, lips.G[:, :-1], lips.closed, lips.across)
    with pytest.raises(KeyError, match="no shape 'nope'"):
        lips.columns(["nope"])
    assert not lips.G.flags.writeable
