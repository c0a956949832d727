"""Phones → timed visemes: the viseme keys the trajectory targets are built from, and the animation's clock.

A line's animation starts with a rest of ``KeyOptions.lead_s`` before the first phone and plays the phones at
the rate the curves were solved at: utterance time t is animation time ``(t + lead_s) / rate``
(``animation_time``). Export (the report's phones, the audio's leading silence) and the preview (phone
spans, key times) all go through these functions.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import SpeechError
from ..resources import load_json_once, template_path
from ..speech.model import Phone, Utterance

STOPS = frozenset("p b t d k g m".split())  # lips or tongue close first: the target is the closure
CLOSURE_FRACTION = 0.3


@dataclass(frozen=True)
class PhonemeMap:
    language: str
    visemes: dict[str, str]
    source: Path

    @classmethod
    def load(cls, language_or_path: str | Path) -> "PhonemeMap":
        """A shipped map by language tag (es-MX, en-US) or a map file."""
        path = Path(language_or_path)
        if path.suffix != ".json":
            path = template_path("phonemes", f"{language_or_path}.json")
            if not path.is_file():
                shipped = sorted(p.stem for p in path.parent.glob("*.json"))
                raise SpeechError(f"no phoneme map for language '{language_or_path}'; shipped: {', '.join(shipped)}")
        document = load_json_once(path, "phoneme_map")  # every line of a bake loads its map
        return cls(document["language"], dict(document["visemes"]), path)

    def viseme(self, ipa: str) -> str:
        try:
            return self.visemes[ipa]
        except KeyError:
            raise SpeechError(f"phone '{ipa}' has no viseme in {self.source}; add it to the map") from None


@dataclass(frozen=True)
class KeyOptions:
    """lead_s: rest before the first phone and after the last. min_gap_s: targets closer than this merge
    (the heavier viseme, by the style's weights, wins)."""

    lead_s: float = 0.15
    min_gap_s: float = 0.035


def key_time(phone: Phone) -> float:
    """A phone's viseme target on the utterance's clock: its centre, or its closure for stops (p b t d k g m).

    Parameters
    ----------
    phone : Phone
        ``start`` and ``end`` in seconds, on the utterance's clock.

    Returns
    -------
    float
        Seconds on the utterance's clock; ``animation_time`` puts it on the line's.
    """
    return phone.start + (CLOSURE_FRACTION if phone.ipa in STOPS else 0.5) * (phone.end - phone.start)


def animation_time(t, rate: float = 1.0, options: KeyOptions = KeyOptions()):
    """Utterance time → animation time: seconds from the line's first frame, ``(t + lead_s) / rate``.

    Parameters
    ----------
    t : float or ndarray
        Seconds on the utterance's clock (where its phones are; 0 is where its audio starts).
    rate : float
        The time scale the curves were solved at: a ``rules`` line's ``--rate`` (2 plays the phones in
        half the time), 1 for an engine or a recording, which already speak at their pace.
    options : KeyOptions
        ``lead_s``: the rest before the first phone.

    Returns
    -------
    float or ndarray
        Seconds on the animation's clock, the shape of ``t``.
    """
    return (t + options.lead_s) / rate


def utterance_time(t, rate: float = 1.0, options: KeyOptions = KeyOptions()):
    """Animation time → utterance time, the inverse of ``animation_time``: ``t * rate - lead_s``."""
    return t * rate - options.lead_s


def viseme_keys(utterance: Utterance, phoneme_map: PhonemeMap, weights: dict[str, float] | None = None,
                options: KeyOptions = KeyOptions()) -> tuple[list[tuple[str, float]], float]:
    """[(viseme, time_s)] and the line's duration including the rest before and after.

    One key per phone at its centre, or at its closure for stops (p b t d k g m); neighbouring phones of
    the same viseme merge into one key; keys closer than ``min_gap_s`` keep the heavier viseme.
    ``key_emphasis`` gives each key's emphasis level.
    """
    keys = _keys(utterance, phoneme_map, weights, options)
    return [(v, t) for v, t, _, _ in keys], utterance.duration + 2 * options.lead_s


def key_emphasis(utterance: Utterance, phoneme_map: PhonemeMap, weights: dict[str, float] | None = None,
                 options: KeyOptions = KeyOptions()) -> list[str | None]:
    """The emphasis level of every key ``viseme_keys`` gives for the same arguments, in its order: the level
    of the phones it stands for ("strong", "moderate", "reduced", "none"; None for unmarked phones). A key that
    merged phones of several levels takes the most marked of them (``MARKEDNESS``; the first on a tie)."""
    return [level for _, _, _, level in _keys(utterance, phoneme_map, weights, options)]


MARKEDNESS = {None: 0, "none": 1, "moderate": 1, "reduced": 2, "strong": 2}  # how far a level moves a key from its style


def _marked(a: str | None, b: str | None) -> str | None:
    return b if MARKEDNESS.get(b, 0) > MARKEDNESS.get(a, 0) else a


def _keys(utterance: Utterance, phoneme_map: PhonemeMap, weights: dict[str, float] | None,
          options: KeyOptions) -> list[tuple[str, float, float, str | None]]:
    """[(viseme, time_s, phone length, emphasis)] of ``viseme_keys``."""
    keys: list[tuple[str, float, float, str | None]] = []  # viseme, time, phone length, emphasis
    for phone in utterance.phones:
        viseme = phone.viseme or phoneme_map.viseme(phone.ipa)
        length = phone.end - phone.start
        at = key_time(phone) + options.lead_s  # the rate is applied by the targets (build_targets)
        if keys and keys[-1][0] == viseme:
            v, t, l, level = keys[-1]
            keys[-1] = (v, (t * l + at * length) / max(l + length, 1e-9), l + length, _marked(level, phone.emphasis))
            continue
        keys.append((viseme, at, length, phone.emphasis))
    weight = (weights or {}).get
    merged: list[tuple[str, float, float, str | None]] = []
    for key in keys:
        if merged and key[1] - merged[-1][1] < options.min_gap_s:
            if (weight(key[0], 1.0), key[2]) > (weight(merged[-1][0], 1.0), merged[-1][2]):
                merged[-1] = key
            continue
        merged.append(key)
    return merged


def utterance_json(utterance: Utterance, phoneme_map: PhonemeMap, audio: str | None = None) -> dict:
    """What ``assetgen phonemes --json`` prints for one utterance."""
    return {
        "text": utterance.text,
        "phones": [{"ipa": p.ipa, "start": round(p.start, 6), "end": round(p.end, 6), "stressed": p.stressed,
                    "viseme": p.viseme or phoneme_map.viseme(p.ipa)} for p in utterance.phones],
        "duration": round(utterance.duration, 6),
        "audio": audio,
        "backend": utterance.backend,
        "warnings": list(utterance.warnings),
        **({"alignment": utterance.alignment} if utterance.alignment else {}),
    }
