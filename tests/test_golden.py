"""Golden files: one short line's ``.usda`` and ``.gltf`` JSON compared with tests/golden/, so that a change to
what the writers write shows as a readable diff. Numbers are compared to 6 significant digits and to the
micro (a weight a millionth from zero is the solver's, not the format's), paths and the version masked."""
import difflib
import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

from assetgen import __version__

GOLDEN = Path(__file__).resolve().parent / "golden"
_spec = importlib.util.spec_from_file_location("golden_regenerate", GOLDEN / "regenerate.py")
regenerate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(regenerate)

FLOAT = re.compile(r"(?<![\w.])-?(?:(?:\d+\.\d*|\.\d+)(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+)(?![\w.])")  # integers stay as written


def number(x: float) -> str:
    """6 significant digits, none below 1e-6; -0 is 0."""
    text = f"{round(x, 6):.6g}"
    return "0" if text == "-0" else text


def masked(text: str, out_dir: Path) -> str:
    """The export's folder, the checkout and the version are not the format."""
    for folder, name in ((out_dir, "<out>"), (regenerate.REPO, "<repo>")):
        text = text.replace(str(folder), name)
    return text.replace(f"assetgen {__version__}", "assetgen <version>")


def normal_usda(text: str, out_dir: Path) -> str:
    return FLOAT.sub(lambda m: number(float(m[0])), masked(text, out_dir))


def normal_gltf(text: str, out_dir: Path) -> str:
    def walk(value):
        if isinstance(value, float):
            return number(value)
        if isinstance(value, list):
            return [walk(v) for v in value]
        if isinstance(value, dict):
            return {k: walk(v) for k, v in value.items()}
        return value

    return json.dumps(walk(json.loads(masked(text, out_dir))), indent=1, ensure_ascii=False) + "\n"


NORMAL = {".usda": normal_usda, ".gltf": normal_gltf}


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Path, dict[str, Path]]:
    out = tmp_path_factory.mktemp("golden")
    return out, regenerate.export(out)


@pytest.mark.parametrize("name", regenerate.FILES)
def test_the_writers_write_the_golden_files(exported, name):
    out, files = exported
    normal = NORMAL[Path(name).suffix]
    expected = normal((GOLDEN / name).read_text(encoding="utf-8"), out)
    got = normal(files[name].read_text(encoding="utf-8"), out)
    if got != expected:
        diff = list(difflib.unified_diff(expected.splitlines(), got.splitlines(), f"tests/golden/{name}", f"exported {name}",
                                         lineterm="", n=2))
        shown = "\n".join(diff[:80]) + (f"\n... {len(diff) - 80} more diff lines" if len(diff) > 80 else "")
        pytest.fail(f"{name} differs from its golden file (normalised; + is what export writes now):\n{shown}\n\n"
                    f"If the change is meant, regenerate the golden files and review them with git diff:\n"
                    f"    {Path(sys.executable).name} tests/golden/regenerate.py", pytrace=False)


def test_normalising_keeps_what_matters():
    assert normal_usda("float w = 0.12345678\nint[] i = [1, 2]\n1: [2.5e-9, -0.0000001, 1e3]", Path("/x")) == \
        "float w = 0.123457\nint[] i = [1, 2]\n1: [0, 0, 1000]"
    assert normal_usda("@./hola.head.usdc@ </Head/Skel/Anim>", Path("/x")) == "@./hola.head.usdc@ </Head/Skel/Anim>"
    assert normal_gltf('{"uri": "/x/hola.bin", "min": [-0.083903968334198, 3], "generator": "assetgen %s"}' % __version__, Path("/x")) == \
        '{\n "uri": "<out>/hola.bin",\n "min": [\n  "-0.083904",\n  3\n ],\n "generator": "assetgen <version>"\n}\n'
