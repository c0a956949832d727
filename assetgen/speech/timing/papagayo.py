"""Papagayo / Papagayo-NG projects (.pgo, ``lipsync version 1``), Preston Blair shapes by default.

The format is positional, one value a line: the sound's path, the frame rate, the sound's length in frames,
then each voice with its text, phrases, words (``text start_frame end_frame phoneme_count``) and their
phonemes (``frame phoneme``).
"""
from __future__ import annotations

from ...errors import TimingFileError
from .intervals import EPS_S, VERSION, Interval, Parsed
from .shapes import DEFAULT_SHAPES, load_shapes
from .source import Source, integer

# Papagayo strips these from a word before looking it up; we strip them before calling it a word.
WORD_PUNCTUATION = '.,!?;-/()"\'¿¡«»'


class _Lines:
    """Papagayo's reader is positional: one value a line, in a fixed order."""

    def __init__(self, source: Source):
        self.source = source
        self.lines = source.lines[:-1] if source.lines and not source.lines[-1].strip() else source.lines
        self.at = 0

    def next(self, what: str) -> tuple[int, str]:
        if self.at >= len(self.lines):
            raise self.source.fail(self.at + 1, f"the file ends where {what} should be",
                                   "the file is cut off; save the project again in Papagayo")
        self.at += 1
        return self.at, self.lines[self.at - 1].strip()

    def count(self, what: str) -> tuple[int, int]:
        line, text = self.next(what)
        value = integer(self.source, line, text, what, "the Papagayo file is damaged; save it again in Papagayo")
        if value < 0:
            raise self.source.fail(line, f"{what} is negative ({value})", "the Papagayo file is damaged; save it again in Papagayo")
        return line, value


def read(source: Source) -> Parsed:
    reader = _Lines(source)
    line, header = reader.next("the header")
    if not header.lower().startswith("lipsync version"):
        raise source.fail(line, f"expected 'lipsync version 1', found {header[:40]!r}", "this is not a Papagayo .pgo file")
    reader.next("the sound file's path")
    fps_line, fps = reader.count("the frame rate")
    if fps == 0:
        raise source.fail(fps_line, "the frame rate is 0", "set the project's fps in Papagayo and save again")
    _, sound_frames = reader.count("the sound's length in frames")
    voices = []
    for v in range(reader.count("the number of voices")[1]):
        name_line, name = reader.next(f"voice {v + 1}'s name")
        _, text = reader.next(f"voice {name!r}'s text")
        words = []  # (text, start, end, line, [(frame, phoneme, line)])
        for p in range(reader.count(f"voice {name!r}'s number of phrases")[1]):
            reader.next(f"phrase {p + 1}'s text")
            reader.count(f"phrase {p + 1}'s start frame")
            reader.count(f"phrase {p + 1}'s end frame")
            for w in range(reader.count(f"phrase {p + 1}'s number of words")[1]):
                word_line, word_text = reader.next(f"word {w + 1} of phrase {p + 1}")
                parts = word_text.split()
                fix = "a word line is 'text start_frame end_frame phoneme_count'; save the project again in Papagayo"
                if len(parts) < 4:
                    raise source.fail(word_line, f"expected 'word start end count', found {word_text[:40]!r}", fix)
                start, end, count = (integer(source, word_line, x, f"word {parts[0]!r}'s {what}", fix)
                                     for x, what in zip(parts[-3:], ("start frame", "end frame", "phoneme count")))
                phonemes = []
                for _ in range(count):
                    ph_line, ph_text = reader.next(f"a phoneme of word {parts[0]!r}")
                    ph = ph_text.split()
                    if len(ph) != 2:
                        raise source.fail(ph_line, f"expected 'frame phoneme', found {ph_text[:40]!r}",
                                          "the Papagayo file is damaged; save it again in Papagayo")
                    phonemes.append((integer(source, ph_line, ph[0], "phoneme frame", "frames are whole numbers"),
                                     ph[1], ph_line))
                words.append((" ".join(parts[:-3]), start, end, word_line, phonemes))
        voices.append((name, name_line, text, words))
    if not voices:
        raise source.fail(reader.at, "the project has no voices", "add a voice with its text in Papagayo")
    voice = voices[0]
    if source.tier is not None:
        voice = next((x for x in voices if x[0] == source.tier or x[0].casefold() == source.tier.casefold()), None)
        if voice is None:
            raise TimingFileError(f"{source.path}: no voice {source.tier!r}; voices: {', '.join(repr(x[0]) for x in voices)}: "
                                  "pass one as tier=")
    shapes = load_shapes(source, DEFAULT_SHAPES["papagayo"])
    parsed = Parsed([], viseme_level=True, version=f"{VERSION} ({header})")
    if len(voices) > 1 and source.tier is None:
        parsed.warnings.append(f"{source.path.name} has {len(voices)} voices; read the first, {voice[0]!r} (pass tier= to choose)")
    name, _, text, words = voice
    parsed.text = " ".join(text.replace("|", " ").split())
    spoken = []
    previous = None
    for word_text, start, end, word_line, phonemes in words:
        word = word_text.strip(WORD_PUNCTUATION)
        if end < start:
            raise source.fail(word_line, f"word {word_text!r} ends at frame {end}, before it starts at frame {start}",
                              "move its end in Papagayo")
        # Papagayo 1.x treats a word's end frame as its own, Papagayo-NG as the next word's: allow both.
        if previous is not None and start < previous[2]:
            raise source.fail(word_line, f"word {word_text!r} (frames {start}-{end}) overlaps {previous[0]!r} "
                              f"(frames {previous[1]}-{previous[2]}, line {previous[3]})",
                              "words must follow each other; move one of them in Papagayo")
        previous = (word_text, start, end, word_line)
        if word:
            spoken.append(word)
        if not phonemes:
            parsed.warnings.append(f"{source.path.name} line {word_line}: word {word_text!r} has no phonemes; its frames are rest")
            continue
        last_frame = start - 1
        for frame, phoneme, ph_line in phonemes:
            if frame < last_frame:
                raise source.fail(ph_line, f"phoneme {phoneme!r} at frame {frame} comes before the previous one (frame {last_frame})",
                                  "phonemes must be in time order; move it in Papagayo")
            if not start <= frame <= end:
                raise source.fail(ph_line, f"phoneme {phoneme!r} at frame {frame} lies outside its word {word_text!r} "
                                  f"(frames {start}-{end}, line {word_line})", "move it inside the word in Papagayo")
            last_frame = frame
        def add(interval: Interval) -> None:
            if parsed.intervals and parsed.intervals[-1].end > interval.start:  # the shared frame, see above
                parsed.intervals[-1].end = interval.start
            parsed.intervals.append(interval)

        if phonemes[0][0] > start:  # Papagayo shows rest until the word's first phoneme
            add(Interval(start / fps, phonemes[0][0] / fps, "rest", word_line, viseme="Neutral"))
        for k, (frame, phoneme, ph_line) in enumerate(phonemes):
            until = phonemes[k + 1][0] if k + 1 < len(phonemes) else end + 1
            viseme = shapes.viseme(source, phoneme, ph_line)
            if until == frame:  # Papagayo shows the later of two phonemes on one frame
                parsed.warnings.append(f"{source.path.name} line {ph_line}: phoneme {phoneme!r} shares frame {frame} with the "
                                       "next one and is not shown")
                continue
            add(Interval(frame / fps, until / fps, phoneme, ph_line, viseme=viseme, word=word))
    parsed.words = tuple(spoken)
    if parsed.intervals:  # the timeline is the sound's: rest from frame 0 and to the sound's end
        if parsed.intervals[0].start > 0:
            parsed.intervals.insert(0, Interval(0.0, parsed.intervals[0].start, "rest", parsed.intervals[0].line, viseme="Neutral"))
        if sound_frames / fps > parsed.intervals[-1].end + EPS_S:
            parsed.intervals.append(Interval(parsed.intervals[-1].end, sound_frames / fps, "rest", parsed.intervals[-1].line,
                                             viseme="Neutral"))
    return parsed
