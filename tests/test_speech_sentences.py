"""A line's sentences as word ranges (assetgen.speech.sentences), counted as the phones count words."""
from __future__ import annotations

from assetgen.speech.markup import word_spans
from assetgen.speech.sentences import sentence_text, sentence_words


def test_spanish_questions_exclamations_and_ellipses_end_sentences():
    plain = "¿Vienes mañana? ¡Claro que sí! Pues… ya veremos. «Adiós», dijo"
    assert sentence_words(plain) == [(0, 1), (2, 4), (5, 5), (6, 7), (8, 9)]
    assert sentence_text(plain, 2, 4) == "¡Claro que sí!"


def test_a_closing_quote_or_a_lone_mark_still_ends_the_sentence():
    plain = 'Dijo "basta." Luego se fue ! Y nada'
    assert sentence_words(plain) == [(0, 1), (2, 4), (5, 6)]


def test_the_ranges_cover_every_counted_word_once():
    plain = "Uno dos. — Tres, cuatro? Cinco"
    ranges = sentence_words(plain)
    covered = [k for first, last in ranges for k in range(first, last + 1)]
    assert covered == list(range(len(word_spans(plain))))


def test_text_without_words_has_no_sentences():
    assert sentence_words("  ... ") == []
