"""Localization string tables as dialogue scripts: a CSV or TSV with one row per line, read as spreadsheets
export them (UTF-8 with or without a BOM, UTF-16 with its BOM as Excel's "Unicode Text" .txt, quoted commas and
newlines, CRLF, commas, semicolons or tabs between the cells).

Columns are found by header name, in any order and case (spaces, ``-`` and ``_`` ignored): ``COLUMNS`` lists
the names each field answers to. Other headers are mapped by a ``columns:`` entry in the table's side file
(``TABLE.yaml`` or ``heads.yaml`` beside it: ``heads:``, and optionally ``defaults:`` and ``columns:``) or by
``--column FIELD=HEADER``; headers that map to nothing (notes, context, character limits) are kept out of the
bake. Heads come from that side file or ``--head NAME=PATH``.

A row that cannot be a line (no id, a rate that is no number, a schema error) fails alone, named by its row as
the spreadsheet numbers it (the header is row 1) and its column; the other rows bake.
"""
from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import SchemaError

if TYPE_CHECKING:
    from .hashing import Digests

TABLE_SUFFIXES = (".csv", ".tsv", ".txt", ".xlsx", ".xlsm")  # .txt: Excel's "Unicode Text" and "Text (Tab delimited)"
WORKBOOK_SUFFIXES = (".xlsx", ".xlsm")  # read with openpyxl: a sheet's cells as the values Excel last saved
UNREAD_WORKBOOKS = (".xls", ".ods", ".numbers")  # refused, saying how to save them
# our field → the headers that mean it (normalised: lower case, no spaces, "-" or "_")
COLUMNS = {
    "id": ("id", "lineid", "line", "key", "stringid", "voiceid", "void", "dialogueid", "name"),
    "speaker": ("speaker", "head", "character", "actor", "voice"),
    "text": ("text", "dialogue", "string", "sourcetext", "line text", "linetext", "subtitle"),
    "audio": ("audio", "audiofile", "wav", "file", "filename", "vofile", "take", "recording"),
    "timing": ("timing", "timingfile", "textgrid", "phonemes"),
    "style": ("style", "delivery"),
    "rate": ("rate", "speed", "tempo"),
    "language": ("language", "lang", "locale"),
    "intensity": ("intensity",),
    "lag_ms": ("lagms", "lag"),
    "seal": ("seal",),
    "gestures": ("gestures",),
    "emotion": ("emotion", "mood"),
    "pins": ("pins", "pinsfile"),
    "edits": ("edits", "editsfile"),
    "scene": ("scene", "chapter", "level", "mission", "quest"),
}
NUMBERS = {"rate": "a speaking rate such as 1.2 (1 = as written)", "intensity": "a number from 0 to 2 (1 = as solved)",
           "lag_ms": "milliseconds such as 40 (the animation leads the audio by that)"}
BOOLEANS = {"seal", "gestures"}
TRUE, FALSE = {"true", "yes", "y", "1", "on", "x"}, {"false", "no", "n", "0", "off"}
MAX_TABLE_BYTES = 64 * 2**20


@dataclass(frozen=True)
class Row:
    """One data row: its number as the spreadsheet shows it, the line it makes, and which header gave each field."""

    number: int
    line: dict
    headers: dict[str, str]  # field → header
    problem: str = ""  # why it cannot bake ("" when it can)


def is_table(path: Path) -> bool:
    return Path(path).suffix.lower() in TABLE_SUFFIXES


def _normal(header: str) -> str:
    return re.sub(r"[\s_\-]+", "", header.strip().lower())


def read_rows(path: Path, columns: dict[str, str] | None = None, sheet: str | None = None) -> list[Row]:
    """The table's rows as lines (fields as the script format has them), each with its problem if any. ``sheet``:
    a workbook's sheet (else its first).

    Raises
    ------
    SchemaError
        ``TABLE: ...`` when the file cannot be read, has no header, or lacks an id or a text column.
    """
    path = Path(path)
    if path.suffix.lower() in WORKBOOK_SUFFIXES:
        return _rows_of(path, _workbook_records(path, sheet), columns)
    try:
        if path.stat().st_size > MAX_TABLE_BYTES:
            raise SchemaError(f"{path}: the table is over {MAX_TABLE_BYTES // 2**20} MB; split it into several")
        data = path.read_bytes()
        # spreadsheets write UTF-8 with a BOM or without; Excel's "Unicode Text" is UTF-16 with its BOM
        text = data.decode("utf-16") if data[:2] in (b"\xff\xfe", b"\xfe\xff") else data.decode("utf-8-sig")
    except OSError as error:
        raise SchemaError(f"{path}: cannot read the table ({error.strerror or error})") from None
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise SchemaError(f"{path}: line {line}, byte {error.start} (0x{data[error.start]:02X}) is not UTF-8: the sheet was saved in "
                          "another encoding (Excel's plain \"CSV\" is Windows-1252); save it as \"CSV UTF-8\" or \"Unicode Text\"") from None
    delimiter = "\t" if path.suffix.lower() in (".tsv", ".txt") else _delimiter(text)
    records = list(csv.reader(io.StringIO(text, newline=""), delimiter=delimiter))
    return _rows_of(path, list(enumerate(records, start=1)), columns)


def _rows_of(path: Path, records: list[tuple[int, list[str]]], columns: dict[str, str] | None) -> list[Row]:
    """The rows of (number as the spreadsheet shows it, cells) records: the first that holds a cell names the columns."""
    while records and not any(cell.strip() for cell in records[0][1]):
        records.pop(0)
    if not records:
        raise SchemaError(f"{path}: the table is empty; its first row names the columns (id, speaker, text, audio, ...)")
    header = records[0][1]
    field_of = _fields(header, columns or {}, path)
    rows = []
    for k, record in records[1:]:
        if not any(cell.strip() for cell in record):
            continue  # spreadsheets end with empty rows
        rows.append(_row(k, record, header, field_of))
    return rows


def _workbook_records(path: Path, sheet: str | None) -> list[tuple[int, list[str]]]:
    """A workbook's sheet as (row number, cells as text) records: a number as Excel shows it in General format
    (1.2, 3), a formula as the value Excel saved with it, an empty cell as ''."""
    try:
        import openpyxl
    except ImportError:  # a dependency: only a broken install lacks it
        raise SchemaError(f"{path}: reading a workbook needs openpyxl (pip install openpyxl); or save the sheet as "
                          "\"CSV UTF-8\" and bake that") from None
    import zipfile

    try:
        book = openpyxl.load_workbook(path, read_only=True, data_only=True)
    except (OSError, zipfile.BadZipFile, KeyError, ValueError) as error:
        raise SchemaError(f"{path}: cannot read the workbook ({' '.join(str(error).split())[:200]}); save it again from "
                          "the spreadsheet, or as \"CSV UTF-8\"") from None
    try:
        if sheet is not None and sheet not in book.sheetnames:
            raise SchemaError(f"{path}: no sheet '{sheet}' (it has {', '.join(repr(n) for n in book.sheetnames)}); name one "
                              "of them in sheet: of the table's YAML")
        cells = book[sheet] if sheet is not None else book.worksheets[0]
        # from row 1, whatever the sheet's stated dimension: empty rows come as empty tuples, so the numbers hold
        return [(number, [_cell_text(value) for value in values])
                for number, values in enumerate(cells.iter_rows(min_row=1, values_only=True), start=1)]
    finally:
        book.close()


def _cell_text(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return repr(int(value)) if value.is_integer() else repr(value)
    return str(value)


def _delimiter(text: str) -> str:
    """What the header row is cut by most: a comma, a semicolon (what spreadsheets write where the comma is the
    decimal mark) or a tab (a TSV saved as .csv)."""
    first = text.split("\n", 1)[0]
    return max(",;\t", key=first.count) if any(c in first for c in ";\t") else ","


def _fields(header: list[str], columns: dict[str, str], path: Path) -> dict[int, str]:
    """Column index → our field, by the column map first, then by the usual names."""
    by_name = {_normal(h): k for k, h in enumerate(header)}
    out: dict[int, str] = {}
    for field, name in columns.items():
        if field not in COLUMNS:
            raise SchemaError(f"{path}: the column map names '{field}'; a line's fields are {', '.join(COLUMNS)}")
        if _normal(name) not in by_name:
            raise SchemaError(f"{path}: the column map's {field}: '{name}' is not a header of the table "
                              f"(its headers: {', '.join(h for h in header if h.strip())})")
        out[by_name[_normal(name)]] = field
    for field, names in COLUMNS.items():
        if field in out.values():
            continue
        found = next((by_name[_normal(n)] for n in names if _normal(n) in by_name and by_name[_normal(n)] not in out), None)
        if found is not None:
            out[found] = field
    for needed in ("id", "text"):
        if needed not in out.values():
            raise SchemaError(f"{path}: no {needed} column (headers: {', '.join(h for h in header if h.strip())}); name one "
                              f"'{needed}', or map yours: --column {needed}=HEADER (or columns: in the table's YAML)")
    return out


def _row(number: int, record: list[str], header: list[str], field_of: dict[int, str]) -> Row:
    line: dict = {}
    headers: dict[str, str] = {}
    for k, field in field_of.items():
        cell = record[k].strip() if k < len(record) else ""
        if not cell:
            continue
        headers[field] = header[k].strip()
        try:
            line[field] = _value(field, cell)
        except ValueError as error:
            return Row(number, line, headers, f"row {number}, column '{header[k].strip()}' ({cell[:40]!r}): {error}")
    column = {field: header[k].strip() for k, field in field_of.items()}  # the sheet's own names, for the messages
    if "id" not in line:
        return Row(number, line, headers, f"row {number}, column '{column['id']}': empty; give the row an id (letters, digits, _ . -)")
    if "text" not in line:
        return Row(number, line, headers, f"row {number} (id {line['id']}), column '{column['text']}': empty; write the line's text")
    return Row(number, line, headers)


def _value(field: str, cell: str):
    if field in NUMBERS:
        try:
            return float(cell.replace(",", ".")) if cell.count(",") == 1 and "." not in cell else float(cell)
        except ValueError:
            raise ValueError(f"not a number; write {NUMBERS[field]}") from None
    if field in BOOLEANS:
        if cell.lower() in TRUE:
            return True
        if cell.lower() in FALSE:
            return False
        raise ValueError("write yes or no")
    if field == "emotion":  # "happy", "happy 0.6" or "happy:0.6"
        parts = re.split(r"[\s:=]+", cell, maxsplit=1)
        if len(parts) == 1:
            return {"name": parts[0]}
        try:
            return {"name": parts[0], "amount": float(parts[1])}
        except ValueError:
            raise ValueError("write an emotion as NAME or NAME AMOUNT, e.g. happy 0.6") from None
    if field in FILES:
        return portable_path(cell)
    return cell


FILES = {"audio", "timing", "pins", "edits"}


def portable_path(text: str) -> str:
    """A file named as Windows writes it (``takes\\vo_001.wav``, a sheet made there) with '/' between its parts, which
    every system reads; a name that holds a backslash itself is as rare as it is unportable."""
    return text.replace("\\", "/")


def side_file(path: Path) -> Path | None:
    """The YAML beside a table that names its heads: ``TABLE.yaml`` (or .yml), else ``heads.yaml``."""
    path = Path(path)
    for candidate in (path.with_suffix(".yaml"), path.with_suffix(".yml"), path.parent / "heads.yaml"):
        if candidate.is_file():
            return candidate
    return None


def table_script(path: Path, heads: dict[str, str] | None = None, columns: dict[str, str] | None = None,
                 script: dict | None = None, digests: "Digests | None" = None) -> tuple[dict, list[Row]]:
    """A loc table as a script document (a line per row; the heads and defaults of ``script``, the YAML script
    that names the table, else of the table's side file) and its rows; rows whose line breaks the script
    schema get that problem, named by row and column. ``heads``: --head NAME=PATH (they need no side file).
    ``digests``: an output folder's, whose rows that passed the schema before are not validated again."""
    from ..resources import first_error
    from .script import valid_line_keys

    path = Path(path)
    found = side_file(path) if script is None else None
    side = read_side(found) if found is not None else {key: script[key] for key in ("heads", "defaults") if key in script} if script else {}
    columns = {**side.get("columns", {}), **(columns or {})}
    rows = read_rows(path, columns, side.get("sheet"))
    given_heads = {**side.get("heads", {})}
    if not given_heads and not heads:
        raise SchemaError(f"{path}: no heads for the table; pass --head NAME=PATH, or write {path.with_suffix('.yaml').name} "
                          "beside it with heads: {NAME: head.glb}")
    document = {"schema_version": 1, "heads": given_heads or {name: str(p) for name, p in (heads or {}).items()},
                **({"defaults": side["defaults"]} if "defaults" in side else {}), "lines": [r.line for r in rows]}
    if error := first_error({**document, "lines": []}, "dialogue"):
        where = found if found is not None else path
        raise SchemaError(f"{where}: /{'/'.join(map(str, error[0]))}: {' '.join(error[1].split())[:300]}")
    keys = valid_line_keys([r.line for r in rows])
    known = set(digests.known.get("valid-lines", ())) if digests is not None else set()
    good = [k for k, r in enumerate(rows) if not r.problem and keys[k] not in known]
    while good:  # one validation for the rows together, again without each row the schema rejects
        error = first_error({**document, "lines": [rows[k].line for k in good]}, "dialogue")
        if not error:
            break
        where = error[0]
        k = good[where[1]]
        field = where[2] if len(where) > 2 else None
        row = rows[k]
        column = f", column '{row.headers.get(field, field)}'" if field else ""
        rows[k] = Row(row.number, row.line, row.headers,
                      f"row {row.number}{column}: {' '.join(error[1].split())[:300]}")
        good.remove(k)
    if digests is not None:  # saved with the bake's other digests
        digests.known["valid-lines"] = sorted({key for key, r in zip(keys, rows) if not r.problem})
    document["lines"] = [r.line for r in rows]
    return document, rows


def read_side(path: Path) -> dict:
    import yaml

    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise SchemaError(f"{path}: cannot read the table's YAML ({' '.join(str(error).split())[:200]})") from None
    if not isinstance(document, dict) or set(document) - {"heads", "defaults", "columns", "sheet"}:
        raise SchemaError(f"{path}: a table's YAML holds heads:, and optionally defaults:, columns: and a workbook's sheet:")
    if not isinstance(document.get("sheet", ""), str):
        raise SchemaError(f"{path}: sheet: names a sheet of the workbook, e.g. sheet: Spanish")
    if not isinstance(document.get("columns", {}), dict):
        raise SchemaError(f"{path}: columns: maps a field to a header, e.g. columns: {{id: LineID, text: English}}")
    return document
