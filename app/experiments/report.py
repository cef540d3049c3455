"""Writing an experiment's results: trials CSV, Markdown summary, summary.json, figures.

Every experiment writes the same set of files into its output directory:

- ``trials.csv``: one row per trial (what it was, its seed, what it measured);
- ``summary.md``: the result table, measured beside published where the
  study publishes a value, with their ratio;
- ``summary.json``: the same, machine-readable, with the settings used;
- ``*.png``: the figures (matplotlib, Agg backend: no display needed).

A run stopped by Ctrl-C still writes all of them from what was measured,
marked ``partial`` in the summary's title and JSON.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from app.experiments.trials import TrialRecord
from drivers.fingertips.registry import StudyFigures, find_fingertip


def published(tip: str) -> StudyFigures | None:
    """What the study published for fingertip ``tip`` (docs/study.md), or None for one it did not test."""
    found = find_fingertip(tip)
    return None if found is None else found.study


def default_out_dir(experiment: str, now: dt.datetime | None = None) -> Path:
    """``results/<experiment>-<UTC time>/`` (e.g. results/touch-20261213T051200Z)."""
    now = now or dt.datetime.now(dt.UTC)
    return Path("results") / f"{experiment}-{now.strftime('%Y%m%dT%H%M%SZ')}"


def ratio(measured: float | None, published: float | None) -> float | None:
    """measured / published, None when either is missing."""
    if measured is None or published is None or published == 0:
        return None
    return measured / published


def fmt(value: Any, digits: int = 1) -> str:
    """A table cell: '-' for missing, numbers rounded, the rest as text."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def markdown_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(fmt(c) if not isinstance(c, str) else c for c in row) + " |" for row in rows]
    return "\n".join(lines)


def write_trials_csv(path: Path, records: Sequence[TrialRecord], level_name: str = "level") -> None:
    """Every trial, one row, in a stable order (object, fingertip, level, rep); the level column is
    named for what it is (``mass_g``, ``force_n``, ``speed_mm_s``)."""
    rows = []
    for r in sorted(records, key=lambda r: r.key):
        row = r.row()
        rows.append({(level_name if k == "level" else k): v for k, v in row.items()})
    fields: list[str] = []
    for row in rows:
        fields += [k for k in row if k not in fields]
    if not fields:
        fields = ["experiment", "object", "fingertip", level_name, "rep", "seed", "outcome", "max_slip_mm"]
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)


def write_summary(out_dir: Path, *, experiment: str, partial: bool, markdown_body: str,
                  data: dict[str, Any], settings: dict[str, Any]) -> None:
    """summary.md and summary.json; ``partial`` marks a run stopped early."""
    title = f"# {experiment} experiment" + (" (PARTIAL: stopped before the end)" if partial else "")
    stamp = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    settings_md = "\n".join(f"- {k}: {v}" for k, v in settings.items())
    text = f"{title}\n\nWritten {stamp}.\n\n{markdown_body.strip()}\n\n## Settings\n\n{settings_md}\n"
    (out_dir / "summary.md").write_text(text)
    payload = {"experiment": experiment, "partial": partial, "written_utc": stamp, "settings": settings, **data}
    (out_dir / "summary.json").write_text(json.dumps(payload, indent=2, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def pyplot():
    """matplotlib's pyplot on the Agg backend (files only, no display)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def fingertip_colour(tip: str) -> str | None:
    study = published(tip)
    return None if study is None else study.colour


def finish_figure(fig: Any, ax: Any, path: Path, *, title: str, ylabel: str, top: float | None = None,
                  legend: dict[str, Any] | None = None) -> None:
    """Title, y label, headroom above ``top`` for the legend, save as PNG, close."""
    ax.set_title(title)
    ax.set_ylabel(ylabel)
    if top is not None:
        ax.set_ylim(0, max(top, 1.0) * 1.3)
    ax.legend(fontsize="small", **(legend or {}))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    pyplot().close(fig)
