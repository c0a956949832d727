"""Loc tables as scripts (assetgen.batch.table): spreadsheets' CSV and TSV baked row by row."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from conftest import REPO

from assetgen.batch import BakeOptions, bake
from assetgen.errors import SchemaError
from assetgen.sample.text import sentences

HEAD = REPO / "sample_heads" / "mara.glb"
GLB = BakeOptions(formats=("glb",))


def _cell(text: str, delimiter: str = ",") -> str:
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in f'{delimiter}"\n\r') else text


def _table(folder, rows, header=("Line ID", "Speaker", "Text", "Notes"), name="loc.csv", bom=True, delimiter=","):
    """A table as a spreadsheet exports it: a BOM, CRLF line ends, cells quoted where they must be."""
    folder.mkdir(exist_ok=True)
    body = "\r\n".join(delimiter.join(_cell(c, delimiter) for c in row) for row in [header, *rows]) + "\r\n"
    path = folder / name
    path.write_bytes(("\ufeff" if bom else "").encode() + body.encode("utf-8"))
    return path


def _heads_yaml(folder, extra=""):
    shutil.copy(HEAD, folder / "mara.glb")
    (folder / "loc.yaml").write_text("heads: {mara: mara.glb}\n" + extra, encoding="utf-8")


def test_a_spreadsheets_50_rows_bake_49_lines_and_the_bad_row_fails_alone(tmp_path):
    bank = list(sentences())
    rows = [(f"vo_{k:03d}", "mara", bank[k % len(bank)] + (", ¿verdad?" if k % 7 == 0 else ""), f"note, {k}") for k in range(50)]
    rows[3] = ("vo_003", "mara", 'Dijo: "ven"\ny se fue, sin más.', "quoted quote and a newline")
    rows[17] = ("vo_017", "mara", "Esta fila está mal.", "bad rate below")
    header = ("Line ID", "Speaker", "Text", "Notes", "Rate")
    rows = [(*r, "fast" if k == 17 else ("1.2" if k % 10 == 0 else "")) for k, r in enumerate(rows)]
    table = _table(tmp_path / "vo", rows, header)
    _heads_yaml(tmp_path / "vo")
    manifest = bake(table, tmp_path / "out", GLB)
    assert manifest["run"]["baked"] == 49 and manifest["run"]["failed"] == 1 and manifest["run"]["total"] == 50
    failed = [e for e in manifest["lines"] if e["status"] == "failed"]
    assert [e["id"] for e in failed] == ["vo_017"]
    assert "loc.csv: row 19, column 'Rate' ('fast'): not a number" in failed[0]["error"]
    baked = {e["id"]: e for e in manifest["lines"]}
    assert (tmp_path / "out" / baked["vo_003"]["outputs"]["glb"]["path"]).is_file()
    (report_path,) = (tmp_path / "out").rglob("vo_003.report.json")
    report = json.loads(report_path.read_text())
    assert report["text"] == 'Dijo: "ven"\ny se fue, sin más.'
    # a changed row re-bakes alone
    rows[5] = (rows[5][0], "mara", "Un texto nuevo para esta fila.", "", "")
    _table(tmp_path / "vo", rows, header)
    again = bake(table, tmp_path / "out", GLB)
    assert again["run"]["baked"] == 1 and again["run"]["skipped"] == 48 and again["run"]["failed"] == 1


def test_other_headers_map_by_the_tables_yaml_or_the_command_line(tmp_path):
    rows = [("a1", "Hola, ¿cómo estás?", "mara"), ("a2", "Muy bien, gracias.", "mara")]
    table = _table(tmp_path / "t", rows, header=("StringKey", "English", "Who"), bom=False)
    _heads_yaml(tmp_path / "t", "columns: {id: StringKey, text: English, speaker: Who}\n")
    assert bake(table, tmp_path / "out", GLB)["run"]["baked"] == 2
    (tmp_path / "t" / "loc.yaml").write_text("heads: {mara: mara.glb}\n", encoding="utf-8")
    options = BakeOptions(formats=("glb",), columns=(("id", "StringKey"), ("text", "English"), ("speaker", "Who")))
    assert bake(table, tmp_path / "out2", options)["run"]["baked"] == 2


def test_a_tsv_with_heads_from_the_command_line_and_a_semicolon_csv(tmp_path):
    rows = [("b1", "mara", "Buenos días"), ("b2", "mara", "Hasta luego")]
    tsv = _table(tmp_path / "tsv", rows, header=("id", "speaker", "text"), name="lines.tsv", delimiter="\t")
    options = BakeOptions(formats=("glb",), heads=(("mara", str(HEAD)),))
    assert bake(tsv, tmp_path / "out", options)["run"]["baked"] == 2
    semi = _table(tmp_path / "semi", [("c1", "mara", "Hola; adiós", "1,5")], header=("id", "speaker", "text", "rate"), delimiter=";")
    manifest = bake(semi, tmp_path / "out2", options)
    assert manifest["run"]["baked"] == 1


def test_a_script_names_its_table(tmp_path):
    folder = tmp_path / "s"
    _table(folder, [("d1", "mara", "Una línea de la tabla.")], header=("id", "speaker", "text"))
    shutil.copy(HEAD, folder / "mara.glb")
    script = folder / "scene.yaml"
    script.write_text("schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {formats: [glb]}\nlines: loc.csv\n", encoding="utf-8")
    manifest = bake(script, tmp_path / "out")
    assert manifest["run"]["baked"] == 1 and manifest["lines"][0]["id"] == "d1"


def test_a_table_without_an_id_column_or_heads_says_what_to_do(tmp_path):
    table = _table(tmp_path / "x", [("mara", "Hola")], header=("speaker", "text"))
    _heads_yaml(tmp_path / "x")
    with pytest.raises(SchemaError, match=r"loc.csv: no id column \(headers: speaker, text\); .*--column id=HEADER"):
        bake(table, tmp_path / "out")
    lonely = _table(tmp_path / "y", [("e1", "mara", "Hola")], header=("id", "speaker", "text"))
    with pytest.raises(SchemaError, match=r"no heads for the table; pass --head NAME=PATH, or write loc.yaml"):
        bake(lonely, tmp_path / "out")
    (tmp_path / "y" / "bad.csv").write_bytes("id,text\r\ne1,café\r\n".encode("cp1252"))  # Excel's plain "CSV"
    with pytest.raises(SchemaError, match=r"bad.csv: line 2, byte 15 \(0xE9\) is not UTF-8: .*Windows-1252.*save it as \"CSV UTF-8\""):
        bake(tmp_path / "y" / "bad.csv", tmp_path / "out", BakeOptions(heads=(("mara", str(HEAD)),)))


def test_excels_unicode_text_and_a_tab_separated_csv_bake(tmp_path):
    """Excel's "Unicode Text" export: a .txt in UTF-16 with its BOM, tab-separated, CRLF; and a .csv whose cells are
    cut by tabs."""
    folder = tmp_path / "u"
    folder.mkdir()
    rows = [("u1", "mara", "¿Cómo estás, señora?", "a comma, kept"), ("u2", "mara", "Mañana, en el café.", "")]
    body = "\r\n".join("\t".join(row) for row in [("Line ID", "Speaker", "Text", "Notes"), *rows]) + "\r\n"
    (folder / "loc.txt").write_bytes(body.encode("utf-16"))  # Python's utf-16: the BOM, then little-endian
    (folder / "tabs.csv").write_bytes(body.encode("utf-8"))
    options = BakeOptions(formats=("glb",), heads=(("mara", str(HEAD)),))
    for name in ("loc.txt", "tabs.csv"):
        manifest = bake(folder / name, tmp_path / name, options)
        assert manifest["run"]["baked"] == 2, manifest
        (report,) = (tmp_path / name).rglob("u1.report.json")
        assert json.loads(report.read_text())["text"] == "¿Cómo estás, señora?"


def _failures(folder, rows, header, out) -> tuple[dict, dict[str, str]]:
    """A table of ``rows`` beside loc.yaml, baked: the run's counts, and each failed line's error by its id."""
    table = _table(folder, rows, header=header)
    _heads_yaml(folder)
    manifest = bake(table, out, GLB)
    return manifest["run"], {e["id"]: e["error"] for e in manifest["lines"] if e["status"] == "failed"}


def test_a_row_with_an_unknown_speaker_or_a_duplicate_id_fails_alone(tmp_path):
    rows = [("f1", "mara", "Hola"), ("f1", "mara", "Otra vez"), ("f2", "nadie", "¿Quién?"), ("f3", "mara", "Adiós")]
    run, errors = _failures(tmp_path / "z", rows, ("id", "speaker", "text"), tmp_path / "out")
    assert run["baked"] == 2 and run["failed"] == 2
    assert "row 3, column 'id': 'f1' is already used by row 2" in " ".join(errors.values())
    assert "row 4, column 'speaker': head/speaker 'nadie' is not one of the heads (mara)" in errors["f2"]


def test_a_row_with_an_empty_id_or_text_cell_fails_alone_naming_its_column(tmp_path):
    rows = [("g1", "mara", "Hola"), ("g2", "mara", "  "), ("", "mara", "¿Y yo?"), ("g4", "mara", "Adiós")]
    run, errors = _failures(tmp_path / "e", rows, ("String ID", "Character", "Source Text"), tmp_path / "out")
    assert run["baked"] == 2 and run["failed"] == 2
    assert errors["g2"].endswith("loc.csv: row 3 (id g2), column 'Source Text': empty; write the line's text")
    assert errors["row-4"].endswith("loc.csv: row 4, column 'String ID': empty; give the row an id (letters, digits, _ . -)")


def test_rows_that_passed_the_schema_are_not_validated_again(tmp_path, monkeypatch):
    """As a script's lines: a table's rows are validated once per output folder; a re-bake validates the edited row
    and the one the schema rejected (rate 50: at most 10), which fails again, alone."""
    from assetgen import resources

    validated = []  # the rows each validation saw
    real = resources.first_error
    monkeypatch.setattr(resources, "first_error", lambda document, name: validated.append(len(document["lines"])) or real(document, name))
    header = ("Line ID", "Speaker", "Text", "Rate")
    rows = [(f"vo_{k}", "mara", text, "50" if k == 2 else "") for k, text in enumerate(["Hola.", "Buenos días.", "¿Qué tal?", "Adiós."])]
    table = _table(tmp_path / "vo", rows, header)
    _heads_yaml(tmp_path / "vo")
    first = bake(table, tmp_path / "out", GLB)
    assert first["run"]["baked"] == 3 and [e["id"] for e in first["lines"] if e["status"] == "failed"] == ["vo_2"]
    assert validated == [0, 4, 3]  # the heads and defaults; the rows; the rows but the rejected one
    validated.clear()
    rows[1] = ("vo_1", "mara", "Buenas noches.", "")
    _table(tmp_path / "vo", rows, header)
    again = bake(table, tmp_path / "out", GLB)
    assert validated == [0, 2, 1] and again["run"]["baked"] == 1 and again["run"]["failed"] == 1
    assert "row 4, column 'Rate'" in next(e["error"] for e in again["lines"] if e["id"] == "vo_2")


def test_ids_that_name_the_same_files_on_windows_or_macos_and_bad_ids_fail_alone_in_words(tmp_path):
    """Ids name files: two that differ only in case are one folder where case is not told apart (Windows, macOS), and
    CON or aux.1 cannot be a file on Windows. A bad id says what an id may hold, not the schema's pattern."""
    rows = [("VO_001", "mara", "Hola."), ("vo_001", "mara", "Hola otra vez."), ("CON", "mara", "Buenos días."),
            ("aux.1", "mara", "Adiós."), ("vo 002", "mara", "Hasta luego."), ("vo_003", "mara", "Hasta mañana."),
            ("vo_004.", "mara", "Nos vemos.")]
    run, errors = _failures(tmp_path / "ids", rows, ("id", "speaker", "text"), tmp_path / "out")
    assert run["baked"] == 2  # VO_001 and vo_003
    assert errors["vo_001"].endswith("row 3, column 'id': 'vo_001' is already used by row 2 as 'VO_001' (the same files "
                                     "where case is not told apart); ids must be unique")
    assert "'CON' names a device on Windows" in errors["CON"] and "'aux.1' names a device on Windows" in errors["aux.1"]
    assert errors["vo 002"].endswith("'vo 002' is not an id: it names the line's files, so it holds ASCII letters, digits, "
                                     "'_', '.' and '-' only, and starts with a letter, a digit or '_' (e.g. vo_001)")
    assert "'vo_004.' ends in '.', which Windows drops from a file name" in errors["vo_004."]
    scenes = [("s1", "mara", "Hola.", "Cap1"), ("s2", "mara", "Hola.", "cap1"), ("s3", "mara", "Hola.", "Cap1")]
    run, errors = _failures(tmp_path / "scenes", scenes, ("id", "speaker", "text", "scene"), tmp_path / "out2")
    assert run["baked"] == 2 and list(errors) == ["s2"]
    assert errors["s2"].endswith("row 3, column 'scene': 'cap1' and 'Cap1' are one folder where case is not told apart "
                                 "(Windows, macOS); spell the scene alike")
    with pytest.raises(SchemaError, match=r"/heads: 'Mara' and 'mara' name the same files where case is not told apart"):
        bake(_table(tmp_path / "heads", [("h1", "mara", "Hola.")], header=("id", "speaker", "text")), tmp_path / "out3",
             BakeOptions(heads=(("mara", str(HEAD)), ("Mara", str(HEAD)))))
    assert "does not match" not in " ".join(errors.values())


def _workbook(path, sheets: dict[str, list[list]]):
    import openpyxl

    book = openpyxl.Workbook()
    book.remove(book.active)
    for name, rows in sheets.items():
        sheet = book.create_sheet(name)
        for row in rows:
            sheet.append(row)
    book.save(path)
    return path


def test_an_excel_workbook_bakes_its_named_sheet_row_by_row(tmp_path):
    """A loc workbook as studios keep it: a notes sheet first, the lines on another below an empty row, a numeric id,
    a rate typed as a number, a cell with a quote and a newline, one bad row; the sheet named in its YAML."""
    folder = tmp_path / "book"
    folder.mkdir()
    lines = [[], ["Line ID", "Speaker", "Text", "Rate", "Notes"], [1001, "mara", "Buenos días, ¿cómo estás?", 1.2, "id typed as a number"],
             ["vo_002", "mara", 'Dijo: "ven"\ny se fue.', None, None], ["vo_003", "mara", "Esta fila está mal.", "rápido", None],
             [None, None, None, None, None]]
    book = _workbook(folder / "loc.xlsx", {"Notas": [["las líneas están en la hoja Español"]], "Español": lines})
    _heads_yaml(folder, "sheet: Español\n")
    manifest = bake(book, tmp_path / "out", GLB)
    assert manifest["run"]["baked"] == 2 and manifest["run"]["failed"] == 1
    errors = {e["id"]: e["error"] for e in manifest["lines"] if e["status"] == "failed"}
    assert errors["vo_003"].endswith("loc.xlsx: row 5, column 'Rate' ('rápido'): not a number; write a speaking rate such as "
                                     "1.2 (1 = as written)")  # the row as Excel numbers it
    (report,) = (tmp_path / "out").rglob("1001.report.json")
    assert json.loads(report.read_text())["rate"] == 1.2
    (report,) = (tmp_path / "out").rglob("vo_002.report.json")
    assert json.loads(report.read_text())["text"] == 'Dijo: "ven"\ny se fue.'
    lines[3][2] = "Otro texto para esta fila."  # one cell edited: that row bakes again, alone
    _workbook(book, {"Notas": [["las líneas están en la hoja Español"]], "Español": lines})
    again = bake(book, tmp_path / "out", GLB)
    assert again["run"]["baked"] == 1 and again["run"]["skipped"] == 1
    from assetgen.batch.audit import audit

    (tmp_path / "takes").mkdir()  # the audit reads the same sheet, named in the same YAML
    checks, _ = audit(book, tmp_path / "takes")
    assert [(c.id, c.row, c.status) for c in checks] == [("1001", 3, "missing"), ("vo_002", 4, "missing"), ("vo_003", 5, "unreadable")]
    (folder / "loc.yaml").write_text("heads: {mara: mara.glb}\nsheet: Spanish\n", encoding="utf-8")
    with pytest.raises(SchemaError, match=r"loc.xlsx: no sheet 'Spanish' \(it has 'Notas', 'Español'\); name one of them"):
        bake(book, tmp_path / "out", GLB)
    (folder / "broken.xlsx").write_bytes(book.read_bytes()[:3000])
    with pytest.raises(SchemaError, match=r"broken.xlsx: cannot read the workbook \(.*\); save it again from the spreadsheet"):
        bake(folder / "broken.xlsx", tmp_path / "out2", BakeOptions(heads=(("mara", str(HEAD)),)))


def test_a_workbook_that_is_not_read_is_refused_saying_how_to_save_it(tmp_path):
    book = tmp_path / "loc.ods"
    book.write_bytes(b"PK\x03\x04 a workbook")
    with pytest.raises(SchemaError, match=r'loc.ods: this workbook format is not read; save it as .xlsx, or the sheet as "CSV UTF-8"'):
        bake(book, tmp_path / "out", BakeOptions(heads=(("mara", str(HEAD)),)))


def test_takes_named_as_windows_names_them_are_found_and_a_drive_path_says_what_to_do(tmp_path):
    """A sheet made on Windows names its takes with backslashes (takes\\vo_001.wav): found on any system. A path on a
    Windows drive (C:\\VO\\...) cannot be: its row says so and the others bake."""
    import soundfile

    folder = tmp_path / "win"
    (folder / "takes").mkdir(parents=True)
    t = np.arange(24000) / 16000
    soundfile.write(str(folder / "takes" / "vo_001.wav"), 0.3 * np.sin(2 * np.pi * 180 * t) * (t > 0.2) * (t < 1.3), 16000)
    rows = [("vo_001", "mara", "Hola.", "takes\\vo_001.wav"), ("vo_002", "mara", "Hola.", "C:\\VO\\vo_002.wav")]
    run, errors = _failures(folder, rows, ("id", "speaker", "text", "audio"), tmp_path / "out")
    assert run["baked"] == 1 and list(errors) == ["vo_002"]
    assert errors["vo_002"].endswith("row 3, column 'audio': audio C:/VO/vo_002.wav is a Windows path; name it relative to "
                                     "the script's folder (e.g. takes/vo_001.wav), which every machine reads")
    (report,) = (tmp_path / "out").rglob("vo_001.report.json")
    assert json.loads(report.read_text())["audio_source"].startswith("vo_001.wav")
