"""The real consumers' validators: Khronos glTF validator (node) and pxr.UsdValidation."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from pxr import Usd, UsdValidation

JS = Path(__file__).resolve().parent / "js"


def khronos_report(path: Path) -> dict:
    """The validator's JSON report; skipped outside CI when node or the npm package is missing."""
    node = shutil.which("node")
    if node is None or not (JS / "node_modules" / "gltf-validator").is_dir():
        if os.environ.get("CI"):
            pytest.fail("CI must install node and tests/js (npm ci --prefix tests/js)")
        pytest.skip("Khronos glTF validator not installed (npm ci --prefix tests/js)")
    script = Path(__file__).resolve().parent.parent / "assetgen" / "validate" / "validate_gltf.mjs"
    out = subprocess.run([node, str(script), str(path)], capture_output=True, text=True, check=True,
                         env={**os.environ, "ASSETGEN_NODE_MODULES": str(JS / "node_modules")})
    return json.loads(out.stdout)


def assert_valid_gltf(path: Path) -> dict:
    report = khronos_report(path)
    problems = [m for m in report["issues"]["messages"] if m["severity"] <= 1]  # errors and warnings
    assert not problems, json.dumps(problems, indent=1)
    return report


def usd_errors(path: Path) -> list[str]:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors]
