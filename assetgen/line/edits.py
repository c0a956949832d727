"""Edits from a DCC, kept across re-bakes: what an animator changed in a baked line's weight curves, anchored
to the line's phones so that the next solve can hold it wherever those phones fall.

``capture_edits(BASELINE, EDITED)`` reads the weights animation of the baked line (the file ``export`` or
``bake`` wrote, with its ``ID.report.json`` beside it) and of the same file after the animator re-exported it
(glTF or USD), compares them at the edited file's own keys and records every changed shape weight as spans of
two kinds, as FaceFX has them: *owned* (the edited values replace the solve there) and *offset* (the change
rides on whatever the solver makes next time). Each sample is stored as (phone index, fraction within that
phone) plus the phone's ipa and word, in ``LINE.edits.json`` (``schemas/line_edits.schema.json``).

``resolve(edits, phones)`` puts the anchors on a line's phones as they are timed now (another style or rate,
a recording); ``targets.edits.edit_rows`` turns the result into the joint solve's constraints. A span whose
phone is gone, or whose shape the head no longer has, is kept in the file and reported, never dropped.
"""
from __future__ import annotations

import difflib
import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..errors import EditsError, SchemaError
from ..formats import read_weights
from ..resources import load_json, validate
from ..targets.edits import KINDS, ResolvedSpan
from ..targets.keys import animation_time
from .report import LineReport

SCHEMA = "line_edits"  # schemas/line_edits.schema.json
SCHEMA_VERSION = 1
DIGITS = 6  # fractions, values and times in the file: a microsecond of a 0.1-s phone
# an edited animation this much longer or shorter than the baked one was re-timed, not edited (Blender's glTF
# export ends at its last whole frame, up to 1/24 s early)
CLOCK_SLACK, CLOCK_SLACK_S = 0.05, 0.1


@dataclass(frozen=True)
class CaptureOptions:
    """How a change is told from the DCC's round-off.

    mode : "owned" (the edited values replace the solve) or "offset" (the change is added to the next solve)
    threshold : a key counts as changed where |edited − baseline| exceeds this (a weight)
    min_keys : ... on at least this many consecutive keys of the edited file
    merge_s : changed stretches closer than this (seconds) are one span
    pad_keys : keys added on each side of a span, where the edited curve meets the baseline again
    """

    mode: str = "owned"
    threshold: float = 0.01
    min_keys: int = 2
    merge_s: float = 0.05
    pad_keys: int = 1


@dataclass(frozen=True)
class EditPhone:
    """A phone as the edits see it: ipa ('' for silence), start and end on the animation clock (seconds), and
    the word of the line it belongs to (``speech.model.Phone.word_index``: -1 for a pause; None when the source
    does not say)."""

    ipa: str
    start: float
    end: float
    word: int | None = None

    @classmethod
    def of(cls, phone) -> EditPhone:
        """From a ``ReportPhone``, a ``speech.model.Phone`` already on the animation clock, or a dict of either."""
        def get(key: str):
            return phone.get(key) if isinstance(phone, Mapping) else getattr(phone, key, None)

        word = get("word")  # an EditPhone's; a speech Phone's ``word`` is the word's text, its index ``word_index``
        if not isinstance(word, int):
            word = get("word_index")
        return cls(str(get("ipa")), float(get("start")), float(get("end")), None if word is None else int(word))

    def to_dict(self) -> dict:
        return {"ipa": self.ipa, "start": self.start, "end": self.end, "word": self.word}


def line_phones(utterance, rate: float = 1.0) -> tuple[EditPhone, ...]:
    """An utterance's phones (utterance clock) on the animation clock, words kept: what ``resolve`` takes."""
    return tuple(EditPhone(p.ipa, round(float(animation_time(p.start, rate)), DIGITS), round(float(animation_time(p.end, rate)), DIGITS),
                           getattr(p, "word_index", None)) for p in utterance.phones)


@dataclass(frozen=True)
class Anchor:
    """A time as a place in the line: ``fraction`` of the way through phone ``phone`` (below 0 or above 1 in the
    rests before the first phone and after the last). ``ipa`` and ``word`` are the phone's, to match it again;
    ``time`` is where it was on the baseline's clock, for the reader only."""

    phone: int
    fraction: float
    ipa: str
    word: int | None
    time: float

    def to_dict(self) -> dict:
        return {"phone": self.phone, "fraction": self.fraction, "ipa": self.ipa, "word": self.word, "time": self.time}

    @classmethod
    def from_dict(cls, part: dict) -> Anchor:
        return cls(part["phone"], part["fraction"], part["ipa"], part["word"], part["time"])


@dataclass(frozen=True, eq=False)
class EditSpan:
    """One changed stretch of one shape weight.

    Parameters
    ----------
    shape : str
        The morph target / blendshape, by name.
    kind : str
        "owned" or "offset" (``targets.edits.KINDS``).
    start, end : Anchor
        Where the span begins and ends (its first and last sample, the padding keys included).
    samples : tuple of Anchor
        The edited file's keys inside the span, in time order.
    values : (n,) float
        Per sample the edited weight (owned) or edited − baseline (offset).
    change : float
        The largest |edited − baseline| in the span, for whoever reads the file.
    """

    shape: str
    kind: str
    start: Anchor
    end: Anchor
    samples: tuple[Anchor, ...]
    values: np.ndarray
    change: float

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=np.float64)
        if values.shape != (len(self.samples),):
            raise ValueError(f"span of '{self.shape}': {len(self.samples)} samples but {values.shape} values")
        object.__setattr__(self, "samples", tuple(self.samples))
        object.__setattr__(self, "values", values)

    @property
    def anchors(self) -> tuple[Anchor, ...]:
        return (self.start, *self.samples, self.end)

    def to_dict(self) -> dict:
        return {"shape": self.shape, "kind": self.kind, "change": self.change, "start": self.start.to_dict(),
                "end": self.end.to_dict(),
                "samples": [{**a.to_dict(), "value": v} for a, v in zip(self.samples, self.values.tolist())]}

    @classmethod
    def from_dict(cls, part: dict) -> EditSpan:
        return cls(part["shape"], part["kind"], Anchor.from_dict(part["start"]), Anchor.from_dict(part["end"]),
                   tuple(Anchor.from_dict(s) for s in part["samples"]), [s["value"] for s in part["samples"]], part["change"])


@dataclass(frozen=True, eq=False)
class LineEdits:
    """``LINE.edits.json``: a line's phones as they were when the edits were made, and the edits on them.

    Parameters
    ----------
    line : str
        The line's id (its report's).
    baseline, edited : str
        The files compared, as given.
    phones : tuple of EditPhone
        The baseline's phones, on its animation clock.
    spans : tuple of EditSpan
        In the order of the shapes, then of time.
    notes : tuple of str
        What the capture noticed (a shape the edited file lacks, a baseline its report does not describe).
    """

    line: str
    baseline: str
    edited: str
    phones: tuple[EditPhone, ...]
    spans: tuple[EditSpan, ...]
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("phones", "spans", "notes"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

    def to_dict(self) -> dict:
        return {"schema_version": SCHEMA_VERSION, "line": self.line, "baseline": self.baseline, "edited": self.edited,
                "phones_clock": LineReport.PHONES_CLOCK, "notes": list(self.notes),
                "phones": [p.to_dict() for p in self.phones], "spans": [s.to_dict() for s in self.spans]}

    def to_json(self) -> str:
        """The file's text: one phone, and one sample, a line (an edit reads as a diff)."""
        def dumps(value) -> str:
            return json.dumps(value, ensure_ascii=False, allow_nan=False)

        def fields(part: dict, skip: str) -> str:
            return ", ".join(f"{dumps(k)}: {dumps(v)}" for k, v in part.items() if k != skip)

        def rows(items: list[str], indent: str) -> str:
            return "[" + ",".join(f"\n{indent}{item}" for item in items) + "]"

        document = self.to_dict()
        spans = [f"{{{fields(span, 'samples')},\n   \"samples\": {rows([dumps(s) for s in span['samples']], '    ')}}}"
                 for span in document["spans"]]
        head = ",\n ".join(f"{dumps(k)}: {dumps(v)}" for k, v in document.items() if k not in ("phones", "spans"))
        return (f"{{{head},\n \"phones\": {rows([dumps(p) for p in document['phones']], '  ')},\n"
                f" \"spans\": {rows(spans, '  ')}}}\n")

    def write(self, path: Path | str) -> Path:
        """Write ``to_json`` to ``path`` atomically (checked against the schema first: a bad file is never written)."""
        text = self.to_json()
        validate(json.loads(text), SCHEMA, path)
        return write_text(path, text)

    @classmethod
    def from_dict(cls, document: dict, source: Path | str = "edits") -> LineEdits:
        """Build the model from a document that passed the schema, checking what the schema cannot: every
        anchor names a phone of the file's own list, by its index, ipa and word.

        Raises
        ------
        SchemaError
            ``SOURCE: /json/pointer: what is wrong``.
        """
        phones = tuple(EditPhone(p["ipa"], p["start"], p["end"], p["word"]) for p in document["phones"])
        for s, span in enumerate(document["spans"]):
            where = [("start", span["start"]), ("end", span["end"])] + [(f"samples/{k}", a) for k, a in enumerate(span["samples"])]
            for name, anchor in where:
                at = f"/spans/{s}/{name}"
                if anchor["phone"] >= len(phones):
                    raise SchemaError(f"{source}: {at}/phone: {anchor['phone']} is past the file's {len(phones)} phones")
                phone = phones[anchor["phone"]]
                if (anchor["ipa"], anchor["word"]) != (phone.ipa, phone.word):
                    raise SchemaError(f"{source}: {at}: phone {anchor['phone']} is '{phone.ipa}' (word {phone.word}) in "
                                      f"/phones, not '{anchor['ipa']}' (word {anchor['word']})")
        return cls(document["line"], document["baseline"], document["edited"], phones,
                   tuple(EditSpan.from_dict(s) for s in document["spans"]), tuple(document["notes"]))

    @classmethod
    def read(cls, path: Path | str) -> LineEdits:
        """Read and check ``LINE.edits.json`` (``schemas/line_edits.schema.json``).

        Raises
        ------
        SchemaError
            Not JSON, not an edits file, or an anchor that names no phone of it: ``FILE: /json/pointer: ...``.
        """
        return cls.from_dict(load_json(Path(path), SCHEMA), path)


# ---------------------------------------------------------------------------------------------------------
# the weights animation of a glTF or USD file


# ---------------------------------------------------------------------------------------------------------
# capture


def anchor(t: float, phones: Sequence[EditPhone]) -> Anchor:
    """``t`` (seconds) as a fraction of the phone it falls in; in a gap, of the nearer phone; before the first
    phone or after the last, of that phone (a fraction below 0 or above 1). Phones of no length are skipped."""
    timed = [i for i, p in enumerate(phones) if p.end > p.start]
    if not timed:
        raise EditsError("the line has no timed phones to anchor edits to")
    starts = np.array([phones[i].start for i in timed])
    k = max(int(np.searchsorted(starts, t, side="right")) - 1, 0)
    if k + 1 < len(timed) and t > phones[timed[k]].end and t - phones[timed[k]].end > phones[timed[k + 1]].start - t:
        k += 1
    i = timed[k]
    phone = phones[i]
    return Anchor(i, round(float((t - phone.start) / (phone.end - phone.start)), DIGITS), phone.ipa, phone.word, round(float(t), DIGITS))


def changed_stretches(change: np.ndarray, times: np.ndarray, options: CaptureOptions = CaptureOptions()) -> list[tuple[int, int]]:
    """(first, last) key indices of each span of one shape: keys where |change| > threshold on at least
    ``min_keys`` consecutive keys, stretches closer than ``merge_s`` joined, each padded by ``pad_keys``."""
    above = np.abs(change) > options.threshold
    edges = np.flatnonzero(np.diff(np.concatenate([[0], above.astype(np.int8), [0]])))
    runs = [(a, b - 1) for a, b in zip(edges[::2], edges[1::2]) if b - a >= options.min_keys]
    spans: list[list[int]] = []
    for first, last in runs:
        if spans and times[first] - times[spans[-1][1]] < options.merge_s:
            spans[-1][1] = last
        else:
            spans.append([first, last])
    padded: list[list[int]] = []
    for first, last in spans:
        first, last = max(first - options.pad_keys, 0), min(last + options.pad_keys, len(times) - 1)
        if padded and first <= padded[-1][1]:  # sparse keys: the padding met the previous span's
            padded[-1][1] = last
        else:
            padded.append([first, last])
    return [(first, last) for first, last in padded]


def report_beside(baseline: Path | str) -> Path:
    """``ID.report.json`` beside a baked line's file ``ID.glb`` (``.gltf``, ``.usda``, ``.usdc``, ``.usdz``)."""
    baseline = Path(baseline)
    return baseline.with_name(f"{baseline.stem}.report.json")


def capture_edits(baseline: Path | str, edited: Path | str, options: CaptureOptions = CaptureOptions(),
                  report: Path | str | None = None) -> LineEdits:
    """What the animator changed: ``edited`` against ``baseline``, as spans anchored to the baseline's phones.

    The two are compared at the edited file's own keys (a DCC may resample at its frame rate, 24 fps in
    Blender, and play LINEAR between; comparing anywhere else would count its interpolation as edits), the
    baseline played there as its sampler says. Shapes are matched by name; the animation and mesh are found
    as ``read_weights`` says.

    Parameters
    ----------
    baseline : path
        The baked line (GLB/glTF/USD written by ``export`` or ``bake``).
    edited : path
        The same line after the animator re-exported it (glTF or USD).
    options : CaptureOptions
    report : path, optional
        The baseline's report (default: ``ID.report.json`` beside it).

    Raises
    ------
    EditsError
        No report beside the baseline, or a file without a weights animation.
    """
    if options.mode not in KINDS:
        raise EditsError(f"edit mode '{options.mode}' is not one of {', '.join(KINDS)}")
    baseline, edited = Path(baseline), Path(edited)
    report_path = Path(report) if report else report_beside(baseline)
    try:
        line = LineReport.read(report_path)
    except FileNotFoundError:
        raise EditsError(f"{baseline}: no {report_path.name} beside it; pass the line's report (--report FILE)") from None
    except OSError as error:
        raise EditsError(f"{report_path}: cannot read ({error.strerror})") from None
    phones = tuple(EditPhone.of(p) for p in line.phones)
    base = read_weights(baseline, line.channels, line.mesh, line.id)
    edit = read_weights(edited, line.channels, line.mesh, line.id)
    notes = []
    if missing := [c for c in line.channels if c not in base.names]:
        raise EditsError(f"{baseline}: its weights animation lacks {', '.join(missing)}, which {report_path.name} names; "
                         "pass the line's own file and report")
    digest = hashlib.sha256(baseline.read_bytes()).hexdigest()
    if all(o.sha256 != digest for o in line.outputs.values()):
        notes.append(f"{baseline.name} is not the file {report_path.name} describes (re-baked or edited since?); "
                     "the edits are measured against it as it is")
    notes += [f"'{n}' is not in {edited.name}; its curve is left as baked" for n in base.names if n not in edit.names]
    lasts, baked = edit.times[-1] - edit.times[0], base.times[-1] - base.times[0]
    if abs(lasts - baked) > max(CLOCK_SLACK * baked, CLOCK_SLACK_S):  # a frame rate taken for another: every key moved
        raise EditsError(f"{edited}: its animation lasts {lasts:.3f} s, the baked line {baked:.3f} s; it was re-timed on "
                         f"the way (a DCC that read the line at another frame rate): re-export it at the line's "
                         f"{line.fps:g} fps (Blender: set the scene's frame rate to {line.fps:g} before importing a USD line)")
    inside = (edit.times >= -1e-6) & (edit.times <= line.duration + 1e-6)
    times = edit.times[inside]
    base_at = base.at(times)
    spans = []
    for name in list(base.names) + [n for n in edit.names if n not in base.names]:
        if name not in edit.names:
            continue
        edited_values = edit.values[inside, edit.names.index(name)]
        # a shape the baseline does not animate is at rest (0) there
        baseline_values = base_at[:, base.names.index(name)] if name in base.names else np.zeros(len(times))
        change = edited_values - baseline_values
        for first, last in changed_stretches(change, times, options):
            at = [anchor(t, phones) for t in times[first:last + 1]]
            values = edited_values if options.mode == "owned" else change
            spans.append(EditSpan(name, options.mode, at[0], at[-1], tuple(at), np.round(values[first:last + 1], DIGITS),
                                  round(float(np.abs(change[first:last + 1]).max()), DIGITS)))
    return LineEdits(line.id, str(baseline), str(edited), phones, tuple(spans), tuple(notes))


# ---------------------------------------------------------------------------------------------------------
# resolution on the line as it is timed now


@dataclass(frozen=True)
class Unresolved:
    """A span of the file that cannot be put on the line now: its index, its shape and why."""

    span: int
    shape: str
    reason: str


@dataclass(frozen=True, eq=False)
class Resolution:
    """``spans``: the edits on the line's clock, for ``targets.edits.edit_rows``; ``unresolved``: the others,
    kept in the file, to be reported (``messages``)."""

    spans: tuple[ResolvedSpan, ...]
    unresolved: tuple[Unresolved, ...]

    def messages(self, line: str = "line") -> list[str]:
        return [f"{line}: edit {u.span} of '{u.shape}' is not applied: {u.reason}" for u in self.unresolved]


def match_phones(old: Sequence[EditPhone], new: Sequence[EditPhone]) -> np.ndarray:
    """(len(old),) the index in ``new`` of each of ``old``'s phones, -1 where it is gone.

    The same ipa sequence: phone for phone. Otherwise the two sequences are aligned (``difflib``, in order) on
    (ipa, word) when both number the words of every phone spoken, else on ipa alone (a source that does not know
    its words gives -1), and a phone maps where the alignment matches it.
    """
    if [p.ipa for p in old] == [p.ipa for p in new]:
        return np.arange(len(old))
    words = all(p.word is not None and (p.word >= 0 or p.ipa == "") for p in (*old, *new))
    key = (lambda p: (p.ipa, p.word)) if words else (lambda p: p.ipa)
    mapping = np.full(len(old), -1)
    matcher = difflib.SequenceMatcher(None, [key(p) for p in old], [key(p) for p in new], autojunk=False)
    for a, b, size in matcher.get_matching_blocks():
        mapping[a:a + size] = np.arange(b, b + size)
    return mapping


def resolve(edits: LineEdits, phones: Sequence, shapes: Sequence[str] | None = None) -> Resolution:
    """Put every span's anchors on ``phones``: time = start + fraction × (end − start) of the phone each anchor
    now matches (``match_phones``).

    Parameters
    ----------
    edits : LineEdits
    phones : sequence
        The line's phones now, on the animation clock: ``EditPhone`` (``line_phones``), ``ReportPhone`` or
        dicts with ipa, start, end and, when known, word_index.
    shapes : sequence of str, optional
        The shapes the line's channels drive (``VisemeFit.names``); a span of another is unresolved.

    Returns
    -------
    Resolution
        ``spans`` (``targets.edits.ResolvedSpan``: shape, kind, times, values, span index) and ``unresolved``:
        a span whose phone is gone, whose shape the head lacks, or whose phones now run backwards.
    """
    new = [p if isinstance(p, EditPhone) else EditPhone.of(p) for p in phones]
    mapping = match_phones(edits.phones, new)
    known = None if shapes is None else set(shapes)
    spans, unresolved = [], []
    for k, span in enumerate(edits.spans):
        if known is not None and span.shape not in known:
            unresolved.append(Unresolved(k, span.shape, f"the head has no channel '{span.shape}'"))
            continue
        gone = next((a for a in span.anchors if mapping[a.phone] < 0), None)
        if gone is not None:
            word = "" if gone.word is None else f" of word {gone.word}"
            unresolved.append(Unresolved(k, span.shape, f"its phone {gone.phone} '{gone.ipa}'{word} is not in the line now"))
            continue
        times = np.array([new[mapping[a.phone]].start + a.fraction * (new[mapping[a.phone]].end - new[mapping[a.phone]].start)
                          for a in span.samples])
        if not np.all(np.diff(times) > 0):
            unresolved.append(Unresolved(k, span.shape, "its phones are now out of order or of no length"))
            continue
        spans.append(ResolvedSpan(span.shape, span.kind, times, span.values, k))
    return Resolution(tuple(spans), tuple(unresolved))
