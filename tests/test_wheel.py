"""A real wheel carries schemas/ and templates/, and the installed package finds them."""
import subprocess
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_wheel_install_finds_schemas_and_templates(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path)],
                   check=True, capture_output=True)
    wheel = next(tmp_path.glob("assetgen-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "assetgen/_data/schemas/viseme_binding.schema.json" in names
    assert "assetgen/_data/templates/visemes/oculus.json" in names
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    probe = ("import assetgen, assetgen.resources as r, assetgen.head.binding as b; "
             "print(assetgen.__file__); print(r.data_dir('templates')); print(sorted(x.name for x in b.shipped_bindings()))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=tmp_path,
                         env={"PYTHONPATH": str(target), "PATH": ""}).stdout.splitlines()
    assert out[0].startswith(str(target)) and out[1].startswith(str(target / "assetgen" / "_data"))
    assert out[2] == "['arkit', 'character_creator', 'oculus', 'rocketbox', 'sample_head', 'vrm', 'vroid']"


def test_an_installed_wheel_finds_the_khronos_validator(tmp_path):
    """No checkout beside the package: the validator script ships in the wheel and finds gltf-validator in
    $ASSETGEN_NODE_MODULES (or npm's global root); without it, validate says so instead of passing."""
    import os
    import shutil

    from test_validate import need_js_package

    node = need_js_package("gltf-validator")
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path)],
                   check=True, capture_output=True)
    wheel = next(tmp_path.glob("assetgen-*.whl"))
    assert "assetgen/validate/validate_gltf.mjs" in zipfile.ZipFile(wheel).namelist()
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    glb = shutil.copy(REPO / "sample_heads" / "mara.glb", tmp_path / "mara.glb")
    path = os.path.dirname(node)  # node (and npm, whose global root holds no gltf-validator here)
    base = {"PYTHONPATH": str(target), "PATH": path, "HOME": str(tmp_path)}
    run = lambda env: subprocess.run([sys.executable, "-m", "assetgen", "validate", str(glb), "--json"],  # noqa: E731
                                     capture_output=True, text=True, cwd=tmp_path, env=env)
    found = run({**base, "ASSETGEN_NODE_MODULES": str(REPO / "tests" / "js" / "node_modules")})
    assert found.returncode == 0 and "KHRONOS_VALIDATOR_UNAVAILABLE" not in found.stdout, found.stdout + found.stderr
    missing = run(base)
    assert "KHRONOS_VALIDATOR_UNAVAILABLE" in missing.stdout
