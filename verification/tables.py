"""Convergence tables: h, unknowns, errors per norm, observed and expected orders, wall time.

>>> t = ConvergenceTable(norms=("L2", "H1"), expected={"L2": 2, "H1": 1}, title="P1, diffusion–Monod")
>>> for n in (8, 16, 32):
...     _ = t.add(h=1 / n, unknowns=(n + 1) ** 2, errors={"L2": 1 / n**2, "H1": 1 / n}, wall_time=0.01)
>>> round(t.observed("L2"), 6)
2.0
>>> md = t.to_markdown()     # pipe table for the mkdocs pages

The per-row "order" columns are the orders between consecutive levels; the final ``fit`` row is the
least-squares observed order over all levels (:func:`verification.convergence.observed_order`),
which is what the tests compare with the expected order.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .convergence import observed_order, pairwise_orders

__all__ = ["ConvergenceRow", "ConvergenceTable", "format_cell"]


@dataclass
class ConvergenceRow:
    """One refinement level.

    Attributes
    ----------
    level : refinement level (0 = coarsest by convention)
    h : mesh size [m or nondimensional]
    unknowns : number of degrees of freedom
    errors : error per norm name
    wall_time : solve time [s] (None if not measured)
    extra : any further columns (e.g. mesh Péclet number, Newton iterations)
    """

    level: int
    h: float
    unknowns: int
    errors: dict[str, float]
    wall_time: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _parse_cell(v: str | None) -> Any:
    """CSV cell -> None / int / float / str."""
    if v is None or v == "":
        return None
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


def format_or_dash(v: Any, fmt: str) -> str:
    """``format(v, fmt)``, or "—" for a missing (None) or non-finite value."""
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def format_cell(v: Any, sig: int = 3, large: float = 1e4) -> str:
    """A value for a Markdown table cell: ``sig`` significant digits, scientific notation
    outside [1e-3, ``large``), "—" for missing or non-finite values, yes/no for booleans."""
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(v):
            return "—"
        if v == 0:
            return "0"
        return f"{v:.{sig}g}" if 1e-3 <= abs(v) < large else f"{v:.{sig - 1}e}"
    return str(v).replace("|", "\\|")


def _fmt(v: Any, digits: int) -> str:
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(v):
            return "—"
        return f"{v:.{digits}e}"
    return str(v).replace("|", "\\|")


class ConvergenceTable:
    """A mesh-refinement study: rows of (level, h, unknowns, errors, wall time).

    Parameters
    ----------
    norms : names of the error norms, e.g. ``("L2", "H1")``
    expected : expected order, one number for all norms or a mapping norm -> order
    title : caption printed above the Markdown table (bold line) and kept in the CSV header
    """

    def __init__(
        self,
        norms: Sequence[str] = ("L2",),
        expected: float | Mapping[str, float] | None = None,
        title: str = "",
    ) -> None:
        if isinstance(norms, str):
            norms = (norms,)
        self.norms: list[str] = list(norms)
        if not self.norms:
            raise ValueError("need at least one norm")
        if expected is None or isinstance(expected, Mapping):
            self.expected: dict[str, float | None] = {n: (None if expected is None else expected.get(n)) for n in self.norms}
        else:
            self.expected = {n: float(expected) for n in self.norms}
        self.title = title
        self.rows: list[ConvergenceRow] = []

    # -- building ------------------------------------------------------------------------------
    def add(
        self,
        h: float,
        unknowns: int,
        errors: Mapping[str, float] | float,
        wall_time: float | None = None,
        level: int | None = None,
        **extra: Any,
    ) -> ConvergenceRow:
        """Append a level; ``errors`` is a mapping norm -> error (or a number for a single norm)."""
        if not isinstance(errors, Mapping):
            if len(self.norms) != 1:
                raise ValueError("pass a mapping of errors when the table has several norms")
            errors = {self.norms[0]: float(errors)}
        missing = set(self.norms) - set(errors)
        if missing:
            raise ValueError(f"missing errors for norms {sorted(missing)}")
        row = ConvergenceRow(
            level=len(self.rows) if level is None else int(level),
            h=float(h),
            unknowns=int(unknowns),
            errors={n: float(errors[n]) for n in self.norms},
            wall_time=None if wall_time is None else float(wall_time),
            extra=dict(extra),
        )
        self.rows.append(row)
        return row

    @classmethod
    def from_rows(
        cls,
        rows: Iterable[Mapping[str, Any]],
        norms: Sequence[str] | None = None,
        expected: float | Mapping[str, float] | None = None,
        title: str = "",
    ) -> "ConvergenceTable":
        """Build a table from dicts.

        Each dict has ``h``, ``unknowns`` and either ``errors`` (mapping norm -> error) or keys
        ``error_<norm>``; optional ``level``, ``wall_time`` (or ``wall_time_s``) and
        ``expected_<norm>``; other keys become extra columns (``order_<norm>`` keys written by
        :meth:`to_csv` are ignored, they are recomputed).
        """
        rows = [dict(r) for r in rows]
        if norms is None:
            found: list[str] = []
            for r in rows:
                names = list(r["errors"]) if "errors" in r else [k[6:] for k in r if k.startswith("error_")]
                for n in names:
                    if n not in found:
                        found.append(n)
            norms = found
        exp: dict[str, float] | float | None = expected
        if exp is None and rows:
            e = {n: rows[0].get(f"expected_{n}") for n in norms}
            e = {n: float(v) for n, v in e.items() if v not in (None, "", "None")}
            exp = e or None
        table = cls(norms=norms, expected=exp, title=title)
        skip = {"h", "unknowns", "errors", "level", "wall_time", "wall_time_s"}
        for r in rows:
            errs = r["errors"] if "errors" in r else {n: r[f"error_{n}"] for n in norms}
            wt = r.get("wall_time", r.get("wall_time_s"))
            wt = None if wt in (None, "", "None") else float(wt)
            extra = {
                k: v
                for k, v in r.items()
                if k not in skip and not k.startswith(("error_", "order_", "expected_"))
            }
            lvl = r.get("level")
            table.add(
                h=float(r["h"]),
                unknowns=int(float(r["unknowns"])),
                errors={n: float(errs[n]) for n in norms},
                wall_time=wt,
                level=None if lvl in (None, "") else int(float(lvl)),
                **extra,
            )
        return table

    @classmethod
    def from_csv(cls, path: str | os.PathLike, expected: float | Mapping[str, float] | None = None) -> "ConvergenceTable":
        """Read a table written by :meth:`to_csv`."""
        with open(path, newline="", encoding="utf-8") as fh:
            lines = fh.read().splitlines()
        title = ""
        if lines and lines[0].startswith("#"):
            title = lines[0][1:].strip()
            lines = lines[1:]
        rows = [{k: _parse_cell(v) for k, v in r.items()} for r in csv.DictReader(lines)]
        return cls.from_rows(rows, expected=expected, title=title)

    # -- analysis ------------------------------------------------------------------------------
    def h(self) -> NDArray[np.float64]:
        """Mesh sizes of all rows."""
        return np.array([r.h for r in self.rows])

    def errors(self, norm: str) -> NDArray[np.float64]:
        """Errors of one norm over all rows."""
        self._check_norm(norm)
        return np.array([r.errors[norm] for r in self.rows])

    def observed(self, norm: str | None = None) -> float:
        """Least-squares observed order of ``norm`` over all levels (>= 3 levels)."""
        norm = self.norms[0] if norm is None else norm
        self._check_norm(norm)
        return observed_order(self.h(), self.errors(norm))

    def pairwise(self, norm: str | None = None) -> NDArray[np.float64]:
        """Orders between consecutive rows (NaN where an error is not positive)."""
        norm = self.norms[0] if norm is None else norm
        self._check_norm(norm)
        h, e = self.h(), self.errors(norm)
        if len(h) < 2:
            return np.zeros(0)
        if np.all(e > 0) and np.all(np.isfinite(e)) and np.unique(h).size == h.size:
            return pairwise_orders(h, e)
        with np.errstate(all="ignore"):
            out = np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])
        return np.where(np.isfinite(out), out, np.nan)

    def _check_norm(self, norm: str) -> None:
        if norm not in self.norms:
            raise KeyError(f"unknown norm {norm!r}; table has {self.norms}")

    def _observed_or_nan(self, norm: str) -> float:
        try:
            return self.observed(norm)
        except ValueError:
            return math.nan

    # -- output --------------------------------------------------------------------------------
    def _extra_keys(self) -> list[str]:
        keys: list[str] = []
        for r in self.rows:
            for k in r.extra:
                if k not in keys:
                    keys.append(k)
        return keys

    def to_records(self) -> list[dict[str, Any]]:
        """One dict per row with the CSV columns (orders between consecutive levels included)."""
        orders = {n: self.pairwise(n) for n in self.norms}
        out = []
        for i, r in enumerate(self.rows):
            rec: dict[str, Any] = {"level": r.level, "h": r.h, "unknowns": r.unknowns}
            for n in self.norms:
                rec[f"error_{n}"] = r.errors[n]
                rec[f"order_{n}"] = float(orders[n][i - 1]) if i > 0 else None
                rec[f"expected_{n}"] = self.expected[n]
            rec["wall_time_s"] = r.wall_time
            for k in self._extra_keys():
                rec[k] = r.extra.get(k)
            out.append(rec)
        return out

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write the table as CSV (first line ``# title`` when a title is set)."""
        recs = self.to_records()
        cols = ["level", "h", "unknowns"]
        for n in self.norms:
            cols += [f"error_{n}", f"order_{n}", f"expected_{n}"]
        cols += ["wall_time_s", *self._extra_keys()]
        with open(path, "w", newline="", encoding="utf-8") as fh:
            if self.title:
                fh.write(f"# {self.title}\n")
            w = csv.DictWriter(fh, fieldnames=cols)
            w.writeheader()
            for rec in recs:
                w.writerow({k: ("" if rec.get(k) is None else rec.get(k)) for k in cols})

    def to_markdown(self, digits: int = 3, title: bool = True, max_extra: int = 2) -> str:
        """Markdown pipe table (valid inside mkdocs pages), narrow enough for a page.

        Columns: level, h, unknowns, then per norm the error and the order against the previous
        level, then the wall time [s]. Two last rows: ``fit`` (the least-squares observed order
        over all levels) and ``expected`` (the expected order per norm). Extra columns follow the
        wall time when there are at most ``max_extra`` of them, otherwise they make a second
        table of the same levels below the first. Numbers have ``digits`` significant digits.
        With ``title`` the caption is printed in bold above, separated by a blank line.
        """
        extra = self._extra_keys()
        inline = extra if len(extra) <= max_extra else []
        cols = ["level", "h", "unknowns"]
        for n in self.norms:
            cols += [f"error {n}", f"order {n}"]
        cols += ["wall time [s]", *inline]
        esc = lambda s: str(s).replace("|", "\\|")  # noqa: E731
        sci = digits - 1

        def extra_cell(v: Any) -> str:
            if isinstance(v, (float, np.floating)) and math.isfinite(v):
                return f"{v:.{digits}g}"
            return _fmt(v, sci)

        def table(columns: list[str], body: list[list[str]]) -> str:
            lines = ["| " + " | ".join(esc(c) for c in columns) + " |",
                     "|" + "|".join("---:" if c != "level" else ":---" for c in columns) + "|"]
            return "\n".join(lines + ["| " + " | ".join(cells) + " |" for cells in body])

        orders = {n: self.pairwise(n) for n in self.norms}
        body = []
        for i, r in enumerate(self.rows):
            cells = [str(r.level), _fmt(r.h, sci), str(r.unknowns)]
            for n in self.norms:
                cells.append(_fmt(r.errors[n], sci))
                o = orders[n][i - 1] if i > 0 else None
                cells.append("—" if o is None or not math.isfinite(o) else f"{o:.2f}")
            cells.append("—" if r.wall_time is None else f"{r.wall_time:.3g}")
            body.append(cells + [extra_cell(r.extra.get(k)) for k in inline])
        fit, exp = ["fit (least squares)", "", ""], ["expected", "", ""]
        for n in self.norms:
            p = self._observed_or_nan(n)
            fit += ["", "—" if not math.isfinite(p) else f"**{p:.2f}**"]
            exp += ["", "—" if self.expected[n] is None else f"{self.expected[n]:g}"]
        pad = [""] * (1 + len(inline))
        body.append(fit + pad)
        if any(e is not None for e in self.expected.values()):
            body.append(exp + pad)
        text = table(cols, body)
        if len(extra) > max_extra:
            text += "\n\n" + table(["level", *extra], [[str(r.level), *(extra_cell(r.extra.get(k)) for k in extra)]
                                                     for r in self.rows])
        if title and self.title:
            return f"**{esc(self.title)}**\n\n{text}"
        return text

    def __len__(self) -> int:
        return len(self.rows)

    def __repr__(self) -> str:
        return f"ConvergenceTable(norms={self.norms}, levels={len(self.rows)}, title={self.title!r})"
