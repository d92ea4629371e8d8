"""``--help`` of every verb: a one-line description, a default on every option, an example,
no reStructuredText; ``-q`` / ``-v`` before or after the verb; warnings as one line."""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys

import pytest

from scdata.cli.help import plain
from scdata.cli.logs import from_args
from scdata.cli.main import build_parser


def _verbs() -> list[tuple[str, argparse.ArgumentParser]]:
    out = []

    def walk(p: argparse.ArgumentParser, prefix: str) -> None:
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sp in a.choices.items():
                    out.append((f"{prefix}{name}", sp))
                    walk(sp, f"{prefix}{name} ")

    walk(build_parser(), "")
    return out


VERBS = _verbs()


@pytest.mark.parametrize("name,p", VERBS, ids=[n for n, _ in VERBS])
def test_verb_help(name: str, p: argparse.ArgumentParser) -> None:
    text = p.format_help()
    assert p.description and len(p.description.split("\n")[0]) > 10, name
    assert "example" in (p.epilog or ""), name
    assert "``" not in text and ":func:" not in text, name
    for a in p._actions:
        if not a.option_strings or isinstance(a, argparse._HelpAction):
            continue
        h = p.formatter_class(prog="x")._get_help_string(a)  # type: ignore[attr-defined]
        assert "default" in h.lower(), (name, a.option_strings, h)
    if name != "import":  # a group verb: its sub-verbs run
        assert "-q, --quiet" in text and "-v, --verbose" in text


def test_demo_help_is_plain_text() -> None:
    text = dict(VERBS)["demo"].format_help()
    assert "``" not in text and "every:12" in text and "examples:\n  scdata demo" in text


def test_plain() -> None:
    assert plain("``a`` :func:`scdata.x` **b** `c`") == "a scdata.x b c"


def test_quiet_and_verbose_anywhere() -> None:
    p = build_parser()
    for argv in (["-q", "info", "x"], ["info", "x", "-q"]):
        a = p.parse_args(argv)
        assert from_args(a) == logging.WARNING
    a = p.parse_args(["demo", "-q"])
    from_args(a)
    assert a.no_progress is True  # -q: no progress bars either
    assert from_args(p.parse_args(["-v", "info", "x"])) == logging.DEBUG
    assert from_args(p.parse_args(["info", "x"])) == logging.INFO
    with pytest.raises(SystemExit):
        from_args(p.parse_args(["-q", "info", "x", "-v"]))


def test_warnings_are_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code = ("from scdata.cli.logs import setup, LOGGER; setup(); import warnings; "
            "warnings.warn('3 completion ids are not samples of split x'); "
            "LOGGER.info('rendered 2 objects'); setup(quiet=1); LOGGER.info('hidden')")  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert r.returncode == 0
    assert r.stderr == "warning: 3 completion ids are not samples of split x\nrendered 2 objects\n"
