"""An output-folder lock: two scdata runs never write into the same folder at once.

``with output_lock(out_dir, "render"):`` creates ``<out_dir>/.scdata.lock`` holding the owner's
pid, host, command and start time (JSON), and holds an exclusive ``fcntl.flock`` on it for the
run. A second run on the same folder stops at once with :class:`LockError` naming the holder.

Staleness: the kernel drops a ``flock`` when its process dies (SIGKILL included), so a lock file
left by a killed run is simply taken over (the old holder is reported). Where ``flock`` is not
available (Windows, some network file systems) the lock falls back to creating the file with
``O_CREAT | O_EXCL``; a file found there whose pid no longer runs on this host is stale and
taken over, a file from another host is honoured (its pid cannot be checked from here).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import json
import os
import socket
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

LOCK_NAME = ".scdata.lock"


class LockError(OSError):
    """The output folder is in use by another run (or the lock cannot be made); names both."""


@dataclass(frozen=True)
class LockInfo:
    """Who holds (or held) a lock."""

    pid: int
    host: str
    purpose: str
    command: str
    started_utc: str

    def describe(self) -> str:
        return (
            f"pid {self.pid} on host {self.host} ({self.purpose}, started {self.started_utc}; "
            f"command: {self.command})"
        )

    @classmethod
    def from_text(cls, text: str) -> LockInfo | None:
        try:
            d = json.loads(text)
            return cls(
                int(d["pid"]),
                str(d["host"]),
                str(d.get("purpose", "?")),
                str(d.get("command", "?")),
                str(d.get("started_utc", "?")),
            )
        except (ValueError, KeyError, TypeError):
            return None


def _me(purpose: str) -> LockInfo:
    return LockInfo(
        pid=os.getpid(),
        host=socket.gethostname(),
        purpose=purpose,
        command=" ".join(sys.argv)[:500],
        started_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    )


def pid_alive(pid: int) -> bool:
    """True when a process ``pid`` exists on this host (zombies count as dead)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, owned by someone else
    with contextlib.suppress(OSError):  # Linux: a zombie has exited already
        stat = Path(f"/proc/{pid}/stat").read_text()
        if stat.rsplit(")", 1)[1].split()[0] == "Z":
            return False
    return True


def read_lock(out_dir: str | os.PathLike[str]) -> LockInfo | None:
    """The holder recorded in ``out_dir``'s lock file (``None`` when there is none)."""
    try:
        return LockInfo.from_text((Path(out_dir) / LOCK_NAME).read_text(encoding="utf-8"))
    except OSError:
        return None


class OutputLock:
    """The lock on one output folder; use :func:`output_lock`. ``took_over``: the holder of a
    stale lock file found at acquisition (a killed run), if any."""

    def __init__(self, out_dir: str | os.PathLike[str], purpose: str) -> None:
        self.dir = Path(out_dir)
        self.path = self.dir / LOCK_NAME
        self.purpose = purpose
        self.took_over: LockInfo | None = None
        self._fd: int | None = None
        self._info = _me(purpose)

    # -- acquisition ---------------------------------------------------------------------
    def acquire(self) -> OutputLock:
        try:
            import fcntl  # noqa: F401
        except ImportError:
            self._acquire_exclusive_create()
            return self
        try:
            self._acquire_flock()
        except OSError as e:
            if isinstance(e, LockError) or e.errno not in (
                errno.ENOLCK,
                errno.EOPNOTSUPP,
                errno.ENOSYS,
            ):
                raise
            self._acquire_exclusive_create()  # file system without flock
        return self

    def _busy(self, holder: LockInfo | None) -> LockError:
        who = holder.describe() if holder else "another process (the lock file is unreadable)"
        return LockError(
            errno.EBUSY,
            f"{self.dir}: output folder is in use by {who}; wait for it to finish, or use "
            f"another --out. If no such run exists, delete {self.path}",
        )

    def _open_error(self, e: OSError) -> LockError:
        return LockError(
            e.errno or errno.EACCES,
            f"{self.dir}: cannot create the lock file {self.path.name} ({e.strerror or e}); "
            "is the output folder writable?",
        )

    def _acquire_flock(self) -> None:
        import fcntl

        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise self._open_error(e) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                os.close(fd)
                if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise self._busy(read_lock(self.dir)) from None
                raise
            # The holder before us may have unlinked the file between our open and flock:
            # then we hold a lock on a dead inode; retry on the current file.
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            old = os.read(fd, 1 << 16).decode("utf-8", "replace")
            prev = LockInfo.from_text(old) if old else None
            if prev is not None and prev.pid != os.getpid():
                self.took_over = prev
            self._write(fd)
            self._fd = fd
            return
        raise LockError(errno.EBUSY, f"{self.dir}: could not take the lock {self.path}")

    def _acquire_exclusive_create(self) -> None:
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                holder = read_lock(self.dir)
                if (
                    holder is not None
                    and holder.host == socket.gethostname()
                    and not pid_alive(holder.pid)
                ):
                    # Stale: its process is gone. Rename it away (atomic: of two runs taking
                    # over at once only one rename succeeds), then retry the exclusive create.
                    grave = self.path.with_name(f"{LOCK_NAME}.stale-{os.getpid()}")
                    try:
                        os.replace(self.path, grave)
                    except FileNotFoundError:
                        continue
                    again = LockInfo.from_text(grave.read_text(encoding="utf-8"))
                    grave.unlink()
                    if again is not None and again.pid != holder.pid:  # someone else's, live
                        raise self._busy(again) from None
                    self.took_over = holder
                    continue
                raise self._busy(holder) from None
            except OSError as e:
                raise self._open_error(e) from None
            self._write(fd)
            self._fd = fd
            return
        raise LockError(errno.EBUSY, f"{self.dir}: could not take the lock {self.path}")

    def _write(self, fd: int) -> None:
        data = json.dumps(self._info.__dict__, sort_keys=True).encode()
        os.lseek(fd, 0, os.SEEK_SET)
        os.ftruncate(fd, 0)
        os.write(fd, data)
        with contextlib.suppress(OSError):
            os.fsync(fd)

    # -- release ---------------------------------------------------------------------------
    def release(self) -> None:
        if self._fd is None:
            return
        # Unlink while still holding the lock, so nobody locks a file we then delete.
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self._fd)  # closing drops the flock
        self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> OutputLock:
        return self.acquire() if self._fd is None else self

    def __exit__(self, *exc: Any) -> None:
        self.release()


@contextlib.contextmanager
def output_lock(
    out_dir: str | os.PathLike[str], purpose: str, log: Any = None
) -> Iterator[OutputLock]:
    """Hold the lock on ``out_dir`` (which must exist) for the ``with`` block.

    Raises :class:`LockError` (an ``OSError``) naming the holder when another live run has it.
    ``log``: called with a message when a stale lock of a killed run is taken over.
    """
    lock = OutputLock(out_dir, purpose).acquire()
    try:
        if lock.took_over is not None and log is not None:
            log(f"{out_dir}: took over the stale lock of {lock.took_over.describe()}")
        yield lock
    finally:
        lock.release()
