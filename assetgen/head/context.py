"""A head read once, bound and reduced (``HeadContext``): everything the lines of one head share.

Stage 1 of the pipeline. May import ``head``, ``formats``, ``line.curves`` (the ±PC rig) and ``lod``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from ..blas import single_threaded
from ..errors import BindingError
from ..formats import read_head
from ..formats.usd import avatar as usd_avatar
from ..line.curves import VisemeFit, build_pcs_rig, recipe_shapes
from .basis import BasisOptions, compute_basis
from .binding import require_complete, resolve_binding
from .expressions import BoundExpressions, resolve_expressions
from .lips import LipPairs, find_lips
from .pivot import HeadPivot, find_pivot


@dataclass(frozen=True)
class HeadContext:
    """A head read once, bound and reduced: what every line of that head needs."""

    head: object
    bound: object
    basis: object
    lod_chains: dict = field(default_factory=dict, compare=False, repr=False)  # (basis kind, ratios) → levels

    def rig(self, basis_kind: str):
        """The rig the channels drive: the head itself, or its ±PC rig."""
        return self.pcs_rig if basis_kind == "pcs" else self.head

    @cached_property
    def pcs_rig(self):
        """The ±PC rig (``line.curves.build_pcs_rig``), built once: every line shares the object."""
        return build_pcs_rig(self.head, self.basis)

    @cached_property
    def viseme_fit(self) -> VisemeFit:
        """What turns solved viseme channels into this head's shape weights, built once."""
        return VisemeFit.build(self.head, self.basis, self.bound)

    @cached_property
    def expressions(self) -> BoundExpressions:
        """The head's non-verbal channels (``head.expressions``), bound once."""
        return resolve_expressions(self.head)

    @cached_property
    def pivot(self) -> HeadPivot:
        """Where the head turns on its neck (``head.pivot``), found once."""
        return find_pivot(self.head, self.expressions)

    @property
    def lips(self) -> LipPairs:
        """The lip pairs this head's B.M.P brings together and their gap model (``head.lips.find_lips``), found
        once; ``BindingError`` when its B.M.P closes nothing (found once too: every line of the head is told)."""
        found = self._lips
        if isinstance(found, BindingError):
            raise found
        return found

    @cached_property
    def _lips(self) -> LipPairs | BindingError:
        try:
            return find_lips(self.head, self.bound)
        except BindingError as error:
            return error

    def lods(self, basis_kind: str, ratios: tuple[float, ...]) -> tuple:
        """The levels of detail of that rig (``lod.Lod``), built once per head; () for no ratios."""
        if not ratios:
            return ()
        key = (basis_kind, tuple(ratios))
        if key not in self.lod_chains:
            from ..lod import build_lods

            self.lod_chains[key] = tuple(build_lods(self.rig(basis_kind), ratios))
        return self.lod_chains[key]

    def usd_avatar(self, basis_kind: str, ratios: tuple[float, ...]):
        """(``usd_avatar.AvatarRig`` or None, why not): a USD head's lines reference the file itself when they
        drive its own shapes (the ``visemes`` basis, no levels of detail); (None, "") for other heads."""
        if basis_kind != "visemes" or ratios or not usd_avatar.is_avatar(self.head.source):
            return None, ""
        return self._usd_avatar_rig

    @cached_property
    def _usd_avatar_rig(self):  # the file is opened once per head (a frozen dataclass: cached in __dict__)
        return usd_avatar.avatar_rig(self.head.source, tuple(recipe_shapes(self.head, self.bound)))



@dataclass(frozen=True)
class HeadSpec:
    """A head as a script names it: its file, and the mesh and binding to use when given (else automatic)."""

    path: Path
    mesh: str | None = None
    binding: Path | None = None

    def prepare(self) -> HeadContext:
        return prepare_head(self.path, self.binding, self.mesh)



@single_threaded
def prepare_head(head_path: Path | str, binding: str | None = None, mesh: str | None = None) -> HeadContext:
    """Read (the ``mesh`` of) a head, bind its visemes and reduce them: what every line of it needs."""
    head = read_head(head_path, mesh=mesh)
    bound = require_complete(resolve_binding(head, binding), head, tried_auto=binding is None)
    return HeadContext(head, bound, compute_basis(head, bound, BasisOptions(up_to=True)))
