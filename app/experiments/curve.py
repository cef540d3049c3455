"""The held-fraction curve: every mass of a grid tried with every seed, and a logistic through it.

Where ``perturbation`` searches for one limit, this protocol measures the
whole curve the limit comes from (``held_curve``): per object × fingertip,
each mass of the grid is grasped, lifted and shaken ``reps`` times (the
perturbation test's trial, seeds from ``trial_seed``), every repetition run.
It reports, per object × fingertip, the held counts, the logistic's 50 %
point and its 90 → 10 % width, heavier masses that held more often than
lighter ones beyond the seed noise, and, apart from the slips and drops,
the grasps that never registered (the fingers closed to their limits
without a contact: the object was never lifted).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.experiments import report
from app.experiments.executor import LOCAL, ExecutorSpec
from app.experiments.held_curve import CurvePoint, LogisticFit, fit_logistic, heavier_holds_more
from app.experiments.perturbation import NOT_HELD
from app.experiments.trials import Trial, TrialRecord, run_all, trial_seed
from app.task_loader import load_task
from drivers.fingertips.registry import study_fingertips


@dataclass(frozen=True)
class CurveConfig:
    tasks: Sequence[Path]
    fingertips: Sequence[str] = field(default_factory=study_fingertips)
    masses_g: Sequence[float] | None = None
    """The grid for every object; None: ``points`` masses from the empty to the full object."""
    points: int = 6
    max_g: float = 1500.0
    """The default grid's top when the object has no capacity (and its cap when it has)."""
    reps: int = 10
    base_seed: int = 0
    workers: int = 1
    executor: ExecutorSpec = LOCAL
    """Where the trials run: local processes (default) or a Ray cluster."""
    overrides: dict[str, Any] = field(default_factory=dict)


@dataclass
class CurveResult:
    records: list[TrialRecord]
    grids: dict[tuple[str, str], list[float]]
    """(object, fingertip) → the masses tried."""
    partial: bool


def default_grid(empty_g: float, top_g: float, points: int) -> list[float]:
    """``points`` masses from the empty object to ``top_g``: the empty and the top mass themselves, the
    ones between rounded to 10 g."""
    if points < 2 or top_g <= empty_g:
        return [empty_g]
    step = (top_g - empty_g) / (points - 1)
    between = [round((empty_g + k * step) / 10.0) * 10.0 for k in range(1, points - 1)]
    return sorted({empty_g, *between, top_g})


def _plan(config: CurveConfig) -> tuple[list[Trial], dict[tuple[str, str], list[float]]]:
    trials: list[Trial] = []
    grids: dict[tuple[str, str], list[float]] = {}
    for path in config.tasks:
        doc = load_task(path, overrides=config.overrides).document  # bad input fails here, before any trial
        full_g = doc.full_mass_g(doc.task.object)
        top = config.max_g if full_g is None else min(config.max_g, full_g)
        grid = (sorted(set(config.masses_g)) if config.masses_g
                else default_grid(doc.object.empty_mass_g, top, config.points))
        for tip in config.fingertips:
            load_task(path, overrides={**config.overrides, "task.fingertip": tip})
            grids[(doc.task.object, tip)] = grid
            frozen = tuple(sorted(config.overrides.items()))
            trials += [Trial("curve", str(path), doc.task.object, tip, m, rep,
                             trial_seed(config.base_seed, doc.task.object, tip, m, rep), frozen)
                       for m in grid for rep in range(config.reps)]
    return trials, grids


def run_curve(config: CurveConfig, *, progress: bool = True) -> CurveResult:
    trials, grids = _plan(config)
    records, partial = run_all(trials, "app.experiments.perturbation:run_trial", workers=config.workers,
                               executor=config.executor, description="held-fraction curve", progress=progress)
    return CurveResult(records, grids, partial)


def curve_points(records: Sequence[TrialRecord], obj: str, tip: str) -> list[CurvePoint]:
    by_mass: dict[float, list[TrialRecord]] = {}
    for r in records:
        if (r.object, r.fingertip) == (obj, tip):
            by_mass.setdefault(r.level, []).append(r)
    return [CurvePoint(m, sum(r.outcome not in NOT_HELD for r in rs), len(rs),
                       sum(not r.extra.get("lifted", True) for r in rs))
            for m, rs in sorted(by_mass.items())]


def summarise(result: CurveResult) -> dict[str, Any]:
    rows = []
    for (obj, tip), grid in result.grids.items():
        points = curve_points(result.records, obj, tip)
        fit: LogisticFit = fit_logistic(points)
        study = report.published(tip)
        published = None if study is None else study.max_mass_g.get(obj)
        rows.append({
            "object": obj, "fingertip": tip, "grid_g": grid,
            "points": [{"mass_g": p.mass_g, "held": p.held, "reps": p.reps, "not_registered": p.not_registered}
                       for p in points],
            "m50_g": fit.m50_g, "width_g": fit.width_g, "separable": fit.separable,
            "width_over_m50": (fit.width_g / fit.m50_g) if fit.m50_g and fit.width_g is not None else None,
            "all_held": bool(points) and all(p.held == p.reps for p in points),
            "heavier_held_more": heavier_holds_more(points, fit.m50_g),
            "not_registered": sum(p.not_registered for p in points),
            "published_g": published, "ratio": report.ratio(fit.m50_g, published),
            "description": fit.describe(),
        })
    return {"results": rows, "trials": len(result.records)}


def _counts(row: dict[str, Any]) -> str:
    return ", ".join(f"{p['mass_g']:g} g {p['held']}/{p['reps']}"
                     + (f" ({p['not_registered']} unregistered)" if p["not_registered"] else "")
                     for p in row["points"])


def _m50(row: dict[str, Any]) -> str:
    if row["m50_g"] is not None:
        return f"{row['m50_g']:.0f}"
    if row["all_held"]:
        return f"> {max(row['grid_g']):g} (all held)"
    return "-"


def _width(row: dict[str, Any]) -> str:
    if row["width_g"] is None:
        return "-"
    return f"{'≤ ' if row['separable'] else ''}{row['width_g']:.0f} ({row['width_over_m50']:.2f})"


def write_outputs(out_dir: Path, result: CurveResult, settings: dict[str, Any]) -> dict[str, Any]:
    out_dir.mkdir(parents=True, exist_ok=True)
    data = summarise(result)
    report.write_trials_csv(out_dir / "trials.csv", result.records, "mass_g")
    table = report.markdown_table(
        ["object", "fingertip", "50 % point (g)", "published (g)", "90→10 % width (g) (/ 50 % point)",
         "never registered", "heavier held more"],
        [[r["object"], r["fingertip"], _m50(r), r["published_g"] or "-", _width(r), r["not_registered"],
          "; ".join(r["heavier_held_more"]) or "no"] for r in data["results"]])
    detail = "\n".join(f"- {r['object']} / {r['fingertip']}: {_counts(r)}" for r in data["results"])
    body = ("Held fraction against mass: every mass tried with every seed (grasp, lift, the study's shake; "
            "held = not dropped, not slipped past the task's limit, not aborted), and the maximum-likelihood "
            "logistic through the counts. 'Never registered': runs whose grasp never registered (every finger "
            "closed to its limit without a contact), counted among the not held.\n\n"
            f"{table}\n\n## Held / repetitions per mass\n\n{detail}\n\n![held fraction](curve.png)\n")
    report.write_summary(out_dir, experiment="curve", partial=result.partial, markdown_body=body, data=data,
                         settings=settings)
    plot(out_dir / "curve.png", data["results"])
    return data


def plot(path: Path, rows: list[dict[str, Any]]) -> None:
    """One panel per object: held fraction per mass, a line per fingertip, the fitted 50 % points."""
    plt = report.pyplot()
    objects = list(dict.fromkeys(r["object"] for r in rows))
    fig, axes = plt.subplots(1, len(objects), figsize=(max(5.5, 3.6 * len(objects)), 3.8), squeeze=False,
                             sharey=True)
    for ax, obj in zip(axes[0], objects, strict=True):
        for r in (r for r in rows if r["object"] == obj):
            colour = report.fingertip_colour(r["fingertip"])
            xs = [p["mass_g"] for p in r["points"]]
            ys = [p["held"] / p["reps"] for p in r["points"]]
            ax.plot(xs, ys, "o-", color=colour, label=r["fingertip"])
            if r["m50_g"] is not None:
                ax.axvline(r["m50_g"], color=colour, linestyle=":", linewidth=1)
            if r["published_g"]:
                ax.axvline(r["published_g"], color=colour, linestyle="--", linewidth=1, alpha=0.6)
        ax.set_title(obj)
        ax.set_xlabel("mass (g)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("held fraction")
    axes[0][-1].legend(loc="lower left", fontsize="small")
    fig.suptitle("Held fraction against mass\n(dotted: fitted 50 % point; dashed: the study's limit)",
                 fontsize="medium")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
