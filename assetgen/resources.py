"""Find the bundled ``schemas/`` and ``templates/`` from a checkout or from an installed wheel.

In a checkout they sit beside the package; a wheel carries them inside it as ``assetgen/_data/``.
"""
from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType

from .errors import SchemaError

_PACKAGE = Path(__file__).resolve().parent


@lru_cache(maxsize=None)
def data_dir(name: str) -> Path:
    """The folder ``schemas`` or ``templates``, wherever this install keeps it."""
    for candidate in (_PACKAGE / "_data" / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"assetgen is installed without its '{name}' folder; reinstall the package")


def template_path(*parts: str) -> Path:
    return data_dir("templates").joinpath(*parts)


@lru_cache(maxsize=None)
def schema_text(name: str) -> str:
    """The text of ``schemas/NAME.schema.json``."""
    return (data_dir("schemas") / f"{name}.schema.json").read_text(encoding="utf-8")


@lru_cache(maxsize=None)
def schema(name: str) -> dict:
    """The JSON schema ``schemas/NAME.schema.json``."""
    return json.loads(schema_text(name))


def first_error(document: object, schema_name: str) -> tuple[list, str] | None:
    """The most specific schema error as (path, message), or None: the deepest JSON pointer first (a
    bad field beats "unevaluated properties")."""
    import jsonschema  # on first use: most runs validate nothing new

    validator = jsonschema.Draft202012Validator(schema(schema_name))
    errors = sorted(validator.iter_errors(document), key=lambda e: (-len(e.absolute_path), [str(p) for p in e.absolute_path], e.message))
    if not errors:
        return None
    error = errors[0]
    words = PATTERN_WORDS.get(error.validator_value) if error.validator == "pattern" else None
    return list(error.absolute_path), f"{error.instance!r} {words}" if words else error.message


# the schemas' patterns a user meets, in words (jsonschema says "'vo 001' does not match '^[A-Za-z0-9_]…'")
PATTERN_WORDS = {
    "^[A-Za-z0-9_][A-Za-z0-9_.-]*$": "is not an id: it names the line's files, so it holds ASCII letters, digits, '_', '.' and "
                                     "'-' only, and starts with a letter, a digit or '_' (e.g. vo_001)",
    "^[A-Za-z0-9_][A-Za-z0-9_-]*$": "is not a scene name: it names a folder, so it holds ASCII letters, digits, '_' and '-' only "
                                    "(e.g. chapter_1)",
    "\\.(csv|tsv|txt|xlsx|xlsm|CSV|TSV|TXT|XLSX|XLSM)$": "is not a table: name a .csv, .tsv, .txt or .xlsx file beside the "
                                                         "script, or list the lines",
}


def validate(document: object, schema_name: str, source: Path | str) -> None:
    """Check a user file's content against its schema; the error names the file and field.

    Raises
    ------
    SchemaError
        ``FILE: /json/pointer: what is wrong``, for the first error found.
    """
    if error := first_error(document, schema_name):
        raise SchemaError(f"{source}: {pointer(error[0])}: {error[1]}")


def pointer(path: list) -> str:
    """A JSON pointer, ``/lines/3/text``."""
    return "/" + "/".join(str(p) for p in path)


def load_json(path: Path, schema_name: str) -> dict:
    """Read and validate a JSON user file."""
    def unique_keys(pairs: list[tuple[str, object]]) -> dict:
        document = dict(pairs)
        if len(document) < len(pairs):  # json would silently keep the last one
            seen: set[str] = set()
            duplicate = next(k for k, _ in pairs if k in seen or seen.add(k))
            raise SchemaError(f"{path}: key '{duplicate}' appears twice in one object; keep one")
        return document

    try:
        text = Path(path).read_text(encoding="utf-8")
        document = json.loads(text, object_pairs_hook=unique_keys)
    except FileNotFoundError:
        raise SchemaError(f"{path}: file not found") from None
    except json.JSONDecodeError as error:
        raise SchemaError(f"{path}: line {error.lineno} column {error.colno}: invalid JSON ({error.msg})") from None
    if (schema_name, text) not in _VALID:  # a batch loads the same presets for every line: validate each text once
        validate(document, schema_name, path)
        _VALID.add((schema_name, text))
    return document


_VALID: set[tuple[str, str]] = set()


def load_json_once(path: Path, schema_name: str):
    """``load_json`` read again only when the file changes (another size, mtime or inode): the shipped styles and
    phoneme maps every line of a bake loads cost a read, a parse and a stat each time otherwise. The document
    is shared, so it is frozen (mappings read-only, lists as tuples); callers copy what they keep."""
    where = os.path.abspath(path)
    try:
        stat = os.stat(where)
    except OSError:  # load_json names the file and the reason
        return load_json(path, schema_name)
    stamp = (stat.st_size, stat.st_mtime_ns, stat.st_ino)
    key = (where, schema_name)
    held = _DOCUMENTS.get(key)
    if held is None or held[0] != stamp:  # one entry a file: a changed file replaces its old document
        held = _DOCUMENTS[key] = (stamp, _frozen(load_json(path, schema_name)))
    return held[1]


_DOCUMENTS: dict[tuple[str, str], tuple[tuple[int, int, int], object]] = {}


def _frozen(value):
    """A JSON document that cannot be changed in place: objects as read-only mappings, arrays as tuples."""
    if isinstance(value, dict):
        return MappingProxyType({k: _frozen(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    return value
