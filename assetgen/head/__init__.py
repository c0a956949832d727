"""Stage 1, the head: a mesh and its blendshapes (``model``), the 15 visemes (``visemes``), which shapes make
each viseme (``binding``), the PCA basis of the visemes (``basis``), the printed summaries (``summary``) and
everything a head's lines share, read once (``context.HeadContext``).

May import: ``errors``, ``atomic``, ``resources``, ``blas``; ``context`` also ``formats``, ``lod`` and
``line.curves`` (the ±PC rig). Nothing here imports ``speech``, ``targets``, ``trajectory`` or ``batch``.
"""
