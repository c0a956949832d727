"""Spanish number words (Mexican usage): 1987 → "mil novecientos ochenta y siete"."""
from __future__ import annotations

import re

_UNITS = ("cero uno dos tres cuatro cinco seis siete ocho nueve diez once doce trece catorce quince dieciséis "
          "diecisiete dieciocho diecinueve veinte veintiuno veintidós veintitrés veinticuatro veinticinco "
          "veintiséis veintisiete veintiocho veintinueve").split()
_TENS = {30: "treinta", 40: "cuarenta", 50: "cincuenta", 60: "sesenta", 70: "setenta", 80: "ochenta", 90: "noventa"}
_HUNDREDS = {1: "ciento", 2: "doscientos", 3: "trescientos", 4: "cuatrocientos", 5: "quinientos", 6: "seiscientos",
             7: "setecientos", 8: "ochocientos", 9: "novecientos"}


def _below_thousand(n: int) -> str:
    if n < 30:
        return _UNITS[n]
    if n < 100:
        tens, unit = divmod(n, 10)
        return _TENS[tens * 10] + (f" y {_UNITS[unit]}" if unit else "")
    if n == 100:
        return "cien"
    hundreds, rest = divmod(n, 100)
    return _HUNDREDS[hundreds] + (f" {_below_thousand(rest)}" if rest else "")


def number_words(n: int) -> str:
    """Cardinal in words for 0 ≤ n < 10¹⁵ ("uno" stays "uno"; "un" before mil/millones is applied)."""
    if n < 0:
        return "menos " + number_words(-n)
    if n < 1000:
        return _below_thousand(n)
    for value, singular, plural in ((10**12, "un billón", "billones"), (10**6, "un millón", "millones")):
        if n >= value:
            big, rest = divmod(n, value)
            head = singular if big == 1 else f"{_apocope(number_words(big))} {plural}"
            return head + (f" {number_words(rest)}" if rest else "")
    thousands, rest = divmod(n, 1000)
    head = "mil" if thousands == 1 else f"{_apocope(_below_thousand(thousands))} mil"
    return head + (f" {_below_thousand(rest)}" if rest else "")


def _apocope(words: str) -> str:
    """'veintiuno mil' → 'veintiún mil', 'uno millones' → 'un millones' (before a noun-like multiplier)."""
    if words.endswith("veintiuno"):
        return words[: -len("veintiuno")] + "veintiún"
    if words.endswith("uno"):
        return words[:-1]
    return words


GROUPED_DECIMAL = re.compile(r"^(\d{1,3}(?:,\d{3})+)(\.)(\d+)$|^(\d{1,3}(?:\.\d{3})+)(,)(\d+)$")
_ORDINALS = (None, "primero", "segundo", "tercero", "cuarto", "quinto", "sexto", "séptimo", "octavo", "noveno", "décimo")
# what follows the digits of an ordinal as Mexican text writes it: 1.º, 2ª, 3er, 1ro, 2da, 5to, 7mo, 9no
ORDINAL_MARK = re.compile(r"^(\d+)\.?(º|ª|er|ra|ro|do|da|to|ta|vo|va|mo|ma|no|na)$")


def ordinal_words(n: int, mark: str) -> str:
    """1.º → primero, 2.ª → segunda, 1er → primer, 3er → tercer; past décimo the cardinal (as it is mostly said)."""
    if not 1 <= n <= 10:
        return number_words(n)
    word = _ORDINALS[n]
    if mark == "er" and n in (1, 3):  # apocopated before a noun: primer lugar, tercer piso
        return word[:-1]
    return word[:-1] + "a" if mark in ("ª", "ra", "da", "ta", "va", "ma", "na") else word


def spell_number(token: str) -> str:
    """Words for a numeric token: integers, decimals (3.5 / 3,5), percentages, times (10:30), ordinals (1.º, 2ª,
    3er, 2do), degrees (30°)."""
    token = token.strip()
    if token.endswith("%"):
        return spell_number(token[:-1]) + " por ciento"
    if token.endswith("°") and token[:-1].isdigit():
        degrees = int(token[:-1])
        return _apocope(number_words(degrees)) + (" grado" if degrees == 1 else " grados")  # un grado, veintiún grados
    ordinal = ORDINAL_MARK.match(token)
    if ordinal:
        return ordinal_words(int(ordinal[1]), ordinal[2])
    if ":" in token:
        hours, _, minutes = token.partition(":")
        if hours.isdigit() and minutes.isdigit():  # 10:30 diez treinta, 10:05 diez cero cinco, 10:00 diez
            said = "" if int(minutes) == 0 else (" cero " if len(minutes) == 2 and minutes[0] == "0" else " ") + number_words(int(minutes))
            return number_words(int(hours)) + said
    if _is_grouped(token):
        return number_words(int(token.replace(",", "").replace(".", "")))
    grouped = GROUPED_DECIMAL.match(token)
    if grouped:  # 1,500.50 (as Mexico writes it) or 1.500,50: the thousands grouped, then the decimals
        whole, mark, fraction = grouped.group(1, 2, 3) if grouped[1] else grouped.group(4, 5, 6)
        return spell_number(whole) + (" punto " if mark == "." else " coma ") + spell_number(fraction)
    for mark, word in ((".", "punto"), (",", "coma")):
        whole, sep, fraction = token.partition(mark)
        if sep and whole.isdigit() and fraction.isdigit():
            if len(fraction) > 2 or fraction.startswith("0"):  # 3.14159, 0.05: digit by digit
                return f"{number_words(int(whole))} {word} " + " ".join(_UNITS[int(d)] for d in fraction)
            return f"{number_words(int(whole))} {word} {number_words(int(fraction))}"
    if token.isdigit():
        return number_words(int(token))
    return " ".join(_UNITS[int(c)] for c in token if c.isdigit())  # anything else numeric: its digits, one by one


def _is_grouped(token: str) -> bool:
    """1,000,000 or 1.000.000: digit groups of three."""
    for mark in (",", "."):
        parts = token.split(mark)
        if len(parts) > 1 and parts[0].isdigit() and 1 <= len(parts[0]) <= 3 and all(len(p) == 3 and p.isdigit() for p in parts[1:]):
            return True
    return False


_ROMAN = (("M", 1000), ("CM", 900), ("D", 500), ("CD", 400), ("C", 100), ("XC", 90), ("L", 50), ("XL", 40),
          ("X", 10), ("IX", 9), ("V", 5), ("IV", 4), ("I", 1))


def roman_value(token: str) -> int | None:
    """The value of an upper-case Roman numeral written the usual way (XXI → 21), else None (MIX, IIII)."""
    if not token or not set(token) <= set("IVXLCDM"):
        return None
    value, rest = 0, token
    for letters, amount in _ROMAN:
        while rest.startswith(letters):
            value, rest = value + amount, rest[len(letters):]
    if rest or not 0 < value < 4000:
        return None
    again, left = "", value
    for letters, amount in _ROMAN:  # only the canonical spelling: "IIII" or "VX" are words, not numbers
        while left >= amount:
            again, left = again + letters, left - amount
    return value if again == token else None


def money_words(token: str) -> str:
    """$50 → cincuenta pesos, $1 → un peso, $1,500.50 → mil quinientos pesos con cincuenta centavos."""
    grouped = GROUPED_DECIMAL.match(token)
    if grouped:
        whole, cents = grouped.group(1, 3) if grouped[1] else grouped.group(4, 6)
    elif token.isdigit() or _is_grouped(token):
        whole, cents = token, ""
    else:  # 2.50, 2,5: pesos and centavos; anything else is read as a number, then "pesos"
        left, sep, right = token.replace(",", ".").partition(".")
        if not (sep and left.isdigit() and right.isdigit() and len(right) <= 2):
            return spell_number(token) + " pesos"
        whole, cents = left, right
    amount = int(whole.replace(",", "").replace(".", ""))
    said = f"{_apocope(number_words(amount))} {'peso' if amount == 1 else 'pesos'}"
    if cents and int(cents[:2].ljust(2, "0")):
        said += f" con {_apocope(number_words(int(cents[:2].ljust(2, '0'))))} centavos"  # .5 is fifty centavos
    return said
