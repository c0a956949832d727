"""The paper's experiment (§5, Figs. 6–10) on our sample head: "hola, cómo estás?" in four regimes.

γ is in normalised PC units per s² (every PC's 15 visemes span 1; see ``targets``). The paper's
γ = 0.03 / 0.004 / 0.002 are in unstated units; with times in seconds its regimes appear on this
sentence when one paper unit is 4×10⁴ of ours (PC 1 here needs γ* ≈ 117 at normal speed and meets every
target from ≈ 520), so 0.03 → 1200, 0.004 → 160, 0.002 → 80 per s².
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..atomic import atomic_path, write_text
from ..head.basis import Basis, compute_basis
from ..head.binding import resolve_binding
from ..sample.head import build_sample_head
from ..targets.build import LineTargets, build_targets
from ..targets.presets import ConstraintPreset
from ..trajectory.solve import SolveOptions, Trajectory, solve_line

PAPER_UNIT = 4.0e4  # our γ (normalised units / s²) per unit of the paper's γ
LEAD_S = 0.2  # rest before and after the sentence
# (viseme, start, end) in seconds: the es-419 voice's phone timings for "hola, cómo estás?"
# (o l a | k o m o e s t a s), with the comma's pause as Neutral.
SENTENCE = (("O", 0.0, 0.15), ("L", 0.15, 0.22), ("A", 0.22, 0.34), ("Neutral", 0.34, 0.482), ("K", 0.482, 0.528),
            ("O", 0.528, 0.626), ("B.M.P", 0.626, 0.699), ("O", 0.699, 0.742), ("E", 0.742, 0.809),
            ("D.S.T", 0.809, 0.894), ("D.S.T", 0.894, 0.916), ("A", 0.916, 1.093), ("D.S.T", 1.093, 1.2))
LABELS = ("o", "l", "a", "|", "k", "o", "m", "o", "e", "s", "t", "a", "s")


@dataclass(frozen=True)
class Regime:
    name: str
    gamma_paper: float
    rate: float
    policy: str


REGIMES = (Regime("targets_met", 0.03, 1.0, "relax-ranges"), Regime("targets_missed", 0.004, 1.0, "relax-ranges"),
           Regime("relaxed", 0.002, 1.0, "relax-ranges"), Regime("half_speed", 0.002, 0.5, "relax-ranges"))


def sentence_keys() -> tuple[list[tuple[str, float]], float]:
    """Timed visemes at each phone's centre, and the line's duration."""
    keys = [(v, LEAD_S + (a + b) / 2) for v, a, b in SENTENCE]
    return keys, SENTENCE[-1][2] + 2 * LEAD_S


def run_regime(regime: Regime, basis: Basis, preset: ConstraintPreset) -> tuple[LineTargets, list[Trajectory]]:
    keys, duration = sentence_keys()
    targets = build_targets(keys, duration, basis, preset, rate=regime.rate, gamma=regime.gamma_paper * PAPER_UNIT)
    options = replace(SolveOptions(), on_infeasible=regime.policy)
    return targets, solve_line(regime.name, targets.start, targets.end, list(targets.components), options)


def _summary(regime: Regime, trajectory: Trajectory) -> dict:
    r = trajectory.report
    return {"name": regime.name, "gamma": regime.gamma_paper * PAPER_UNIT, "gamma_paper": regime.gamma_paper,
            "rate": regime.rate, "feasible": r.policy_applied == "none", "policy_applied": r.policy_applied,
            "relaxation": r.relaxation, "max_target_error": float(np.abs(r.target_errors).max()),
            "max_range_violation": r.max_range_violation, "max_abs_accel": r.max_abs_accel}


def paper_figures(out_dir: Path | str, basis: Basis | None = None) -> list[Path]:
    """Write Figs. 7–10 analogues (PC 1) and ``summary.json`` into ``out_dir``; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.interpolate import BSpline

    out_dir = Path(out_dir)
    if basis is None:
        head = build_sample_head()
        basis = compute_basis(head, resolve_binding(head))
    preset = ConstraintPreset.load("normal")
    results = {r.name: (r, *run_regime(r, basis, preset)) for r in REGIMES}
    colours = {"targets_met": "#d9448a", "targets_missed": "#2f6fd6", "relaxed": "#2e9e48", "half_speed": "#2e9e48"}
    plt.rcParams.update({"font.size": 9, "svg.hashsalt": "assetgen"})

    def curve_axes(ax, names, acceleration):
        for name in names:
            regime, targets, trajectories = results[name]
            t = np.linspace(targets.start, targets.end, 1200)
            spline = BSpline(trajectories[0].knots, trajectories[0].coefficients, 3)
            label = f"γ = {regime.gamma_paper:g} (×{PAPER_UNIT:.0e} = {regime.gamma_paper * PAPER_UNIT:g}/s²)"
            if acceleration:
                ax.plot(t, spline.derivative(2)(t), color=colours[name], lw=1.4, label=label)
                for sign in (1, -1):
                    ax.axhline(sign * regime.gamma_paper * PAPER_UNIT, color=colours[name], lw=0.8, ls="--")
            else:
                ax.plot(t, spline(t), color=colours[name], lw=1.6, label=label)
        regime, targets, trajectories = results[names[0]]
        if not acceleration:
            c = targets.components[0]
            ax.errorbar(c.times, c.values, yerr=[c.values - c.lo, c.hi - c.values], fmt="o", mfc="none", color="#c0392b",
                        ms=6, capsize=3, lw=1.2, label="targets and ranges")
            for name in names:
                r = results[name][2][0].report
                if r.policy_applied == "relax-ranges":
                    half = np.maximum((c.hi - c.lo) / 2, 1e-3) * (1 + r.relaxation)
                    ax.errorbar(c.times + 0.008, c.values, yerr=half, fmt="none", color="#c0392b", ls=":", capsize=2, lw=0.9,
                                label="relaxed ranges")
            for x, label in zip(c.times, LABELS):
                ax.annotate(label, (x, c.hi.max() + 0.08), ha="center", fontsize=8)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("PC 1 acceleration (units/s²)" if acceleration else "PC 1 (normalised: visemes span 1)")
        ax.grid(alpha=0.25)
        ax.legend(loc="lower right", fontsize=7)

    written = []
    figures = (("fig7_curves.png", ("targets_met", "targets_missed", "relaxed"), False, "Fig. 7 analogue: PC 1 trajectories"),
               ("fig8_acceleration.png", ("targets_met", "targets_missed", "relaxed"), True, "Fig. 8 analogue: PC 1 acceleration and ±γ"),
               ("fig9_half_speed.png", ("half_speed",), False, "Fig. 9 analogue: half speed, γ = 0.002"),
               ("fig10_half_speed_acceleration.png", ("half_speed",), True, "Fig. 10 analogue: half speed acceleration"))
    for filename, names, acceleration, title in figures:
        fig, ax = plt.subplots(figsize=(8, 4.2), dpi=110)
        curve_axes(ax, names, acceleration)
        if filename.startswith("fig9"):
            trajectory = results["half_speed"][2][0]
            interior = np.unique(trajectory.knots)
            ax.plot(interior, BSpline(trajectory.knots, trajectory.coefficients, 3)(interior), "o", color="#2e9e48", mfc="none",
                    ms=4, label="knots")
            greville = np.convolve(trajectory.knots[1:-1], np.ones(3) / 3, mode="valid")
            ax.plot(greville, trajectory.coefficients, "x", color="#555555", ms=4, label="control points")
            ax.legend(loc="lower right", fontsize=7)
        ax.set_title(title)
        fig.tight_layout()
        with atomic_path(out_dir / filename) as temp:
            fig.savefig(temp, format="png", metadata={"Software": None})
        plt.close(fig)
        written.append(out_dir / filename)
    summary = {"gamma_units": "normalised PC units per s^2 (each PC's 15 visemes span 1)", "paper_unit_per_s2": PAPER_UNIT,
               "component": 1, "regimes": [_summary(r, t[0]) for r, _, t in results.values()]}
    written.append(write_text(out_dir / "summary.json", json.dumps(summary, indent=2) + "\n"))
    return written
