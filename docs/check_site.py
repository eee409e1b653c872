"""``make docs-check``: open built pages in headless Chromium and fail on what a reader would see.

Serves the built site (default ``docs/_build/html``) from a local ``http.server`` on 127.0.0.1,
opens the landing page, one notebook page and one API page in Debian's ``chromium`` driven by
Selenium through ``/usr/bin/chromedriver`` (never a browser downloaded at run time), and fails if

* an image does not load (``naturalWidth == 0`` once the page has loaded),
* the page logs a JavaScript error (the browser's console log at level SEVERE; a resource on
  another host that an offline machine cannot reach is only noted),
* a formula is left as raw TeX: an element of class ``math`` that MathJax did not typeset (the
  site ships its MathJax, ``docs/_ext/offline_math.py``, so this holds offline too),
* the page's main text is empty.

A screenshot of each page is saved under ``--screenshots`` (default ``docs/_build/screenshots``).
Usage: ``python docs/check_site.py [SITE] [--screenshots DIR] [--pages PAGE ...]``.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import shutil
import sys
import tempfile
import threading
from pathlib import Path

DOCS = Path(__file__).resolve().parent
PAGES = ("index.html", "generated/notebooks/01_trajectories.html",
         "generated/api/plant.FlightLog.html")
CHROMIUM = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
CHROMEDRIVER = "/usr/bin/chromedriver"

_IMAGES_JS = """
return Array.from(document.images).map(function (im) {
    return [im.currentSrc || im.src, im.complete, im.naturalWidth];
});
"""
# [formulas on the page, formulas typeset, error or null] once MathJax's start-up has finished
_MATH_JS = """
var done = arguments[arguments.length - 1];
var maths = Array.from(document.querySelectorAll('.math'));
if (!maths.length) { done([0, 0, null]); return; }
if (!window.MathJax || !window.MathJax.startup || !window.MathJax.startup.promise) {
    done([maths.length, 0, 'MathJax did not load']); return;
}
window.MathJax.startup.promise.then(function () {
    done([maths.length, maths.filter(function (m) {
        return m.querySelector('mjx-container') !== null; }).length, null]);
}, function (e) { done([maths.length, 0, String(e)]); });
"""
_MAIN_TEXT_JS = """
var main = document.querySelector('main') || document.querySelector('article') || document.body;
return main ? main.innerText.trim() : '';
"""


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 - the base class's signature
        pass


def _driver(user_data_dir: str):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    binary = next((b for b in CHROMIUM if Path(b).exists()), None)
    if binary is None or not Path(CHROMEDRIVER).exists():
        raise SystemExit("docs-check needs Debian's chromium and chromium-driver: "
                         "apt-get install chromium chromium-driver")
    opts = webdriver.ChromeOptions()
    opts.binary_location = binary
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run",
                 "--disable-dev-shm-usage", "--window-size=1280,1000",
                 f"--user-data-dir={user_data_dir}"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def check_page(driver, url: str, shot: Path) -> tuple[list[str], list[str]]:
    """Problems found on the page at ``url`` (empty: fine) and notes; saves its screenshot.

    A resource on another host that cannot be reached is a note, not a problem: the page itself
    is fine, the machine is offline.  Formulas left as raw TeX are a problem.
    """
    notes: list[str] = []
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(url)
    WebDriverWait(driver, 30).until(
        lambda d: d.execute_script("return document.readyState") == "complete")
    # images below the fold may load lazily: scroll through the page, then wait for them
    driver.execute_script("window.scrollTo(0, document.body.scrollHeight);")
    WebDriverWait(driver, 30).until(
        lambda d: all(c for _, c, _ in d.execute_script(_IMAGES_JS)))
    driver.execute_script("window.scrollTo(0, 0);")
    problems = [f"image did not load: {src}" for src, _, w in driver.execute_script(_IMAGES_JS)
                if w == 0]
    driver.set_script_timeout(60)
    n_math, n_typeset, math_error = driver.execute_async_script(_MATH_JS)
    if n_typeset < n_math:
        problems.append(f"{n_math - n_typeset} of {n_math} formulas shown as raw TeX"
                        + (f" ({math_error})" if math_error else ""))
    base = url.split("/", 3)[:3]
    for e in driver.get_log("browser"):
        if e.get("level") != "SEVERE":
            continue
        msg = e["message"]
        if "net::ERR_" in msg and not msg.startswith("/".join(base)):
            notes.append(f"external resource not reachable (offline?): {msg}")
        else:
            problems.append(f"JavaScript error: {msg}")
    if not driver.execute_script(_MAIN_TEXT_JS):
        problems.append("the page's main text is empty")
    shot.parent.mkdir(parents=True, exist_ok=True)
    # the whole page (up to 6000 px), so that figures below the fold are in the screenshot
    height = driver.execute_script("return document.documentElement.scrollHeight")
    driver.set_window_size(1280, max(800, min(int(height), 6000)))
    driver.save_screenshot(str(shot))
    driver.set_window_size(1280, 1000)
    return problems, notes


def main(argv: list[str] | None = None) -> int:
    """Check the pages; print one line per page; exit 1 if any page has a problem."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("site", nargs="?", type=Path, default=DOCS / "_build" / "html")
    p.add_argument("--screenshots", type=Path, default=DOCS / "_build" / "screenshots")
    p.add_argument("--pages", nargs="+", default=list(PAGES))
    args = p.parse_args(argv)
    site = args.site.resolve()
    missing = [page for page in args.pages if not (site / page).is_file()]
    if missing:
        print(f"docs-check: not built: {', '.join(missing)} (run `make docs` first)",
              file=sys.stderr)
        return 1
    handler = functools.partial(_QuietHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    profile = tempfile.mkdtemp(prefix="docs-check-chromium-")
    failed = 0
    try:
        driver = _driver(profile)
        try:
            for page in args.pages:
                url = f"http://127.0.0.1:{server.server_address[1]}/{page}"
                shot = args.screenshots / (page.replace("/", "_").removesuffix(".html") + ".png")
                problems, notes = check_page(driver, url, shot)
                failed += bool(problems)
                print(f"{'FAIL' if problems else 'ok  '} {page}  (screenshot {shot})")
                for msg in problems:
                    print(f"     {msg}")
                for msg in notes:
                    print(f"     note: {msg}")
        finally:
            driver.quit()
    finally:
        server.shutdown()
        server.server_close()
        shutil.rmtree(profile, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
