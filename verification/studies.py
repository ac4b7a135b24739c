"""The verification studies, stage by stage, and the reproduction driver.

Each stage module (``verification.stage1``, ``stage2``, ...) exposes
``run(out: Path, quick: bool, quiet: bool, work_precision: bool) -> str`` that writes its
tables (CSV + Markdown), figures (PNG) and a ``report.md`` into ``out / f"stage{N}"`` and
returns the Markdown report. ``streamer verify`` and ``streamer reproduce`` call them.
"""

from __future__ import annotations

import importlib
import re
import time
from pathlib import Path

#: stage → module name; a stage is listed once its module exists
_STAGE_MODULES = {"1": "verification.stage1", "2": "verification.stage2", "3": "verification.stage3",
                  "turek-hron": "verification.turek_hron", "4b": "verification.stage4b"}
#: report folder of each stage (default ``stage<N>``)
_FOLDERS = {"turek-hron": "turek_hron"}


def available_stages() -> list[str]:
    """Stages whose study module is importable."""
    out = []
    for st, mod in _STAGE_MODULES.items():
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
            continue
        out.append(st)
    return out


_HEADING = re.compile(r"^(#{1,6})(?=\s)", re.MULTILINE)
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)


def shift_headings(md: str, top: int = 1) -> str:
    """``md`` with its ATX headings (outside code fences) shifted so that the highest is level
    ``top``: a stage report is a page with one title (``top = 1``) and a section of the
    reproduction report (``top = 2``)."""
    fences = [m.span() for m in _FENCE.finditer(md)]
    heads = [m for m in _HEADING.finditer(md) if not any(a <= m.start() < b for a, b in fences)]
    if not heads:
        return md
    shift = top - min(len(m.group(1)) for m in heads)
    out, last = [], 0
    for m in heads:
        out += [md[last:m.start()], "#" * min(6, max(1, len(m.group(1)) + shift))]
        last = m.end()
    return "".join(out) + md[last:]


def run_stage(stage: str, out: Path, quick: bool = True, quiet: bool = False,
              work_precision: bool = False, **options) -> str:
    """Run one stage's study; write and return its Markdown report (one level-1 title;
    ``options``: e.g. ``cases``)."""
    mod = importlib.import_module(_STAGE_MODULES[stage])
    folder = Path(out) / _FOLDERS.get(stage, f"stage{stage}")
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    text = shift_headings(mod.run(folder, quick=quick, quiet=quiet, work_precision=work_precision,
                                  **options))
    text += f"\n\n_Stage {stage} study: {time.perf_counter() - t0:.1f} s wall time in this run._\n"
    (folder / "report.md").write_text(text)
    return text


def parse_only(only: str | None) -> tuple[list[str], set[str] | None]:
    """``--only`` (comma-separated stages and the paper's figures) → (stages to run, figures of
    stage 4b or None for all). :class:`~streamer.scene.SceneError` naming what is allowed."""
    from streamer.scene import SceneError

    stages = available_stages()
    if only is None:
        return stages, None
    from .stage4b import FIGURES

    items = [x.strip().lower() for x in only.split(",") if x.strip()]
    allowed = stages + list(FIGURES)
    bad = [x for x in items if x not in allowed]
    if bad or not items:
        raise SceneError(f"--only {only!r} is not allowed: expected a comma-separated list of "
                         f"{', '.join(allowed)}")
    figures = {x for x in items if x in FIGURES}
    chosen = [st for st in stages if st in items or (st == "4b" and figures)]
    return chosen, (figures if "4b" not in items and figures else None)


#: what the quick preset's report is, said before its numbers
QUICK_PREFACE = """!!! warning "The quick preset: a check that every stage runs, not the paper's numbers"
    Stages 1 and 2 and the moving-mesh manufactured solutions are verified here as in the full
    preset, on fewer levels. Stages 3 and 4b run on coarse meshes and for a fraction of a second:
    their Sherwood numbers are far from converged (on stage 4b's quick flow mesh, which does not
    resolve the head's boundary layer, Sh̄₀ comes out well above the paper's 25.7), and the moving
    streamer's enhancement is the start of a transient, not its periodic state. The project's
    results at the paper's resolution, beside the paper's, are in the one results table
    (`lessons/generated/results.md`, on the site's reproduction page). Each stage's wall time
    below is the work this run did; work read back from a cache is named as such.
"""


def reproduce(out: Path, preset: str = "quick", quiet: bool = False, only: str | None = None,
              scheduler: str | None = None, workers: int | None = None) -> str:
    """Run every stage that exists (quick or full), or those ``only`` names (stages, or the
    paper's figures fig2 … fig7), and write ``out/report.md``. ``scheduler`` / ``workers``: the
    dask cluster of the Fig. 7 sweep (default a local one)."""
    stages, figures = parse_only(only)  # refused before anything is written
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    quick = preset == "quick"
    command = f"streamer reproduce --preset {preset}" + (f" --only {only}" if only else "")
    parts = [f"# streamer reproduction report (preset: {preset})\n",
             f"Made by `{command}`. Every number below was computed by this run.\n"]
    if quick:
        parts.append(QUICK_PREFACE)
    for st in stages:
        opts = {}
        if st == "4b":
            opts = {"figures": figures, "scheduler": scheduler, "workers": workers}
        parts.append(shift_headings(run_stage(st, out / "verification", quick=quick,
                                              quiet=quiet, work_precision=True, **opts), top=2))
    text = "\n\n".join(parts)
    (out / "report.md").write_text(text)
    return text
