"""glTF 2.0 / GLB: heads in and out (``head``), a line's weights animation (``line``) and a user's avatar
passed through whole (``avatar``). pygltflib's camelCase stays inside this package.

May import: ``errors``, ``atomic``, ``head.model`` and ``head.binding`` (the face-mesh rule), ``__version__``.
"""
