"""The glTF container, read and written in one place: a .glb's 12-byte header and its JSON and BIN chunks, each
4-byte aligned (glTF 2.0 §4.4), or a .gltf's JSON text with its binary part in a ``.bin`` beside it.

What the document holds is not this module's business: it hands back the JSON part (as text or as a dict) and the
binary part, and writes them back.
"""
from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import BinaryIO

import orjson

from ...atomic import write_bytes
from ...errors import HeadImportError
from ..suffixes import packed

MAGIC = b"glTF"
VERSION = 2
JSON_CHUNK = 0x4E4F534A  # "JSON", little-endian
BIN_CHUNK = 0x004E4942  # "BIN\0"
HEADER = 12  # magic, version, total length
CHUNK_HEADER = 8  # length, type


def is_glb(data: bytes) -> bool:
    """Whether ``data`` is a binary glTF (it starts with the GLB magic), not a .gltf's JSON text."""
    return data[:4] == MAGIC


def pad(blob: bytearray, align: int = 4) -> bytearray:
    """``blob`` zero-padded in place to a multiple of ``align`` bytes (where the next buffer view may start)."""
    blob.extend(b"\0" * (-len(blob) % align))
    return blob


def split(path: Path, data: bytes) -> tuple[bytes, bytes | None]:
    """(JSON text, BIN chunk or None) of a .glb's bytes (glTF 2.0 §4.4: the JSON chunk first); a .gltf's bytes
    and None."""
    if not is_glb(data):
        return data, None
    if len(data) < HEADER + CHUNK_HEADER:
        raise HeadImportError(f"{path}: the GLB is cut off after {len(data)} bytes; re-export the head")
    version, length = struct.unpack_from("<II", data, 4)
    if version != VERSION:
        raise HeadImportError(f"{path}: GLB version {version}; assetgen reads glTF 2.0 (the file may be damaged): re-export the head")
    size, kind = struct.unpack_from("<II", data, HEADER)
    if kind != JSON_CHUNK:
        raise HeadImportError(f"{path}: a GLB whose first chunk is not JSON; the file is damaged: re-export the head")
    start = HEADER + CHUNK_HEADER
    if start + size > len(data):
        raise HeadImportError(f"{path}: the GLB is cut off inside its JSON chunk ({len(data)} of {start + size} bytes); re-export the head")
    text, offset, blob = data[start : start + size], start + size, None
    while offset + CHUNK_HEADER <= min(length, len(data)):
        size, kind = struct.unpack_from("<II", data, offset)
        if kind == BIN_CHUNK and blob is None:
            blob = bytes(data[offset + CHUNK_HEADER : offset + CHUNK_HEADER + size])
        offset += CHUNK_HEADER + size
    return text, blob


def parse_json(path: Path, text: bytes) -> dict:
    """A glTF's JSON as a dict; ``HeadImportError`` naming the file, line and column when it is not JSON."""
    try:
        doc = orjson.loads(text)
    except orjson.JSONDecodeError as error:
        raise HeadImportError(f"{path}: not a valid glTF/GLB file (its JSON: {error}); re-export the head") from None
    if not isinstance(doc, dict):
        raise HeadImportError(f"{path}: not a valid glTF/GLB file (its JSON is not an object); re-export the head")
    return doc


def read(path: Path, data: bytes) -> tuple[dict, bytes | None]:
    """(JSON document, BIN chunk or None) of a .glb's bytes; a .gltf's JSON and None."""
    text, blob = split(path, data)
    return parse_json(path, text), blob


def read_json_chunk(f: BinaryIO) -> tuple[dict, int]:
    """(JSON document, file offset of the BIN chunk's data) of a GLB assetgen wrote, open at ``f``: the JSON
    chunk alone is read, so a caller can then read just the byte ranges it needs."""
    f.seek(HEADER)
    size, _ = struct.unpack("<II", f.read(CHUNK_HEADER))
    doc = orjson.loads(f.read(size))
    return doc, HEADER + CHUNK_HEADER + size + CHUNK_HEADER


def glb(text: bytes, blob: bytes | None) -> bytes:
    """A .glb's bytes: the header, the JSON chunk (``text`` padded with spaces) and the BIN chunk (``blob``,
    4-byte aligned already); None: no BIN chunk (every buffer by URI, glTF 2.0 §4.4.3.3)."""
    text += b" " * (-len(text) % 4)
    chunks = [] if blob is None else [struct.pack("<II", len(blob), BIN_CHUNK), blob]
    length = HEADER + CHUNK_HEADER + len(text) + sum(len(c) for c in chunks)
    return b"".join([MAGIC, struct.pack("<II", VERSION, length), struct.pack("<II", len(text), JSON_CHUNK), text, *chunks])


def sidecar(path: Path) -> Path:
    """Where a .gltf's binary part lies: ``NAME.bin`` beside it."""
    return path.with_suffix(".bin")


def gltf_text(doc: dict) -> bytes:
    """A .gltf's JSON text, as assetgen writes it (one-space indent, no NaN)."""
    return json.dumps(doc, indent=1, allow_nan=False).encode()


def write(doc: dict, blob: bytes, path: Path, extra_buffers: list[dict] = ()) -> Path:
    """A glTF document without ``buffers`` and its binary part as .glb, or as .gltf + ``.bin``, atomically.
    ``extra_buffers`` follow the binary one (an avatar's EXT_meshopt_compression fallbacks)."""
    extra_buffers = list(extra_buffers)
    if packed(path):
        doc = {**doc, "buffers": [{"byteLength": len(blob)}] + extra_buffers}
        return write_bytes(path, glb(orjson.dumps(doc), blob))  # orjson: a tenth of json's time; the head's part is most of it
    bin_path = sidecar(path)
    write_bytes(bin_path, blob)
    doc = {**doc, "buffers": [{"byteLength": len(blob), "uri": bin_path.name}] + extra_buffers}
    return write_bytes(path, gltf_text(doc))
