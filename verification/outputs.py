"""What a study script writes: its JSON, its Markdown table and its figure, and the command that
made them (named in the table's first line, so that every number on the site says where it
came from)."""

from __future__ import annotations

import json
import shlex
import sys
from collections.abc import Callable
from pathlib import Path


def command_line(module: str, argv: list[str] | None) -> str:
    """``python -m MODULE ARGS`` as the user typed it (``argv`` None: this process's)."""
    args = sys.argv[1:] if argv is None else list(argv)
    return " ".join(["python -m " + module, *map(shlex.quote, map(str, args))])


def write_study(out: Path, stem: str, res: dict, text: str,
                figure: Callable[[dict, Path], Path]) -> list[Path]:
    """``<stem>.json``, ``<stem>.md`` and ``<stem>.png`` (``figure(res, path)``) into ``out``;
    prints each path and returns them."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.json", out / f"{stem}.md", out / f"{stem}.png"]
    paths[0].write_text(json.dumps(res, indent=1, default=float))
    paths[1].write_text(text)
    figure(res, paths[2])
    for p in paths:
        print("wrote", p)
    return paths
