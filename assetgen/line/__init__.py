"""Stages 4–6 for one line: its settings (``options.ExportOptions``, the only defaults), solved channels to
shape-weight curves (``curves``), and the steps from text to files (``export.export_line``).

May import every stage below it: ``head``, ``speech``, ``targets``, ``trajectory``, ``formats``, ``lod``.
Imported by ``batch``, ``preview`` and ``cli``.
"""
