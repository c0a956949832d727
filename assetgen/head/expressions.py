"""Bind a head's non-verbal shapes (blinks, brows, smile, gaze) and its head and neck joints to the expression
channels, with the templates in ``templates/expressions/``: the layer the gestures and the emotions drive, beside
the visemes and never inside them.

A channel is a recipe (blendshape name -> weight), as a viseme is, and names match the same way
(``binding.NameMatcher``). Unlike the visemes, no channel is required: a head without brows simply gets no brow
gestures. The joints are names of nodes (glTF) that turn the head, most specific first; they are matched when a
line is written, against the file's nodes.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from ..resources import data_dir, load_json
from .binding import NameMatcher, normalize_name
from .model import HeadRig

BLINKS = ("blink_L", "blink_R")
BROWS_UP = ("brow_inner_up", "brow_outer_up_L", "brow_outer_up_R")
BROWS_DOWN = ("brow_down_L", "brow_down_R")
SMILES = ("smile_L", "smile_R")
GAZE = ("look_left", "look_right", "look_up", "look_down")
CHANNELS: tuple[str, ...] = BLINKS + BROWS_UP + BROWS_DOWN + SMILES + GAZE
JOINT_ROLES = ("head", "neck")


@dataclass(frozen=True)
class ExpressionBinding:
    """A template: channel -> recipe (blendshape name -> weight), and role -> joint names."""

    name: str
    source: Path
    recipes: dict[str, dict[str, float]]
    joints: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path | str) -> "ExpressionBinding":
        path = Path(path)
        document = load_json(path, "expression_binding")
        recipes = {c: dict(document["channels"][c]) for c in CHANNELS if c in document["channels"]}
        joints = {role: tuple(document.get("joints", {}).get(role, ())) for role in JOINT_ROLES}
        return cls(document["name"], path, recipes, joints)

    def terms(self) -> int:
        return sum(len(r) for r in self.recipes.values())


@dataclass(frozen=True)
class BoundExpressions:
    """An expression binding applied to one head: each channel it binds as a recipe of the head's own shapes."""

    binding: ExpressionBinding
    recipes: dict[str, tuple[tuple[str, float], ...]]
    affixed: int = 0

    @property
    def channels(self) -> list[str]:
        """The channels bound, in ``CHANNELS`` order."""
        return [c for c in CHANNELS if c in self.recipes]

    @property
    def shapes(self) -> list[str]:
        """Every shape a bound channel moves, in first-use order."""
        return list(dict.fromkeys(name for c in self.channels for name, _ in self.recipes[c]))

    def has(self, *channels: str) -> bool:
        return any(c in self.recipes for c in channels)

    def joint(self, node_names: list[str]) -> tuple[str, int] | None:
        """(role, index in ``node_names``) of the joint that turns the head: the first of the binding's head
        names a node carries, else its neck names, else any shipped template's (``any_joint``); None without one.
        Names match loosely (``normalize_name``)."""
        return _joint(node_names, self.binding.joints) or any_joint(node_names)


def _joint(node_names: list[str], joints: dict[str, tuple[str, ...]]) -> tuple[str, int] | None:
    keys = [normalize_name(n) for n in node_names]
    for role in JOINT_ROLES:
        for wanted in joints.get(role, ()):
            key = normalize_name(wanted)
            if key in keys:
                return role, keys.index(key)
    return None


def bind_expressions(head: HeadRig, binding: ExpressionBinding) -> BoundExpressions:
    """The channels of ``binding`` whose every shape the head has (one match each); the others are left out."""
    match = NameMatcher(head.shape_names)
    recipes: dict[str, tuple[tuple[str, float], ...]] = {}
    affixed = 0
    for channel, recipe in binding.recipes.items():
        resolved, found = [], True
        for wanted, weight in recipe.items():
            matches, by_affix = match(wanted)
            if len(matches) != 1:
                found = False
                break
            affixed += by_affix
            resolved.append((matches[0], float(weight)))
        if found:
            recipes[channel] = tuple(resolved)
    return BoundExpressions(binding, recipes, affixed)


@lru_cache(maxsize=1)
def shipped_expression_bindings() -> tuple[ExpressionBinding, ...]:
    """Every binding in ``templates/expressions/``, in file-name order."""
    return tuple(ExpressionBinding.load(p) for p in sorted((data_dir("templates") / "expressions").glob("*.json")))


def resolve_expressions(head: HeadRig, binding: Path | str | None = None) -> BoundExpressions:
    """The expression binding for a head: the given file, or the shipped one that binds the most channels (then
    the fewest affix matches, the fewest terms bound, the name). A head with none of the shapes gets a binding
    with no channels; its joints are still found (``BoundExpressions.joint`` looks in every template)."""
    if binding is not None:
        return bind_expressions(head, ExpressionBinding.load(binding))
    candidates = [bind_expressions(head, b) for b in shipped_expression_bindings()]
    return min(candidates, key=lambda c: (-len(c.recipes), c.affixed, sum(len(r) for r in c.recipes.values()), c.binding.name))


def any_joint(node_names: list[str]) -> tuple[str, int] | None:
    """(role, node index) of a head or neck joint any shipped template names, for a head whose shapes bind no
    channel (an avatar with visemes only may still have a Head joint)."""
    for role in JOINT_ROLES:
        for template in shipped_expression_bindings():
            if found := _joint(node_names, {role: template.joints.get(role, ())}):
                return found
    return None
