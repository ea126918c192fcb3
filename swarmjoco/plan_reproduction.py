"""The reproduction of a plan's groups: every run's champion, the paper's Fig. 4 and Fig. 6 of
them all, and the full sec. 8 set for the best one (docs/results.md).

`swarmjoco reproduce PLAN.toml --out DIR` (or `python scripts/reproduce.py PLAN.toml --out
DIR`) reads the plan (a study's or the campaign's, swarmjoco.plan) and writes:

    curves/            compare of every run that has started: fig4.png (the paper's Fig. 4:
                       best fitness per generation), compare.png, compare.md, compare.json
    NAME/gen-GGGGG/    one group: genotype.json, the run's champion of generation GGGGG copied
                       when first met (a run's champion.json moves on as the run goes on; the
                       copy keeps what the outputs beside it were made from), and its
                       reproduction (swarmjoco.reproduction): the postevaluation for every
                       group, every chosen step (--steps) for the best group
    fig6/              postevaluate --combine of each run's group: Fig. 6 and Table 1 (n. k is
                       the plan's k-th run with a champion)
    best.json          each run's group, every group met and the best group, with their
                       postevaluated success

A run's group is the best postevaluated of the groups it has had (its folders NAME/gen-*/, its
current champion, and the best of the champions its campaign postevaluated and kept beside the
run, swarmjoco.plan, frozen here when first met): a champion validated higher than
the one before it can still do worse in the full postevaluation, and the better group is not
dropped for it. Best means the highest success in the worse environment, then in the better
one; between runs a tie goes to the plan's first run, within a run to its latest group (the one
its validation ranked highest).

A run with no champion yet (not started, or not validated) is left out and said so. Every step
is resumable and skipped when done, as in a group's reproduction; curves and fig6, summaries of
the runs' logs and of the groups' postevaluations, are redone when those have changed (a run
went on, a new champion), and a group's step made with other settings is refused before any
work. When a run's champion changes, its new group gets its own folder and the old one is kept.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from swarmjoco import jobs, reproduction
from swarmjoco.errors import parts
from swarmjoco.evolution.params import EvolutionError
from swarmjoco.evolution.run import POSTEVALUATIONS, log_file
from swarmjoco.evolution.validation import generation_files, report_success
from swarmjoco.io import atomic_write_bytes, atomic_write_text
from swarmjoco.plan import KEPT_GENOTYPE, PlannedRun, read_plan

BEST_FILE = "best.json"


@dataclass(frozen=True)
class Group:
    """A run's champion of one generation, and the folder of its reproduction."""

    run: str
    generation: int
    folder: Path
    champion: bytes  # the champion file's bytes when it was read

    @property
    def genotype(self) -> Path:
        return self.folder / "genotype.json"

    @property
    def label(self) -> str:
        return f"{self.run} gen {self.generation}"

    @property
    def postevaluation(self) -> Path:
        return self.folder / "postevaluation"


def read_champion(run: PlannedRun, out: Path) -> Group | None:
    """The run's champion as a group (None if it has none): its file read once, so the group's
    generation and bytes agree even while the run replaces the file."""
    path = run.run_dir / "champion.json"
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    try:
        meta = json.loads(data)
        generation = int(meta["generation"])
    except (ValueError, KeyError, TypeError):
        raise reproduction.ReproductionError(
            f"{path}: not a champion file (no generation)"
        ) from None
    return Group(run.name, generation, out / run.name / f"gen-{generation:05d}", data)


def fingerprint_of(data: bytes, path: Path) -> str | None:
    """The fingerprint of the run a champion file comes from (None in a file without one)."""
    try:
        return json.loads(data).get("fingerprint")
    except (ValueError, AttributeError):
        raise reproduction.ReproductionError(f"{path}: not a champion file") from None


def same_run(champion: Group, data: bytes, path: Path) -> bytes:
    """`data` (the bytes of `path`), checked to come from the champion's run: a file of another
    run (another fingerprint: the plan's run was changed and restarted) is refused, not mixed
    in."""
    own, theirs = fingerprint_of(champion.champion, champion.folder), fingerprint_of(data, path)
    if theirs != own:
        raise reproduction.ReproductionError(
            f"{path.parent}: a group of another run (fingerprint {theirs}, the run's champion "
            f"{own}); move it away"
        )
    return data


def kept_groups(champion: Group) -> list[Group]:
    """The groups of the champion's run met before it, in generation order: the folders
    NAME/gen-GGGGG/ beside its own that hold a genotype.json (their bytes, frozen when the group
    was first met)."""
    return [
        Group(champion.run, gen, path.parent, same_run(champion, path.read_bytes(), path))
        for gen, path in generation_files(champion.folder.parent, "genotype.json")
        if path.parent != champion.folder
    ]


def campaign_best(run: PlannedRun, champion: Group) -> Group | None:
    """The best of the run's champions the campaign postevaluated and kept
    (NAME/postevaluation/gen-GGGGG/genotype.json beside the run, swarmjoco.plan), by
    that postevaluation, as a group of this reproduction; None if it kept none. A run's
    champion.json moves on, so a group the campaign found between two reproductions is met
    here."""
    best = None
    for gen, kept in generation_files(run.directory / POSTEVALUATIONS, KEPT_GENOTYPE):
        report = kept.parent / "postevaluation.json"
        if not report.is_file():
            continue
        data = same_run(champion, kept.read_bytes(), kept)
        key = rank(report_success(report))
        if best is None or key > best[0]:
            best = (key, Group(champion.run, gen, champion.folder.parent / kept.parent.name, data))
    return None if best is None else best[1]


def freeze(group: Group) -> None:
    """Write the group's genotype.json (the champion's bytes), once; a copy that differs from
    the champion of its generation is refused, not replaced."""
    if group.genotype.exists():
        if group.genotype.read_bytes() != group.champion:
            raise reproduction.ReproductionError(
                f"{group.genotype} is not the {group.label} champion of its run; move it away"
            )
        return
    atomic_write_bytes(group.genotype, group.champion)


def group_reproduction(group: Group, base: reproduction.Reproduction) -> reproduction.Reproduction:
    """The group's reproduction (of its frozen genotype.json), with the sizes and levels of
    `base`."""
    meta = reproduction.read_genotype(group.genotype)
    return replace(
        base, genotype=group.genotype, out=group.folder, label=group.label,
        world=reproduction.world_values(meta),
    )  # fmt: skip


def success(group: Group) -> dict[str, float]:
    """The group's postevaluated success per environment."""
    return report_success(group.postevaluation / "postevaluation.json")


def rank(rates: dict[str, float]) -> tuple[float, float]:
    """Higher is better: success in the worse environment, then in the better one."""
    return (min(rates.values()), max(rates.values()))


def best_group(groups: Sequence[Group]) -> Group:
    """The group with the highest success in its worse environment, then in its better one
    (the first of the plan's order on a tie)."""
    return max(groups, key=lambda g: rank(success(g)))  # max keeps the first of equal keys


def run_group(groups: Sequence[Group]) -> Group:
    """The run's group: the best of the groups it has had (in generation order), the latest on
    a tie."""
    return best_group(list(reversed(groups)))


@contextlib.contextmanager
def named(group: Group):
    """A group's error says which group (its folder) it is about."""
    try:
        yield
    except reproduction.ReproductionError as exc:
        raise reproduction.ReproductionError(f"{group.folder}: ", *parts(exc)) from None


def step_named(s: reproduction.Reproduction, name: str) -> reproduction.Step:
    return next(st for st in reproduction.steps(s) if st.name == name)


def summary_step(name: str, job: jobs.Job) -> reproduction.Step:
    return reproduction.Step(name, lambda: [job], derived=True)


def run_plan_reproduction(
    plan: str | Path,
    out: str | Path,
    base: reproduction.Reproduction,
    chosen: Sequence[str],
    force: bool = False,
    echo=print,
) -> dict:
    """Reproduce the plan's groups into `out` (see the module's docstring); `base` gives the
    sizes, `chosen` the best group's steps; `force` redoes the chosen steps (the groups'
    postevaluations only if postevaluate is one). Returns {"groups": [...], "best": label}. Raises
    ReproductionError (one line) for a bad plan or a step that fails or is refused."""
    out = Path(out)
    try:
        runs = read_plan(plan)
    except EvolutionError as exc:
        raise reproduction.ReproductionError(*parts(exc)) from None
    current, history = [], {}  # each run's champion now; every group of each run
    for run in runs:
        g = read_champion(run, out)
        if g is None:
            echo(f"{run.name}: no champion yet, left out")
            continue
        current.append(g)
        known = [*kept_groups(g), g]
        found = campaign_best(run, g)
        if found is not None and found.generation not in {k.generation for k in known}:
            known.append(found)  # met here for the first time: frozen below with the new
        history[run.name] = sorted(known, key=lambda k: k.generation)
    if not current:
        raise reproduction.ReproductionError(
            f"{plan}: no run has a champion yet; nothing to reproduce"
        )
    groups = [g for run_groups in history.values() for g in run_groups]
    started = [str(r.run_dir) for r in runs if log_file(r.run_dir) is not None]
    new = [g for g in groups if not g.genotype.exists()]  # a champion not met before
    for g in current:
        if g not in new:
            freeze(g)  # checks the copy kept there against its run's champion
    repros = {g: group_reproduction(g, base) for g in groups if g not in new}
    redo_groups = force and "postevaluate" in chosen  # --force redoes the chosen steps only
    # refused before any work and before any new folder: a group's outputs made with other
    # settings (the best group's other steps too, where every postevaluation is there to tell
    # which group it is; a new group has none yet)
    for g, s in repros.items():
        with named(g):
            reproduction.check_settings(s, ("postevaluate",), redo_groups)
    if not new and all(
        reproduction.step_done(step_named(s, "postevaluate")) for s in repros.values()
    ):
        best = best_group([run_group(h) for h in history.values()])
        with named(best):
            reproduction.check_settings(repros[best], chosen, force)
    for g in new:  # a new folder gets its genotype only: nothing made before is touched
        freeze(g)
        repros[g] = group_reproduction(g, base)
    out.mkdir(parents=True, exist_ok=True)
    summaries = [summary_step("curves", jobs.Compare(tuple(started), str(out / "curves")))]
    reproduction.run_step_list(out, summaries, ["curves"], force, echo)
    for g in groups:
        with named(g):
            say = lambda m, g=g: echo(f"{g.label}: {m}")  # noqa: E731
            reproduction.run_steps(repros[g], ["postevaluate"], redo_groups, say)
    chosen_groups = {name: run_group(h) for name, h in history.items()}
    for g in current:
        kept = chosen_groups[g.run]
        if kept != g:
            echo(f"{g.run}: its group is {kept.label}, postevaluated above {g.label}")
    folders = tuple(str(g.postevaluation) for g in chosen_groups.values())
    combine = summary_step("fig6", jobs.Combine(folders, str(out / "fig6")))
    reproduction.run_step_list(out, [combine], ["fig6"], force, echo)
    best = best_group(list(chosen_groups.values()))
    rest = [s for s in chosen if s != "postevaluate"]
    if rest:
        with named(best):
            reproduction.run_steps(
                repros[best], rest, force, lambda m: echo(f"{best.label} (best): {m}")
            )
    result = {
        "best": best.label,
        "folder": str(best.folder),
        "rule": "the highest postevaluated success in the worse environment, then the better; "
        "a run's group is the best it has had",
        "runs": {
            g.run: {"group": chosen_groups[g.run].label, "champion": g.label} for g in current
        },
        "groups": [
            {
                "label": g.label,
                "folder": str(g.folder),
                "success": success(g),
                "runs_group": chosen_groups[g.run] == g,
            }
            for g in groups
        ],
    }
    atomic_write_text(out / BEST_FILE, json.dumps(result, indent=1) + "\n")
    rates = ", ".join(f"Env. {e} {100 * v:.1f}%" for e, v in success(best).items())
    echo(f"best group: {best.label} ({rates}); wrote {out / BEST_FILE}")
    return result
