"""What a bake writes besides the lines: the manifest, each head's clip file (every line as a clip) and
USD head layer paths, and the check that a finished line's outputs are still intact."""
from __future__ import annotations

import hashlib
from collections import Counter
from pathlib import Path

import orjson

from ..atomic import write_bytes, write_text
from ..formats.gltf import line as gltf_line
from .hashing import Digests
from .job import LineJob, lod_ratios


def outputs_intact(entry: dict, out: Path, digests: Digests) -> bool:
    return bool(entry.get("outputs")) and all(digests.sha256(o["path"]) == o["sha256"] for o in entry["outputs"].values())



def write_head_clips(out: Path, manifest: dict, by_id: dict, digests: Digests, per_file: int = 500,
                     previous: dict[str, dict] | None = None) -> list[Path]:
    """Each head's clip files, every baked line a named clip: ``heads/NAME.glb`` (per basis and levels), a scene's
    lines in ``heads/SCENE/NAME.glb``, and past ``per_file`` lines ``NAME.2.glb``, ``NAME.3.glb``... in script
    order, so no file grows with the whole script. A file is rewritten only when one of its lines changed (or the
    head's shared binary part), and when it still holds the same lines as the ``previous`` manifest's, from its own
    clips but the changed lines'; clip files an earlier bake made that no line now fills are removed. Returns the
    clip files."""
    groups: dict[tuple[Path, str | None, Path], list[tuple[str, str, str]]] = {}  # (id, path in out, sha256)
    stems: dict[tuple, tuple[Path, Path]] = {}  # per head, basis, levels and kinds: 10,000 lines share a few
    for entry in manifest["lines"]:
        if entry["status"] == "baked" and "glb" in entry["outputs"]:
            job = by_id[entry["id"]]
            glb = entry["outputs"]["glb"]
            rig = (rig_key(job), job.settings.get("gltf_compression"), job.settings.get("textures"))
            if rig not in stems:
                stems[rig] = (head_layer_path(out, job).with_suffix(""), head_stem(out, job))
            layer, stem = stems[rig]
            groups.setdefault((layer, job.scene, stem), []).append((job.id, glb["path"], glb["sha256"]))
    kinds = Counter((layer, scene) for layer, scene, _ in groups)
    files: dict[Path, list[tuple[str, str, str]]] = {}
    shared_bins: dict[Path, Path] = {}  # each clip file's shared head part, where its lines' glTF files share one
    for (layer, scene, stem), lines in groups.items():
        # NAME.glb whether its avatar came decoded or not; NAME.none-png.glb only beside lines that kept theirs
        name = stem.name if kinds[layer, scene] > 1 else layer.name
        folder = layer.parent / scene if scene else layer.parent
        for k in range(0, len(lines), per_file):
            path = folder / f"{name}{f'.{k // per_file + 1}' if k else ''}.glb"
            files[path], shared_bins[path] = lines[k : k + per_file], stem.with_name(stem.name + ".bin")
    for path, lines in sorted(files.items()):
        # the line files and the head's part they share (a clip file copies it: a new texture changes no line file)
        shared = digests.sha256(str(shared_bins[path].relative_to(out)))  # None for lines baked standalone
        # lines that share the head are shared by their clip file too; standalone lines travel alone, so does it
        referenced = shared is not None and not any(by_id[i].settings.get("standalone") for i, _, _ in lines)
        key = hashlib.sha256(repr((shared, referenced, [(i, h) for i, _, h in lines])).encode()).hexdigest()
        if digests.current(path, key):
            continue
        changed = None
        if previous:  # the file holds these very lines as the last bake wrote them, untouched: copy its own clips
            before = [(i, previous.get(i, {}).get("outputs", {}).get("glb", {}).get("sha256")) for i, _, _ in lines]
            if digests.current(path, hashlib.sha256(repr((shared, referenced, before)).encode()).hexdigest()):
                changed = {i for (i, _, h), (_, was) in zip(lines, before) if h != was}
        gltf_line.write_clips(path, [(i, out / p) for i, p, _ in lines], changed, referenced)
        digests.made(path, key)
    names = sorted(str(p.relative_to(out)) for p in files)
    for stale in set(digests.known.get("clip-files", ())) - set(names):  # the script lost lines, scenes or a head
        parts = Path(stale).parts
        if len(parts) in (2, 3) and parts[0] == "heads" and stale.endswith(".glb") and ".." not in parts:  # ours only
            (out / stale).unlink(missing_ok=True)
        digests.known.pop(f"made:{stale}", None)
    digests.known["clip-files"] = names
    return sorted(files)


def head_stem(out: Path, job: LineJob) -> Path:
    """``heads/NAME[.pcs][.lod…][.none-png]``: where a head's shared glTF buffer (``.bin``) and clip files (``.glb``)
    lie; lines whose avatar is decoded or its textures converted (``--gltf-compression``, ``--textures``) hold other
    bytes, so they have their own."""
    path = head_layer_path(out, job)
    kinds = (job.settings.get("gltf_compression", "keep"), job.settings.get("textures", "keep"))
    return path.with_suffix("") if kinds == ("keep", "keep") else path.with_name(f"{path.stem}.{'-'.join(kinds)}")



def rig_key(job: LineJob) -> str:
    return f"{job.head}:{job.settings['basis']}:{','.join(f'{r:g}' for r in lod_ratios(job))}"



def head_layer_path(out: Path, job: LineJob) -> Path:
    """The USD head layer a line references: one per head, basis and LOD chain (``NAME[.pcs][.lod1-0.5].usdc``)."""
    basis, ratios = job.settings["basis"], lod_ratios(job)
    parts = [job.head] + ([basis] if basis != "visemes" else []) + (["lod" + "-".join(f"{r:g}" for r in ratios)] if ratios else [])
    return out / "heads" / (".".join(parts) + ".usdc")



def write_manifest(path: Path, jobs: list[LineJob], results: dict[str, dict]) -> dict:
    lines = [{k: v for k, v in results[j.id].items() if k != "seconds"} for j in jobs if j.id in results]
    # each line's state, not what this run did: a resumed bake writes the same manifest as a clean one
    counts = {s: sum(e["status"] == s for e in lines) for s in ("baked", "failed")}
    manifest = {"lines": lines, "summary": {**counts, "total": len(jobs),
                                            "duration": sum(e["duration"] or 0.0 for e in lines)}}
    # one line per line of dialogue: readable and diffable; orjson (a tenth of json's time at 10,000 lines)
    entries = b",\n  ".join(orjson.dumps(e, option=orjson.OPT_SERIALIZE_NUMPY) for e in lines)
    summary = orjson.dumps(manifest["summary"], option=orjson.OPT_SERIALIZE_NUMPY)
    write_bytes(path, b'{"lines": [\n  ' + entries + b'\n ],\n "summary": ' + summary + b"}\n")
    return manifest


def write_dialogue_captions(out: Path, manifest: dict, by_id: dict[str, LineJob], digests: Digests) -> None:
    """``dialogue.srt`` / ``dialogue.vtt``: every baked line's cues on the scene's timeline, where each line starts
    when the one before it ends (script order, as ``dialogue.usda`` plays them); rewritten only when a line's
    captions or timing changed."""

    from ..line.captions import read_cues, shifted, srt, vtt

    baked = [e for e in manifest["lines"] if e["status"] == "baked"]
    for kind, writer in (("srt", srt), ("vtt", vtt)):
        lines = [e for e in baked if kind in e["outputs"]]
        target = out / f"dialogue.{kind}"
        if not lines:
            continue
        starts, start = [], 0.0
        for entry in baked:  # a line lasts its whole frames, as the USD timeline counts it
            starts.append((entry, start))
            fps = float(by_id[entry["id"]].settings["fps"])
            start += round((entry["duration"] or 0.0) * fps) / fps
        key = hashlib.sha256(repr([(e["id"], at, e["outputs"][kind]["sha256"]) for e, at in starts if kind in e["outputs"]])
                             .encode()).hexdigest()
        if digests.current(target, key):
            continue
        cues = [c for e, at in starts if kind in e["outputs"] for c in shifted(read_cues(out / e["outputs"][kind]["path"]), at)]
        write_text(target, writer(cues))
        digests.made(target, key)
