"""A line's curves as the paper draws them (Figs. 7–8): every PC's B-spline through its targets and
range bars, and its acceleration S″(t) against the bound ±γ, phones along the time axis.

Drawn from the report alone (``line.ReportLine``): no head is needed.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline

from ..atomic import atomic_path
from .line import ReportLine

TARGET = "#c0392b"  # the paper's red targets and range bars
PHONE_BANDS = ("#f3f3f0", "#ffffff")
PAGE_WIDTH_IN = 14.0


@dataclass(frozen=True)
class PlotOptions:
    """width, height: pixels (default 1400 × 1200). samples: points per curve. palette: save with a
    256-colour palette (a third of the bytes, for docs)."""

    width: int = 1400
    height: int = 1200
    samples: int = 1500
    palette: bool = False


def _bands(ax, spans: np.ndarray) -> None:
    for k, (a, b) in enumerate(spans):
        ax.axvspan(a, b, color=PHONE_BANDS[k % 2], zorder=0, lw=0)


def _channels_panel(ax, joint, t: np.ndarray, spans: np.ndarray) -> None:
    """The viseme weights c_v(t) the file plays (Neutral is the remainder), each named at its peak."""
    from ..head.visemes import VISEMES

    _bands(ax, spans)
    weights = BSpline(joint.knots, joint.control, 3)(t)
    for v in range(weights.shape[1]):
        w = weights[:, v]
        if w.max() < 0.05:
            continue
        ax.plot(t, w, color=f"C{v % 10}", lw=1.1, zorder=3)
        # every peak above a third, named (a viseme spoken twice peaks twice)
        peaks = np.flatnonzero((w[1:-1] > 0.33) & (w[1:-1] >= w[:-2]) & (w[1:-1] > w[2:])) + 1
        for peak in peaks:
            ax.text(t[peak], w[peak] + 0.03, VISEMES[1 + v], ha="center", va="bottom", fontsize=6, color=f"C{v % 10}")
    ax.set_ylim(-0.02, 1.18)
    ax.set_ylabel("viseme\nweights", fontsize=8, rotation=0, ha="right", va="center")
    ax.text(1.005, 0.5, "what the file plays;\nNeutral = 1 − Σ", transform=ax.transAxes, va="center", fontsize=7)
    ax.tick_params(labelsize=6.5, labelbottom=False)
    ax.grid(alpha=0.25)


def _non_verbal_panel(ax, line: ReportLine, t: np.ndarray, spans: np.ndarray) -> None:
    """The gestures' and emotion's shapes as the file plays them, and the head's turn (degrees, dashed, right axis)."""
    from .gestures import read_track, replay_turn

    _bands(ax, spans)
    names, keys, columns = read_track(line)
    if names:
        weights = keys.at(t)[:, columns]
        for k, name in enumerate(names):
            w = weights[:, k]
            if w.max() < 0.02:
                continue
            ax.plot(t, w, color=f"C{k % 10}", lw=1.0, zorder=3, label=name)
    ax.set_ylim(-0.02, 1.1)
    ax.set_ylabel("gestures,\nemotion", fontsize=8, rotation=0, ha="right", va="center")
    ax.tick_params(labelsize=6.5, labelbottom=False)
    ax.grid(alpha=0.25)
    turn = replay_turn(line)
    if turn is not None:
        angles = turn.angles(t)
        twin = ax.twinx()
        for k, (axis, style) in enumerate((("pitch", "--"), ("yaw", ":"), ("roll", "-."))):
            twin.plot(t, angles[:, k], color="#444444", lw=0.8, ls=style, label=f"head {axis} (°)", zorder=2)
        bound = max(1.0, float(np.abs(angles).max()) * 1.2)
        twin.set_ylim(-bound, bound)
        twin.tick_params(labelsize=6.5)
        twin.set_ylabel("°", fontsize=8, rotation=0)
        handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    else:
        handles = ax.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.03, 1.0), fontsize=6, frameon=False, borderaxespad=0.0,
              handlelength=1.5)


def write_curves_plot(line: ReportLine, path: Path | str, options: PlotOptions = PlotOptions()) -> Path:
    """Write the curves plot PNG (atomically) and return its path.

    Parameters
    ----------
    line : ReportLine
        Knots, coefficients, targets and solve reports of every PC, and the phones.
    path : path-like
        The PNG; ``options.width`` × ``options.height`` pixels.
    """
    from matplotlib.figure import Figure  # no pyplot: no global state, no GUI backend

    path = Path(path)
    spans = line.phone_spans()
    t = np.linspace(0.0, line.duration_s, options.samples)
    k = len(line.components)
    # a fixed page width in inches, the pixels from the dpi: the layout and its fonts scale with the size
    dpi = options.width / PAGE_WIDTH_IN
    fig = Figure(figsize=(PAGE_WIDTH_IN, options.height / dpi), dpi=dpi)
    # one column: every panel shares the time axis at the same place on the page, under the phones; the
    # visemes basis adds the channels the file plays, between the PCs and the accelerations
    joint = line.solved_channels
    extra = [] if joint is None else [1.8]
    lively = bool(line.gestures or line.emotion)  # the non-verbal channels get their own panel, after the mouth's
    extra += [1.6] if lively else []
    grid = fig.add_gridspec(k + 2 + len(extra), 1, height_ratios=[0.5] + [1.0] * k + extra + [2.2], hspace=0.1, left=0.06,
                            right=0.9, top=0.95, bottom=0.05)
    phones_ax = fig.add_subplot(grid[0])
    accel_ax = fig.add_subplot(grid[k + 1 + len(extra)], sharex=phones_ax)
    if joint is not None:
        _channels_panel(fig.add_subplot(grid[k + 1], sharex=phones_ax), joint, t, spans)
    if lively:
        _non_verbal_panel(fig.add_subplot(grid[k + len(extra)], sharex=phones_ax), line, t, spans)
    colours = [f"C{j}" for j in range(k)]
    for j, (trajectory, component) in enumerate(zip(line.trajectories, line.components)):
        ax = fig.add_subplot(grid[1 + j], sharex=phones_ax)
        _bands(ax, spans)
        spline = BSpline(trajectory.knots, trajectory.coefficients, 3)
        ax.plot(t, spline(t), color=colours[j], lw=1.5, zorder=3)
        c = component
        ax.errorbar(c.times, c.values, yerr=[c.values - c.lo, c.hi - c.values], fmt="o", mfc="white", color=TARGET, ms=4,
                    capsize=2.5, lw=1.0, zorder=4)
        report = trajectory.report
        if report.policy_applied == "relax-ranges":  # the paper's dotted relaxed ranges (Fig. 7, green)
            half = np.maximum((c.hi - c.lo) / 2, 1e-3) * (1 + report.relaxation)
            ax.errorbar(c.times + 0.006, c.values, yerr=half, fmt="none", color=TARGET, ls=":", capsize=1.5, lw=0.8, zorder=4)
        policy = "" if report.policy_applied == "none" else f"\n{report.policy_applied} ({report.relaxation:.3g})"
        ax.set_ylabel(f"PC {j + 1}", fontsize=8, rotation=0, ha="right", va="center")
        ax.text(1.005, 0.5, f"γ {report.gamma_used:.4g}/s²{policy}", transform=ax.transAxes, va="center", fontsize=7)
        ax.tick_params(labelsize=6.5, labelbottom=False)
        ax.locator_params(axis="y", nbins=3)
        ax.grid(alpha=0.25)
        for x in c.times:
            accel_ax.axvline(x, color="#bbbbbb", lw=0.5, ls=":", zorder=1)
    # acceleration: the bound is per PC (gamma_per_component, relax-acceleration), so each PC's ±γ in its colour
    _bands(accel_ax, spans)
    gammas = np.array([tr.report.gamma_used for tr in line.trajectories])
    for j, trajectory in enumerate(line.trajectories):
        accel = BSpline(trajectory.knots, trajectory.coefficients, 3).derivative(2)(t)
        accel_ax.plot(t, accel, color=colours[j], lw=1.0, label=f"PC {j + 1}", zorder=3)
    same = np.allclose(gammas, gammas[0])
    for j, gamma in enumerate(gammas[:1] if same else gammas):
        for sign in (1, -1):
            accel_ax.axhline(sign * gamma, color="black" if same else colours[j], lw=0.9, ls="--", zorder=2,
                             label=(f"±γ = {gamma:.4g}/s²" if same else None) if sign > 0 else None)
    accel_ax.set_ylabel("S″(t)  (units/s²)", fontsize=8)
    accel_ax.set_xlabel("time (s)", fontsize=8)
    accel_ax.tick_params(labelsize=7)
    accel_ax.grid(alpha=0.25)
    accel_ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7, frameon=False, borderaxespad=0.0, handlelength=1.5)
    accel_ax.set_xlim(0.0, line.duration_s)
    # phones on the time axis: IPA above, viseme below; narrow neighbours alternate height so they never collide
    _bands(phones_ax, spans)
    phones_ax.set_ylim(0, 1)
    phones_ax.set_yticks([])
    phones_ax.tick_params(labelbottom=False, length=0)
    for side in ("left", "right", "bottom"):
        phones_ax.spines[side].set_visible(False)
    min_width = 0.05 * line.duration_s  # about 5 characters at 6.5 pt on the page
    for n, (phone, (a, b)) in enumerate(zip(line.phones, spans)):
        lift = 0.12 if (b - a) < min_width and n % 2 else 0.0
        phones_ax.text((a + b) / 2, 0.70 + lift * 0.4, phone.ipa or "|", ha="center", va="center", fontsize=10)
        phones_ax.text((a + b) / 2, 0.22 + lift, phone.viseme, ha="center", va="center", fontsize=6.5, color="#555555")
    phones_ax.set_title(f"{line.id}: “{line.text}” — {line.duration_s:.2f} s, {len(line.phones)} phones; {k} PC trajectories "
                        f"(normalised: the visemes span 1 on each) with targets and ranges; channels: {line.basis}", fontsize=10)
    with atomic_path(path) as temp:
        fig.savefig(temp, format="png", dpi=dpi, metadata={"Software": None})
        if options.palette:
            from PIL import Image

            with Image.open(temp) as image:
                quantized = image.convert("RGB").quantize(256)
            quantized.save(temp, format="PNG")
    return path
