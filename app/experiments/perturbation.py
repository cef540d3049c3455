"""The perturbation test: the heaviest mass each fingertip holds while shaken.

Per object × fingertip, a mass is grasped, lifted and shaken ``reps`` times (the task's steps up to its
last shake; any task: it is judged on the steps that hold the object),
each repetition with its own seed (placement varies with it in the sim). A
mass fails when the object is not held — dropped, slipped past the task's
criterion, or the run aborted — in at least half the repetitions
(``search.fails``). The search over masses is ``search.MassSearch``:
coarse-to-fine in simulation, 10 g by 10 g from the empty object on hardware
(where an operator adds the weight and can only add, never remove).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.experiments import report
from app.experiments.executor import LOCAL, ExecutorSpec
from app.experiments.progress import TrialProgress
from app.experiments.search import MassSearch, SearchResult, decided, fails
from app.experiments.trials import Trial, TrialExecutor, TrialInterrupted, TrialRecord, trial_seed
from app.task_loader import LoadedTask, load_task, shipped_file
from drivers.fingertips.registry import study_fingertips
from trees.step_plan import plan_task

log = logging.getLogger(__name__)

STUDY_OBJECTS: tuple[str, ...] = ("plastic_cup", "tea_cup", "can", "water_bottle", "cube_box")
TASK_FILE_OF_OBJECT = {"can": "can_850g.yaml"}
"""Task files whose name is not ``<object>.yaml``."""

NOT_HELD = frozenset({"dropped", "slipped", "aborted"})


def task_file_for(object_name: str, tasks_dir: Path | None = None) -> Path:
    """``tasks/<object>.yaml`` (the can's is tasks/can_850g.yaml), in ``tasks_dir`` if given, else
    the current folder's ``tasks/`` or graspapp's own (``shipped_file``)."""
    name = TASK_FILE_OF_OBJECT.get(object_name, f"{object_name}.yaml")
    return tasks_dir / name if tasks_dir is not None else shipped_file(Path("tasks") / name)


@dataclass(frozen=True)
class PerturbationConfig:
    tasks: Sequence[Path]
    """One task file per object."""
    fingertips: Sequence[str] = field(default_factory=study_fingertips)
    reps: int = 10
    step_g: float = 10.0
    max_g: float = 1500.0
    coarse_steps: int = 16
    """Grid steps per coarse step (16 × 10 g = 160 g)."""
    linear: bool = False
    """Test every step from the empty object (the study's protocol, slow)."""
    base_seed: int = 0
    workers: int = 1
    executor: ExecutorSpec = LOCAL
    """Where the trials run: local processes (default) or a Ray cluster."""
    shake_scale: float = 1.0
    """Multiplies the shake's amplitude and speeds (a stronger or gentler perturbation)."""
    oscillations: int | None = None
    """Oscillations per axis instead of the task's (short shakes for quick runs)."""
    all_reps: bool = False
    """Run every repetition of a mass even when its verdict is already settled."""
    full_task: bool = False
    """Run the whole task (carry, release, home) instead of stopping after the shake."""
    known_pre_grasp: bool = False
    """With ``pre_grasp: auto``, use the pre-grasp of the object's known shape class instead of the camera's
    classification (keeps vision errors out of a fingertip comparison)."""
    overrides: dict[str, Any] = field(default_factory=dict)
    trial_fn: str = "app.experiments.perturbation:run_trial"


@dataclass
class Combo:
    object: str
    fingertip: str
    task_path: str
    empty_g: float
    search: MassSearch
    full_g: float | None = None
    """The object's full mass when that, not --max-g, caps the search."""
    filling: str = "weight"
    """What the operator adds to raise the mass."""
    verdicts: dict[float, tuple[int, int]] = field(default_factory=dict)
    """mass → (not held, repetitions run) of each settled mass."""


@dataclass
class PerturbationResult:
    combos: list[Combo]
    records: list[TrialRecord]
    partial: bool
    backend: str

    def results(self) -> list[tuple[Combo, SearchResult]]:
        return [(c, c.search.result()) for c in self.combos]


def run_trial(trial: Trial) -> TrialRecord:
    """One grasp-lift-shake run at ``trial.level`` grams (the worker's job): the task's steps up to
    its last shake (or, without one, its last step holding the object), judged on its holding steps."""
    from app.runner import RunOptions, run_task

    overrides = dict(trial.overrides)
    overrides.update({"task.mass_g": trial.level, "task.seed": trial.seed, "task.fingertip": trial.fingertip})
    loaded = load_task(trial.task_path, overrides=overrides)
    plan = plan_task(loaded.document)
    options = RunOptions(end_after_phase=None if trial.param("full_task", False) else plan.perturbed_until())
    result = run_task(loaded, options=options)
    return TrialRecord(
        experiment=trial.experiment, object=trial.object, fingertip=trial.fingertip, level=trial.level,
        rep=trial.rep, seed=trial.seed, outcome=result.outcome.value, max_slip_mm=result.max_slip_mm,
        reason=result.reason, sim_time_s=result.sim_time_s, wall_time_s=result.wall_time_s,
        extra={"ticks": result.ticks, "pre_grasp": result.pre_grasp,
               # False when the grasp never registered: the object was never held, so it never slipped.
               "lifted": any(p["name"] in plan.holding for p in result.phases)},
    )


def shake_overrides(loaded: LoadedTask, scale: float, oscillations: int | None) -> dict[str, Any]:
    """Task overrides for a scaled shake and/or a different oscillation count: of every shake profile
    the task's shake steps use (task.shake, a key of shakes, or one written into the step)."""
    if scale <= 0:
        raise ValueError("--shake-scale must be positive")
    if scale == 1.0 and oscillations is None:
        return {}
    used = {s.profile_loc: s.profile for s in plan_task(loaded.document).steps()
            if s.profile is not None and s.profile_loc is not None}
    if not used:
        raise ValueError(f"{loaded.path}: --shake-scale and --oscillations change a shake, and this task's "
                         "steps have none")
    out: dict[str, Any] = {}
    for loc, shake in used.items():
        at = ".".join(map(str, loc))
        if scale != 1.0:
            out[f"{at}.amplitude_deg"] = shake.amplitude_deg * scale
            out[f"{at}.speed_start_rad_s"] = shake.speed_start_rad_s * scale
            out[f"{at}.speed_peak_rad_s"] = shake.speed_peak_rad_s * scale
        if oscillations is not None:
            out[f"{at}.oscillations"] = [
                {"axis": o.axis.value, "joint": o.joint, "count": oscillations} for o in shake.oscillations]
    return out


def _prepare(config: PerturbationConfig) -> tuple[list[Combo], dict[str, dict[str, Any]], str]:
    """Load every task once (bad input fails here, before any trial) and build the searches."""
    combos: list[Combo] = []
    overrides_of: dict[str, dict[str, Any]] = {}
    backends: set[str] = set()
    for path in config.tasks:
        base = load_task(path, overrides=config.overrides)
        overrides = {**config.overrides, **shake_overrides(base, config.shake_scale, config.oscillations)}
        if config.known_pre_grasp and base.document.task.pre_grasp == "auto":
            overrides["task.pre_grasp"] = base.document.pre_grasp_for(base.document.object.shape_class)
        loaded = load_task(path, overrides=overrides)  # validates the scaled shake too
        doc = loaded.document
        backends.add(doc.task.backend.value)
        overrides_of[str(path)] = overrides
        for tip in config.fingertips:
            if any((c.object, c.fingertip) == (doc.task.object, tip) for c in combos):
                raise ValueError(f"{path}: the {doc.task.object} with {tip} is already in this sweep")
            load_task(path, overrides={**overrides, "task.fingertip": tip})  # the fingertip profile exists
            # The study added sugar (water) until the object slipped: a full object is as heavy as it gets.
            full_g = doc.full_mass_g(doc.task.object)
            ceiling_g = config.max_g if full_g is None else min(config.max_g, full_g)
            search = MassSearch(doc.object.empty_mass_g, config.step_g, max(ceiling_g, doc.object.empty_mass_g),
                                coarse_steps=config.coarse_steps,
                                linear=config.linear or doc.task.backend.value == "hardware")
            filling = doc.object.filling
            combos.append(Combo(doc.task.object, tip, str(path), doc.object.empty_mass_g, search,
                                full_g=full_g if full_g is not None and full_g <= config.max_g else None,
                                filling=filling.substance if filling is not None else "weight"))
    if len(backends) > 1:
        raise ValueError(f"the tasks mix backends {sorted(backends)}; run one backend at a time")
    return combos, overrides_of, backends.pop() if backends else "sim"


def _trials_for(config: PerturbationConfig, combo: Combo, mass_g: float, overrides: dict[str, Any]) -> list[Trial]:
    frozen = tuple(sorted(overrides.items()))
    params = (("full_task", config.full_task),)
    return [Trial("perturbation", combo.task_path, combo.object, combo.fingertip, mass_g, rep,
                  trial_seed(config.base_seed, combo.object, combo.fingertip, mass_g, rep), frozen, params)
            for rep in range(config.reps)]


def run_perturbation(config: PerturbationConfig, *, progress: bool = True,
                     input_fn: Callable[[str], str] = input) -> PerturbationResult:
    """Run every object × fingertip search; Ctrl-C returns what was measured (partial).

    A mass's repetitions are queued in order; once the first n of them settle
    the verdict (``search.decided``) the rest are cancelled (unless
    ``all_reps``) and only those n trials are its record, whatever else
    finished meanwhile — so the results do not depend on the worker count.
    """
    if config.reps < 1:
        raise ValueError("--reps must be at least 1")
    combos, overrides_of, backend = _prepare(config)
    if backend == "hardware":
        return _run_on_hardware(config, combos, overrides_of, input_fn)
    records: list[TrialRecord] = []
    buckets: dict[tuple[int, float], dict[int, TrialRecord]] = {}
    partial = False
    estimate = sum(c.search.estimate_remaining() for c in combos) * config.reps
    index_of = {(c.object, c.fingertip): i for i, c in enumerate(combos)}
    with TrialProgress("perturbation", estimate, enabled=progress) as bar, \
            TrialExecutor(config.trial_fn, config.workers, config.executor) as pool:
        try:
            for combo in combos:
                pool.submit(_trials_for(config, combo, combo.search.request(), overrides_of[combo.task_path]))
            while pool.outstanding:
                record = pool.next_done()
                bar.advance()
                i = index_of[(record.object, record.fingertip)]
                combo = combos[i]
                if record.level in combo.verdicts or combo.search.request() != record.level:
                    continue  # finished after its mass was settled: not part of the verdict
                bucket = buckets.setdefault((i, record.level), {})
                bucket[record.rep] = record
                verdict = _settle(bucket, config)
                if verdict is None:
                    continue
                used, not_held, failed = verdict
                records.extend(bucket[rep] for rep in range(used))
                del buckets[(i, record.level)]
                combo.verdicts[record.level] = (not_held, used)
                pool.cancel(lambda t, c=combo, m=record.level: (t.object, t.fingertip, t.level) ==
                            (c.object, c.fingertip, m))
                combo.search.feed(record.level, failed)
                nxt = combo.search.request()
                if nxt is not None:
                    pool.submit(_trials_for(config, combo, nxt, overrides_of[combo.task_path]))
                left = sum(c.search.estimate_remaining() for c in combos) * config.reps * 0.7
                bar.set_total(bar.done + max(pool.outstanding, int(left)))
        except TrialInterrupted:
            partial = True
            for bucket in buckets.values():  # unsettled masses: keep what was measured
                records.extend(bucket[rep] for rep in sorted(bucket))
    return PerturbationResult(combos, records, partial, backend)


def _settle(bucket: dict[int, TrialRecord], config: PerturbationConfig) -> tuple[int, int, bool] | None:
    not_held = {rep: r.outcome in NOT_HELD for rep, r in bucket.items()}
    if config.all_reps:
        if len(not_held) < config.reps:
            return None
        n = sum(not_held.values())
        return config.reps, n, fails(n, config.reps)
    return decided(not_held, config.reps)


def _run_on_hardware(config: PerturbationConfig, combos: list[Combo], overrides_of: dict[str, dict[str, Any]],
                     input_fn: Callable[[str], str]) -> PerturbationResult:
    """The study's own protocol with an operator: a real object's mass changes
    only when someone adds to it, so every step asks for it (and waits)."""
    records: list[TrialRecord] = []
    partial = False
    # No live bar: it would redraw over the operator's prompts.
    with TrialProgress("perturbation (hardware)", len(combos) * config.reps, enabled=False) as bar, \
            TrialExecutor(config.trial_fn, 1) as pool:
        try:
            for combo in combos:
                input_fn(f"mount the {combo.fingertip} fingertips and put the empty {combo.object} "
                         f"({combo.empty_g:g} g) in the grasp region, press Enter")
                current = combo.empty_g
                while (mass := combo.search.request()) is not None:
                    if mass > current:
                        input_fn(f"add {mass - current:g} g of {combo.filling} "
                                 f"(total {mass:g} g), press Enter")
                        current = mass
                    bucket: dict[int, TrialRecord] = {}
                    verdict = None
                    for trial in _trials_for(config, combo, mass, overrides_of[combo.task_path]):
                        if trial.rep > 0:
                            input_fn(f"place the {combo.object} in the grasp region "
                                     f"(rep {trial.rep + 1}/{config.reps}), press Enter")
                        pool.submit([trial])
                        bucket[trial.rep] = record = pool.next_done()
                        records.append(record)
                        bar.advance()
                        verdict = _settle(bucket, config)
                        if verdict is not None:
                            break
                    assert verdict is not None
                    used, not_held, failed = verdict
                    combo.verdicts[mass] = (not_held, used)
                    combo.search.feed(mass, failed)
                    bar.set_total(bar.done + sum(c.search.estimate_remaining() for c in combos) * config.reps)
        except (TrialInterrupted, KeyboardInterrupt, EOFError):
            partial = True
    return PerturbationResult(combos, records, partial, "hardware")


# --- report -------------------------------------------------------------------


def summarise(result: PerturbationResult) -> dict[str, Any]:
    rows = []
    for combo, found in result.results():
        study = report.published(combo.fingertip)
        published = None if study is None else study.max_mass_g.get(combo.object)
        rows.append({
            "object": combo.object, "fingertip": combo.fingertip, "empty_g": combo.empty_g,
            "held_g": found.held_g, "first_fail_g": found.first_fail_g, "best_held_g": found.best_held_g,
            "reached_max": found.reached_max, "full_g": combo.full_g,
            "monotonic": found.monotonic, "violations": found.violations,
            "complete": found.complete, "published_g": published,
            "ratio": report.ratio(found.held_g, published),
            "description": found.describe(
                "the maximum tried" if combo.full_g is None
                else f"the object full of {combo.filling}"),
            "verdicts": [{"mass_g": m, "not_held": n, "reps": r, "failed": found.tested[m]}
                         for m, (n, r) in sorted(combo.verdicts.items())],
        })
    return {"results": rows, "trials": len(result.records), "backend": result.backend}


def write_outputs(out_dir: Path, result: PerturbationResult, settings: dict[str, Any]) -> dict[str, Any]:
    out_dir.mkdir(parents=True, exist_ok=True)
    data = summarise(result)
    report.write_trials_csv(out_dir / "trials.csv", result.records, "mass_g")
    table = report.markdown_table(
        ["object", "fingertip", "held (g)", "first fail (g)", "full (g)", "published (g)", "measured/published",
         "monotonic", "verdicts"],
        [[r["object"], r["fingertip"], _held(r), r["first_fail_g"], _full(r), r["published_g"], _ratio(r["ratio"]),
          r["monotonic"], len(r["verdicts"])] for r in data["results"]],
    )
    notes = [f"- {r['object']} / {r['fingertip']}: {r['description']}" for r in data["results"]]
    detail = []
    for r in data["results"]:
        cells = ", ".join(f"{v['mass_g']:g} g {v['not_held']}/{v['reps']}{' FAIL' if v['failed'] else ''}"
                          for v in r["verdicts"])
        detail.append(f"- {r['object']} / {r['fingertip']}: {cells or 'nothing tested'}")
    body = (
        "Heaviest mass held without slipping while shaken (a mass fails when the object is not held in at "
        "least half the repetitions; aborted runs count as not held). A mass's repetitions stop as soon as "
        "the verdict for all of them is settled (5 not held, or 6 held, of 10), so 'not held / reps' below "
        "counts the repetitions run. Masses go up to the object filled to capacity with its filling "
        "(`filling` in objects.yaml: the heaviest the study's sugar or water could make it); '(full)' "
        "marks an object held even then.\n\n"
        f"{table}\n\n## Per object and fingertip\n\n" + "\n".join(notes)
        + "\n\n## Masses tested (not held / reps)\n\n" + "\n".join(detail)
        + "\n\n![held mass](perturbation.png)\n"
    )
    report.write_summary(out_dir, experiment="perturbation", partial=result.partial, markdown_body=body,
                         data=data, settings=settings)
    plot(out_dir / "perturbation.png", data["results"])
    return data


def _held(row: dict[str, Any]) -> Any:
    if row["held_g"] is not None and row["reached_max"] and row["full_g"] is not None:
        return f"{row['held_g']:g} (full)"
    return row["held_g"]


def _full(row: dict[str, Any]) -> str:
    return "-" if row["full_g"] is None else f"{row['full_g']:.0f}"


def _ratio(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def plot(path: Path, rows: list[dict[str, Any]]) -> None:
    """Grouped bars: measured held mass per object and fingertip, published values as outlined bars."""
    plt = report.pyplot()
    objects = list(dict.fromkeys(r["object"] for r in rows))
    tips = list(dict.fromkeys(r["fingertip"] for r in rows))
    width = 0.8 / max(len(tips), 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.6 * len(objects)), 4.0))
    published_labelled = False
    for j, tip in enumerate(tips):
        colour = report.fingertip_colour(tip)
        for i, obj in enumerate(objects):
            row = next((r for r in rows if r["object"] == obj and r["fingertip"] == tip), None)
            if row is None:
                continue
            x = i + (j - (len(tips) - 1) / 2) * width
            held = row["held_g"] or 0.0
            ax.bar(x, held, width * 0.9, color=colour, label=f"{tip} measured" if i == 0 else None)
            if row["published_g"] is not None:
                ax.bar(x, row["published_g"], width * 0.9, fill=False, edgecolor="black", linestyle="--",
                       label=None if published_labelled else "published")
                published_labelled = True
            if row["reached_max"]:
                ax.annotate("full" if row["full_g"] is not None else "≥", (x, held), ha="center", va="bottom",
                            fontsize="small")
            elif row["held_g"] is None and row["complete"]:
                ax.annotate("empty\nfails", (x, 0.0), ha="center", va="bottom", fontsize="small")
    ax.set_xticks(range(len(objects)), objects)
    top = max([r["held_g"] or 0.0 for r in rows] + [r["published_g"] or 0.0 for r in rows])
    report.finish_figure(fig, ax, path, title="Perturbation test", ylabel="heaviest mass held while shaken (g)",
                         top=top, legend={"loc": "upper right", "ncol": 3})
