"""OpenUSD: heads in and out and a line's SkelAnimation layer (``head``), and a user's UsdSkel avatar
referenced in place (``avatar``). Pixar's CamelCase API stays inside this package.

May import: ``errors``, ``atomic``, ``head.model`` and ``head.binding`` (the face-mesh rule).
"""
