"""Run a benchmark snippet against scdata as it is here *and* as it was before a commit, in one
run, so a ratio compares like with like (same data, same machine, same load).

The previous implementation is ``git archive REV scdata`` extracted into a temporary folder;
each side runs in its own subprocess with ``PYTHONPATH`` pointing at its copy, alternately, and
prints one JSON line. Default REV: the parent of the commit that introduced ``scdata/jobs.py``
(the implementation before the one job engine of issue 11).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def default_previous() -> str:
    """The commit before ``scdata/jobs.py`` existed (falls back to ``HEAD~1``)."""
    r = subprocess.run(
        ["git", "log", "--diff-filter=A", "--format=%H", "--", "scdata/jobs.py"],
        cwd=ROOT, capture_output=True, text=True, check=False,
    )  # fmt: skip
    first = r.stdout.split()[-1:] if r.returncode == 0 else []
    return f"{first[0]}^" if first else "HEAD~1"


@contextlib.contextmanager
def previous_checkout(rev: str) -> Iterator[Path]:
    """A temporary folder holding ``scdata/`` (and ``tests/`` helpers) as of ``rev``."""
    with tempfile.TemporaryDirectory(prefix="scdata_prev_") as tmp:
        data = subprocess.run(
            ["git", "archive", "--format=tar", rev, "scdata", "tests"],
            cwd=ROOT, capture_output=True, check=True,
        ).stdout  # fmt: skip
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            tar.extractall(tmp, filter="data")
        yield Path(tmp)


def run_side(root: Path, code: str, args: dict[str, Any], timeout: float = 3600) -> Any:
    """Run ``code`` (which reads ``ARGS`` and prints one JSON line last) with ``root`` first on
    the path; returns the parsed JSON."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    prog = f"import json, sys\nARGS = json.loads(sys.argv[1])\n{code}"
    r = subprocess.run(
        [sys.executable, "-c", prog, json.dumps(args)],
        capture_output=True, text=True, env=env, timeout=timeout, check=False, cwd=root,
    )  # fmt: skip
    if r.returncode != 0:
        raise RuntimeError(f"benchmark side {root} failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])
