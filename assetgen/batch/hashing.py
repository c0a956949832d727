"""What a line's content hash covers (its fields after defaults, the head, the style, the phoneme map, its
audio and timing files, the version) and the digest cache that spares re-reading unchanged outputs."""
from __future__ import annotations

import hashlib
import json
import operator
import os
from pathlib import Path
from stat import S_ISDIR, S_ISREG

import orjson

from .. import __version__
from ..atomic import write_bytes
from ..head.context import HeadSpec
from ..resources import template_path
from ..speech.versions import RULES as FRONT_END  # how the text is read: its phones
from .job import LineJob


def line_key(salt, line: object) -> str:
    """A script line's key in the record of lines that passed the schema: its parsed value as Python writes it
    (the fields in the file's order: reordered, a line is validated again), a fifth of JSON's time. ``salt``: a
    sha256 that has read what comes before it (the version and the 7-kB schema), copied, not read again per line."""
    digest = salt.copy()
    digest.update(repr(line).encode())
    return digest.hexdigest()[:24]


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



def _input_hash(path: Path, memo: dict, digests: "Digests | None" = None, otherwise: str | None = None) -> str:
    """An input's digest, read once per bake (a thousand lines share a few presets and maps), and with the output
    folder's ``digests`` only when its size or mtime changed since the last bake (ten thousand takes are gigabytes).
    ``otherwise``: what stands for it when it is not a file (else a mark naming why)."""
    if path not in memo:
        if digests is not None:
            memo[path] = digests.input_sha256(path, folders=otherwise is None)
        else:
            memo[path] = file_hash(path) if otherwise is None or os.path.isfile(path) else None
    found = memo[path]
    return found if found is not None else otherwise if otherwise is not None else file_hash(path)



def head_digest(spec: HeadSpec, digests: "Digests | None" = None) -> str:
    """What a head's lines depend on: the file, the mesh asked for, the binding file."""
    memo: dict = {}
    parts = [_input_hash(spec.path, memo, digests), spec.mesh or "",
             _input_hash(spec.binding, memo, digests) if spec.binding else ""]
    return hashlib.sha256(":".join(parts).encode()).hexdigest()[:32]



def line_hash(job: LineJob, head_hash: str, memo: dict, digests: "Digests | None" = None) -> str:
    s = job.settings
    inputs = (s["style"], s["language"])
    if inputs not in memo:  # a thousand lines share a few presets and maps
        style = Path(s["style"])
        style_file = style if style.suffix else template_path("constraints", f"{s['style']}.json")
        phonemes = template_path("phonemes", f"{s['language']}.json")
        memo[inputs] = (_input_hash(style_file, memo, digests) if style_file.is_file() else str(style),
                        _input_hash(phonemes, memo, digests) if phonemes.is_file() else "")
    parts = {"version": __version__, "front_end": FRONT_END, "id": job.id, "text": job.text, "head": head_hash, "settings": s,
             "style": memo[inputs][0], "phonemes": memo[inputs][1],
             "audio": _input_hash(job.audio, memo, digests, str(job.audio)) if job.audio else str(job.audio),
             "timing": _input_hash(job.timing, memo, digests, str(job.timing)) if job.timing else str(job.timing)}
    if job.pins is not None:  # only where given: lines without directions keep their hashes
        pins = job.pins
        parts["pins"] = _input_hash(pins, memo, digests, pins) if isinstance(pins, Path) else pins
    if job.edits is not None:
        parts["edits"] = _input_hash(job.edits, memo, digests, str(job.edits))
    return hashlib.sha256(_canonical(parts, memo).encode()).hexdigest()[:32]


_ENCODE = json.JSONEncoder(sort_keys=True, default=str).encode  # json.dumps(value, sort_keys=True, default=str)
_STRING = json.encoder.encode_basestring_ascii  # what that encoder writes for a str
_SETTINGS = "\0settings"  # the memo's entry for the last settings encoded (no (style, language) pair is a str)


def _canonical(parts: dict, memo: dict) -> str:
    """``json.dumps(parts, sort_keys=True, default=str)``, the same text, in half its time: the settings are
    encoded once for the lines that hold the very same values (the defaults' objects, which every line that sets
    nothing itself shares). Identity, not equality: 30 == 30.0 == True, which JSON writes apart."""
    settings = parts["settings"]
    keys, values = tuple(settings), tuple(settings.values())
    last = memo.get(_SETTINGS)
    if last is None or last[0] != keys or not all(map(operator.is_, last[1], values)):
        last = memo[_SETTINGS] = (keys, values, _ENCODE(settings))
    return "{" + ", ".join([f'"{k}": {last[2]}' if k == "settings" else f'"{k}": {_STRING(v) if type(v) is str else _ENCODE(v)}'
                            for k, v in sorted(parts.items())]) + "}"


class Digests:
    """sha256 of output files, remembered by (size, mtime) in ``OUT/.assetgen-digests.json`` so that an
    unchanged bake does not re-read every asset; a file whose size or mtime changed is hashed again."""

    def __init__(self, out: Path):
        self.path = out / ".assetgen-digests.json"
        self.root = os.path.join(str(out), "")  # the folder, with its separator
        try:
            self.known = orjson.loads(self.path.read_bytes())
        except (OSError, ValueError):
            self.known = {}
        if not isinstance(self.known, dict):
            self.known = {}
        self.inputs_seen: set[str] = set()

    def input_sha256(self, path: Path, folders: bool = True) -> str | None:
        """The digest of an input file (a take, a timing or pins file, a head, a preset), remembered by its absolute
        path and (size, mtime) like the outputs'; None when it is not a file. A folder (an OBJ head; ``folders``) is
        hashed each time, as its own stamp does not change with its files'."""
        try:
            stat = os.stat(path)
        except OSError:
            return None
        if not S_ISREG(stat.st_mode):
            return file_hash(Path(path)) if folders and S_ISDIR(stat.st_mode) else None
        key = "in:" + os.path.abspath(path)
        self.inputs_seen.add(key)
        mark = self.known.get(key)
        if mark is None or mark[0] != stat.st_size or mark[1] != stat.st_mtime_ns:
            mark = self.known[key] = [stat.st_size, stat.st_mtime_ns, file_hash(Path(path))]
        return mark[2]

    def sha256(self, path: Path | str, known: str | None = None) -> str | None:
        """The digest of a file (a path, or one relative to the output folder, as the manifest gives it);
        ``known``: just computed by its writer, so only its stamp is taken."""
        key = path if isinstance(path, str) else str(path.relative_to(self.path.parent))
        full = self.root + key  # ten thousand lines' outputs: no Path objects
        try:
            stat = os.stat(full)
        except OSError:
            return None
        mark = self.known.get(key)
        if known is None and mark is not None and mark[0] == stat.st_size and mark[1] == stat.st_mtime_ns:
            return mark[2]
        self.known[key] = [stat.st_size, stat.st_mtime_ns, known or file_hash(Path(full))]
        return self.known[key][2]

    def current(self, path: Path, key: str) -> bool:
        """Whether ``path`` was written for ``key`` (what went into it) and is untouched since."""
        name = str(path.relative_to(self.path.parent))
        mark = self.known.get(f"made:{name}")
        return mark is not None and mark[0] == key and self.sha256(path) == mark[1]

    def made(self, path: Path, key: str) -> None:
        """``path`` was just written for ``key``."""
        name = str(path.relative_to(self.path.parent))
        self.known[f"made:{name}"] = [key, self.sha256(name, known=file_hash(path))]  # and its stamp: not read next time

    def save(self) -> None:
        """Written atomically, the inputs no line of this bake used left out."""
        for key in [k for k in self.known if k.startswith("in:") and k not in self.inputs_seen]:
            del self.known[key]
        write_bytes(self.path, orjson.dumps(self.known, option=orjson.OPT_SORT_KEYS))
