"""Import + PCA of a generated 25,000-vertex head with 57 dense shapes, as an OBJ folder and as a GLB.

Run on demand (not a unit test):  python benchmarks/import_basis.py [--vertices N] [--shapes S]
Each case runs in a fresh process so its peak RSS is its own. Targets on a 2-core machine: ≤ 2 s, ≤ 1 GB.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ARKIT = ["eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeSquintLeft", "eyeWideLeft",
         "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight", "eyeSquintRight", "eyeWideRight",
         "jawForward", "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight",
         "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight", "mouthDimpleLeft", "mouthDimpleRight",
         "mouthStretchLeft", "mouthStretchRight", "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
         "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight",
         "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight", "cheekPuff", "cheekSquintLeft",
         "cheekSquintRight", "noseSneerLeft", "noseSneerRight", "tongueOut"]


def make_head(n_vertices: int, n_shapes: int):
    from assetgen.head.model import BlendShape, HeadRig

    rng = np.random.default_rng(0)
    side = int(np.ceil(np.sqrt(n_vertices)))
    u, v = np.meshgrid(np.linspace(0, np.pi, side), np.linspace(0, 2 * np.pi, side), indexing="ij")
    points = 0.1 * np.stack([np.sin(u) * np.cos(v), np.cos(u), np.sin(u) * np.sin(v)], -1).reshape(-1, 3)[:n_vertices]
    quads = [(i, i + 1, i + side + 1, i + side) for i in range(n_vertices - side - 1) if (i + 1) % side]
    faces = np.array([(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads], dtype=np.int64)
    names = ARKIT + [f"extra_{k}" for k in range(n_shapes - len(ARKIT))]
    # dense deltas, as real exports have them: a smooth motion plus float noise on every vertex
    shapes = tuple(BlendShape.from_dense(name, 0.005 * np.sin(points * (k + 1) * 20) + rng.normal(scale=1e-7, size=points.shape))
                   for k, name in enumerate(names[:n_shapes]))
    return HeadRig(points=points, faces=faces, shapes=shapes, mesh_name="bench")


def measure(path: str) -> None:
    from assetgen.formats import read_head
    from assetgen.head.basis import compute_basis
    from assetgen.head.binding import require_complete, resolve_binding

    start = time.perf_counter()
    head = read_head(path)
    read_s = time.perf_counter() - start
    bound = require_complete(resolve_binding(head), head, tried_auto=True)
    basis = compute_basis(head, bound)
    total_s = time.perf_counter() - start
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"read_s": read_s, "total_s": total_s, "peak_rss_mb": peak_mb, "vertices": len(head.points),
                      "shapes": len(head.shapes), "binding": basis.binding}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=25_000)
    parser.add_argument("--shapes", type=int, default=57)
    parser.add_argument("--measure", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        return measure(args.measure)
    from assetgen.formats import write_head

    with tempfile.TemporaryDirectory() as tmp:
        head = make_head(args.vertices, args.shapes)
        cases = {"obj folder": write_head(head, Path(tmp) / "obj"), "glb": write_head(head, Path(tmp) / "head.glb")}
        print(f"head: {len(head.points)} vertices, {len(head.faces)} triangles, {len(head.shapes)} dense shapes")
        for label, path in cases.items():
            out = subprocess.run([sys.executable, __file__, "--measure", str(path)], capture_output=True, text=True, check=True)
            r = json.loads(out.stdout)
            verdict = "ok" if r["total_s"] <= 2.0 and r["peak_rss_mb"] <= 1024 else "OVER TARGET"
            print(f"{label:>10}: read {r['read_s']:.2f} s, read+bind+PCA {r['total_s']:.2f} s, peak RSS {r['peak_rss_mb']:.0f} MB "
                  f"(binding {r['binding']}) [{verdict}]")


if __name__ == "__main__":
    main()
