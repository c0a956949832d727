"""Seeded mutants of the project's own inputs, as exporter bugs, hand edits and damaged copies make them.

Fixtures (``fixtures(folder)``): the sample head, a skinned two-mesh avatar with Oculus viseme names (as Ready
Player Me exports), a meshopt-compressed quantized head with Rocketbox names, a small head as .gltf + .bin, as
.usda and as a folder of OBJs, a take (.wav) with its TextGrid, and the café scene. ``mutants(fixtures, seed,
count)`` derives damaged copies of them; ``run(mutant)`` feeds one to the library entry that reads it and says
how that went: ``ok``, ``message`` (an AssetgenError on one line naming the file), or what went wrong.
"""
from __future__ import annotations

import copy
import dataclasses
import json
import random
import re
import shutil
import signal
import struct
import sys
import traceback
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from conftest import OCULUS_SHAPES, REPO, SAMPLE_SHAPES, tiny_head  # noqa: E402
from gltf_builder import Doc  # noqa: E402

from assetgen.head.model import BlendShape, Inbetween  # noqa: E402

TEXT = "Hola, mamá."
ROCKETBOX = [f"h_expressions.{n}_h" for n in ("AE_AA", "AO_a", "Ax_E", "TD_I", "UH_OO", "UW_U", "FV", "S", "SH_CH", "MPB_Up",
                                            "MPB_Down", "KG", "MouthOpen", "Shout", "Kiss")]
GRID = """File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 0.8
tiers? <exists>
size = 2
item []:
    item [1]:
        class = "IntervalTier"
        name = "words"
        xmin = 0
        xmax = 0.8
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.12
            text = ""
        intervals [2]:
            xmin = 0.12
            xmax = 0.62
            text = "hola"
        intervals [3]:
            xmin = 0.62
            xmax = 0.8
            text = ""
    item [2]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 0.8
        intervals: size = 6
        intervals [1]:
            xmin = 0
            xmax = 0.12
            text = "sil"
        intervals [2]:
            xmin = 0.12
            xmax = 0.2
            text = "o"
        intervals [3]:
            xmin = 0.2
            xmax = 0.35
            text = "l"
        intervals [4]:
            xmin = 0.35
            xmax = 0.5
            text = "a"
        intervals [5]:
            xmin = 0.5
            xmax = 0.62
            text = "a"
        intervals [6]:
            xmin = 0.62
            xmax = 0.8
            text = "sil"
"""


SCENE = """# two lines of the café scene and a recorded one, as glb: baked whole for each mutant
schema_version: 1
heads: {mara: mara.glb}
defaults: {head: mara, language: es-MX, backend: rules, formats: [glb], fps: 60, style: normal}
lines:
  - {id: c001, text: "Buenos días, ¿ya abrieron?"}
  - {id: c019, text: "mmm... no sé", style: mumble, rate: 0.8}
  - {id: r001, text: "Hola", audio: take.wav, timing: take.TextGrid}
"""


# ---------------------------------------------------------------------------------------------------
# Fixtures


def _avatar(path: Path, names: list[str], meshopt_rows: bool = False, quantize: bool = False) -> Path:
    """A face with its viseme targets, teeth sharing some of them and an eye without, skinned like an avatar."""
    face = tiny_head(names, n_points=120, seed=3)
    teeth = tiny_head(names[:6], n_points=30, seed=5)
    eye = tiny_head([], n_points=16, seed=6)
    doc = Doc()
    for name, rig in (("Wolf3D_Head", face), ("Wolf3D_Teeth", teeth), ("EyeLeft", eye)):
        targets = {s.name: s.dense(len(rig.points)) for s in rig.shapes}
        doc.mesh(name, rig.points, rig.faces, targets, quantize=quantize, meshopt_rows=meshopt_rows, skinned=True)
    return doc.save(path)


def _wav(path: Path, seconds: float = 0.8, rate: int = 16000) -> Path:
    t = np.arange(int(seconds * rate)) / rate
    samples = (0.3 * np.sin(2 * np.pi * 180 * t) * np.sin(np.pi * t / seconds) * 32767).astype("<i2")
    with wave.open(str(path), "wb") as f:
        f.setnchannels(1)
        f.setsampwidth(2)
        f.setframerate(rate)
        f.writeframes(samples.tobytes())
    return path


def fixtures(folder: Path) -> dict[str, Path]:
    """Every input kind the fuzzer mutates, written into ``folder``: kind → path."""
    from assetgen.formats import obj
    from assetgen.formats.gltf import head as gltf
    from assetgen.formats.usd import head as usd

    folder.mkdir(parents=True, exist_ok=True)
    small = tiny_head(SAMPLE_SHAPES, n_points=60, seed=1)
    first = small.shapes[0]  # with an in-between, as Maya and Houdini export them
    halfway = BlendShape(first.name, first.indices, first.offsets, (Inbetween("half", 0.5, first.offsets * 0.4),))
    small_usd = dataclasses.replace(small, shapes=(halfway, *small.shapes[1:]))
    out = {"glb": shutil.copy(REPO / "sample_heads" / "mara.glb", folder / "mara.glb"),
           "avatar": _avatar(folder / "avatar.glb", OCULUS_SHAPES),
           "meshopt": _avatar(folder / "rocketbox.glb", ROCKETBOX, meshopt_rows=True, quantize=True),
           "gltf": gltf.write(small, folder / "head.gltf"),
           "usda": usd.write(small_usd, folder / "head.usda"),
           "obj": obj.write(small, folder / "objhead"),
           "wav": _wav(folder / "take.wav")}
    (folder / "take.TextGrid").write_text(GRID, encoding="utf-8")
    out["textgrid"] = folder / "take.TextGrid"
    cafe = (REPO / "templates" / "scenes" / "cafe.yaml").read_text(encoding="utf-8")
    (folder / "cafe.yaml").write_text(cafe.replace("../../sample_heads/mara.glb", "mara.glb"), encoding="utf-8")
    out["script"] = folder / "cafe.yaml"
    (folder / "scene.yaml").write_text(SCENE, encoding="utf-8")
    out["scene"] = folder / "scene.yaml"
    return {k: Path(v) for k, v in out.items()}


# ---------------------------------------------------------------------------------------------------
# Mutations


@dataclass(frozen=True)
class Mutant:
    name: str  # kind-number-mutation, for the report
    kind: str  # the fixture it came from
    path: Path  # the damaged file or folder


BAD_INTS = (-3, -1, 0, 1, 2, 3, 255, 65535, 2**31 - 1, 2**32 + 5, 10**12)
BAD_VALUES = ("x", None, [], {}, 1.5, True, -0.5, [1, 2], {"a": 1})


def _glb_split(data: bytes) -> tuple[dict, bytes]:
    size = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20 : 20 + size])
    rest = data[20 + size :]
    return doc, rest[8 : 8 + struct.unpack_from("<I", rest, 0)[0]] if len(rest) >= 8 else b""


def _glb_join(doc: dict, blob: bytes) -> bytes:
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    blob = bytes(blob) + b"\0" * (-len(blob) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks


def _leaves(node, path=()):
    """(path, value) of every leaf and container in a JSON tree."""
    yield path, node
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(node, list):
        for k, value in enumerate(node):
            yield from _leaves(value, (*path, k))


def _set(tree, path, value):
    for key in path[:-1]:
        tree = tree[key]
    tree[path[-1]] = value


def _delete(tree, path):
    for key in path[:-1]:
        tree = tree[key]
    del tree[path[-1]]


def mutate_json(rng: random.Random, doc: dict, focus: tuple[str, ...] = ()) -> tuple[dict, str]:
    """One edit of a JSON tree: an integer made bad (negative, past the end, huge), a key or item dropped, a value
    of the wrong type. ``focus``: top-level keys to prefer (glTF's accessors, bufferViews, nodes, ...)."""
    doc = copy.deepcopy(doc)
    everything = [(p, v) for p, v in _leaves(doc) if p]
    if focus and rng.random() < 0.8:
        everything = [(p, v) for p, v in everything if p[0] in focus] or everything
    ints = [(p, v) for p, v in everything if isinstance(v, int) and not isinstance(v, bool)]
    roll = rng.random()
    if roll < 0.55 and ints:
        path, value = rng.choice(ints)
        new = rng.choice(BAD_INTS + (value + 1, value - 1, value * 2 + 7, -value))
        _set(doc, path, new)
        return doc, f"{'/'.join(map(str, path))}={new}"
    if roll < 0.8:
        path, _ = rng.choice(everything)
        _delete(doc, path)
        return doc, f"drop {'/'.join(map(str, path))}"
    path, _ = rng.choice(everything)
    new = rng.choice(BAD_VALUES)
    _set(doc, path, copy.deepcopy(new))
    return doc, f"{'/'.join(map(str, path))}={json.dumps(new)}"


def mutate_bytes(rng: random.Random, data: bytes, start: int = 0, end: int | None = None) -> tuple[bytes, str]:
    """Flipped bytes (within [start, end)), a truncation, or a run of 0xFF."""
    data = bytearray(data)
    end = len(data) if end is None else end
    roll = rng.random()
    if roll < 0.6 and end > start:
        spots = sorted(rng.randrange(start, end) for _ in range(rng.choice((1, 2, 4, 16))))
        for spot in spots:
            data[spot] ^= rng.randrange(1, 256)
        return bytes(data), f"flip {len(spots)} bytes in {start}-{end}"
    if roll < 0.8:
        cut = rng.randrange(0, len(data))
        return bytes(data[:cut]), f"truncate at {cut}"
    spot = rng.randrange(start, max(start + 1, end))
    data[spot : spot + 8] = b"\xff" * 8
    return bytes(data), f"0xff at {spot}"


_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
_ITEM = re.compile(r"\([^()\n]*\), |(?<=[\[ ])-?\d+, ")
BAD_NUMBERS = ("-3", "-1", "0", "99999999", "1e30", "1e400", "nan", "-0.5", "x", "", "3.5")


def mutate_text(rng: random.Random, text: str) -> tuple[str, str]:
    """A number changed, a line dropped or doubled, two lines swapped, a cut, or a stray character."""
    lines = text.split("\n")
    roll = rng.random()
    numbers = list(_NUMBER.finditer(text))
    if roll < 0.4 and numbers:
        match = rng.choice(numbers)
        new = rng.choice(BAD_NUMBERS + (str(-int(float(match.group()))) if abs(float(match.group())) < 1e9 else "1",))
        return text[: match.start()] + new + text[match.end() :], f"number {match.group()}→{new!r} at {match.start()}"
    items = list(_ITEM.finditer(text)) if roll < 0.55 else []
    if items:  # an array one item shorter than its neighbours say (USD's counts, indices and offsets)
        match = rng.choice(items)
        return text[: match.start()] + text[match.end() :], f"drop item {match.group()[:20]!r} at {match.start()}"
    if roll < 0.6 and len(lines) > 1:
        k = rng.randrange(len(lines))
        return "\n".join(lines[:k] + lines[k + 1 :]), f"drop line {k + 1}"
    if roll < 0.7 and len(lines) > 1:
        k = rng.randrange(len(lines))
        return "\n".join(lines[: k + 1] + lines[k:]), f"double line {k + 1}"
    if roll < 0.8 and len(lines) > 2:
        a, b = sorted(rng.sample(range(len(lines)), 2))
        lines[a], lines[b] = lines[b], lines[a]
        return "\n".join(lines), f"swap lines {a + 1} and {b + 1}"
    if roll < 0.9:
        cut = rng.randrange(len(text))
        return text[:cut], f"truncate at {cut}"
    spot = rng.randrange(len(text))
    char = rng.choice(['"', "[", "]", "{", ":", "\t", "\x00", "é", "*", "&", "\\"])
    return text[:spot] + char + text[spot:], f"insert {char!r} at {spot}"


def _glb_mutant(rng: random.Random, source: Path, target: Path) -> str:
    data = source.read_bytes()
    doc, blob = _glb_split(data)
    roll = rng.random()
    if roll < 0.5:
        doc, what = mutate_json(rng, doc, focus=("accessors", "bufferViews", "nodes", "meshes", "skins", "buffers", "scenes"))
        try:
            target.write_bytes(_glb_join(doc, blob))
        except (TypeError, ValueError):
            target.write_bytes(data)
        return what
    if roll < 0.8:  # flipped bytes where a reader indexes with them: indices (faces, sparse targets) or anywhere
        views = []
        for accessor in doc.get("accessors", []):
            for part in (accessor, (accessor.get("sparse") or {}).get("indices", {})):
                view = part.get("bufferView")
                if view is not None and part.get("componentType") in (5121, 5123, 5125):
                    v = doc["bufferViews"][view]
                    views.append((v.get("byteOffset", 0), v.get("byteOffset", 0) + v["byteLength"]))
        start, end = rng.choice(views) if views and rng.random() < 0.7 else (0, len(blob))
        blob, what = mutate_bytes(rng, blob, start, min(end, len(blob)))
        target.write_bytes(_glb_join(doc, blob))
        return "blob " + what
    data, what = mutate_bytes(rng, data, 0, min(len(data), 28))  # the header and chunk lengths, or a cut file
    target.write_bytes(data)
    return "file " + what


def _gltf_mutant(rng: random.Random, source: Path, target: Path) -> str:
    shutil.copy(source.with_suffix(".bin"), target.with_suffix(".bin"))
    text = source.read_text(encoding="utf-8")
    if rng.random() < 0.45:
        doc, what = mutate_json(rng, json.loads(text), focus=("accessors", "bufferViews", "meshes", "buffers", "nodes"))
        target.write_text(json.dumps(doc), encoding="utf-8")
        return what
    if rng.random() < 0.5:
        blob, what = mutate_bytes(rng, source.with_suffix(".bin").read_bytes())
        target.with_suffix(".bin").write_bytes(blob)
        target.write_text(text, encoding="utf-8")
        return "bin " + what
    text, what = mutate_text(rng, text)
    target.write_text(text, encoding="utf-8")
    return what


def _text_mutant(rng: random.Random, source: Path, target: Path) -> str:
    raw = source.read_bytes()
    if rng.random() < 0.15:
        data, what = mutate_bytes(rng, raw)
        target.write_bytes(data)
        return what
    text, what = mutate_text(rng, raw.decode("utf-8"))
    target.write_bytes(text.encode("utf-8", "surrogatepass"))
    return what


def _obj_mutant(rng: random.Random, source: Path, target: Path) -> str:
    shutil.copytree(source, target)
    files = sorted(target.iterdir())
    roll = rng.random()
    if roll < 0.1:
        victim = rng.choice([f for f in files if f.suffix == ".obj"])
        victim.unlink()
        return f"delete {victim.name}"
    if roll < 0.25:
        manifest = target / "head.json"
        doc, what = mutate_json(rng, json.loads(manifest.read_text()))
        manifest.write_text(json.dumps(doc))
        return f"head.json {what}"
    victim = target / "neutral.obj" if rng.random() < 0.5 else rng.choice([f for f in files if f.suffix == ".obj"])
    text = victim.read_text()
    if rng.random() < 0.4:  # a face line's indices
        faces = [m for m in re.finditer(r"^f .*$", text, re.M)]
        line = rng.choice(faces)
        corners = line.group().split()[1:]
        k = rng.randrange(len(corners))
        corners[k] = rng.choice(("0", "-99999", "99999", "x", "1/x", "1//", "", "1.5", "2/2/2/2"))
        new = "f " + " ".join(corners)
        victim.write_text(text[: line.start()] + new + text[line.end() :])
        return f"{victim.name}: {line.group()!r}→{new!r}"
    text, what = mutate_text(rng, text)
    victim.write_text(text)
    return f"{victim.name}: {what}"


def _wav_mutant(rng: random.Random, source: Path, target: Path) -> str:
    data = source.read_bytes()
    if rng.random() < 0.6:  # the header: format, channels, rate, sizes
        spot = rng.randrange(0, 44)
        value = rng.choice((0, 0xFF, 0x7F, 0x80, 1))
        data = data[:spot] + bytes([value]) + data[spot + 1 :]
        what = f"header byte {spot}={value}"
    else:
        data, what = mutate_bytes(rng, data)
    target.write_bytes(data)
    return what


def _script_mutant(rng: random.Random, source: Path, target: Path) -> str:
    import yaml

    text = source.read_text(encoding="utf-8")
    roll = rng.random()
    if roll < 0.55:
        doc = yaml.safe_load(text)
        special = rng.random()
        if special < 0.15:
            doc["heads"]["mara"] = rng.choice(("missing.glb", "cafe.yaml", ".", "take.wav", "../nowhere/x.glb"))
            what = f"heads/mara={doc['heads']['mara']}"
        elif special < 0.25:
            doc["lines"][rng.randrange(len(doc["lines"]))]["id"] = doc["lines"][0]["id"]
            what = "duplicate id"
        else:
            doc, what = mutate_json(rng, doc)
        try:
            target.write_text(yaml.safe_dump(doc, allow_unicode=True), encoding="utf-8")
        except yaml.YAMLError:
            target.write_text(text, encoding="utf-8")
        return what
    text, what = mutate_text(rng, text)
    target.write_text(text, encoding="utf-8")
    return what


def _scene_mutant(rng: random.Random, source: Path, target: Path) -> str:
    """The small scene with its heads, settings or lines edited, the sample head, the take and its timing beside it."""
    import yaml

    doc = yaml.safe_load(source.read_text(encoding="utf-8"))
    roll = rng.random()
    if roll < 0.35:
        entry = rng.choice(("missing.glb", "gone/", ".", "take.wav", "take.TextGrid", "scene.yaml", "mara.glb",
                            {"path": "mara.glb", "mesh": "Nope"}, {"path": "mara.glb", "binding": "missing.json"},
                            {"path": "missing.usda"}, {"path": "mara.glb", "binding": "take.TextGrid"}))
        doc["heads"] = {"mara": entry} if rng.random() < 0.7 else {"mara": entry, "ana": "missing.glb"}
        if "ana" in doc["heads"]:
            doc["lines"][1]["speaker"] = "ana"
        what = f"heads={json.dumps(doc['heads'])}"
    else:
        doc, what = mutate_json(rng, doc, focus=("defaults", "lines", "heads"))
    target.write_text(yaml.safe_dump(doc, allow_unicode=True), encoding="utf-8")
    return what


MUTATORS = {"glb": _glb_mutant, "avatar": _glb_mutant, "meshopt": _glb_mutant, "gltf": _gltf_mutant, "usda": _text_mutant,
            "obj": _obj_mutant, "wav": _wav_mutant, "textgrid": _text_mutant, "script": _script_mutant, "scene": _scene_mutant}
# mutants per kind, of every hundred
SHARE = {"glb": 16, "avatar": 12, "meshopt": 10, "gltf": 10, "usda": 12, "obj": 10, "wav": 8, "textgrid": 10, "script": 12}


def mutants(sources: dict[str, Path], folder: Path, seed: int, count: int, kinds: tuple[str, ...] | None = None) -> list[Mutant]:
    """``count`` mutants of ``sources`` (of ``kinds``, by default the readers' in ``SHARE``) written into ``folder``
    (each its own subfolder, the files it needs beside it), the same ones for the same seed."""
    rng = random.Random(seed)
    kinds = list(kinds) if kinds else [kind for kind, share in SHARE.items() for _ in range(share)]
    out = []
    folder.mkdir(parents=True, exist_ok=True)
    start = len(list(folder.iterdir()))
    for number in range(start, start + count):
        kind = kinds[number % len(kinds)]
        source = sources[kind]
        home = folder / f"{number:04d}"
        home.mkdir(parents=True)
        if kind in ("script", "scene"):  # the script's head (and the scene's take) beside it
            shutil.copy(sources["glb"], home / "mara.glb")
            shutil.copy(sources["wav"], home / "take.wav")
            shutil.copy(sources["textgrid"], home / "take.TextGrid")
        target = home / source.name
        what = MUTATORS[kind](rng, source, target)
        out.append(Mutant(f"{kind}-{number:04d}: {what}", kind, target))
    return out


# ---------------------------------------------------------------------------------------------------
# Running one


class Hang(BaseException):
    """Raised by the alarm: a mutant took longer than its time limit."""


def _alarm(signum, frame):
    raise Hang()


def entry(kind: str, path: Path, out: Path) -> None:
    """The library call that reads this kind of input, as the CLI would make it."""
    if kind in ("glb", "avatar", "meshopt", "gltf", "usda", "obj"):
        from assetgen.line.export import export_line
        from assetgen.line.options import ExportOptions

        formats = ("glb", "usda") if kind == "usda" else ("glb",)
        export_line(TEXT, path, out, "line", ExportOptions(formats=formats))
    elif kind == "wav":
        from assetgen.speech.recording import read_recording

        read_recording(path)
    elif kind == "textgrid":
        from assetgen.speech.timing import read_timing

        read_timing(path)
    elif kind == "script":
        from assetgen import batch

        document = batch.load_script(path)
        batch.plan(path, document, batch.BakeOptions())
    elif kind == "scene":
        from assetgen import batch
        from assetgen.progress import Progress

        manifest = batch.bake(path, out, batch.BakeOptions(), Progress())
        for line in manifest["lines"]:
            error = line["error"] or ""
            if "internal error" in error:
                raise LineTraceback(f"line {line['id']}: {error}")
            # the bake prints a failed line's id before its reason: the reason names a file or the line itself
            if line["status"] == "failed" and ((str(path.parent) not in error and line["id"] not in error) or "\n" in error):
                raise UnnamedLine(f"line {line['id']}: {error}")
    else:
        raise ValueError(kind)


class LineTraceback(Exception):
    """A baked line failed with an internal error (a traceback the bake caught)."""


class UnnamedLine(Exception):
    """A baked line failed with a message that names neither its script nor a file beside it, or spans lines."""


def run(mutant: Mutant, seconds: float = 20.0) -> tuple[str, str]:
    """(outcome, detail): ``ok``; ``message`` (an AssetgenError on one line naming the file); ``unnamed`` (one that
    does not name it, or spans lines); ``leftover`` (a failure left files in the output folder); ``traceback``;
    ``hang``."""
    from assetgen.errors import AssetgenError

    out = mutant.path.parent / "out"
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        entry(mutant.kind, mutant.path, out)
    except AssetgenError as error:
        signal.setitimer(signal.ITIMER_REAL, 0)
        message = str(error)
        left = sorted(p.name for p in out.rglob("*") if p.is_file()) if out.is_dir() else []
        if left:
            return "leftover", f"{message} (left {', '.join(left)})"
        named = str(mutant.path) in message or mutant.path.name in message
        if not named or "\n" in message:
            return "unnamed", message
        return "message", message
    except Hang:
        return "hang", f"over {seconds:g} s"
    except UnnamedLine as error:
        return "unnamed", str(error)
    except BaseException as error:  # noqa: BLE001 - any other exception is what the fuzzer looks for
        signal.setitimer(signal.ITIMER_REAL, 0)
        frames = traceback.extract_tb(error.__traceback__)
        where = next((f"{Path(f.filename).name}:{f.lineno} {f.name}" for f in reversed(frames) if "assetgen" in f.filename), "")
        return "traceback", f"{type(error).__name__}: {str(error)[:200]} ({where})"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    return "ok", ""


def limit_memory(gigabytes: float) -> None:
    """A worker's address space, so that a mutant that allocates without bound fails in its worker, not the machine."""
    import resource

    limit = int(gigabytes * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def run_many(batch: list[Mutant], seconds: float = 20.0) -> list[tuple[str, str, str, float]]:
    """(name, outcome, detail, seconds) of each mutant, in a worker process."""
    import time

    results = []
    for mutant in batch:
        started = time.perf_counter()
        outcome, detail = run(mutant, seconds)
        results.append((mutant.name, outcome, detail, time.perf_counter() - started))
    return results
