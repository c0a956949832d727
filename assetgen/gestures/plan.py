"""A line's gestures, planned from its timed phones: when each blink, brow raise, nod and saccade happens and how
much (``plan_gestures``). Pure and seeded: the same phones, line id and seed give the same plan.

- **Blinks**, about ``blink_rate`` a minute: each next blink is wanted one mean interval (± 30 %) after the last,
  and snapped to the nearest pause (its onset) or phrase end within ±45 % of that interval, else to a stressed
  syllable, else left where it is. People blink at pauses and phrase boundaries and on stressed syllables. Biphasic:
  the lid closes in 80–100 ms, holds 20–40 ms and opens in 150–250 ms. A blink whose closing and hold would
  overlap a lip closure (/p b m/) moves to just after it.
- **Brows** rise on each emphasized word (markup: strong 0.8, moderate 0.6), on a question's last word (0.7, held
  to its end: the rising end) and on about a third of the phrase-final stressed syllables (0.35–0.5); a raise
  within 0.6 s of a stronger one is left out.
- **Nods** (head pitch, chin down) on emphasized words' stressed vowels (3°) and half the phrase-final stressed
  syllables (1.5–2.5°), at least 0.8 s apart, leading the vowel by 50 ms. A brow raise or a nod that would not be
  over by the line's end is shortened (its hold, then its release down to 0.15 s) or left out: the face rests at
  both ends, as the mouth does. An idle **sway** of at most 1.5° yaw and
  0.8° pitch and roll runs under the whole line (``envelope.sway``).
- **Gaze** (optional): a small saccade every 1–3 s, to a point within 0.35 of the look shapes' range, in 40 ms.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace

import numpy as np

from ..speech.model import Phone
from .options import GestureOptions

BILABIALS = frozenset({"p", "b", "m"})
PAUSE_S = 0.1  # a silence at least this long is a pause
MIN_BLINK_GAP_S = 1.0


@dataclass(frozen=True)
class Gesture:
    """One gesture on the animation's clock.

    kind : "blink", "brow", "nod", "sway" or "gaze"
    time : seconds from the first frame where it starts (its onset)
    amount : blink and brow: the weight at its peak (0–1); nod and sway: degrees; gaze: the look weight
    attack, hold, release : seconds (a blink's close, hold and open)
    why : what placed it ("pause", "phrase_end", "stress", "emphasis", "question", "free", "idle")
    params : kind-specific numbers (gaze: yaw and pitch; sway: its frequencies and phases)
    """

    kind: str
    time: float
    amount: float
    attack: float = 0.0
    hold: float = 0.0
    release: float = 0.0
    why: str = ""
    params: tuple[float, ...] = ()

    @property
    def end(self) -> float:
        return self.time + self.attack + self.hold + self.release

    def to_dict(self) -> dict:
        out = {"kind": self.kind, "time": round(self.time, 6), "amount": round(self.amount, 6)}
        if self.kind != "sway":
            out.update(attack=round(self.attack, 6), hold=round(self.hold, 6), release=round(self.release, 6))
        out["why"] = self.why
        if self.params:  # the sway's frequencies and phases, a saccade's target: what a reader needs to replay it
            out["params"] = [float(v) for v in self.params]
        return out

    @classmethod
    def from_dict(cls, entry: dict) -> "Gesture":
        """A gesture as a report lists it (``to_dict``): what ``preview`` replays (a sway lasts the line)."""
        return cls(entry["kind"], entry["time"], entry["amount"], entry.get("attack", 0.0), entry.get("hold", 0.0),
                   entry.get("release", 0.0), entry.get("why", ""), tuple(entry.get("params", ())))


def line_seed(line_id: str, seed: int) -> int:
    """The line's random stream: the same line id and seed always give the same gestures."""
    return int.from_bytes(hashlib.sha256(f"{line_id}\0{seed}".encode()).digest()[:8], "little")


@dataclass(frozen=True)
class _Speech:
    """What the planner reads of the phones: pauses, phrase ends, stressed syllables, closures, words."""

    pauses: list[tuple[float, float]]
    phrase_ends: list[float]
    stressed: list[tuple[float, float, int]]  # (vowel start, end, word index)
    phrase_final: list[tuple[float, float, int]]  # the last stressed vowel of each phrase
    closures: list[tuple[float, float]]
    emphasized: list[tuple[float, float, str]]  # per emphasized word: its stressed (or first) vowel, level
    questions: list[tuple[float, float]]  # a question's last word: its stressed vowel's start, the word's end


def _read(phones: tuple[Phone, ...], words: tuple[str, ...]) -> _Speech:
    pauses = [(p.start, p.end) for p in phones if p.is_silence and p.end - p.start >= PAUSE_S]
    spoken = [p for p in phones if not p.is_silence]
    phrase_ends, phrase_final, stressed = [], [], []
    last_stressed = None
    for k, p in enumerate(phones):
        if p.is_silence:
            continue
        if p.stressed:
            stressed.append((p.start, p.end, p.word_index))
            last_stressed = (p.start, p.end, p.word_index)
        after = phones[k + 1] if k + 1 < len(phones) else None
        if after is None or (after.is_silence and after.end - after.start >= PAUSE_S):
            phrase_ends.append(p.end)
            if last_stressed is not None:
                phrase_final.append(last_stressed)
            last_stressed = None
    closures = [(p.start, p.end) for p in spoken if p.ipa in BILABIALS or p.viseme == "B.M.P"]
    by_word: dict[int, list[Phone]] = {}
    for p in spoken:
        if p.word_index >= 0:
            by_word.setdefault(p.word_index, []).append(p)

    def nucleus(group: list[Phone]) -> Phone:
        return next((p for p in group if p.stressed), next((p for p in group if p.ipa in "aeiou"), group[0]))

    emphasized = []
    for index, group in sorted(by_word.items()):
        level = group[0].emphasis
        if level in ("strong", "moderate"):
            v = nucleus(group)
            emphasized.append((v.start, v.end, level))
    questions = []
    for index, group in sorted(by_word.items()):
        if index < len(words) and words[index].rstrip("\"'»”)").endswith("?"):
            questions.append((nucleus(group).start, group[-1].end))
    return _Speech(pauses, phrase_ends, stressed, phrase_final, closures, emphasized, questions)


def _blinks(speech: _Speech, end_s: float, options: GestureOptions, rng: np.random.Generator) -> list[Gesture]:
    interval = 60.0 / options.blink_rate
    pause_onsets = [(a + 0.04, "pause") for a, b in speech.pauses if b - a >= PAUSE_S] + [(t, "phrase_end") for t in speech.phrase_ends]
    pause_onsets.sort()
    stress_times = [(a, "stress") for a, _, _ in speech.stressed]
    out: list[Gesture] = []
    last = -np.inf
    wanted = rng.uniform(0.25, 0.9) * interval
    while True:
        close, hold, release = rng.uniform(0.08, 0.10), rng.uniform(0.02, 0.04), rng.uniform(0.15, 0.25)
        amount = rng.uniform(0.95, 1.0)
        window = 0.45 * interval
        time, why = wanted, "free"
        for candidates in (pause_onsets, stress_times):
            near = [(abs(t - wanted), t, w) for t, w in candidates
                    if abs(t - wanted) <= window and t >= last + MIN_BLINK_GAP_S and t >= 0.05]
            if near:
                _, time, why = min(near)
                break
        time = max(time, last + MIN_BLINK_GAP_S, 0.05)
        for _ in range(len(speech.closures) + 1):  # never with the lids going down while the lips are shut
            hit = [b for a, b in speech.closures if a - 0.02 < time + close + hold and time < b + 0.02]
            if not hit:
                break
            time = max(hit) + 0.02
        if time + close + hold + release > end_s - 0.02:
            break
        out.append(Gesture("blink", time, amount, close, hold, release, why))
        last = time
        wanted = time + interval * rng.uniform(0.7, 1.3)
    return out


def _fit(g: Gesture, end_s: float) -> Gesture | None:
    """``g`` over by the line's end (the face rests there, as the mouth does): its hold shortened, then its release
    down to 0.15 s; None when even that does not fit."""
    room = end_s - 0.02 - g.time - g.attack
    if room >= g.hold + g.release:
        return g
    release = min(g.release, max(room, 0.0))
    if release < 0.15:
        return None
    return replace(g, hold=room - release, release=release)


def _brows(speech: _Speech, end_s: float, rng: np.random.Generator) -> list[Gesture]:
    events = [(a, 0.8 if level == "strong" else 0.6, min(max(b - a, 0.1), 0.6), "emphasis") for a, b, level in speech.emphasized]
    events += [(a, 0.7, min(max(b - a, 0.15), 0.8), "question") for a, b in speech.questions]
    for a, b, _ in speech.phrase_final:
        if rng.uniform() < 0.35:
            events.append((a, rng.uniform(0.35, 0.5), min(max(b - a, 0.1), 0.4), "stress"))
    kept: list[tuple[float, float, float, str]] = []
    for event in sorted(events, key=lambda e: (-e[1], e[0])):  # the strongest first; a weaker one nearby goes
        if all(abs(event[0] - k[0]) >= 0.6 for k in kept):
            kept.append(event)
    out = [Gesture("brow", max(t - 0.12, 0.0), amount, 0.12, hold, 0.35, why) for t, amount, hold, why in sorted(kept)]
    return [f for f in (_fit(g, end_s) for g in out) if f is not None]


def _nods(speech: _Speech, end_s: float, rng: np.random.Generator) -> list[Gesture]:
    events = [(a, 3.0, "emphasis") for a, _, _ in speech.emphasized]
    events += [(a, rng.uniform(1.5, 2.5), "stress") for a, _, _ in speech.phrase_final if rng.uniform() < 0.5]
    kept: list[tuple[float, float, str]] = []
    for event in sorted(events, key=lambda e: (-e[1], e[0])):
        if all(abs(event[0] - k[0]) >= 0.8 for k in kept):
            kept.append(event)
    out = [Gesture("nod", max(t - 0.05 - 0.15, 0.0), amount, 0.15, 0.05, 0.4, why) for t, amount, why in sorted(kept)]
    return [f for f in (_fit(g, end_s) for g in out) if f is not None]


def _sway(end_s: float, rng: np.random.Generator) -> Gesture:
    """Two slow sines per axis (yaw, pitch, roll): frequencies 0.07–0.3 Hz and their phases."""
    params = []
    for _ in range(3):
        for _ in range(2):
            params += [rng.uniform(0.07, 0.3), rng.uniform(0.0, 2 * np.pi)]
    return Gesture("sway", 0.0, 1.5, 0.0, end_s, 0.0, "idle", tuple(params))


def _gaze(end_s: float, rng: np.random.Generator) -> list[Gesture]:
    out, t = [], rng.uniform(0.4, 1.5)
    while t < end_s - 0.5:
        yaw, pitch = rng.uniform(-0.35, 0.35), rng.uniform(-0.2, 0.2)
        out.append(Gesture("gaze", t, float(np.hypot(yaw, pitch)), 0.04, 0.0, 0.0, "free", (yaw, pitch)))
        t += rng.uniform(1.0, 3.0)
    if out:  # back to the middle before the line ends
        out.append(Gesture("gaze", max(end_s - 0.3, out[-1].time + 0.1), 0.0, 0.04, 0.0, 0.0, "free", (0.0, 0.0)))
    return out


def plan_gestures(phones: tuple[Phone, ...], words: tuple[str, ...], end_s: float, line_id: str,
                  options: GestureOptions) -> tuple[Gesture, ...]:
    """Every gesture of a line, in time order (then by kind).

    Parameters
    ----------
    phones : the line's phones on the animation's clock (seconds from its first frame)
    words : the line's words as written (``Utterance.words``: a question's ends in '?')
    end_s : the animation's last time
    line_id, options : the random stream is the line id's and the options' seed's (``line_seed``)
    """
    rng = np.random.default_rng(line_seed(line_id, options.seed))
    speech = _read(phones, words)
    # one stream, drawn in a fixed order whatever is switched off, so turning the brows off keeps the blinks
    blinks = _blinks(speech, end_s, options, rng)
    brows = _brows(speech, end_s, rng)
    nods = _nods(speech, end_s, rng)
    sway = _sway(end_s, rng)
    gaze = _gaze(end_s, rng)
    out = blinks + (brows if options.brows else []) + ((nods + [sway]) if options.head else []) + (gaze if options.gaze else [])
    order = {"blink": 0, "brow": 1, "nod": 2, "sway": 3, "gaze": 4}
    return tuple(sorted(out, key=lambda g: (g.time, order[g.kind])))
