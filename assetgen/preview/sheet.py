"""A contact sheet like the paper's Fig. 6: the face at each phone's target time, one row per setting.

Each cell shows a front close-up of the mouth above a three-quarter view (and, for a line with gestures or an
emotion, a close-up of the eyes and brows below), labelled with the phone and its viseme; each row is headed by
its setting (as exported, another style, another speaking rate) and what its solve did.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..atomic import atomic_path
from .line import Animation, ReportLine
from .look import FaceLook
from .render import ShadedOptions, _font, render_shaded

VIEWS = ("front", "three_quarter")
EYES = "eyes"  # the third picture of a line with gestures: the eyes and brows, from the front
SHEET_BACKGROUND = (238, 238, 234)


@dataclass(frozen=True)
class SheetLayout:
    """Where everything is on a sheet of ``rows`` settings × ``columns`` phones, cells ``cell`` px wide.

    Every row: a header band (``header`` px), then per phone a label band (``label`` px) above one
    ``cell`` × ``cell`` picture per view.
    """

    rows: int
    columns: int
    cell: int
    views: tuple[str, ...] = VIEWS

    @property
    def header(self) -> int:
        return max(16, self.cell // 6)

    @property
    def label(self) -> int:
        return max(14, self.cell // 7)

    @property
    def row_height(self) -> int:
        return self.header + self.label + len(self.views) * self.cell

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the sheet in pixels."""
        return self.columns * self.cell, self.rows * self.row_height

    def picture(self, row: int, column: int, view: str) -> tuple[int, int, int, int]:
        """(left, top, right, bottom) of one picture, as PIL's ``crop`` takes it."""
        left = column * self.cell
        top = row * self.row_height + self.header + self.label + self.views.index(view) * self.cell
        return left, top, left + self.cell, top + self.cell


def label_font(size: int):
    """DejaVu Sans from matplotlib's data (it has the IPA, γ and ″ glyphs), else Pillow's default."""
    try:
        import matplotlib

        return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"), size)
    except (ImportError, OSError):
        return _font(size)


def _row_title(animation: Animation) -> str:
    reports = [t.report for t in animation.trajectories]
    policies = sorted({r.policy_applied for r in reports} - {"none"})
    gammas = sorted({round(r.gamma_used, 4) for r in reports})
    gamma = f"γ {gammas[0]:.4g}" if len(gammas) == 1 else f"γ {gammas[0]:.4g}–{gammas[-1]:.4g}"
    return f"{animation.label}: {animation.duration_s:.2f} s, {gamma}/s²" + (f", {', '.join(policies)}" if policies else "")


def write_contact_sheet(line: ReportLine, animations: list[Animation], faces: np.ndarray, look: FaceLook, path: Path | str,
                        cell: int = 160, supersample: int = 2, palette: bool = False) -> tuple[Path, SheetLayout]:
    """Render every phone of ``line`` for every animation into one PNG (atomically).

    Parameters
    ----------
    line : ReportLine
        Its phones label the columns.
    animations : list of Animation
        One row each (``line.animate`` per setting).
    faces : (F, 3) int
        The head's triangles.
    look : FaceLook
        Colours and the mouth framing.
    path : path-like
    cell : int
        Width and height of one picture, pixels.
    supersample : int
        Anti-aliasing factor of the renders.
    palette : bool
        Save with a 256-colour palette: about half the bytes (for docs), slightly banded shading.

    Returns
    -------
    (Path, SheetLayout)
        The PNG and where each picture is on it.
    """
    eyes = look.eyes_frame is not None and any(a.non_verbal is not None for a in animations)
    layout = SheetLayout(len(animations), max(len(line.phones), 1), cell, VIEWS + ((EYES,) if eyes else ()))
    sheet = Image.new("RGB", layout.size, SHEET_BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    header_font, phone_font = label_font(max(10, layout.header * 3 // 5)), label_font(max(9, layout.label * 2 // 3))
    options = {view: ShadedOptions(width=cell, height=cell, view=view, frame=look.frame(view), supersample=supersample)
               for view in VIEWS}
    if eyes:
        options[EYES] = ShadedOptions(width=cell, height=cell, view="front", frame=look.eyes_frame, supersample=supersample)
    for row, animation in enumerate(animations):
        top = row * layout.row_height
        draw.rectangle([0, top, layout.size[0], top + layout.header - 1], fill=(52, 56, 64))
        draw.text((6, top + layout.header // 8), _row_title(animation), fill=(245, 245, 245), font=header_font)
        posed = animation.points(animation.key_times)
        for column, (phone, points) in enumerate(zip(line.phones, posed)):
            left = column * cell
            draw.text((left + 4, top + layout.header + 1), f"{phone.ipa or '|'}  {phone.viseme}", fill=(20, 20, 20), font=phone_font)
            for view in layout.views:
                picture = render_shaded(points, faces, options[view], look.face_colors)
                sheet.paste(Image.fromarray(picture), layout.picture(row, column, view)[:2])
            draw.line([(left, top + layout.header), (left, top + layout.row_height)], fill=(150, 150, 150))
    path = Path(path)
    with atomic_path(path) as temp:
        (sheet.quantize(256) if palette else sheet).save(temp, format="PNG")
    return path, layout

