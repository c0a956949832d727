"""OpenUSD through usd-core, one job a module: ``read`` a head; write a head layer (``head``), a line's
SkelAnimation layer (``line``) and the dialogue's aggregate stage (``dialogue``), with what the two layers
author alike in ``layer``; reference a user's UsdSkel avatar in place (``avatar``). Pixar's CamelCase API stays
inside this package.

May import: ``errors``, ``atomic``, ``head.model``, ``head.binding`` (the face-mesh rule) and the suffix table of
``formats``.
"""
