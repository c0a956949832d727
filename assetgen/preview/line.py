"""A baked line read back from its ``ID.report.json``, and the head posed by its curves.

The report holds everything the curves need: per PC the B-spline's knots and coefficients, the
targets with their ranges, the solve reports, the normalisation back to PC coordinates, the phones
and the output files. The head comes from ``--head`` or, for the default ``visemes`` basis, from the
line's own ``.glb`` / ``.gltf`` / USD head layer, which carry the head with all its shapes.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import PreviewError, SchemaError
from ..head.context import HeadContext, HeadSpec
from ..head.visemes import VISEMES
from ..line.curves import CurveOptions, Curves, line_curves
from ..line.export import line_directions, solve_for_basis
from ..line.options import ExportOptions
from ..line.report import LineReport
from ..speech.model import Phone, Utterance
from ..targets.build import LineTargets, normalisation
from ..targets.keys import PhonemeMap, animation_time, key_time, utterance_time
from ..targets.presets import ConstraintPreset
from ..trajectory.joint import ChannelSolution
from ..trajectory.problem import Component
from ..trajectory.solve import Trajectory

HEAD_OUTPUTS = ("glb", "gltf", "head", "usdc", "usda", "usdz")  # where a visemes line's head is, in order


@dataclass(frozen=True)
class Setting:
    """How to animate a line: as exported, or re-solved from its phones with a style and a rate.

    Parameters
    ----------
    style : str or None
        None: the report's own curves. "": the line's style (from its script; "normal" for a lone
        report). Else a shipped style (normal, emphasis, mumble) or a preset file.
    rate : float
        Speaking rate relative to the line as exported: 2 is twice as fast, 0.5 half speed.
    """

    style: str | None = None
    rate: float = 1.0

    @classmethod
    def parse(cls, spec: str) -> "Setting":
        """``own`` (as exported), ``STYLE``, ``STYLE@RATE`` or ``@RATE`` (the line's style)."""
        spec = spec.strip()
        if spec in ("own", "exported"):
            return cls()
        style, at, rate = spec.partition("@")
        try:
            value = float(rate) if at else 1.0
        except ValueError:
            value = float("nan")
        if not value > 0 or (not style and not at):
            raise PreviewError(f"setting '{spec}': write own, STYLE, STYLE@RATE or @RATE with a rate > 0 (e.g. mumble, normal@2, @0.5)")
        return cls(style, value)

    def label(self, line_style: str | None) -> str:
        if self.style is None:
            return "as exported"
        style = self.style or line_style or "normal"
        name = Path(style).stem if Path(style).suffix else style
        if self.rate == 1.0:
            return name
        nick = {2.0: " (fast)", 0.5: " (half speed)"}.get(self.rate, "")
        return f"{name}, rate {self.rate:g}{nick}"


DEFAULT_SETTINGS = (Setting(), Setting("", 2.0), Setting("mumble"), Setting("", 0.5))


@dataclass(frozen=True)
class ReportLine:
    """What ``export_line`` wrote about a line.

    Parameters
    ----------
    path : Path
        The report.
    phones : tuple of Phone
        In the utterance's time (the report gives them on the line's, ``targets.keys.animation_time``).
    rate : float
        Speaking rate the curves were solved at, relative to the phones' timing: 1 for engines and
        recordings (they already speak at their rate), the ``--rate`` of a ``rules`` line.
    trajectories, components : one per PC
        The solved B-splines and the targets they were solved for (normalised units).
    rest, scale : (K,) float
        PC coordinate b = rest + scale * u.
    basis : str
        "visemes" or "pcs": what the channels drive.
    outputs : dict
        Format -> absolute path of each file the export wrote.
    style : str or None
        The line's constraint style when known (a script says it; a report does not).
    """

    path: Path
    id: str
    text: str
    duration_s: float
    phones: tuple[Phone, ...]
    rate: float
    trajectories: tuple[Trajectory, ...]
    components: tuple[Component, ...]
    rest: np.ndarray
    scale: np.ndarray
    basis: str
    channels: tuple[str, ...]
    outputs: dict[str, Path]
    style: str | None = None
    solved_channels: ChannelSolution | None = None  # the visemes basis: the joint solve's channels
    gestures: dict | None = None  # the report's gestures (``export --gestures``), or None
    emotion: dict | None = None  # the report's emotion layer, or None

    @property
    def non_verbal_shapes(self) -> tuple[str, ...]:
        """The shapes the line's gestures and emotion drive beyond its lip channels, in first-use order."""
        names = list((self.gestures or {}).get("shapes", ())) + list((self.emotion or {}).get("shapes", ()))
        return tuple(n for n in dict.fromkeys(names) if n not in self.channels)

    @property
    def audio(self) -> Path | None:
        return self.outputs.get("wav")

    def phone_spans(self, rate: float = 1.0) -> np.ndarray:
        """(P, 2) start and end of each phone in the line's time at ``rate`` × the line's own."""
        return animation_time(np.array([[p.start, p.end] for p in self.phones]).reshape(-1, 2), self.rate * rate)

    def key_times(self, rate: float = 1.0) -> np.ndarray:
        """(P,) line time of each phone's target at ``rate`` × the line's own: its centre, its closure for stops."""
        return animation_time(np.array([key_time(p) for p in self.phones]), self.rate * rate)


def read_report(path: Path | str) -> ReportLine:
    """Read ``ID.report.json`` (``line.report.LineReport.read``) into the preview's view of the line.

    Raises
    ------
    PreviewError
        The file is missing or unreadable, not JSON, or not a line report (the bad field named by its
        JSON pointer).
    """
    path = Path(path)
    try:
        report = LineReport.read(path)
    except FileNotFoundError:
        raise PreviewError(f"{path}: no such report; pass an ID.report.json, a line folder or a dialogue script") from None
    except OSError as error:
        raise PreviewError(f"{path}: cannot read the report ({error.strerror or error}); check the file") from None
    except SchemaError as error:
        raise PreviewError(f"{error}; this is not a report written by assetgen export or bake — re-export the line") from None
    # the preview re-solves from the phones as the speech backends give them: on the utterance's clock
    phones = tuple(Phone(p.ipa, utterance_time(p.start, report.rate), utterance_time(p.end, report.rate), p.stressed, viseme=p.viseme,
                         word_index=p.word_index, emphasis=p.emphasis) for p in report.phones)
    trajectories = tuple(Trajectory(c.knots, c.coefficients, solve) for c, solve in zip(report.components, report.solve))
    components = tuple(Component(*np.ascontiguousarray(c.targets.T), 0.0, 0.0, c.gamma_used) for c in report.components)
    joint = report.viseme_channels
    solved = None if joint is None else ChannelSolution(joint.knots, joint.coefficients.T, list(trajectories), joint.gamma_scale,
                                                        joint.policy, "report")
    return ReportLine(path=path, id=report.id, text=report.text, duration_s=report.duration, phones=phones, rate=report.rate,
                      style=report.style, trajectories=trajectories, components=components, rest=report.normalisation.rest,
                      scale=report.normalisation.scale, basis=report.basis, channels=report.channels,
                      outputs={fmt: path.parent / o.path for fmt, o in report.outputs.items()},
                      solved_channels=None if report.basis == "pcs" else solved, gestures=report.gestures, emotion=report.emotion)


def find_report(folder: Path) -> Path:
    """The one ``*.report.json`` in a line folder."""
    reports = sorted(folder.glob("*.report.json"))
    if not reports:
        raise PreviewError(f"{folder}: no *.report.json here; pass a line folder written by assetgen export or bake, or the report itself")
    if len(reports) > 1:
        names = ", ".join(p.name for p in reports[:5]) + (", ..." if len(reports) > 5 else "")
        raise PreviewError(f"{folder}: {len(reports)} reports ({names}); pass the one to preview")
    return reports[0]


def head_path(line: ReportLine, head: Path | None = None) -> Path:
    """The head to pose: ``head`` if given, else the line's own asset (visemes basis only)."""
    if head is not None:
        return Path(head)
    if line.basis == "pcs":
        raise PreviewError(f"{line.path}: the line was exported with basis 'pcs', whose files hold PC shapes rather than the head's "
                           f"visemes; pass --head with the head it was exported from")
    for fmt in HEAD_OUTPUTS:
        if fmt in line.outputs and line.outputs[fmt].is_file():
            return line.outputs[fmt]
    raise PreviewError(f"{line.path}: /outputs names no head file that exists beside it ({', '.join(HEAD_OUTPUTS)}); "
                       f"pass --head with the head it was exported from")


def load_head(line: ReportLine, head: Path | HeadSpec, cache: dict | None = None) -> HeadContext:
    """Read, bind and reduce the head (a path, or a script's head with its mesh and binding) once (``cache``),
    and check it is the line's head."""
    spec = head if isinstance(head, HeadSpec) else HeadSpec(Path(head))
    path, key = spec.path, (Path(spec.path).resolve(), spec.mesh, spec.binding)
    if cache is not None and key in cache:
        context = cache[key]
    else:
        context = spec.prepare()
        if cache is not None:
            cache[key] = context
    rest, scale = normalisation(context.basis)
    fix = f"pass --head with the head {line.path.name} was exported from"
    if context.basis.components != len(line.components):
        raise PreviewError(f"{path}: gives {context.basis.components} principal components but {line.path} has {len(line.components)}; {fix}")
    if not (np.allclose(rest, line.rest, rtol=1e-3, atol=1e-6 * scale.max()) and np.allclose(scale, line.scale, rtol=1e-3)):
        raise PreviewError(f"{path}: its PCA normalisation differs from {line.path}'s /normalisation (another head?); {fix}")
    if line.basis == "visemes" and (missing := [c for c in line.channels if c not in context.head.shape_names]):
        raise PreviewError(f"{path}: has no shape(s) {', '.join(missing[:5])} that {line.path} animates; {fix}")
    return context


@dataclass(frozen=True)
class Animation:
    """A line animated on a head as a player of the exported asset shows it.

    The mesh at time t is the rig's base mesh plus its channel shapes weighted by the exported
    channel weights (``curves.Curves``): for the default ``visemes`` basis the head's own viseme
    blendshapes with weights in [0, 1] — not the exact mean + E·b(t), which the asset cannot play
    where the trajectory overshoots (the report's ``max_deviation_m``); for ``pcs`` the exact curve.
    """

    label: str
    duration_s: float
    key_times: np.ndarray  # (P,) each phone's target time, seconds
    targets: LineTargets
    trajectories: tuple[Trajectory, ...]
    curves: Curves
    deltas: np.ndarray  # (C, N, 3) the channels' shapes, dense
    non_verbal: object | None = None  # ``preview.gestures.NonVerbal``: the gestures and emotion as the file plays them

    def points(self, t) -> np.ndarray:
        """(len(t), N, 3) posed vertices at times ``t`` (seconds), with the line's gestures and emotion when it has
        them (as exported): their shapes weighted as the file plays them, and the head turned about its pivot."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration_s)
        points = self.curves.rig.points[None] + np.tensordot(self.curves.sample(t), self.deltas, axes=(1, 0))
        return points if self.non_verbal is None else self.non_verbal.pose(points, t)


def _identify(line: ReportLine, context: HeadContext) -> tuple[str, ...]:
    """Each target's viseme: the one whose normalised coordinates it holds (every PC at once)."""
    rest, scale = normalisation(context.basis)
    table = np.array([(context.basis.coords_of(v) - rest) / scale for v in VISEMES]).reshape(len(VISEMES), -1)
    values = np.stack([c.values for c in line.components], axis=1)
    distance = np.linalg.norm(values[:, None, :] - table[None], axis=2)
    if len(values) and distance.min(1).max() > 1e-3:
        raise PreviewError(f"{line.path}: its targets are not the visemes of this head; pass --head with the head it was exported from")
    return tuple(VISEMES[i] for i in distance.argmin(1))


def animate(line: ReportLine, context: HeadContext, setting: Setting = Setting(), fps: float = 60.0) -> Animation:
    """The line on its head: the report's curves, or a re-solve from its phones for another setting.

    A re-solve runs ``export.solve_for_basis`` (what ``export_line`` runs after speech) and the
    channel curves on the report's phones, so ``Setting(line style, 1)`` reproduces the report.
    ``fps``: the curves' frame keys (the curves are exact B-splines whatever it is).
    """
    basis = context.basis
    if setting.style is None:
        targets = LineTargets(0.0, line.duration_s, _identify(line, context), line.components, line.rest, line.scale)
        trajectories, channels = line.trajectories, line.solved_channels
        key_times = line.key_times()
    else:
        preset = ConstraintPreset.load(setting.style or line.style or "normal")
        utterance = Utterance(line.text, line.phones, backend="report")
        phoneme_map = PhonemeMap("report", {p.ipa: p.viseme for p in line.phones}, line.path)
        seal, _ = line_directions(ExportOptions(basis=line.basis), preset, context)  # the seal rule, as the bake had it
        targets, solved, channels = solve_for_basis(line.basis, utterance, phoneme_map, basis, preset, line.id, rate=line.rate * setting.rate,
                                                    directions=seal)
        trajectories = tuple(solved)
        key_times = line.key_times(setting.rate)
    curves = line_curves(list(trajectories), context, targets, CurveOptions(basis=line.basis, fps=fps), channels)
    n = len(curves.rig.points)
    deltas = np.stack([curves.rig.shape(name).dense(n) for name in curves.channels]) if curves.channels else np.zeros((0, n, 3))
    non_verbal = None
    if setting.style is None and (line.gestures or line.emotion):  # as exported: the file's gestures (a re-solve has none)
        from .gestures import non_verbal as read_non_verbal

        non_verbal = read_non_verbal(line, context.head)
    return Animation(setting.label(line.style), targets.end - targets.start, key_times, targets, trajectories, curves, deltas,
                     non_verbal)
