"""Blender (bpy) as an avatar's consumer: import a glTF with Blender's own importer and print every mesh object, by
its mesh's name (the glTF mesh's: Blender may rename a skinned node's object, "Head.001" beside an empty "Head"), with
its vertex count, its materials (and the size of the image its base colour reads, 0×0 when none) and, for the
animated ones, its shape keys' values at the given times (seconds), as JSON; an import that fails prints its error.
Run with the Python that has bpy:

    tests/blender/.venv/bin/python tests/blender/probe_avatar.py LINE.glb 0.1,0.5,1.2
"""
import json
import math
import sys

import bpy


def _base_image(material) -> list[int]:
    if not material or not material.use_nodes:
        return [0, 0]
    for node in material.node_tree.nodes:
        if node.type == "BSDF_PRINCIPLED":
            for link in node.inputs["Base Color"].links:
                image = getattr(link.from_node, "image", None)
                if image is not None:
                    return list(image.size)
    return [0, 0]


def main() -> None:
    path, times = sys.argv[1], [float(t) for t in sys.argv[2].split(",")]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        bpy.ops.import_scene.gltf(filepath=path)
    except Exception as error:  # the importer refuses the file: what it said is the result
        print("BLENDER_AVATAR_PROBE " + json.dumps({"version": bpy.app.version_string, "error": str(error)}))
        return
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    meshes = {}
    shown = [o for o in scene.objects if o.type == "MESH" and not any(c.name == "glTF_not_exported" for c in o.users_collection)]
    for obj in sorted(shown, key=lambda o: o.data.name):  # not the importer's bone shape (an Icosphere)
        entry = {"vertices": len(obj.data.vertices),
                 "materials": [{"name": m.name, "image": _base_image(m)} for m in obj.data.materials if m is not None],
                 "names": [], "values": []}
        keys = obj.data.shape_keys
        if keys is not None:
            entry["names"] = [block.name for block in keys.key_blocks[1:]]  # after the basis
            if keys.animation_data and keys.animation_data.action:
                first = keys.animation_data.action.frame_range[0]  # the frame of the first key, time 0
                for t in times:
                    frame = first + t * fps
                    whole = math.floor(frame)
                    scene.frame_set(int(whole), subframe=frame - whole)
                    entry["values"].append([keys.key_blocks[name].value for name in entry["names"]])
        meshes[obj.data.name] = entry
    armatures = sorted(o.name for o in scene.objects if o.type == "ARMATURE")
    print("BLENDER_AVATAR_PROBE " + json.dumps({"version": bpy.app.version_string, "fps": fps, "meshes": meshes, "armatures": armatures}))


if __name__ == "__main__":
    main()
