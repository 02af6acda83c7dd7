"""The reports and figure pages in headless Chromium: console errors, overflowing text, empty SVGs.

One Chromium process (Debian's, installed by .ci/run) is driven over the
DevTools protocol on a pipe (``--remote-debugging-pipe``: no port, no
network), with a fresh profile. Every page is laid out at 1400 px; a script
evaluated through the protocol (the page's own policy forbids scripts, and
DevTools evaluation is not subject to it) returns every element whose text
overflows its box or the page, every SVG text outside its SVG, every empty
SVG and every image that did not load; console messages, exceptions and
policy violations are collected from the protocol's events. Full-page
screenshots go to ``reports/screenshots/`` (ignored by git).
"""

from __future__ import annotations

import base64
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from tltcheck.report.figures import case_study_page

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
WIDTH = 1400
SHOTS = Path("reports") / "screenshots"

CHECK_JS = r"""(() => {
  const bad = [];
  const vw = document.documentElement.clientWidth;
  const said = el => (el.textContent || "").trim().slice(0, 80);
  for (const el of document.querySelectorAll("body *")) {
    const tag = el.tagName.toLowerCase();
    if (el.closest("svg") && tag !== "svg") continue;
    const cs = getComputedStyle(el);
    if (cs.display === "none" || cs.visibility === "hidden") continue;
    const r = el.getBoundingClientRect();
    if (r.width === 0 && r.height === 0) continue;
    if (r.right > vw + 1) bad.push({problem: "beyond the page's right edge", tag, text: said(el), right: r.right});
    const scrolls = ["auto", "scroll"].includes(cs.overflowX) || ["auto", "scroll"].includes(cs.overflowY);
    if (!scrolls && cs.display !== "inline" && tag !== "svg" && el.clientWidth > 0
        && (el.scrollWidth > el.clientWidth + 1 || el.scrollHeight > el.clientHeight + 1 && cs.overflowY === "hidden"))
      bad.push({problem: "text overflows its box", tag, text: said(el), scrollWidth: el.scrollWidth, clientWidth: el.clientWidth});
  }
  for (const s of document.querySelectorAll("svg")) {
    const sr = s.getBoundingClientRect();
    const marks = s.querySelectorAll("rect,circle,path,line,polyline,polygon,text");
    if (!marks.length || sr.width < 2 || sr.height < 2) bad.push({problem: "empty SVG", label: s.getAttribute("aria-label")});
    for (const t of s.querySelectorAll("text")) {
      const r = t.getBoundingClientRect();
      if (r.width && (r.left < sr.left - 1 || r.right > sr.right + 1 || r.top < sr.top - 1 || r.bottom > sr.bottom + 1))
        bad.push({problem: "SVG text outside its SVG", label: s.getAttribute("aria-label"), text: t.textContent,
                  box: [r.left - sr.left, r.top - sr.top, r.right - sr.left, r.bottom - sr.top], svg: [sr.width, sr.height]});
    }
  }
  for (const img of document.images)
    if (!img.complete || img.naturalWidth === 0) bad.push({problem: "image did not load", alt: img.alt});
  const card = document.querySelector(".wit");
  return {bad, svgs: document.querySelectorAll("svg").length, images: document.images.length,
          height: document.documentElement.scrollHeight,
          first_card: card ? card.getBoundingClientRect().top + window.scrollY : null};
})()"""


class Browser:
    """Headless Chromium over the DevTools protocol on a pipe (fd 3: commands in, fd 4: replies out)."""

    def __init__(self, profile: str):
        to_chrome_r, self._w = os.pipe()
        self._r, from_chrome_w = os.pipe()

        def fds():  # in the child: the pipe ends at fds 3 and 4, whatever numbers they had (even 3 or 4)
            a, b = os.dup(to_chrome_r), os.dup(from_chrome_w)
            os.dup2(a, 3)
            os.dup2(b, 4)
            os.set_inheritable(3, True)
            os.set_inheritable(4, True)

        self.proc = subprocess.Popen([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-pipe",
                                      "about:blank"], preexec_fn=fds, close_fds=False,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._id = 0
        self._buf = b""
        self.events: list[dict] = []
        targets = self.call("Target.getTargets")["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self.session = self.call("Target.attachToTarget", targetId=page["targetId"], flatten=True)["sessionId"]
        for m in ("Page.enable", "Runtime.enable", "Log.enable"):
            self.call(m, session=True)

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            if time.monotonic() > deadline:
                raise TimeoutError("Chromium did not answer")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise RuntimeError("Chromium closed the pipe")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method: str, session: bool = False, timeout: float = 60, **params) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = self.session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            m = self._read(deadline)
            if m.get("id") == self._id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def wait_event(self, method: str, timeout: float = 60) -> dict:
        deadline = time.monotonic() + timeout
        for i, m in enumerate(self.events):
            if m.get("method") == method:
                return self.events.pop(i)
        while True:
            m = self._read(deadline)
            if m.get("method") == method:
                return m
            self.events.append(m)

    def load(self, url: str) -> dict:
        """Lay ``url`` out at WIDTH px; return the check's findings and the console messages."""
        self.events.clear()
        self.call("Emulation.setDeviceMetricsOverride", session=True, width=WIDTH, height=900, deviceScaleFactor=1,
                  mobile=False)
        self.call("Page.navigate", session=True, url=url)
        self.wait_event("Page.loadEventFired")
        res = self.call("Runtime.evaluate", session=True, expression=CHECK_JS, returnByValue=True)["result"]["value"]
        console = []
        for m in self.events:
            p = m.get("params", {})
            if m.get("method") == "Runtime.consoleAPICalled":
                console.append(f"console.{p['type']}: " + " ".join(str(a.get("value", a.get("description"))) for a in p["args"]))
            elif m.get("method") == "Runtime.exceptionThrown":
                console.append(f"exception: {p['exceptionDetails'].get('text')}")
            elif m.get("method") == "Log.entryAdded" and p["entry"]["level"] in ("error", "warning"):
                console.append(f"log {p['entry']['level']}: {p['entry']['text']}")
        res["console"] = console
        return res

    def screenshot(self, path: Path, height: int) -> None:
        self.call("Emulation.setDeviceMetricsOverride", session=True, width=WIDTH, height=min(height, 16000),
                  deviceScaleFactor=1, mobile=False)
        data = self.call("Page.captureScreenshot", session=True, format="png", captureBeyondViewport=True)["data"]
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(base64.b64decode(data))

    def close(self) -> None:
        try:
            self.call("Browser.close", timeout=10)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w)
        os.close(self._r)


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        if os.environ.get("CI") == "true":
            pytest.fail(f"{CHROMIUM} is missing; .ci/run installs Debian's chromium")
        pytest.skip(f"{CHROMIUM} is not installed (apt-get install -y chromium); CI runs this test")
    with tempfile.TemporaryDirectory() as profile:
        b = Browser(profile)
        try:
            yield b
        finally:
            b.close()


def test_the_check_can_fail(browser, tmp_path):
    # every kind of problem the check looks for, on one page (with a script: the probe has no policy)
    probe = tmp_path / "probe.html"
    probe.write_text('<html><body><script>console.error("tltcheck-probe")</script>'
                     '<div style="width:50px;white-space:nowrap">a long line of text that cannot fit</div>'
                     '<svg width="10" height="10"></svg>'
                     '<svg width="40" height="20"><text x="30" y="15">outside</text></svg>'
                     '<img alt="missing" src="data:image/png;base64,AAAA"></body></html>')
    res = browser.load(probe.as_uri())
    problems = {b["problem"] for b in res["bad"]}
    assert problems == {"text overflows its box", "empty SVG", "SVG text outside its SVG", "image did not load"}, res
    assert any("tltcheck-probe" in c for c in res["console"]), res["console"]


def _pages(tmp_path) -> dict[str, Path]:
    """The pages to check: a fresh report with every kind of card, the committed ones, the figure pages."""
    from test_report import FORK, campaign_results, results_of  # noqa: the fixtures' builders

    from tltcheck.report.html import write_report

    (tmp_path / "fork.json").write_text(json.dumps(FORK))
    data = {"format": "tltcheck.corpus/1", "compare": {"selection": ["any", "time-optimal"]},
            "systems": [{"kind": "file", "path": str(tmp_path / "fork.json"), "formulas": ["X b & X !b", "F b", "G !b"]},
                        {"kind": "grid", "name": "g", "width": 3, "height": 2, "regions": {"p": [[2, 1]], "q": [[0, 0]]},
                         "formulas": ["G !q & F p", "X p & X !p"]}]}
    pages = {"fresh-report": Path(write_report([results_of(data, tmp_path), campaign_results(tmp_path)],
                                                tmp_path / "rep")["html"])}
    whole = Path("reports/compare/whole/report.html")
    if whole.exists():
        pages["whole-corpus-report"] = whole
    for case in ("lane_change", "example4"):
        if Path("reports", case, "realization0.png").exists():
            page = tmp_path / f"{case}.html"
            page.write_text(case_study_page(f"tltcheck run {case}", Path("reports", case)))
            pages[f"{case}-figures"] = page
    return pages


def test_reports_and_figure_pages_render_cleanly(browser, tmp_path):
    pages = _pages(tmp_path)
    assert "fresh-report" in pages
    for name, path in pages.items():
        res = browser.load(path.resolve().as_uri())
        assert res["console"] == [], (name, res["console"])
        assert res["bad"] == [], (name, res["bad"][:10])
        if "report" in name:
            assert res["svgs"] > 0, name
        else:
            assert res["images"] > 0, name
        browser.screenshot(SHOTS / f"{name}.png", res["height"])
        assert (SHOTS / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ------------------------------------------------- committed small screenshots
THUMBNAILS = {"whole-corpus-report": Path("reports/compare/whole/screenshot.png"),
              "lane_change-figures": Path("reports/lane_change/screenshot.png"),
              "example4-figures": Path("reports/example4/screenshot.png")}


def thumbnail(src: Path, dst: Path, factor: int = 2, max_height: int = 2600, top: int = 0) -> Path:
    """A ``factor``-times smaller copy (box filter) of ``max_height`` px of a screenshot from ``top``."""
    import matplotlib.image as mi
    import matplotlib.pyplot as plt

    a = mi.imread(src)[top:top + max_height, :, :3]
    h, w = (a.shape[0] // factor) * factor, (a.shape[1] // factor) * factor
    small = a[:h, :w].reshape(h // factor, factor, w // factor, factor, 3).mean(axis=(1, 3))
    plt.imsave(dst, small)
    return dst


def main() -> None:
    """Screenshot the committed pages and write their small copies (``python tests/test_report_browser.py``)."""
    import sys

    with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as profile:
        pages = {}
        whole = Path("reports/compare/whole/report.html")
        if whole.exists():
            pages["whole-corpus-report"] = whole
        for case in ("lane_change", "example4"):
            if Path("reports", case, "realization0.png").exists():
                page = Path(tmp) / f"{case}.html"
                page.write_text(case_study_page(f"tltcheck run {case}", Path("reports", case)))
                pages[f"{case}-figures"] = page
        b = Browser(profile)
        try:
            for name, path in pages.items():
                res = b.load(path.resolve().as_uri())
                if res["console"] or res["bad"]:
                    sys.exit(f"{name}: {res['console']} {res['bad'][:5]}")
                b.screenshot(SHOTS / f"{name}.png", res["height"])
                print(thumbnail(SHOTS / f"{name}.png", THUMBNAILS[name]))
                if res.get("first_card") is not None:  # and the first witness cards
                    dst = THUMBNAILS[name].with_name("screenshot-witnesses.png")
                    print(thumbnail(SHOTS / f"{name}.png", dst, max_height=2000, top=max(0, int(res["first_card"]) - 20)))
        finally:
            b.close()


if __name__ == "__main__":
    main()
