"""A recipe run's report: report.json, report.md and lineage.png (swarmjoco.evolution.recipe_run).

Everything here is read from the run's files (its events, each stage's log and postevaluations):
the lineage, a stage after another on one axis of the run's nominal CPU-hours; the CPU-h at which
the run's champion first validated at 50 / 80 / 90% in its worse environment; the costs, nominal
(the rules') and measured (this machine's).
"""

from __future__ import annotations

import json
from pathlib import Path

from swarmjoco.evolution.recipe_metrics import nominal_hours
from swarmjoco.evolution.run import LOG, POSTEVALUATIONS, read_log, run_directory
from swarmjoco.evolution.validation import generation_files
from swarmjoco.figures import save_png
from swarmjoco.io import atomic_write_text, write_json
from swarmjoco.postevaluation import OUTPUT_FILES

REPORT = "report.json"
REPORT_MD = "report.md"
LINEAGE = "lineage.png"
LEVELS = (0.5, 0.8, 0.9)


def stage_points(out: Path, end: dict, x0: float) -> dict:
    """A stage's validations on the run's CPU-h axis: x (nominal CPU-h at the validation: the
    run's before the stage, then the stage's evaluation, validation and the postevaluations
    finished before it), the champion's validated success (worse environment, L, R), and its
    selection postevaluations (x of the validation that made the champion, worse success)."""
    stage_dir = out / end["folder"]
    log = read_log(run_directory(stage_dir, 0) / LOG)[: int(end["generations"])]
    post = {
        g: json.loads(p.read_text())
        for g, p in generation_files(stage_dir / POSTEVALUATIONS, OUTPUT_FILES["json"])
    }
    points, marks, validation_cycles = [], [], 0
    for rec in log:
        v = rec.get("validation")
        if not v:
            continue
        validation_cycles += int(v["trial_cycles"])
        champion = v["champion"]
        before = sum(
            int(r.get("trial_cycles", 0)) for g, r in post.items() if g < rec["generation"]
        )
        x = x0 + nominal_hours(rec["trial_cycles"] + validation_cycles + before)
        success = champion["success"]
        points.append(
            {"x": x, "worse": min(success.values()), "L": success["L"], "R": success["R"],
             "generation": champion["generation"]}
        )  # fmt: skip
        g = champion["generation"]
        if g in post and not any(m["generation"] == g for m in marks):
            rates = {e: post[g]["genotypes"][0]["envs"][e]["success_rate"] for e in ("L", "R")}
            marks.append({"x": x, "worse": min(rates.values()), "generation": g})
    return {"points": points, "postevaluations": marks}


def lineage(out: Path, recipe, state) -> list[dict]:
    """Every ended stage, in order, with its points on the run's axis (the release after the
    goal's held-apart postevaluation)."""
    stages, x_goal = [], 0.0
    n_search = len(recipe.stages)
    for end in state.ended:
        release = int(end["stage"]) >= n_search
        if release:
            x0 = x_goal
        else:
            x0 = float(end["cpu_after"]) - float(end["hours"])
            x_goal = float(end["cpu_after"])
        stages.append({"end": end, **stage_points(out, end, x0)})
    held = sum(
        float(h["hours"])
        for h in state.held_apart.values()
        if h["stage"] != _release(state, n_search)
    )
    for s in stages:  # the release starts after the goal group's held-apart postevaluation
        if int(s["end"]["stage"]) >= n_search:
            for p in s["points"] + s["postevaluations"]:
                p["x"] += held
    return stages


def _release(state, n_search: int) -> str | None:
    for e in state.ended:
        if int(e["stage"]) >= n_search:
            return e["folder"]
    return None


def milestones(stages: list[dict], n_search: int) -> dict[str, float | None]:
    """The run's CPU-h at its first validated champion at each of LEVELS (worse environment),
    over the search stages."""
    out: dict[str, float | None] = {}
    for level in LEVELS:
        first = None
        for s in stages:
            if int(s["end"]["stage"]) >= n_search:
                continue
            hit = next((p["x"] for p in s["points"] if p["worse"] >= level - 1e-12), None)
            if hit is not None:
                first = hit
                break
        out[f"{round(100 * level)}%"] = first
    return out


def write_report(out: Path, recipe, seed: int, state, why: str, reported: dict, candidates) -> None:
    n_search = len(recipe.stages)
    stages = lineage(out, recipe, state)
    search = [s["end"] for s in stages if int(s["end"]["stage"]) < n_search]
    release = [s["end"] for s in stages if int(s["end"]["stage"]) >= n_search]
    held = list(state.held_apart.values())
    release_folder = release[0]["folder"] if release else None
    to_goal_held = sum(float(h["hours"]) for h in held if h["stage"] != release_folder)
    release_held = sum(float(h["hours"]) for h in held if h["stage"] == release_folder)
    search_hours = float(search[-1]["cpu_after"]) if search else 0.0

    def measured(ends, helds) -> float:
        s = sum(sum(e["measured"].values()) for e in ends)
        s += sum(h["measured"]["postevaluation_wall_seconds"] for h in helds)
        return s / 3600.0

    report = {
        "recipe": recipe.name,
        "recipe_digest": recipe.digest,
        "seed": seed,
        "why": why,
        "goal": recipe.goal,
        "selection_seed": recipe.selection_seed,
        "held_apart_seed": recipe.held_apart_seed,
        "reached": min(reported["success"].values()) >= recipe.goal,
        "reported": reported,
        "held_apart": candidates,
        "cpu_hours": {
            "search": search_hours,
            "to_goal": search_hours + to_goal_held,
            "release": sum(float(e["hours"]) for e in release) + release_held,
            "measured_to_goal": measured(search, [h for h in held if h["stage"] != release_folder]),
            "measured_release": measured(
                release, [h for h in held if h["stage"] == release_folder]
            ),
        },
        "validated_at": milestones(stages, n_search),
        "attempts": 1 + max((int(e["attempt"]) for e in search), default=0),
        "stages": [s["end"] for s in stages],
    }
    write_json(out / REPORT, report)
    atomic_write_text(out / REPORT_MD, report_markdown(report))
    plot_lineage(out / LINEAGE, recipe, seed, stages, held, n_search)


def percent(rates) -> str:
    """Success per environment as "L% / R%" ("-" for none)."""
    if not rates:
        return "-"
    return " / ".join(f"{100 * rates[e]:.1f}%" for e in ("L", "R"))


def _h(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def report_markdown(r: dict) -> str:
    c = r["cpu_hours"]
    lines = [
        f"# Recipe {r['recipe']}, seed {r['seed']}",
        "",
        f"Recipe digest `{r['recipe_digest'][:16]}`. Ended by: {r['why']}. Reported group: "
        f"`{r['reported']['group']}`, held-apart postevaluation (seed {r['held_apart_seed']}, "
        f"L / R) **{percent(r['reported']['success'])}**: goal {100 * r['goal']:.0f}% "
        + ("reached." if r["reached"] else "not reached."),
        "",
        f"CPU-h (nominal) to the goal {c['to_goal']:.2f} (search {c['search']:.2f}), release "
        f"{c['release']:.2f}; measured {c['measured_to_goal']:.2f} and "
        f"{c['measured_release']:.2f}. Attempts: {r['attempts']}. CPU-h to a validated "
        + ", ".join(f"{k} {_h(v)}" for k, v in r["validated_at"].items())
        + " (worse environment).",
        "",
        "| stage | generations | CPU-h | ended by | then | champion | validated L / R | "
        "selection postevaluation L / R |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for e in r["stages"]:
        ch = e["champion"]
        lines.append(
            f"| {e['folder'].split('/')[-1]} | {e['generations']} | {e['hours']:.2f} | "
            f"{e['why']} | {e['then']} | {'-' if ch is None else ch['generation']} | "
            f"{'-' if ch is None else percent(ch['validated'])} | "
            f"{'-' if ch is None else percent(ch['postevaluated'])} |"
        )
    lines += ["", "| held-apart postevaluation | L / R | CPU-h |", "| --- | --- | --- |"]
    for h in r["held_apart"]:
        lines.append(f"| {h['group']} | {percent(h['success'])} | {h['hours']:.2f} |")
    return "\n".join(lines) + "\n"


def plot_lineage(path: Path, recipe, seed: int, stages, held, n_search: int) -> None:
    """Validated success of the champion (worse environment) against the run's CPU-h, a colour
    per stage; squares: selection postevaluations; stars: held-apart ones; dotted: restarts."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    names = [s.name for s in recipe.stages] + ["release"]
    colours = {n: colormaps["tab10"](i % 10) for i, n in enumerate(names)}
    fig = Figure(figsize=(8, 4.8), layout="constrained")
    ax = fig.subplots()
    seen = set()
    for s in stages:
        e = s["end"]
        name, pts = e["name"], s["points"]
        if not pts:
            continue
        label = None if name in seen else name
        seen.add(name)
        ax.step([p["x"] for p in pts], [100 * p["worse"] for p in pts], where="post",
                color=colours[name], label=label, lw=1.6)  # fmt: skip
        marks = s["postevaluations"]
        if marks:
            ax.plot([m["x"] for m in marks], [100 * m["worse"] for m in marks], "s",
                    color=colours[name], ms=5, mfc="none")  # fmt: skip
        if int(e["stage"]) == 0 and int(e["attempt"]) > 0:
            ax.axvline(pts[0]["x"], color="0.6", ls=":", lw=1)
    end_x = max((p["x"] for s in stages for p in s["points"]), default=0.0)
    for h in held:
        ax.plot([end_x], [100 * min(h["success"].values())], "*", color="k", ms=11)
    ax.axhline(100 * recipe.goal, color="0.3", ls="--", lw=0.8)
    ax.plot([], [], "s", color="0.3", mfc="none", label="selection postevaluation")
    ax.plot(
        [], [], "*", color="k", label=f"held-apart postevaluation (seed {recipe.held_apart_seed})"
    )
    ax.plot([], [], ":", color="0.6", label="restart (a new attempt)")
    ax.set_xlabel("CPU-hours of the run (nominal: simulated trial-cycles x 17 us)")
    ax.set_ylabel("champion's success, worse environment (%)")
    ax.set_ylim(0, 100)
    ax.set_xlim(left=0)
    ax.set_title(f"recipe {recipe.name}, seed {seed}: the champion's validated success")
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    save_png(fig, path)
