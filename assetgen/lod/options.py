"""How to build a LOD chain (:class:`LodOptions`) and the error raised for invalid options or heads."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LodOptions:
    """How to build a LOD chain.

    Parameters
    ----------
    ratios : tuple of float
        Vertex count of each level as a fraction of the head's, strictly decreasing, in (0, 1].
        Default (1.0, 0.5, 0.25); 1.0 is the head itself.
    detail_weight : float
        The detail region keeps this many times the vertex fraction the static region keeps (all of
        its vertices at most). 1 decimates uniformly. Default 2.5.
    motion_threshold : float
        A vertex moved further than this fraction of the head size by any shape or in-between is
        deforming. Default 1e-3 (0.4 mm on a 40 cm head diagonal).
    halo : float
        Vertices within this fraction of the head size of a deforming or open-border vertex join the
        detail region (teeth, mouth cavity, lid margins). Default 0.02.
    small_part : float
        Closed parts (connected components without borders) smaller than this fraction of the head
        size (bounding-box diagonals), such as eyeballs, are detail. Default 0.15.
    detail_vertices : tuple of int
        Vertex indices to treat as detail whatever the rules above say. Default none.
    lock_stretch : float
        Vertices on an edge whose ends some shape moves apart by more than this many times the edge's
        rest length are never collapsed: the mouth corners, where the lips part (collapsing them
        webs the opening). Default 2.0.
    lock_lip_line : bool
        Never collapse the lips' meeting line (see :func:`lip_line`), so the mouth keeps its full
        outline and closes exactly at every level, as open borders (eye rims) do. Default True.
    max_error : float
        Deformation error to refine towards, as a fraction of the mouth width: full-head vertices
        deformed worse than this are pinned and the level is decimated again. Default 0.02.
    refine_rounds : int
        At most this many refinements; they also stop when the pinned vertices (these and the lip
        line, mouth corners and tiny parts) would take half of the detail region's vertex budget. 0
        disables refinement. Default 6.
    mouth_width_m : float or None
        Mouth width in metres, the scale of the relative errors; None estimates it from the shapes
        (see :func:`estimate_mouth_width`). Default None.
    """

    ratios: tuple[float, ...] = (1.0, 0.5, 0.25)
    detail_weight: float = 2.5
    motion_threshold: float = 1e-3
    halo: float = 0.02
    small_part: float = 0.15
    detail_vertices: tuple[int, ...] = ()
    lock_stretch: float = 2.0
    lock_lip_line: bool = True
    max_error: float = 0.02
    refine_rounds: int = 6
    mouth_width_m: float | None = None


def ratios_problem(ratios) -> str | None:
    """What is wrong with a chain of vertex fractions (each in (0, 1], strictly decreasing), or None.

    The text follows the name of the option it came from (``LodOptions.ratios``, ``--lods``, a script's
    ``lods``), so every caller reports the same rule in the same words.
    """
    try:
        values = tuple(float(r) for r in ratios)
    except (TypeError, ValueError):
        return f" must be a sequence of numbers such as (1.0, 0.5, 0.25), not {ratios!r}"
    if not values:
        return " is empty; give at least one vertex fraction, such as (1.0, 0.5, 0.25)"
    for r in values:
        if not (np.isfinite(r) and 0.0 < r <= 1.0):
            return f": {r:g} is not a vertex fraction in (0, 1]; use values such as 0.5 for half the vertices"
    for a, b in zip(values, values[1:]):
        if b == a:
            return f": {a:g} appears twice; every level needs its own ratio, e.g. (1.0, 0.5, 0.25)"
        if b > a:
            return (f" must decrease from the finest level ({a:g} is followed by {b:g}); "
                    f"sort them, e.g. {tuple(sorted(set(values), reverse=True))}")
    return None
