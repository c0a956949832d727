"""The Khronos glTF validator, run under node: ``validate_gltf.mjs`` (shipped beside this module) with the
``gltf-validator`` npm package from ``node_modules()``; its messages become issues, its codes as it spells them.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

from ..errors import ValidationToolError
from .issues import Issue

VALIDATOR_ENV = "ASSETGEN_GLTF_VALIDATOR"
DEFAULT_VALIDATOR_SCRIPT = Path(__file__).resolve().with_name("validate_gltf.mjs")  # ships with the package
NODE_MODULES_ENV = "ASSETGEN_NODE_MODULES"  # a node_modules folder holding gltf-validator
VALIDATOR_TIMEOUT_S = 600
UNAVAILABLE = ("Khronos validator not available: install node and `npm install -g gltf-validator` (or set "
               f"{NODE_MODULES_ENV} to a node_modules folder holding it; in a checkout, npm ci --prefix tests/js)")

_SEVERITY = {0: "error", 1: "warning", 2: "info", 3: "info"}


def _resolve_script(validator_script: Path | str | None) -> tuple[Path, bool]:
    """The validator script and whether the caller chose it (a chosen script that is missing is an error)."""
    if validator_script is not None:
        return Path(validator_script), True
    if os.environ.get(VALIDATOR_ENV):
        return Path(os.environ[VALIDATOR_ENV]), True
    return DEFAULT_VALIDATOR_SCRIPT, False


_NPM_ROOT: list = []


def node_modules() -> Path | None:
    """The node_modules folder that holds gltf-validator: ``$ASSETGEN_NODE_MODULES``, a checkout's
    ``tests/js/node_modules``, or npm's global root (``npm install -g gltf-validator``); None if none does."""
    candidates = [Path(os.environ[NODE_MODULES_ENV])] if os.environ.get(NODE_MODULES_ENV) else []
    candidates.append(Path(__file__).resolve().parents[2] / "tests" / "js" / "node_modules")
    if not _NPM_ROOT:
        npm = shutil.which("npm")
        try:
            root = subprocess.run([npm, "root", "-g"], capture_output=True, text=True, timeout=30).stdout.strip() if npm else ""
        except (OSError, subprocess.TimeoutExpired):
            root = ""
        _NPM_ROOT.append(Path(root) if root else None)
    if _NPM_ROOT[0] is not None:
        candidates.append(_NPM_ROOT[0])
    return next((c for c in candidates if (c / "gltf-validator").is_dir()), None)


def run(path: Path, validator_script: Path | str | None) -> list[Issue]:
    """The Khronos validator's issues for ``path``; one warning issue when node or gltf-validator is missing."""
    script, chosen = _resolve_script(validator_script)
    if chosen and not script.is_file():
        raise ValidationToolError(f"glTF validator script {script} does not exist; fix the path (or unset {VALIDATOR_ENV})")
    node = shutil.which("node")
    modules = node_modules()
    if node is None or not script.is_file() or (not chosen and modules is None):
        return [Issue("warning", "KHRONOS_VALIDATOR_UNAVAILABLE", UNAVAILABLE)]
    env = {**os.environ, **({NODE_MODULES_ENV: str(modules)} if modules is not None else {})}
    try:
        run = subprocess.run([node, str(script), str(path)], capture_output=True, text=True, timeout=VALIDATOR_TIMEOUT_S, env=env)
    except subprocess.TimeoutExpired:
        raise ValidationToolError(f"{path}: the Khronos validator ({script}) ran longer than {VALIDATOR_TIMEOUT_S} s") from None
    if run.returncode != 0:
        if "ERR_MODULE_NOT_FOUND" in run.stderr or "Cannot find package" in run.stderr:
            return [Issue("warning", "KHRONOS_VALIDATOR_UNAVAILABLE", UNAVAILABLE)]
        tail = run.stderr.strip().splitlines()[-1] if run.stderr.strip() else f"exit status {run.returncode}"
        raise ValidationToolError(f"{path}: the Khronos validator ({script}) failed: {tail}")
    try:
        report = json.loads(run.stdout)
        messages = report["issues"]["messages"]
    except (ValueError, KeyError, TypeError):
        raise ValidationToolError(f"{path}: the Khronos validator ({script}) printed no JSON report") from None
    issues = []
    for m in messages:
        severity = _SEVERITY.get(m.get("severity"), "error")
        message = ("hint: " if m.get("severity") == 3 else "") + str(m.get("message", ""))
        where = m.get("pointer") or (f"byte offset {m['offset']}" if "offset" in m else "")
        issues.append(Issue(severity, str(m.get("code", "KHRONOS")), message, where))
    if any(i.code == "IO_ERROR" and i.where.startswith("/buffers/") for i in issues):  # a bake's file moved out of it
        issues.append(Issue("info", "SHARED_BUFFER_MISSING", "hint: a buffer by URI is not where the file says; a bake's "
                            "line and clip GLBs share heads/NAME.bin and the lines' own GLBs: validate the file inside its bake "
                            "folder, or bake with --standalone (or a --target preset) for files that travel alone"))
    if report["issues"].get("truncated"):
        issues.append(Issue("info", "KHRONOS_REPORT_TRUNCATED", "the Khronos validator stopped listing issues at its limit; fix these and run again"))
    return issues
