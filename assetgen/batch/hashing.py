"""What a line's content hash covers (its fields after defaults, the head, the style, the phoneme map, its
audio and timing files, the version) and the digest cache that spares re-reading unchanged outputs."""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from .. import __version__
from ..atomic import write_text
from ..head.context import HeadSpec
from ..resources import template_path
from .job import LineJob


def line_key(salt: bytes, line: object) -> str:
    try:
        return hashlib.sha256(salt + json.dumps(line, sort_keys=True, default=str).encode()).hexdigest()[:24]
    except TypeError:  # keys of mixed types (YAML allows them): never taken as validated
        return ""



def file_hash(path: Path) -> str:
    """sha256 of a file; of a folder (an OBJ head), of its files' names and digests; of a path that is neither,
    a mark that differs from any digest: the reader then names what is missing, for that head's lines alone."""
    try:
        if path.is_dir():
            digest = hashlib.sha256()
            for item in sorted(p for p in path.iterdir() if p.is_file()):
                digest.update(f"{item.name}\0{file_hash(item)}\0".encode())
            return digest.hexdigest()
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as error:
        return f"unreadable: {error.strerror}"



def _input_hash(path: Path, memo: dict) -> str:
    """An input's digest, read once per bake: a thousand lines share a few presets and maps."""
    if path not in memo:
        memo[path] = file_hash(path)
    return memo[path]



def head_digest(spec: HeadSpec) -> str:
    """What a head's lines depend on: the file, the mesh asked for, the binding file."""
    parts = [file_hash(spec.path), spec.mesh or "", file_hash(spec.binding) if spec.binding else ""]
    return hashlib.sha256(":".join(parts).encode()).hexdigest()[:32]



def line_hash(job: LineJob, head_hash: str, memo: dict) -> str:
    s = job.settings
    inputs = (s["style"], s["language"])
    if inputs not in memo:  # a thousand lines share a few presets and maps
        style = Path(s["style"])
        style_file = style if style.suffix else template_path("constraints", f"{s['style']}.json")
        phonemes = template_path("phonemes", f"{s['language']}.json")
        memo[inputs] = (_input_hash(style_file, memo) if style_file.is_file() else str(style),
                        _input_hash(phonemes, memo) if phonemes.is_file() else "")
    parts = {"version": __version__, "id": job.id, "text": job.text, "head": head_hash, "settings": s,
             "style": memo[inputs][0], "phonemes": memo[inputs][1],
             "audio": _input_hash(job.audio, memo) if job.audio and job.audio.is_file() else str(job.audio),
             "timing": _input_hash(job.timing, memo) if job.timing and job.timing.is_file() else str(job.timing)}
    if job.pins is not None:  # only where given: lines without directions keep their hashes
        parts["pins"] = _input_hash(job.pins, memo) if isinstance(job.pins, Path) and job.pins.is_file() else job.pins
    if job.edits is not None:
        parts["edits"] = _input_hash(job.edits, memo) if job.edits.is_file() else str(job.edits)
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:32]



class Digests:
    """sha256 of output files, remembered by (size, mtime) in ``OUT/.assetgen-digests.json`` so that an
    unchanged bake does not re-read every asset; a file whose size or mtime changed is hashed again."""

    def __init__(self, out: Path):
        self.path = out / ".assetgen-digests.json"
        try:
            self.known = json.loads(self.path.read_text())
        except (OSError, ValueError):
            self.known = {}

    def sha256(self, path: Path | str, known: str | None = None) -> str | None:
        """The digest of a file (a path, or one relative to the output folder, as the manifest gives it);
        ``known``: just computed by its writer, so only its stamp is taken."""
        key = path if isinstance(path, str) else str(path.relative_to(self.path.parent))
        full = os.path.join(self.path.parent, key)
        try:
            stat = os.stat(full)  # a thousand lines' outputs: no Path objects
        except OSError:
            return None
        stamp = [stat.st_size, stat.st_mtime_ns]
        if known is not None or self.known.get(key, [None])[:2] != stamp:
            self.known[key] = [*stamp, known or file_hash(Path(full))]
        return self.known[key][2]

    def current(self, path: Path, key: str) -> bool:
        """Whether ``path`` was written for ``key`` (what went into it) and is untouched since."""
        name = str(path.relative_to(self.path.parent))
        mark = self.known.get(f"made:{name}")
        return mark is not None and mark[0] == key and self.sha256(path) == mark[1]

    def made(self, path: Path, key: str) -> None:
        """``path`` was just written for ``key``."""
        self.known[f"made:{path.relative_to(self.path.parent)}"] = [key, file_hash(path)]

    def save(self) -> None:
        write_text(self.path, json.dumps(self.known, sort_keys=True))
