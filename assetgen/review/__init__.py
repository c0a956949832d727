"""Review a bake in a browser: ``assetgen review BAKE_DIR [--serve]``.

Reads what a bake wrote (``manifest.json``, each line's report, the clip files ``heads/*.glb``) and nothing
before it in the pipeline.

- ``lines``: the bake's lines as the page lists them, worst first;
- ``clips``: which clip file and audio play each line;
- ``marks``: a reviewer's marks, ``BAKE_DIR/review.json``, and what a bake prints of them;
- ``page``: ``BAKE_DIR/review/index.html`` and its static files (the player, vendored three.js);
- ``server``: the local HTTP server of ``--serve``.
"""
import importlib

# each name from its module when first asked for: a bake reads the marks alone, and the server's http.server is
# 12 ms of every run's imports
_HOMES = {"ReviewLine": "lines", "read_lines": "lines", "MARKS_FILE": "marks", "read_marks": "marks", "set_mark": "marks",
          "ReviewPage": "page", "write_review": "page", "ServeOptions": "server", "serve_review": "server"}

__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
