"""glTF 2.0 / GLB, one job a module: ``read`` a head; write a head (``head``) and a line's weights animation or a
head's clips (``line``); pass a user's avatar through whole (``avatar``); the GLB/.gltf container in and out
(``container``); the reader's index checks (``check``). pygltflib's camelCase stays inside this package.

May import: ``errors``, ``atomic``, ``head.model``, ``head.binding`` (the face-mesh rule), ``__version__`` and the
suffix table of ``formats``.
"""
