"""One command line (issue 24 item 8): every list option comma-separated and parsed by one
function, "did you mean" for a misspelt flag, subcommand or scene key, --debug for a
traceback, help texts without reStructuredText markup and with the defaults they state."""
import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.cli import build_parser, main
from pipeline.commands import CommaList, split_list

REPO = Path(__file__).resolve().parents[2]


def _parsers(parser=None, path=("rbcshear",)):
    """(command path, parser) of the top level and every subcommand, nested ones too."""
    parser = parser or build_parser()
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, path + (name,))


PARSERS = list(_parsers())


def _options():
    for path, parser in PARSERS:
        for action in parser._actions:
            if action.option_strings:
                yield path, action


# ---------------------------------------------------------------- lists: one form, one parse
def test_no_option_takes_a_space_separated_list_unless_it_is_a_comma_list():
    """argparse's own nargs lists (an int, '+', '*') are gone: every option that takes more
    than one value is a CommaList, and its help says comma-separated."""
    lists = []
    for path, action in _options():
        if isinstance(action, CommaList):
            lists.append((path, action))
            assert "comma-separated" in (action.help or ""), (path, action.option_strings)
            continue
        assert action.nargs in (None, 0, "?"), (" ".join(path), action.option_strings, action.nargs)
    flags = {a.option_strings[-1] for _, a in lists}
    # the example and the formerly space-separated ones are among them
    assert {"--forces", "--separations", "--axes", "--initial", "--alpha13", "--bracket",
            "--f2-window", "--map-points", "--range", "--outer-viscosity", "--kappa-star"} <= flags


def test_every_list_option_parses_commas_and_the_older_space_form():
    checked = 0
    for path, action in _options():
        if not isinstance(action, CommaList):
            continue
        n = action.count if isinstance(action.count, int) else (min(action.count) if action.count else 3)
        tokens = [str(i + 2) for i in range(n)]          # integers: every item type accepts them
        for values in ([",".join(tokens)], tokens, [",".join(tokens[:1]), *tokens[1:]]):
            ns = argparse.Namespace()
            action(None, ns, values, action.option_strings[-1])
            got = getattr(ns, action.dest)
            assert [str(v).removesuffix(".0") for v in got] == tokens, (path, action.option_strings, got)
        checked += 1
    assert checked >= 20


def test_negative_values_need_no_equals_sign():
    p = build_parser()
    args = p.parse_args(["stretch", "--forces", "-1,-2.5e-1"])
    assert args.forces == [-1.0, -0.25]
    args = p.parse_args(["calibrate", "--f2-window", "-0.11,0.05"])
    assert args.f2_window == [-0.11, 0.05]
    args = p.parse_args(["barrier", "--alpha13", "-0.1,0.05", "--alpha13", "0.02"])
    assert args.alpha13 == [-0.1, 0.05, 0.02]         # repeatable: the lists add up


@pytest.mark.parametrize("argv, fragment", [
    (["classify", "--model", "ks", "--axes", "1,0.25"],
     "argument --axes: '1,0.25': expected 3 comma-separated numbers, got 2"),
    (["stretch", "--forces", "0,,100"], "argument --forces: '0,,100': an empty value; expected "
                                         "comma-separated numbers in pN, e.g. 0,50,100"),
    (["stretch", "--forces", "0,x"], "'x' is not accepted"),
    (["tongues", "--map-points", "61,0"], "argument --map-points: '61,0': '0' is not accepted"),
])
def test_a_bad_list_is_one_line_naming_flag_value_and_what_is_accepted(capsys, argv, fragment):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and fragment in err, err


def test_split_list_is_the_shared_parse():
    assert split_list("--x", "1, 2,3") == [1.0, 2.0, 3.0]
    assert split_list("--x", ["1", "2,3"], int, count=(2, 3)) == [1, 2, 3]
    with pytest.raises(ValueError, match=r"^--x '1,nan': 'nan' is not accepted"):
        split_list("--x", "1,nan")
    with pytest.raises(ValueError, match=r"expected 2 or 3 comma-separated numbers in rad, got 1"):
        split_list("--x", "1", count=(2, 3), unit="rad")


# ---------------------------------------------------------------- did you mean
@pytest.mark.parametrize("argv, line", [
    (["classify", "--modle", "fixed"], "rbcshear classify: error: unrecognized argument --modle; did you mean --model?"),
    (["classify", "--modle=fixed"], "did you mean --model?"),
    (["clasify", "--model", "fixed"], "rbcshear: error: unknown command 'clasify'; did you mean classify?"),
    (["--quite", "scenes"], "rbcshear: error: unrecognized argument --quite; did you mean --quiet?"),
    (["cache", "claen"], "rbcshear cache: error: unknown command 'claen'; did you mean clean?"),
    (["stretch", "--forces", "10", "--vertexes", "300"], "did you mean --vertices?"),
])
def test_a_typo_gets_did_you_mean_in_one_line_with_status_2(capsys, argv, line):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and line in err, err
    assert "required" not in err          # not "--model required" for a misspelt --model


def test_values_that_look_like_flags_are_not_taken_for_typos(capsys):
    # an abbreviation argparse accepts, and a negative value after a flag that takes one
    args = build_parser().parse_args(["classify", "--mod", "fixed", "--eta-eff", "-1"])
    assert args.model == "fixed" and args.eta_eff == -1.0


def test_an_unknown_scene_key_gets_did_you_mean(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text('compute = "staircase"\n[model]\nkind = "fixed"\nU_e = 0.5\npotentail = "F0"\n')
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "model.potentail: unknown key; did you mean potential?" in err, err


# ---------------------------------------------------------------- --debug
def _cli(*argv):
    return subprocess.run([sys.executable, "-m", "pipeline.cli", *argv], capture_output=True, text=True,
                          cwd=REPO, env={"PYTHONPATH": str(REPO), "NUMBA_NUM_THREADS": "1",
                                         "PATH": "/usr/bin:/bin"})


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_the_traceback_of_an_error(where):
    bad = ["factors", "--axes", "1,2,1"]               # a1 < a2: a ValueError in the handler
    plain = _cli(*bad)
    assert plain.returncode == 2 and "Traceback" not in plain.stderr
    assert len(plain.stderr.strip().splitlines()) == 1
    debug = _cli("--debug", *bad) if where == "before" else _cli(*bad, "--debug")
    assert debug.returncode == 1
    assert debug.stderr.startswith("Traceback (most recent call last):")
    assert "ValueError" in debug.stderr.strip().splitlines()[-1]


# ---------------------------------------------------------------- help texts
MARKUP = re.compile(r"``|:(?:py:)?(?:func|mod|class|data|meth|attr|ref|doc|obj|exc):`")


@pytest.mark.parametrize("path", [" ".join(p) for p, _ in PARSERS])
def test_help_has_no_restructuredtext_markup(path):
    parser = dict((" ".join(p), q) for p, q in PARSERS)[path]
    text = parser.format_help()
    assert not MARKUP.search(text), MARKUP.search(text) and text[MARKUP.search(text).start() - 80:][:160]


def test_stated_defaults_are_the_defaults():
    """Where an option has a literal default and its help names one, they agree (the accuracy
    settings follow the preset, and say so with each preset's value)."""
    from reduced_model.presets import accuracy_preset

    checked = 0
    for path, action in _options():
        help_text = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS, []) or "default" not in help_text:
            continue
        shown = help_text % {"default": action.default} if "%(default)" in help_text else help_text
        stated = shown[shown.index("default"):]
        if isinstance(action.default, (int, float)) and not isinstance(action.default, bool):
            numbers = [float(x) for x in re.findall(r"-?\d+(?:\.\d*)?(?:e-?\d+)?", stated)]
            ok = any(abs(x - action.default) <= 1e-12 * max(1.0, abs(x)) for x in numbers)
        elif isinstance(action.default, list):
            ok = ",".join(f"{v:g}" for v in action.default) in stated
        else:
            ok = str(action.default) in shown
        assert ok, (" ".join(path), action.option_strings, action.default, shown)
        checked += 1
    assert checked > 60
    helps = {a.dest: a.help for p, a in _options() if p[-1] == "classify"}
    standard = accuracy_preset("standard")
    for dest, field in (("rtol", "rtol"), ("atol", "atol"), ("t_measure", "t_measure"),
                        ("rotations", "stop_sections")):
        said = {float(x) for x in re.findall(r"(\S+) standard", helps[dest])}
        assert said == {float(getattr(standard, field))}, helps[dest]
