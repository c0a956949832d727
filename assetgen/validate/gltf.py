"""The glTF rules: the Khronos validator (``khronos``), plus the checks it lacks (morph target names and
counts, sampler counts and key times, non-finite weights, where audio lives); where Khronos restates an own
check, only the own issue is kept.
"""
from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ..errors import AssetgenError
from ..formats.gltf import container
from . import khronos
from .issues import Issue, unreadable

# Khronos codes that restate an own check, and how to find the own issue's `where` from their pointer.
_KHRONOS_RESTATED = {"MESH_INVALID_WEIGHTS_COUNT": "GLTF_MESH_WEIGHTS_MISMATCH",
                     "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT": "GLTF_SAMPLER_COUNT_MISMATCH",
                     "ACCESSOR_ANIMATION_INPUT_NON_INCREASING": "GLTF_SAMPLER_INPUT_NOT_INCREASING",
                     "ACCESSOR_INVALID_FLOAT": "GLTF_WEIGHTS_NOT_FINITE"}
_AUDIO_EXTENSION = re.compile(r"audio", re.IGNORECASE)


def validate_gltf(path: Path, validator_script: Path | str | None) -> list[Issue]:
    """Every issue of the glTF file at ``path``: the Khronos validator's, less those an own check restates, then the own."""
    import pygltflib

    bad = unreadable(path)
    if bad:
        return [bad]
    data = path.read_bytes()
    try:
        text, _ = container.split(path, data)
        gltf = pygltflib.GLTF2.from_json(text.decode("utf-8"), infer_missing=container.is_glb(data))
    except AssetgenError as error:  # a GLB cut off, of another version, or without its JSON chunk first
        return [Issue("error", "FILE_UNREADABLE", str(error))]
    except Exception as error:  # pygltflib raises many types for malformed input
        return [Issue("error", "FILE_UNREADABLE", f"{path}: not a valid glTF/GLB file ({type(error).__name__}: {error})")]
    own = _gltf_checks(gltf, path)
    theirs = khronos.run(path, validator_script)
    own_keys = {(i.code, i.where) for i in own}
    kept = [i for i in theirs if not (_restated(i, gltf) & own_keys)]
    return kept + own


def _restated(issue: Issue, gltf) -> set[tuple[str, str]]:
    """The own (code, where) pairs a Khronos issue restates."""
    code = _KHRONOS_RESTATED.get(issue.code)
    if code is None:
        return set()
    if code == "GLTF_SAMPLER_COUNT_MISMATCH":  # Khronos points at /animations/a/channels/c/sampler
        match = re.fullmatch(r"/animations/(\d+)/channels/(\d+)/sampler", issue.where)
        if not match:
            return set()
        a, c = int(match[1]), int(match[2])
        try:
            return {(code, f"/animations/{a}/samplers/{gltf.animations[a].channels[c].sampler}")}
        except (IndexError, TypeError):
            return set()
    if code == "GLTF_WEIGHTS_NOT_FINITE":  # Khronos points at the accessor
        match = re.fullmatch(r"/accessors/(\d+)", issue.where)
        if not match:
            return set()
        return {(code, f"/animations/{a}/samplers/{s}/output") for a, anim in enumerate(gltf.animations)
                for s, sampler in enumerate(anim.samplers) if sampler.output == int(match[1])}
    return {(code, issue.where)}


def _attribute_names(target) -> set[str]:
    items = target.items() if isinstance(target, dict) else vars(target).items()
    return {k for k, v in items if v is not None}


def _gltf_checks(gltf, path: Path) -> list[Issue]:
    issues = []
    for m, mesh in enumerate(gltf.meshes):
        issues += _mesh_issues(m, mesh)
    issues += _sampler_issues(gltf, path)
    issues += _audio_issues(gltf, path)
    return issues


def _mesh_issues(m: int, mesh) -> list[Issue]:
    issues = []
    names = (mesh.extras or {}).get("targetNames") if isinstance(mesh.extras, dict) else None
    counts = [len(p.targets or []) for p in mesh.primitives]
    n_targets = max(counts, default=0)
    label = f"mesh '{mesh.name}'" if mesh.name else f"mesh {m}"
    if names is None and n_targets:
        issues.append(Issue("warning", "GLTF_TARGET_NAMES_MISSING", f"{label} has {n_targets} morph targets but no extras.targetNames; "
                                                                     "viewers and importers will show indices", f"/meshes/{m}/extras"))
    if names is not None:
        if any(c != len(names) for c in counts):
            issues.append(Issue("error", "GLTF_TARGET_NAMES_MISMATCH", f"{label} has {len(names)} targetNames but "
                                                                        f"{' / '.join(map(str, counts))} morph targets per primitive; "
                                                                        "write one name per target", f"/meshes/{m}/extras/targetNames"))
        duplicates = sorted({str(n) for n in names if names.count(n) > 1})
        if duplicates:
            issues.append(Issue("error", "GLTF_TARGET_NAMES_DUPLICATE", f"{label} names {', '.join(map(repr, duplicates))} twice in targetNames; "
                                                                         "three.js keeps only one of them", f"/meshes/{m}/extras/targetNames"))
    if mesh.weights is not None and any(c != len(mesh.weights) for c in counts):
        issues.append(Issue("error", "GLTF_MESH_WEIGHTS_MISMATCH", f"{label} has {len(mesh.weights)} default weights but "
                                                                    f"{' / '.join(map(str, counts))} morph targets per primitive", f"/meshes/{m}/weights"))
    for p, prim in enumerate(mesh.primitives):
        sets = [_attribute_names(t) for t in prim.targets or []]
        for t, attributes in enumerate(sets[1:], start=1):
            if attributes != sets[0]:
                issues.append(Issue("error", "GLTF_TARGET_ATTRIBUTES_MISMATCH",
                                    f"{label} primitive {p}: target {t} has {sorted(attributes)}, target 0 has {sorted(sets[0])}; every "
                                    "target needs the same attributes (three.js uses the base attribute as a missing delta) — "
                                    "add all-zero accessors", f"/meshes/{m}/primitives/{p}/targets/{t}"))
                break
    return issues


class _Values:
    """Decodes accessors lazily; ``None`` (and one info issue) when the data cannot be read."""

    def __init__(self, path: Path):
        self.path = path
        self.doc = None
        self.failure: str | None = None

    def get(self, index: int) -> np.ndarray | None:
        if self.failure is not None:
            return None
        try:
            if self.doc is None:
                from ..formats.gltf.read import (
                    Document,  # the readers' decoder: sparse, quantized, meshopt
                )

                self.doc = Document(self.path)
            return self.doc.accessor(index)
        except AssetgenError as error:
            self.failure = str(error)
        except (IndexError, KeyError, TypeError, ValueError) as error:
            self.failure = f"accessor {index}: {type(error).__name__}: {error}"
        return None


def _sampler_issues(gltf, path: Path) -> list[Issue]:
    issues = []
    values = _Values(path)

    def morph_count(node_index) -> int | None:
        try:
            mesh = gltf.meshes[gltf.nodes[node_index].mesh]
            return len(mesh.primitives[0].targets or [])
        except (IndexError, TypeError):
            return None  # Khronos reports channels that target no morphable mesh

    for a, anim in enumerate(gltf.animations):
        channels_by_sampler: dict[int, list] = {}
        for channel in anim.channels:
            channels_by_sampler.setdefault(channel.sampler, []).append(channel)
        for s, sampler in enumerate(anim.samplers):
            where = f"/animations/{a}/samplers/{s}"
            try:
                n_in, n_out = gltf.accessors[sampler.input].count, gltf.accessors[sampler.output].count
            except (IndexError, TypeError):
                continue  # a dangling index: the Khronos validator reports it
            cubic = 3 if sampler.interpolation == "CUBICSPLINE" else 1
            weights = [c for c in channels_by_sampler.get(s, []) if c.target and c.target.path == "weights"]
            per_key = {morph_count(c.target.node) if c.target.path == "weights" else 1
                       for c in channels_by_sampler.get(s, []) if c.target} - {None}
            for k in sorted(per_key):
                expected = n_in * k * cubic
                if n_out != expected:
                    rule = f"{'3 × ' if cubic == 3 else ''}{n_in} keys × {k} {'targets' if weights else 'value(s)'}"
                    issues.append(Issue("error", "GLTF_SAMPLER_COUNT_MISMATCH",
                                        f"{sampler.interpolation or 'LINEAR'} sampler output has {n_out} values, expected {expected} ({rule})", where))
                    break
            times = values.get(sampler.input)
            if times is not None and len(times) > 1 and not np.all(np.diff(times[:, 0]) > 0):
                first = int(np.argmin(np.diff(times[:, 0]) > 0)) + 1
                issues.append(Issue("error", "GLTF_SAMPLER_INPUT_NOT_INCREASING",
                                    f"sampler input times must increase strictly; key {first} ({times[first, 0]:g} s) follows {times[first - 1, 0]:g} s",
                                    f"{where}/input"))
            if weights:
                out = values.get(sampler.output)
                if out is not None and not np.all(np.isfinite(out)):
                    issues.append(Issue("error", "GLTF_WEIGHTS_NOT_FINITE", f"{int(np.sum(~np.isfinite(out)))} weights values are NaN or infinite",
                                        f"{where}/output"))
    if values.failure is not None:
        issues.append(Issue("info", "GLTF_VALUES_NOT_CHECKED", f"animation values not checked: {values.failure}"))
    return issues


def _audio_issues(gltf, path: Path) -> list[Issue]:
    issues = []
    for i, name in enumerate(gltf.extensionsRequired or []):
        if _AUDIO_EXTENSION.search(name):
            issues.append(Issue("error", "GLTF_AUDIO_EXTENSION_REQUIRED", f"audio extension {name} is in extensionsRequired: viewers without "
                                                                           "it (Babylon.js among them) refuse the file; list it in extensionsUsed only",
                                f"/extensionsRequired/{i}"))
    uris: list[tuple[str, str]] = []
    for name, ext in (gltf.extensions or {}).items():
        if _AUDIO_EXTENSION.search(name) and isinstance(ext, dict):
            for key in ("audio", "clips"):  # KHR_audio_emitter draft, MSFT_audio_emitter
                for k, source in enumerate(ext.get(key) or []):
                    if isinstance(source, dict) and isinstance(source.get("uri"), str):
                        uris.append((source["uri"], f"/extensions/{name}/{key}/{k}/uri"))
    for a, anim in enumerate(gltf.animations):
        audio = (anim.extras or {}).get("audio") if isinstance(anim.extras, dict) else None
        if isinstance(audio, dict) and isinstance(audio.get("uri"), str):
            uris.append((audio["uri"], f"/animations/{a}/extras/audio/uri"))
    for uri, where in uris:
        if uri.startswith("data:"):
            continue
        if re.match(r"^[a-z][a-z0-9+.-]*://", uri, re.IGNORECASE):
            continue  # remote audio: nothing to check offline
        if not (path.parent / unquote(uri)).is_file():
            issues.append(Issue("error", "GLTF_AUDIO_MISSING", f"audio '{uri}' is not beside {path.name}; keep the sidecar audio file with the asset", where))
    return issues
