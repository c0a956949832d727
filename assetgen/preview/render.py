"""A small numpy software renderer for looking at heads and visemes: no GPU, no extra packages.

Perspective camera on +Z looking at the framed box, z-buffered triangles rasterised in one
vectorised pass, Lambert plus ambient shading with interpolated normals, optional colour per face.
``render_shaded`` is the faster, lit variant the previews use (a scanline rasteriser, three lights,
specular, gamma-correct); ``render_mesh`` and ``contact_sheet`` keep their pictures.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..atomic import atomic_path
from ..errors import PreviewError
from ..head.model import HeadRig, vertex_normals

VIEW_YAW_DEG = {"front": 0.0, "three_quarter": 35.0, "side": 90.0}
Frame = tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class RenderOptions:
    """How to render one picture.

    Parameters
    ----------
    size : int
        Width and height in pixels. Default 512.
    view : str
        "front", "three_quarter" (turned 35 degrees, showing the -x side) or "side" (the -x side). Default "front".
    background : (3,) int
        Background RGB 0-255. Default light grey.
    light : (3,) float
        Direction toward the light in camera space (+Z toward the viewer). Default upper left front.
    ambient : float
        Share of light that reaches every surface, 0-1. Default 0.28.
    color : (3,) float
        Surface colour (linear 0-1) where no per-face colours are given. Default a skin tone.
    frame : ((3,), (3,)) or None
        World box (min corner, max corner) to fit in the picture; None fits the points. Give the same
        box to every frame of a sheet so they share framing. Default None.
    fov_deg : float
        Field of view; small is close to orthographic. Default 20.
    margin : float
        Empty border as a fraction of the size. Default 0.05.
    supersample : int
        Rendered at this multiple of the size and averaged down (anti-aliasing). Default 2.
    """

    size: int = 512
    view: str = "front"
    background: tuple[int, int, int] = (232, 232, 228)
    light: tuple[float, float, float] = (-0.35, 0.5, 1.0)
    ambient: float = 0.28
    color: tuple[float, float, float] = (0.86, 0.66, 0.54)
    frame: Frame | None = None
    fov_deg: float = 20.0
    margin: float = 0.05
    supersample: int = 2


def zoom_to_mouth(centre, half_size_m: float = 0.032) -> Frame:
    """A framing box of ``2 * half_size_m`` around the mouth centre, for close-ups of visemes."""
    c = np.asarray(centre, dtype=float)
    return tuple(map(tuple, (c - half_size_m, c + half_size_m)))


def render_mesh(points, faces, options: RenderOptions = RenderOptions(), face_colors=None) -> np.ndarray:
    """Render a triangle mesh.

    Parameters
    ----------
    points : (N, 3) float
        Vertex positions (Y up, +Z toward the viewer), any unit.
    faces : (F, 3) int
        Triangles, counter-clockwise seen from outside (back faces are culled).
    options : RenderOptions
    face_colors : (F, 3) float in [0, 1], optional
        A colour per face (teeth white, cavity dark, ...); default ``options.color`` everywhere.

    Returns
    -------
    (size, size, 3) uint8
        The picture.
    """
    if options.view not in VIEW_YAW_DEG:
        raise PreviewError(f"view must be one of {sorted(VIEW_YAW_DEG)}, not {options.view!r}")
    points, faces = np.asarray(points, dtype=float), np.asarray(faces, dtype=np.int64)
    s = options.size * options.supersample
    sx, sy, inv_w, rot, visible = _camera(points, options, s, s)
    tri = faces[visible[faces].all(1)]
    x, y = sx[tri], sy[tri]
    area = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    keep = area < -1e-12                           # counter-clockwise on a y-down screen is negative
    tri, x, y, area = tri[keep], x[keep], y[keep], area[keep]
    x0 = np.clip(np.floor(x.min(1) - 0.5).astype(int) + 1, 0, s)
    x1 = np.clip(np.floor(x.max(1) - 0.5).astype(int) + 1, 0, s)
    y0 = np.clip(np.floor(y.min(1) - 0.5).astype(int) + 1, 0, s)
    y1 = np.clip(np.floor(y.max(1) - 0.5).astype(int) + 1, 0, s)
    w, h = x1 - x0, y1 - y0
    count = np.where((w > 0) & (h > 0), w * h, 0)
    owner = np.repeat(np.arange(len(tri)), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    px = x0[owner] + local % w[owner]
    py = y0[owner] + local // w[owner]
    cx, cy = px + 0.5, py + 0.5
    xo, yo = x[owner], y[owner]
    bary = np.stack([((xo[:, k1] - cx) * (yo[:, k2] - cy) - (xo[:, k2] - cx) * (yo[:, k1] - cy))
                     for k1, k2 in ((1, 2), (2, 0), (0, 1))], -1) / area[owner, None]
    inside = (bary >= -1e-9).all(1)
    owner, px, py, bary = owner[inside], px[inside], py[inside], bary[inside]
    z = (bary * inv_w[tri[owner]]).sum(1)
    pixel = py * s + px
    zbuf = np.full(s * s, -np.inf)
    np.maximum.at(zbuf, pixel, z)
    win = z >= zbuf[pixel]
    fid = np.full(s * s, -1)
    fid[pixel[win]] = owner[win]
    bary_img = np.zeros((s * s, 3))
    bary_img[pixel[win]] = bary[win]
    hit = fid >= 0
    normals = vertex_normals(points, faces) @ rot.T  # camera space
    normal = (bary_img[hit, :, None] * normals[tri[fid[hit]]]).sum(1)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    light = np.asarray(options.light, dtype=float) / np.linalg.norm(options.light)
    shade = options.ambient + (1 - options.ambient) * np.clip(normal @ light, 0, 1)
    colors = np.broadcast_to(options.color, (len(faces), 3)) if face_colors is None else np.asarray(face_colors)
    face_index = np.flatnonzero(visible[faces].all(1))[keep]
    image = np.tile(np.asarray(options.background, dtype=float) / 255, (s * s, 1))
    image[hit] = colors[face_index[fid[hit]]] * shade[:, None]
    image = image.reshape(s, s, 3)
    k = options.supersample
    image = image.reshape(options.size, k, options.size, k, 3).mean((1, 3))
    return np.clip(np.round(image * 255), 0, 255).astype(np.uint8)


def _font(size):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:   # Pillow without FreeType sizes
        return ImageFont.load_default()


def contact_sheet(head: HeadRig, poses, path, options: RenderOptions = RenderOptions(), *, face_colors=None,
                  mouth_centre=None, columns: int = 4) -> Path:
    """Render labelled poses into one PNG: per pose the whole head from the front, the lower face
    in three-quarter view (protrusion shows) and a front close-up of the mouth.

    Parameters
    ----------
    head : HeadRig
        Supplies the faces; its neutral points set the mouth close-up when ``mouth_centre`` is None.
    poses : list of (str, (N, 3) array)
        Label and posed points of each picture cell.
    path : path-like
        The PNG to write (atomically: a reader never sees half a file).
    options : RenderOptions
        ``size`` is the size of one view; ``view`` and ``frame`` are set per panel.
    face_colors : (F, 3) float, optional
    mouth_centre : (3,) float, optional
        Centre of the close-ups; default a guess: 38 % of the way from the nose tip (front-most
        vertex) down to the chin.
    columns : int
        Poses per row. Default 4.

    Returns
    -------
    Path
        ``path``; the sheet is ``columns * 3 * size`` wide and ``rows * (size + size // 10)`` tall.
    """
    points = np.asarray(head.points)
    if mouth_centre is None:
        nose = points[np.argmax(points[:, 2])]
        front = points[points[:, 2] > nose[2] - 0.35 * np.ptp(points[:, 2])]
        mouth_centre = nose + [0, 0.38 * (front[:, 1].min() - nose[1]), -0.1 * np.ptp(points[:, 2])]
    stacked = np.concatenate([p for _, p in poses])
    full = tuple(map(tuple, (stacked.min(0), stacked.max(0))))
    scale = float(np.linalg.norm(np.ptp(points, axis=0)))
    lower_face = np.asarray(mouth_centre) + [0.0, 0.02 * scale, 0.0]   # eyes to chin
    panels = (replace(options, view="front", frame=full),
              replace(options, view="three_quarter", frame=zoom_to_mouth(lower_face, 0.15 * scale)),
              replace(options, view="front", frame=zoom_to_mouth(mouth_centre, 0.085 * scale)))
    size, label_h = options.size, options.size // 10
    rows = -(-len(poses) // columns)
    sheet = Image.new("RGB", (columns * 3 * size, rows * (size + label_h)), tuple(options.background))
    draw, font = ImageDraw.Draw(sheet), _font(max(10, label_h * 7 // 10))
    for k, (label, posed) in enumerate(poses):
        left, top = (k % columns) * 3 * size, (k // columns) * (size + label_h)
        draw.text((left + 8, top + label_h // 8), label, fill=(20, 20, 20), font=font)
        for i, panel in enumerate(panels):
            picture = render_mesh(posed, head.faces, panel, face_colors)
            sheet.paste(Image.fromarray(picture), (left + i * size, top + label_h))
        draw.line([(left, top), (left, top + size + label_h)], fill=(160, 160, 160))
    path = Path(path)
    with atomic_path(path) as temp:
        sheet.save(temp, format="PNG")
    return path


# --- Shaded previews: several lights, specular, gamma-correct, fast enough for video -----------------

@dataclass(frozen=True)
class Light:
    """A directional light: ``direction`` toward the light in camera space (+Z toward the viewer),
    ``intensity`` in linear units, ``specular`` whether it makes highlights."""

    direction: tuple[float, float, float]
    intensity: float
    specular: bool = True


# A portrait three-point rig: key from the upper left, a weak fill from the right, a rim from above behind.
PORTRAIT_LIGHTS = (Light((-0.65, 0.5, 0.55), 1.1), Light((0.75, 0.0, 0.6), 0.3, specular=False),
                   Light((0.2, 0.9, -0.4), 0.4, specular=False))


@dataclass(frozen=True)
class ShadedOptions:
    """How :func:`render_shaded` lights and frames a picture.

    Parameters
    ----------
    width, height : int
        Picture size in pixels. Default 512 × 512.
    view : str
        A key of ``VIEW_YAW_DEG``: "front", "three_quarter" or "side". Default "front".
    frame : ((3,), (3,)) or None
        World box to fit, as for :class:`RenderOptions`; None fits the points.
    fov_deg, margin : float
        Field of view (default 20) and empty border as a fraction of the size (default 0.04).
    supersample : int
        Rendered at this multiple and averaged down. Default 1 (video); 2 for stills.
    lights : tuple of Light
        Default :data:`PORTRAIT_LIGHTS`.
    ambient : float
        Linear light reaching every surface. Default 0.08.
    specular, shininess : float
        Blinn-Phong highlight strength (default 0.10) and exponent (default 28): a soft skin sheen.
    background : ((3,), (3,)) int
        RGB 0-255 at the top and the bottom of a vertical gradient.
    color : (3,) float
        Surface colour (sRGB 0-1) where no per-face colours are given.
    """

    width: int = 512
    height: int = 512
    view: str = "front"
    frame: Frame | None = None
    fov_deg: float = 20.0
    margin: float = 0.04
    supersample: int = 1
    lights: tuple[Light, ...] = PORTRAIT_LIGHTS
    ambient: float = 0.08
    specular: float = 0.10
    shininess: float = 28.0
    background: tuple[tuple[int, int, int], tuple[int, int, int]] = ((62, 66, 74), (24, 26, 30))
    color: tuple[float, float, float] = (0.86, 0.66, 0.54)


def _camera(points: np.ndarray, options: RenderOptions | ShadedOptions, width: int, height: int):
    """Screen x, y (pixels), 1/depth (affine in screen space: interpolate it), the camera rotation and which
    points lie in front of the camera. The framed box's projected corners fit the picture, so framing does
    not depend on the pose."""
    lo, hi = (np.asarray(b, dtype=float) for b in (options.frame or (points.min(0), points.max(0))))
    yaw = np.radians(VIEW_YAW_DEG[options.view])
    rot = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    centre = (lo + hi) / 2
    corners = (np.array([[(i >> k & 1) for k in range(3)] for i in range(8)]) * (hi - lo) + lo - centre) @ rot.T
    distance = np.linalg.norm(hi - lo) / 2 / np.tan(np.radians(options.fov_deg) / 2)
    extent = corners[:, :2] / (distance - corners[:, 2:])
    mid = (extent.max(0) + extent.min(0)) / 2
    span = np.ptp(extent, axis=0)
    focal = min(width * (1 - 2 * options.margin) / span[0], height * (1 - 2 * options.margin) / span[1])
    view = (points - centre) @ rot.T
    depth = distance - view[:, 2]
    inv_w = 1.0 / np.maximum(depth, 1e-9)
    sx = width / 2 + focal * (view[:, 0] * inv_w - mid[0])
    sy = height / 2 - focal * (view[:, 1] * inv_w - mid[1])
    return sx, sy, inv_w, rot, depth > 1e-6 * distance


def rasterise(sx, sy, inv_w, faces, width: int, height: int):
    """Z-buffered coverage of counter-clockwise triangles (back faces culled), vectorised by scanline.

    For every row a triangle spans, its three edge functions give the exact run of covered pixel
    centres (``i + 0.5``), so only covered pixels are expanded; the depth test keeps the largest
    1/depth per pixel. No Python loop over triangles, rows or pixels.

    Parameters
    ----------
    sx, sy, inv_w : (N,) float
        Screen position in pixels (y down) and 1/depth of each vertex.
    faces : (F, 3) int
    width, height : int

    Returns
    -------
    pixel : (P,) int64
        Flat indices (row * width + column) of the covered pixels, increasing.
    face : (P,) int64
        Row of ``faces`` seen at each of them.
    bary : (P, 3) float32
        Perspective-correct barycentric weights of that triangle's corners.
    """
    # per-corner columns (k = 0, 1, 2) as 1-D arrays: numpy reduces along a length-3 axis slowly
    x, y, w = ([np.take(v, faces[:, k]) for k in range(3)] for v in (sx, sy, inv_w))
    # edge k is opposite corner k: lambda_k(p) = a_k px + b_k py + c_k (screen-space barycentric weight)
    i1, i2 = (1, 2, 0), (2, 0, 1)
    a = [y[i1[k]] - y[i2[k]] for k in range(3)]
    b = [x[i2[k]] - x[i1[k]] for k in range(3)]
    c = [x[i1[k]] * y[i2[k]] - x[i2[k]] * y[i1[k]] for k in range(3)]
    area = c[0] + c[1] + c[2]              # twice the signed area
    index = np.flatnonzero(area < -1e-12)  # counter-clockwise on a y-down screen is negative
    inverse = 1.0 / area[index]
    a, b, c = ([m[index] * inverse for m in v] for v in (a, b, c))
    x, y, w = ([m[index] for m in v] for v in (x, y, w))
    x0 = np.clip(np.ceil(np.minimum(np.minimum(*x[:2]), x[2]) - 0.5), 0, width).astype(np.int64)
    x1 = np.clip(np.floor(np.maximum(np.maximum(*x[:2]), x[2]) - 0.5), -1, width - 1).astype(np.int64)
    y0 = np.clip(np.ceil(np.minimum(np.minimum(*y[:2]), y[2]) - 0.5), 0, height).astype(np.int64)
    y1 = np.clip(np.floor(np.maximum(np.maximum(*y[:2]), y[2]) - 0.5) + 1, 0, height).astype(np.int64)
    za, zb, zc = (v[0] * w[0] + v[1] * w[1] + v[2] * w[2] for v in (a, b, c))   # 1/w is affine in screen space
    rows = np.maximum(y1 - y0, 0)
    row_tri = np.repeat(np.arange(len(index)), rows)
    row_y = np.take(y0 - np.cumsum(rows) + rows, row_tri) + np.arange(rows.sum())
    centre_y = row_y + 0.5
    # per row and edge: a_k px + d_k >= 0 bounds px from below (a_k > 0) or above (a_k < 0)
    lower = np.take(x0, row_tri).astype(np.float64) + 0.5
    upper = np.take(x1, row_tri).astype(np.float64) + 0.5
    ra, d = [], []
    for k in range(3):
        ak = np.take(a[k], row_tri)
        dk = np.take(b[k], row_tri) * centre_y + np.take(c[k], row_tri) + 1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = -dk / ak
        lower = np.where(ak > 0, np.maximum(lower, bound), lower)
        upper = np.where(ak < 0, np.minimum(upper, bound), upper)
        upper = np.where((ak == 0) & (dk < 0), -np.inf, upper)   # parallel to the row and outside: empty
        ra.append(ak)
        d.append(dk)
    q0 = np.ceil(np.clip(lower, -1, width + 1) - 0.5).astype(np.int64)
    q1 = np.floor(np.clip(upper, -2, width + 1) - 0.5).astype(np.int64)
    count = np.maximum(q1 - q0 + 1, 0)
    # np.take: the same gather as fancy indexing, several times faster on these sizes
    pixel_row = np.repeat(np.arange(len(row_tri)), count)
    px = np.take(q0 - np.cumsum(count) + count, pixel_row) + np.arange(count.sum())
    row_depth = np.take(zb, row_tri) * centre_y + np.take(zc, row_tri)
    depth = np.take(np.take(za, row_tri), pixel_row) * (px + 0.5) + np.take(row_depth, pixel_row)
    pixel = np.take(row_y * width, pixel_row) + px
    zbuf = np.full(width * height, -np.inf)
    np.maximum.at(zbuf, pixel, depth)
    win = np.flatnonzero(depth >= np.take(zbuf, pixel))
    winner = np.full(width * height, -1, dtype=np.int64)
    winner[pixel[win]] = win                      # ties (a shared edge): either triangle will do
    hit = np.flatnonzero(winner >= 0)
    chosen = np.take(winner, hit)
    row = np.take(pixel_row, chosen)
    tri = np.take(row_tri, row)
    centre_x = (np.take(px, chosen) + 0.5).astype(np.float32)
    lam = np.empty((len(hit), 3), dtype=np.float32)
    for k in range(3):   # screen-space weights x 1/w ...
        lam[:, k] = np.maximum(np.take(ra[k].astype(np.float32), row) * centre_x + np.take(d[k].astype(np.float32), row), 0)
        lam[:, k] *= np.take(w[k].astype(np.float32), tri)
    lam /= np.maximum(lam[:, 0] + lam[:, 1] + lam[:, 2], 1e-30)[:, None]   # ... normalised: perspective-correct
    return hit, np.take(index, tri), lam


_SRGB = (np.arange(4096, dtype=np.float32) / 4095) ** (1 / 2.2)   # linear -> sRGB encoding table


def _background(options: ShadedOptions, width: int, height: int) -> np.ndarray:
    top, bottom = (np.asarray(c, dtype=np.float32) / 255 for c in options.background)
    ramp = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None, None]
    return np.broadcast_to(top * (1 - ramp) + bottom * ramp, (height, width, 3)).reshape(-1, 3)


def render_shaded(points, faces, options: ShadedOptions = ShadedOptions(), face_colors=None) -> np.ndarray:
    """Render a triangle mesh lit by several lights, with per-pixel interpolated vertex normals.

    Diffuse and Blinn-Phong specular light are summed in linear light and encoded to sRGB, so shadows
    fall off as on camera. Framing is the same as :func:`render_mesh` (a fixed ``frame`` keeps every
    frame of a video or sheet framed alike).

    Parameters
    ----------
    points : (N, 3) float
        Vertex positions (Y up, +Z toward the viewer), any unit.
    faces : (F, 3) int
        Triangles, counter-clockwise seen from outside (back faces are culled).
    options : ShadedOptions
    face_colors : (F, 3) float in [0, 1], optional
        sRGB colour per face; default ``options.color``.

    Returns
    -------
    (height, width, 3) uint8
    """
    if options.view not in VIEW_YAW_DEG:
        raise PreviewError(f"view must be one of {sorted(VIEW_YAW_DEG)}, not {options.view!r}")
    points, faces = np.asarray(points, dtype=float), np.asarray(faces, dtype=np.int64)
    k = options.supersample
    width, height = options.width * k, options.height * k
    sx, sy, inv_w, rot, visible = _camera(points, options, width, height)
    index = np.flatnonzero(visible[faces].all(1))
    hit, face, bary = rasterise(sx, sy, inv_w, faces[index], width, height)
    face = index[face]
    image = _background(options, width, height).copy()
    if len(hit):
        normals = vertex_normals(points @ rot.T, faces).astype(np.float32)
        corners = np.take(faces, face, axis=0)
        normal = sum(bary[:, k, None] * np.take(normals, corners[:, k], axis=0) for k in range(3))
        normal /= np.maximum(np.sqrt(normal[:, 0] ** 2 + normal[:, 1] ** 2 + normal[:, 2] ** 2), 1e-12)[:, None]
        colors = np.asarray(options.color if face_colors is None else face_colors, dtype=np.float32)
        albedo = np.take(np.broadcast_to(colors ** 2.2, (len(faces), 3)), face, axis=0)   # sRGB -> linear
        diffuse = np.full(len(hit), options.ambient, dtype=np.float32)
        highlight = np.zeros(len(hit), dtype=np.float32)
        for light in options.lights:
            direction = np.asarray(light.direction, dtype=np.float32)
            direction /= np.linalg.norm(direction)
            lambert = normal @ direction
            diffuse += light.intensity * np.clip(lambert, 0, None)
            if light.specular and options.specular > 0:
                half = direction + np.float32([0, 0, 1])
                half /= np.linalg.norm(half)
                highlight += light.intensity * np.where(lambert > 0, np.clip(normal @ half, 0, None) ** options.shininess, 0)
        linear = albedo * diffuse[:, None] + options.specular * highlight[:, None]
        image[hit] = np.take(_SRGB, np.minimum(linear * (len(_SRGB) - 1), len(_SRGB) - 1).astype(np.int32))
    image = image.reshape(options.height, k, options.width, k, 3).mean((1, 3)) if k > 1 else image.reshape(height, width, 3)
    return np.clip(np.round(image * 255), 0, 255).astype(np.uint8)
