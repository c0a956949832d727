"""Blender (bpy) as a USD consumer: import a USD file with Blender's own importer and print, for every mesh with
shape keys, its object path (parents first), its shape key names and their values at the given frames, as JSON:

    tests/blender/.venv/bin/python tests/blender/probe_usd.py DIALOGUE.usdc 10,50,120
"""
import json
import sys

import bpy


def main() -> None:
    path, frames = sys.argv[1], [int(f) for f in sys.argv[2].split(",")]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=path)
    scene = bpy.context.scene
    meshes = [o for o in scene.objects if o.type == "MESH" and o.data.shape_keys]
    out = {}
    for frame in frames:
        scene.frame_set(frame)
        for mesh in meshes:
            chain, parent = [mesh.name], mesh.parent
            while parent is not None:
                chain.insert(0, parent.name)
                parent = parent.parent
            entry = out.setdefault("/".join(chain), {"names": [b.name for b in mesh.data.shape_keys.key_blocks[1:]], "values": []})
            entry["values"].append([b.value for b in mesh.data.shape_keys.key_blocks[1:]])
    print("BLENDER_USD_PROBE " + json.dumps({"version": bpy.app.version_string, "meshes": out}))


if __name__ == "__main__":
    main()
