"""A small Chrome DevTools Protocol client for the browser test: start a headless Chromium,
open a page at a given viewport, collect console errors, evaluate JavaScript, take screenshots.

Uses the ``websockets`` package (sync client) and the browser's own ``--remote-debugging-port``;
no browser download, no Selenium / Playwright: Debian's ``chromium`` is enough.
"""

from __future__ import annotations

import base64
import contextlib
import itertools
import json
import os
import re
import shutil
import subprocess
import tempfile
import threading
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_browser() -> str | None:
    """``$SCDATA_BROWSER`` or the first Chromium-family browser on the PATH."""
    env = os.environ.get("SCDATA_BROWSER")
    if env:
        return env if shutil.which(env) or Path(env).is_file() else None
    for b in BROWSERS:
        p = shutil.which(b)
        if p:
            return p
    return None


class Page:
    """One page target over its DevTools websocket."""

    def __init__(self, ws: Any) -> None:
        self.ws = ws
        self.ids = itertools.count(1)
        self.events: list[dict[str, Any]] = []

    def call(self, method: str, timeout: float = 60.0, **params: Any) -> dict[str, Any]:
        i = next(self.ids)
        self.ws.send(json.dumps({"id": i, "method": method, "params": params}))
        end = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(0.1, end - time.monotonic())))
            if msg.get("id") == i:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return dict(msg.get("result", {}))
            self.events.append(msg)

    def wait_event(self, method: str, timeout: float = 60.0) -> dict[str, Any]:
        for e in self.events:
            if e.get("method") == method:
                self.events.remove(e)
                return e
        end = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(0.1, end - time.monotonic())))
            if msg.get("method") == method:
                return msg
            self.events.append(msg)

    def evaluate(self, expr: str, timeout: float = 60.0) -> Any:
        r = self.call("Runtime.evaluate", timeout, expression=expr, returnByValue=True,
                      awaitPromise=True)  # fmt: skip
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expr}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def errors(self) -> list[str]:
        """Console errors, uncaught exceptions and error log entries seen so far."""
        out = []
        for e in self.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.exceptionThrown":
                out.append(json.dumps(p.get("exceptionDetails", {}))[:500])
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append(" ".join(str(a.get("value", a.get("description"))) for a in p["args"]))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append(str(p["entry"].get("text")))
        return out

    def viewport(self, width: int, height: int, mobile: bool) -> None:
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                  deviceScaleFactor=1, mobile=mobile)  # fmt: skip

    def open(self, url: str, settle_s: float = 1.0) -> None:
        self.call("Page.navigate", url=url)
        self.wait_event("Page.loadEventFired", 120)
        time.sleep(settle_s)

    def screenshot(self, path: Path, clip: dict[str, float] | None = None) -> Path:
        kw: dict[str, Any] = {"format": "png"}
        if clip is not None:
            kw["clip"] = {**clip, "scale": 1}
            kw["captureBeyondViewport"] = True
        data = self.call("Page.captureScreenshot", 120, **kw)["data"]
        path.write_bytes(base64.b64decode(data))
        return path


@contextlib.contextmanager
def browser_page(browser: str) -> Iterator[Page]:
    """A headless browser with one page (software WebGL: SwiftShader), closed afterwards."""
    from websockets.sync.client import connect

    with tempfile.TemporaryDirectory(prefix="scdata-browser-") as prof:
        args = [browser, "--headless=new", "--no-sandbox", "--disable-gpu-sandbox",
                "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--no-first-run",
                "--no-default-browser-check", "--disable-extensions", "--hide-scrollbars",
                f"--user-data-dir={prof}", "--remote-debugging-port=0", "about:blank"]  # fmt: skip
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            port = None
            end = time.monotonic() + 60
            assert proc.stderr is not None
            while time.monotonic() < end:
                line = proc.stderr.readline()
                if not line and proc.poll() is not None:
                    raise RuntimeError(f"{browser} exited with {proc.returncode}")
                m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
                if m:
                    port = int(m.group(1))
                    break
            if port is None:
                raise RuntimeError(f"{browser}: no DevTools port announced")
            # keep reading its log, so that a full pipe never blocks the browser
            threading.Thread(target=proc.stderr.read, daemon=True).start()
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=30) as r:
                targets = json.loads(r.read())
            ws_url = next(t["webSocketDebuggerUrl"] for t in targets if t.get("type") == "page")
            with connect(ws_url, max_size=None, open_timeout=30) as ws:
                page = Page(ws)
                for dom in ("Page", "Runtime", "Log"):
                    page.call(f"{dom}.enable")
                yield page
        finally:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
