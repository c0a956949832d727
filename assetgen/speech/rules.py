"""The default speech backend: Mexican-Spanish text → timed phones, in pure Python (no audio).

Text is normalised (numbers and common abbreviations spelled out, punctuation → pauses, symbols no rule
covers skipped with a warning), each word goes through ``g2p_es``, n assimilates to m before p/b/m across
words ("un beso" → um ˈbe.so), and a duration model gives each phone a length:

    duration = TEMPO × base(phone) × (1.5 for stressed vowels) × (1.4 in a phrase's last syllable) / rate

with base durations from DESIGN §4 (vowels 60 ms, stops 70, s 85, f x 80, nasals 65, l 60, tap 25,
trill 80, tʃ 95) and pauses of 260 ms at commas and 350 ms at sentence ends. Those bases alone give
5.7 syllables/s on a conversational paragraph; TEMPO = 0.8 brings it to about 7 (the tests measure it).
"""
from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass

from ..errors import SpeechError
from .g2p_es import VOWELS, WordPhones, syllables, transcribe
from .markup import word_at, word_spans
from .model import Phone, Utterance
from .numbers_es import money_words, number_words, roman_value, spell_number
from .versions import RULES

VERSION = RULES  # speech.versions: the line hashes hold it
BASE_MS = {"a": 60, "e": 60, "i": 60, "o": 60, "u": 60, "j": 45, "w": 45, "p": 70, "b": 70, "t": 70, "d": 70,
           "k": 70, "g": 70, "s": 85, "f": 80, "x": 80, "m": 65, "n": 65, "ɲ": 65, "l": 60, "ɾ": 25, "r": 80,
           "tʃ": 95, "ʝ": 70}
TEMPO = 0.8
STRESS_FACTOR = 95 / 60
FINAL_FACTOR = 1.4
PAUSE_MS = {",": 260, ";": 300, ":": 300, ".": 350, "?": 350, "!": 350, "…": 350, "—": 260, "–": 260, "(": 200, ")": 200}
# typography a script's text carries that is not spoken: quotes as word processors set them, invisible format marks
SILENT = set("¿¡\"«»“”„‟‘’‚‛‹›'-")  # and a hyphen: franco-mexicano, 55-1234
# the names of the letters (Mexican usage), for a word without a vowel: TV, PRD, pm
LETTERS = {"a": "a", "b": "be", "c": "ce", "d": "de", "e": "e", "f": "efe", "g": "ge", "h": "hache", "i": "i", "j": "jota",
           "k": "ka", "l": "ele", "m": "eme", "n": "ene", "ñ": "eñe", "o": "o", "p": "pe", "q": "cu", "r": "erre", "s": "ese",
           "t": "te", "u": "u", "v": "ve", "w": "doble u", "x": "equis", "y": "ye", "z": "zeta"}
SPOKEN_VOWELS = set("aeiouáéíóúüy")
INTERJECTIONS = {"hm", "hmm", "hmmm", "sh", "shh", "shhh", "ps", "pss", "pst", "psst", "brr", "grr", "mm", "mmm", "mhm"}
# what a Roman numeral after these words is read as: siglo XXI, capítulo IV
ROMAN_AFTER = {"siglo", "siglos", "capítulo", "capitulo", "tomo", "volumen", "parte", "acto", "escena", "libro", "fase", "nivel"}
PAIRS = {("ee.", "uu."): ("estados", "unidos")}  # abbreviations written as two tokens
ABBREVIATIONS = {"sr.": "señor", "sra.": "señora", "srta.": "señorita", "dr.": "doctor", "dra.": "doctora",
                 "lic.": "licenciado", "ing.": "ingeniero", "ud.": "usted", "uds.": "ustedes", "etc.": "etcétera",
                 "núm.": "número", "no.": "número", "pág.": "página", "aprox.": "aproximadamente", "km": "kilómetros",
                 "kg": "kilos", "cm": "centímetros", "hr.": "hora", "hrs.": "horas", "min.": "minutos",
                 "ee.uu.": "estados unidos", "p.ej.": "por ejemplo", "&": "y", "+": "más", "=": "igual a", "$": "pesos",
                 "a.m.": "a eme", "p.m.": "pe eme", "%": "por ciento", "#": "número", "@": "arroba", "tel.": "teléfono"}
MOJIBAKE = re.compile("Ã[\u0080-\u00bf]|Â[\u0080-\u00bf]")
TOKEN = re.compile(r"\d+(?:[.,:]\d+)*(?:%|°|\.?[ºª]|(?:er|ra|ro|do|da|to|ta|vo|va|mo|ma|no|na)\b)?"
                   r"|[^\W\d_]+\.?(?:[^\W\d_]+\.)*|[,;:.?!¿¡…—()\"«»]|\S", re.UNICODE)


@dataclass(frozen=True)
class RulesOptions:
    """rate: speaking-rate factor (2.0 = twice as fast)."""

    rate: float = 1.0


def _fix_mojibake(text: str) -> tuple[str, list[str]]:
    """UTF-8 read as Latin-1 ('MÃ©xico') is repaired; anything else is left alone."""
    if not MOJIBAKE.search(text):
        return text, []
    try:
        fixed = text.encode("cp1252").decode("utf-8")
    except (UnicodeEncodeError, UnicodeDecodeError):
        return text, ["text looks mis-encoded (UTF-8 read as Latin-1) and could not be repaired"]
    return fixed, ["repaired mis-encoded text (UTF-8 read as Latin-1)"]


def _is_spanish_letters(token: str) -> bool:
    return all(unicodedata.normalize("NFD", ch)[0].isascii() or ch in "ñÑ" for ch in token if ch.isalpha())


def normalise(text: str) -> tuple[list[str], list[str]]:
    """Text → words and pause marks (',', '.'), with warnings for what was skipped."""
    tokens, warnings = _tokens(text)
    return [t for t, _ in tokens], warnings


def _tokens(text: str) -> tuple[list[tuple[str, int]], list[str]]:
    """``normalise``'s words and pause marks, each with the text word it comes from (``markup.word_spans``;
    -1 for a mark or a token that is no word)."""
    text, warnings = _fix_mojibake(unicodedata.normalize("NFC", text))
    spans = word_spans(text)
    tokens: list[tuple[str, int]] = []
    matches = list(TOKEN.finditer(text))
    paired = -1  # the token a PAIRS abbreviation already read
    for k, match in enumerate(matches):
        raw = match.group()
        owner = word_at(spans, match.start())
        low = raw.lower()
        compact = low.replace(" ", "")
        following = matches[k + 1].group().lower() if k + 1 < len(matches) else ""
        if k == paired:
            continue
        if raw == "$" and following[:1].isdigit():  # $50: cincuenta pesos, the amount first
            tokens.extend((t, word_at(spans, matches[k + 1].start())) for t in money_words(matches[k + 1].group()).split())
            paired = k + 1
        elif (compact, following) in PAIRS:
            first, second = PAIRS[compact, following]
            tokens += [(first, owner), (second, word_at(spans, matches[k + 1].start()))]
            paired = k + 1
        elif compact in ABBREVIATIONS:
            tokens.extend((t, owner) for t in ABBREVIATIONS[compact].split())
        elif raw[0].isdigit():
            tokens.extend((t, owner) for t in spell_number(raw).split())
        elif raw in PAUSE_MS:
            tokens.append((raw, -1))
        elif raw in SILENT or unicodedata.category(raw[0]) == "Cf":  # a quote, a zero-width space, a soft hyphen
            continue
        elif tokens and tokens[-1][0] in ROMAN_AFTER and (value := roman_value(raw)):
            tokens.extend((t, owner) for t in number_words(value).split())
        elif raw[0].isalpha() and _is_spanish_letters(raw):
            for part in (part for part in low.split(".") if part):
                # TV, PRD, pm, a lone m: said letter by letter; mmm, shh, hmm are said as they are written
                spelled = not set(part) & SPOKEN_VOWELS and len(part) <= 5 and part not in INTERJECTIONS and (
                    len(part) == 1 or len(set(part)) > 1)
                tokens.extend((t, owner) for t in (" ".join(LETTERS.get(c, c) for c in part).split() if spelled else [part]))
            if raw.endswith(".") and low not in ABBREVIATIONS:
                tokens.append((".", -1))
        else:
            name = unicodedata.name(raw[0], "unknown character")
            warnings.append(f"skipped {raw!r} ({name.lower()}): no Spanish pronunciation")
    return tokens, warnings


def phrase_words(text: str) -> tuple[list[WordPhones | str], list[str]]:
    """Words as phonemes and pause marks, with n → m before p/b/m across words."""
    items, _, warnings = _phrase(text)
    return items, warnings


def _phrase(text: str) -> tuple[list[WordPhones | str], list[int], list[str]]:
    """``phrase_words`` with each item's text word (-1 for pause marks)."""
    tokens, warnings = _tokens(text)
    pairs = [(t if t in PAUSE_MS else transcribe(t), owner) for t, owner in tokens]
    pairs = [(w, owner) for w, owner in pairs if isinstance(w, str) or w.phones]
    items = [w for w, _ in pairs]
    for k in range(len(items) - 1):
        this, nxt = items[k], items[k + 1]
        if isinstance(this, WordPhones) and isinstance(nxt, WordPhones) and this.phones[-1] == "n" and nxt.phones[0] in ("p", "b", "m"):
            items[k] = WordPhones(this.word, this.phones[:-1] + ("m",), this.stressed)
    return items, [owner for _, owner in pairs], warnings


def transcribe_text(text: str) -> str:
    """Readable IPA of a text: syllabified words separated by spaces, '|' for pauses (tests, debugging)."""
    items, _ = phrase_words(text)
    out = []
    for item in items:
        if isinstance(item, str):
            out.append("|")
            continue
        parts = []
        for start, stop in syllables(item.phones):
            parts.append(("ˈ" if any(item.stressed[start:stop]) else "") + "".join(item.phones[start:stop]))
        out.append(".".join(parts))
    return " ".join(out).replace(" | |", " |").strip(" |")


def synthesize(text: str, options: RulesOptions = RulesOptions()) -> Utterance:
    """Timed phones for ``text`` (no audio).

    Raises
    ------
    SpeechError
        If the text holds nothing speakable (empty, only punctuation or symbols).
    """
    if options.rate <= 0:
        raise SpeechError(f"speaking rate must be > 0, not {options.rate}")
    items, owners, warnings = _phrase(text)
    if not any(isinstance(i, WordPhones) for i in items):
        detail = f" ({'; '.join(warnings)})" if warnings else ""
        raise SpeechError(f"no speakable text in {text[:60]!r}{detail}; give the line some words")
    phones: list[Phone] = []
    clock = 0.0
    for k, item in enumerate(items):
        if isinstance(item, str):
            if phones and phones[-1].ipa == "":
                continue  # one pause for runs of punctuation
            length = TEMPO * PAUSE_MS[item] / 1000 / options.rate
            if k == len(items) - 1:
                continue  # the line's end is the rest, not a pause
            phones.append(Phone("", clock, clock + length))
            clock += length
            continue
        phrase_final = k + 1 == len(items) or isinstance(items[k + 1], str)
        final_start = syllables(item.phones)[-1][0] if phrase_final else len(item.phones)
        for i, (p, stressed) in enumerate(zip(item.phones, item.stressed)):
            ms = BASE_MS.get(p, 60) * (STRESS_FACTOR if stressed and p in VOWELS else 1.0)
            ms *= FINAL_FACTOR if i >= final_start else 1.0
            length = TEMPO * ms / 1000 / options.rate
            phones.append(Phone(p, clock, clock + length, stressed=stressed, word=item.word, word_index=owners[k]))
            clock += length
    return Utterance(text=text, phones=tuple(phones), words=tuple(i.word for i in items if isinstance(i, WordPhones)),
                     backend="rules", backend_version=VERSION, warnings=tuple(warnings))
