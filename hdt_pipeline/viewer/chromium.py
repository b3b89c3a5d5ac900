"""Headless Chromium over the DevTools protocol on a pipe (``--remote-debugging-pipe``).

No library and no port: Chromium reads commands on its fd 3 and writes
replies and events on its fd 4, each one JSON message ended by a NUL byte.
:class:`Browser` opens one page, collects its console errors and uncaught
exceptions, evaluates expressions, sends pointer events and takes screenshots.
WebGL2 runs on SwiftShader (software), so the tests need no GPU.
"""

from __future__ import annotations

import base64
import fcntl
import io
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import HdtError

#: the flags of a deterministic software-GL headless page
FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-extensions",
    "--allow-file-access-from-files",
    "--force-device-scale-factor=1",
    "--hide-scrollbars",
    "--remote-debugging-pipe",
)
#: seconds a command may take (loading a page with large embedded data included)
TIMEOUT = 300.0


class BrowserError(HdtError):
    """Chromium is missing, died, or a command failed."""

    exit_code = 1


def chromium_path() -> str | None:
    """The Chromium executable on PATH (Debian's ``chromium``), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _child_fds(commands: int, replies: int) -> None:
    """In the child before exec: ``commands`` as fd 3, ``replies`` as fd 4 (inheritable)."""
    # copies at fd >= 10 first, so that neither dup2 below overwrites the other's source
    a, b = (fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (commands, replies))
    os.dup2(a, 3)
    os.dup2(b, 4)


class Browser:
    """One headless Chromium with one page; use as a context manager."""

    def __init__(self, width: int = 1024, height: int = 768) -> None:
        exe = chromium_path()
        if exe is None:
            raise BrowserError("chromium is not installed (make browser)")
        self._profile = tempfile.mkdtemp(prefix="hdt-chromium-")
        to_r, self._to_w = os.pipe()  # our writes -> chromium's fd 3
        self._from_r, from_w = os.pipe()  # chromium's fd 4 -> our reads
        args = [exe, *FLAGS, f"--user-data-dir={self._profile}", f"--window-size={width},{height}"]
        self._proc = subprocess.Popen(
            args,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            close_fds=False,  # fds 3 and 4 (made by _child_fds) must reach Chromium
            preexec_fn=lambda: _child_fds(to_r, from_w),
        )
        os.close(to_r)
        os.close(from_w)
        self._buf = b""
        self._next = 0
        self.events: list[dict] = []
        self.width, self.height = width, height
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        self._session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})[
            "sessionId"
        ]
        for domain in ("Runtime", "Page", "Log"):
            self.page(f"{domain}.enable")
        self.page(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
        )

    # ------------------------------------------------------------------ protocol
    def _read_message(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            if time.monotonic() > deadline:
                raise BrowserError("chromium did not answer in time")
            chunk = os.read(self._from_r, 1 << 20)
            if not chunk:
                raise BrowserError(f"chromium exited (code {self._proc.poll()})")
            self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        """Send one command and wait for its reply (events meanwhile go to ``events``)."""
        self._next += 1
        msg = {"id": self._next, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._to_w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + TIMEOUT
        while True:
            reply = self._read_message(deadline)
            if reply.get("id") == self._next:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error'].get('message')}")
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    def page(self, method: str, params: dict | None = None) -> dict:
        """A command to the page's session."""
        return self.send(method, params, self._session)

    # ------------------------------------------------------------------ page
    def open(self, path: str | Path, ready: str = "window.hdt && window.hdt.ready") -> float:
        """Load a local file and wait until ``ready`` is true; returns the seconds it took."""
        start = time.perf_counter()
        self.page("Page.navigate", {"url": Path(path).resolve().as_uri()})
        deadline = time.monotonic() + TIMEOUT
        while not self.evaluate(f"Boolean({ready})"):
            if self.errors() or time.monotonic() > deadline:
                raise BrowserError(f"page not ready: {self.errors() or 'timed out'}")
            time.sleep(0.05)
        return time.perf_counter() - start

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page (promises awaited)."""
        r = self.page(
            "Runtime.evaluate",
            {"expression": expression, "returnByValue": True, "awaitPromise": True},
        )
        if "exceptionDetails" in r:
            raise BrowserError(f"{expression}: {r['exceptionDetails'].get('text')}")
        return r["result"].get("value")

    def errors(self) -> list[str]:
        """Console errors, uncaught exceptions and error log entries seen so far."""
        out = []
        for e in self.events:
            p = e.get("params", {})
            if e["method"] == "Runtime.exceptionThrown":
                d = p["exceptionDetails"]
                out.append(str(d.get("exception", {}).get("description") or d.get("text")))
            elif e["method"] == "Runtime.consoleAPICalled" and p.get("type") == "error":
                out.append(" ".join(str(a.get("value", a.get("description"))) for a in p["args"]))
            elif e["method"] == "Log.entryAdded" and p["entry"]["level"] == "error":
                out.append(p["entry"]["text"])
        return out

    def drag(
        self, start: tuple[int, int], end: tuple[int, int], steps: int = 8, shift=False
    ) -> None:
        """A mouse drag (pointer events in the page), with shift held when ``shift``."""
        mods = 8 if shift else 0
        (x0, y0), (x1, y1) = start, end

        def mouse(kind: str, x: float, y: float, buttons: int) -> None:
            self.page(
                "Input.dispatchMouseEvent",
                {
                    "type": kind,
                    "x": x,
                    "y": y,
                    "button": "left",
                    "buttons": buttons,
                    "clickCount": 1,
                    "modifiers": mods,
                },
            )

        mouse("mousePressed", x0, y0, 1)
        for k in range(1, steps + 1):
            mouse("mouseMoved", x0 + (x1 - x0) * k / steps, y0 + (y1 - y0) * k / steps, 1)
        mouse("mouseReleased", x1, y1, 0)

    def screenshot(self, clip: tuple[int, int, int, int] | None = None) -> bytes:
        """PNG bytes of the page (or of ``clip`` = x, y, width, height in CSS pixels)."""
        params: dict = {"format": "png"}
        if clip:
            x, y, w, h = clip
            params["clip"] = {"x": x, "y": y, "width": w, "height": h, "scale": 1}
        return base64.b64decode(self.page("Page.captureScreenshot", params)["data"])

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except BrowserError:
            pass
        try:
            self._proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        os.close(self._to_w)
        os.close(self._from_r)
        shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def canvas_linear(browser: Browser, element: str = "view") -> np.ndarray:
    """(H, W, 3) float64 of a canvas's screenshot with the sRGB transfer undone (the page's
    working-space values times its exposure, 8-bit quantised)."""
    from PIL import Image

    rect = browser.evaluate(
        f"(() => {{ const r = document.getElementById({element!r}).getBoundingClientRect();"
        " return [r.left, r.top, r.width, r.height]; })()"
    )
    png = browser.screenshot(tuple(round(x) for x in rect))
    x = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), np.float64) / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def relative_rmse(got: np.ndarray, want: np.ndarray, covered: np.ndarray) -> float:
    """``sqrt(mean((got - want)^2)) / sqrt(mean(want^2))`` over the covered pixels (H, W)."""
    d = got[covered] - want[covered]
    return float(np.sqrt(np.mean(d**2)) / np.sqrt(np.mean(want[covered] ** 2)))
