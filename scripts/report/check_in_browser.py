#!/usr/bin/python3
"""Opens a case's report.html in headless Chromium (Debian's) through the DevTools protocol and
checks what a reader relies on:

  (a) no JavaScript error in the console (errors, uncaught exceptions, failed loads);
  (b) every number the page marks with data-source/data-pointer equals the value at that JSON
      pointer in that file of the case, to the digits shown;
  (c) the 3D view rendered: a screenshot of its canvas is not blank (pixel spread);
  (d) every link, image and script resolves to an existing file (or an id on the page);
  (e) the page fetched nothing over http(s) or websockets;
  (f) at 1280 px wide the page does not scroll sideways and the summary fits the first screen.

  check_in_browser.py CASE/report.html [--min-numbers N] [--screenshot PAGE.png]
                      [--canvas-screenshot CANVAS.png] [--height-px 800]

Prints one line per check and exits 0 when all hold, 1 when one fails, 3 on bad input (no
report, no chromium).
"""
import argparse
import base64
import io
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request

import websocket  # python3-websocket (Debian)

CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    # WebGL without a GPU runs on SwiftShader; Chromium wants the opt-in spelled out.
    "--enable-unsafe-swiftshader",
    "--remote-debugging-port=0",
]


class DevTools:
    """One page target of a headless Chromium, driven over the browser's websocket."""

    def __init__(self, chromium, width, height):
        self.profile = tempfile.mkdtemp(prefix="prostasim-chromium-")
        self.process = subprocess.Popen(
            [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={self.profile}",
             f"--window-size={width},{height}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = os.path.join(self.profile, "DevToolsActivePort")
        deadline = time.time() + 30
        while not (os.path.exists(port_file) and len(open(port_file).read().split("\n")) >= 2):
            if time.time() > deadline or self.process.poll() is not None:
                self.close()
                raise RuntimeError("chromium did not open its DevTools port within 30 s")
            time.sleep(0.1)
        port, path = open(port_file).read().split("\n")[:2]
        self.socket = websocket.create_connection(f"ws://127.0.0.1:{port}{path}", timeout=30)
        self.next_id = 0
        self.events = []
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.session = self.call("Target.attachToTarget",
                                 {"targetId": target, "flatten": True})["sessionId"]

    def call(self, method, params=None, session=True):
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if session and getattr(self, "session", None):
            message["sessionId"] = self.session
        self.socket.send(json.dumps(message))
        while True:
            reply = json.loads(self.socket.recv())
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    def pump(self, seconds):
        """Collects events for a while (console messages arrive without being asked for)."""
        self.socket.settimeout(seconds)
        try:
            while True:
                self.events.append(json.loads(self.socket.recv()))
        except websocket.WebSocketTimeoutException:
            pass
        finally:
            self.socket.settimeout(30)

    def evaluate(self, expression):
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                "awaitPromise": True})
        if "exceptionDetails" in result:
            raise RuntimeError(f"page script failed: {result['exceptionDetails']}")
        return result["result"].get("value")

    def close(self):
        if getattr(self, "socket", None):
            try:
                self.call("Browser.close", session=False)
            except Exception:
                pass
            self.socket.close()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        shutil.rmtree(self.profile, ignore_errors=True)


PAGE_FACTS = r"""(() => {
  const doc = document.documentElement;
  const summary = document.getElementById('summary');
  const canvas = document.querySelector('#view3d canvas');
  const refs = [];
  for (const e of document.querySelectorAll('a[href]')) refs.push(e.getAttribute('href'));
  for (const e of document.querySelectorAll('img[src], script[src]')) refs.push(e.getAttribute('src'));
  for (const e of document.querySelectorAll('link[href]')) refs.push(e.getAttribute('href'));
  const numbers = [...document.querySelectorAll('[data-pointer]')].map(e => ({
    text: e.textContent, source: e.dataset.source, pointer: e.dataset.pointer,
    scale: e.dataset.scale || '1', in_summary: summary ? summary.contains(e) : false}));
  const ids = [...document.querySelectorAll('[id]')].map(e => e.id);
  const r = canvas ? canvas.getBoundingClientRect() : null;
  return {scroll_width: doc.scrollWidth, client_width: doc.clientWidth,
          inner_height: window.innerHeight,
          summary_bottom: summary ? summary.getBoundingClientRect().bottom + window.scrollY : null,
          refs, numbers, ids, base: document.baseURI,
          canvas: r ? {x: r.x + window.scrollX, y: r.y + window.scrollY, width: r.width, height: r.height} : null};
})()"""


def json_pointer(document, pointer):
    value = document
    for token in pointer.split("/")[1:]:
        token = token.replace("~1", "/").replace("~0", "~")
        value = value[int(token)] if isinstance(value, list) else value[token]
    return value


def shown_number(text):
    """The first number written in a cell and the half-unit of its last digit."""
    match = re.search(r"[-+−]?\d[\d,]*(?:\.(\d+))?(?:[eE][-+]?\d+)?", text)
    if not match:
        return None, None
    literal = match.group(0).replace(",", "").replace("−", "-")
    value = float(literal)
    mantissa, _, exponent = literal.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return value, 0.5 * 10.0 ** (-decimals) * 10.0 ** (int(exponent) if exponent else 0)


def check_numbers(numbers, base, min_numbers, failures):
    """Sources are relative to the page's base (the case folder, also when the page is elsewhere)."""
    cache = {}
    checked = in_summary = 0
    for n in numbers:
        path = urllib.request.url2pathname(urllib.parse.urlparse(urllib.parse.urljoin(base, n["source"] or "")).path)
        if path not in cache:
            try:
                with open(path) as f:
                    cache[path] = json.load(f)
            except (OSError, ValueError) as e:
                failures.append(f"(b) {n['source']}: unreadable ({e})")
                cache[path] = None
        if cache[path] is None:
            continue
        try:
            truth = json_pointer(cache[path], n["pointer"])
        except (KeyError, IndexError, ValueError, TypeError):
            failures.append(f"(b) {n['source']}#{n['pointer']} does not exist (page shows {n['text']!r})")
            continue
        if isinstance(truth, bool):
            if n["text"].strip().lower() not in ((["true", "yes"] if truth else ["false", "no"])):
                failures.append(f"(b) {n['source']}#{n['pointer']} = {truth!r}, page shows {n['text']!r}")
        elif isinstance(truth, str):
            if truth not in n["text"]:
                failures.append(f"(b) {n['source']}#{n['pointer']} = {truth!r}, page shows {n['text']!r}")
        else:
            shown, half_unit = shown_number(n["text"])
            expected = float(truth) * float(n["scale"])
            if shown is None or not math.isfinite(expected) or \
                    abs(shown - expected) > half_unit * (1 + 1e-9) + 1e-12:
                failures.append(f"(b) {n['source']}#{n['pointer']} = {expected:.6g}, "
                                f"page shows {n['text']!r}")
        checked += 1
        in_summary += n["in_summary"]
    if in_summary < min_numbers:
        failures.append(f"(b) only {in_summary} numbers of the summary are tied to a JSON file "
                        f"(expected at least {min_numbers})")
    return checked, in_summary


def check_refs(refs, base, ids, failures):
    checked = 0
    for ref in refs:
        if ref.startswith("data:"):
            continue
        if ref.startswith("#"):
            if ref[1:] not in ids:
                failures.append(f"(d) link {ref} names no element on the page")
            checked += 1
            continue
        url = urllib.parse.urljoin(base, ref)
        parsed = urllib.parse.urlparse(url)
        if parsed.scheme != "file":
            failures.append(f"(d) link {ref} is not a file beside the report ({parsed.scheme}:)")
            continue
        path = urllib.request.url2pathname(parsed.path)
        if not os.path.exists(path):
            failures.append(f"(d) link {ref} -> {path} does not exist")
        checked += 1
    return checked


def canvas_spread(png_bytes):
    import matplotlib.image
    import numpy
    pixels = matplotlib.image.imread(io.BytesIO(png_bytes), format="png")[..., :3]
    flat = pixels.reshape(-1, 3)
    background = numpy.median(flat, axis=0)
    differing = numpy.mean(numpy.abs(flat - background).max(axis=1) > 0.05)
    return float(pixels.std()), float(differing)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("report")
    parser.add_argument("--min-numbers", type=int, default=8,
                        help="summary numbers that must be tied to JSON files")
    parser.add_argument("--height-px", type=int, default=800, help="the first screen's height")
    parser.add_argument("--width-px", type=int, default=1280)
    parser.add_argument("--screenshot", help="write the first screen here (PNG)")
    parser.add_argument("--canvas-screenshot", help="write the 3D canvas here (PNG)")
    parser.add_argument("--full-screenshot", help="write the whole page here (PNG)")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    parser.add_argument("--timeout-s", type=float, default=40)
    args = parser.parse_args()

    report = os.path.abspath(args.report)
    if not os.path.isfile(report):
        print(f"check_in_browser: {report}: no such file (run `prostasim report` first)")
        return 3
    if not os.access(args.chromium, os.X_OK):
        print(f"check_in_browser: {args.chromium} not found (apt-get install chromium; "
              "or --chromium PATH)")
        return 3
    failures = []
    browser = DevTools(args.chromium, args.width_px, args.height_px)
    try:
        for domain in ("Runtime", "Log", "Network", "Page"):
            browser.call(f"{domain}.enable")
        browser.call("Emulation.setDeviceMetricsOverride",
                     {"width": args.width_px, "height": args.height_px, "deviceScaleFactor": 1,
                      "mobile": False})
        started = time.time()
        browser.call("Page.navigate", {"url": "file://" + urllib.request.pathname2url(report)})
        rendered = False
        while time.time() - started < args.timeout_s:
            browser.pump(0.25)
            state = browser.evaluate("document.readyState === 'complete' && "
                                     "!!(window.prostasimView && window.prostasimView.rendered)")
            if state:
                rendered = True
                break
        browser.pump(0.5)
        elapsed = time.time() - started
        if not rendered:
            failures.append(f"(c) the 3D view did not report a rendered frame within {args.timeout_s} s")

        # (a) and (e) from the events the page produced.
        errors, fetched = [], []
        for event in browser.events:
            method, params = event.get("method"), event.get("params", {})
            if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
                errors.append(" ".join(str(a.get("value", a.get("description", "")))
                                       for a in params.get("args", [])))
            elif method == "Runtime.exceptionThrown":
                details = params.get("exceptionDetails", {})
                errors.append(details.get("exception", {}).get("description") or details.get("text"))
            elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
                errors.append(f"{params['entry'].get('text')} {params['entry'].get('url', '')}")
            elif method == "Network.requestWillBeSent":
                url = params["request"]["url"]
                if re.match(r"(https?|wss?|ftp):", url):
                    fetched.append(url)
        for e in errors:
            failures.append(f"(a) console error: {e}")
        for url in fetched:
            failures.append(f"(e) the page fetched {url}")

        facts = browser.evaluate(PAGE_FACTS)
        checked, in_summary = check_numbers(facts["numbers"], facts["base"], args.min_numbers, failures)
        refs = check_refs(facts["refs"], facts["base"], set(facts["ids"]), failures)
        if facts["scroll_width"] > facts["client_width"]:
            failures.append(f"(f) the page is {facts['scroll_width']} px wide in a "
                            f"{facts['client_width']} px window (horizontal scroll)")
        if facts["summary_bottom"] is None:
            failures.append("(f) the page has no element id=summary")
        elif facts["summary_bottom"] > facts["inner_height"]:
            failures.append(f"(f) the summary ends at {facts['summary_bottom']:.0f} px, below the "
                            f"first screen ({facts['inner_height']} px)")
        if args.screenshot:
            shot = browser.call("Page.captureScreenshot", {"format": "png"})
            with open(args.screenshot, "wb") as f:
                f.write(base64.b64decode(shot["data"]))
        if args.full_screenshot:
            shot = browser.call("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True})
            with open(args.full_screenshot, "wb") as f:
                f.write(base64.b64decode(shot["data"]))
        spread = differing = 0.0
        if facts["canvas"] is None or facts["canvas"]["width"] < 50:
            failures.append("(c) no 3D canvas (#view3d canvas) on the page")
        else:
            c = facts["canvas"]
            shot = browser.call("Page.captureScreenshot", {
                "format": "png", "captureBeyondViewport": True,
                "clip": {"x": c["x"], "y": c["y"], "width": c["width"], "height": c["height"], "scale": 1}})
            png = base64.b64decode(shot["data"])
            if args.canvas_screenshot:
                with open(args.canvas_screenshot, "wb") as f:
                    f.write(png)
            spread, differing = canvas_spread(png)
            if spread < 0.02 or differing < 0.02:
                failures.append(f"(c) the 3D canvas looks blank: pixel std {spread:.4f}, "
                                f"{100 * differing:.1f}% of pixels differ from the background")
    finally:
        browser.close()

    print(f"(a) console errors: {len(errors)}")
    print(f"(b) numbers tied to JSON: {checked} ({in_summary} in the summary)")
    print(f"(c) 3D canvas: rendered in {elapsed:.1f} s, pixel std {spread:.3f}, "
          f"{100 * differing:.1f}% non-background")
    print(f"(d) links checked: {refs}")
    print(f"(e) http(s) requests: {len(fetched)}")
    print(f"(f) page width {facts['scroll_width']} px in {facts['client_width']} px; summary ends at "
          f"{facts['summary_bottom'] or 0:.0f} px of {facts['inner_height']} px")
    for f in failures:
        print("FAIL:", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
