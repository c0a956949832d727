"""A line's ``ID.report.json``: one model, written by ``export_line`` and read back by the preview.

The report holds everything needed to re-evaluate the line's curves with scipy (per PC the B-spline's knots
and coefficients and the targets it was solved for, the normalisation back to PC coordinates, the joint
solve's viseme channels), with the phones, the solve reports, the levels of detail and the files written.
An export writes the arrays to ``ID.curves.npz`` beside it (``line.arrays``, named by ``outputs.curves``);
the model reads them back, and ``to_dict`` holds them inline.
``LineReport.to_json`` writes it; ``LineReport.read`` checks a file against
``schemas/line_report.schema.json`` before building the model, so a bad field is named by its JSON pointer.
The JSON is a file format users read: its keys, in their order, are the dataclasses' fields.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import orjson

from ..atomic import write_bytes
from ..errors import SchemaError
from ..head.visemes import VISEMES
from ..resources import first_error, pointer
from ..targets.keys import animation_time
from ..trajectory.solve import SolveReport, Trajectory
from .arrays import as_stored

if TYPE_CHECKING:
    from ..formats.usd.avatar import AvatarRig
    from ..trajectory.joint import ChannelSolution
    from ..trajectory.problem import Component

SCHEMA = "line_report"  # schemas/line_report.schema.json
TARGET_FIELDS = ("time", "value", "weight", "lo", "hi")  # the columns of ReportComponent.targets
_T, _V, _W, _LO, _HI = TARGET_FIELDS
CHANNELS_NOTE = ("viseme weight c_v(t) = BSpline(knots, coefficients[v], 3)(t); Neutral = 1 - sum of c_v; each shape "
                 "weight blends the binding's recipes by them")
NORMALISATION_NOTE = "PC coordinate b = rest + scale * BSpline(knots, coefficients, 3)(t)"
_REQUIRED = re.compile(r"^'(.+)' is a required property$")


def _bad(what: str, field: str = "") -> ValueError:
    """A broken part of a report; the reader prefixes the part's JSON pointer (``field`` is relative to it)."""
    return ValueError(f"{'/' + field if field else ''}: {what}")


def _floats(value, ndim: int, field: str) -> np.ndarray:
    """``value`` as a float64 array of ``ndim`` dimensions whose every entry is finite."""
    kind = "list" if ndim == 1 else "table"
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):  # ragged rows, strings
        raise _bad(f"is not a {kind} of numbers", field) from None
    if array.ndim != ndim or not np.isfinite(array).all():
        raise _bad(f"is not a {kind} of finite numbers", field)
    return array


@dataclass(frozen=True)
class ReportPhone:
    """One phone as the report gives it, on the animation's clock (``targets.keys.animation_time``).

    Parameters
    ----------
    ipa : str
        Plain Unicode IPA; '' for silence.
    start, end : float
        Seconds from the line's first frame, the lead rest included.
    stressed : bool
    viseme : str
        One of ``head.visemes.VISEMES``.
    word_index : int
        The word of the line's text it belongs to, from 0, markup excluded; -1 for a pause.
    emphasis : str or None
        Its word's markup level (strong, moderate, reduced, none), None without markup.
    """

    ipa: str
    start: float
    end: float
    stressed: bool
    viseme: str
    word_index: int = -1
    emphasis: str | None = None

    @classmethod
    def of(cls, phone: dict, rate: float, spoken=None) -> ReportPhone:
        """A phone of ``targets.keys.utterance_json`` (utterance clock, to the microsecond) on the animation's clock;
        ``spoken``: the ``speech.model.Phone`` it was made from, whose word and emphasis it keeps."""
        return cls(phone["ipa"], round(animation_time(phone["start"], rate), 6), round(animation_time(phone["end"], rate), 6),
                   phone["stressed"], phone["viseme"], -1 if spoken is None else spoken.word_index,
                   None if spoken is None else spoken.emphasis)

    def to_dict(self) -> dict:
        return {"ipa": self.ipa, "start": self.start, "end": self.end, "stressed": self.stressed, "viseme": self.viseme,
                "word_index": self.word_index, "emphasis": self.emphasis}


@dataclass(frozen=True, eq=False)
class ReportComponent:
    """One PC's solved curve, u(t) = ``BSpline(knots, coefficients, 3)(t)`` in normalised units, and its targets.

    Parameters
    ----------
    knots : (n + 4,) float
        Clamped cubic knots, seconds on the animation's clock.
    coefficients : (n,) float
    gamma_used : float
        The acceleration bound the curve meets.
    targets : (M, 5) float
        Per target its ``TARGET_FIELDS``: time (s), value, weight, lo and hi.
    """

    knots: np.ndarray
    coefficients: np.ndarray
    gamma_used: float
    targets: np.ndarray

    def __post_init__(self) -> None:
        knots, coefficients = _floats(self.knots, 1, "knots"), _floats(self.coefficients, 1, "coefficients")
        if len(knots) != len(coefficients) + 4:
            raise _bad(f"{len(knots)} knots for {len(coefficients)} coefficients (a cubic needs 4 more knots)")
        targets = _floats(self.targets, 2, "targets") if len(self.targets) else np.zeros((0, len(TARGET_FIELDS)))
        if targets.shape[1] != len(TARGET_FIELDS):
            raise _bad(f"has {targets.shape[1]} values per target, not {len(TARGET_FIELDS)} ({', '.join(TARGET_FIELDS)})", "targets")
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "coefficients", coefficients)
        object.__setattr__(self, "targets", targets)

    @classmethod
    def of(cls, trajectory: Trajectory, component: Component) -> ReportComponent:
        """A solved PC and the targets it was solved for, at the precision ``ID.curves.npz`` holds them
        (``arrays.as_stored``: the times exact, the values float32)."""
        values = as_stored([component.values, component.weights, component.lo, component.hi])
        return cls(trajectory.knots, as_stored(trajectory.coefficients), trajectory.report.gamma_used,
                   np.column_stack([component.times, *values]))

    @classmethod
    def from_dict(cls, part: dict) -> ReportComponent:
        return cls(part["knots"], part["coefficients"], part["gamma_used"],
                   [[target[k] for k in TARGET_FIELDS] for target in part["targets"]])

    def to_dict(self) -> dict:
        return {"knots": self.knots.tolist(), "coefficients": self.coefficients.tolist(), "gamma_used": self.gamma_used,
                "targets": [{_T: t, _V: v, _W: w, _LO: lo, _HI: hi} for t, v, w, lo, hi in self.targets.tolist()]}


@dataclass(frozen=True, eq=False)
class VisemeChannels:
    """The joint solve's viseme channels (the ``visemes`` basis): c_v(t) = ``BSpline(knots, coefficients[v], 3)(t)``.

    Parameters
    ----------
    knots : (n + 4,) float
    visemes : tuple of str
        The V channels, every viseme but Neutral (whose weight is 1 - sum of c_v).
    coefficients : (V, n) float
    policy : str
        The infeasibility policy the solve applied ("none" when every constraint held as asked).
    gamma_scale : float
        γ_used / γ on every PC.
    note : str
        How to evaluate the channels, for whoever opens the file.
    """

    knots: np.ndarray
    visemes: tuple[str, ...]
    coefficients: np.ndarray
    policy: str
    gamma_scale: float
    note: str = CHANNELS_NOTE

    def __post_init__(self) -> None:
        knots, coefficients = _floats(self.knots, 1, "knots"), _floats(self.coefficients, 2, "coefficients")
        if coefficients.shape != (len(self.visemes), len(knots) - 4):
            raise _bad(f"holds {coefficients.shape} values for {len(self.visemes)} visemes and {len(knots)} knots "
                       f"(a cubic needs 4 more knots than coefficients)", "coefficients")
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "visemes", tuple(self.visemes))
        object.__setattr__(self, "coefficients", coefficients)

    @classmethod
    def of(cls, channels: ChannelSolution | None) -> VisemeChannels | None:
        """The joint solve's channels; None for a line solved per PC (the ``pcs`` basis)."""
        if channels is None:
            return None
        return cls(channels.knots, VISEMES[1:], as_stored(channels.control.T), channels.policy, channels.gamma_scale)

    @classmethod
    def from_dict(cls, part: dict) -> VisemeChannels:
        return cls(part["knots"], part["visemes"], part["coefficients"], part["policy"], part["gamma_scale"], part["note"])

    def to_dict(self) -> dict:
        return {"knots": self.knots.tolist(), "visemes": list(self.visemes), "coefficients": self.coefficients.tolist(),
                "policy": self.policy, "gamma_scale": self.gamma_scale, "note": self.note}


@dataclass(frozen=True, eq=False)
class Normalisation:
    """PC coordinate b = rest + scale * u, u the normalised curves of the components.

    Parameters
    ----------
    rest, scale : (K,) float
    note : str
    """

    rest: np.ndarray
    scale: np.ndarray
    note: str = NORMALISATION_NOTE

    def __post_init__(self) -> None:
        rest, scale = _floats(self.rest, 1, "rest"), _floats(self.scale, 1, "scale")
        if len(rest) != len(scale):
            raise _bad(f"rest has {len(rest)} values but scale {len(scale)}")
        object.__setattr__(self, "rest", rest)
        object.__setattr__(self, "scale", scale)

    def to_dict(self) -> dict:
        return {"rest": self.rest.tolist(), "scale": self.scale.tolist(), "note": self.note}


@dataclass(frozen=True)
class ReportAvatar:
    """The USD avatar a line's USD files animate in place.

    Parameters
    ----------
    asset : str
        The avatar's file, as given to export.
    prim : str
        Its default prim, which the line layers reference.
    meshes, skeletons : tuple of str
        Paths relative to ``prim``: the meshes with the line's shapes, and the skeletons the line drives.
    """

    asset: str
    prim: str
    meshes: tuple[str, ...]
    skeletons: tuple[str, ...]

    @classmethod
    def of(cls, avatar: AvatarRig | None) -> ReportAvatar | None:
        return None if avatar is None else cls(str(avatar.asset), avatar.prim, tuple(avatar.meshes), tuple(avatar.skeletons))

    def to_dict(self) -> dict:
        return {"asset": self.asset, "prim": self.prim, "meshes": list(self.meshes), "skeletons": list(self.skeletons)}


@dataclass(frozen=True)
class ReportOutput:
    """A file the export wrote: its name beside the report and its sha256 (hex)."""

    path: str
    sha256: str

    @classmethod
    def of(cls, path: Path) -> ReportOutput:
        return cls(path.name, hashlib.sha256(path.read_bytes()).hexdigest())

    def to_dict(self) -> dict:
        return {"path": self.path, "sha256": self.sha256}


def stored_solve(report: SolveReport) -> SolveReport:
    """A PC's solve report with its target errors at the precision ``ID.curves.npz`` holds them."""
    return dataclasses.replace(report, target_errors=tuple(as_stored(report.target_errors).tolist()))


def _solve_report(part: dict) -> SolveReport:
    """A solve entry back as the solver's report (lists as tuples; no timing: a report holds none)."""
    fields = {k: (tuple(v) if isinstance(v, list) else v) for k, v in part.items()}
    return SolveReport(**fields | {"kkt": tuple(part["kkt"].items()), "solve_ms": 0.0})


@dataclass(frozen=True, eq=False)
class LineReport:
    """What ``export_line`` wrote about a line, field by field in the order of ``ID.report.json``.

    Parameters
    ----------
    id, text : str
        The line's file stem and its dialogue.
    duration : float
        Seconds, the rests before and after the phones included.
    phones : tuple of ReportPhone
        On the animation's clock (the file's ``phones_clock``: "animation"): seconds from the first frame.
    solve : tuple of SolveReport
        Per PC, what its solve did; ``solve_ms`` is not written (equal inputs give equal bytes).
    components : tuple of ReportComponent
        Per PC, its curve and its targets.
    viseme_channels : VisemeChannels or None
        The joint solve's channels for the ``visemes`` basis; None for ``pcs``.
    normalisation : Normalisation
        From the components' normalised units to PC coordinates.
    audio_source : str or None
        The recording the WAV was converted from, if any.
    alignment : dict or None
        How well the phones were aligned to the recording (``confidence``, ``cost``, ``low_confidence``),
        when they were.
    warnings : tuple of str
        What the speech front end, the recording's reader or the head's writer noticed.
    usd_avatar : ReportAvatar or None
        The USD avatar the USD files animate in place; None when they play on the line's own head layer.
    mesh : str
        The face mesh the basis was computed on.
    basis : str
        "visemes" or "pcs": what the channels drive.
    style : str
        The constraint style (a shipped name or a preset file).
    rate : float
        The time scale applied to the phones (a synthesizing engine or a recording: 1).
    fps : float
    channels : tuple of str
        The morph targets / blendshapes the curves drive, in order.
    lods : tuple of dict
        Per level of detail its cost and error, as ``lod.measure.LodReport.to_dict`` gives them.
    max_deviation_m, fit_deviation_m : float
        Largest vertex distance of the played mesh from mean + E·b(t), and its part inside the basis; metres.
    weights_clipped : float
        Largest amount a channel weight was clipped to [0, 1].
    outputs : dict of str to ReportOutput
        Format ("glb", "usdc", "head", "wav", ...) → the file beside the report.
    directions : tuple of dict
        Every direction applied (emphasis, pins, edits, seals, intensity, lag): what it asked, whether it held.
    intensity, lag_ms : float
        The line's dials: each target's distance from rest × intensity; the animation leads the audio by lag_ms.
    gestures : dict or None
        A line with gestures (``export --gestures``): ``options``, the ``shapes`` they drive, the ``head`` node or
        joint turned (or null) and its ``pivot``, and every gesture (``kind``, ``time``, ``amount``, ...); the key
        is absent without gestures, so such a report is byte for byte what it was.
    emotion : dict or None
        A line with an emotion layer: its ``spans`` on the line's clock, the ``shapes`` they move and how the seal
        rule takes them (``seal``: "offset"); absent without one.
    """

    PHONES_CLOCK: ClassVar[str] = "animation"

    id: str
    text: str
    duration: float
    phones: tuple[ReportPhone, ...]
    solve: tuple[SolveReport, ...]
    components: tuple[ReportComponent, ...]
    viseme_channels: VisemeChannels | None
    normalisation: Normalisation
    audio_source: str | None
    alignment: dict | None
    warnings: tuple[str, ...]
    usd_avatar: ReportAvatar | None
    mesh: str
    basis: str
    style: str
    rate: float
    fps: float
    channels: tuple[str, ...]
    lods: tuple[dict, ...]
    max_deviation_m: float
    fit_deviation_m: float
    weights_clipped: float
    outputs: dict[str, ReportOutput]
    directions: tuple[dict, ...] = ()
    intensity: float = 1.0
    lag_ms: float = 0.0
    gestures: dict | None = None
    emotion: dict | None = None

    def __post_init__(self) -> None:
        for name in ("phones", "solve", "components", "warnings", "channels", "lods", "directions"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        k = len(self.components)
        if len(self.solve) != k:
            raise _bad(f"has {len(self.solve)} solve reports for {k} components", "solve")
        if len(self.normalisation.rest) != k:
            raise _bad(f"has {len(self.normalisation.rest)} PCs for {k} components", "normalisation")
        if self.basis == "visemes" and self.viseme_channels is None:
            raise _bad("is null, but a line of the visemes basis is solved over the viseme channels", "viseme_channels")

    def to_dict(self) -> dict:
        """The JSON document, as plain lists and dicts."""
        return {
            "id": self.id,
            "text": self.text,
            "duration": self.duration,
            "phones": [p.to_dict() for p in self.phones],
            "phones_clock": self.PHONES_CLOCK,  # seconds from the first frame: (utterance time + the lead rest) / rate
            "solve": [{k: v for k, v in r.to_json().items() if k != "solve_ms"} for r in self.solve],
            "components": [c.to_dict() for c in self.components],
            "viseme_channels": None if self.viseme_channels is None else self.viseme_channels.to_dict(),
            "normalisation": self.normalisation.to_dict(),
            "audio_source": self.audio_source,
            "alignment": self.alignment,
            "warnings": list(self.warnings),
            "usd_avatar": None if self.usd_avatar is None else self.usd_avatar.to_dict(),
            "mesh": self.mesh,
            "basis": self.basis,
            "style": self.style,
            "rate": self.rate,
            "fps": self.fps,
            "channels": list(self.channels),
            "lods": list(self.lods),
            "max_deviation_m": self.max_deviation_m,
            "fit_deviation_m": self.fit_deviation_m,
            "weights_clipped": self.weights_clipped,
            "outputs": {fmt: o.to_dict() for fmt, o in self.outputs.items()},
            "directions": list(self.directions),
            "intensity": self.intensity,
            "lag_ms": self.lag_ms,
            **({} if self.gestures is None else {"gestures": self.gestures}),
            **({} if self.emotion is None else {"emotion": self.emotion}),
        }

    def to_json(self) -> bytes:
        """The bytes of ``ID.report.json``: compact JSON and a newline; without ``components`` and
        ``viseme_channels`` when ``outputs`` has their ``curves`` file (``line.arrays``)."""
        return self._encoded(self.to_dict())

    def _encoded(self, document: dict) -> bytes:
        """``to_json`` of ``document`` (``to_dict``'s), which is left as it is."""
        if "curves" in self.outputs:  # the arrays are in the curves file: the solves' target errors too
            document = {k: v for k, v in document.items() if k not in ("components", "viseme_channels")}
            document["solve"] = [{k: v for k, v in r.items() if k != "target_errors"} for r in document["solve"]]
        return orjson.dumps(document) + b"\n"  # orjson: json took 2 ms for a report's 3,000 floats

    def write(self, path: Path | str) -> Path:
        """Write ``to_json`` to ``path`` atomically."""
        return write_bytes(path, self.to_json())

    def written(self, path: Path | str) -> dict:
        """``write`` to ``path``, returning ``to_dict``: the document is built once for both."""
        document = self.to_dict()
        write_bytes(path, self._encoded(document))
        return document

    @classmethod
    def from_dict(cls, document: object, source: Path | str = "report") -> LineReport:
        """Check a parsed report against ``schemas/line_report.schema.json`` and build the model.

        Raises
        ------
        SchemaError
            ``SOURCE: /json/pointer: what is wrong``, for the first problem found.
        """
        if error := first_error(document, SCHEMA):
            where, message = error
            if missing := _REQUIRED.match(message):  # name the missing field itself, like every other problem
                where, message = [*where, missing[1]], "is missing"
            raise SchemaError(f"{source}: {pointer(where)}: {message}")

        def part(where: str, build):
            try:
                return build()
            except ValueError as problem:  # a check of the part's constructor: its message starts at the part
                raise SchemaError(f"{source}: {where}{problem}") from None

        d = document
        solves = d["solve"]
        if "components" in d:  # a report that holds its arrays inline
            if "viseme_channels" not in d:
                raise SchemaError(f"{source}: /viseme_channels: is missing")
            components = tuple(part(f"/components/{j}", lambda c=c: ReportComponent.from_dict(c)) for j, c in enumerate(d["components"]))
            joint = d["viseme_channels"]
            channels = None if joint is None else part("/viseme_channels", lambda: VisemeChannels.from_dict(joint))
        elif "curves" in d["outputs"]:  # the arrays beside the report
            from .arrays import components_of, read_arrays, target_errors_of

            file = Path(source).parent / d["outputs"]["curves"]["path"]
            arrays = read_arrays(file, source)
            parts, joint = components_of(arrays, source)
            if any("target_errors" not in r for r in solves):
                errors = target_errors_of(arrays, len(solves), source)
                solves = [r if "target_errors" in r else {**r, "target_errors": e} for r, e in zip(solves, errors)]
            components = tuple(part(f"/outputs/curves: component {j}: ", lambda c=c: ReportComponent(**c)) for j, c in enumerate(parts))
            channels = None if joint is None else part("/outputs/curves: viseme channels: ", lambda: VisemeChannels(**joint))
        else:
            raise SchemaError(f"{source}: /components: is missing (and no outputs.curves file holds them)")
        for j, r in enumerate(solves):
            if "target_errors" not in r:
                raise SchemaError(f"{source}: /solve/{j}/target_errors: is missing")
        avatar = d["usd_avatar"]
        return part("", lambda: cls(
            id=d["id"], text=d["text"], duration=d["duration"],
            phones=tuple(ReportPhone(**p) for p in d["phones"]),
            solve=tuple(_solve_report(s) for s in solves),
            components=components, viseme_channels=channels,
            normalisation=part("/normalisation", lambda: Normalisation(**d["normalisation"])),
            audio_source=d["audio_source"], alignment=d["alignment"], warnings=d["warnings"],
            usd_avatar=None if avatar is None else ReportAvatar(**avatar),
            mesh=d["mesh"], basis=d["basis"], style=d["style"], rate=d["rate"], fps=d["fps"], channels=d["channels"],
            lods=d["lods"], max_deviation_m=d["max_deviation_m"], fit_deviation_m=d["fit_deviation_m"],
            weights_clipped=d["weights_clipped"], outputs={fmt: ReportOutput(**o) for fmt, o in d["outputs"].items()},
            directions=tuple(d["directions"]), intensity=d["intensity"], lag_ms=d["lag_ms"], gestures=d.get("gestures"), emotion=d.get("emotion")))

    @classmethod
    def from_json(cls, data: bytes | str, source: Path | str = "report") -> LineReport:
        """Parse the bytes ``to_json`` gives (or text) and check them as ``from_dict`` does.

        Raises
        ------
        SchemaError
            Not UTF-8 JSON, or not a line report: ``SOURCE: /json/pointer: what is wrong``.
        """
        try:
            document = json.loads(data.decode("utf-8") if isinstance(data, bytes) else data)
        except UnicodeDecodeError as error:
            raise SchemaError(f"{source}: byte {error.start}: not UTF-8 text ({error.reason})") from None
        except json.JSONDecodeError as error:
            raise SchemaError(f"{source}: line {error.lineno} column {error.colno}: invalid JSON ({error.msg})") from None
        return cls.from_dict(document, source)

    @classmethod
    def read(cls, path: Path | str) -> LineReport:
        """Read and check ``ID.report.json``.

        Raises
        ------
        OSError
            The file cannot be read (``FileNotFoundError`` when there is none).
        SchemaError
            It is not UTF-8 JSON, or not a line report: ``FILE: /json/pointer: what is wrong``.
        """
        path = Path(path)
        return cls.from_json(path.read_bytes(), path)
