"""Trajectory solve speed, measured in one run on the sample head's basis (8 PCs):

- real path: ordinary Spanish text through the rules front end, every shipped style, lines of about 3 s,
  60 s and 10 minutes; the policy path included (γ as the style asks). Median ms per line, ms per second
  of speech, which policies fired and which solver answered;
- synthetic feasible problems: 3-s lines of ~30 random viseme targets at γ = 1.3× the line's smallest
  feasible value (the old benchmark's problems), solved by ``solve_line`` and by DAQP per PC on the same
  QP (dense matrices assembled outside the clock), and their curves compared.

Run on demand:  python benchmarks/solve.py [--repeats N] [--skip-10min]
The last line printed is a JSON object of the figures. Targets: ≤ 2 ms per 3-s line, ≤ 40 ms per 60-s
monologue, constant ms per second of speech, ≥ 2× faster than DAQP per PC on the synthetic problems.
"""
from __future__ import annotations

import argparse
import collections
import json
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from assetgen.head.context import prepare_head
from assetgen.head.visemes import VISEMES
from assetgen.sample.text import dialogue
from assetgen.speech import synthesize
from assetgen.targets.build import build_targets
from assetgen.targets.keys import PhonemeMap, viseme_keys
from assetgen.targets.presets import ConstraintPreset
from assetgen.trajectory.ipm import LineBatch
from assetgen.trajectory.policies import smallest_gamma
from assetgen.trajectory.problem import LineMatrices
from assetgen.trajectory.qp.backends import daqp_solve
from assetgen.trajectory.solve import SolveOptions, solve_line

HEAD = Path(__file__).resolve().parent.parent / "sample_heads" / "mara.glb"
LENGTHS = {"3s": 1, "60s": 27, "10min": 270}  # sentences of the sample dialogue


def real_lines(head, style: str, sentences: int, count: int) -> list[tuple[float, list, SolveOptions]]:
    preset = ConstraintPreset.load(style)
    phoneme_map = PhonemeMap.load("es-MX")
    lines = []
    for first in range(count):
        keys, duration = viseme_keys(synthesize(dialogue(sentences, first * 3), "rules", "es-MX"), phoneme_map, preset.weights)
        targets = build_targets(keys, duration, head.basis, preset)
        lines.append((duration, list(targets.components), SolveOptions(on_infeasible=preset.on_infeasible, knots_per_gap=preset.knots_per_gap)))
    return lines


def synthetic_line(head, seed: int, duration_s: float = 3.0) -> list:
    """~10 visemes/s in a random order on the sample head's basis, 'normal' ranges, one γ at 1.3× the
    largest of the PCs' smallest feasible values."""
    rng = np.random.default_rng(seed)
    m = int(round(duration_s * 10))
    times = np.sort((np.arange(m) + 0.5 + rng.uniform(-0.3, 0.3, m)) * duration_s / m)
    visemes = [v for v in VISEMES if v != "Neutral"]
    keys = [(visemes[k], t) for k, t in zip(rng.integers(0, len(visemes), m), times)]
    components = build_targets(keys, duration_s, head.basis, ConstraintPreset.load("normal"), gamma=1.0).components
    batch = LineBatch.build(LineMatrices.build(0.0, duration_s, times, components[0].weights), list(components))
    needed = smallest_gamma(batch, list(range(len(components))))
    if not np.isfinite(needed).all():  # a range no γ can meet (right after the rest): not a feasible problem
        return None
    return [replace(c, gamma=1.3 * float(needed.max())) for c in components]


def daqp_per_pc(duration_s: float, components: list):
    """The same QP, dense, one DAQP solve per PC; the matrices are built before the clock starts."""
    matrices = LineMatrices.build(0.0, duration_s, components[0].times, components[0].weights)
    batch = LineBatch.build(matrices, components)
    k = matrices.n_free
    h, a = matrices.hessian(), matrices.rows.dense()[:, :k]
    lower, upper = batch.bounds(list(range(len(components))), batch.gamma)
    problems = [(batch.f[j, :k], lower[j], upper[j], batch.box_lo[j, :k], batch.box_hi[j, :k]) for j in range(len(components))]

    def run():
        return [daqp_solve(h, f, a, lo, hi, blo, bhi).y for f, lo, hi, blo, bhi in problems]
    return run


def median_ms(fn, repeats: int) -> float:
    """Median CPU ms of ``fn`` (one BLAS thread: its wall time on an idle core). CPU, not wall: on cores other
    work shares, a wall clock measures the neighbours."""
    samples = []
    for _ in range(repeats):
        started = time.process_time()
        fn()
        samples.append((time.process_time() - started) * 1000)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--skip-10min", action="store_true")
    args = parser.parse_args()
    head = prepare_head(HEAD)
    figures: dict = {"real": {}, "synthetic": {}}
    for style in ("normal", "emphasis", "mumble"):
        for label, sentences in LENGTHS.items():
            if label == "10min" and args.skip_10min:
                continue
            count = {"3s": 12, "60s": 3, "10min": 1}[label]
            lines = real_lines(head, style, sentences, count)
            times, speech, policies, solvers, worst = [], 0.0, collections.Counter(), collections.Counter(), 0.0
            for duration, components, options in lines:
                solve_line("warm", 0.0, duration, components, options)
                ms = median_ms(lambda: solve_line("bench", 0.0, duration, components, options), 1 if label == "10min" else args.repeats)
                times.append(ms)
                speech += duration
                for t in solve_line("bench", 0.0, duration, components, options):
                    policies[t.report.policy_applied] += 1
                    solvers[t.report.solver] += 1
                    worst = max(worst, max(dict(t.report.kkt).values()))
            seconds = speech / len(lines)
            entry = {"lines": len(lines), "speech_s": round(seconds, 2), "ms_per_line": round(statistics.median(times), 2),
                     "ms_per_speech_s": round(statistics.median(times) / seconds, 3), "policies": dict(policies),
                     "solvers": dict(solvers), "worst_kkt": worst}
            figures["real"][f"{style}_{label}"] = entry
            print(f"real {style:>8} {label:>5}: {entry['ms_per_line']:9.2f} ms/line ({seconds:6.1f} s of speech, "
                  f"{entry['ms_per_speech_s']:.2f} ms per s), policies {dict(policies)}, solvers {dict(solvers)}, worst KKT {worst:.1e}", flush=True)
    ours, theirs, differences = [], [], []
    for seed in range(40):
        components = synthetic_line(head, seed)
        if components is None:
            continue
        if len(ours) == 12:
            break
        options = SolveOptions(on_infeasible="error")
        solve_line("warm", 0.0, 3.0, components, options)
        ours.append(median_ms(lambda: solve_line("bench", 0.0, 3.0, components, options), args.repeats))
        run = daqp_per_pc(3.0, components)
        theirs.append(median_ms(run, args.repeats))
        reference = run()
        for t, y in zip(solve_line("bench", 0.0, 3.0, components, options), reference):
            differences.append(float(np.abs(t.coefficients[3:-3] - y).max()))
    figures["synthetic"] = {"targets": 30, "solve_line_ms": round(statistics.median(ours), 3), "daqp_per_pc_ms": round(statistics.median(theirs), 3),
                            "speedup": round(statistics.median(theirs) / statistics.median(ours), 3), "max_curve_difference": max(differences)}
    print(f"synthetic 3-s lines (30 targets, γ = 1.3 γ*): solve_line {figures['synthetic']['solve_line_ms']:.2f} ms, "
          f"DAQP per PC {figures['synthetic']['daqp_per_pc_ms']:.2f} ms ({figures['synthetic']['speedup']:.2f}×), "
          f"curves within {max(differences):.1e}", flush=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
