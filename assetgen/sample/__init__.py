"""The project's own sample data: the procedural head (``head``), its committed files and contact sheet
(``files``), and sample dialogue text (``text``).

May import: ``head``, ``formats``, ``preview.render``, ``resources``.
"""
