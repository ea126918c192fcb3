"""A search recipe: stages of evolution and the rules that move a run from one to the next.

A recipe is data, a TOML file (docs/search.md, Search recipes; the package ships
`swarmjoco/recipes/goal.toml`, named `goal` on the command line):

    [recipe]
    cpu_hours = 12.0          # the whole search's budget (nominal CPU-h; --cpu-hours)
    goal = 0.9                # the reported bar: the held-apart postevaluation, both envs
    selection_seed = 0        # postevaluation seed of the champions' selection and the rules
    held_apart_seed = 1       # postevaluation seed of the reported figure only
    postevaluate_at = 0.8     # validated success (both envs) that calls for a postevaluation
                              # of the champion with the selection seed (0: every champion)

    [[stage]]
    name = "explore"
    start = "random"          # or "previous": the previous stage's champion
    cpu_hours = 5.0           # the stage's budget per attempt
    on_budget = "restart"     # what a spent budget does: next, restart or goal
    rules = [{when = "validated >= 0.6", then = "next"},
             {when = "stalled >= 2", then = "restart"}]
    [stage.evolve]            # any key of an `evolve --config` file, [stage.evolve.task] too;
    algorithm = "ga"          # cmaes_sigma = "previous": the previous stage's last step size
    symmetry = "mirror"

    [release]                 # optional: after the goal, a search of all 84 genes from the
    cpu_hours = 2.0           # group, on its own budget
    [release.evolve]
    symmetry = "release"

A rule's `when` is `METRIC >= NUMBER` (or `>`); its metrics, all functions of the stage's
files (so a resumed run decides as an uninterrupted one):

- `validated`: the stage champion's validated success in its worse environment (0 before any);
- `postevaluated`: the highest worse-environment success of the stage's champions in their
  selection postevaluation (0 before any);
- `stalled`: nominal evaluation CPU-h since the stage's champion last reached a validated
  worse-environment success above all its earlier ones (since the stage's start before that);
- `spent`: the stage's nominal CPU-h (evaluation, validation and its postevaluations).

Actions: `next` (the next stage, from this stage's champion), `restart` (the first stage
again, from a new random start with a new seed: a new attempt), `goal` (the search is done:
the champion is the group to report). Costs are nominal CPU-seconds (NOMINAL_TRIAL_CYCLE_SECONDS
per simulated trial-cycle), the same on every machine and worker count, so that the rules,
and with them the run, are deterministic; measured CPU is reported beside them.
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from swarmjoco.errors import parts
from swarmjoco.evolution.params import (
    PARAM_KEYS,
    EvolutionError,
    build_settings,
    check_float,
    check_int,
)
from swarmjoco.runspec import POSTEVALUATION_REPEATS
from swarmjoco.task import POSTEVALUATION_CYCLES

METRICS = ("validated", "postevaluated", "stalled", "spent")
ACTIONS = ("next", "restart", "goal")
STARTS = ("random", "previous")
PREVIOUS = "previous"  # cmaes_sigma = "previous": the previous stage's last step size
# recipe-level keys and their defaults
RECIPE_DEFAULTS = {
    "description": "",
    "cpu_hours": 12.0,
    "goal": 0.9,
    "selection_seed": 0,
    "held_apart_seed": 1,
    "postevaluate_at": 0.8,
    "postevaluation_repeats": POSTEVALUATION_REPEATS,
    "postevaluation_cycles": POSTEVALUATION_CYCLES,
    "validation_interval": 150.0,
    "validation_repeats": 4,
    "validation_cycles": POSTEVALUATION_CYCLES,  # the validation plays postevaluation trials
}
STAGE_KEYS = ("name", "start", "cpu_hours", "on_budget", "rules", "evolve")
RELEASE_KEYS = ("cpu_hours", "evolve")
# evolve keys a stage may not set: the recipe sets them (seeds, starts, budgets, validation)
RECIPE_OWNED = (
    "seed", "runs", "generations", "cpu_seconds", "workers", "scheduler", "initial_genotype",
    "validation_interval", "validation_repeats", "validation_cycles",
)  # fmt: skip
PACKAGED = "swarmjoco.recipes"  # the recipes shipped with the package, by name
_RULE = re.compile(r"^\s*([a-z_]+)\s*(>=|>)\s*([0-9.eE+-]+)\s*$")


class RecipeError(EvolutionError):
    """A recipe that cannot run: named file, stage and key."""


@dataclass(frozen=True)
class Rule:
    metric: str
    op: str  # ">=" or ">"
    value: float
    then: str

    @property
    def text(self) -> str:
        return f"{self.metric} {self.op} {self.value:g} -> {self.then}"

    def holds(self, metrics: dict[str, float]) -> bool:
        v = metrics[self.metric]
        return v >= self.value if self.op == ">=" else v > self.value


@dataclass(frozen=True)
class Stage:
    name: str
    start: str  # STARTS
    cpu_hours: float  # the stage's nominal budget per attempt
    on_budget: str  # ACTIONS
    rules: tuple[Rule, ...]
    evolve: dict  # an evolve --config table (cmaes_sigma may be PREVIOUS)

    @property
    def sigma_from_previous(self) -> bool:
        return self.evolve.get("cmaes_sigma") == PREVIOUS


@dataclass(frozen=True)
class Recipe:
    name: str
    text: str  # the file's text, as read
    digest: str  # SHA-256 of the file's bytes: a run's recipe is this file and no other
    stages: tuple[Stage, ...]
    release: Stage | None
    description: str
    cpu_hours: float
    goal: float
    selection_seed: int
    held_apart_seed: int
    postevaluate_at: float
    postevaluation_repeats: int
    postevaluation_cycles: int
    validation_interval: float
    validation_repeats: int
    validation_cycles: int


def packaged_recipes() -> list[str]:
    """The names of the recipes shipped with the package."""
    folder = resources.files(PACKAGED)
    return sorted(
        p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml")
    )


def recipe_source(name_or_path: str) -> tuple[str, bytes]:
    """(name, bytes) of a recipe: a packaged recipe's name (`goal`) or a TOML file's path."""
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text or Path(text).exists():
        path = Path(text)
        try:
            return path.stem, path.read_bytes()
        except FileNotFoundError:
            raise RecipeError(f"{path}: no such recipe file") from None
        except OSError as exc:
            raise RecipeError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if text not in packaged_recipes():
        known = ", ".join(packaged_recipes())
        raise RecipeError(f"no recipe named {text!r}; the package has {known}, or give a file")
    return text, resources.files(PACKAGED).joinpath(f"{text}.toml").read_bytes()


def load_recipe(name_or_path: str) -> Recipe:
    """Read and check a recipe (every stage's settings as `evolve` checks them), before any
    work; a problem is one RecipeError line naming the file, the stage and the key."""
    name, data = recipe_source(name_or_path)
    return parse_recipe(name, data)


def parse_recipe(name: str, data: bytes) -> Recipe:
    where = f"recipe {name}"
    try:
        raw = tomllib.loads(data.decode())
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise RecipeError(f"{where}: not valid TOML ({exc})") from None
    unknown = sorted(set(raw) - {"recipe", "stage", "release"})
    if unknown:
        raise RecipeError(f"{where}: unknown table {unknown[0]!r}; a recipe has [recipe], "
                          "[[stage]] and [release]")  # fmt: skip
    head = raw.get("recipe", {})
    if not isinstance(head, dict):
        raise RecipeError(f"{where}: 'recipe' must be a table ([recipe])")
    unknown = sorted(set(head) - set(RECIPE_DEFAULTS))
    if unknown:
        raise RecipeError(
            f"{where}: [recipe]: unknown key {unknown[0]!r}; known: {', '.join(RECIPE_DEFAULTS)}"
        )
    h = {**RECIPE_DEFAULTS, **head}
    try:
        if not isinstance(h["description"], str):
            raise RecipeError("description must be text")
        check_float("cpu_hours", h["cpu_hours"], 0.0, open_low=True)
        check_float("goal", h["goal"], 0.0, 1.0, open_low=True)
        check_float("postevaluate_at", h["postevaluate_at"], 0.0, 1.0)  # 0: every champion
        check_int("selection_seed", h["selection_seed"], 0, 2**63 - 1)
        check_int("held_apart_seed", h["held_apart_seed"], 0, 2**63 - 1)
        if h["selection_seed"] == h["held_apart_seed"]:
            raise RecipeError(
                "held_apart_seed must differ from selection_seed (it plays no part in selection)"
            )
        check_int("postevaluation_repeats", h["postevaluation_repeats"], 1)
        check_int("postevaluation_cycles", h["postevaluation_cycles"], 1)
        check_float("validation_interval", h["validation_interval"], 0.0, open_low=True)
        check_int("validation_repeats", h["validation_repeats"], 1)
        check_int("validation_cycles", h["validation_cycles"], 1)
    except EvolutionError as exc:
        raise RecipeError(f"{where}: [recipe]: ", *parts(exc)) from None
    entries = raw.get("stage", [])
    if not isinstance(entries, list) or not entries:
        raise RecipeError(f"{where}: no [[stage]]; a recipe needs at least one")
    stages: list[Stage] = []
    for i, entry in enumerate(entries):
        stages.append(_stage(where, i, entry, stages, last=i == len(entries) - 1))
    names = [s.name for s in stages]
    if len(set(names)) != len(names):
        raise RecipeError(f"{where}: two stages share a name")
    if stages[0].start != "random":
        raise RecipeError(f"{where}: stage {stages[0].name!r}: the first stage starts at random")
    if not any(r.then == "goal" for s in stages for r in s.rules) and not any(
        s.on_budget == "goal" for s in stages
    ):
        raise RecipeError(f'{where}: no rule leads to the goal (then = "goal")')
    release = None
    if "release" in raw:
        release = _release(where, raw["release"], stages[-1])
    return Recipe(
        name=name,
        text=data.decode(),
        digest=hashlib.sha256(data).hexdigest(),
        stages=tuple(stages),
        release=release,
        description=h["description"],
        cpu_hours=float(h["cpu_hours"]),
        goal=float(h["goal"]),
        selection_seed=int(h["selection_seed"]),
        held_apart_seed=int(h["held_apart_seed"]),
        postevaluate_at=float(h["postevaluate_at"]),
        postevaluation_repeats=int(h["postevaluation_repeats"]),
        postevaluation_cycles=int(h["postevaluation_cycles"]),
        validation_interval=float(h["validation_interval"]),
        validation_repeats=int(h["validation_repeats"]),
        validation_cycles=int(h["validation_cycles"]),
    )


def _rule(where: str, entry) -> Rule:
    if not isinstance(entry, dict) or set(entry) != {"when", "then"}:
        raise RecipeError(f'{where}: a rule is {{when = "METRIC >= NUMBER", then = ACTION}}')
    m = _RULE.match(str(entry["when"]))
    if m is None:
        raise RecipeError(f"{where}: rule {entry['when']!r} is not METRIC >= NUMBER")
    metric, op, number = m.groups()
    if metric not in METRICS:
        raise RecipeError(
            f"{where}: rule {entry['when']!r} names no metric; metrics: {', '.join(METRICS)}"
        )
    try:
        value = float(number)
    except ValueError:
        raise RecipeError(f"{where}: rule {entry['when']!r}: {number!r} is not a number") from None
    if entry["then"] not in ACTIONS:
        raise RecipeError(
            f"{where}: rule {entry['when']!r}: then must be one of {', '.join(ACTIONS)}, "
            f"not {entry['then']!r}"
        )
    return Rule(metric, op, value, entry["then"])


def _evolve_table(where: str, table, previous: Stage | None) -> dict:
    """A stage's evolve settings, checked as `evolve --config` checks them."""
    if not isinstance(table, dict):
        raise RecipeError(f"{where}: 'evolve' must be a table ([stage.evolve])")
    owned = sorted(set(table) & set(RECIPE_OWNED))
    if owned:
        raise RecipeError(f"{where}: {owned[0]} is set by the recipe, not by a stage")
    unknown = sorted(set(table) - set(PARAM_KEYS) - {"task"})
    if unknown:
        raise RecipeError(
            f"{where}: unknown key {unknown[0]!r} in evolve; known: {', '.join(PARAM_KEYS)} "
            "and a [task] table"
        )
    check = {k: v for k, v in table.items() if k != "task"}
    if check.get("cmaes_sigma") == PREVIOUS:
        if previous is None or previous.evolve.get("algorithm") != "cmaes":
            raise RecipeError(
                f'{where}: cmaes_sigma = "previous" needs a previous stage of algorithm cmaes'
            )
        check["cmaes_sigma"] = 0.1  # any valid step: only the rest is checked here
    task = table.get("task", {})
    if not isinstance(task, dict):
        raise RecipeError(f"{where}: evolve.task must be a table")
    try:
        build_settings(None, {**check, **task, "generations": 1})
    except EvolutionError as exc:
        raise RecipeError(f"{where}: ", *parts(exc)) from None
    return dict(table)


def _budget(here: str, entry: dict) -> float:
    """A stage's cpu_hours, which it must have."""
    if "cpu_hours" not in entry:
        raise RecipeError(f"{here}: no budget (cpu_hours)")
    try:
        return check_float("cpu_hours", entry["cpu_hours"], 0.0, open_low=True)
    except EvolutionError as exc:
        raise RecipeError(f"{here}: ", *parts(exc)) from None


def _stage(where: str, i: int, entry, earlier: list[Stage], last: bool) -> Stage:
    if not isinstance(entry, dict):
        raise RecipeError(f"{where}: stage {i + 1} must be a table ([[stage]])")
    name = entry.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise RecipeError(f"{where}: stage {i + 1} needs a name (letters, digits, - and _)")
    here = f"{where}: stage {name!r}"
    unknown = sorted(set(entry) - set(STAGE_KEYS))
    if unknown:
        raise RecipeError(f"{here}: unknown key {unknown[0]!r}; known: {', '.join(STAGE_KEYS)}")
    hours = _budget(here, entry)
    start = entry.get("start", "random" if i == 0 else "previous")
    if start not in STARTS:
        raise RecipeError(f"{here}: start must be one of {', '.join(STARTS)}, not {start!r}")
    on_budget = entry.get("on_budget", "restart")
    if on_budget not in ACTIONS:
        raise RecipeError(
            f"{here}: on_budget must be one of {', '.join(ACTIONS)}, not {on_budget!r}"
        )
    rules_raw = entry.get("rules", [])
    if not isinstance(rules_raw, list):
        raise RecipeError(f"{here}: rules must be a list of {{when, then}} tables")
    rules = tuple(_rule(here, r) for r in rules_raw)
    if last and (on_budget == "next" or any(r.then == "next" for r in rules)):
        raise RecipeError(f"{here}: the last stage has no next stage")
    evolve = _evolve_table(here, entry.get("evolve", {}), earlier[-1] if earlier else None)
    return Stage(name, start, hours, on_budget, rules, evolve)


def _release(where: str, entry, last: Stage) -> Stage:
    here = f"{where}: [release]"
    if not isinstance(entry, dict):
        raise RecipeError(f"{here} must be a table")
    unknown = sorted(set(entry) - set(RELEASE_KEYS))
    if unknown:
        raise RecipeError(f"{here}: unknown key {unknown[0]!r}; known: {', '.join(RELEASE_KEYS)}")
    hours = _budget(here, entry)
    evolve = _evolve_table(here, entry.get("evolve", {}), last)
    return Stage("release", "previous", hours, "goal", (), evolve)
