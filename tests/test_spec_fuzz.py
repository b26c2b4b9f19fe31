"""Hostile input: random text and mutations of the real specs give a Spec or a SourceError,
nothing else (no other exception, no crash, no traceback-worthy failure)."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitopt.errors import SourceError
from gaitopt.spec import parse, resolve
from gaitopt.spec.interchange import read_structuredslugs, to_structuredslugs
from gaitopt.spec.model import Spec

SOURCES = {name: resolve(name).read_text() for name in
           ("gait_controller", "gait_planner_1", "gait_planner_2")}
TOKENS = ["G", "GF", "F", "next(", "(", ")", "[", "]", "&", "|", "!", "->", "<->", "=", "!=",
          "<", "+", "-", "*", "%", "/", "forall", "exists", "in", "..", ".", ";", ":", ":=",
          "asm", "gar", "ini", "define", "param", "env", "sys", "boolean", "Int(", "M", "N",
          "p[0]", "l[i]", "t", "0", "99999999999999999999", "-1", "\n", "//", "/*", "'", "\x00"]


def _outcome(text):
    try:
        spec = parse(text, file="fuzz.gr1")
    except SourceError as err:
        msg = str(err)
        assert msg.startswith("fuzz.gr1:") and "\n" not in msg
        return None
    assert isinstance(spec, Spec)
    return spec


@given(st.text(max_size=300))
def test_random_text(text):
    _outcome(text)


@given(st.lists(st.sampled_from(TOKENS), max_size=60).map(" ".join))
def test_random_token_soup(text):
    _outcome(text)


@settings(suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.sampled_from(sorted(SOURCES)), st.data())
def test_mutated_paper_specs(name, data):
    text = SOURCES[name]
    for _ in range(data.draw(st.integers(1, 4))):
        pos = data.draw(st.integers(0, len(text)))
        op = data.draw(st.sampled_from(["delete", "insert", "replace"]))
        span = data.draw(st.integers(1, 12))
        piece = data.draw(st.sampled_from(TOKENS)) if op != "delete" else ""
        cut = span if op != "insert" else 0
        text = text[:pos] + piece + text[pos + cut:]
    spec = _outcome(text)
    if spec is not None:
        # whatever parses also survives the interchange round trip
        try:
            back = read_structuredslugs(to_structuredslugs(spec))
        except SourceError:
            return
        assert back.vars == spec.vars and back.params == spec.params
        assert [(c.label, c.kind) for c in back.clauses] == [(c.label, c.kind)
                                                             for c in spec.clauses]


@given(st.text(alphabet="[]#:.!&|-><=' \nabxyINPUTOUTPUTENV_SYSINITRANSLIVE0123", max_size=300))
def test_structuredslugs_random_text(text):
    try:
        read_structuredslugs(text, file="f.structuredslugs")
    except SourceError as err:
        assert str(err).startswith("f.structuredslugs:")


@given(st.lists(st.sampled_from(["!", "(", "next(", "G ", "forall i in 0..1 . ", "-"]),
                min_size=1, max_size=400))
def test_deep_nesting_fails_cleanly(prefix):
    """Arbitrarily deep prefixes: a Spec, or a one-line SourceError (nesting, GR(1), types,
    syntax), never a RecursionError or a crash."""
    opened = sum(p.count("(") for p in prefix)
    text = "sys boolean a;\ngar ini X: " + "".join(prefix) + "a" + ")" * opened + ";"
    spec = _outcome(text)
    if spec is not None:
        assert spec.labels == ["X"]
