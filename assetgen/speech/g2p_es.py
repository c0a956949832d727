"""Mexican-Spanish grapheme-to-phoneme rules: one written word → phonemes with stress.

Broad phonemic transcription in plain IPA (b d g, not their lenited β ð ɣ: the lips and tongue tip the
visemes show are the same). Rules:
- seseo: c before e/i and z are /s/; qu before e/i is /k/, gu before e/i is /g/, gü is /gw/;
- g before e/i and j are /x/; México's x is /x/ (a word list), x at word start is /s/ (Xochimilco),
  elsewhere /ks/ (taxi);
- ch /tʃ/; yeísmo: ll and y before a vowel are /ʝ/; y at word end or alone is the vowel /i/;
- h is silent; hi + vowel is /j/ (hielo), hu + vowel is /w/ (huevo); ñ /ɲ/; v /b/;
- r is the trill /r/ at word start, as rr and after l, n, s (Israel, enredo); elsewhere the tap /ɾ/;
- unstressed i/u next to a vowel are the glides /j w/ (two high vowels: the first glides);
- stress: the written accent, else the penultimate syllable for words ending in a vowel, n or s and the
  last syllable otherwise; unaccented function words are unstressed;
- n before p/b/m is /m/ (within a word here; across words in ``rules``).
"""
from __future__ import annotations

import functools
import unicodedata
from dataclasses import dataclass

VOWELS = set("aeiou")
ACCENTED = {"á": "a", "é": "e", "í": "i", "ó": "o", "ú": "u"}
FRONT = set("eiéí")
# Words whose x is the velar /x/ (Mexican place names and their derivatives, some given names).
X_AS_J = ("méxico", "mexic", "mexiqu", "oaxac", "oaxaqu", "texas", "texan", "xavier", "ximena", "xalapa", "xalisco")
# Words whose x is /s/ although not word-initial.
X_AS_S = ("taxco", "tlaxcal")
FUNCTION_WORDS = frozenset("""a al con de del el en la las le les lo los me mi mis nos os para pero por que se su sus
    te tu tus un una unos unas y o u e ni sin si cuando como donde mas""".split())


@dataclass(frozen=True)
class WordPhones:
    """A word's phonemes and which of them carry stress."""

    word: str
    phones: tuple[str, ...]
    stressed: tuple[bool, ...]

    @property
    def syllables(self) -> int:
        return sum(p in VOWELS for p in self.phones)


def _letters(word: str) -> str:
    """Lower case, NFC, foreign diacritics dropped (ç → c, à → a) but Spanish ones (á ñ ü) kept."""
    out = []
    for ch in unicodedata.normalize("NFC", word.lower()):
        if ch in "áéíóúñü" or "a" <= ch <= "z":
            out.append(ch)
        else:
            base = unicodedata.normalize("NFD", ch)[0]
            if "a" <= base <= "z":
                out.append(base)
    return "".join(out)


def _segments(w: str) -> list[tuple[str, bool]]:
    """Letters → (phone, accented) pairs, vowels still undecided between nucleus and glide."""
    out: list[tuple[str, bool]] = []
    i, n = 0, len(w)

    def at(k: int) -> str:
        return w[k] if 0 <= k < n else ""

    x_is_j = any(w.startswith(p) for p in X_AS_J)
    x_is_s = any(w.startswith(p) for p in X_AS_S)
    while i < n:
        c, nxt = w[i], at(i + 1)
        if c in ACCENTED:
            out.append((ACCENTED[c], True))
        elif c in VOWELS:
            out.append((c, False))
        elif c == "ü":
            out.append(("w", False))
        elif c == "h":
            if nxt in ("i", "u") and _is_vowel(at(i + 2)):  # hielo, huevo: the vowel becomes a glide consonant
                out.append(("j" if nxt == "i" else "w", False))
                i += 1
        elif c == "c":
            if nxt == "h":
                out.append(("tʃ", False))
                i += 1
            else:
                out.append(("s" if nxt in FRONT else "k", False))
        elif c == "q":
            out.append(("k", False))
            if nxt == "u":
                i += 1  # qu: the u is silent before e/i, and written qu is only used there
        elif c == "g":
            if nxt in FRONT:
                out.append(("x", False))
            elif nxt == "u" and at(i + 2) in FRONT:
                out.append(("g", False))
                i += 1
            else:
                out.append(("g", False))
        elif c == "j":
            out.append(("x", False))
        elif c == "l":
            if nxt == "l":
                out.append(("ʝ", False))
                i += 1
            else:
                out.append(("l", False))
        elif c == "y":
            if _is_vowel(nxt):
                out.append(("ʝ", False))
            elif out and out[-1][0] in VOWELS:
                out.append(("j", False))  # hoy, muy, rey: the off-glide
            else:
                out.append(("i", False))  # the conjunction y
        elif c == "ñ":
            out.append(("ɲ", False))
        elif c in "vb":
            out.append(("b", False))
        elif c == "w":
            out.append(("w", False))
        elif c == "r":
            if nxt == "r":
                out.append(("r", False))
                i += 1
            elif i == 0 or at(i - 1) in ("l", "n", "s"):
                out.append(("r", False))
            else:
                out.append(("ɾ", False))
        elif c == "x":
            if x_is_j:
                out.append(("x", False))
            elif i == 0 or x_is_s:
                out.append(("s", False))
            else:
                out.extend((("k", False), ("s", False)))
        elif c == "z":
            out.append(("s", False))
        elif c == "n":
            out.append(("m" if nxt in ("p", "b", "v", "m") else "n", False))
        elif c in "ptdkfms":
            out.append((c, False))
        i += 1
    return out


def _is_vowel(ch: str) -> bool:
    return ch in VOWELS or ch in ACCENTED


@functools.lru_cache(maxsize=8192)
def transcribe(word: str) -> WordPhones:
    """Phonemes and stress of one written word (letters only; numbers are expanded beforehand); remembered, as a
    dialogue's lines say the same words again (the result is frozen)."""
    letters = _letters(word)
    segments = _segments(letters)
    phones = [p for p, _ in segments]
    accented = [a for _, a in segments]
    # glides: an unaccented high vowel before a vowel, or after a vowel that stays a nucleus
    # (so of two high vowels the first glides: ciudad sju, cuidado kwi)
    for k, p in enumerate(phones):
        if p in ("i", "u") and not accented[k]:
            after = phones[k + 1] if k + 1 < len(phones) else ""
            before = phones[k - 1] if k > 0 else ""
            if after in VOWELS or before in VOWELS:
                phones[k] = "j" if p == "i" else "w"
    nuclei = [k for k, p in enumerate(phones) if p in VOWELS]
    stressed = [False] * len(phones)
    if nuclei and not (len(nuclei) == 1 and letters in FUNCTION_WORDS):
        marked = [k for k in nuclei if accented[k]]
        if marked:
            stressed[marked[0]] = True
        elif len(nuclei) == 1:
            stressed[nuclei[0]] = True
        else:
            last = letters[-1]
            stressed[nuclei[-2] if last in VOWELS or last in ("n", "s") else nuclei[-1]] = True
    return WordPhones(word, tuple(phones), tuple(stressed))


ONSET_CLUSTERS = {("p", "ɾ"), ("b", "ɾ"), ("f", "ɾ"), ("t", "ɾ"), ("d", "ɾ"), ("k", "ɾ"), ("g", "ɾ"),
                  ("p", "l"), ("b", "l"), ("f", "l"), ("k", "l"), ("g", "l"), ("t", "l")}  # tl: atlas, Mazatlán


def syllables(phones: tuple[str, ...]) -> list[tuple[int, int]]:
    """(start, stop) phone ranges of each syllable: glides join their vowel; between nuclei a single
    consonant opens the next syllable, and two or three keep a valid onset cluster (pr, bl, tl, ...)."""
    kinds = ["V" if p in VOWELS else "G" if p in ("j", "w") else "C" for p in phones]
    groups: list[list[int]] = []  # nucleus groups: glides around a vowel
    k = 0
    while k < len(phones):
        if kinds[k] == "C":
            k += 1
            continue
        start = k
        while k < len(phones) and kinds[k] == "G":
            k += 1
        if k < len(phones) and kinds[k] == "V":
            k += 1
            while k < len(phones) and kinds[k] == "G" and not (k + 1 < len(phones) and kinds[k + 1] == "V"):
                k += 1
        groups.append([start, k])
    if not groups:
        return [(0, len(phones))]
    bounds = [0]
    for (_, end), (start, _) in zip(groups, groups[1:]):
        cluster = phones[end:start]
        if len(cluster) <= 1:
            cut = end
        elif len(cluster) == 2:
            cut = end if tuple(cluster) in ONSET_CLUSTERS else end + 1
        else:
            cut = start - 2 if tuple(cluster[-2:]) in ONSET_CLUSTERS else start - 1
        bounds.append(cut)
    bounds.append(len(phones))
    return list(zip(bounds[:-1], bounds[1:]))


def ipa(word: str) -> str:
    """Syllabified IPA with the stress mark before the stressed syllable: México → ˈme.xi.ko."""
    w = transcribe(word)
    parts = []
    for start, stop in syllables(w.phones):
        mark = "ˈ" if any(w.stressed[start:stop]) else ""
        parts.append(mark + "".join(w.phones[start:stop]))
    return ".".join(parts)
