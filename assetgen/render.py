"""A small numpy software renderer for looking at heads and visemes: no GPU, no extra packages.

Perspective camera on +Z looking at the framed box, z-buffered triangles rasterised in one
vectorised pass, Lambert plus ambient shading with interpolated normals, optional colour per face.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .atomic import atomic_path
from .model import HeadRig, vertex_normals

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
        raise ValueError(f"view must be one of {sorted(VIEW_YAW_DEG)}, not {options.view!r}")
    points, faces = np.asarray(points, dtype=float), np.asarray(faces, dtype=np.int64)
    s = options.size * options.supersample
    lo, hi = (np.asarray(b, dtype=float) for b in (options.frame or (points.min(0), points.max(0))))
    yaw = np.radians(VIEW_YAW_DEG[options.view])
    rot = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    centre = (lo + hi) / 2
    corners = (np.array([[(i >> k & 1) for k in range(3)] for i in range(8)]) * (hi - lo) + lo - centre) @ rot.T
    distance = np.linalg.norm(hi - lo) / 2 / np.tan(np.radians(options.fov_deg) / 2)
    # Fit the framed box's projected corners, so framing does not depend on the pose.
    extent = corners[:, :2] / (distance - corners[:, 2:])
    mid = (extent.max(0) + extent.min(0)) / 2
    focal = s * (1 - 2 * options.margin) / np.ptp(extent, axis=0).max()
    view = (points - centre) @ rot.T
    depth = distance - view[:, 2]
    inv_w = 1.0 / np.maximum(depth, 1e-9)          # affine in screen space: interpolate this
    sx = s / 2 + focal * (view[:, 0] * inv_w - mid[0])
    sy = s / 2 - focal * (view[:, 1] * inv_w - mid[1])
    tri = faces[(depth[faces] > 1e-6 * distance).all(1)]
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
    normals = vertex_normals(view, faces)
    normal = (bary_img[hit, :, None] * normals[tri[fid[hit]]]).sum(1)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    light = np.asarray(options.light, dtype=float) / np.linalg.norm(options.light)
    shade = options.ambient + (1 - options.ambient) * np.clip(normal @ light, 0, 1)
    colors = np.broadcast_to(options.color, (len(faces), 3)) if face_colors is None else np.asarray(face_colors)
    face_index = np.flatnonzero((depth[faces] > 1e-6 * distance).all(1))[keep]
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
