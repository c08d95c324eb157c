"""Headless Chromium for the browser tests: find it, screenshot a page, read back what a page loaded.

Chromium runs with a fresh profile, no GPU (WebGL through SwiftShader, the
software renderer: ``--use-angle=swiftshader --enable-unsafe-swiftshader``),
and a dead proxy so that no request can leave the machine (Chromium never
proxies loopback, so a local meshcat server stays reachable). Where Chromium
is missing the tests skip, except under ``CI=true`` where they fail.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
SCREENSHOT_DIR = Path(__file__).resolve().parents[1] / "test-output" / "screenshots"
WINDOW = (1280, 800)  # [px]
_TIMEOUT_S = 90.0  # [s] wall-clock limit of one Chromium run

BASE_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--no-first-run",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--disable-extensions",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--proxy-server=http://127.0.0.1:9",  # discard port: any non-loopback request fails
    "--hide-scrollbars",
)


def chromium_or_skip() -> str:
    """Path of a Chromium binary; skip the test if there is none, fail instead under ``CI=true``."""
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    reason = f"no Chromium found on PATH (looked for {', '.join(CANDIDATES)}); install Debian's 'chromium'"
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true and the browser tests cannot run: {reason}")
    pytest.skip(reason)


def _run(chromium: str, extra: list[str], url: str) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="srl-chromium-") as profile:
        args = [chromium, *BASE_FLAGS, f"--user-data-dir={profile}", *extra, url]
        return subprocess.run(args, capture_output=True, text=True, timeout=_TIMEOUT_S, stdin=subprocess.DEVNULL)


def screenshot(chromium: str, url: str, path: Path, budget_ms: int = 3000) -> np.ndarray:
    """Load ``url``, let it run ``budget_ms`` of virtual time, save a PNG at ``path``; returns RGB (H, W, 3) uint8."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        path.unlink()
    extra = [
        f"--screenshot={path}",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        f"--virtual-time-budget={budget_ms}",
        "--run-all-compositor-stages-before-draw",
    ]
    proc = _run(chromium, extra, url)
    if not path.exists():
        raise AssertionError(f"Chromium wrote no screenshot (exit {proc.returncode}): {proc.stderr[-2000:]}")
    SCREENSHOT_DIR.mkdir(parents=True, exist_ok=True)
    shutil.copy(path, SCREENSHOT_DIR / path.name)
    return np.asarray(Image.open(path).convert("RGB"))


def dump_dom(chromium: str, url: str, budget_ms: int = 3000) -> str:
    """The page's DOM after ``budget_ms`` of virtual time."""
    proc = _run(chromium, ["--dump-dom", f"--virtual-time-budget={budget_ms}"], url)
    return proc.stdout


def hue_saturation_value(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hue [deg, 0-360), saturation and value [0, 1] of an RGB uint8 image."""
    x = rgb.astype(float) / 255.0
    mx, mn = x.max(axis=-1), x.min(axis=-1)
    delta = mx - mn
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.where(mx == r, ((g - b) / delta) % 6.0, np.where(mx == g, (b - r) / delta + 2.0, (r - g) / delta + 4.0))
        s = np.where(mx > 0, delta / mx, 0.0)
    h = np.where(delta > 0, 60.0 * h, 0.0)
    return h, s, mx


def hue_mask(
    rgb: np.ndarray, hue_deg: float, tol_deg: float, min_saturation: float, min_value: float = 0.15
) -> np.ndarray:
    """Pixels whose hue is within ``tol_deg`` of ``hue_deg`` and that are saturated and bright enough."""
    h, s, v = hue_saturation_value(rgb)
    dh = np.abs((h - hue_deg + 180.0) % 360.0 - 180.0)
    return (dh <= tol_deg) & (s >= min_saturation) & (v >= min_value)


def hue_of(rgb01) -> float:
    """Hue [deg] of one (r, g, b) colour in [0, 1]."""
    px = np.asarray([[np.round(np.asarray(rgb01) * 255)]], dtype=np.uint8)
    return float(hue_saturation_value(px)[0][0, 0])


class DevToolsPage:
    """One Chromium tab driven over ``--remote-debugging-pipe`` (DevTools protocol on fds 3/4, no port).

    Records every network request the page makes (``requests``), evaluates
    JavaScript in it, waits for a condition, takes screenshots.
    """

    def __init__(self, chromium: str, window=WINDOW):
        import json

        self._json = json
        self._profile = tempfile.TemporaryDirectory(prefix="srl-chromium-")
        import fcntl

        def high(fd: int) -> int:  # a copy at fd >= 10, so that moving it to 3 or 4 clobbers nothing
            copy = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
            os.close(fd)
            return copy

        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()
        to_child_r, from_child_w = high(to_child_r), high(from_child_w)

        def setup_fds():  # the child reads commands on fd 3 and writes answers on fd 4
            os.dup2(to_child_r, 3)
            os.dup2(from_child_w, 4)

        args = [
            chromium,
            *BASE_FLAGS,
            f"--user-data-dir={self._profile.name}",
            "--remote-debugging-pipe",
            f"--window-size={window[0]},{window[1]}",
            "about:blank",
        ]
        # preexec_fn runs before close_fds would close 3 and 4 again, so nothing is closed here.
        self._proc = subprocess.Popen(
            args,
            preexec_fn=setup_fds,
            close_fds=False,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_child_r)
        os.close(from_child_w)
        self._buffer = b""
        self._next_id = 0
        self.requests: list[str] = []
        self.console: list[str] = []
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self._session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.call(
            "Emulation.setDeviceMetricsOverride",
            session=True,
            width=window[0],
            height=window[1],
            deviceScaleFactor=1,
            mobile=False,
        )
        self.call("Network.enable", session=True)
        self.call("Runtime.enable", session=True)
        self.call("Page.enable", session=True)

    def _read_message(self, deadline: float) -> dict:
        import select
        import time

        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from_child], [], [], left)[0]:
                raise TimeoutError("Chromium sent no DevTools message in time")
            chunk = os.read(self._from_child, 1 << 20)
            if not chunk:
                raise RuntimeError("Chromium closed its DevTools pipe")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        message = self._json.loads(raw)
        method = message.get("method", "")
        if method == "Network.requestWillBeSent":
            self.requests.append(message["params"]["request"]["url"])
        elif method == "Network.webSocketCreated":
            self.requests.append(message["params"]["url"])
        elif method == "Runtime.consoleAPICalled":
            self.console.append(
                " ".join(str(a.get("value", a.get("description", ""))) for a in message["params"]["args"])
            )
        elif method == "Runtime.exceptionThrown":
            self.console.append("exception: " + message["params"]["exceptionDetails"].get("text", ""))
        return message

    def call(self, method: str, session: bool = False, timeout_s: float = 60.0, **params) -> dict:
        """Send one DevTools command; returns its result (raises on a protocol error)."""
        import time

        self._next_id += 1
        msg = {"id": self._next_id, "method": method, "params": params}
        if session:
            msg["sessionId"] = self._session
        os.write(self._to_child, self._json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout_s
        while True:
            answer = self._read_message(deadline)
            if answer.get("id") == self._next_id:
                if "error" in answer:
                    raise RuntimeError(f"DevTools {method}: {answer['error']}")
                return answer.get("result", {})

    def evaluate(self, expression: str):
        """Value of a JavaScript expression in the page (JSON-serialisable results)."""
        result = self.call(
            "Runtime.evaluate", session=True, expression=expression, returnByValue=True, awaitPromise=True
        )
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            text = details.get("exception", {}).get("description") or details.get("text")
            raise RuntimeError(f"JavaScript error in {expression!r}: {text}")
        return result["result"].get("value")

    def navigate(self, url: str) -> None:
        self.call("Page.navigate", session=True, url=url)

    def wait_for(self, expression: str, timeout_s: float = 30.0, poll_s: float = 0.1) -> None:
        """Poll ``expression`` until it is true; raises ``TimeoutError`` with the console log otherwise."""
        import time

        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                if self.evaluate(expression):
                    return
            except RuntimeError:
                pass
            time.sleep(poll_s)
        raise TimeoutError(f"page never satisfied {expression!r}; console: {self.console[-5:]}")

    def screenshot(self, path: Path) -> np.ndarray:
        """Render a frame, save it as PNG at ``path`` (and copy it to ``test-output/screenshots/``); returns RGB."""
        import base64
        import io

        from PIL import Image

        self.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        data = base64.b64decode(self.call("Page.captureScreenshot", session=True, format="png")["data"])
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        SCREENSHOT_DIR.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, SCREENSHOT_DIR / path.name)
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))

    def close(self) -> None:
        """Close the browser and reap it; idempotent."""
        if self._proc.poll() is None:
            try:
                self.call("Browser.close", timeout_s=5.0)
            except (RuntimeError, TimeoutError, OSError):
                pass
            try:
                self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        for fd in (self._to_child, self._from_child):
            try:
                os.close(fd)
            except OSError:
                pass
        self._to_child = self._from_child = -1
        self._profile.cleanup()

    def __enter__(self) -> DevToolsPage:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
