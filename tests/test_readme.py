"""Every code block of README.md, as written: each ``python`` block runs (in order, in one
scratch folder, on the built-in objects: the API block renders and splits what the later
blocks read), and every ``scdata ...`` line of the shell blocks is accepted by the real
argument parser (running those needs meshes, a cluster, the network or hours)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
_BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)


def blocks(lang: str) -> list[str]:
    return [b for k, b in _BLOCK.findall(README.read_text(encoding="utf-8")) if k == lang]


def shell_commands() -> list[str]:
    """The ``scdata`` command lines of the shell blocks (continuations joined, comments cut)."""
    out = []
    for b in blocks("bash"):
        text = b.replace("\\\n", " ")
        for line in text.splitlines():
            line = line.split(" #")[0].strip()
            if line.startswith("scdata "):
                out.append(line.rstrip("&").strip())
    return out


def test_readme_has_blocks() -> None:
    assert len(blocks("python")) >= 3 and len(shell_commands()) >= 15


@pytest.mark.parametrize("line", shell_commands())
def test_shell_lines_parse(line: str) -> None:
    from scdata.cli.main import build_parser

    argv = shlex.split(line)[1:]
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # argparse's error exit
        pytest.fail(f"README line does not parse ({e.code}): {line}")
    assert getattr(args, "func", None) is not None, line


@pytest.mark.slow
def test_python_blocks_run(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(README.parent), os.environ.get("PYTHONPATH", "")])}  # fmt: skip
    for i, code in enumerate(blocks("python")):
        f = tmp_path / f"readme_block_{i}.py"
        f.write_text(code, encoding="utf-8")
        r = subprocess.run([sys.executable, str(f)], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=900, check=False)  # fmt: skip
        assert r.returncode == 0, f"README python block {i} failed:\n{code}\n{r.stderr[-3000:]}"
    assert (tmp_path / "splits" / "holdout_models.h5").is_file()
    assert (tmp_path / "scores" / "scores.csv").is_file()
