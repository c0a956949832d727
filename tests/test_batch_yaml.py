"""A script's YAML read by the fast path (assetgen.batch.yaml_load) as PyYAML's safe loader reads it: the same
objects, the same errors, on the shipped scripts, on generated documents and on YAML's odd corners."""
from __future__ import annotations

import datetime

import pytest
import yaml
from conftest import REPO
from hypothesis import given, settings
from hypothesis import strategies as st

from assetgen.batch import yaml_load

SAFE = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def outcome(text: str, load) -> str:
    """What a loader makes of ``text``: its objects (repr, so NaN equals NaN) or its error's type and message."""
    try:
        return "ok " + repr(load(text))
    except yaml.YAMLError as error:
        return f"{type(error).__name__} {error}"


def same(text: str) -> None:
    assert outcome(text, yaml_load.load) == outcome(text, lambda t: yaml.load(t, Loader=SAFE)), text


def test_every_shipped_yaml_reads_the_same():
    files = sorted(p for p in [*REPO.glob("templates/**/*.yaml"), *REPO.glob("tests/**/*.yaml")] if "node_modules" not in p.parts)
    assert len(files) >= 3
    for path in files:
        same(path.read_text(encoding="utf-8"))


CORNERS = [
    "",  # no document: None
    "# a comment only\n",
    "---\n...\n",
    "a: 1\n---\nb: 2\n",  # two documents: the safe loader's error
    "a: [1, 2\n",  # a syntax error: the same message
    "a: b: c\n",
    "lines:\n  - {id: x, text: 'Hola', rate: 1.2}\n  - {id: y, text: \"Adiós\", rate: 1_000}\n",
    # YAML 1.1's implicit types, as the safe loader resolves them
    "[yes, no, on, off, y, n, Y, N, True, FALSE, ~, null, Null, '', 0x1F, 0o17, 017, 0b101, -0, +12, 1:30, 190:20:30,"
    " .inf, -.Inf, .NaN, 1e3, 1.5e-3, 6.8523015e+5, 685.230_15e+03, 2001-12-14, 2001-12-14t21:59:43.10-05:00,"
    " 2001-12-14 21:59:43.10, 1.0, -.5, +.5e2, '1', \"2\", =x, <<x, .]",
    "text: |\n  two\n  lines\nfolded: >\n  one\n  line\nkept: |+\n  end\n\n",
    "1: one\n2.5: two\nnull: three\ntrue: four\n2001-12-14: date\n",
    "a: 1\na: 2\n",  # a duplicate key: the last wins
    "a: {}\nb: []\nc: [{}, [[]], {d: {e: [f]}}]\n",
    "? complex\n: key\n",
    "? [a, b]\n: unhashable\n",
    "{[a]: b}\n",
    "a: !!str 1\nb: !!float 2\nc: !custom x\n",  # explicit tags: to the safe loader
    "base: &b {x: 1}\nother: *b\n",  # anchors and aliases
    "base: &b {x: 1}\nmerged: {<<: *b, y: 2}\n",  # a merge key
    "a: =\n",  # the value key, which the safe loader cannot construct
    "s: '  spaced  '\nt: \"tab\\there\"\nu: \"\\u00e9\"\n",
    "deep: " + "[" * 40 + "]" * 40 + "\n",  # past the fast path's depth: the safe loader's answer
    "- a\n- - b\n  - c\n- {d: e}\n",
    "a:\n  - b\n  -\n  - ~\n",
    "a: 12:30:00\nb: 0.\nc: 1__2\nd: 0x_1f\ne: 1,000\n",
]


@pytest.mark.parametrize("text", CORNERS)
def test_yamls_corners_read_the_same(text):
    same(text)


SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.dates(datetime.date(1900, 1, 1), datetime.date(2100, 1, 1)),
    st.sampled_from(["yes", "No", "on", "OFF", "~", "null", "0x1f", "017", "1:30", ".inf", "1_000", "2001-12-14", "<<", "=",
                     "", " ", "a: b", "- x", "#not", "'", '"', "\\", "é ñ ¿?", "line\nbreak", "tab\there"]),
    st.text(max_size=12))
KEYS = st.one_of(st.text(max_size=8), st.integers(-100, 100), st.sampled_from(["id", "text", "yes", "null", "1.5"]))
DOCUMENTS = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(KEYS, inner, max_size=4)),
                         max_leaves=20)


@settings(max_examples=300, deadline=None)
@given(DOCUMENTS, st.sampled_from([None, False, True]), st.sampled_from([None, "'", '"']))
def test_generated_documents_read_the_same(document, flow, style):
    same(yaml.safe_dump(document, default_flow_style=flow, default_style=style, allow_unicode=True))


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("ab:-[]{},'\"#&*!|>?~ \n\t1.0x")), max_size=40))
def test_any_text_reads_the_same_or_fails_the_same(text):
    same(text)
