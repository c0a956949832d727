"""QP solvers: ``banded`` (the line's own, compiled) and ``backends`` (general ones, for fallbacks and comparisons)."""
