"""Every class of bad spec input gets one SourceError naming file, line, column and clause.

The expected positions are counted by hand in the small texts below (1-based line and column).
"""

from __future__ import annotations

import pytest

from gaitopt.cli import main as cli_main
from gaitopt.errors import InputError, SourceError, UnknownNameError
from gaitopt.spec import load, parse, parse_set_args
from gaitopt.spec import parser as P

HEAD = "spec t\nparam int M = 2;\nenv boolean[M] l;\nsys boolean[M] p;\nsys Int(0..3) x;\n"
# the clause under test is always on line 6

CASES = {
    # name: (clause text on line 6, column, clause label, words the message must contain)
    "syntax error": ("gar S1: G (p[0] & );", 19, "S1", "syntax error: unexpected ')'"),
    "bad character": ("gar S1: G p[0] $ p[1];", 16, "S1", "unexpected character '$'"),
    "undeclared name": ("gar S1: G q -> next(p[0]);", 11, "S1", "undeclared name q"),
    "int compared with bool": ("gar S1: G x = p[0];", 13, "S1",
                               "compares an integer with a boolean"),
    "value out of range": ("gar S1: G next(x) = 7;", 21, "S1", "value 7 out of range 0..3 of x"),
    "index out of range": ("gar S1: G p[2];", 13, "S1", "index 2 out of range 0..1 of p"),
    "integer as formula": ("gar S1: G x + 1;", 11, "S1", "integer expression, not a formula"),
    "boolean in arithmetic": ("gar S1: G x + p[0] = 2;", 15, "S1", "needs an integer"),
    "nested temporal": ("gar S1: G (p[0] -> GF p[1]);", 20, "S1", "nested inside a formula"),
    "next inside next": ("gar S1: G next(p[0] & next(p[1]));", 23, "S1", "next inside next"),
    "env safety reads sys next": ("asm A1: G l[0] -> next(p[0]);", 24, "A1",
                                  "environment safety reads the system's next value next(p0)"),
    "next in init": ("gar ini I1: next(p[0]);", 18, "I1", "in an initial condition"),
    "next next in liveness": ("gar L1: GF next(next(p[0]));", 17, "L1", "next inside next"),
    "eventually alone": ("gar L1: F p[0];", 9, "L1", "F (eventually) alone is outside GR(1)"),
    "env init reads sys": ("asm ini I1: p[0];", 13, "I1", "reads system variable p0"),
    "ini with G": ("gar ini I1: G p[0];", 13, "I1", "'ini' clause I1 cannot start with G"),
    "array without index": ("gar S1: G p;", 11, "S1", "p is an array of 2"),
    "non-constant index": ("gar S1: G p[x];", 13, "S1", "index of p must be constant"),
    "modulo by zero": ("gar S1: G next(x) = x % (M - 2);", 26, "S1", "modulo by zero"),
    "wrong define arity": ("define d(i) := p[i];\ngar S1: G d(0, 1);", None, "S1",
                           "takes 1 argument(s), got 2"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_error_names_file_line_col_clause(case):
    text, col, label, words = CASES[case]
    with pytest.raises(SourceError) as info:
        parse(HEAD + text + "\n", file="bad.gr1")
    err = info.value
    line = 6 + text.count("\n") if col is None else 6
    assert (err.file, err.clause) == ("bad.gr1", label)
    assert err.line == line
    if col is not None:
        assert err.col == col
    msg = str(err)
    assert msg.startswith(f"bad.gr1:{line}:{err.col}: ")
    assert msg.endswith(f"(in clause {label})")
    assert words in msg
    assert "\n" not in msg


def test_syntax_error_at_end_of_input():
    with pytest.raises(SourceError) as info:
        parse(HEAD + "gar S1: G p[0] &\n", file="bad.gr1")
    assert (info.value.line, info.value.col, info.value.clause) == (7, 1, "S1")
    assert "unexpected end of input" in str(info.value)


def test_duplicate_label():
    with pytest.raises(SourceError) as info:
        parse(HEAD + "gar S1: G p[0];\ngar S1: G p[1];\n", file="bad.gr1")
    assert (info.value.line, info.value.col, info.value.clause) == (7, 5, "S1")


def test_unknown_parameter_names_valid_ones():
    with pytest.raises(SourceError) as info:
        parse(HEAD, file="bad.gr1", params={"K": 3})
    msg = str(info.value)
    assert msg.startswith("bad.gr1:1:1: unknown parameter K") and "parameters: M" in msg


def test_bad_parameter_values():
    with pytest.raises(SourceError) as info:
        load("gait_planner_1", {"N": 2})
    err = info.value
    assert err.file.endswith("gait_planner_1.gr1") and err.line == 7
    assert "parameter N=2 (set) out of its range 4..4096" in str(err)
    with pytest.raises(SourceError, match="bad value True"):
        parse(HEAD, params={"M": True})
    with pytest.raises(SourceError, match="array l has size 0"):
        parse(HEAD, params={"M": 0})


@pytest.mark.parametrize("item", ["M", "M=", "M=x", "=3", "M=1.5", "3M=1"])
def test_set_args_errors(item):
    with pytest.raises(InputError) as info:
        parse_set_args([item])
    assert info.value.param == "--set" and info.value.value == item
    with pytest.raises(InputError, match="given twice"):
        parse_set_args(["M=1", "M=2"])


def test_unknown_spec_name_lists_shipped(tmp_path):
    with pytest.raises(UnknownNameError) as info:
        load("gait_contoller")
    assert "gait_controller" in str(info.value) and "variants/gait_controller_no_place" in str(
        info.value)
    with pytest.raises(InputError, match="no such file"):
        load(tmp_path / "missing.gr1")


# ----------------------------------------------------------------------------- limits


def test_input_too_large():
    with pytest.raises(SourceError, match="too large"):
        parse("sys boolean a;" + " " * P.MAX_TEXT_CHARS)


def test_nesting_too_deep():
    with pytest.raises(SourceError, match="nested too deeply") as info:
        parse("sys boolean a;\ngar ini X: " + "!" * (P.MAX_DEPTH + 5) + "a;", file="d.gr1")
    assert info.value.file == "d.gr1" and info.value.line == 2


def test_define_chain_expanding_exponentially():
    defs = "".join(f"define d{i + 1} := d{i} & d{i};\n" for i in range(40))
    with pytest.raises(SourceError, match="more than 500000 formula nodes") as info:
        parse("sys boolean a;\ndefine d0 := a;\n" + defs + "gar ini X: d40;", file="x.gr1")
    assert info.value.clause == "X"


def test_quantifier_range_too_large():
    with pytest.raises(SourceError, match="too large"):
        parse("param int N = 100000000;\nsys boolean a;\ngar ini X: forall i in 0..N . a;")


def test_recursive_define():
    with pytest.raises(SourceError, match="recursive define: a -> b -> a"):
        parse("sys boolean x;\ndefine a := b;\ndefine b := a;\ngar ini X: a;")


def test_spec_text_is_never_python():
    # a name that would be harmful if evaluated is just an undeclared name
    with pytest.raises(SourceError, match="undeclared name __import__"):
        parse("sys boolean a;\ngar ini X: __import__;")
    with pytest.raises(SourceError, match="syntax error"):
        parse("sys boolean a;\ngar ini X: __import__('os').system('true');")


# ----------------------------------------------------------------------------- CLI


def test_cli_prints_one_line_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.gr1"
    bad.write_text(HEAD + "gar S1: G x = p[0];\n")
    assert cli_main(["spec", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"gaitopt: error: {bad}:6:13: type error: '=' compares an integer with a "
                   f"boolean (in clause S1)")
    assert cli_main(["spec", "gait_controller", "--set", "Q=1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown parameter Q" in err and "Traceback" not in err


def test_modulo_by_a_variable_is_rejected():
    # before: accepted, and evaluate() raised ZeroDivisionError at x = 0 in monitors/checkers
    # while the BDD encoder refused the same formula
    with pytest.raises(SourceError) as info:
        parse(HEAD + "gar S1: G next(x) = 3 % x;\n", file="bad.gr1")
    err = info.value
    assert (err.line, err.col, err.clause) == (6, 25, "S1")
    assert "'%' needs a constant divisor" in str(err)
    # constant divisors (parameters, quantified variables) stay fine
    spec = parse(HEAD + "gar S1: G forall k in 1..2 . next(x) = (x + 1) % (k + M);\n")
    assert spec.labels == ["S1"]


def test_gr1_check_and_parser_give_the_same_placement_messages():
    """The GR(1) placement rules are written once (gr1.placement_problem): a hand-built Spec
    checked with gr1.check and the same clause parsed from text get the same message."""
    from dataclasses import replace

    from gaitopt.spec import gr1

    cases = [  # (clause text, label, kind, formula)
        ("asm A1: G l[0] -> next(p[0]);", "A1", "env_safety", "l[0] -> next(p[0])"),
        ("gar ini I1: next(p[0]);", "I1", "sys_init", "next(p[0])"),
        ("asm ini I1: p[0];", "I1", "env_init", "p[0]"),
    ]
    for text, label, kind, formula in cases:
        with pytest.raises(SourceError) as parsed:
            parse(HEAD + text + "\n", file="bad.gr1")
        # the same formula as a legal sys safety clause, relabelled with the bad kind
        spec = parse(HEAD + f"gar Z: G {formula};\n")
        bad = spec.with_clauses([replace(spec.clause("Z"), label=label, kind=kind)])
        with pytest.raises(SourceError) as checked:
            gr1.check(bad)
        assert checked.value.message == parsed.value.message
        assert checked.value.clause == parsed.value.clause == label


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--to", "nonsense"], "gaitopt spec --to: format='nonsense': unknown format; valid: "
                               "slugsin, spc, structuredslugs"),
        (["--set", "M=abc"], "--set='M=abc': value of M must be an integer, got 'abc'"),
        (["--set", "M"], "--set='M': expected K=V"),
        (["--set", "N=99999999999999999999"], "value of N is too large"),
    ],
)
def test_cli_bad_options_one_line(argv, needle, capsys):
    # before: --to nonsense was argparse's 4-line usage block
    assert cli_main(["spec", "gait_controller", *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "usage" not in err


def test_cli_bad_spec_files_one_line(tmp_path, capsys):
    binary = tmp_path / "bin.gr1"
    binary.write_bytes(bytes(range(256)) * 4)
    nul = tmp_path / "nul.gr1"
    nul.write_bytes(b"\x00\x01binary")
    cases = [
        (tmp_path / "missing.gr1", "no such file"),
        (tmp_path, "is a directory"),  # before: "no such file"
        (binary, f"{binary}:1:1: not UTF-8 text"),
        (nul, f"{nul}:1:1: syntax error: unexpected character"),
    ]
    for path, needle in cases:
        assert cli_main(["spec", str(path)]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1 and "Traceback" not in err, err
        assert str(path) in err


def test_huge_spec_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    # before: load() read the whole file into memory and only then compared its size
    big = tmp_path / "big.gr1"
    big.write_text("sys boolean a;\n" * 10)
    monkeypatch.setattr(P, "MAX_SLUGS_CHARS", 10)  # limit 40 bytes; the file has 150

    def no_read(self):
        raise AssertionError("read_bytes called on an over-size file")

    monkeypatch.setattr(type(big), "read_bytes", no_read)
    with pytest.raises(SourceError, match=r"spec file too large \(150 bytes; limit 40\)") as info:
        load(big)
    assert info.value.file == str(big)
