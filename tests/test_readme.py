"""The README's library example runs as written."""
import os
import re

from conftest import REPO


def test_readme_library_example_runs(tmp_path, monkeypatch):
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## Library"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    os.symlink(REPO / "sample_heads", tmp_path / "sample_heads")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md (Library)", "exec"), {})
    assert (tmp_path / "mara.basis.npz").is_file() and (tmp_path / "out" / "lib" / "hola.glb").is_file()
