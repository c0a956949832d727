"""A procedural sample head with a real mouth and 15 viseme blendshapes, and the non-verbal shapes the gestures
and emotions drive (lids that close, brows that raise and knit, a smile, eyes that look about), for demos and tests.

The skin is one sheet of rings centred on the mouth, the way an artist lays edge loops around the
lips. Cut open at the lips, the sheet rolls inward as the mouth cavity, so the lips part onto a dark
inside with teeth and a tongue. Each viseme is a parameter vector of a small articulatory model (jaw
hinge, lip rounding/spreading/closure, lower-lip tuck, tongue tip and back), not hand-placed deltas.

The expression shapes (:data:`EXPRESSIONS`) are fields over the rest mesh too: each upper lid turns about its
eyeball's centre down onto the lower lid, the brows and the skin over them slide up or down and in, the mouth
corners go up, out and back with the cheek, and the eyeballs turn. The head turns about :data:`NECK_PIVOT`.

Units are metres, Y up, +Z toward the viewer (glTF). Proportions follow average adult
anthropometry: crown +0.113, eyes +0.017, nose tip -0.017, lips -0.052, chin -0.105.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..head.model import BlendShape, HeadRig, vertex_normals

_Y_MOUTH = -0.052                          # stomion: where the lips meet
_HALF_MOUTH = 0.025                        # the mouth is 5 cm wide at rest
_REST_HALF_GAP = 0.0005                    # lips 1 mm apart at rest: the mouth is a real opening
_CENTRE = np.array([0.0, -0.005, 0.0])     # the skin is star-shaped about this point
_HINGE = np.array([0.0, -0.008, -0.006])   # jaw hinge (TMJ): in front of the ear, at its height
_EYE, _EYE_RADIUS = np.array([0.031, 0.017]), 0.0118
_UPPER_EDGE = _Y_MOUTH - 0.0005            # incisal edge of the upper teeth, just behind the lips
_LOWER_EDGE = _Y_MOUTH - 0.0025            # lower incisors 2 mm higher, behind the upper (overbite)
_ARCH = (0.025, 0.026)                     # dental arch: x = W sin t, z = front - D (1 - cos t)
_MOUTH_FRONT = np.array([0.0, _Y_MOUTH, 0.097])
_R0 = float(np.linalg.norm(_MOUTH_FRONT - _CENTRE))
_POLE = (_MOUTH_FRONT - _CENTRE) / _R0     # the skin rings are centred on this direction
_ACROSS, _UP = np.array([1.0, 0.0, 0.0]), np.cross(_POLE, [1.0, 0.0, 0.0])

SKIN, UPPER_TEETH, LOWER_TEETH, TONGUE, EYE, EAR, EYELID = range(7)
_COLOURS = {"skin": (0.86, 0.66, 0.54), "lips": (0.74, 0.42, 0.42), "inner_lip": (0.62, 0.3, 0.32),
            "gum": (0.45, 0.17, 0.19), "cavity": (0.2, 0.06, 0.07), "throat": (0.08, 0.02, 0.03),
            "teeth": (0.94, 0.92, 0.85), "tongue": (0.78, 0.38, 0.42), "sclera": (0.95, 0.94, 0.92),
            "iris": (0.33, 0.22, 0.13), "pupil": (0.04, 0.03, 0.03), "lashes": (0.16, 0.1, 0.08)}
_KEY = {name: k for k, name in enumerate(_COLOURS)}
NECK_PIVOT = np.array([0.0, -0.04, -0.015])   # where the skull turns on the neck (atlanto-occipital), metres
EXPRESSIONS = ("eye_blink_L", "eye_blink_R", "brow_inner_up", "brow_outer_up_L", "brow_outer_up_R", "brow_down_L",
               "brow_down_R", "smile_L", "smile_R", "eyes_look_left", "eyes_look_right", "eyes_look_up", "eyes_look_down")
_GAZE_DEG = 12.0                              # how far the look shapes turn the eyes


@dataclass(frozen=True)
class SampleHeadOptions:
    """Resolution of the sample head; every value is deterministic (there is no seed).

    Parameters
    ----------
    around : int
        Vertices on each ring around the mouth (even). Default 48.
    mouth_spacing_m : float
        Ring spacing at the lips, metres. Default 0.0016.
    face_spacing_m : float
        Largest ring spacing over the face (out to the eyes), metres. Default 0.007.
    back_growth : float
        How fast the spacing grows past the eyes toward the back of the head. Default 0.12.
    eye_segments, eyelid_segments, tongue_segments : int
        Vertices around each eyeball, eye opening and the tongue. Defaults 16, 24 and 16.
    """

    around: int = 48
    mouth_spacing_m: float = 0.0016
    face_spacing_m: float = 0.007
    back_growth: float = 0.12
    eye_segments: int = 16
    eyelid_segments: int = 24
    tongue_segments: int = 16


@dataclass(frozen=True)
class Articulation:
    """A mouth posture: the articulatory model's parameters (0-1 unless marked)."""

    jaw_deg: float = 0.0         # jaw opening about the hinge, degrees
    round: float = 0.0           # corners toward the middle, lateral lips close: a round opening
    protrude: float = 0.0        # lips forward
    spread: float = 0.0          # corners outward and back, lips thin
    close: float = 0.0           # lip edges meet whatever the jaw does
    press: float = 0.0           # closed lips pressed: vermilion thins and moves back
    upper_raise: float = 0.0     # upper lip up, showing the upper teeth
    lower_tuck: float = 0.0      # lower lip up and back against the upper incisors
    tongue_tip: float = 0.0      # tongue tip toward the alveolar ridge behind the upper teeth
    tongue_forward: float = 0.0  # tip further forward and down, visible under the upper teeth
    tongue_back: float = 0.0     # dorsum raised at the back (velar /k/, /x/)


VISEMES: dict[str, Articulation] = {
    "mouth_sil": Articulation(jaw_deg=0.3),
    "mouth_A": Articulation(jaw_deg=13.0, spread=0.1, upper_raise=0.3),
    "mouth_E": Articulation(jaw_deg=6.5, spread=0.45, upper_raise=0.25),
    "mouth_I": Articulation(jaw_deg=2.5, spread=1.0, upper_raise=0.45),
    "mouth_O": Articulation(jaw_deg=8.0, round=0.65, protrude=1.0),
    "mouth_W": Articulation(jaw_deg=4.0, round=1.0, protrude=1.3),
    "mouth_BMP": Articulation(jaw_deg=1.0, close=1.0, press=0.7),
    "mouth_F": Articulation(jaw_deg=2.5, upper_raise=0.8, lower_tuck=1.0),
    "mouth_DST": Articulation(jaw_deg=2.0, spread=0.35, upper_raise=0.2, tongue_tip=0.8),
    "mouth_L": Articulation(jaw_deg=7.5, upper_raise=0.2, tongue_tip=1.0, tongue_forward=1.0),
    "mouth_N": Articulation(jaw_deg=3.5, tongue_tip=1.0, tongue_forward=0.3),
    "mouth_R": Articulation(jaw_deg=4.0, protrude=0.35, tongue_tip=0.9, tongue_forward=0.5),
    "mouth_J": Articulation(jaw_deg=6.0, tongue_back=1.0),
    "mouth_K": Articulation(jaw_deg=4.5, tongue_back=1.0),
    "mouth_CHY": Articulation(jaw_deg=2.5, round=0.35, protrude=0.9, upper_raise=0.3),
}


@dataclass(frozen=True)
class SampleHeadParts:
    """Where things are in the sample head's arrays, for tests, close-ups and coloured renders.

    Parameters
    ----------
    lip_edge : (around,) int64
        The ring where the lips meet, counter-clockwise (seen from the front) from the right (+x) corner.
    upper_lip_centre, lower_lip_centre : int
        Midline vertices of the upper and lower lip edge.
    mouth_corners : (2,) int64
        Right (+x) and left corner vertices.
    part : (N,) int64
        Part code per vertex: SKIN (skin and mouth cavity), UPPER_TEETH, LOWER_TEETH, TONGUE, EYE,
        EAR, EYELID.
    tongue_tip : int
        Front-most tongue vertex.
    face_colors : (F, 3) float64
        Linear RGB in [0, 1] per face: skin, lips, gums, cavity, teeth, tongue, eyes.
    mouth_centre : (3,) float64
        Middle of the mouth at rest, metres: centre for mouth close-ups.
    """

    lip_edge: np.ndarray
    upper_lip_centre: int
    lower_lip_centre: int
    mouth_corners: np.ndarray
    part: np.ndarray
    tongue_tip: int
    face_colors: np.ndarray
    mouth_centre: np.ndarray


def _smooth(x):
    """C2 smoothstep clamped to [0, 1]: weights fall off without kinks and are exactly 0 outside."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (x * (6 * x - 15) + 10)


def _g(x):
    return np.exp(-np.square(x))


def _smin(a, b, k):
    """Polynomial smooth minimum: joins two distance fields over a band of width k."""
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * k / 4


def _ellipsoid(p, centre, radii):
    q = (p - centre) / radii   # a distance bound (Quilez): its zero set is exact, which is all we use
    k0 = np.linalg.norm(q, axis=1)
    return k0 * (k0 - 1.0) / np.linalg.norm(q / radii, axis=1)


def _head_sdf(p):
    """Cranium, face mass and neck, smoothly joined: the head before features are sculpted."""
    cranium = _ellipsoid(p, (0.0, 0.025, -0.007), (0.074, 0.088, 0.099))
    face = _ellipsoid(p, (0.0, -0.05, 0.033), (0.056, 0.06, 0.063))
    radial = np.hypot(p[:, 0], p[:, 2] + 0.014) - 0.035    # neck: a capped cylinder, rim rounded by 15 mm
    axial = np.abs(p[:, 1] + 0.1) - 0.055
    neck = np.minimum(np.maximum(radial, axial), 0) + np.hypot(np.maximum(radial, 0), np.maximum(axial, 0)) - 0.015
    return _smin(_smin(cranium, face, 0.03), neck, 0.03)


def _radial_surface(directions):
    """First crossing of the head surface along each ray from the centre (march, then bisect)."""
    r = np.linspace(0.02, 0.32, 151)
    outside = (_head_sdf((_CENTRE + r[:, None, None] * directions).reshape(-1, 3)) > 0).reshape(len(r), -1)
    k = np.argmax(outside, axis=0)
    lo, hi = r[k - 1], r[k]
    for _ in range(28):
        mid = (lo + hi) / 2
        out = _head_sdf(_CENTRE + mid[:, None] * directions) > 0
        lo, hi = np.where(out, lo, mid), np.where(out, mid, hi)
    return _CENTRE + ((lo + hi) / 2)[:, None] * directions


def _sculpt(p, u, v, eyes=True, hide_orbit=False):
    """Face features as forward (+z) relief on the front of the head; (u, v) are mouth-plane metres."""
    x, y, z = p.T
    ax = np.abs(x)
    t = np.clip((0.028 - y) / 0.045, 0.0, 1.0)        # 0 at the nasion, 1 at the nose tip
    ridge = np.where(y > -0.017, 0.004 + 0.021 * t ** 1.2, 0.025 * _g((y + 0.017) / 0.0085))
    nose = ridge * _smooth((0.042 - y) / 0.014) * _g(x / (0.0055 + 0.0075 * t))
    dz = np.maximum(nose, 0.009 * _g((ax - 0.0115) / 0.0055) * _g((y + 0.025) / 0.006))   # with alae
    dz += 0.007 * _g((y - 0.07) / 0.025) * _g(x / 0.045)                          # fuller forehead
    dz += 0.005 * _g((y - 0.037) / 0.007) * _g((x / 0.042) ** 2)                 # brow ridge
    dz += 0.005 * _g(np.hypot((ax - 0.043) / 0.016, (y + 0.006) / 0.014))         # cheekbones
    dz += 0.018 * _g(np.hypot(x / 0.022, (y + 0.09) / 0.013))                      # chin
    corner = _smooth(1 - np.abs(u) / (_HALF_MOUTH + 0.003))
    lips = corner * np.where(v >= 0, 0.0045 * _g((v - 0.004) / 0.0035), 0.005 * _g((v + 0.0045) / 0.0045))
    dz += lips + 0.003 * _g(np.hypot(u / 0.032, v / 0.03))                         # lips over the teeth
    dz -= 0.0025 * _g(np.hypot(u / 0.02, (v + 0.0165) / 0.005))                    # mentolabial fold
    dz -= 0.0012 * _g(u / 0.0035) * _smooth((v - 0.008) / 0.004) * _smooth((0.024 - v) / 0.004)  # philtrum
    front = _smooth((z - 0.01) / 0.05)
    z = z + dz * front
    ex, ey, ez = _eye_centre() if eyes or hide_orbit else (0, 0, 0)
    if eyes:   # the lids lie on the eyeball
        r2 = (ax - ex) ** 2 + (y - ey) ** 2
        lid = ez + np.sqrt(np.maximum((_EYE_RADIUS + 0.0013) ** 2 - r2, 0.0))
        z = z + front * _g(r2 / 0.0115 ** 2) * (lid - z)
    if hide_orbit:   # the coarse skin sinks under the finer eyelid patch laid over the orbit
        z = z - front * 0.008 * _g(((ax - ex) / 0.0145) ** 2 + ((y - ey) / 0.011) ** 2)
    return np.stack([x, y, z], -1)


@lru_cache(maxsize=1)
def _eye_centre():
    """Right eyeball centre: its front sits just behind where the skin would be without the eye."""
    target = np.array([[_EYE[0], _EYE[1], 0.08]])
    for _ in range(3):   # aim the ray so it lands on the eye position
        surface = _sculpt(_radial_surface(_unit(target - _CENTRE)), np.ones(1), np.ones(1), eyes=False)[0]
        target[0, :2] += _EYE - surface[:2]
    return surface - [0, 0, _EYE_RADIUS + 0.0012]


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _grid_faces(first, n_rings, n, start_pole=None, end_pole=None):
    """Triangles between consecutive rings of n vertices, quad diagonals mirrored across x = 0."""
    i, j = np.meshgrid(np.arange(n_rings - 1), np.arange(n), indexing="ij")
    a, b = first + i * n + j, first + i * n + (j + 1) % n
    c, d = b + n, a + n
    left = (np.cos(2 * np.pi * (j + 0.5) / n) < 0)[..., None]
    faces = [np.where(left, np.stack([a, b, d], -1), np.stack([a, b, c], -1)).reshape(-1, 3),
             np.where(left, np.stack([b, c, d], -1), np.stack([a, c, d], -1)).reshape(-1, 3)]
    ring = np.arange(n)
    if start_pole is not None:
        faces.append(np.stack([np.full(n, start_pole), first + (ring + 1) % n, first + ring], -1))
    if end_pole is not None:
        last = first + (n_rings - 1) * n
        faces.append(np.stack([last + ring, last + (ring + 1) % n, np.full(n, end_pole)], -1))
    return np.concatenate(faces)


def _outward(points, faces, centre=None):
    """Wind a component counter-clockwise seen from outside: positive signed volume if closed, or
    normals facing away from ``centre`` if open."""
    p = points[faces]
    if centre is None:
        facing = np.einsum("ij,ij->", p[:, 0], np.cross(p[:, 1], p[:, 2]))
    else:
        facing = np.einsum("ij,ij->", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 0] - centre)
    return faces if facing > 0 else faces[:, ::-1]


def _sphere(thetas, n):
    """Unit sphere with poles on +z (front) and -z and rings at the given polar angles."""
    phi = 2 * np.pi * np.arange(n) / n
    inner = thetas[1:-1, None]
    rings = np.stack([np.sin(inner) * np.cos(phi), np.sin(inner) * np.sin(phi), np.cos(inner) + 0 * phi], -1)
    points = np.vstack([[0, 0, 1], rings.reshape(-1, 3), [0, 0, -1]])
    return points, _grid_faces(1, len(inner), n, 0, len(points) - 1)


def _sheet(o):
    """Skin and mouth cavity as one closed sheet of rings around the mouth, with mouth-model fields."""
    n = o.around
    alpha = 2 * np.pi * np.arange(n) / n
    sin_a = np.round(np.sin(alpha), 12)            # exactly 0 at both corners, so they match
    sizes = [_REST_HALF_GAP]
    while True:   # fine at the lips, coarser over the face, coarse at the back of the head
        step = min(o.mouth_spacing_m + 0.2 * sizes[-1], o.face_spacing_m) + o.back_growth * max(sizes[-1] - 0.11, 0)
        if sizes[-1] + 1.5 * step > np.pi * _R0:
            break
        sizes.append(sizes[-1] + step)
    s = np.array(sizes)[:, None]
    # Rings in the mouth plane: a slit with pointed corners at the lips, becoming circles.
    half_width = s - s[0] + _HALF_MOUTH * np.exp(-(s - s[0]) / 0.03)
    pointed = np.arcsin(0.985 * np.cos(alpha)) / np.arcsin(0.985)
    u = half_width * (s / half_width * np.cos(alpha) + (1 - s / half_width) * pointed)
    v = s * sin_a
    # Cupid's bow: the upper vermilion rings dip at the philtrum and peak either side of it.
    bow = _smooth(s / 0.004) * _smooth((0.018 - s) / 0.009)
    v -= (v > 0) * bow * (0.0013 * _g(u / 0.004) - 0.0005 * _g((np.abs(u) - 0.0065) / 0.003))
    beta = np.arctan2(v, u)   # outer rings: more vertices toward the eyes and nose, fewer toward the neck
    beta += 0.3 * _smooth((s - 0.02) / 0.05) * np.cos(beta)
    u, v = np.hypot(u, v) * np.cos(beta), np.hypot(u, v) * np.sin(beta)
    rho = np.hypot(u, v).ravel() / _R0   # exponential map of the mouth plane onto the head
    across, up = (u.ravel() / np.maximum(rho * _R0, 1e-12))[:, None], (v.ravel() / np.maximum(rho * _R0, 1e-12))[:, None]
    d = np.cos(rho)[:, None] * _POLE + np.sin(rho)[:, None] * (across * _ACROSS + up * _UP)
    skin = _sculpt(_radial_surface(d), u.ravel(), v.ravel(), hide_orbit=True).reshape(len(s), n, 3)
    back_pole = _sculpt(_radial_surface(-_POLE[None]), np.ones(1), np.ones(1))
    # Inside, from the lips in: inner lip, vestibule in front of the teeth, cheeks, throat.
    edge, z_mid = skin[0], skin[0, n // 4, 2]
    lip_shape = u[0] / _HALF_MOUTH
    inner = edge + np.stack([0 * alpha, 0.002 * np.sign(sin_a) * _smooth(1 - np.abs(lip_shape) / 0.95), -0.0045 + 0 * alpha], -1)
    lower_side = sin_a < 0   # the lower vestibule stays above the mentolabial fold, close under the skin
    vestibule = np.stack([0.026 * lip_shape, _Y_MOUTH + np.where(lower_side, 0.013, 0.015) * sin_a,
                          edge[:, 2] - np.where(lower_side, 0.008, 0.0065)], -1)
    cavity = [np.stack([w * np.cos(alpha), _Y_MOUTH + dy + h * np.where(lower_side, 1.07, 1.0) * sin_a, z_mid - back + 0 * alpha], -1)
              for w, h, dy, back in ((0.016, 0.011, -0.002, 0.062), (0.027, 0.016, -0.001, 0.045), (0.031, 0.0185, 0, 0.022))]
    rings = np.concatenate([np.stack(cavity + [vestibule, inner]), skin])
    throat = [[0.0, _Y_MOUTH - 0.003, z_mid - 0.068]]
    points = np.vstack([throat, rings.reshape(-1, 3), back_pole])
    faces = _outward(points, _grid_faces(1, len(rings), n, 0, len(points) - 1))
    # Fields: signed ring (0 = lip edge, < 0 inside), column, mouth-plane (u, v). Inside the mouth
    # (u, v) is the point's own place, so the cavity wall moves like the skin in front of it.
    ring = np.concatenate([[-6], np.repeat(np.arange(-5, len(s)), n), [len(s)]])
    column = np.concatenate([[-1], np.tile(np.arange(n), len(rings)), [-1]])
    u = np.concatenate([[0.0], rings[:5, :, 0].ravel(), u.ravel(), [1.0]])
    v = np.concatenate([[0.0], rings[:5, :, 1].ravel() - _Y_MOUTH, v.ravel(), [1.0]])
    col = np.maximum(column, 0)
    depth = np.array([1.0, 1.0, 0.02, 0.007, 0.0])[np.clip(ring + 5, 0, 4)]   # pseudo distance inside
    edge_distance = np.where(ring >= 0, np.hypot(u - u[col + 1 + 5 * n], v - v[col + 1 + 5 * n]), depth)
    # Jaw side: sharp along the lip edge, blending over about 15 mm of cheek (and deep inside).
    size = np.concatenate([[0.0], np.zeros(5 * n), np.repeat(s.ravel(), n), [1.0]])
    tau = np.where(ring >= 0, np.minimum(0.05 + size / 0.02, 0.015 / np.maximum(size, 1e-9)), np.where(ring >= -1, 0.05, 0.35))
    lower = np.where(column >= 0, _smooth(0.5 - sin_a[col] / (2 * tau)), 0.5)
    jaw = lower * _smooth((points[:, 2] + 0.012) / 0.035) * _smooth((points[:, 1] + 0.135) / 0.03)
    lips = (ring >= 0) & (ring <= np.where(v > 0, np.searchsorted(s.ravel(), 0.0075), np.searchsorted(s.ravel(), 0.0095)))
    labels = np.select([ring <= -4, ring == -3, ring == -2, ring == -1, lips], [_KEY[k] for k in
                       ("throat", "cavity", "gum", "inner_lip", "lips")], _KEY["skin"])
    face_label = labels[faces].max(1)   # inside, the deeper label wins (keys are ordered by depth)
    face_label = np.where((ring[faces] >= 0).all(1) & ~lips[faces].all(1), _KEY["skin"], face_label)   # clean border
    fields = dict(ring=ring, column=column, u=u, v=v, edge_distance=edge_distance, lower=lower, jaw=jaw)
    return points, faces, face_label, fields, float(z_mid - 0.0085)


def _eyelids(side, n):
    """A fine patch of skin over one orbit with an almond opening onto the eyeball.

    The head's skin is too coarse here to cut a clean eye opening, so it sinks under the middle
    of this patch (``hide_orbit``); the patch samples the same surface, so its rim does not show.
    """
    ex, ey, ez = _eye_centre()
    alpha = 2 * np.pi * np.arange(n) / n
    pointed = np.arcsin(0.97 * np.cos(alpha)) / np.arcsin(0.97)
    edge = np.stack([0.0115 * pointed, np.where(np.sin(alpha) > 0, 0.0047, 0.0037) * np.sin(alpha)
                     + 0.0007 * pointed], -1)                            # outer corner a little higher
    outer = np.stack([np.where(np.cos(alpha) > 0, 0.03, 0.021) * np.cos(alpha), 0.025 * np.sin(alpha) + 0.001], -1)
    fractions = np.array([0.0, 0.04, 0.12, 0.25, 0.42, 0.62, 0.82, 1.0])
    xy = (edge + fractions[:, None, None] * (outer - edge)).reshape(-1, 2) + [ex, ey]
    target = np.column_stack([xy, np.full(len(xy), ez + 0.012)])
    for _ in range(3):   # aim each ray so it lands on its (x, y)
        hit = _sculpt(_radial_surface(_unit(target - _CENTRE)), np.ones(len(xy)), np.ones(len(xy)))
        target[:, :2] += xy - hit[:, :2]
    ring = np.repeat(np.arange(len(fractions)), n)
    on_eye = ez + np.sqrt(np.maximum(_EYE_RADIUS ** 2 - np.sum((hit[:, :2] - [ex, ey]) ** 2, axis=1), 0)) + 0.0003
    # A hair in front of the coarse skin (whose chords cut corners), meeting it at the rim.
    hit[:, 2] = np.where(ring == 0, on_eye, hit[:, 2] + 0.0004 * _smooth((1 - fractions[ring]) / 0.4))
    hit[:, 0] *= side
    faces = _outward(hit, _grid_faces(0, len(fractions), n), centre=_CENTRE)
    lashes = (ring[faces] <= 1).all(1) & (hit[faces, 1].mean(1) > ey + 0.001)   # upper lid margin
    return hit, faces, np.where(lashes, _KEY["lashes"], _KEY["skin"])


def _eyeball(side, n):
    thetas = np.array([0, 0.18, 0.32, 0.5, 0.62, 0.85, 1.15, 1.5, 1.9, 2.4, 2.8, np.pi])
    unit, faces = _sphere(thetas, n)
    polar = np.arccos(_unit(unit[faces].mean(1))[:, 2])
    labels = np.select([polar < 0.18, polar < 0.5], [_KEY["pupil"], _KEY["iris"]], _KEY["sclera"])
    points = unit * _EYE_RADIUS + _eye_centre() * [side, 1, 1]
    return points, _outward(points, faces), labels


def _teeth(z_front, upper):
    """Twelve boxes along the dental arch, their labial faces on the arch."""
    widths = np.array([8.5, 6.5, 7.5, 7.0, 6.5, 10.0] if upper else [5.5, 6.0, 7.0, 7.0, 7.0, 11.0]) / 1000
    depths = np.array([3.5, 3.5, 5.5, 7.0, 7.0, 9.0]) / 1000
    half_width, height, sign = (_ARCH[0], 0.0175, 1.0) if upper else (_ARCH[0] - 0.0035, 0.0175, -1.0)
    t = np.linspace(0.0, 1.6, 400)
    length = np.concatenate([[0], np.cumsum(np.hypot(np.diff(half_width * np.sin(t)), np.diff(_ARCH[1] * np.cos(t))))])
    corners = np.array([[(i >> k & 1) * 2 - 1 for k in range(3)] for i in range(8)], dtype=float)
    box_faces = np.array([[4, 6, 2], [4, 2, 0], [1, 3, 7], [1, 7, 5], [1, 5, 4], [1, 4, 0],   # outward, CCW
                          [2, 6, 7], [2, 7, 3], [2, 3, 1], [2, 1, 0], [4, 5, 7], [4, 7, 6]])
    points, faces = [], []
    for side in (1.0, -1.0):
        for k, tc in enumerate(np.interp(np.cumsum(widths) - widths / 2, length, t)):
            tangent = _unit(np.array([side * half_width * np.cos(tc), 0, -_ARCH[1] * np.sin(tc)]))
            normal = np.cross(tangent, [0.0, 1.0, 0.0]) * side   # horizontal, out of the arch
            edge = (_UPPER_EDGE if upper else _LOWER_EDGE) + sign * 0.0006 * k   # back teeth sit higher
            centre = np.array([side * half_width * np.sin(tc), edge + sign * height / 2,
                               z_front - _ARCH[1] * (1 - np.cos(tc))]) - normal * depths[k] / 2
            axes = np.stack([tangent * widths[k] * 0.45, [0, height / 2, 0], normal * depths[k] / 2])
            faces.append(box_faces[:, :: 1 if np.linalg.det(axes) > 0 else -1] + 8 * len(points))
            points.append(centre + corners @ axes)
    faces = np.vstack(faces)
    return np.vstack(points), faces, np.full(len(faces), _KEY["teeth"])


def _ear(side):
    """A flattened ellipsoid with a dished outer face (concha) and a raised rim (helix)."""
    unit, faces = _sphere(np.linspace(0, np.pi, 9), 14)
    out, sin_t = unit[:, 2], np.hypot(unit[:, 0], unit[:, 1])   # pole axis = outward from the head
    thickness = np.where(out > 0, 0.007 * out - 0.008 * (1 - sin_t), 0.006 * out)
    yaw, tilt = np.radians(25.0), np.radians(-12.0)             # back edge flares out; top leans back
    rot_y = np.array([[np.cos(yaw), 0, -np.sin(yaw)], [0, 1, 0], [np.sin(yaw), 0, np.cos(yaw)]])
    rot_x = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    p = np.stack([thickness, 0.031 * unit[:, 1], 0.018 * unit[:, 0]], -1) @ (rot_x @ rot_y).T + [0.075, 0.004, -0.014]
    p[:, 0] *= side
    faces = _outward(p, faces)
    return p, faces, np.full(len(faces), _KEY["skin"])


def _tongue(n, tip_z):
    """A flattened ellipsoid on the mouth floor, tip (front pole) behind the lower incisors."""
    unit, faces = _sphere(np.linspace(0, np.pi, 13), n)
    p = unit * [0.019, 0.0078, 0.028] + [0, _Y_MOUTH - 0.0125, tip_z - 0.028]
    p[:, 1] = np.maximum(p[:, 1], _Y_MOUTH - 0.0175)
    return p, _outward(p, faces), np.full(len(faces), _KEY["tongue"])


@dataclass(frozen=True)
class _Geometry:
    points: np.ndarray
    faces: np.ndarray
    face_label: np.ndarray     # index into _COLOURS per face
    part: np.ndarray
    teeth_front_z: float
    ring: np.ndarray           # per vertex, from _sheet (padded over the other parts)
    column: np.ndarray
    u: np.ndarray
    v: np.ndarray
    edge_distance: np.ndarray
    lower: np.ndarray
    jaw: np.ndarray
    lip_edge: np.ndarray
    tongue: np.ndarray
    tongue_s: np.ndarray       # 0 at the tongue root, 1 at the tip


def _build(o: SampleHeadOptions) -> _Geometry:
    sheet, sheet_faces, sheet_labels, fields, teeth_front = _sheet(o)
    parts = [((sheet, sheet_faces, sheet_labels), SKIN), (_teeth(teeth_front, True), UPPER_TEETH),
             (_teeth(teeth_front - 0.004, False), LOWER_TEETH), (_tongue(o.tongue_segments, teeth_front - 0.0085), TONGUE)]
    parts += [(_eyeball(s, o.eye_segments), EYE) for s in (1.0, -1.0)] + [(_ear(s), EAR) for s in (1.0, -1.0)]
    parts += [(_eyelids(s, o.eyelid_segments), EYELID) for s in (1.0, -1.0)]
    offsets = np.cumsum([0] + [len(p) for (p, _, _), _ in parts])
    part = np.concatenate([np.full(len(p), code) for (p, _, _), code in parts])
    pad = {"ring": -99, "column": -1, "u": 1.0, "v": 1.0, "edge_distance": 1.0, "lower": 0.0, "jaw": 0.0}
    fields = {k: np.concatenate([f, np.full(len(part) - len(f), pad[k])]) for k, f in fields.items()}
    fields["jaw"][(part == LOWER_TEETH) | (part == TONGUE)] = 1.0   # they ride on the mandible
    points = np.vstack([p for (p, _, _), _ in parts])
    tongue = np.flatnonzero(part == TONGUE)
    along = points[tongue, 2]
    fields.update(lip_edge=1 + 5 * o.around + np.arange(o.around), tongue=tongue,
                  tongue_s=(along - along.min()) / np.ptp(along))
    return _Geometry(points=points, faces=np.vstack([f + off for ((_, f, _), _), off in zip(parts, offsets)]),
                     face_label=np.concatenate([lab for (_, _, lab), _ in parts]), part=part,
                     teeth_front_z=teeth_front, **fields)


def _rotate_jaw(p, angle):
    """Rotate each point about the hinge's x axis by its own angle (positive opens: chin down)."""
    q = p - _HINGE
    c, s = np.cos(angle), np.sin(angle)
    rotated = np.stack([q[:, 0], c * q[:, 1] - s * q[:, 2], s * q[:, 1] + c * q[:, 2]], -1)
    return p + (rotated - q)   # an exactly zero delta where the angle is zero


def _column_shift(g, p, delta_per_column, falloff_m, side_mask):
    """Move lip-ring vertices by their column's delta, fading with distance from the lip edge."""
    weight = np.where((g.column >= 0) & side_mask, _smooth(1 - g.edge_distance / falloff_m), 0.0)
    return p + weight[:, None] * delta_per_column[np.maximum(g.column, 0)]


def _articulate(g: _Geometry, a: Articulation) -> np.ndarray:
    """Posed points for one articulation: lip shaping, jaw rotation, closure, tuck, tongue."""
    p, x = g.points.copy(), g.points[:, 0]
    sheet = g.column >= 0
    d_slit = np.hypot(np.maximum(np.abs(g.u) - _HALF_MOUTH, 0), g.v)   # distance from the mouth slit
    region = np.where(sheet, _smooth(1 - d_slit / 0.026), 0.0)       # lips and the skin they pull
    narrow = np.where(sheet, _smooth(1 - d_slit / 0.02), 0.0)
    lateral, centre = np.minimum((g.u / _HALF_MOUTH) ** 2, 1.0), _smooth(1 - np.abs(g.u) / _HALF_MOUTH)
    p[:, 0] += region * x * (0.16 * a.spread - 0.45 * a.round)
    p[:, 1] += narrow * ((1 - 2 * g.lower) * centre * 0.0012 * a.spread + (1 - g.lower) * 0.004 * a.upper_raise)
    p[:, 1] -= narrow * 0.2 * a.press * np.clip(g.v, -0.012, 0.012) * (g.ring >= 0)
    p[:, 2] += narrow * (0.007 * a.protrude + 0.004 * a.round * (0.5 + lateral) - 0.0015 * a.press)
    p[:, 2] -= region * 0.006 * a.spread * lateral
    p = _rotate_jaw(p, np.radians(a.jaw_deg) * g.jaw)
    p += g.jaw[:, None] * [0.0, -0.0001 * a.jaw_deg, 0.0004 * a.jaw_deg]   # the condyle slides forward too
    n = len(g.lip_edge)
    j = np.arange(1, n // 2)
    upper, lower = p[g.lip_edge[j]], p[g.lip_edge[n - j]]
    # Closure: the edges meet at their midpoint, 0.05 mm past it so no gap shows; rounding closes the sides.
    amount = np.maximum(a.close, 0.85 * a.round * _smooth((np.abs(g.u[g.lip_edge[j]]) / _HALF_MOUTH - 0.3) / 0.5))
    overlap, shift = np.array([0.0, 0.00005, 0.0]), np.zeros((n, 3))
    shift[j] = amount[:, None] * ((upper + lower) / 2 - overlap - upper)
    shift[n - j] = amount[:, None] * ((upper + lower) / 2 + overlap - lower)
    p = _column_shift(g, p, shift, 0.012, sheet)
    # Lower-lip tuck (F): the lower edge goes up and back onto the upper incisors.
    lower = p[g.lip_edge[n - j]]
    front = g.teeth_front_z - _ARCH[1] * (1 - np.sqrt(1 - np.minimum(np.abs(lower[:, 0]) / _ARCH[0], 1) ** 2))
    target = np.stack([lower[:, 0], np.full(len(j), _UPPER_EDGE + 0.0015), front - 0.0005], -1)
    shift = np.zeros((n, 3))
    shift[n - j] = a.lower_tuck * _smooth(1 - np.abs(g.u[g.lip_edge[n - j]]) / (0.95 * _HALF_MOUTH))[:, None] * (target - lower)
    p = _column_shift(g, p, shift, 0.016, sheet & (g.lower > 0.5))
    # Tongue: the front bends toward the alveolar ridge; the back rises for velars.
    tip = g.tongue[np.argmax(g.tongue_s)]
    alveolar = [0.0, _UPPER_EDGE + 0.003 - 0.002 * a.tongue_forward, g.teeth_front_z - 0.0055 + 0.0015 * a.tongue_forward]
    p[g.tongue] += _smooth((g.tongue_s - 0.3) / 0.7)[:, None] * (a.tongue_tip * (alveolar - p[tip]))
    p[g.tongue, 1] += 0.009 * a.tongue_back * _g((g.tongue_s - 0.3) / 0.22)
    return p


def _blink(g: _Geometry, o: SampleHeadOptions, side: float) -> np.ndarray:
    """One eye closed (``side`` +1: the face's left, +x): each upper-lid column turns about the eyeball's centre
    until its margin passes the lower margin facing it (the lower lid rises a little to meet it); the turn fades
    out over the lid toward the brow, so the lid folds as a lid does, and the margin slides over the eyeball."""
    n = o.eyelid_segments
    rings = 8   # _eyelids' fractions
    lid = np.flatnonzero(g.part == EYELID)[(0 if side > 0 else rings * n):][: rings * n]
    p = g.points.copy()
    centre = _eye_centre() * [side, 1, 1]
    q = p[lid] - centre
    ring, column = np.repeat(np.arange(rings), n), np.tile(np.arange(n), rings)
    alpha = 2 * np.pi * np.arange(n) / n
    elevation = np.arctan2(q[:, 1], q[:, 2])
    margin = elevation[:n]                              # ring 0: the lid margins
    upper = np.sin(alpha) > 1e-9
    facing = (n - np.arange(n)) % n                     # upper column j faces lower column n - j
    turn = np.where(upper, margin - margin[facing] + np.radians(1.5), 0.0)   # past the lower margin: no slit shows
    fractions = np.array([0.0, 0.04, 0.12, 0.25, 0.42, 0.62, 0.82, 1.0])
    fade = _smooth(1 - fractions[ring] / 0.62)
    angle = np.where(upper[column], 0.92 * turn[column] * fade, -0.08 * turn[facing][column] * fade)
    c, s = np.cos(angle), np.sin(angle)
    radius = 1.0 + np.where(upper[column], 0.02, 0.0) * fade   # the closing lid rides just in front of the lower
    turned = np.stack([q[:, 0], (c * q[:, 1] - s * q[:, 2]) * radius, (s * q[:, 1] + c * q[:, 2]) * radius], -1)
    p[lid] = centre + turned
    return p


def _skin_field(g: _Geometry, centre_xy, radii, delta) -> np.ndarray:
    """Posed points: the skin outside (and the eyelid patches over it, which sample the same surface) moved by
    ``delta`` × a smooth bump around ``centre_xy``, on the front of the face only and fading above the lid margin."""
    p = g.points.copy()
    x, y, z = p.T
    skin = ((g.part == SKIN) & (g.ring >= 0)) | (g.part == EYELID)
    bump = _g(np.hypot((x - centre_xy[0]) / radii[0], (y - centre_xy[1]) / radii[1]))
    front = _smooth((z - 0.03) / 0.03)
    ex, ey, _ = _eye_centre()
    above_eye = _smooth((y - ey - 0.003) / 0.009)     # the lid margins and the eyes stay where they are
    weight = np.where(skin, bump * front * above_eye, 0.0)
    weight[weight < 1e-4] = 0.0                        # exactly still beyond the bump
    return p + weight[:, None] * np.asarray(delta)


def _smile(g: _Geometry, side: float) -> np.ndarray:
    """One mouth corner up, out and back, the cheek above it raised; both lips at the corner move alike, so a
    closed mouth stays closed."""
    p = g.points.copy()
    sheet = g.column >= 0
    corner = np.where(sheet, _smooth(1 - np.hypot(g.u - side * _HALF_MOUTH, 1.3 * g.v) / 0.032), 0.0)
    p += corner[:, None] * [side * 0.0035, 0.0045, -0.0025]
    x, y, z = g.points.T
    cheek = np.where((g.part == SKIN) & (g.ring >= 0),
                     _g(np.hypot((x - side * 0.04) / 0.016, (y + 0.018) / 0.014)) * _smooth((z - 0.03) / 0.03), 0.0)
    cheek[cheek < 1e-4] = 0.0
    return p + cheek[:, None] * [0.0, 0.002, 0.0012]


def _look(g: _Geometry, yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """Both eyeballs turned about their centres: ``yaw`` toward the face's left (+x), ``pitch`` up."""
    p = g.points.copy()
    yaw, pitch = np.radians(yaw_deg), np.radians(pitch_deg)
    ry = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    rx = np.array([[1, 0, 0], [0, np.cos(pitch), -np.sin(pitch)], [0, np.sin(pitch), np.cos(pitch)]])
    rotation = ry @ rx.T   # rx.T: a positive pitch turns the front pole (+z) up (+y)
    for side in (1.0, -1.0):
        centre = _eye_centre() * [side, 1, 1]
        eye = np.flatnonzero((g.part == EYE) & (np.sign(g.points[:, 0]) == side))
        p[eye] = centre + (p[eye] - centre) @ rotation.T
    return p


def _expressions(g: _Geometry, o: SampleHeadOptions) -> dict[str, np.ndarray]:
    """Posed points of every shape in :data:`EXPRESSIONS`."""
    return {
        "eye_blink_L": _blink(g, o, 1.0), "eye_blink_R": _blink(g, o, -1.0),
        "brow_inner_up": _skin_field(g, (0.0, 0.039), (0.02, 0.013), (0.0, 0.0055, 0.0)),
        "brow_outer_up_L": _skin_field(g, (0.036, 0.037), (0.014, 0.012), (0.0, 0.0045, 0.0)),
        "brow_outer_up_R": _skin_field(g, (-0.036, 0.037), (0.014, 0.012), (0.0, 0.0045, 0.0)),
        "brow_down_L": _skin_field(g, (0.018, 0.035), (0.013, 0.011), (-0.002, -0.0035, 0.001)),
        "brow_down_R": _skin_field(g, (-0.018, 0.035), (0.013, 0.011), (0.002, -0.0035, 0.001)),
        "smile_L": _smile(g, 1.0), "smile_R": _smile(g, -1.0),
        "eyes_look_left": _look(g, _GAZE_DEG, 0.0), "eyes_look_right": _look(g, -_GAZE_DEG, 0.0),
        "eyes_look_up": _look(g, 0.0, 0.7 * _GAZE_DEG), "eyes_look_down": _look(g, 0.0, -0.7 * _GAZE_DEG),
    }


def sample_head_parts(options: SampleHeadOptions = SampleHeadOptions()) -> SampleHeadParts:
    """Landmarks, part labels and render colours of the head :func:`build_sample_head` returns."""
    g = _build(options)
    n, edge = options.around, g.lip_edge
    return SampleHeadParts(lip_edge=edge, upper_lip_centre=int(edge[n // 4]), lower_lip_centre=int(edge[3 * n // 4]),
                           mouth_corners=edge[[0, n // 2]], part=g.part, tongue_tip=int(g.tongue[np.argmax(g.tongue_s)]),
                           face_colors=np.array(list(_COLOURS.values()))[g.face_label],
                           mouth_centre=g.points[edge].mean(0) - [0, 0, 0.004])


def build_sample_head(options: SampleHeadOptions = SampleHeadOptions()) -> HeadRig:
    """Build the procedural sample head with its 15 viseme blendshapes and its 13 expression shapes.

    Parameters
    ----------
    options : SampleHeadOptions
        Mesh resolution; the result depends on nothing else (no randomness).

    Returns
    -------
    HeadRig
        Metres, Y up, +Z toward the viewer; about 0.22 m from crown to chin, with a 5 cm mouth and a
        neck stub. One vertex array holds skin with mouth cavity, teeth, tongue, eyes, eyelids and
        ears, wound counter-clockwise seen from outside, with unit normals, cylindrical UVs in
        [0, 1] and the shapes of :data:`VISEMES`, then those of :data:`EXPRESSIONS`.
    """
    g = _build(options)
    shapes = tuple(BlendShape.from_dense(name, _articulate(g, a) - g.points) for name, a in VISEMES.items())
    shapes += tuple(BlendShape.from_dense(name, posed - g.points) for name, posed in _expressions(g, options).items())
    p = g.points
    uvs = np.stack([0.5 + np.arctan2(p[:, 0], p[:, 2]) / (2 * np.pi), (p[:, 1] - p[:, 1].min()) / np.ptp(p[:, 1])], -1)
    return HeadRig(points=p, faces=g.faces, shapes=shapes, normals=vertex_normals(p, g.faces),
                   uvs=np.clip(uvs, 0.0, 1.0), meters_per_unit=1.0, up_axis="Y", mesh_name="sample_head",
                   notes=("procedural sample head (assetgen.sample_head)",))
