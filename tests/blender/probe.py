"""Blender (bpy) as a consumer: import a glTF with Blender's own importer and print, for every animated mesh,
the shape-key values it plays at the given times (seconds), and for every animated object without shape keys (a
head joint the line turns) its world rotation matrix (Blender's Z-up frame), as JSON. Run with the Python that has bpy:

    tests/blender/.venv/bin/python tests/blender/probe.py LINE.glb 0.1,0.5,1.2
"""
import json
import math
import sys

import bpy


def main() -> None:
    path, times = sys.argv[1], [float(t) for t in sys.argv[2].split(",")]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    meshes = [o for o in scene.objects if o.type == "MESH" and o.data.shape_keys and o.data.shape_keys.animation_data]
    out = {}
    for mesh in sorted(meshes, key=lambda o: o.name):
        keys = mesh.data.shape_keys
        first = keys.animation_data.action.frame_range[0]  # the frame of the first key, time 0
        names = [block.name for block in keys.key_blocks[1:]]  # after the basis
        values = []
        for t in times:
            frame = first + t * fps
            whole = math.floor(frame)
            scene.frame_set(int(whole), subframe=frame - whole)
            values.append([keys.key_blocks[name].value for name in names])
        out[mesh.name] = {"names": names, "values": values}
    turned = {}
    for obj in sorted((o for o in scene.objects if o.animation_data and o.animation_data.action), key=lambda o: o.name):
        first = obj.animation_data.action.frame_range[0]
        rotations = []
        for t in times:
            frame = first + t * fps
            whole = math.floor(frame)
            scene.frame_set(int(whole), subframe=frame - whole)
            rotations.append([list(row) for row in obj.matrix_world.to_3x3().normalized()])
        turned[obj.name] = rotations
    print("BLENDER_PROBE " + json.dumps({"version": bpy.app.version_string, "fps": fps, "meshes": out, "turned": turned}))


if __name__ == "__main__":
    main()
