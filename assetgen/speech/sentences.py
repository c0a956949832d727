"""A line's sentences, as word ranges: what a reviewer reads one at a time and an aligner judges one at a time."""
from __future__ import annotations

import re

from .markup import word_spans

SENTENCE_END = re.compile(r"[.!?…]+[\"'»”’)\]]*$")


def sentence_words(plain: str) -> list[tuple[int, int]]:
    """(first_word, last_word) of each sentence of ``plain``, counting words as ``markup.word_spans`` does: a
    sentence ends at a word ending in ``. ! ? …`` (closing quotes and brackets allowed), or a punctuation-only
    token of them ("¡Ven !"), and at the text's end."""
    spans = word_spans(plain)
    out, first = [], 0
    for k, (start, end) in enumerate(spans):
        following = plain[end:spans[k + 1][0]] if k + 1 < len(spans) else plain[end:]
        if SENTENCE_END.search(plain[start:end]) or re.search(r"[.!?…]", following):
            out.append((first, k))
            first = k + 1
    if first < len(spans):
        out.append((first, len(spans) - 1))
    return out


def sentence_text(plain: str, first: int, last: int, spans: tuple[tuple[int, int], ...] | None = None) -> str:
    """The words ``first..last`` of ``plain`` as written (``spans``: its ``word_spans``, when already known)."""
    spans = word_spans(plain) if spans is None else spans
    return plain[spans[first][0]:spans[last][1]]
