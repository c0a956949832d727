"""Review a bake in a browser: ``assetgen review BAKE_DIR [--serve]``.

Reads what a bake wrote (``manifest.json``, each line's report, the clip files ``heads/*.glb``) and nothing
before it in the pipeline.

- ``lines``: the bake's lines as the page lists them, worst first;
- ``clips``: which clip file and audio play each line;
- ``marks``: a reviewer's marks, ``BAKE_DIR/review.json``, and what a bake prints of them;
- ``page``: ``BAKE_DIR/review/index.html`` and its static files (the player, vendored three.js);
- ``server``: the local HTTP server of ``--serve``.
"""
from .lines import ReviewLine, read_lines
from .marks import MARKS_FILE, read_marks, set_mark
from .page import ReviewPage, write_review
from .server import ServeOptions, serve_review

__all__ = ["MARKS_FILE", "ReviewLine", "ReviewPage", "ServeOptions", "read_lines", "read_marks", "serve_review", "set_mark",
           "write_review"]
