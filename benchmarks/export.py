"""Writer speed: a 3-s line on the sample head to GLB + USDC, and a 25,000-vertex, 15-shape head
(head layer once, then per line). Also the share of writer time spent inside the libraries' calls: the
USD line layer authored and saved by usd-core alone (weights already converted), and the GLB's JSON
encoding and file write (a line's GLB reuses the head part pygltflib serialised once per head).

Also the 10-minute monologue (270 sentences of the sample dialogue, ``assetgen export`` to GLB + USDC in a
process of its own): its seconds and peak memory (the process's largest resident set), beside the same
export's writers alone (the library calls on its curves, as above) for scale.

Run on demand:  python benchmarks/export.py [--skip-monologue]
The last line printed is a JSON object of the figures. Targets: 3-s line ≤ 20 ms; big head layer ≤ 300 ms,
≤ 20 ms per further line; the monologue ≤ 6 s and ≤ 0.5 GB.
"""
from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from solve import median_ms  # benchmarks/solve.py: the same median timer

from assetgen.formats import read_head
from assetgen.formats.gltf import head as gltf_format
from assetgen.formats.gltf import line as gltf_line
from assetgen.formats.usd import head as usd_head
from assetgen.formats.usd import line as usd_line
from assetgen.head.basis import compute_basis
from assetgen.head.binding import resolve_binding
from assetgen.head.context import HeadContext
from assetgen.head.model import BlendShape, HeadRig
from assetgen.line.curves import CurveOptions, line_curves
from assetgen.speech import synthesize
from assetgen.targets.build import build_targets, channel_targets
from assetgen.targets.keys import PhonemeMap, viseme_keys
from assetgen.targets.presets import ConstraintPreset
from assetgen.trajectory.joint import solve_channels
from assetgen.trajectory.solve import SolveOptions

REPO = Path(__file__).resolve().parent.parent
TEXT = "Buenos días, señora López; ¿ya desayunó? Hoy hace calor en Oaxaca."  # ~3 s


def solved(head: HeadRig):
    bound = resolve_binding(head)
    basis = compute_basis(head, bound)
    preset = ConstraintPreset.load("normal")
    keys, duration = viseme_keys(synthesize(TEXT), PhonemeMap.load("es-MX"), preset.weights)
    targets = build_targets(keys, duration, basis, preset)
    channels = solve_channels("bench", channel_targets(targets, basis), SolveOptions(knots_per_gap=preset.knots_per_gap))
    return bound, basis, targets, channels


def big_head(sample: HeadRig, n_vertices: int = 25_000) -> HeadRig:
    """The sample head's shapes carried onto a denser mesh (nearest vertex), so the binding still works."""
    rng = np.random.default_rng(0)
    picks = rng.integers(0, len(sample.points), n_vertices)
    points = sample.points[picks] + rng.normal(scale=1e-4, size=(n_vertices, 3))
    faces = np.array([(k, (k + 1) % n_vertices, (k + 2) % n_vertices) for k in range(0, n_vertices - 2, 1)])[: 2 * n_vertices]
    shapes = tuple(BlendShape.from_dense(s.name, s.dense(len(sample.points))[picks]) for s in sample.shapes)
    return HeadRig(points=points, faces=faces, shapes=shapes, mesh_name="big")


def timed(fn, repeats=7) -> float:
    return median_ms(fn, repeats)


def library_ms(head_layer: Path, curves, out: Path, fps: float = 60.0, shared_head: bool = False) -> float:
    """ms of the library calls alone for one line: usd-core authoring the line layer and writing it once, and the
    GLB's JSON encoding + write, with every array converted beforehand. ``shared_head``: the GLB a bake writes (its
    animation, the head by reference to a shared buffer, where the tree's writer does that); else a standalone one."""
    from pxr import Sdf, Vt

    from assetgen.formats.gltf import container

    frames = int(round((curves.times[-1] - curves.times[0]) * fps))
    rows = [Vt.FloatArray.FromNumpy(r) for r in np.clip(curves.sample(curves.times[0] + np.arange(frames + 1) / fps), 0, 1).astype(np.float32)]
    probe = gltf_line.write_line(curves.rig, curves, "bench", out / "probe.glb", head_buffer=out / "probe.bin" if shared_head else None)
    document, chunk = container.read(probe, probe.read_bytes())  # the very file the writer made: its JSON and bytes

    def usd():  # the calls write_line makes, on the layer, with the weights already Vt arrays
        layer = Sdf.Layer.CreateAnonymous(".usdc")
        with Sdf.ChangeBlock():
            root = Sdf.PrimSpec(layer, "Head", Sdf.SpecifierOver)
            root.referenceList.Prepend(Sdf.Reference(str(head_layer)))
            anim = Sdf.PrimSpec(Sdf.PrimSpec(root, "Skel", Sdf.SpecifierOver), "Anim", Sdf.SpecifierDef, "SkelAnimation")
            attr = Sdf.AttributeSpec(anim, "blendShapeWeights", Sdf.ValueTypeNames.FloatArray)
            for frame, row in enumerate(rows):
                layer.SetTimeSample(attr.path, float(frame), row)
        layer.Export(str(out / "floor.usdc"))

    def glb():
        (out / "floor.glb").write_bytes(container.glb(json.dumps(document, separators=(",", ":")).encode(), chunk))

    return timed(usd) + timed(glb)


def monologue(out: Path) -> dict:
    """The 10-minute monologue exported by the CLI in a child process: wall seconds and peak RSS (MB)."""
    import resource
    import subprocess
    import time

    from assetgen.sample.text import dialogue

    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "assetgen", "export", dialogue(270, 0), "--head", str(REPO / "sample_heads" / "mara.glb"),
                    "--out", str(out / "monologue"), "--id", "monologue", "--formats", "glb,usdc"], check=True, capture_output=True)
    seconds = time.perf_counter() - started
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # the largest of the children so far: this one
    return {"seconds": seconds, "peak_rss_mb": max(peak, before) / 1024}


def main() -> None:
    figures = {}
    sample = read_head(REPO / "sample_heads" / "mara.glb")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for label, head in (("sample_head", sample), ("head_25k", big_head(sample))):
            bound, basis, targets, channels = solved(head)
            curves = line_curves(channels.trajectories, HeadContext(head, bound, basis), targets, CurveOptions(basis="visemes"), channels)
            head_layer = out / f"{label}.head.usdc"

            def write_head_layer():
                usd_head.write(curves.rig, head_layer)

            def write_line():
                gltf_line.write_line(curves.rig, curves, "bench", out / f"{label}.glb")
                usd_line.write_line(head_layer, curves.rig, curves, out / f"{label}.usdc", 60.0)

            def write_usd_line():
                usd_line.write_line(head_layer, curves.rig, curves, out / f"{label}.line.usdc", 60.0)

            write_head_layer()
            figures[label] = {"vertices": len(head.points), "shapes": len(head.shapes), "seconds": targets.end,
                              "head_layer_ms": timed(write_head_layer, 3), "line_glb_usdc_ms": timed(write_line),
                              "usd_line_layer_ms": timed(write_usd_line), "library_calls_ms": library_ms(head_layer, curves, out)}
            f = figures[label]
            print(f"{label}: head layer {f['head_layer_ms']:.1f} ms; line GLB+USDC {f['line_glb_usdc_ms']:.1f} ms "
                  f"(USD line layer alone {f['usd_line_layer_ms']:.1f} ms); the library calls alone {f['library_calls_ms']:.1f} ms "
                  f"({100 * f['library_calls_ms'] / f['line_glb_usdc_ms']:.0f}%)",
                  flush=True)
        if "--skip-monologue" not in sys.argv:
            figures["monologue_10min"] = m = monologue(out)
            print(f"10-min monologue, GLB + USDC: {m['seconds']:.2f} s, peak {m['peak_rss_mb']:.0f} MB "
                  f"(targets 6 s, 500 MB: {m['seconds'] / 6:.2f}x and {m['peak_rss_mb'] / 500:.2f}x)", flush=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    sys.exit(main())
