"""Model code in a child process: a model that crashes, exits or is killed fails a batch, not the run.

:class:`IsolatedAdapter` is an adapter (``name``, ``input_spec``, ``complete``) whose model lives
in a child process it starts and talks to. The child is ``python -c ...`` with this process's
``sys.path`` (the same scdata and the same adapter modules), connected by a private socket pair
(:func:`socket.socketpair`): the inputs go there and the outputs come back as messages of
:mod:`multiprocessing.connection` (pickled between these two processes only, never read from
a file). The child builds the adapter itself (:func:`scdata.adapters.registry.load_adapter`),
then answers one ``complete`` call at a time. An :class:`~scdata.adapters.base.ImplicitOutput`
(a function, which cannot leave the process) is run through the seed's sampler in the child
(:func:`scdata.adapters.sampling.sample_implicit`, with the run's sampler settings) and comes
back as a :class:`~scdata.adapters.base.PointsOutput` with the sampler's confidence, clipped to
[0, 1] as :func:`scdata.adapters.prepare.to_completion` does for an implicit output.

When the child ends during a call (``os._exit``, a segmentation fault, a ``SIGKILL`` from the
kernel's out-of-memory killer), ``complete`` raises :class:`ModelProcessDied` saying how it
ended; the next call starts a new child (the adapter is built again). After
:data:`MAX_DEATHS` deaths in a row (no call answered in between) no child is started again and
every later call fails at once. An exception or ``sys.exit`` inside ``complete`` is raised
here as it was there (the child goes on). A call that runs past ``timeout`` (plus
:data:`TIMEOUT_GRACE_S`) kills the child and fails every later call. The child ends when this
process ends (it watches its parent) and when the adapter is garbage-collected or closed.

What it costs per batch (sending the inputs and outputs across): ``benchmarks/bench_isolation.py``.
"""

from __future__ import annotations

import contextlib
import copy
import json
import os
import pickle
import signal
import socket
import subprocess
import sys
import weakref
from collections.abc import Mapping, Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from scdata.adapters.base import (
    ARRAY_OUTPUTS,
    ImplicitOutput,
    InputSpec,
    ModelInput,
    Output,
    PointsOutput,
)
from scdata.adapters.sampling import SamplerConfig

#: Deaths in a row after which the model's process is not started again.
MAX_DEATHS = 3
#: Seconds past the caller's timeout before a hung child is killed (the caller gives up first).
TIMEOUT_GRACE_S = 2.0
#: What the child runs: its argv is (socket fd, parent pid, JSON of the parent's sys.path).
_CHILD_CODE = (
    "import sys, json; sys.path[:0] = json.loads(sys.argv[3]); "
    "from scdata.adapters.isolation import child_main; child_main(int(sys.argv[1]), int(sys.argv[2]))"
)
_WHY_SIGNAL = {
    "SIGSEGV": "a segmentation fault in the model or a library it calls",
    "SIGKILL": "out of memory? the kernel's out-of-memory killer sends SIGKILL",
    "SIGABRT": "aborted, e.g. a failed assertion in native code",
    "SIGBUS": "a bus error in native code",
    "SIGFPE": "a floating-point exception in native code",
}


class ModelProcessDied(RuntimeError):
    """The model's child process ended (or was not started again) during ``complete``."""


class ModelProcessTimeout(TimeoutError):
    """A ``complete`` call ran past its timeout: the model's process was killed."""


def describe_exit(returncode: int | None) -> str:
    """How a process ended, for people: ``exited with status 0 (...)``, ``killed by SIGSEGV (...)``."""
    if returncode is None:
        return "stopped answering"
    if returncode == 0:
        return "exited with status 0 (os._exit, or exit() called from native code)"
    if returncode > 0:
        return f"exited with status {returncode}"
    try:
        name = signal.Signals(-returncode).name
    except ValueError:
        name = f"signal {-returncode}"
    why = _WHY_SIGNAL.get(name)
    return f"was killed by {name}" + (f" ({why})" if why else "")


class _Child:
    """One running child: its process and connection (what the finalizer stops)."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen[bytes] | None = None
        self.conn: Connection | None = None

    def stop(self) -> None:
        conn, proc = self.conn, self.proc
        self.conn = self.proc = None
        if conn is not None:
            with contextlib.suppress(OSError):
                conn.send(("stop",))
            conn.close()
        if proc is not None and proc.poll() is None:
            try:
                proc.wait(timeout=2)
            except subprocess.TimeoutExpired:
                proc.kill()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    proc.wait(timeout=10)

    def kill(self) -> int | None:
        """Kill the process now; its return code."""
        conn, proc = self.conn, self.proc
        self.conn = self.proc = None
        if conn is not None:
            conn.close()
        if proc is None:
            return None
        if proc.poll() is None:
            proc.kill()
        try:
            return proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            return None


class _Died(Exception):
    pass


class IsolatedAdapter:
    """The adapter ``ref`` (with ``args``) built and run in a child process (module docstring).

    ``sampler``: the base sampler settings for implicit outputs (None: the paper's);
    ``timeout``: the longest one ``complete`` call may take, seconds (None: no limit).
    Raises :class:`~scdata.adapters.registry.AdapterLoadError` naming ``ref`` when the adapter
    cannot be built (or its process ends while building it).
    """

    def __init__(
        self,
        ref: str,
        args: Mapping[str, Any] | None = None,
        sampler: SamplerConfig | None = None,
        timeout: float | None = None,
    ) -> None:
        self.ref = ref
        self.args = dict(args or {})
        self.sampler = sampler
        self.timeout = timeout
        self.deaths = 0
        self.starts = 0
        self._gone: str | None = None
        self._child = _Child()
        self._finalizer = weakref.finalize(self, self._child.stop)
        from scdata.adapters.registry import AdapterLoadError

        try:
            info = self._start()
        except _Died as e:
            raise AdapterLoadError(f"adapter {ref!r}: its process {e} while building it") from None
        except RuntimeError as e:
            raise AdapterLoadError(str(e)) from None
        self.name: str = info["name"]
        self.input_spec: InputSpec = info["input_spec"]
        self.model_type: str = info["type"]
        self._fingerprint: tuple[str, str] | None = info["fingerprint"]

    # -- the child ----------------------------------------------------------------------------
    def _start(self) -> dict[str, Any]:
        """Start a child and build the adapter there; its description. Raises ``_Died`` (the
        child ended) or ``RuntimeError`` (building failed, with the message)."""
        mine, theirs = socket.socketpair()
        path = [p or os.getcwd() for p in sys.path]
        try:
            proc = subprocess.Popen(
                [sys.executable, "-c", _CHILD_CODE, str(theirs.fileno()), str(os.getpid()),
                 json.dumps(path)],
                pass_fds=(theirs.fileno(),),
            )  # fmt: skip
        finally:
            theirs.close()
        self.starts += 1
        self._child.proc, self._child.conn = proc, Connection(mine.detach())
        self._send(("build", self.ref, self.args))
        kind, payload = self._recv(None)
        if kind != "ready":
            self._child.stop()
            raise RuntimeError(str(payload))
        return dict(payload)

    def _send(self, msg: Any) -> None:
        conn = self._child.conn
        assert conn is not None
        try:
            conn.send(msg)
        except (BrokenPipeError, ConnectionError, EOFError):
            raise _Died(describe_exit(self._child.kill())) from None

    def _recv(self, timeout: float | None) -> Any:
        conn, proc = self._child.conn, self._child.proc
        assert conn is not None and proc is not None
        waited = 0.0
        while not conn.poll(1.0):  # slices: a grandchild holding the socket hides the EOF
            waited += 1.0
            if proc.poll() is not None and not conn.poll(0.1):
                raise _Died(describe_exit(self._child.kill()))
            if timeout is not None and waited > timeout:
                self._child.kill()
                raise ModelProcessTimeout(f"complete() did not return within {timeout:g} s")
        try:
            return conn.recv()
        except (EOFError, OSError):
            raise _Died(describe_exit(self._child.kill())) from None
        except Exception as e:  # e.g. an exception class this process cannot import
            raise RuntimeError(
                f"the model's process sent an answer this process cannot read ({_why(e)})"
            ) from None

    # -- the adapter --------------------------------------------------------------------------
    def fingerprint(self) -> str:
        """The model's type and its own ``fingerprint()`` (empty when it defines none)."""
        if self._fingerprint is not None and self._fingerprint[0] == "error":
            raise RuntimeError(self._fingerprint[1])
        fp = "" if self._fingerprint is None else self._fingerprint[1]
        return f"{self.model_type}:{fp}"

    def complete(self, inputs: Sequence[ModelInput]) -> list[Output | BaseException | None]:
        """One output per input from the model's process; an item may be the exception that
        converting it there raised (a failed sample). Raises what ``complete`` raised there,
        :class:`ModelProcessDied` when the process ended, :class:`ModelProcessTimeout`."""
        if self._gone is not None:
            raise ModelProcessDied(f"not run: {self._gone}")
        try:
            if self._child.conn is None:
                self._start()
            self._send(("complete", list(inputs), self.sampler))
            limit = None if self.timeout is None else self.timeout + TIMEOUT_GRACE_S
            kind, payload = self._recv(limit)
        except _Died as e:
            self.deaths += 1
            msg = f"the model's process {e} during complete() on {len(inputs)} input(s)"
            if self.deaths >= MAX_DEATHS:
                self._gone = f"the model's process ended {self.deaths} times in a row (last: {e})"
                msg += "; it is not started again"
            else:
                msg += "; a new one is started for the next call"
            raise ModelProcessDied(msg) from None
        except ModelProcessTimeout as e:
            self._gone = f"an earlier call timed out ({e})"
            raise
        except RuntimeError as e:  # building it again failed
            self._gone = f"building the adapter again failed ({e})"
            raise ModelProcessDied(f"not run: {self._gone}") from None
        self.deaths = 0
        if kind == "raised":
            raise payload
        return list(payload)

    def close(self) -> None:
        """Stop the model's process (also done when this object is garbage-collected)."""
        self._finalizer()


# ---------------------------------------------------------------------------------------------
# the child's side


def _why(e: BaseException) -> str:
    if isinstance(e, SystemExit):
        return f"sys.exit({e.code!r})"
    return f"{type(e).__name__}: {e}"


def _portable(out: Any, inp: ModelInput | None, sampler: SamplerConfig | None) -> Any:
    """``out`` as something that can leave the process: numpy arrays; an implicit output
    sampled here; an exception for a sample that failed."""
    from scdata.adapters.prepare import AdapterOutputError, implicit_points

    where = inp.sample_id if inp is not None else "an extra output"
    try:
        if isinstance(out, ImplicitOutput):
            points, conf = implicit_points(out, sampler, where)
            return PointsOutput(np.asarray(points), conf)
        if isinstance(out, ARRAY_OUTPUTS):
            return out.to_numpy()
        return out
    except (Exception, SystemExit) as e:  # the sampler calls the model's function
        if isinstance(e, AdapterOutputError):
            return e
        return AdapterOutputError(f"{where}: {_why(e)} while converting the output")


def _sendable(x: Any, what: str) -> Any:
    try:
        pickle.dumps(x)
    except Exception as e:
        return RuntimeError(f"{what} cannot be sent back from the model's process ({_why(e)})")
    return x


def _portable_error(e: BaseException) -> BaseException:
    """``e`` if the parent can rebuild it (copied here the way unpickling rebuilds it, and of a
    class the parent can import), else a RuntimeError with its type and message."""
    if not type(e).__module__.startswith("scdata_adapter_"):  # not from an adapter file
        try:
            copy.deepcopy(e)
            pickle.dumps(e)
            return e
        except Exception:
            pass
    return RuntimeError(_why(e))


def child_main(fd: int, parent_pid: int) -> None:
    """The child: build the adapter asked for, then answer ``complete`` calls until told to
    stop or the connection closes."""
    from scdata.parallel import watch_parent

    watch_parent(parent_pid, kernel_signal=False)
    conn = Connection(fd)
    try:
        _, ref, args = conn.recv()
    except EOFError:
        return
    from scdata.adapters.registry import load_adapter

    try:
        adapter = load_adapter(ref, args)
        fp = getattr(adapter, "fingerprint", None)
        fpr: tuple[str, str] | None = None
        if callable(fp):
            try:
                fpr = ("ok", str(fp()))
            except (Exception, SystemExit) as e:
                fpr = ("error", _why(e))
        info = {
            "name": str(getattr(adapter, "name", "")).strip() or type(adapter).__name__,
            "input_spec": adapter.input_spec,
            "type": f"{type(adapter).__module__}.{type(adapter).__qualname__}",
            "fingerprint": fpr,
        }
    except (Exception, SystemExit) as e:
        conn.send(("error", str(e) if not isinstance(e, SystemExit) else _why(e)))
        return
    conn.send(("ready", _sendable(info, "the adapter's description")))
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg[0] != "complete":
            return
        _, inputs, sampler = msg
        try:
            outs = list(adapter.complete(inputs))
        except SystemExit as e:
            conn.send(("raised", RuntimeError(f"complete() called sys.exit({e.code!r})")))
            continue
        except Exception as e:
            conn.send(("raised", _portable_error(e)))
            continue
        res = [_portable(o, inputs[i] if i < len(inputs) else None, sampler)
               for i, o in enumerate(outs)]  # fmt: skip
        try:
            conn.send(("done", res))
        except Exception:  # one output that does not pickle: fail that sample only
            conn.send(("done", [_sendable(o, f"output {i} ({type(o).__name__})")
                                for i, o in enumerate(res)]))  # fmt: skip
