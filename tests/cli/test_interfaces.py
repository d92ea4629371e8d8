"""Small habits of a command line: `python -m scdata`, a reader closing the pipe early
(`scdata info --json | head`), PEP 561's py.typed shipped with the package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import scdata

ROOT = Path(__file__).resolve().parents[2]


def test_python_dash_m_scdata() -> None:
    r = subprocess.run([sys.executable, "-m", "scdata", "--version"], capture_output=True,
                       text=True, check=False)  # fmt: skip
    assert r.returncode == 0 and r.stdout.strip() == f"scdata {scdata.__version__}"


def test_closed_pipe_is_quiet(tmp_path: Path) -> None:
    # a reader that leaves at once: the writer gets EPIPE on its first flush
    cmd = [sys.executable, "-m", "scdata", "bench", "--list-adapters"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout is not None and p.stderr is not None
    p.stdout.close()
    err = p.stderr.read().decode()
    rc = p.wait(120)
    assert "BrokenPipeError" not in err and "Traceback" not in err, err
    assert rc in (0, 141)
    # the shell's way, with head
    r = subprocess.run(f"{sys.executable} -m scdata bench --list-adapters | head -1",
                       shell=True, capture_output=True, text=True, check=False)  # fmt: skip
    assert r.stdout.startswith("partial") and "Error" not in r.stderr, r.stderr


def test_py_typed_is_shipped() -> None:
    assert (ROOT / "scdata" / "py.typed").is_file()
    text = (ROOT / "pyproject.toml").read_text()
    data = text[text.index("[tool.setuptools.package-data]") :]
    assert 'scdata = ["py.typed"]' in data.split("\n[")[0]
