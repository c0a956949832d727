"""A line's markup: the SSML subset dialogue writers feed their TTS, read into words and what to do with them.

Supported, with or without a ``<speak>`` root:

- ``<emphasis level="strong|moderate|reduced|none">words</emphasis>`` (SSML's default level: moderate);
- ``<break time="300ms"/>`` or ``time="1.2s"``, or ``strength="none|x-weak|weak|medium|strong|x-strong"``
  (``BREAK_STRENGTHS``; a bare ``<break/>`` is medium): the silence between two words;
- ``<prosody rate="x-slow|slow|medium|fast|x-fast|80%">words</prosody>``: a local speaking rate
  (``RATES``; 2 = twice as fast);
- comments ``<!-- -->``, an XML declaration first, the entities ``&lt; &gt; &amp; &quot; &apos;`` and
  ``&#N;`` / ``&#xH;``.

Text without a ``<`` is not markup: it is returned as it is, entities and all. In markup every ``<`` opens a
tag (write ``&lt;`` for the character); a ``&`` that starts no entity reference is the character itself.
A malformed document, another element, attribute or value is a ``MarkupError`` naming the character column
of the line's text and the tag: nothing is dropped silently.

Words are counted as a reader counts them: the plain text (markup removed) split on whitespace, tokens of
punctuation only ("—", "¿", "...") not counted. ``word_spans`` is that rule; every front end numbers its
phones' ``word_index`` by it.
"""
from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass, replace

from ..errors import MarkupError
from .model import Phone

EMPHASIS_LEVELS = ("strong", "moderate", "reduced", "none")
DEFAULT_EMPHASIS = "moderate"
# seconds of silence per break strength; "medium" is about a comma's pause, "strong" a sentence's
BREAK_STRENGTHS = {"none": 0.0, "x-weak": 0.1, "weak": 0.25, "medium": 0.4, "strong": 0.7, "x-strong": 1.0}
DEFAULT_BREAK = "medium"
MAX_BREAK_S = 10.0
# speaking-rate factors (2 = twice as fast); slow and fast are reciprocal, x-slow and x-fast too
RATES = {"x-slow": 0.5, "slow": 0.75, "medium": 1.0, "default": 1.0, "fast": 4 / 3, "x-fast": 2.0}
MIN_RATE, MAX_RATE = 0.2, 5.0
ENTITIES = {"lt": "<", "gt": ">", "amp": "&", "quot": '"', "apos": "'"}
SPEAK_ATTRIBUTES = ("version", "xmlns", "xml:lang", "xml:base", "onlangfailure")  # read and ignored, as any xmlns:* / xsi:*
ELEMENTS = ("speak", "emphasis", "break", "prosody")

NAME = r"[A-Za-z_][\w.:-]*"
TAG = re.compile(rf"<(?P<close>/)?(?P<name>{NAME})(?P<attributes>(?:\s+{NAME}\s*=\s*(?:\"[^\"<]*\"|'[^'<]*'))*)\s*(?P<empty>/)?>")
ATTRIBUTE = re.compile(rf"({NAME})\s*=\s*(?:\"([^\"]*)\"|'([^']*)')")
ENTITY = re.compile(r"&(#[0-9]+|#x[0-9A-Fa-f]+|[A-Za-z][A-Za-z0-9]*);")
TIME = re.compile(r"\s*([0-9]+(?:\.[0-9]*)?|\.[0-9]+)\s*(ms|s)\s*")
PERCENT = re.compile(r"\s*([0-9]+(?:\.[0-9]*)?|\.[0-9]+)\s*%\s*")


@dataclass(frozen=True)
class Markup:
    """A line's text read as markup.

    Attributes
    ----------
    text : str
        The line's text as given.
    plain : str
        The text without tags (entities decoded), what G2P and synthesis read; ``text`` itself when it holds no ``<``.
    words : tuple of str
        The counted words of ``plain`` (``word_spans``), numbered from 0.
    spans : tuple of (int, int)
        Each word's [start, end) in ``plain``.
    emphasis : tuple of (first_word, last_word, level)
        Runs of words with one emphasis level (the innermost element's), in order, not overlapping.
    breaks : tuple of (after_word, seconds)
        Silence after a word (-1: before the first), in order, one per word.
    rates : tuple of (first_word, last_word, factor)
        Runs of words with one local speaking-rate factor other than 1, in order, not overlapping.
    has_markup : bool
        Whether the text is markup at all (it holds a ``<``).
    """

    text: str
    plain: str
    words: tuple[str, ...]
    spans: tuple[tuple[int, int], ...]
    emphasis: tuple[tuple[int, int, str], ...] = ()
    breaks: tuple[tuple[int, float], ...] = ()
    rates: tuple[tuple[int, int, float], ...] = ()
    has_markup: bool = False

    def emphasis_of(self, word_index: int) -> str | None:
        """The emphasis level of word ``word_index``, None when it has none (or for -1)."""
        for first, last, level in self.emphasis:
            if first <= word_index <= last:
                return level
        return None

    def rate_of(self, word_index: int) -> float:
        """The local speaking-rate factor of word ``word_index`` (1 outside every prosody element)."""
        for first, last, factor in self.rates:
            if first <= word_index <= last:
                return factor
        return 1.0


def _counted(token: str) -> bool:
    return any(not unicodedata.category(ch).startswith("P") for ch in token)


def word_spans(plain: str) -> tuple[tuple[int, int], ...]:
    """[start, end) of every counted word of ``plain``: whitespace-separated tokens holding something other than
    punctuation (Unicode categories P*), in order. Word ``k`` of a line is ``plain[start:end]`` of span ``k``."""
    return tuple(m.span() for m in re.finditer(r"\S+", plain) if _counted(m.group()))


def word_at(spans: tuple[tuple[int, int], ...], offset: int) -> int:
    """The index of the word whose span holds character ``offset``, or -1 (whitespace, punctuation only)."""
    lo, hi = 0, len(spans)
    while lo < hi:
        mid = (lo + hi) // 2
        if spans[mid][1] <= offset:
            lo = mid + 1
        else:
            hi = mid
    return lo if lo < len(spans) and spans[lo][0] <= offset else -1


def plain_markup(text: str) -> Markup:
    """``text`` as a Markup without markup: itself, its words, nothing to do."""
    spans = word_spans(text)
    return Markup(text, text, tuple(text[s:e] for s, e in spans), spans)


@dataclass
class _Open:
    name: str
    attributes: dict[str, str]
    column: int  # 1-based, in the line's text
    tag: str
    start: int  # in the plain text
    depth: int  # elements around it
    value: object = None  # emphasis: its level; prosody: its rate factor


class _Reader:
    """One pass over the text: tags to a stack of open elements, text and entities to the plain text."""

    def __init__(self, text: str, where: str) -> None:
        self.text, self.where = text, where
        self.plain: list[str] = []
        self.stack: list[_Open] = []
        self.closed: list[tuple[_Open, int]] = []  # (element, plain end)
        self.breaks: list[tuple[int, float, int, str]] = []  # (plain offset, seconds, column, tag)
        self.speak: _Open | None = None
        self.speak_closed = False

    def fail(self, column: int, tag: str, problem: str, fix: str) -> MarkupError:
        shown = tag if len(tag) <= 60 else tag[:57] + "..."
        return MarkupError(f"{self.where}: column {column}: {shown}: {problem}; {fix}")

    def read(self) -> None:
        text, i = self.text, 0
        while i < len(text):
            ch = text[i]
            if ch == "<":
                i = self._markup(i)
            elif ch == "&":
                i = self._entity(i)
            else:
                if not ch.isspace() and self.speak_closed:
                    raise self.fail(i + 1, repr(ch), "text outside the <speak> root",
                                    "put all of the line inside <speak>...</speak>, or leave <speak> out")
                self.plain.append(ch)
                i += 1
        if self.stack:
            top = self.stack[-1]
            raise self.fail(top.column, top.tag, f"<{top.name}> is never closed", f"add </{top.name}> where it ends")

    def _markup(self, i: int) -> int:
        text = self.text
        if text.startswith("<!--", i):
            end = text.find("-->", i + 4)
            if end < 0:
                raise self.fail(i + 1, "<!--", "a comment that never ends", "close it with -->")
            return end + 3
        if text.startswith("<?", i):
            end = text.find("?>", i + 2)
            if end < 0 or text[:i].strip() or not text.startswith("<?xml", i):
                raise self.fail(i + 1, text[i:end + 2 if end >= 0 else i + 20], "a processing instruction",
                                "only an XML declaration, first in the line, is allowed; remove it")
            return end + 2
        match = TAG.match(text, i)
        if match is None:
            end = text.find(">", i)
            if end < 0:
                raise self.fail(i + 1, text[i:i + 20], "'<' starts a tag that never ends", "write &lt; for a '<' in the text, "
                                "or close the tag with '>'")
            raise self.fail(i + 1, text[i:end + 1], "not a well-formed tag",
                            "write tags as <name attribute=\"value\">, </name> or <name/>, and &lt; for a '<' in the text")
        self._tag(match, i + 1)
        return match.end()

    def _tag(self, match: re.Match, column: int) -> None:
        tag, name = match.group(), match.group("name")
        if name not in ELEMENTS:
            raise self.fail(column, tag, f"unknown element <{name}>",
                            f"the markup read here is {', '.join(f'<{e}>' for e in ELEMENTS)}; remove the tag")
        if match.group("close"):
            if match.group("attributes").strip() or match.group("empty"):
                raise self.fail(column, tag, "a closing tag with attributes or '/>'", f"write </{name}>")
            if not self.stack:
                raise self.fail(column, tag, f"</{name}> closes nothing", "remove it, or add the opening tag")
            top = self.stack.pop()
            if top.name != name:
                raise self.fail(column, tag, f"</{name}> closes <{top.name}> (opened at column {top.column})",
                                f"close <{top.name}> first: tags nest")
            if name == "speak":
                self.speak_closed = True
            else:
                self.closed.append((top, len(self.plain)))
            return
        attributes = self._attributes(match.group("attributes"), column, tag)
        element = _Open(name, attributes, column, tag, len(self.plain), len(self.stack))
        if self.speak_closed:
            raise self.fail(column, tag, "markup after the </speak> root", "put it inside <speak>...</speak>")
        if name == "speak":
            self._speak(element)
        elif name == "break":
            if not match.group("empty"):
                raise self.fail(column, tag, "<break> holds no text", "write it self-closed: <break time=\"300ms\"/>")
            self.breaks.append((len(self.plain), self._break_seconds(element), column, tag))
            return
        elif name == "emphasis":
            self._check(element, ("level",))
            level = attributes.get("level", DEFAULT_EMPHASIS).strip()
            if level not in EMPHASIS_LEVELS:
                raise self.fail(column, tag, f"unknown emphasis level {level!r}", f"use one of {', '.join(EMPHASIS_LEVELS)}")
            element.value = level
        elif name == "prosody":
            self._check(element, ("rate",))
            if "rate" not in attributes:
                raise self.fail(column, tag, "<prosody> without a rate", "give rate=\"slow\", \"fast\" or a percentage such as \"80%\"")
            element.value = self._rate(element)
        if match.group("empty"):
            self.closed.append((element, len(self.plain)))  # <emphasis/>: an element of no words
        else:
            self.stack.append(element)

    def _attributes(self, source: str, column: int, tag: str) -> dict[str, str]:
        attributes: dict[str, str] = {}
        for name, double, single in ATTRIBUTE.findall(source):
            if name in attributes:
                raise self.fail(column, tag, f"attribute {name} given twice", "keep one")
            value = double if double or not single else single
            attributes[name] = ENTITY.sub(lambda m: self._decode(m, column, tag), value)
        return attributes

    def _check(self, element: _Open, allowed: tuple[str, ...]) -> None:
        for name in element.attributes:
            if name not in allowed:
                known = f"its attribute is {allowed[0]}" if len(allowed) == 1 else f"its attributes are {', '.join(allowed)}"
                raise self.fail(element.column, element.tag, f"<{element.name}> has no attribute {name} here",
                                f"{known}; remove {name}")

    def _speak(self, element: _Open) -> None:
        if self.stack or self.speak is not None or "".join(self.plain).strip():
            raise self.fail(element.column, element.tag, "<speak> inside the line", "<speak> can only be the root, around all of it")
        for name in element.attributes:
            if name not in SPEAK_ATTRIBUTES and not name.startswith(("xmlns:", "xsi:")):
                raise self.fail(element.column, element.tag, f"<speak> has no attribute {name} here",
                                f"its attributes are {', '.join(SPEAK_ATTRIBUTES)}; remove {name}")
        self.speak = element

    def _break_seconds(self, element: _Open) -> float:
        self._check(element, ("time", "strength"))
        if "time" in element.attributes:  # SSML: time wins over strength
            value = element.attributes["time"]
            match = TIME.fullmatch(value)
            if match is None:
                raise self.fail(element.column, element.tag, f"break time {value!r}", "give milliseconds or seconds, e.g. 300ms or 1.2s")
            seconds = float(match.group(1)) / (1000.0 if match.group(2) == "ms" else 1.0)
            if seconds > MAX_BREAK_S:
                raise self.fail(element.column, element.tag, f"a break of {seconds:g} s; a break lasts at most {MAX_BREAK_S:g} s",
                                "shorten it, or split the line")
            return seconds
        strength = element.attributes.get("strength", DEFAULT_BREAK).strip()
        if strength not in BREAK_STRENGTHS:
            raise self.fail(element.column, element.tag, f"unknown break strength {strength!r}",
                            f"use one of {', '.join(BREAK_STRENGTHS)}, or time=\"300ms\"")
        return BREAK_STRENGTHS[strength]

    def _rate(self, element: _Open) -> float:
        value = element.attributes["rate"].strip()
        if value in RATES:
            return RATES[value]
        match = PERCENT.fullmatch(value)
        factor = float(match.group(1)) / 100 if match else None
        if factor is None or not MIN_RATE <= factor <= MAX_RATE:
            raise self.fail(element.column, element.tag, f"prosody rate {value!r}",
                            f"use one of {', '.join(RATES)} or a percentage from {MIN_RATE:.0%} to {MAX_RATE:.0%}, e.g. 80%")
        return factor

    def _entity(self, i: int) -> int:
        match = ENTITY.match(self.text, i)
        if match is None:  # a lone '&' is the character itself
            self.plain.append("&")
            return i + 1
        self.plain.append(self._decode(match, i + 1, match.group()))
        return match.end()

    def _decode(self, match: re.Match, column: int, tag: str) -> str:
        body = match.group(1)
        if body.startswith("#"):
            code = int(body[2:], 16) if body[1:2] == "x" else int(body[1:])
            if 0 < code <= 0x10FFFF and not 0xD800 <= code <= 0xDFFF:
                return chr(code)
            raise self.fail(column, tag, f"character reference {match.group()} names no character", "write the character itself")
        if body in ENTITIES:
            return ENTITIES[body]
        raise self.fail(column, tag, f"unknown entity {match.group()}",
                        "write the character itself; the entities are &lt; &gt; &amp; &quot; &apos; and &#N;")


def _runs(values: list) -> list[tuple[int, int, object]]:
    """Runs of equal values other than None: [(first, last, value)]."""
    runs: list[tuple[int, int, object]] = []
    for k, value in enumerate(values):
        if value is None:
            continue
        if runs and runs[-1][1] == k - 1 and runs[-1][2] == value:
            runs[-1] = (runs[-1][0], k, value)
        else:
            runs.append((k, k, value))
    return runs


def parse(text: str, where: str = "text") -> Markup:
    """Read a line's text as markup.

    Parameters
    ----------
    text : str
        The line's text, markup and all; without a ``<`` it is plain text and comes back unchanged.
    where : str
        How messages name the text (a script's ``/lines/3/text``, a file).

    Returns
    -------
    Markup
        The plain text, its words, and the emphasis, breaks and local rates by word.

    Raises
    ------
    MarkupError
        ``WHERE: column N: TAG: problem; what to do`` for a malformed document (a tag that never ends,
        tags that do not nest, text outside a ``<speak>`` root, an unknown entity), an element other than
        speak, emphasis, break and prosody, an attribute they do not take, or a value out of their range.
    """
    if "<" not in text:
        return plain_markup(text)
    reader = _Reader(text, where)
    reader.read()
    raw = "".join(reader.plain)
    lead = len(raw) - len(raw.lstrip())
    plain = raw.strip()
    spans = word_spans(plain)
    words = tuple(plain[s:e] for s, e in spans)

    def covered(start: int, end: int) -> range:
        start, end = start - lead, end - lead
        hits = [k for k, (s, e) in enumerate(spans) if s < end and e > start]
        return range(hits[0], hits[-1] + 1) if hits else range(0)

    levels: list[str | None] = [None] * len(words)
    factors: list[float | None] = [None] * len(words)
    for element, end in sorted(reader.closed, key=lambda item: item[0].depth):  # outer first: the innermost wins
        for k in covered(element.start, end):
            if element.name == "emphasis":
                levels[k] = element.value
            else:
                factors[k] = element.value
    breaks: dict[int, float] = {}
    for offset, seconds, column, tag in reader.breaks:
        at = offset - lead
        if 0 < at < len(plain) and plain[at - 1].isalnum() and plain[at].isalnum():
            raise reader.fail(column, tag, f"a break inside the word {words[word_at(spans, at)]!r}",
                              "put the break between two words")
        after = sum(1 for s, _ in spans if s < at) - 1
        breaks[after] = breaks.get(after, 0.0) + seconds
    return Markup(text, plain, words, spans,
                  emphasis=tuple((a, b, v) for a, b, v in _runs(levels)),
                  breaks=tuple(sorted(breaks.items())),
                  rates=tuple((a, b, v) for a, b, v in _runs([None if f == 1.0 else f for f in factors])),
                  has_markup=True)


def _key(word: str) -> str:
    """A word as a timing file and a script may both spell it: case, accents and punctuation ignored."""
    decomposed = unicodedata.normalize("NFD", word.casefold())
    return "".join(ch for ch in decomposed if ch.isalnum())


def label_words(phones: tuple[Phone, ...], words: tuple[str, ...], lookahead: int = 3) -> tuple[Phone, ...]:
    """Number ``phones`` that carry their word's label (a timing file's words tier, Festival's words) by the line's
    ``words``.

    Each run of phones with one label is matched to the next word of ``words`` that spells the same (ignoring
    case, accents and punctuation), looking at most ``lookahead`` words ahead, so a word the labels lack or add
    costs only itself. Runs no word matches between two matched words with one word left between them are that
    word (a number spelled out: "12" read as "twelve"); other unmatched runs get -1.
    """
    keys = [_key(w) for w in words]
    runs: list[list[int]] = []  # [first phone, last phone, word]
    previous = None
    for k, phone in enumerate(phones):
        if not phone.word or phone.is_silence:
            previous = None
            continue
        if phone.word == previous:
            runs[-1][1] = k
        else:
            runs.append([k, k, -1])
            previous = phone.word
    next_word = 0
    for run in runs:
        wanted = _key(phones[run[0]].word)
        for j in range(next_word, min(next_word + lookahead + 1, len(keys))):
            if keys[j] and keys[j] == wanted:
                run[2], next_word = j, j + 1
                break
    matched = [-1] + [r[2] for r in runs if r[2] >= 0] + [len(keys)]
    cursor = 0
    for run in runs:  # between matched words a and b, unmatched runs are the one word between them
        if run[2] >= 0:
            cursor += 1
            continue
        before, after = matched[cursor], matched[cursor + 1]
        if after - before == 2:
            run[2] = before + 1
    index = [-1] * len(phones)
    for first, last, word in runs:
        index[first:last + 1] = [word] * (last - first + 1)
    return tuple(replace(p, word_index=w) if w != p.word_index else p for p, w in zip(phones, index))
