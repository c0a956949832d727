"""Plain-data summaries of a head and a basis: what ``assetgen inspect`` and ``assetgen basis`` print."""
from __future__ import annotations

from .basis import Basis
from .binding import BoundVisemes
from .expressions import resolve_expressions
from .model import HeadRig
from .visemes import VISEMES


def _num(value: float) -> float:
    """Round to 9 significant digits so JSON output is stable across BLAS builds."""
    return float(f"{value:.9g}")


def head_report(head: HeadRig, bound: BoundVisemes) -> dict:
    """Counts, per-shape motion (head units and metres), units, viseme and expression bindings and reader notes."""
    tolerance = head.noise_tolerance()
    expressions = resolve_expressions(head)
    return {
        "source": str(head.source),
        "mesh": head.mesh_name,
        "vertices": len(head.points),
        "faces": len(head.faces),
        "size": _num(head.size()),
        "shapes": [
            {"name": s.name, "moved_vertices": s.moved_vertices(tolerance), "max_displacement": _num(s.max_displacement()),
             "max_displacement_m": _num(s.max_displacement() * head.meters_per_unit),
             "inbetweens": [{"name": ib.name, "weight": _num(ib.weight)} for ib in s.inbetweens]}
            for s in head.shapes
        ],
        "units": {"meters_per_unit": _num(head.meters_per_unit), "up_axis": head.up_axis},
        "visemes": {
            "binding": bound.binding.name,
            "bound": bound.bound,
            "missing": list(bound.missing),
            "missing_shapes": {v: list(names) for v, names in bound.missing.items()},
        },
        "expressions": {"binding": expressions.binding.name if expressions.channels else None,
                        "channels": {c: [name for name, _ in expressions.recipes[c]] for c in expressions.channels}},
        "notes": list(head.notes),
    }


def basis_report(basis: Basis) -> dict:
    """Explained variance and each viseme's coordinates and reconstruction error (metres, relative)."""
    errors_m, relative = basis.max_error_m(), basis.max_error_relative()
    return {
        "components": basis.components,
        "binding": basis.binding,
        "explained_variance_ratio": [_num(x) for x in basis.explained_variance_ratio],
        "coords_unit": "head units (root-sum-square displacement over all vertices)",
        "visemes": {
            v: {"coords": [_num(x) for x in basis.coords_of(v)], "max_error": _num(errors_m[i]),
                "max_error_relative": _num(relative[i])}
            for i, v in enumerate(VISEMES)
        },
    }
