"""An installed wheel writes the review page whole: its scripts, the vendored three.js and its licence, and the
marks' schema travel in the package."""
import json
import subprocess
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_an_installed_wheel_writes_the_review_page_with_three_js(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path)],
                   check=True, capture_output=True)
    wheel = next(tmp_path.glob("assetgen-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in ("assetgen/review/page.html", "assetgen/review/static/player.js", "assetgen/review/static/three/LICENSE",
                 "assetgen/review/static/three/build/three.module.js", "assetgen/review/static/three/build/three.core.js",
                 "assetgen/review/static/three/examples/jsm/loaders/GLTFLoader.js",
                 "assetgen/review/static/three/examples/jsm/libs/meshopt_decoder.module.js",
                 "assetgen/_data/schemas/review.schema.json"):
        assert name in names, name
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    bake = tmp_path / "bake"
    (bake / "lines" / "a").mkdir(parents=True)
    (bake / "manifest.json").write_text(json.dumps({"lines": [{"id": "a", "status": "baked", "hash": "h", "outputs": {},
                                                                "duration": 1.0, "error": None}], "summary": {}}))
    (bake / "lines" / "a" / "a.report.json").write_text(json.dumps({"id": "a", "text": "Hola.", "fps": 60}))
    (bake / "review.json").write_text(json.dumps({"schema_version": 1, "marks": {"a": {"status": "approved", "note": "", "hash": "h"}}}))
    probe = ("import sys, assetgen.review as r; page = r.write_review(sys.argv[1]); print(r.__file__); print(page.path)")
    out = subprocess.run([sys.executable, "-c", probe, str(bake)], capture_output=True, text=True, check=True, cwd=tmp_path,
                         env={"PYTHONPATH": str(target), "PATH": ""}).stdout.splitlines()
    assert out[0].startswith(str(target)) and out[1] == str(bake / "review" / "index.html")
    assert (bake / "review" / "static" / "three" / "build" / "three.module.js").stat().st_size > 100_000
    assert '"approved"' in (bake / "review" / "index.html").read_text()
