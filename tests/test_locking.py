"""The output-folder lock: exclusive, names its holder, survives killed holders."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scdata.locking import LOCK_NAME, LockError, OutputLock, output_lock, pid_alive, read_lock


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_second_lock_is_refused_and_names_holder(tmp_path: Path) -> None:
    with output_lock(tmp_path, "render") as lk:
        assert lk.held and (tmp_path / LOCK_NAME).exists()
        info = read_lock(tmp_path)
        assert info is not None and info.pid == os.getpid() and info.purpose == "render"
        with pytest.raises(LockError) as ei:
            OutputLock(tmp_path, "split").acquire()
        msg = str(ei.value)
        assert f"pid {os.getpid()}" in msg and str(tmp_path) in msg and "render" in msg
    assert not (tmp_path / LOCK_NAME).exists()
    with output_lock(tmp_path, "split") as lk2:  # free again after release
        assert lk2.took_over is None


def test_lock_held_by_other_process(tmp_path: Path) -> None:
    code = (
        "import sys, time; from scdata.locking import output_lock\n"
        "with output_lock(sys.argv[1], 'render'):\n"
        "    print('locked', flush=True); time.sleep(60)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "locked"
        with pytest.raises(LockError, match=f"pid {proc.pid} "):
            OutputLock(tmp_path, "render").acquire()
        os.kill(proc.pid, signal.SIGKILL)  # a killed holder leaves its lock file behind
        proc.wait()
        assert (tmp_path / LOCK_NAME).exists()
        with output_lock(tmp_path, "render") as lk:
            assert lk.took_over is not None and lk.took_over.pid == proc.pid
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize("use_flock", [True, False])
def test_stale_lock_file_of_dead_pid_is_taken_over(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, use_flock: bool
) -> None:
    import socket

    if not use_flock:  # the O_CREAT|O_EXCL fallback (no flock on the file system)
        monkeypatch.setattr(OutputLock, "_acquire_flock", OutputLock._acquire_exclusive_create)
    dead = _dead_pid()
    assert not pid_alive(dead)
    rec = {"pid": dead, "host": socket.gethostname(), "purpose": "render", "command": "x"}
    (tmp_path / LOCK_NAME).write_text(json.dumps(rec))
    logs: list[str] = []
    with output_lock(tmp_path, "split", log=logs.append) as lk:
        assert lk.took_over is not None and lk.took_over.pid == dead
        assert read_lock(tmp_path).pid == os.getpid()  # type: ignore[union-attr]
    assert logs and f"pid {dead}" in logs[0]


def test_exclusive_create_fallback_honours_live_and_foreign_holders(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(OutputLock, "_acquire_flock", OutputLock._acquire_exclusive_create)
    with output_lock(tmp_path, "render"):
        with pytest.raises(LockError, match="in use by pid"):
            OutputLock(tmp_path, "render").acquire()
    # a lock from another host cannot be checked: it is honoured
    rec = {"pid": 1, "host": "some-other-host", "purpose": "render", "command": "x"}
    (tmp_path / LOCK_NAME).write_text(json.dumps(rec))
    with pytest.raises(LockError, match="some-other-host"):
        OutputLock(tmp_path, "render").acquire()


def test_unwritable_folder_gives_clear_error(tmp_path: Path) -> None:
    if os.geteuid() == 0:
        pytest.skip("root ignores permissions")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(LockError, match="cannot create the lock file"):
            OutputLock(d, "render").acquire()
    finally:
        d.chmod(0o700)


def test_lock_race_between_processes(tmp_path: Path) -> None:
    """Eight processes try at once: never two holders at the same time."""
    code = (
        "import sys, time; from scdata.locking import output_lock, LockError\n"
        "t = float(sys.argv[2])\n"
        "while time.time() < t: pass\n"
        "try:\n"
        "    with output_lock(sys.argv[1], 'x'):\n"
        "        a = time.time(); time.sleep(0.5); print('got', a, time.time())\n"
        "except LockError: print('busy')\n"
    )
    start = time.time() + 2.0
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(tmp_path), str(start)],
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(8)
    ]
    outs = [p.communicate(timeout=60)[0].split() for p in procs]
    held = sorted((float(o[1]), float(o[2])) for o in outs if o and o[0] == "got")
    assert held and len(held) + sum(o == ["busy"] for o in outs) == 8, outs
    for (_, end), (begin, _) in itertools.pairwise(held):
        assert begin >= end, held  # intervals never overlap
