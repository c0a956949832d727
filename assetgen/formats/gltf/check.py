"""The glTF document check every head read passes before any of its data is decoded.

Every index a reader or an avatar passed through follows (nodes → meshes, skins, children; primitives →
accessors; accessors → bufferViews → buffers; scenes, skins, animations, images) points at something, every
count is a whole number that is not negative, every byte range lies inside its view and its buffer, and the
node hierarchy is a forest. One pass over the JSON as the file holds it (before pygltflib coerces 1.5 to 1),
a millisecond for an avatar; what needs the binary data (indices below the vertex count, sparse indices
below the accessor's count, a buffer as long as it says) is checked where that data is decoded.
"""
from __future__ import annotations

from pathlib import Path

from ...errors import HeadImportError

COMPONENT_SIZES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
INDEX_TYPES = (5121, 5123, 5125)
MAX_VIEW_BYTES = 2**28  # a bufferView, or an accessor without one, holds at most 256 MiB (20M vertices of VEC3)
MESHOPT_MODES = ("ATTRIBUTES", "TRIANGLES", "INDICES")
MESHOPT_FILTERS = ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL", "COLOR")
ARRAYS = ("buffers", "bufferViews", "accessors", "meshes", "nodes", "skins", "scenes", "animations", "images",
          "materials", "textures", "samplers", "cameras")
SINGULAR = {"buffers": "buffer", "bufferViews": "bufferView", "accessors": "accessor", "meshes": "mesh", "nodes": "node",
            "skins": "skin", "scenes": "scene", "materials": "material", "cameras": "camera"}
_MISSING = object()


class DocumentError(HeadImportError):
    """A glTF document whose JSON points outside itself (a damaged file, or an exporter's bug)."""


def damaged(path: Path, problem: str) -> DocumentError:
    return DocumentError(f"{path}: {problem}; the file is damaged or its exporter wrote it wrong: re-export the head")


def is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def is_index(value, size: int) -> bool:
    return is_int(value) and 0 <= value < size


def accessor_name(doc: dict, index: int) -> str:
    """``accessor 12 (POSITION of mesh 'Wolf3D_Head')``: what the file uses an accessor for, for messages."""
    try:
        for mesh in doc.get("meshes", []):
            primitives = mesh.get("primitives", [])
            for p, primitive in enumerate(primitives):
                part = f" primitive {p}" if len(primitives) > 1 else ""
                uses = [*primitive.get("attributes", {}).items(), ("indices", primitive.get("indices"))]
                uses += [(f"morph target {t} {name}", value) for t, target in enumerate(primitive.get("targets", []))
                         for name, value in target.items()]
                for name, value in uses:
                    if value == index and is_int(value):
                        return f"accessor {index} ({name} of mesh {mesh.get('name', '')!r}{part})"
    except (AttributeError, TypeError):  # the meshes themselves are malformed: they are checked after the accessors
        pass
    return f"accessor {index}"


def check_document(path: Path, doc: object) -> None:
    """Raise ``DocumentError`` naming ``path`` and the first thing in ``doc`` (a glTF's JSON) that points outside it.

    Raises
    ------
    DocumentError
        ``FILE: accessor 12 (POSITION of mesh 'Wolf3D_Head') has count -3; the file is damaged ...``
    """
    _Check(path, doc).run()


class _Check:
    def __init__(self, path: Path, doc: object):
        self.path = path
        self.doc = doc

    def fail(self, problem: str) -> DocumentError:
        return damaged(self.path, problem)

    def items(self, name: str) -> list[dict]:
        return self.doc.get(name, [])

    def number(self, where: str, item: dict, key: str, default=_MISSING, minimum: int = 0):
        """``item[key]``, a whole number >= ``minimum`` (``default`` when absent, if it may be)."""
        value = item.get(key, default)
        if value is _MISSING or not is_int(value) or value < minimum:
            shown = "missing" if value is _MISSING else repr(value)
            raise self.fail(f"{where} has {key} {shown}")
        return value

    def index(self, where: str, item: dict, key: str, array: str, required: bool = True) -> int | None:
        """``item[key]`` as an index into the document's ``array`` (None when absent and optional)."""
        if key not in item and not required:
            return None
        value = item.get(key, _MISSING)
        size = len(self.items(array))
        if not is_index(value, size):
            shown = "missing" if value is _MISSING else repr(value)
            raise self.fail(f"{where} points at {SINGULAR[array]} {shown}, the file has {size}")
        return value

    def run(self) -> None:
        doc = self.doc
        if not isinstance(doc, dict):
            raise self.fail("the JSON is not a glTF object")
        for name in ARRAYS:
            value = doc.get(name, [])
            if not isinstance(value, list) or not all(isinstance(item, dict) for item in value):
                raise self.fail(f"'{name}' is not a list of objects")
        for b, buffer in enumerate(self.items("buffers")):
            self.number(f"buffer {b}", buffer, "byteLength")
            if not isinstance(buffer.get("uri", ""), str):
                raise self.fail(f"buffer {b} has uri {buffer['uri']!r}, not a file name or data URI")
        for v, view in enumerate(self.items("bufferViews")):
            self.view(v, view)
        for a, accessor in enumerate(self.items("accessors")):
            self.accessor(a, accessor)
        for m, mesh in enumerate(self.items("meshes")):
            self.mesh(m, mesh)
        self.nodes()
        for s, skin in enumerate(self.items("skins")):
            self.index(f"skin {s}", skin, "inverseBindMatrices", "accessors", required=False)
            self.index(f"skin {s}", skin, "skeleton", "nodes", required=False)
            self.indices(f"skin {s}'s joints", skin.get("joints", _MISSING), "nodes")
        for s, scene in enumerate(self.items("scenes")):
            self.indices(f"scene {s}'s nodes", scene.get("nodes", []), "nodes")
        self.index("the document", doc, "scene", "scenes", required=False)
        for a, animation in enumerate(self.items("animations")):
            self.animation(a, animation)
        for i, image in enumerate(self.items("images")):
            self.index(f"image {i}", image, "bufferView", "bufferViews", required=False)

    def indices(self, what: str, value, array: str) -> None:
        size = len(self.items(array))
        if not isinstance(value, list) or not all(is_index(i, size) for i in value):
            shown = "missing" if value is _MISSING else repr(value)[:80]
            raise self.fail(f"{what} are {shown}, not {array} of the file's {size}")

    def byte_range(self, where: str, item: dict, length_key: str = "byteLength") -> None:
        buffer = self.index(where, item, "buffer", "buffers")
        offset = self.number(where, item, "byteOffset", 0)
        length = self.number(where, item, length_key)
        size = self.items("buffers")[buffer]["byteLength"]
        if offset + length > size:
            raise self.fail(f"{where} spans bytes {offset}-{offset + length} of buffer {buffer}, which holds {size}")
        if length > MAX_VIEW_BYTES:
            raise self.fail(f"{where} is {length} bytes long; assetgen reads views of at most {MAX_VIEW_BYTES} bytes")

    def view(self, v: int, view: dict) -> None:
        where = f"bufferView {v}"
        self.byte_range(where, view)
        if "byteStride" in view:
            self.number(where, view, "byteStride", minimum=1)
        extensions = view.get("extensions", {})
        meshopt = extensions.get("EXT_meshopt_compression") if isinstance(extensions, dict) else None
        if meshopt is None:
            return
        where = f"bufferView {v}'s EXT_meshopt_compression"
        if not isinstance(meshopt, dict):
            raise self.fail(f"{where} is not an object")
        self.byte_range(where, meshopt)
        count, stride = self.number(where, meshopt, "count"), self.number(where, meshopt, "byteStride", minimum=1)
        if count * stride > view["byteLength"]:
            raise self.fail(f"{where} decodes to {count} × {stride} bytes, more than the view's {view['byteLength']}")
        if meshopt.get("mode", "ATTRIBUTES") not in MESHOPT_MODES or meshopt.get("filter", "NONE") not in MESHOPT_FILTERS:
            raise self.fail(f"{where} has mode {meshopt.get('mode')!r} and filter {meshopt.get('filter')!r}")

    def span(self, what: str, item: dict, count: int, size: int) -> None:
        """``count`` elements of ``size`` bytes from ``item``'s bufferView and byteOffset fit in that view."""
        view_index = self.index(what, item, "bufferView", "bufferViews")
        offset = self.number(what, item, "byteOffset", 0)
        view = self.items("bufferViews")[view_index]
        stride = view.get("byteStride", size)
        end = offset + stride * (count - 1) + size
        if count and end > view["byteLength"]:
            raise self.fail(f"{what} needs {end} bytes of bufferView {view_index}, which holds {view['byteLength']}")

    def accessor(self, a: int, accessor: dict) -> None:
        name = accessor_name(self.doc, a)
        component, kind = accessor.get("componentType"), accessor.get("type")
        if not is_int(component) or component not in COMPONENT_SIZES:
            raise self.fail(f"{name} has componentType {component!r} (glTF knows {', '.join(map(str, COMPONENT_SIZES))})")
        if not isinstance(kind, str) or kind not in WIDTHS:
            raise self.fail(f"{name} has type {kind!r} (glTF knows {', '.join(WIDTHS)})")
        count = self.number(name, accessor, "count")
        size = COMPONENT_SIZES[component] * WIDTHS[kind]
        if "bufferView" in accessor:
            self.span(name, accessor, count, size)
        elif count * size > MAX_VIEW_BYTES:
            raise self.fail(f"{name} has count {count} and no bufferView; assetgen reads at most {MAX_VIEW_BYTES} bytes an accessor")
        if "sparse" not in accessor:
            return
        sparse = accessor["sparse"]
        indices, values = (sparse.get("indices"), sparse.get("values")) if isinstance(sparse, dict) else (None, None)
        if not (isinstance(indices, dict) and isinstance(values, dict)):
            raise self.fail(f"{name}'s sparse part lacks its indices or values")
        sparse_count = self.number(f"{name}'s sparse part", sparse, "count", minimum=1)
        if sparse_count > count:
            raise self.fail(f"{name} has {sparse_count} sparse values for count {count}")
        if indices.get("componentType") not in INDEX_TYPES or not is_int(indices.get("componentType")):
            raise self.fail(f"{name}'s sparse indices have componentType {indices.get('componentType')!r} (5121, 5123 or 5125)")
        self.span(f"{name}'s sparse indices", indices, sparse_count, COMPONENT_SIZES[indices["componentType"]])
        self.span(f"{name}'s sparse values", values, sparse_count, size)

    def mesh(self, m: int, mesh: dict) -> None:
        label = f"mesh {m} ({mesh.get('name', '')!r})"
        if not isinstance(mesh.get("name", ""), str):
            raise self.fail(f"mesh {m}'s name {mesh['name']!r} is not a text")
        primitives = mesh.get("primitives")
        if not isinstance(primitives, list) or not primitives or not all(isinstance(p, dict) for p in primitives):
            raise self.fail(f"{label} has no primitives")
        for p, primitive in enumerate(primitives):
            where = f"{label} primitive {p}"
            self.index(where, primitive, "indices", "accessors", required=False)
            self.index(where, primitive, "material", "materials", required=False)
            if "mode" in primitive:
                self.number(where, primitive, "mode")
            targets = primitive.get("targets", [])
            attributes = primitive.get("attributes")
            if not isinstance(attributes, dict) or not isinstance(targets, list) or not all(isinstance(t, dict) for t in targets):
                raise self.fail(f"{where}: its attributes or morph targets are not objects")
            for part, names in [("", attributes), *((f"morph target {t} ", target) for t, target in enumerate(targets))]:
                for attribute in names:
                    self.index(f"{where}: {part}{attribute}", names, attribute, "accessors")
        extras = mesh.get("extras", {})
        if isinstance(extras, dict) and not isinstance(extras.get("targetNames", []), list):
            raise self.fail(f"{label}: extras.targetNames is not a list of names")

    def nodes(self) -> None:
        nodes = self.items("nodes")
        parent: dict[int, int] = {}
        for i, node in enumerate(nodes):
            where = f"node {i} ({node.get('name', '')!r})"
            self.index(where, node, "mesh", "meshes", required=False)
            self.index(where, node, "skin", "skins", required=False)
            self.index(where, node, "camera", "cameras", required=False)
            children = node.get("children", [])
            self.indices(f"{where}'s children", children, "nodes")
            for child in children:
                if child == i:
                    raise self.fail(f"node {i} is its own child; glTF nodes form trees")
                if child in parent:
                    raise self.fail(f"node {child} is a child twice (of nodes {parent[child]} and {i}); glTF nodes form trees")
                parent[child] = i
            for field, size in (("matrix", 16), ("rotation", 4), ("scale", 3), ("translation", 3)):
                value = node.get(field)
                if value is not None and not (isinstance(value, list) and len(value) == size and
                                              all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
                    raise self.fail(f"{where} has {field} {value!r}, not {size} numbers")
        rooted: set[int] = set()  # nodes whose chain of parents ends (a cycle would send a world-matrix walk round for ever)
        for i in range(len(nodes)):
            chain, j = [], i
            while j is not None and j not in rooted:
                if j in chain:
                    raise self.fail(f"node {i}'s parents form a cycle; glTF nodes form trees")
                chain.append(j)
                j = parent.get(j)
            rooted.update(chain)

    def animation(self, a: int, animation: dict) -> None:
        samplers, channels = animation.get("samplers", []), animation.get("channels", [])
        if not (isinstance(samplers, list) and isinstance(channels, list) and all(isinstance(x, dict) for x in samplers + channels)):
            raise self.fail(f"animation {a}'s samplers or channels are not lists of objects")
        for k, sampler in enumerate(samplers):
            self.index(f"animation {a} sampler {k}'s input", sampler, "input", "accessors")
            self.index(f"animation {a} sampler {k}'s output", sampler, "output", "accessors")
        for c, channel in enumerate(channels):
            where = f"animation {a} channel {c}"
            if not is_index(channel.get("sampler"), len(samplers)):
                raise self.fail(f"{where} uses sampler {channel.get('sampler')!r}, the animation has {len(samplers)}")
            target = channel.get("target")
            if not isinstance(target, dict):
                raise self.fail(f"{where} has no target")
            self.index(f"{where}'s target", target, "node", "nodes", required=False)
