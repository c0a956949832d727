"""A baked line read back from its ``ID.report.json``, and the head posed by its curves.

The report holds everything the curves need: per PC the B-spline's knots and coefficients, the
targets with their ranges, the solve reports, the normalisation back to PC coordinates, the phones
and the output files. The head comes from ``--head`` or, for the default ``visemes`` basis, from the
line's own ``.glb`` / ``.gltf`` / USD head layer, which carry the head with all its shapes.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import PreviewError
from ..head.context import HeadContext, HeadSpec
from ..head.visemes import VISEMES
from ..line.curves import CurveOptions, Curves, line_curves
from ..line.export import solve_for_basis
from ..speech.model import Phone, Utterance
from ..targets.build import LineTargets, normalisation
from ..targets.keys import CLOSURE_FRACTION, STOPS, KeyOptions, PhonemeMap
from ..targets.presets import ConstraintPreset
from ..trajectory.joint import ChannelSolution
from ..trajectory.problem import Component
from ..trajectory.solve import SolveReport, Trajectory

LEAD_S = KeyOptions().lead_s  # export_line's rest before the first phone and after the last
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
        In the utterance's time (as the report gives them); the line's time is
        ``(utterance time + LEAD_S) / rate``.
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

    @property
    def audio(self) -> Path | None:
        return self.outputs.get("wav")

    def phone_spans(self, rate: float = 1.0) -> np.ndarray:
        """(P, 2) start and end of each phone in the line's time at ``rate`` × the line's own."""
        return (np.array([[p.start, p.end] for p in self.phones]).reshape(-1, 2) + LEAD_S) / (self.rate * rate)

    def key_times(self, rate: float = 1.0) -> np.ndarray:
        """(P,) line time of each phone's target at ``rate`` × the line's own: its centre, its closure for stops."""
        at = np.array([p.start + (CLOSURE_FRACTION if p.ipa in STOPS else 0.5) * (p.end - p.start) for p in self.phones])
        return (at + LEAD_S) / (self.rate * rate)


def _broken(path: Path, pointer: str, what: str) -> PreviewError:
    return PreviewError(f"{path}: {pointer}: {what}; this is not a report written by assetgen export or bake — re-export the line")


def read_report(path: Path | str) -> ReportLine:
    """Read ``ID.report.json``.

    Raises
    ------
    PreviewError
        The file is missing or unreadable, not JSON, or misses a field the preview needs (named by
        its JSON pointer).
    """
    path = Path(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PreviewError(f"{path}: no such report; pass an ID.report.json, a line folder or a dialogue script") from None
    except (OSError, UnicodeDecodeError) as error:
        raise PreviewError(f"{path}: cannot read the report ({getattr(error, 'strerror', None) or error}); check the file") from None
    except json.JSONDecodeError as error:
        raise PreviewError(f"{path}: line {error.lineno} column {error.colno}: invalid JSON ({error.msg}); re-export the line") from None

    def get(container, key, pointer):
        if not isinstance(container, (dict, list)) or (key not in container if isinstance(container, dict) else key >= len(container)):
            raise _broken(path, pointer, "is missing")
        return container[key]

    def array(value, pointer, dims=1):
        try:
            out = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise _broken(path, pointer, "is not a list of numbers") from None
        if out.ndim != dims or not np.all(np.isfinite(out)):
            raise _broken(path, pointer, "is not a list of finite numbers")
        return out

    if not isinstance(document, dict):
        raise _broken(path, "/", "is not a JSON object")
    try:
        phones = tuple(Phone(str(p.get("ipa", "")), float(p["start"]), float(p["end"]), bool(p.get("stressed", False)),
                             viseme=str(p["viseme"])) for p in get(document, "phones", "/phones"))
    except (KeyError, TypeError, ValueError, AttributeError):
        raise _broken(path, "/phones", "needs start, end and viseme per phone") from None
    if unknown := sorted({p.viseme for p in phones} - set(VISEMES)):
        raise _broken(path, "/phones", f"unknown viseme(s) {', '.join(unknown)}")
    if document.get("phones_clock") == "animation":  # back to the utterance's own clock
        clock = float(document.get("rate", 1.0))
        phones = tuple(replace(p, start=p.start * clock - LEAD_S, end=p.end * clock - LEAD_S) for p in phones)
    components, trajectories = [], []
    for j, c in enumerate(get(document, "components", "/components")):
        where = f"/components/{j}"
        knots, coefficients = array(get(c, "knots", f"{where}/knots"), f"{where}/knots"), array(get(c, "coefficients", f"{where}/coefficients"), f"{where}/coefficients")
        if len(knots) != len(coefficients) + 4:
            raise _broken(path, where, f"{len(knots)} knots for {len(coefficients)} coefficients (a cubic needs 4 more knots)")
        rows = get(c, "targets", f"{where}/targets")
        fields = {k: array([get(t, k, f"{where}/targets/{i}/{k}") for i, t in enumerate(rows)], f"{where}/targets")
                  for k in ("time", "value", "weight", "lo", "hi")}
        solve = get(get(document, "solve", "/solve"), j, f"/solve/{j}")
        try:
            recorded = {k: (tuple(v) if isinstance(v, list) else v) for k, v in solve.items()}
            recorded["kkt"] = tuple(dict(recorded.get("kkt", {})).items())
            report = SolveReport(**recorded, solve_ms=0.0)
        except TypeError as error:
            raise _broken(path, f"/solve/{j}", f"does not match a solve report ({error})") from None
        gamma = float(get(c, "gamma_used", f"{where}/gamma_used"))
        components.append(Component(fields["time"], fields["value"], fields["weight"], fields["lo"], fields["hi"], 0.0, 0.0, gamma))
        trajectories.append(Trajectory(knots, coefficients, report))
    if not components:
        raise _broken(path, "/components", "is empty")
    norm = get(document, "normalisation", "/normalisation")
    rest, scale = (array(get(norm, k, f"/normalisation/{k}"), f"/normalisation/{k}") for k in ("rest", "scale"))
    if len(rest) != len(components) or len(scale) != len(components):
        raise _broken(path, "/normalisation", f"has {len(rest)} PCs for {len(components)} components")
    duration = float(get(document, "duration", "/duration"))
    outputs = {fmt: path.parent / str(get(o, "path", f"/outputs/{fmt}/path")) for fmt, o in get(document, "outputs", "/outputs").items()}
    basis = get(document, "basis", "/basis")
    if basis not in ("visemes", "pcs"):
        raise _broken(path, "/basis", f"'{basis}' is neither visemes nor pcs")
    solved = None
    if basis == "visemes":
        joint = get(document, "viseme_channels", "/viseme_channels")
        if not isinstance(joint, dict):
            raise _broken(path, "/viseme_channels", "is missing (a report from before the joint solve)")
        knots = array(get(joint, "knots", "/viseme_channels/knots"), "/viseme_channels/knots")
        control = np.asarray(get(joint, "coefficients", "/viseme_channels/coefficients"), dtype=np.float64).T
        if control.ndim != 2 or len(control) != len(knots) - 4:
            raise _broken(path, "/viseme_channels/coefficients", f"holds {control.shape} values for {len(knots)} knots")
        solved = ChannelSolution(knots, control, list(trajectories), float(joint.get("gamma_scale", 1.0)),
                                 str(joint.get("policy", "none")), "report")
    spoken = phones[-1].end + 2 * LEAD_S if phones else duration
    # the export's own rate and style when the report records them; older reports: inferred from the duration
    rate = float(document["rate"]) if "rate" in document else round(spoken / duration, 5) if duration > 0 else 1.0
    return ReportLine(path=path, id=str(get(document, "id", "/id")), text=str(document.get("text", "")), duration_s=duration,
                      phones=phones, rate=rate, style=document.get("style"), trajectories=tuple(trajectories),
                      components=tuple(components), rest=rest, scale=scale, basis=basis,
                      channels=tuple(get(document, "channels", "/channels")), outputs=outputs, solved_channels=solved)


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

    def points(self, t) -> np.ndarray:
        """(len(t), N, 3) posed vertices at times ``t`` (seconds)."""
        weights = self.curves.sample(np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration_s))
        return self.curves.rig.points[None] + np.tensordot(weights, self.deltas, axes=(1, 0))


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
    head, bound, basis = context.head, context.bound, context.basis
    if setting.style is None:
        targets = LineTargets(0.0, line.duration_s, _identify(line, context), line.components, line.rest, line.scale)
        trajectories, channels = line.trajectories, line.solved_channels
        key_times = line.key_times()
    else:
        preset = ConstraintPreset.load(setting.style or line.style or "normal")
        utterance = Utterance(line.text, line.phones, backend="report")
        phoneme_map = PhonemeMap("report", {p.ipa: p.viseme for p in line.phones}, line.path)
        targets, solved, channels = solve_for_basis(line.basis, utterance, phoneme_map, basis, preset, line.id, rate=line.rate * setting.rate)
        trajectories = tuple(solved)
        key_times = line.key_times(setting.rate)
    curves = line_curves(list(trajectories), head, basis, bound, targets, CurveOptions(basis=line.basis, fps=fps), channels)
    n = len(curves.rig.points)
    deltas = np.stack([curves.rig.shape(name).dense(n) for name in curves.channels]) if curves.channels else np.zeros((0, n, 3))
    return Animation(setting.label(line.style), targets.end - targets.start, key_times, targets, trajectories, curves, deltas)
