"""Which clip file plays each line: the animations of a bake's ``heads/*.glb``, named by line id, and the audio
each clip's ``extras.audio`` references. Only the GLB's JSON chunk is read, so a clip file of a thousand lines
costs a few milliseconds."""
from __future__ import annotations

import json
import posixpath
import struct
from urllib.parse import unquote
from dataclasses import dataclass
from pathlib import Path

GLB_MAGIC = 0x46546C67  # "glTF"
JSON_CHUNK = 0x4E4F534A  # "JSON"


@dataclass(frozen=True)
class Clip:
    """Where a line plays: its clip file and its audio, as paths relative to the bake folder (POSIX). ``shared``:
    the clip file holds JSON alone and reads each clip's keys from its line's GLB (a bake that shares its files),
    so a player loads the line's clip alone rather than the whole file, which would fetch every line's GLB."""

    file: str
    speaker: str | None
    audio: str | None
    audio_start_s: float
    shared: bool = False


def glb_json(path: Path) -> dict:
    """The JSON chunk of a GLB file.

    Raises
    ------
    ValueError
        When the file is not a GLB or its JSON chunk is cut or malformed (the message says which).
    """
    with open(path, "rb") as file:
        header = file.read(20)
        if len(header) < 20:
            raise ValueError("shorter than a GLB header")
        magic, _version, _length, chunk_length, chunk_type = struct.unpack("<5I", header)
        if magic != GLB_MAGIC or chunk_type != JSON_CHUNK:
            raise ValueError("not a GLB file (no glTF header and JSON chunk)")
        text = file.read(chunk_length)
    if len(text) < chunk_length:
        raise ValueError("its JSON chunk is cut short")
    try:
        document = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"its JSON chunk does not parse ({error})") from None
    if not isinstance(document, dict):
        raise ValueError("its JSON chunk is not an object")
    return document


def clip_index(bake: Path) -> tuple[dict[str, Clip], list[str]]:
    """Every line id that a clip file of ``bake/heads/`` animates, with the notes on files that could not be read.

    The speaker is the clip file's head name (``heads/mara.glb``, ``heads/mara.pcs.glb``, ``heads/mara.2.glb`` and a
    scene's ``heads/intro/mara.glb`` are ``mara``). An audio URI that leaves the bake folder, or is absolute, is not
    followed (the line plays silent).
    """
    clips: dict[str, Clip] = {}
    notes: list[str] = []
    heads = bake / "heads"
    for path in sorted([*heads.glob("*.glb"), *heads.glob("*/*.glb")]) if heads.is_dir() else []:
        relative = path.relative_to(bake).as_posix()
        try:
            document = glb_json(path)
        except (OSError, ValueError) as error:
            notes.append(f"{path}: {error}; its lines have no player — re-bake with --force to rewrite it")
            continue
        animations = document.get("animations") or []
        buffers = document.get("buffers")
        shared = isinstance(buffers, list) and bool(buffers) and isinstance(buffers[0], dict) and "uri" in buffers[0]  # no BIN chunk
        for animation in animations if isinstance(animations, list) else []:
            name = animation.get("name") if isinstance(animation, dict) else None
            if not isinstance(name, str) or name in clips:
                continue
            audio = (animation.get("extras") or {}).get("audio") if isinstance(animation.get("extras"), dict) else None
            uri, start = None, 0.0
            if isinstance(audio, dict) and isinstance(audio.get("uri"), str):
                uri = _inside(posixpath.dirname(relative), audio["uri"])
                start = float(audio.get("startTime") or 0.0) if isinstance(audio.get("startTime"), (int, float)) else 0.0
            clips[name] = Clip(relative, path.name.split(".")[0], uri, start, shared)
    return clips, notes


def line_file_clip(bake: Path, line_id: str, outputs: dict) -> Clip | None:
    """Where a bake wrote no clip file (``.gltf`` lines only), the line's own glTF: its animation, its audio, and
    the speaker from the shared ``heads/NAME.bin`` its buffer 0 is. None when the line has no glTF or GLB."""
    for fmt in ("gltf", "glb"):
        path = (outputs.get(fmt) or {}).get("path") if isinstance(outputs.get(fmt), dict) else None
        relative = _inside("", path) if isinstance(path, str) else None
        if relative is None:
            continue
        try:
            file = bake / relative
            document = glb_json(file) if fmt == "glb" else json.loads(file.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            return None
        folder = posixpath.dirname(relative)
        animations = [a for a in document.get("animations") or [] if isinstance(a, dict)]
        animation = next((a for a in animations if a.get("name") == line_id), animations[0] if len(animations) == 1 else None)
        if animation is None:
            return None
        audio = (animation.get("extras") or {}).get("audio") if isinstance(animation.get("extras"), dict) else None
        uri = _inside(folder, audio["uri"]) if isinstance(audio, dict) and isinstance(audio.get("uri"), str) else None
        start = audio.get("startTime") if isinstance(audio, dict) and isinstance(audio.get("startTime"), (int, float)) else 0.0
        buffers = document.get("buffers") or [{}]
        shared = _inside(folder, buffers[0].get("uri", "")) if isinstance(buffers[0], dict) and isinstance(buffers[0].get("uri"), str) else None
        speaker = posixpath.basename(shared).split(".")[0] if shared and shared.startswith("heads/") else None
        return Clip(relative, speaker, uri, float(start))
    return None


def _inside(folder: str, uri: str) -> str | None:
    """``uri`` (relative to ``folder`` of the bake) as a bake-relative path, or None when it leaves the bake."""
    if "://" in uri or uri.startswith(("/", "\\")) or ":" in uri.split("/")[0]:
        return None
    joined = posixpath.normpath(posixpath.join(folder, unquote(uri)))
    return None if joined == ".." or joined.startswith("../") else joined
