"""Bind a head's blendshape names to the 15 visemes using the templates in ``templates/visemes/``.

A binding gives each viseme a recipe (blendshape name -> weight). Names match loosely, so one template
serves many exporters: ``jawOpen``, ``JawOpen``, ``blendShape1.jawOpen``, ``ns:jaw_open`` and
``mouthStretchLeft`` / ``mouthStretch_L`` / ``mouth_stretch_l`` are the same name. Failing that, a name
matches a shape whose words hold the name's words in a row with a prefix or suffix around them
(Rocketbox's ``h_expressions.AE_AA_h`` for ``AE_AA``); such affix matches rank a binding below one that
needs none.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import BindingError
from ..resources import data_dir, load_json
from .model import BlendShape, HeadRig
from .visemes import VISEMES

_SIDE = re.compile(r"(left|right)$")


def normalize_name(name: str) -> str:
    """The matching key of a blendshape name: no namespace, lower case, letters and digits, l/r side."""
    name = re.split(r"[.:|/]", name)[-1].lower()
    name = _SIDE.sub(lambda m: m.group(1)[0], name)
    return re.sub(r"[^a-z0-9]", "", name)


@dataclass(frozen=True)
class VisemeBinding:
    """A binding template: for each of the 15 visemes, blendshape name -> weight ({} = base mesh)."""

    name: str
    source: Path
    recipes: dict[str, dict[str, float]]

    @classmethod
    def load(cls, path: Path | str) -> "VisemeBinding":
        path = Path(path)
        document = load_json(path, "viseme_binding")
        return cls(document["name"], path, {v: dict(document["visemes"][v]) for v in VISEMES})

    def terms(self) -> int:
        return sum(len(r) for r in self.recipes.values())


@dataclass(frozen=True)
class BoundVisemes:
    """A binding applied to one head: recipes in the head's own shape names, and what is missing."""

    binding: VisemeBinding
    recipes: dict[str, tuple[tuple[str, float], ...]]
    missing: dict[str, tuple[str, ...]]
    affixed: int = 0  # names matched only with a prefix or suffix around them

    @property
    def bound(self) -> list[str]:
        return [v for v in VISEMES if v not in self.missing]

    @property
    def complete(self) -> bool:
        return not self.missing

    def describe_missing(self) -> str:
        return "; ".join(f"{v} (needs {', '.join(names)})" for v, names in self.missing.items())

    def viseme_deltas(self, head: HeadRig, viseme: str) -> np.ndarray:
        """(N, 3) deltas of one viseme's mesh from the head's base mesh."""
        out = np.zeros_like(head.points)
        for shape_name, weight in self.recipes[viseme]:
            shape = head.shape(shape_name)
            out[shape.indices] += weight * shape.offsets
        return out


def _words(name: str) -> tuple[str, ...]:
    return tuple(w for w in re.split(r"[^a-z0-9]+", name.lower()) if w)


def _affixed(wanted: str, words: dict[str, tuple[str, ...]]) -> list[str]:
    """The shapes whose words hold ``wanted``'s words in a row (with words before or after them)."""
    key = _words(wanted)
    if not key:
        return []
    return [name for name, have in words.items()
            if len(have) > len(key) and any(have[i : i + len(key)] == key for i in range(len(have) - len(key) + 1))]


class NameMatcher:
    """A head's names looked up as the bindings match them: the exact name, then the loose key
    (``normalize_name``), then the name's words inside a longer name (an affix match)."""

    def __init__(self, names: list[str]):
        self.exact = set(names)
        self.loose: dict[str, list[str]] = {}
        for name in names:
            self.loose.setdefault(normalize_name(name), []).append(name)
        self.words = {name: _words(name) for name in names}

    def __call__(self, wanted: str) -> tuple[list[str], bool]:
        """(the names ``wanted`` matches, whether only with affixes)."""
        matches = [wanted] if wanted in self.exact else self.loose.get(normalize_name(wanted), [])
        if matches:
            return matches, False
        return _affixed(wanted, self.words), True


def bind(head: HeadRig, binding: VisemeBinding) -> BoundVisemes:
    """Resolve a binding's names against a head's shapes (exact name, then the loose key, then with affixes)."""
    match = NameMatcher(head.shape_names)
    recipes: dict[str, tuple[tuple[str, float], ...]] = {}
    missing: dict[str, tuple[str, ...]] = {}
    affixed = 0
    for viseme in VISEMES:
        resolved, absent = [], []
        for wanted, weight in binding.recipes[viseme].items():
            matches, by_affix = match(wanted)
            affixed += by_affix and len(matches) == 1
            if len(matches) == 1:
                resolved.append((matches[0], float(weight)))
            else:
                absent.append(wanted if not matches else f"{wanted} (ambiguous: {', '.join(matches)})")
        if absent:
            missing[viseme] = tuple(absent)
        else:
            recipes[viseme] = tuple(resolved)
    return BoundVisemes(binding, recipes, missing, affixed)


@lru_cache(maxsize=1)
def shipped_bindings() -> tuple[VisemeBinding, ...]:
    """Every binding in ``templates/visemes/``, in file-name order (read once: a head file's every mesh is
    scored with them)."""
    return tuple(VisemeBinding.load(p) for p in sorted((data_dir("templates") / "visemes").glob("*.json")))


def visemes_bound(names: list[str]) -> int:
    """How many of the 15 visemes the best shipped binding binds from these shape names: how a file's face mesh
    is told from its other meshes."""
    probe = HeadRig(points=np.zeros((1, 3)), faces=np.zeros((0, 3), np.int64),
                    shapes=tuple(BlendShape(n, np.zeros(0, np.int64), np.zeros((0, 3))) for n in dict.fromkeys(names)))
    return max(len(VISEMES) - len(bind(probe, b).missing) for b in shipped_bindings())


def resolve_binding(head: HeadRig, binding: Path | str | None = None) -> BoundVisemes:
    """The binding for a head: the given file, or the best shipped one.

    Auto-detection prefers a complete binding, then the fewest names matched only with affixes, then the
    fewest recipe terms (a head with both viseme shapes and ARKit shapes is driven by its visemes). The
    result may be incomplete: call
    ``require_complete`` before using it to build a basis.
    """
    if binding is not None:
        return bind(head, VisemeBinding.load(binding))
    candidates = [bind(head, b) for b in shipped_bindings()]
    return min(candidates, key=lambda c: (len(c.missing), c.affixed, c.binding.terms(), c.binding.name))


def require_complete(bound: BoundVisemes, head: HeadRig, tried_auto: bool) -> BoundVisemes:
    """Raise ``BindingError`` listing the missing visemes and the binding(s) tried."""
    if bound.complete:
        return bound
    if tried_auto:
        tried = ", ".join(f"{c.binding.name} ({len(c.missing)} missing)" for c in (bind(head, b) for b in shipped_bindings()))
        hint = f"Tried the shipped bindings: {tried}. Write a binding for this head's shape names (see templates/visemes/) and pass --binding FILE."
    else:
        hint = "Add the missing shapes to the head or fix the binding's names."
    raise BindingError(
        f"{head.label}: binding '{bound.binding.name}' ({bound.binding.source}) cannot bind "
        f"{len(bound.missing)} of 15 visemes: {bound.describe_missing()}. {hint}"
    )
