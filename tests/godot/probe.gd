# Godot 3 as a consumer: load the imported res://line.glb, play its first animation and print, for the times in
# res://times.json, every MeshInstance's blend shape values, each track's key count and the local rotation (x, y, z,
# w) of every node a rotation track turns, as JSON.
extends SceneTree

func _meshes(node, out):
	if node is MeshInstance and node.mesh != null and node.mesh.get_blend_shape_count() > 0:
		out.append(node)
	for child in node.get_children():
		_meshes(child, out)

func _player(node):
	if node is AnimationPlayer:
		return node
	for child in node.get_children():
		var found = _player(child)
		if found != null:
			return found
	return null

func _init():
	var file = File.new()
	file.open("res://times.json", File.READ)
	var times = parse_json(file.get_as_text())
	file.close()
	var scene = load("res://line.glb").instance()
	get_root().add_child(scene)
	var meshes = []
	_meshes(scene, meshes)
	var player = _player(scene)
	var result = {"animations": [], "keys": {}, "meshes": {}, "nodes": {}}
	var turned = []
	if player != null:
		result["animations"] = Array(player.get_animation_list())
	var animation = null
	if player != null and result["animations"].size() > 0:
		animation = player.get_animation(result["animations"][0])
		for track in range(animation.get_track_count()):
			result["keys"][str(animation.track_get_path(track))] = animation.track_get_key_count(track)
			if animation.track_get_type(track) == Animation.TYPE_TRANSFORM:
				var node = player.get_node(player.root_node).get_node(animation.track_get_path(track))
				if node != null and not turned.has(node):
					turned.append(node)
					result["nodes"][node.name] = []
		player.play(result["animations"][0])
	for mesh in meshes:
		var names = []
		for i in range(mesh.mesh.get_blend_shape_count()):
			names.append(mesh.mesh.get_blend_shape_name(i))
		result["meshes"][mesh.name] = {"names": names, "values": []}
	for t in times:
		if animation != null:
			player.seek(t, true)
		for mesh in meshes:
			var values = []
			for name in result["meshes"][mesh.name]["names"]:
				values.append(mesh.get("blend_shapes/" + name))
			result["meshes"][mesh.name]["values"].append(values)
		for node in turned:
			var q = node.transform.basis.get_rotation_quat()
			result["nodes"][node.name].append([q.x, q.y, q.z, q.w])
	print("GODOT_PROBE " + to_json(result))
	quit()
