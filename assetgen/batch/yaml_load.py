"""A script's YAML read as PyYAML's safe loader reads it, in a third of the time: libyaml's events built into
Python objects directly, each plain scalar resolved by the safe loader's own rules and constructors. A document
with anything rarer (anchors and aliases, explicit tags, merge keys, complex keys, several documents) is left
to the safe loader itself, as is any error, so its messages stay the user's."""
from __future__ import annotations

import yaml
from yaml.events import (
    AliasEvent,
    DocumentEndEvent,
    DocumentStartEvent,
    MappingEndEvent,
    MappingStartEvent,
    ScalarEvent,
    SequenceEndEvent,
    SequenceStartEvent,
    StreamEndEvent,
    StreamStartEvent,
)
from yaml.nodes import ScalarNode

LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: 10× faster
DEEPEST = 32  # deeper documents (a script needs 4) go to the safe loader, which refuses the deepest
_STR = "tag:yaml.org,2002:str"
_RARE = ("tag:yaml.org,2002:merge", "tag:yaml.org,2002:value")  # keys the safe constructor rewrites


class _Rare(Exception):
    """The document holds what the fast path leaves to the safe loader."""


def load(text: str) -> object:
    """``yaml.load(text, Loader=LOADER)``: the same objects, and the same errors."""
    try:
        return _fast(text)
    except (_Rare, yaml.YAMLError):
        return yaml.load(text, Loader=LOADER)


def _fast(text: str) -> object:
    loader = LOADER(text)
    resolvers = loader.yaml_implicit_resolvers
    first_char: dict[str, list] = {}  # the resolvers a plain scalar's first character picks
    constructors = loader.yaml_constructors
    try:
        stack: list[list] = []  # per open collection: [container, key or a marker that none is pending]
        result, documents = None, 0
        none = object()
        get = loader.get_event
        while loader.check_event():
            event = get()
            kind = type(event)
            if kind is ScalarEvent:
                if event.anchor is not None or event.tag is not None:
                    raise _Rare
                value = event.value
                if event.implicit[0]:  # plain: the safe loader's implicit types
                    tag = _resolve(value, resolvers, first_char)
                    if tag is not _STR:
                        if tag in _RARE:
                            raise _Rare
                        value = constructors[tag](loader, ScalarNode(tag, value))
                item = value
            elif kind is MappingStartEvent or kind is SequenceStartEvent:
                if event.anchor is not None or event.tag is not None or len(stack) >= DEEPEST:
                    raise _Rare
                if stack and isinstance(stack[-1][0], dict) and stack[-1][1] is none:
                    raise _Rare  # a collection as a mapping's key
                stack.append([{} if kind is MappingStartEvent else [], none])
                continue
            elif kind is MappingEndEvent or kind is SequenceEndEvent:
                item = stack.pop()[0]
            elif kind is AliasEvent:
                raise _Rare
            elif kind is DocumentStartEvent:
                documents += 1
                if documents > 1:
                    raise _Rare  # the safe loader says "expected a single document"
                continue
            elif kind is DocumentEndEvent or kind is StreamStartEvent or kind is StreamEndEvent:
                continue
            else:
                raise _Rare
            if not stack:
                result = item
            elif isinstance(stack[-1][0], dict):
                top = stack[-1]
                if top[1] is none:
                    top[1] = item
                else:
                    top[0][top[1]] = item
                    top[1] = none
            else:
                stack[-1][0].append(item)
        return result
    finally:
        loader.dispose()


def _resolve(value: str, resolvers: dict, first_char: dict) -> str:
    """The tag PyYAML's resolver gives a plain scalar (``BaseResolver.resolve`` for an implicit one)."""
    key = value[0] if value else ""
    found = first_char.get(key)
    if found is None:
        found = first_char[key] = list(resolvers.get(key, [])) + list(resolvers.get(None, []))
    for tag, regexp in found:
        if regexp.match(value):
            return tag
    return _STR
