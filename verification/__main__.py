"""The studies behind the site's tables, found by name.

    python -m verification --list              # every study, a line each
    python -m verification STUDY [ARGS ...]    # run one (ARGS: the study's own, see STUDY --help)

A *study* is a module of this package with a ``main(argv)`` entry point (its first docstring
line is its one-line summary), or one of the verification stages that ``streamer verify`` runs
(``stage1`` … ``stage4b``, ``turek-hron``). The other modules (exact solutions, convergence
tools, tables, the paper's values) are the library the studies share. Nothing is imported to
list the studies: the summaries are read from the source.
"""

from __future__ import annotations

import ast
import importlib
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: the verification stages, run through :func:`verification.studies.run_stage` (``streamer verify``)
STAGES = {"stage1": "1", "stage2": "2", "stage3": "3", "turek-hron": "turek-hron", "stage4b": "4b"}


def _summary(path: Path) -> tuple[str, bool]:
    """(first sentence of the docstring, runnable: a top-level ``main`` or a ``__main__`` block)
    of a module, read without importing it."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    para = " ".join((ast.get_docstring(tree) or "").strip().split("\n\n")[0].split())
    words, first = para.split(" "), []
    for w in words:  # up to the first full stop that ends a sentence (not "Fig." or "e.g.")
        first.append(w)
        if w.endswith((".", "?")) and w.rstrip(".?") not in ("Fig", "Figs", "e.g", "i.e", "cf", "vs"):
            break
    para = " ".join(first)
    if len(para) > 150:
        para = para[:149].rsplit(" ", 1)[0] + " …"
    runnable = any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body) or any(
        isinstance(n, ast.If) and "__main__" in ast.unparse(n.test) for n in tree.body)
    return para, runnable


def studies() -> dict[str, str]:
    """Every study's name and one-line summary, sorted by name."""
    out = {}
    for path in sorted(HERE.glob("*.py")):
        if path.name.startswith("_"):
            continue
        line, runnable = _summary(path)
        if runnable and path.stem not in STAGES:
            out[path.stem] = line
    for name, stage in STAGES.items():
        module = "turek_hron" if name == "turek-hron" else name
        line = _summary(HERE / f"{module}.py")[0]
        out[name] = f"{line} (streamer verify {stage})"
    return dict(sorted(out.items()))


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    known = studies()
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    if argv[0] == "--list":
        width = max(map(len, known))
        for name, line in known.items():
            print(f"{name:{width}s}  {line}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in known:
        import difflib

        close = difflib.get_close_matches(name, list(known), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        print(f"python -m verification: error: no study {name!r}{hint}; "
              "`python -m verification --list` lists them", file=sys.stderr)
        return 2
    if name in STAGES:
        from streamer.cli import main as streamer_main

        return streamer_main(["verify", STAGES[name], *rest])
    module = importlib.import_module(f"verification.{name}")
    if hasattr(module, "main"):
        return module.main(rest) or 0
    import runpy

    sys.argv = [f"python -m verification.{name}", *rest]
    runpy.run_module(f"verification.{name}", run_name="__main__", alter_sys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
