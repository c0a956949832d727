"""Blender (bpy) as an animator's DCC: import a baked line (glTF or USD) with Blender's own importer, raise one shape
key's F-curve between two times, and export it again with Blender's own exporter (glTF from glTF, USD from USD).
Run with the Python that has bpy:

    tests/blender/.venv/bin/python tests/blender/edit_shape_key.py LINE.glb EDITED.gltf mouth_A 1.50 1.60 0.3 [--no-sampling]
    tests/blender/.venv/bin/python tests/blender/edit_shape_key.py LINE.usda EDITED.usda mouth_A 1.50 1.60 0.3 --fps 60

``--no-sampling``: the glTF exporter keeps Blender's keys (CUBICSPLINE) instead of sampling every frame (LINEAR).
``--fps``: the scene's frame rate before a USD import, which plays the stage's time codes as frames of the scene.
Prints one line, ``BLENDER_EDIT {...}``, with what it changed and what the scene was.
"""
import json
import sys

import bpy


def main() -> None:
    source, target, shape = sys.argv[1], sys.argv[2], sys.argv[3]
    start, end, delta = (float(v) for v in sys.argv[4:7])
    options = sys.argv[7:]
    sampling = "--no-sampling" not in options
    usd = source.rsplit(".", 1)[-1].startswith("usd")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    if "--fps" in options:
        scene.render.fps, scene.render.fps_base = int(options[options.index("--fps") + 1]), 1.0
    if usd:
        bpy.ops.wm.usd_import(filepath=source)
    else:
        bpy.ops.import_scene.gltf(filepath=source)
    fps = scene.render.fps / scene.render.fps_base
    (mesh,) = [o for o in scene.objects if o.type == "MESH" and o.data.shape_keys and o.data.shape_keys.animation_data]
    action = mesh.data.shape_keys.animation_data.action
    first = action.frame_range[0]  # the frame of the first key: time 0
    curves = [fc for layer in action.layers for strip in layer.strips for bag in strip.channelbags for fc in bag.fcurves]
    (curve,) = [fc for fc in curves if fc.data_path == f'key_blocks["{shape}"].value']
    changed = 0
    for key in curve.keyframe_points:  # as an animator drags keys up in the graph editor: handles move with them
        if first + start * fps <= key.co.x <= first + end * fps:
            key.co.y += delta
            key.handle_left.y += delta
            key.handle_right.y += delta
            changed += 1
    curve.update()
    if usd:
        bpy.ops.wm.usd_export(filepath=target, export_animation=True)
    else:
        bpy.ops.export_scene.gltf(filepath=target, export_format="GLB" if target.endswith(".glb") else "GLTF_SEPARATE",
                                  export_force_sampling=sampling)
    print("BLENDER_EDIT " + json.dumps({"version": bpy.app.version_string, "fps": fps, "keys_changed": changed,
                                        "keys": len(curve.keyframe_points), "sampling": sampling}))


if __name__ == "__main__":
    main()
