"""Stage 3, targets: timed phones to viseme keys and the animation clock (``keys``), speaking styles
(``presets``), and keys + basis + style to the solver's targets (``build``).

May import: ``errors``, ``resources``, ``head`` (visemes, basis), ``speech.model`` (the utterance) and
``trajectory`` (its problem types). Nothing here reads or writes files other than the shipped templates.
"""
