"""The rules backend: hand-checked Mexican-Spanish transcriptions, durations, hostile text."""
import re
from pathlib import Path

import pytest

from assetgen.errors import SpeechError
from assetgen.speech import synthesize
from assetgen.speech.rules import RulesOptions, transcribe_text
from assetgen.speech.rules import synthesize as rules_synthesize
from assetgen.targets.keys import PhonemeMap, viseme_keys

TABLE = [tuple(line.split("\t")) for line in (Path(__file__).parent / "data" / "g2p_es_mx.tsv").read_text(encoding="utf-8").splitlines()
         if line and not line.startswith("#")]


def test_table_is_big_enough():
    assert len(TABLE) >= 150


@pytest.mark.parametrize("text, expected", TABLE, ids=[t for t, _ in TABLE])
def test_g2p_table(text, expected):
    assert transcribe_text(text) == expected


def test_phones_are_contiguous_and_single_segments():
    u = rules_synthesize("Muchachos, ¿llegó el tren de Chihuahua a las 10:30?")
    assert u.phones[0].start == 0.0
    for a, b in zip(u.phones, u.phones[1:]):
        assert a.end == pytest.approx(b.start) and a.end > a.start
    assert {"tʃ", "ʝ"} <= {p.ipa for p in u.phones}  # affricate and palatal are single phones
    assert all(len(p.ipa) <= 2 for p in u.phones)


def test_speaking_rate_is_about_seven_syllables_per_second():
    paragraph = ("Buenos días, señora. Ayer fuimos al mercado de Coyoacán a comprar fruta, tortillas y un poco de queso. "
                 "Mi hermano dice que el domingo vamos a visitar a la abuela en Puebla, si no llueve.")
    u = rules_synthesize(paragraph)
    syllables = sum(p.ipa in "aeiou" and p.ipa != "" for p in u.phones)
    rate = syllables / u.duration
    assert 6.0 <= rate <= 8.0, rate
    slow = rules_synthesize(paragraph, RulesOptions(rate=0.5))
    assert slow.duration == pytest.approx(2 * u.duration)


def test_stress_and_phrase_final_lengthening():
    u = rules_synthesize("casa casa")
    vowels = [p for p in u.phones if p.ipa == "a"]
    assert vowels[0].stressed and not vowels[1].stressed
    assert (vowels[3].end - vowels[3].start) > (vowels[1].end - vowels[1].start)  # phrase-final


def test_visemes_of_the_papers_sentence():
    u = synthesize("Hola, ¿cómo estás?")
    keys, duration = viseme_keys(u, PhonemeMap.load("es-MX"))
    assert [v for v, _ in keys] == ["O", "L", "A", "Neutral", "K", "O", "B.M.P", "O", "E", "D.S.T", "A", "D.S.T"]
    times = [t for _, t in keys]
    assert times == sorted(times) and 0 < times[0] and times[-1] < duration


@pytest.mark.parametrize("text, warning", [
    ("hola 🙂 amigo", "smiling face"),
    ("Привет amigo", "cyrillic"),
    ("MÃ©xico lindo", "repaired mis-encoded"),
    ("你好 señor", "cjk"),
])
def test_hostile_text_is_skipped_with_a_warning(text, warning):
    u = rules_synthesize(text)
    assert u.phones and any(warning in w.lower() for w in u.warnings)


@pytest.mark.parametrize("text, words", [
    ("“Hola”, dijo… «ven» ‘ya’", "hola , dijo … ven ya"),  # a word processor's quotes: not spoken, not warned of
    ("Hola\u00a0amigo\u200b\u00ad.", "hola amigo ."),  # a no-break space, a zero-width space, a soft hyphen
    ("a las 5 p.m. o a las 6pm y 10:30 a.m.", "a las cinco pe eme o a las seis pe eme y diez treinta a eme"),
    ("viven en EE. UU. desde el siglo XXI", "viven en estados unidos desde el siglo veintiuno"),
    ("el 1.º, la 2.ª, el 3er lugar, el 2do y la 5ta", "el primero , la segunda , el tercer lugar , el segundo y la quinta"),
    ("hace 1° y 21°", "hace un grado y veintiún grados"),
    ("mira la TV, la letra m, Mmm, shh", "mira la te ve , la letra eme , mmm , shh"),
    ("MIX de IV y el capítulo IV", "mix de iv y el capítulo cuatro"),  # a Roman numeral where one is read: after capítulo
    ("cuesta $50, $1 o $1,500.50", "cuesta cincuenta pesos , un peso o mil quinientos pesos con cincuenta centavos"),
    ("$2.5 y el 2er", "dos pesos con cincuenta centavos y el segundo"),  # .5 is fifty centavos; only 1er and 3er shorten
    ("1.500,75 km y 3.14159", "mil quinientos coma setenta y cinco kilómetros y tres punto uno cuatro uno cinco nueve"),
    ("a las 10:05, el 50 %, el #1, tel. y @juan", "a las diez cero cinco , el cincuenta por ciento , el número uno , teléfono y arroba juan"),
    ("un acuerdo franco-mexicano", "un acuerdo franco mexicano"),
])
def test_what_scripts_write_is_read_as_a_mexican_speaker_reads_it(text, words):
    from assetgen.speech.rules import normalise

    got, warnings = normalise(text)
    assert " ".join(got) == words and warnings == []


@pytest.mark.parametrize("text", ["", "   ", "?!...", "🙂🙂"])
def test_nothing_speakable_is_a_clear_error(text):
    with pytest.raises(SpeechError, match="no speakable text"):
        rules_synthesize(text)


def test_ten_thousand_characters():
    text = ("El veloz murciélago hindú comía feliz cardillo y kiwi. " * 200)[:10_000]
    u = rules_synthesize(text)
    assert len(u.phones) > 5000 and re.search("x", "".join(p.ipa for p in u.phones)) is None


def test_rules_only_speaks_spanish():
    with pytest.raises(SpeechError, match="Mexican Spanish only"):
        synthesize("hello", backend="rules", language="en-US")


def test_every_phone_knows_its_word_of_the_text():
    text = "¿Hola, Sr. Pérez? Tengo 1987 pesos — y un beso."
    u = rules_synthesize(text)
    words = ("¿Hola,", "Sr.", "Pérez?", "Tengo", "1987", "pesos", "y", "un", "beso.")  # "—" is no word
    spoken = [(p.word, p.word_index) for p in u.phones if p.ipa]
    assert {i for _, i in spoken} == set(range(len(words)))
    assert [i for _, i in spoken] == sorted(i for _, i in spoken)
    assert {w for w, i in spoken if i == 1} == {"señor"} and {w for w, i in spoken if i == 4} == {
        "mil", "novecientos", "ochenta", "y", "siete"}
    assert all(p.word_index == -1 for p in u.phones if not p.ipa)
    assert [p.ipa for p in u.phones if p.word_index == 7] == ["u", "m"]  # n → m before the next word's b
