"""Check the built documentation site in a real browser (headless Chromium), offline.

Run after ``mkdocs build --strict -d SITE``::

    python lessons/scripts/check_site.py SITE            # exit 1 and a list of problems if any

The site is served on 127.0.0.1 from a copy of SITE into which a small observer script is put
at the end of every page's body; Chromium loads each page with every other host unreachable
(its proxy is a closed local port), lets its scripts run (virtual time) and dumps the DOM. A page
fails if, after its scripts ran, it

* shows TeX delimiters as text outside code: ``\\(``, ``\\)``, ``\\[``, ``\\]``, ``$$``;
* holds math that MathJax did not typeset (the observer waits for the page's own typesetting
  and typesets nothing), a MathJax error node (``mjx-merror``, ``data-mjx-error``), typeset
  characters without a glyph or a font that failed to load (blank formulas), or a literal
  ``$`` inside a typeset formula (``$$…$$`` that Markdown did not see as display math);
* loads, or names as ``src``/``href`` of a script, stylesheet, image, font, frame or media
  element, or as a CSS ``url(…)``, anything from another host (links ``<a href>`` are fine);
* has an image that did not load (``naturalWidth == 0``);
* has a table wider than the page's text column in a 1440 × 900 window (its last columns
  would be off-screen);
* has a display formula (MathJax's ``mjx-container[display="true"]``, the ``.arithmatex``
  block) or a code block (``pre``, ``.highlight``) wider than its column in a 1280 × 900 window:
  content that scrolls sideways in its box (``scrollWidth > clientWidth`` + 2 px) or that lies
  beyond the article's content box. Collapsed ``<details>`` are opened first. Each page is
  loaded a second time for this, at 1280 px; the message names the element's first characters
  (a formula's TeX).

Chromium is found as ``chromium`` (Debian's package, ``apt-get install chromium``),
``chromium-browser`` or ``google-chrome``, or given with ``--browser``.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import json
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import urljoin, urlsplit

MARK = "streamer-site-check"
#: the browser window [px]: a common laptop screen; every table must fit its width
WINDOW = (1440, 900)
#: the narrower window [px] in which every display formula and code block must fit its column
BLOCK_WINDOW = (1280, 900)
#: the observer put into every page: lazy images made eager, then after load (and the page's
#: typesetting) a <pre id=MARK> with images that did not load, tables wider than the page,
#: formulas and code blocks wider than their column, the window's width, font states,
#: glyph-less characters and every resource URL the page loaded
OBSERVER = """<script>(function () {
  Array.prototype.forEach.call(document.images, function (i) { i.loading = "eager"; });
  function wide() {  // tables wider than their column: the headers that lie beyond it
    var out = [];
    Array.prototype.forEach.call(document.querySelectorAll("article table"), function (t) {
      var box = (t.closest(".md-typeset__scrollwrap") || t.parentElement).getBoundingClientRect();
      var cut = Array.prototype.filter.call(t.querySelectorAll("thead th"), function (th) {
        return th.getBoundingClientRect().right > box.right + 1; });
      if (cut.length) out.push(t.querySelector("thead th").textContent.trim() + " ... : " +
        cut.map(function (th) { return th.textContent.trim(); }).join(", "));
    });
    return out;
  }
  // display formulas' TeX, kept before MathJax replaces it (this runs before the typesetting)
  var TEX = Array.prototype.map.call(document.querySelectorAll("div.arithmatex"), function (d) {
    return [d, d.textContent]; });
  var BLOCKS = 'div.arithmatex, mjx-container[display="true"], pre, div.highlight';
  function overflowing() {  // display formulas and code blocks wider than their column
    var out = [];
    Array.prototype.forEach.call(document.querySelectorAll("details"), function (d) {
      d.open = true; });  // a collapsed block overflows once opened
    var article = document.querySelector("article") || document.body;
    var r = article.getBoundingClientRect(), st = getComputedStyle(article);
    var left = r.left + parseFloat(st.paddingLeft) + parseFloat(st.borderLeftWidth);
    var right = r.right - parseFloat(st.paddingRight) - parseFloat(st.borderRightWidth);
    Array.prototype.forEach.call(article.querySelectorAll(BLOCKS), function (b) {
      if (b.parentElement.closest(BLOCKS)) return;  // measured with its outer block
      var parts = [b].concat(Array.prototype.slice.call(
        b.querySelectorAll("pre, code, mjx-container, mjx-math")));
      var excess = 0;
      parts.forEach(function (e) {  // content beyond its own box (it scrolls) or beyond the column
        if (e.clientWidth > 0) excess = Math.max(excess, e.scrollWidth - e.clientWidth);
        var box = e.getBoundingClientRect();
        if (box.width > 0) excess = Math.max(excess, box.right - right, left - box.left);
      });
      if (excess > 2) {
        var math = b.matches("div.arithmatex, mjx-container");
        var tex = TEX.filter(function (t) { return t[0] === b || t[0].contains(b); });
        var text = math && tex.length ? tex[0][1] : b.textContent;
        out.push((math ? "formula" : "code block") + " by " + Math.round(excess) + " px: " +
          text.replace(/\\s+/g, " ").trim().slice(0, 70));
      }
    });
    return out;
  }
  function report(mathjax, blanks) {
    var bad = Array.prototype.filter.call(document.images, function (i) {
      return !i.complete || i.naturalWidth === 0; }).map(function (i) { return i.src; });
    var pre = document.createElement("pre");
    pre.id = "%s";
    var fonts = [];
    document.fonts.forEach(function (f) { fonts.push(f.family + ":" + f.status); });
    pre.textContent = JSON.stringify({mathjax: mathjax, broken_images: bad, wide_tables: wide(),
      wide_blocks: overflowing(), width: window.innerWidth, fonts: fonts, blank_glyphs: blanks,
      resources: performance.getEntriesByType("resource").map(function (e) { return e.name; })});
    document.body.appendChild(pre);
  }
  function blank() {  // typeset characters without a glyph (CHTML draws them with ::before)
    return Array.prototype.filter.call(document.querySelectorAll("mjx-c"), function (c) {
      var content = getComputedStyle(c, "::before").content;
      return !content || content === "none" || content === "normal"; }).length;
  }
  function typeset() {  // every formula of the page holds MathJax's output
    return Array.prototype.every.call(document.querySelectorAll(".arithmatex"), function (a) {
      return a.querySelector("mjx-container"); });
  }
  window.addEventListener("load", function () {
    var mj = window.MathJax;
    if (!(mj && mj.startup && mj.startup.promise)) { report("absent", 0); return; }
    // wait (without typesetting anything ourselves) for the page's own typesetting
    mj.startup.promise.then(function () {
      return new Promise(function (done) {
        var t0 = Date.now();
        (function poll() { if (typeset() || Date.now() - t0 > 10000) done(); else setTimeout(poll, 100); })();
      });
    }).then(function () { return document.fonts.ready; })
      .then(function () { report("typeset", blank()); }, function (e) { report("error: " + e, 0); });
  });
})();</script>""" % MARK

DELIMITERS = ("\\(", "\\)", "\\[", "\\]", "$$")
SKIP_TEXT = {"code", "pre", "script", "style", "textarea", "kbd", "samp"}
#: element → attributes that make the browser fetch something (<a href> only navigates)
FETCHING = {"script": ("src",), "img": ("src", "srcset"), "source": ("src", "srcset"),
            "iframe": ("src",), "frame": ("src",), "embed": ("src",), "object": ("data",),
            "video": ("src", "poster"), "audio": ("src",), "track": ("src",), "input": ("src",),
            "image": ("href", "xlink:href"), "use": ("href", "xlink:href")}
#: <link rel=...> values that fetch
FETCHING_LINKS = {"stylesheet", "icon", "shortcut", "apple-touch-icon", "preload", "prefetch",
                  "preconnect", "dns-prefetch", "modulepreload", "manifest", "mask-icon"}
CSS_URL = re.compile(r"""url\(\s*['"]?([^'")\s]+)""", re.IGNORECASE)
CSS_IMPORT = re.compile(r"""@import\s+['"]([^'"]+)""", re.IGNORECASE)


class _Page(HTMLParser):
    """What the checks need from a dumped DOM."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.text: list[str] = []  # visible text outside code and outside typeset math
        self.fetched: list[str] = []  # URLs the page makes the browser fetch
        self.math_sources = 0  # arithmatex elements
        self.math_rendered = 0  # arithmatex elements holding an mjx-container
        self.errors = 0  # mjx-merror / data-mjx-error
        self.dollars_in_math = 0
        self.report: str | None = None
        self._arith: list[int] = []  # stack depths of open arithmatex elements
        self._arith_done: list[bool] = []
        self._mml = 0  # depth inside mjx-assistive-mml
        self._in_report = False

    def handle_starttag(self, tag, attrs):
        a = {k: (v or "") for k, v in attrs}
        self.stack.append(tag)
        if "arithmatex" in a.get("class", "").split():
            self._arith.append(len(self.stack))
            self._arith_done.append(False)
            self.math_sources += 1
        if tag == "mjx-container" and self._arith and not self._arith_done[-1]:
            self._arith_done[-1] = True
            self.math_rendered += 1
        if tag == "mjx-merror" or "data-mjx-error" in a:
            self.errors += 1
        if tag == "mjx-assistive-mml":
            self._mml += 1
        if tag == "pre" and a.get("id") == MARK:
            self._in_report = True
            self.report = ""
        for attr in FETCHING.get(tag, ()):
            if a.get(attr):
                self.fetched += [u.split()[0] for u in a[attr].split(",") if u.strip()]
        if tag == "link" and a.get("href"):
            if set(a.get("rel", "").lower().split()) & FETCHING_LINKS:
                self.fetched.append(a["href"])
        if a.get("style"):
            self.fetched += CSS_URL.findall(a["style"])

    def handle_endtag(self, tag):
        if tag not in self.stack:
            return
        while self.stack:
            top = self.stack.pop()
            if self._arith and self._arith[-1] > len(self.stack):
                self._arith.pop()
                self._arith_done.pop()
            if top == "mjx-assistive-mml":
                self._mml -= 1
            if top == "pre" and self._in_report:
                self._in_report = False
            if top == tag:
                break

    def handle_data(self, data):
        if self._in_report:
            self.report += data
            return
        if "style" in self.stack:
            self.fetched += CSS_URL.findall(data) + CSS_IMPORT.findall(data)
        if self._mml:
            self.dollars_in_math += data.count("$")
            return
        if not SKIP_TEXT.intersection(self.stack):
            self.text.append(data)


def find_browser(name: str | None) -> str:
    for cand in ([name] if name else ["chromium", "chromium-browser", "google-chrome"]):
        path = shutil.which(cand)
        if path:
            return path
    raise SystemExit("check_site: no Chromium found (Debian: apt-get install -y chromium); "
                     "give one with --browser")


def pages_of(site: Path) -> list[Path]:
    """Every HTML page of the site (not the theme's or MathJax's assets)."""
    return sorted(p for p in site.rglob("*.html")
                  if not {"assets", "javascripts", "search"} & set(p.relative_to(site).parts))


def instrument(site: Path, into: Path) -> None:
    """Copy the site to ``into`` and put the observer at the end of every page's body."""
    shutil.copytree(site, into)
    for page in pages_of(into):
        html = page.read_text(encoding="utf-8")
        cut = html.rfind("</body>")
        if cut < 0:
            raise SystemExit(f"check_site: {page.relative_to(into)} has no </body>")
        page.write_text(html[:cut] + OBSERVER + html[cut:], encoding="utf-8")


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def dump_dom(browser: str, url: str, profile: Path, budget_ms: int, timeout_s: float,
             window: tuple[int, int] = WINDOW) -> str:
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--disable-extensions", "--disable-default-apps", "--no-first-run",
           "--no-default-browser-check", "--mute-audio", f"--user-data-dir={profile}",
           f"--window-size={window[0]},{window[1]}",
           # offline: every other host goes through a proxy on a closed port (loopback is direct)
           "--proxy-server=http://127.0.0.1:9", f"--virtual-time-budget={budget_ms}",
           "--dump-dom", url]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    if proc.returncode != 0 or "<html" not in proc.stdout:
        raise RuntimeError(f"chromium failed on {url} (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-800:]}")
    return proc.stdout


def _report(dom: str) -> tuple[_Page, dict | None]:
    page = _Page()
    page.feed(dom)
    page.close()
    return page, (json.loads(page.report) if page.report is not None else None)


NO_REPORT = ("the observer did not report: the page's scripts did not finish (raise --budget?) "
             "or failed")


def block_problems(rep: dict) -> list[str]:
    """Display formulas and code blocks wider than their column, from the observer's report."""
    width = rep.get("width", BLOCK_WINDOW[0])
    out = []
    for b in rep.get("wide_blocks", []):
        kind, rest = b.split(" by ", 1)
        out.append(f"{kind} wider than its column at {width} px by {rest}")
    return out


def problems_of(dom: str, url: str, origin: str, static: _Page | None = None,
                blocks: bool = True) -> list[str]:
    """The problems of one page, from its DOM after the scripts ran (``blocks``: also its
    formulas and code blocks wider than their column, else only its tables are measured)."""
    page, rep = _report(dom)
    out = []
    if rep is None:
        return [NO_REPORT]
    text = "".join(page.text)
    for d in DELIMITERS:
        n = text.count(d)
        if n:
            i = text.find(d)
            out.append(f"{n} × TeX delimiter {d!r} shown as text, first in "
                       f"…{text[max(0, i - 40):i + 40]!r}…")
    if rep["mathjax"] != "typeset":
        out.append(f"MathJax did not typeset the page ({rep['mathjax']})")
    if page.math_sources != page.math_rendered:
        out.append(f"{page.math_sources - page.math_rendered} of {page.math_sources} formulas "
                   "not typeset")
    if page.errors:
        out.append(f"{page.errors} MathJax error node(s) (mjx-merror / data-mjx-error)")
    if rep["blank_glyphs"]:
        out.append(f"{rep['blank_glyphs']} typeset characters without a glyph (blank formulas)")
    failed_fonts = [f for f in rep["fonts"] if f.endswith(":error")]
    if failed_fonts:
        out.append(f"fonts that did not load: {', '.join(failed_fonts)}")
    if page.dollars_in_math:
        out.append(f"{page.dollars_in_math} literal '$' inside typeset formulas "
                   "($$…$$ not taken as display math?)")
    urls = set(page.fetched) | set(rep["resources"]) | set(static.fetched if static else [])
    foreign = sorted(u for u in urls if _host(urljoin(url, u)) not in ("", origin))
    if foreign:
        out.append(f"resources from another host: {', '.join(foreign)}")
    if rep["broken_images"]:
        out.append(f"images that did not load: {', '.join(rep['broken_images'])}")
    for t in rep["wide_tables"]:
        out.append(f"table wider than the page at {rep.get('width', WINDOW[0])} px, "
                   f"columns off-screen: {t}")
    if blocks:
        out += block_problems(rep)
    return out


def _host(url: str) -> str:
    parts = urlsplit(url)
    if parts.scheme in ("data", "blob", "about", "javascript", "mailto"):
        return ""
    return parts.netloc


def css_problems(site: Path) -> list[str]:
    """Stylesheets of the site that fetch from another host (url(…) or @import of http(s))."""
    out = []
    for css in sorted(site.rglob("*.css")):
        text = css.read_text(encoding="utf-8", errors="replace")
        ext = sorted({u for u in CSS_URL.findall(text) + CSS_IMPORT.findall(text)
                      if re.match(r"(https?:)?//", u)})
        if ext:
            out.append(f"{css.relative_to(site)}: {', '.join(ext)}")
    return out


def check(site: Path, browser: str, budget_ms: int = 20000, timeout_s: float = 120.0
          ) -> dict[str, list[str]]:
    """Problems per page (relative path → list of messages; empty lists for good pages)."""
    results: dict[str, list[str]] = {}
    with tempfile.TemporaryDirectory(prefix="streamer-site-") as tmp:
        served = Path(tmp) / "site"
        instrument(site, served)
        handler = functools.partial(_Quiet, directory=str(served))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        origin = f"127.0.0.1:{server.server_address[1]}"
        try:
            for page in pages_of(site):
                rel = page.relative_to(site).as_posix()
                url = f"http://{origin}/{rel}"
                static = _Page()
                static.feed(page.read_text(encoding="utf-8"))
                profile = Path(tmp) / f"profile-{len(results)}"
                dom = dump_dom(browser, url, profile, budget_ms, timeout_s)
                found = problems_of(dom, url, origin, static, blocks=False)
                # again in the narrower window: formulas and code blocks must fit their column
                _, narrow = _report(dump_dom(browser, url, profile, budget_ms, timeout_s,
                                             BLOCK_WINDOW))
                found += block_problems(narrow) if narrow is not None else [
                    f"at {BLOCK_WINDOW[0]} px: {NO_REPORT}"]
                results[rel] = found
        finally:
            server.shutdown()
            server.server_close()
    css = css_problems(site)
    if css:
        results["(stylesheets)"] = css
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("site", type=Path, help="the built site (mkdocs build -d SITE)")
    ap.add_argument("--browser", help="Chromium executable (default: found on PATH)")
    ap.add_argument("--budget", type=int, default=20000,
                    help="virtual time per page [ms] for its scripts (default 20000)")
    args = ap.parse_args(argv)
    if not (args.site / "index.html").is_file():
        print(f"check_site: {args.site} is not a built site (no index.html)", file=sys.stderr)
        return 2
    results = check(args.site, find_browser(args.browser), args.budget)
    bad = {k: v for k, v in results.items() if v}
    for rel, msgs in results.items():
        print(f"{'FAIL' if msgs else 'ok  '} {rel}")
        for m in msgs:
            print(f"       {m}")
    n_pages = len([k for k in results if not k.startswith("(")])
    print(f"{n_pages} pages checked in {Path(find_browser(args.browser)).name}: "
          f"{len(bad)} with problems")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
