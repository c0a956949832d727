"""Write ``speed_weights.npz``, the golden of tests/test_speed_golden.py: the weights a faster solve must keep.

- the café scene baked as a user bakes it: every line's GLB and USDC weights as the files hold them;
- the lines of ``benchmarks/joint.py`` (sample head, every style, the 3-s and 60-s lines): the solved channels'
  control points, sparse (each point holds at most ``SLOTS`` channels), and a digest of the knots. The test
  turns them into each shape weight's control points (Neutral's recipe plus the channels' blend); the shipped
  weights are those splines at the keys, a convex blend of their control points, so control points within
  1e-6 bound every weight within 1e-6 too.

Made once from the tree before a solver change; re-run it (``python tests/golden/speed_weights.py``) only after
a deliberate change of the weights, and say why in the commit.
"""
from __future__ import annotations

import hashlib
import sys
import tempfile
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).resolve().parent
REPO = GOLDEN.parent.parent
FILE = GOLDEN / "speed_weights.npz"
SCENE = REPO / "templates" / "scenes" / "cafe.yaml"
HEAD = REPO / "sample_heads" / "mara.glb"
STYLES = ("normal", "emphasis", "mumble")
LENGTHS = {"3s": (1, 12), "60s": (27, 3)}  # sentences of the sample dialogue, lines (as benchmarks/joint.py)


def cafe_keys(out: Path) -> dict[str, object]:
    """``cafe/ID/glb`` and ``cafe/ID/usdc``: each line's files' weights as read back (``formats.WeightKeys``)."""
    from assetgen.batch.run import bake
    from assetgen.batch.script import BakeOptions
    from assetgen.formats import read_weights

    manifest = bake(SCENE, out, BakeOptions(jobs=1, allow_outside=True))
    return {f"cafe/{entry['id']}/{fmt}": read_weights(out / entry["outputs"][fmt]["path"])
            for entry in manifest["lines"] for fmt in ("glb", "usdc")}


def cafe_weights(out: Path) -> dict[str, np.ndarray]:
    """``cafe/ID/FMT/times`` and ``/values``: (T, S) weights of each line's files at their keys."""
    arrays = {}
    for key, keys in cafe_keys(out).items():
        arrays[f"{key}/times"] = np.asarray(keys.times, dtype=np.float64)
        arrays[f"{key}/values"] = np.asarray(keys.values, dtype=np.float32)
    return arrays


def benchmark_lines():
    """(name, ChannelTargets, SolveOptions) of every benchmark line, in a fixed order."""
    from assetgen.head.context import prepare_head
    from assetgen.sample.text import dialogue
    from assetgen.speech import synthesize
    from assetgen.targets.build import build_targets, channel_targets
    from assetgen.targets.keys import PhonemeMap, viseme_keys
    from assetgen.targets.presets import ConstraintPreset
    from assetgen.trajectory.solve import SolveOptions

    head = prepare_head(HEAD)
    phoneme_map = PhonemeMap.load("es-MX")
    for style in STYLES:
        preset = ConstraintPreset.load(style)
        options = SolveOptions(on_infeasible=preset.on_infeasible, knots_per_gap=preset.knots_per_gap)
        for label, (sentences, count) in LENGTHS.items():
            for first in range(count):
                keys, duration = viseme_keys(synthesize(dialogue(sentences, first * 3), "rules", "es-MX"), phoneme_map, preset.weights)
                targets = build_targets(keys, duration, head.basis, preset)
                yield f"{style}_{label}_{first}", channel_targets(targets, head.basis), options, head


def knots_digest(knots: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(knots, dtype=np.float64).tobytes()).hexdigest()


def sparse_control(control: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, SLOTS) channel and float32 value of each point's nonzero channels (channel -1: none)."""
    from assetgen.trajectory.channels import SLOTS

    nonzero = control != 0
    if nonzero.sum(axis=1).max(initial=0) > SLOTS:
        raise ValueError(f"a control point holds more than {SLOTS} channels")
    order = np.argsort(~nonzero, axis=1, kind="stable")[:, :SLOTS]
    held = np.take_along_axis(nonzero, order, axis=1)
    return np.where(held, order, -1).astype(np.int8), np.where(held, np.take_along_axis(control, order, axis=1), 0.0).astype(np.float32)


def dense_control(channels: np.ndarray, values: np.ndarray, width: int) -> np.ndarray:
    out = np.zeros((len(channels), width))
    rows, slots = np.nonzero(channels >= 0)
    out[rows, channels[rows, slots]] = values[rows, slots]
    return out


def benchmark_weights() -> dict[str, np.ndarray]:
    from assetgen.trajectory.joint import solve_channels

    arrays = {}
    for name, problem, options, head in benchmark_lines():
        solution = solve_channels(name, problem, options)
        arrays[f"lines/{name}/knots_sha256"] = np.array(knots_digest(solution.knots))
        arrays[f"lines/{name}/channels"], arrays[f"lines/{name}/values"] = sparse_control(solution.control)
    return arrays


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        arrays = cafe_weights(Path(folder) / "cafe")
    arrays.update(benchmark_weights())
    np.savez_compressed(FILE, **arrays)
    print(f"{FILE}: {len(arrays)} arrays, {FILE.stat().st_size / 1024:.0f} kB")


if __name__ == "__main__":
    sys.exit(main())
