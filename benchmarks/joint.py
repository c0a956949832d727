"""The joint viseme-channel solve (the default ``visemes`` basis), measured in one run on the sample head:

ordinary Spanish text through the rules front end, every shipped style, lines of about 3 s, 60 s and
10 minutes, the policy path included (γ as the style asks). Median ms per line and per second of speech,
the policies that fired, the interior point's iterations and the worst KKT residual; beside it, the
per-PC solve of the same lines (the ``pcs`` basis) for scale.

Run on demand:  python benchmarks/joint.py [--repeats N] [--skip-10min]
The last line printed is a JSON object of the figures; times are CPU ms (one BLAS thread). Targets: ≤ 10 ms
per 3-s line, linear in length (≤ 200 ms for a 60-s monologue); ≤ 4 ms for the solve of a short line. Each is
printed beside its figure, and is in the JSON as ``joint_over_target`` and ``joint_per_speech_s_over_60s``.
"""
from __future__ import annotations

import argparse
import collections
import json
import re
import statistics
from pathlib import Path

from solve import median_ms  # benchmarks/solve.py, beside this script

from assetgen.head.context import prepare_head
from assetgen.sample.text import dialogue
from assetgen.speech import synthesize
from assetgen.targets.build import build_targets, channel_targets
from assetgen.targets.keys import PhonemeMap, viseme_keys
from assetgen.targets.presets import ConstraintPreset
from assetgen.trajectory.joint import solve_channels
from assetgen.trajectory.solve import SolveOptions, solve_line

HEAD = Path(__file__).resolve().parent.parent / "sample_heads" / "mara.glb"
LENGTHS = {"3s": (1, 12), "60s": (27, 3), "10min": (270, 1)}  # sentences of the sample dialogue, lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--skip-10min", action="store_true")
    args = parser.parse_args()
    head = prepare_head(HEAD)
    phoneme_map = PhonemeMap.load("es-MX")
    figures = {}
    for style in ("normal", "emphasis", "mumble"):
        preset = ConstraintPreset.load(style)
        options = SolveOptions(on_infeasible=preset.on_infeasible, knots_per_gap=preset.knots_per_gap)
        for label, (sentences, count) in LENGTHS.items():
            if label == "10min" and args.skip_10min:
                continue
            joint_ms, per_pc_ms, speech, policies, iterations, worst = [], [], 0.0, collections.Counter(), [], 0.0
            for first in range(count):
                keys, duration = viseme_keys(synthesize(dialogue(sentences, first * 3), "rules", "es-MX"), phoneme_map, preset.weights)
                targets = build_targets(keys, duration, head.basis, preset)
                problem = channel_targets(targets, head.basis)
                solution = solve_channels("warm", problem, options)
                repeats = 1 if label == "10min" else args.repeats
                joint_ms.append(median_ms(lambda: solve_channels("bench", problem, options), repeats))
                per_pc_ms.append(median_ms(lambda: solve_line("bench", targets.start, targets.end, list(targets.components), options), repeats))
                speech += targets.end - targets.start
                report = solution.trajectories[0].report
                policies[report.policy_applied] += 1
                iterations += [int(n) for n in re.findall(r"(\d+) iterations", report.native_status)]
                worst = max(worst, max(dict(report.kkt).values()))
            seconds = speech / count
            entry = {"lines": count, "speech_s": round(seconds, 2), "joint_ms_per_line": round(statistics.median(joint_ms), 2),
                     "joint_ms_per_speech_s": round(statistics.median(joint_ms) / seconds, 3),
                     "per_pc_ms_per_line": round(statistics.median(per_pc_ms), 2),
                     "joint_over_per_pc": round(statistics.median(joint_ms) / statistics.median(per_pc_ms), 3), "policies": dict(policies),
                     "iterations": max(iterations, default=0), "worst_kkt": worst}
            figures[f"{style}_{label}"] = entry
            print(f"{style:>8} {label:>5}: joint {entry['joint_ms_per_line']:9.2f} ms/line ({seconds:6.1f} s of speech, "
                  f"{entry['joint_ms_per_speech_s']:.2f} ms per s); per PC {entry['per_pc_ms_per_line']:8.2f} ms "
                  f"(joint {entry['joint_over_per_pc']:.2f}×); policies {dict(policies)}, "
                  f"≤ {entry['iterations']} iterations, worst KKT {worst:.1e}", flush=True)
    beside_targets(figures)
    print(json.dumps(figures))


TARGETS_MS = {"3s": 10.0, "60s": 200.0}  # per line, this machine (2 cores)


def beside_targets(figures: dict) -> None:
    """Each figure beside its target: ms per line against TARGETS_MS, and the 10-min line's ms per second of speech
    over the 60-s line's (1.0 = linear in length). Added to ``figures`` as ``*_over_target`` and ``*_over_60s``."""
    for key, entry in figures.items():
        style, label = key.rsplit("_", 1)
        if label in TARGETS_MS:
            entry["joint_over_target"] = round(entry["joint_ms_per_line"] / TARGETS_MS[label], 3)
            print(f"{style:>8} {label:>5}: joint {entry['joint_ms_per_line']:.2f} ms against ≤ {TARGETS_MS[label]:g} ms "
                  f"({entry['joint_over_target']:.2f} of it)")
        elif label == "10min" and f"{style}_60s" in figures:
            entry["joint_per_speech_s_over_60s"] = round(entry["joint_ms_per_speech_s"] / figures[f"{style}_60s"]["joint_ms_per_speech_s"], 3)
            print(f"{style:>8} {label:>5}: {entry['joint_per_speech_s_over_60s']:.2f}× the 60-s line's ms per s of speech (1 = linear)")


if __name__ == "__main__":
    main()
