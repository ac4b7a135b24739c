"""The browser check of the documentation site (lessons/scripts/check_site.py) can fail.

The DOM checks run on hand-made DOMs (no browser). The end-to-end test loads small pages in
headless Chromium — one right, one with every fault the check looks for, one with a display
formula and one with code lines wider than their column at 1280 px; it needs Chromium
(`apt-get install chromium`), which .ci/run installs, and is skipped, saying so, without it.
The check of the real site runs in .ci/run after `mkdocs build --strict -d site-ci`.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("check_site", ROOT / "lessons" / "scripts" / "check_site.py")
cs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cs)

ORIGIN = "127.0.0.1:8000"
URL = f"http://{ORIGIN}/page/"


def _dom(body: str, **report) -> str:
    rep = {"mathjax": "typeset", "broken_images": [], "wide_tables": [], "wide_blocks": [],
           "width": 1440, "fonts": [], "blank_glyphs": 0, "resources": []} | report
    return (f"<html><head></head><body>{body}<pre id=\"{cs.MARK}\">"
            f"{json.dumps(rep).replace('<', '&lt;')}</pre></body></html>")


TYPESET = ('<span class="arithmatex"><mjx-container><mjx-math><mjx-c></mjx-c></mjx-math>'
           '<mjx-assistive-mml><math><mi>x</mi></math></mjx-assistive-mml></mjx-container></span>')


def test_a_clean_page_passes():
    body = (f"<p>text {TYPESET}</p><pre><code>\\(not math\\) $$ in code</code></pre>"
            '<a href="https://example.org/">a link</a><img src="/figures/a.png">'
            '<script src="/assets/x.js"></script><link rel="stylesheet" href="../s.css">')
    assert cs.problems_of(_dom(body, resources=[f"http://{ORIGIN}/assets/x.js"]), URL, ORIGIN) == []


@pytest.mark.parametrize("body,report,words", [
    ("<p>\\(x\\) and \\[y\\]</p>", {}, ["'\\\\('", "'\\\\['"]),
    ("<p>$$x$$</p>", {}, ["'$$'"]),
    ('<span class="arithmatex">\\(x\\)</span>', {}, ["1 of 1 formulas not typeset"]),
    ("<p>x</p>", {"mathjax": "absent"}, ["did not typeset"]),
    (f'{TYPESET}<mjx-merror data-mjx-error="Missing }}"></mjx-merror>', {}, ["error node"]),
    ('<span class="arithmatex"><mjx-container><mjx-assistive-mml><math><mo>$</mo></math>'
     "</mjx-assistive-mml></mjx-container></span>", {}, ["literal '$'"]),
    ('<script src="https://cdn.example.org/mathjax.js"></script>', {}, ["cdn.example.org"]),
    ('<link rel="stylesheet" href="//fonts.example.com/css">', {}, ["fonts.example.com"]),
    ('<div style="background: url(https://img.example.com/a.png)"></div>', {}, ["img.example.com"]),
    ("<p>x</p>", {"resources": ["https://fonts.gstatic.com/roboto.woff2"]}, ["fonts.gstatic.com"]),
    ("<p>x</p>", {"broken_images": [f"http://{ORIGIN}/missing.png"]}, ["did not load", "missing.png"]),
    ("<p>x</p>", {"wide_tables": ["case ... : verdict"]}, ["wider than the page", "verdict"]),
    ("<p>x</p>", {"wide_blocks": ["formula by 55 px: \\[ \\int_\\Omega"], "width": 1280},
     ["formula wider than its column at 1280 px by 55 px", "\\int_\\Omega"]),
    ("<p>x</p>", {"wide_blocks": ["code block by 9 px: streamer run standard"], "width": 1280},
     ["code block wider than its column at 1280 px", "streamer run standard"]),
    ("<p>x</p>", {"blank_glyphs": 12}, ["12 typeset characters without a glyph"]),
    ("<p>x</p>", {"fonts": ["MJXTEX:error"]}, ["fonts that did not load", "MJXTEX"]),
])
def test_each_fault_is_reported(body, report, words):
    problems = cs.problems_of(_dom(body, **report), URL, ORIGIN)
    text = " | ".join(problems)
    for w in words:
        assert w in text, (w, problems)


def test_the_wide_load_leaves_formulas_and_code_to_the_narrow_one():
    """check() measures tables at 1440 px and formulas and code blocks at 1280 px."""
    dom = _dom("<p>x</p>", wide_blocks=["code block by 9 px: streamer run standard"])
    assert cs.problems_of(dom, URL, ORIGIN, blocks=False) == []
    assert cs.BLOCK_WINDOW[0] == 1280 and cs.WINDOW[0] == 1440


def test_a_page_whose_scripts_did_not_finish_fails():
    assert "did not report" in cs.problems_of("<html><body><p>x</p></body></html>", URL, ORIGIN)[0]


# ----------------------------------------------------------------------------- in Chromium
def _browser() -> str | None:
    try:
        return cs.find_browser(None)
    except SystemExit:
        return None


MATHJAX_CONFIG = ("<script>window.MathJax = {tex: {inlineMath: [['\\\\(', '\\\\)']]}, options: "
                  "{ignoreHtmlClass: '.*|', processHtmlClass: 'arithmatex'}};</script>"
                  '<script src="/javascripts/mathjax/tex-chtml.js"></script>')


@pytest.mark.skipif(_browser() is None, reason="no Chromium on this machine (apt-get install "
                    "chromium); .ci/run installs it, so CI runs this test")
def test_in_chromium_a_good_page_passes_and_a_bad_one_shows_every_fault(tmp_path):
    site = tmp_path / "site"
    shutil.copytree(ROOT / "lessons" / "javascripts", site / "javascripts")
    (site / "figures").mkdir()
    shutil.copy(ROOT / "lessons" / "figures" / "lesson1_disk.png", site / "figures" / "disk.png")
    # a text column of 600 px, as the theme's article is a column narrower than the window
    page = ("<html><head><meta charset=\"utf-8\">{head}</head><body>"
            '<article style="width: 600px">{body}</article></body></html>')
    (site / "index.html").write_text(page.format(head=MATHJAX_CONFIG, body=(
        '<p>Inline <span class="arithmatex">\\(\\Phi^2 = k L^2/(D c_0)\\)</span>.</p>'
        '<div class="arithmatex">\\[ \\eta = \\frac{\\tanh \\Phi}{\\Phi} \\]</div>'
        "<pre><code>streamer run standard \\\n  --out runs/standard</code></pre>"
        '<img src="figures/disk.png"><table><thead><tr><th>a</th><th>b</th></tr></thead>'
        "<tbody><tr><td>1</td><td>2</td></tr></tbody></table>")))
    wide = "".join(f"<th>column number {i}</th>" for i in range(40))
    (site / "bad").mkdir()
    (site / "bad" / "index.html").write_text(page.format(
        head=MATHJAX_CONFIG + '<script src="https://cdn.example.org/x.js"></script>',
        body=('<p>raw \\(x\\) text</p><span class="arithmatex">\\(\\frac{1}\\)</span>'
              f'<img src="missing.png"><table><thead><tr>{wide}</tr></thead></table>')))
    # an overlong display formula, and overlong code lines: one in a block that scrolls in its
    # own box (as the theme's do), one in a collapsed <details>
    long_tex = " + ".join(f"\\frac{{\\partial c_{{{i}}}}}{{\\partial t}}" for i in range(30))
    (site / "formula").mkdir()
    (site / "formula" / "index.html").write_text(page.format(head=MATHJAX_CONFIG, body=(
        f'<p>An equation:</p><div class="arithmatex">\\[ {long_tex} = 0 \\]</div>')))
    long_cmd = "streamer run standard " + " ".join(f"--set numerics.key{i}=1" for i in range(12))
    (site / "code").mkdir()
    (site / "code" / "index.html").write_text(page.format(head=MATHJAX_CONFIG, body=(
        f'<div class="highlight"><pre style="overflow: auto"><code>{long_cmd}</code></pre></div>'
        f"<details><summary>script</summary><pre><code>lesson_{long_cmd}</code></pre></details>")))
    results = cs.check(site, _browser(), budget_ms=20000)
    assert results["index.html"] == [], results["index.html"]
    bad = " | ".join(results["bad/index.html"])
    for words in ("'\\\\('", "error node", "cdn.example.org", "missing.png", "wider than the page"):
        assert words in bad, (words, bad)
    formula = results["formula/index.html"]
    assert len(formula) == 1 and "formula wider than its column at 1280 px" in formula[0], formula
    assert "\\frac{\\partial c_{0}}" in formula[0], formula  # named by its TeX
    code = results["code/index.html"]
    assert len(code) == 2 and all("code block wider than its column at 1280 px" in c
                                  for c in code), code
    assert "streamer run standard --set" in code[0] and "lesson_streamer" in code[1], code
