"""OBJ heads: a folder (or JSON manifest) of same-topology OBJ files, one per shape plus a neutral.

Only ``v``/``vt``/``f`` lines are read, in file order: trimesh's default loader splits vertices at UV
seams and reorders them, which destroys the vertex correspondence between shapes.
"""
from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..errors import HeadImportError
from ..head.model import BlendShape, HeadRig
from ..resources import load_json

MANIFEST = "head.json"
NEUTRAL_NAMES = ("neutral.obj", "base.obj")


@dataclass(frozen=True)
class ObjMesh:
    points: np.ndarray  # (N, 3)
    faces: np.ndarray  # (F, 3)
    uvs: np.ndarray | None  # (N, 2) when every corner's vt index equals its v index
    face_key: bytes  # digest of the text from the first face line on: equal text means equal topology


_V = re.compile(rb"^v[ \t]+([^\r\n]*)", re.M)
_VT = re.compile(rb"^vt[ \t]+([^\r\n]*)", re.M)
_F = re.compile(rb"^f[ \t]+([^\r\n]*)", re.M)


def _line_start(data: bytes, tag: bytes) -> int:
    """Offset of the first line starting with ``tag`` (bytes.find: much faster than a multiline regex)."""
    if data.startswith(tag):
        return 0
    found = data.find(b"\n" + tag)
    return found + 1 if found >= 0 else -1


def _vertex_block(data: bytes) -> np.ndarray | None:
    """Positions parsed in one call when the 'v' lines are one block of 'x y z' rows (the usual export)."""
    start = _line_start(data, b"v ")
    if start < 0:
        return None
    last = data.rfind(b"\nv ")
    end = data.find(b"\n", max(last + 1, start))
    block = data[start : end if end >= 0 else len(data)].rstrip(b"\r")
    rows = block.count(b"\n") + 1
    if block.count(b"\nv ") != rows - 1:
        return None  # other lines are mixed in
    try:
        values = np.fromstring(block.replace(b"v ", b" ").decode("ascii", "replace"), sep=" ")
    except ValueError:  # something other than numbers: the line-by-line parse names it
        return None
    return values.reshape(rows, 3) if len(values) == 3 * rows else None


def _rows(matches: list[bytes], width: int, path: Path, tag: str) -> np.ndarray:
    try:
        return np.array([m.split()[:width] for m in matches], dtype=np.float64).reshape(len(matches), width)
    except ValueError:
        raise HeadImportError(f"{path}: a '{tag}' line does not hold {width} numbers; re-export the OBJ") from None


def _faces(rows: list[bytes], n: int, path: Path) -> tuple[np.ndarray, bool]:
    """Fan-triangulated faces and whether every corner's vt index equals its v index."""
    triangles, uv_match = [], True
    for number, row in enumerate(rows):
        corners = [c.split(b"/") for c in row.split()]
        if len(corners) < 3:
            raise HeadImportError(f"{path}: face {number + 1} has fewer than 3 corners")
        try:
            v_idx = [int(c[0]) for c in corners]
            t_idx = [int(c[1]) - 1 for c in corners if len(c) > 1 and c[1]]
        except ValueError:
            text = row.decode("utf-8", "replace").strip()
            raise HeadImportError(f"{path}: face {number + 1} ('f {text[:60]}') has a corner that is not a vertex number; "
                                  "corners are v, v/vt, v//vn or v/vt/vn with whole numbers") from None
        v_idx = [i - 1 if i > 0 else n + i for i in v_idx]  # OBJ is 1-based; negatives count back
        uv_match = uv_match and t_idx == v_idx
        triangles.extend((v_idx[0], v_idx[k], v_idx[k + 1]) for k in range(1, len(v_idx) - 1))
    faces = np.array(triangles, dtype=np.int64).reshape(-1, 3)
    if len(faces) and (faces.min() < 0 or faces.max() >= n):
        raise HeadImportError(f"{path}: a face references a vertex outside 1..{n}")
    return faces, uv_match


def parse_obj(path: Path, like: ObjMesh | None = None) -> ObjMesh:
    """Read one OBJ's positions and triangulated faces, preserving vertex order.

    With ``like`` (the neutral), a file whose face text matches it reuses its faces unparsed.
    """
    try:
        data = path.read_bytes()
    except OSError as error:
        raise HeadImportError(f"{path}: cannot read ({error.strerror})") from None
    points = _vertex_block(data)
    if points is None:
        matches = _V.findall(data)
        if not matches:
            raise HeadImportError(f"{path}: no vertices ('v' lines) found; the file is empty or not an OBJ")
        points = _rows(matches, 3, path, "v")
    first_face = _line_start(data, b"f ")
    face_key = hashlib.sha256(data[first_face:] if first_face >= 0 else b"").digest()
    if like is not None and face_key == like.face_key and len(points) == len(like.points):
        return ObjMesh(points, like.faces, like.uvs, face_key)
    faces, uv_match = _faces(_F.findall(data), len(points), path)
    uvs = None
    if uv_match and len(faces):
        vt = _VT.findall(data)
        uvs = _rows(vt, 2, path, "vt") if len(vt) == len(points) else None
    return ObjMesh(points, faces, uvs, face_key)


def _manifest_entries(path: Path) -> tuple[Path, dict[str, Path], float, str]:
    document = load_json(path, "head_manifest")
    base = path.parent
    shapes = {name: base / file for name, file in document["shapes"].items()}
    return base / document["neutral"], shapes, float(document.get("meters_per_unit", 1.0)), document.get("up_axis", "Y")


def _folder_entries(folder: Path) -> tuple[Path, dict[str, Path], float, str]:
    if (folder / MANIFEST).is_file():
        return _manifest_entries(folder / MANIFEST)
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() == ".obj")
    neutral = next((p for p in files if p.name.lower() in NEUTRAL_NAMES), None)
    if neutral is None:  # ICT-FaceKit's generic_neutral_mesh.obj, a DCC's head_base.obj: one such name, no doubt
        named = [p for p in files if "neutral" in p.stem.lower() or re.search(r"(^|[^a-z])base($|[^a-z])", p.stem.lower())]
        if len(named) > 1:
            raise HeadImportError(f"{folder}: several files could be the neutral mesh ({', '.join(p.name for p in named)}); "
                                  f"rename the neutral to neutral.obj, or add a {MANIFEST} manifest")
        neutral = named[0] if named else None
    if neutral is None:
        found = ", ".join(p.name for p in files[:8]) or "no .obj files"
        raise HeadImportError(f"{folder}: no neutral mesh; name it neutral.obj (any name with 'neutral' or 'base' in it), "
                              f"or add a {MANIFEST} manifest (found: {found})")
    return neutral, {p.stem: p for p in files if p != neutral}, 1.0, "Y"


def read(path: Path, mesh: str | None = None) -> HeadRig:
    """Read an OBJ head: a folder, a ``.json`` manifest, or a single ``.obj`` (a neutral without shapes)."""
    path = Path(path)
    if path.is_dir():
        neutral_path, shape_paths, meters_per_unit, up_axis = _folder_entries(path)
    elif path.suffix.lower() == ".json":
        neutral_path, shape_paths, meters_per_unit, up_axis = _manifest_entries(path)
    else:
        neutral_path, shape_paths, meters_per_unit, up_axis = path, {}, 1.0, "Y"
    neutral = parse_obj(neutral_path)
    shapes = []
    for name, shape_path in shape_paths.items():
        target = parse_obj(shape_path, like=neutral)
        if len(target.points) != len(neutral.points) or not np.array_equal(target.faces, neutral.faces):
            raise HeadImportError(
                f"{shape_path}: shape '{name}' does not match the topology of {neutral_path.name} "
                f"({len(target.points)} vs {len(neutral.points)} vertices, {len(target.faces)} vs {len(neutral.faces)} "
                "triangles); export every shape from the same mesh without reordering"
            )
        if not np.all(np.isfinite(target.points)):
            raise HeadImportError(f"{shape_path}: shape '{name}' has NaN/inf positions; re-export it")
        shapes.append(BlendShape.from_dense(name, target.points - neutral.points))
    notes = () if path.suffix.lower() == ".json" or (path.is_dir() and (path / MANIFEST).is_file()) else (
        "OBJ files carry no units: metres assumed (set meters_per_unit in a head.json manifest)",)
    return HeadRig(points=neutral.points, faces=neutral.faces, shapes=tuple(shapes), uvs=neutral.uvs,
                   meters_per_unit=meters_per_unit, up_axis=up_axis, source=path, mesh_name=neutral_path.stem, notes=notes)


def _file_name(name: str, taken: set[str]) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "shape"
    candidate, k = stem, 1
    while candidate.lower() in taken:
        k += 1
        candidate = f"{stem}_{k}"
    taken.add(candidate.lower())
    return candidate + ".obj"


def _obj_text(points: np.ndarray, face_lines: str, uv_lines: str) -> str:
    vertex_lines = "".join(f"v {x:.10g} {y:.10g} {z:.10g}\n" for x, y, z in points.tolist())
    return vertex_lines + uv_lines + face_lines


def write(head: HeadRig, folder: Path) -> Path:
    """Write ``folder/neutral.obj``, one OBJ per shape and a ``head.json`` manifest (names and units)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if head.uvs is not None:
        uv_lines = "".join(f"vt {u:.10g} {v:.10g}\n" for u, v in head.uvs.tolist())
        face_lines = "".join(f"f {a}/{a} {b}/{b} {c}/{c}\n" for a, b, c in (head.faces + 1).tolist())
    else:
        uv_lines = ""
        face_lines = "".join(f"f {a} {b} {c}\n" for a, b, c in (head.faces + 1).tolist())
    taken = {"neutral", MANIFEST.removesuffix(".json")}
    files = {}
    write_text(folder / "neutral.obj", _obj_text(head.points, face_lines, uv_lines))
    for shape in head.shapes:
        files[shape.name] = _file_name(shape.name, taken)
        write_text(folder / files[shape.name], _obj_text(head.points + shape.dense(len(head.points)), face_lines, uv_lines))
    manifest = {"schema_version": 1, "neutral": "neutral.obj", "shapes": files,
                "meters_per_unit": head.meters_per_unit, "up_axis": head.up_axis}
    write_text(folder / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return folder
