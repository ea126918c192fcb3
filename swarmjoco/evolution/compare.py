"""Several runs side by side against evaluation CPU-hours: `swarmjoco compare`.

For every run folder (or every run-XX of an evolve --out folder) it reads evolution.jsonl and the
checkpoint's identity, then draws validated success and best fitness against the run's
cumulative evaluation CPU-hours (a line per run, the median per setting), the best fitness per
generation of every run like the paper's Fig. 4 (fig4.png), and writes compare.md: per
setting, the CPU-hours at which a run's champion first reached a validated 50%, 80% and 90% in
both environments, and every run's final champion.

A run's setting is its algorithm and whatever differs from that algorithm's defaults and the
paper's evolution task, e.g. "cmaes (noise=false)": runs of one setting (seeds) share a median;
a diagnostic arm never joins the median of the default setting.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from swarmjoco.errors import Param
from swarmjoco.evolution.checkpoint import read_meta
from swarmjoco.evolution.params import EvolutionError, EvolutionParams, genotype_digest
from swarmjoco.evolution.plots import plot_runs
from swarmjoco.evolution.run import CHECKPOINT, LOG, log_file, read_log, validation_points
from swarmjoco.figures import legend_entry, save_png
from swarmjoco.geometry import ENVS
from swarmjoco.io import atomic_write_text
from swarmjoco.task import EVOLUTION

THRESHOLDS = (0.5, 0.8, 0.9)
RECIPE_EVENTS = "recipe.jsonl"  # a recipe run's folder (swarmjoco.evolution.recipe_run)
ALGORITHM_COLOURS = {
    "recipe": "#ff7f0e",
    "ga": "#555555",
    "cmaes": "#1f77b4",
    "openai-es": "#d62728",
    "cma-mae": "#2ca02c",
    "nsga2": "#9467bd",
}
RECENT = 20  # generations over which compare.md averages the best groups' descriptors
SMOOTH = 10  # generations in the running mean of the best-fitness panel


@dataclass
class RunSeries:
    label: str
    algorithm: str
    directory: Path
    setting: str  # setting_of(identity): the algorithm and what differs from its defaults
    cpu_hours: np.ndarray  # cumulative evaluation CPU-hours after each generation
    best: np.ndarray  # best-of-generation fitness (cm)
    points: list = field(default_factory=list)  # validations (run.validation_points)
    behaviour: dict = field(default_factory=dict)  # recent_behaviour(log)

    @property
    def generations(self) -> int:
        return len(self.best)

    def champion_worse(self) -> tuple[np.ndarray, np.ndarray]:
        """(CPU-hours, the champion's validated success in its worse environment) per validation."""
        h = np.array([p["cpu_seconds"] / 3600.0 for p in self.points])
        w = np.array([min(p["champion"]["success"].values()) for p in self.points])
        return h, w

    def hours_to(self, threshold: float) -> float | None:
        for p in self.points:
            if min(p["champion"]["success"].values()) >= threshold:
                return p["cpu_seconds"] / 3600.0
        return None

    @property
    def final_champion(self) -> dict | None:
        return self.points[-1]["champion"] if self.points else None


def run_folders(paths: list[str | Path]) -> list[Path]:
    """Each path is a run folder (with evolution.jsonl, or a finished run's evolution.jsonl.gz),
    a folder of run-XX run folders, or a recipe run's folder (with recipe.jsonl: its stages as
    one lineage)."""
    out = []
    for p in map(Path, paths):
        if not p.exists():
            raise EvolutionError(f"{p}: no such folder")
        if not p.is_dir():
            raise EvolutionError(f"{p}: not a folder (give a run folder or an evolve --out folder)")
        if log_file(p) is not None or (p / RECIPE_EVENTS).exists():
            out.append(p)
            continue
        subs = sorted(d for d in p.glob("run-*") if log_file(d) is not None)
        if not subs:
            raise EvolutionError(f"{p}: no {LOG} here nor in a run-XX folder inside")
        out += subs
    return out


def load_recipe_run(directory: Path) -> RunSeries:
    """A recipe run (swarmjoco.evolution.recipe_run) as one run: its stages end to end on the
    run's nominal CPU-hours (validation and postevaluations included, as the recipe counts
    them), the champion of each validation the stage's, the best fitness of each generation the
    stage's own (stages of other trial lengths are on other scales)."""
    from swarmjoco.evolution.recipe_report import nominal_hours, stage_points

    events = []
    for line in (directory / RECIPE_EVENTS).read_bytes().split(b"\n")[:-1]:
        try:
            events.append(json.loads(line))
        except ValueError:
            raise EvolutionError(f"{directory / RECIPE_EVENTS}: a damaged line") from None
    if not events or events[0].get("event") != "run":
        raise EvolutionError(f"{directory}: not a recipe run's events")
    ends = {e["folder"]: e for e in events if e.get("event") == "end"}
    hours, best, points, last = [], [], [], None
    for e in events:
        if e.get("event") != "stage" or int(e["stage"]) >= _search_stages(events):
            continue  # the release is after the goal: not the search's cost
        folder = directory / e["folder"]
        if log_file(folder / "run-00") is None:
            continue
        log = read_log(folder / "run-00" / LOG)
        end = ends.get(e["folder"]) or {"folder": e["folder"], "generations": len(log)}
        log = log[: int(end["generations"])]
        x0 = float(e["cpu_before"])
        for p in stage_points(directory, end, x0)["points"]:
            success = {"L": p["L"], "R": p["R"]}
            points.append(
                {"generation": p["generation"], "cpu_seconds": 3600.0 * p["x"],
                 "champion": {"generation": p["generation"], "success": success}}
            )  # fmt: skip
        for rec in log:
            hours.append(x0 + nominal_hours(rec["trial_cycles"]))
            best.append(rec["best"])
        last = e
    return RunSeries(
        label=directory.name,
        algorithm="recipe",
        directory=directory,
        setting=f"recipe {events[0].get('recipe')} ({str(events[0].get('digest'))[:8]})",
        cpu_hours=np.array(hours),
        best=np.array(best),
        points=points,
        behaviour={"generations": 0, "stage": None if last is None else last["folder"]},
    )


def _search_stages(events: list[dict]) -> int:
    """The number of the recipe's search stages (the release's index), from its stage events:
    the release is the one stage whose start comes after a goal."""
    goal = next((i for i, e in enumerate(events) if e.get("then") == "goal"), None)
    later = [e for e in events[goal + 1 :] if e.get("event") == "stage"] if goal is not None else []
    return int(later[0]["stage"]) if later else 10**6


def load_run(directory: Path) -> RunSeries:
    if (directory / RECIPE_EVENTS).exists():
        return load_recipe_run(directory)
    ckpt = directory / CHECKPOINT
    if not ckpt.exists():
        raise EvolutionError(f"{directory}: no {CHECKPOINT}, so its algorithm is unknown")
    identity = read_meta(ckpt)["identity"]
    try:
        log = read_log(directory / LOG)
    except (OSError, ValueError) as exc:
        raise EvolutionError(f"{directory / LOG}: unreadable ({exc})") from None
    # an evolve --out folder of one run is named after the folder; of several, every run is
    # folder/run-XX (run-00 too), so that the labels of one folder read alike
    label = directory.name
    if directory.name.startswith("run-"):
        runs_there = [d for d in directory.parent.glob("run-*") if log_file(d) is not None]
        label = directory.parent.name
        if len(runs_there) > 1:
            label += f"/{directory.name}"
    return RunSeries(
        label=label,
        algorithm=str(identity["algorithm"]),
        directory=directory,
        setting=setting_of(identity),
        cpu_hours=np.array([d["cpu_seconds"] for d in log]) / 3600.0,
        best=np.array([d["best"] for d in log]),
        points=validation_points(log),
        behaviour=recent_behaviour(log),
    )


# a run's identity keys that do not make another setting: its seed and bookkeeping
NOT_SETTING = ("checkpoint_version", "seed", "pycma", "ribs", "task")


def recent_behaviour(log: list[dict], n: int = RECENT) -> dict:
    """The best groups' descriptors averaged over the last n generations that logged them, and
    the archive (cma-mae) or front (nsga2) fields of the last generation."""
    recent = [d["best_descriptors"] for d in log[-n:] if "best_descriptors" in d]
    out: dict = {"generations": len(recent)}
    if recent:
        out["turn_contingency"] = float(np.mean([b["turn_contingency"] for b in recent]))
        out["cohesive_share"] = float(np.mean([b["cohesive_share"] for b in recent]))
        eta = [d["best_eta_emitted"] for d in log[-n:] if "best_descriptors" in d]
        for kind in ("IR", "AL"):
            values = [e[kind] for e in eta if e.get(kind) is not None]
            out[f"eta_{kind}"] = float(np.mean(values)) if values else None
    last = log[-1] if log else {}
    for key in ("archive_elites", "archive_best", "front_size", "front_best_worse_env"):
        if key in last:
            out[key] = last[key]
    return out


# one per setting of an algorithm (dash patterns: on, off lengths in points)
LINESTYLES = ("-", "--", ":", "-.", (0, (8, 2, 1, 2, 1, 2)), (0, (1, 4)), (0, (12, 3)),
              (0, (3, 1, 1, 1, 1, 1, 1, 1)))  # fmt: skip


def _value(v) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


def setting_of(identity: dict) -> str:
    """The run's algorithm and, in brackets, what differs from that algorithm's defaults and
    from the paper's evolution task: "cmaes", "cmaes (noise=false)", "ga (cycles=1500)"."""
    algo = str(identity["algorithm"])
    default = EvolutionParams(algorithm=algo).identity(0)
    diffs = [
        f"{k}={genotype_digest(v) if k == 'initial_genotype' else _value(v)}"
        for k, v in identity.items()
        if k not in NOT_SETTING and v != default.get(k)  # keys absent by default too
    ]
    paper = EVOLUTION.to_dict()
    diffs += [f"{k}={_value(v)}" for k, v in identity.get("task", {}).items() if paper.get(k) != v]
    return f"{algo} ({', '.join(diffs)})" if diffs else algo


def settings(runs: list[RunSeries]) -> list[str]:
    """The runs' settings, by algorithm, each algorithm's default first."""
    keys = {(r.algorithm, r.setting != r.algorithm, r.setting) for r in runs}
    return [setting for _, _, setting in sorted(keys)]


def setting_styles(runs: list[RunSeries]) -> dict[str, tuple[str, str]]:
    """(colour, line style) per setting: the algorithm's colour, a style per setting of it."""
    algorithm = {r.setting: r.algorithm for r in runs}
    out, seen = {}, {}
    for setting in settings(runs):
        algo = algorithm[setting]
        k = seen.get(algo, 0)
        seen[algo] = k + 1
        out[setting] = (ALGORITHM_COLOURS.get(algo, "C7"), LINESTYLES[k % len(LINESTYLES)])
    return out


def _running_mean(x: np.ndarray, k: int) -> np.ndarray:
    if len(x) < k:
        return np.cumsum(x) / np.arange(1, len(x) + 1)
    c = np.cumsum(np.insert(x, 0, 0.0))
    head = c[1:k] / np.arange(1, k)
    return np.concatenate([head, (c[k:] - c[:-k]) / k])


def _step_on(grid: np.ndarray, h: np.ndarray, y: np.ndarray, end: float, before=np.nan):
    """A step function on `grid`: the last value at or before each time, `before` ahead of the
    first point, NaN after `end` (what the run has not spent)."""
    out = np.full(grid.shape, np.nan)
    idx = np.searchsorted(h, grid, side="right") - 1
    live = grid <= end
    out[live & (idx < 0)] = before
    ok = live & (idx >= 0)
    out[ok] = y[idx[ok]]
    return out


def median_by_setting(runs: list[RunSeries], series: str) -> dict[str, tuple]:
    """Per setting of two runs or more: (grid of CPU-hours, the median across its runs) of
    `series`, where every one of its runs has a value (a run's success from its first
    validation on). A setting of one run has no median: its run's own line is the figure."""
    out = {}
    for setting in settings(runs):
        mine = [r for r in runs if r.setting == setting]
        if len(mine) < 2:
            continue
        top = max(float(r.cpu_hours[-1]) if r.generations else 0.0 for r in mine)
        grid = np.linspace(0.0, top, 200)
        rows = []
        for r in mine:
            end = float(r.cpu_hours[-1]) if r.generations else 0.0
            if series == "success":  # no champion before the first validation: no value
                h, w = r.champion_worse()
                rows.append(_step_on(grid, h, w, end))
            else:
                rows.append(_step_on(grid, r.cpu_hours, _running_mean(r.best, SMOOTH), end))
        stack = np.array(rows)
        ok = np.sum(np.isfinite(stack), axis=0) == len(mine)  # only where every run has data
        med = np.full_like(grid, np.nan)
        if ok.any():
            med[ok] = np.median(stack[:, ok], axis=0)
        out[setting] = (grid, med)
    return out


def _champion_steps(r: RunSeries, env: str | None) -> tuple[np.ndarray, np.ndarray]:
    """The champion's validated success (%) of a validated run as a step line drawn on to what
    the run has spent (one validation is a level line, not an invisible single step); `env`
    None: the worse environment."""
    h = np.array([p["cpu_seconds"] / 3600.0 for p in r.points])
    if env is None:
        y = np.array([min(p["champion"]["success"].values()) for p in r.points])
    else:
        y = np.array([p["champion"]["success"][env] for p in r.points])
    end = max(float(r.cpu_hours[-1]) if r.generations else 0.0, float(h[-1]))
    return np.append(h, end), 100.0 * np.append(y, y[-1])


def plot_compare(runs: list[RunSeries], path: Path) -> None:
    """compare.png: `compare_figure` written to `path`."""
    save_png(compare_figure(runs), path)


def compare_figure(runs: list[RunSeries]):
    """Validated success (the worse environment, then Env. L and Env. R apart, which shows a group
    that solves one turn only) and best fitness against evaluation CPU-hours.

    A run never validated has no success line (it is not a 0% line) and joins no success median;
    the legend, one entry per setting, sits below the panels, clear of the curves.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    kinds = settings(runs)
    labels = [_legend_label(runs, setting) for setting in kinds]
    lines = sum(label.count("\n") + 1 for label in labels)
    fig = Figure(figsize=(8.0, 9.5 + 0.19 * lines), layout="constrained")
    grid = fig.add_gridspec(3, 2, height_ratios=(1.0, 0.8, 1.0))
    av = fig.add_subplot(grid[0, :])
    # the half-width panels get their own (fewer) x ticks, so their labels never overlap
    per_env = {env: fig.add_subplot(grid[1, i]) for i, env in enumerate(ENVS)}
    af = fig.add_subplot(grid[2, :], sharex=av)
    style = setting_styles(runs)
    validated = [r for r in runs if r.points]
    alone = {k for k in kinds if sum(r.setting == k for r in runs) == 1}  # no median: thick
    for r in runs:
        c, ls = style[r.setting]
        thin = dict(lw=0.8, alpha=0.5) if r.setting not in alone else dict(lw=2.2)
        if r.points:
            av.step(*_champion_steps(r, None), where="post", color=c, ls=ls, **thin)
            for env, ax in per_env.items():
                h, y = _champion_steps(r, env)
                ax.step(h, y, where="post", color=c, ls=ls, lw=1.0, alpha=0.8)
                ax.plot(h[:-1], y[:-1], ls="none", marker="o", ms=3, color=c, alpha=0.8)
        fit = dict(lw=0.7, alpha=0.45) if r.setting not in alone else dict(lw=2.2)
        af.plot(r.cpu_hours, _running_mean(r.best, SMOOTH), color=c, ls=ls, **fit)
    for setting, (hours, med) in median_by_setting(validated, "success").items():
        c, ls = style[setting]
        av.plot(hours, 100 * med, color=c, ls=ls, lw=2.2)
    for setting, (hours, med) in median_by_setting(runs, "fitness").items():
        c, ls = style[setting]
        af.plot(hours, med, color=c, ls=ls, lw=2.2)
    right = max([float(r.cpu_hours[-1]) for r in runs if r.generations] + [1e-6]) * 1.02
    for ax in (av, *per_env.values()):
        for t in THRESHOLDS:
            ax.axhline(100 * t, color="black", lw=0.5, ls=":")
        ax.set_ylim(-3, 103)
        ax.set_xlim(-0.02 * right, right)
    for ax in per_env.values():
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
        ax.set_xlabel("evaluation CPU-hours", fontsize=8)
    av.set_ylabel("champion's validated success,\nworse environment (%)")
    av.set_title(
        "thin: one run; thick: median per setting of several runs (from where all have "
        "validated), or a setting's only run",
        fontsize=9,
    )
    if not validated:
        av.text(0.5, 0.5, "no run validated yet", transform=av.transAxes, ha="center",
                va="center", color="grey")  # fmt: skip
    for env, ax in per_env.items():
        ax.set_title(f"champion's validated success, Env. {env}", fontsize=8)
    per_env[ENVS[0]].set_ylabel("success (%)")
    af.set_ylabel(f"best-of-generation fitness (cm),\nrunning mean of {SMOOTH} generations")
    af.set_xlabel("evaluation CPU-hours")
    af.set_title("thin: one run; thick: median per setting, or a setting's only run", fontsize=8)
    for ax in (av, af, *per_env.values()):
        ax.grid(alpha=0.3)
    handles = [Line2D([], [], color=style[k][0], ls=style[k][1], lw=2.2) for k in kinds]
    # long handles: the dash patterns are scaled by the line width and need room to show
    fig.legend(handles, labels, loc="outside lower center", fontsize=8, ncols=1, frameon=False,
               handlelength=7)  # fmt: skip
    return fig


def _legend_label(runs: list[RunSeries], setting: str) -> str:
    """A setting's legend entry, wrapped to the figure's width: its runs, how many validated."""
    mine = [r for r in runs if r.setting == setting]
    n, v = len(mine), sum(bool(r.points) for r in mine)
    note = "never validated" if v == 0 else ("" if v == n else f"{v} validated")
    label = f"{setting}: {n} run{'s' if n > 1 else ''}" + (f", {note}" if note else "")
    return legend_entry(label)


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def compare_markdown(runs: list[RunSeries]) -> str:
    lines = [
        "# Runs compared",
        "",
        "Validated success: the run's champion on P1-P12 in both",
        "environments (strict rule); CPU-hours of evaluation (validation not included).",
        "",
    ]
    if any(r.algorithm == "recipe" for r in runs):
        lines[3:4] = [
            "environments (strict rule); CPU-hours of evaluation (validation not included), for",
            "a recipe run its nominal CPU-hours (evaluation, validation and postevaluations, its",
            "stages end to end; the release after the goal left out).",
        ]
    head = (
        "| setting | runs | CPU-h each | "
        + " | ".join(f"CPU-h to {int(100 * t)}% (per run; median)" for t in THRESHOLDS)
        + " | final champions L / R |"
    )
    lines += [head, "|" + " --- |" * (4 + len(THRESHOLDS))]
    for setting in settings(runs):
        mine = [r for r in runs if r.setting == setting]
        spent = ", ".join(f"{r.cpu_hours[-1]:.2f}" if r.generations else "0" for r in mine)
        cells = []
        for t in THRESHOLDS:
            hs = [r.hours_to(t) for r in mine]
            per = ", ".join("not reached" if h is None else f"{h:.2f}" for h in hs)
            reached = [h for h in hs if h is not None]
            med = f"{np.median(reached):.2f}" if len(reached) == len(hs) else "not reached"
            cells.append(f"{per}; {med}")
        finals = []
        for r in mine:
            c = r.final_champion
            finals.append(
                "none" if c is None else f"{_pct(c['success']['L'])} / {_pct(c['success']['R'])}"
            )
        lines.append(
            f"| {setting} | {len(mine)} | {spent} | "
            + " | ".join(cells)
            + f" | {'; '.join(finals)} |"
        )
    lines += [
        "",
        "| run | setting | generations | CPU-h | best fitness (cm) | champion L / R "
        "| champion generation |",
        "|" + " --- |" * 7,
    ]
    for r in runs:
        c = r.final_champion
        ch = "none" if c is None else f"{_pct(c['success']['L'])} / {_pct(c['success']['R'])}"
        gen = "-" if c is None else str(c["generation"])
        best = f"{r.best.max():.1f}" if r.generations else "-"
        hours = f"{r.cpu_hours[-1]:.2f}" if r.generations else "0"
        lines.append(
            f"| {r.label} | {r.setting} | {r.generations} | {hours} | {best} | {ch} | {gen} |"
        )
    lines += behaviour_markdown(runs)
    return "\n".join(lines) + "\n"


def behaviour_markdown(runs: list[RunSeries]) -> list[str]:
    """What each run's best groups do lately (descriptors, docs/model.md), and its archive."""
    rows = [r for r in runs if r.behaviour.get("generations")]
    if not rows:
        return []
    out = [
        "",
        f"Best group of each generation, mean over the last {RECENT} generations: turn "
        "contingency c (1: towards the light in both environments, 0: one turn), share of "
        "cohesive cycles, mean emitted eta; cma-mae's elite archive and nsga2's first front at "
        "the last generation.",
        "",
        "| run | c | cohesive | eta R_IR / R_AL | archive elites (best, cm) | front (best worse "
        "env., cm) |",
        "|" + " --- |" * 6,
    ]

    def num(x, f="{:.2f}"):
        return "-" if x is None else f.format(x)

    for r in rows:
        b = r.behaviour
        arch = f"{b['archive_elites']} ({b['archive_best']:.1f})" if "archive_elites" in b else "-"
        front = f"{b['front_size']} ({b['front_best_worse_env']:.1f})" if "front_size" in b else "-"
        out.append(
            f"| {r.label} | {b['turn_contingency']:.2f} | {b['cohesive_share']:.2f} | "
            f"{num(b.get('eta_IR'))} / {num(b.get('eta_AL'))} | {arch} | {front} |"
        )
    return out


def compare(paths: list[str | Path], out: str | Path, force: bool = False) -> dict:
    """Write OUT/compare.png, fig4.png, compare.md and compare.json; returns the summary."""
    out = Path(out)
    files = [out / "compare.png", out / "compare.md", out / "compare.json", out / "fig4.png"]
    runs = [load_run(d) for d in run_folders(paths)]
    if not runs:  # a figure of no run would replace one of some
        raise EvolutionError("no run to compare: give at least one run folder")
    existing = [f.name for f in files if f.exists()]
    if existing and not force:
        raise EvolutionError(
            f"{out} already holds {', '.join(existing)}; use ", Param("force", True), " to replace"
        )
    out.mkdir(parents=True, exist_ok=True)
    plot_compare(runs, files[0])
    plot_runs(files[3], {f"{r.label} ({r.setting})": list(r.best) for r in runs})
    atomic_write_text(files[1], compare_markdown(runs))
    summary = {
        "runs": [
            {
                "label": r.label,
                "algorithm": r.algorithm,
                "setting": r.setting,
                "directory": str(r.directory),
                "generations": r.generations,
                "cpu_hours": float(r.cpu_hours[-1]) if r.generations else 0.0,
                "best_fitness": float(r.best.max()) if r.generations else None,
                "hours_to": {str(t): r.hours_to(t) for t in THRESHOLDS},
                "final_champion": r.final_champion,
                "behaviour": r.behaviour,
            }
            for r in runs
        ]
    }
    atomic_write_text(files[2], json.dumps(summary, indent=1) + "\n")
    return summary
