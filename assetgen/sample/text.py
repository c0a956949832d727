"""Ordinary Mexican-Spanish dialogue (``templates/text/dialogue_es-MX.txt``), to feed the front end real text
at any length: benchmarks and tests use it, and so can anyone sizing a bake."""
from __future__ import annotations

from functools import lru_cache

from ..resources import template_path


@lru_cache(maxsize=1)
def sentences() -> tuple[str, ...]:
    text = template_path("text", "dialogue_es-MX.txt").read_text(encoding="utf-8")
    return tuple(line.strip() for line in text.splitlines() if line.strip() and not line.startswith("#"))


def dialogue(count: int, first: int = 0) -> str:
    """``count`` sentences in a row, starting at sentence ``first`` (wrapping around)."""
    bank = sentences()
    return " ".join(bank[(first + k) % len(bank)] for k in range(count))
