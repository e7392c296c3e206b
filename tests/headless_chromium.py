"""Open an HTML file in headless Chromium: what loaded (DOM after load) and a screenshot.

Used by the report tests. The page is opened from disk (``file://``) with no server; a copy of it
gets a small checking script appended (the report itself holds no script) that, after the load
event, records every image that failed to decode, every ``<script src>``/``<link href>`` (a
self-contained report has none) and every JavaScript error into a ``data-check`` attribute that
``--dump-dom`` returns.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

CHROMIUM = os.environ.get("AEKIT_CHROMIUM", "/usr/bin/chromium")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]

_CHECK = """<script>
window.__errors = [];
window.addEventListener("error", e => window.__errors.push(String(e.message || e.type)), true);
window.addEventListener("load", () => {
  const imgs = [...document.images];
  const report = {
    images: imgs.length,
    broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src.slice(0, 80)),
    external: [...document.querySelectorAll("script[src],link[href],iframe,object,embed")]
      .map(e => e.outerHTML.slice(0, 80)),
    resources: performance.getEntriesByType("resource").map(r => r.name.slice(0, 80)),
    errors: window.__errors,
    title: document.title,
    tables: document.querySelectorAll("table").length,
  };
  document.body.setAttribute("data-check", JSON.stringify(report));
});
</script>"""


def available() -> bool:
    """Whether the Chromium binary is there."""
    return shutil.which(CHROMIUM) is not None or Path(CHROMIUM).is_file()


def _run(args: list[str], profile: Path, timeout: float) -> str:
    cmd = [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"chromium exited {res.returncode}: {res.stderr[-2000:]}")
    return res.stdout


def load_report(page: Path, timeout: float = 120.0) -> dict:
    """Load a checking copy of ``page`` (beside it, so relative paths resolve alike)."""
    html = page.read_text(encoding="utf-8")
    probe = page.with_name(page.stem + ".check.html")
    probe.write_text(html.replace("</body>", _CHECK + "</body>"), encoding="utf-8")
    try:
        with tempfile.TemporaryDirectory() as profile:
            dom = _run(["--virtual-time-budget=10000", "--dump-dom", probe.resolve().as_uri()],
                       Path(profile), timeout)
    finally:
        probe.unlink()
    m = re.search(r'data-check="([^"]*)"', dom)
    if not m:
        raise AssertionError(f"the load check did not run; DOM starts {dom[:300]!r}")
    import html as _html

    return json.loads(_html.unescape(m.group(1)))


def screenshot(page: Path, out: Path, width: int = 1280, height: int = 2400,
               timeout: float = 120.0) -> Path:
    """A PNG screenshot of ``page`` as headless Chromium renders it."""
    with tempfile.TemporaryDirectory() as profile:
        _run([f"--window-size={width},{height}", f"--screenshot={out}",
              page.resolve().as_uri()], Path(profile), timeout)
    return out
