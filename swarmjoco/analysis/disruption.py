"""Tests A and B (paper sec. 8.4, Fig. 9) and the IID test (sec. 8.5, Fig. 10): failure by cause.

The disruptions are `Disruption`s, perturbations in the engine's sense (trials.Perturbation):
hooks the engine calls where it computes the sound, and nowhere else.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swarmjoco import postevaluation
from swarmjoco.analysis.sound import MIC_NAMES
from swarmjoco.errors import Param, ParameterError
from swarmjoco.figures import png_bytes, world_note
from swarmjoco.geometry import ENVS
from swarmjoco.io import atomic_write_bytes, write_json
from swarmjoco.parallel import TrialJob, evaluation_map, progress_bar, run_trial_jobs
from swarmjoco.partial_run import PartialRun
from swarmjoco.runspec import RunSpec
from swarmjoco.task import POSTEVALUATION, TaskConfig
from swarmjoco.team import Layout
from swarmjoco.trials import PerturbationRun

ALPHAS_DEG = tuple(float(a) for a in range(18, 181, 18))  # tests A and B (sec. 8.4)
REDUCTIONS = tuple(p / 100.0 for p in range(10, 101, 10))  # IID test (sec. 8.5)
DISRUPT_REPEATS = 100
# Fig. 9-10: black = time out without collision, light gray = robot-robot, dark gray = robot-wall
CAUSE_COLOURS = {"timeout": "black", "robot_robot": "0.78", "robot_wall": "0.40"}


# ----------------------------------------------------------------------------------------------
# The disruptions, as the engine's perturbation hooks
@dataclass(frozen=True)
class Disruption:
    """Sound disruptions of the paper's sec. 8.4-8.5, applied from cycle `from_cycle` on.

    test 'A': R_AL hears each R_IR rotated about R_AL's centre by +-alpha; 'B': each R_IR hears
    R_AL rotated about its own centre by +-alpha (sign drawn per trial and emitter). 'iid': the
    microphone `mic` (0 = S1, 1 = S2) of robots of `robot_type` reads
    S_dis + reduction * (S_other - S_dis).
    """

    test: str
    alpha_deg: float = 0.0
    robot_type: str = "AL"
    mic: int = 0
    reduction: float = 0.0
    from_cycle: int = 101

    def __post_init__(self) -> None:
        if self.test not in ("A", "B", "iid"):
            raise ValueError(f"disruption test must be 'A', 'B' or 'iid', not {self.test!r}")
        if self.robot_type not in ("AL", "IR"):
            raise ValueError(f"robot_type must be 'AL' or 'IR', not {self.robot_type!r}")
        if self.mic not in (0, 1):
            raise ValueError(f"mic must be 0 (S1) or 1 (S2), not {self.mic!r}")
        if not 0.0 <= self.reduction <= 1.0:
            raise ValueError(f"reduction must be in [0, 1], not {self.reduction!r}")

    @property
    def active(self) -> bool:
        return self.alpha_deg != 0.0 if self.test in ("A", "B") else self.reduction != 0.0

    def start(self, rngs: Sequence[np.random.Generator], layout: Layout) -> _DisruptionRun | None:
        """The hooks of one engine run (trials.Perturbation); None when it changes nothing."""
        if not self.active:
            return None
        return _DisruptionRun(self, rngs, layout)


class _DisruptionRun(PerturbationRun):
    """A disruption's state over a run's active trials: the +-1 sign of every (receiver,
    emitter) pair of each trial, drawn from its perturbation stream."""

    def __init__(self, d: Disruption, rngs: Sequence[np.random.Generator], layout: Layout):
        self.d = d
        self.al, self.ir = list(layout.al), list(layout.ir)
        n_robots = layout.n
        self.signs = np.stack([r.choice([-1.0, 1.0], size=(n_robots, n_robots)) for r in rngs])

    def sound_sources(self, t: int, centres: np.ndarray) -> np.ndarray | None:
        """Tests A and B: the displaced emitters, rotated by +-alpha about each receiver."""
        d = self.d
        if t < d.from_cycle or d.test == "iid":
            return None
        n, n_robots = centres.shape[:2]
        src = np.broadcast_to(centres[:, None, :, :], (n, n_robots, n_robots, 2)).copy()
        receivers = self.al if d.test == "A" else self.ir
        emitters = self.ir if d.test == "A" else self.al
        alpha = np.deg2rad(d.alpha_deg)
        for i in receivers:
            for j in emitters:
                ang = alpha * self.signs[:, i, j]
                rel = centres[:, j] - centres[:, i]
                c, s = np.cos(ang), np.sin(ang)
                rot = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]], -1)
                src[:, i, j] = centres[:, i] + rot
        return src

    def sound(self, t: int, sound: np.ndarray) -> np.ndarray:
        """The IID test: the disrupted microphone reads (1 - p) S_dis + p S_other."""
        d = self.d
        if d.test != "iid" or t < d.from_cycle:
            return sound
        robots = self.al if d.robot_type == "AL" else self.ir
        sound = sound.copy()
        dis, other = d.mic, 1 - d.mic
        p = d.reduction
        for r in robots:
            # (1 - p) S_dis + p S_other: at p = 1 both ears read the same, exactly
            sound[:, r, dis] = (1.0 - p) * sound[:, r, dis] + p * sound[:, r, other]
        return sound

    def keep(self, mask: np.ndarray) -> None:
        self.signs = self.signs[mask]


# ----------------------------------------------------------------------------------------------
# Tests A, B and IID (sec. 8.4-8.5)
@dataclass(frozen=True)
class Condition:
    """One cell of a disruption sweep."""

    env: str
    disruption: Disruption

    def describe(self) -> dict:
        d = self.disruption
        if d.test in ("A", "B"):
            return {"env": self.env, "alpha_deg": d.alpha_deg}
        return {
            "env": self.env,
            "robot_type": d.robot_type,
            "mic": MIC_NAMES[d.mic],
            "reduction_pct": round(100.0 * d.reduction, 6),
        }


def disruption_conditions(test: str, envs=ENVS, levels=None) -> list[Condition]:
    """The paper's grid: alpha 18..180 deg (A, B), or type x mic x reduction 10..100 % (iid)."""
    postevaluation.check_envs(envs)
    if test in ("A", "B"):
        alphas = ALPHAS_DEG if levels is None else tuple(float(a) for a in levels)
        return [Condition(e, Disruption(test, alpha_deg=a)) for e in envs for a in alphas]
    if test == "iid":
        reds = REDUCTIONS if levels is None else tuple(float(p) for p in levels)
        return [
            Condition(e, Disruption("iid", robot_type=rt, mic=m, reduction=p))
            for rt in ("AL", "IR")
            for m in (0, 1)
            for e in envs
            for p in reds
        ]
    raise ParameterError(Param("test"), f" must be A, B or iid, not {test!r}")


def partial_dir(out: str | os.PathLike, test: str) -> Path:
    """Where an unfinished test keeps its finished chunks, one folder per condition."""
    return Path(out) / f".disrupt-{test}-partial"


def disruption_sweep(
    genes: np.ndarray,
    test: str,
    config: TaskConfig = POSTEVALUATION,
    spec: RunSpec = RunSpec(repeats=DISRUPT_REPEATS),
    levels=None,
    resume: str | os.PathLike | None = None,
    restart: bool = False,
) -> dict:
    """Failure % by cause in every condition of a test; JSON-ready.

    `config`: the trials' rules (the postevaluation's) and the team and hardware (default the
    paper's): test A then displaces every R_IR that every R_AL hears, test B every R_AL that
    every R_IR hears. `spec`: the trials (P1..P12 x repeats in each of its envs, from its seed)
    and their workers; `levels`: the test's alphas (A, B) or reductions (iid), None its own.

    `resume`: a folder (the command's output folder) that keeps every finished chunk of
    trials, condition by condition, in partial_dir(resume, test) (partial_run.PartialRun),
    so that an interrupted test loses at most the chunks that were running and the same call
    runs only what is missing, with the results of an uninterrupted run (a trial's result does
    not depend on its chunk). Chunks of other settings are refused unless `restart`. The
    caller removes them once the outputs are written (`discard_partial`)."""
    postevaluation.check_rules(config)
    envs, repeats, seed = spec.envs, spec.repeats, spec.seed
    conds = disruption_conditions(test, envs, levels)
    layout = config.layout
    per_env = {
        e: tuple(postevaluation.postevaluation_trials(1, [e], repeats, seed, layout.n_starts)[0])
        for e in envs
    }
    # the undisrupted trials (the postevaluation of these seeds) are the baseline of the figure
    jobs = [TrialJob(per_env[c.env], c.disruption) for c in conds]
    jobs += [TrialJob(per_env[e], None) for e in envs]
    total = sum(len(j.trials) for j in jobs)
    genes = np.atleast_2d(genes)
    workers, scheduler = spec.workers, spec.scheduler
    with progress_bar(total, f"test {test}", spec.progress) as bar:
        if resume is None:
            results = run_trial_jobs(genes, jobs, config, workers, scheduler, progress=bar.update)
        else:
            # every condition's kept chunks are checked before any trial runs; the conditions
            # left to run share one evaluation map (one pool, its workers' engines reused)
            kept = partial_dir(resume, test)
            runs = [
                PartialRun(kept, genes, job.trials, config, restart, job.perturbation,
                           name=f"{k:03d}", what=f"test {test}")
                for k, job in enumerate(jobs)
            ]  # fmt: skip
            todo = any(r.missing() for r in runs)
            with evaluation_map(workers, scheduler) if todo else nullcontext() as pmap:
                results = [r.run(workers, scheduler, bar, pmap=pmap) for r in runs]
    rows = [
        {**c.describe(), **postevaluation.failure_summary(r)}
        for c, r in zip(conds, results, strict=False)
    ]
    baseline = [
        {"env": e, **postevaluation.failure_summary(r)}
        for e, r in zip(envs, results[len(conds) :], strict=True)
    ]
    team = {} if layout.is_paper else {"team": layout.describe()}
    return {
        "kind": "swarmjoco disruption test",
        "test": test,
        "settings": {
            **team,
            "envs": list(envs),
            "repeats": repeats,
            "starts": layout.n_starts,
            "cycles": config.cycles,
            "seed": seed,
            "from_cycle": Disruption(test).from_cycle,
            "seeds": "postevaluation seeds of genotype index 0: the same starts and noise as "
            "`swarmjoco postevaluate` of this genotype alone with the same --seed",
        },
        "conditions": rows,
        "baseline": baseline,
    }


CAUSE_LABELS = {"timeout": "time out", "robot_robot": "robot-robot", "robot_wall": "robot-wall"}


def _stacked(ax, x, rows, width, **kw) -> None:
    bottom = np.zeros(len(rows))
    for cause in ("timeout", "robot_robot", "robot_wall"):
        h = np.array([r["failure_pct"][cause] for r in rows])
        ax.bar(x, h, width, bottom=bottom, color=CAUSE_COLOURS[cause], edgecolor="black", lw=0.4,
               label=CAUSE_LABELS[cause], **kw)  # fmt: skip
        bottom += h
    ax.set_ylim(0, 105)


def _with_baseline(ax, x, sel, base, width) -> None:
    """The disrupted bars at x, and the undisrupted baseline as a hatched bar at 0 ("none")."""
    _stacked(ax, x, sel, width)
    if base is not None:
        _stacked(ax, np.array([0.0]), [base], width)
        ax.axhline(base["failure_pct"]["total"], color="tab:red", ls=":", lw=1.2)
        if len(x):
            ax.axvline(x.min() / 2.0, color="0.5", lw=0.8, ls="--")  # baseline | disrupted
    ticks = ([0.0] if base is not None else []) + list(x)
    names = (["none"] if base is not None else []) + [f"{v:g}" for v in x]
    ax.set_xticks(ticks, names, fontsize="small")


HEAD_CHARS_PER_INCH = 15  # characters of the "small" heading font per inch of figure width
LINE_INCHES = 0.19  # one line of that font, with its spacing


def disruption_figure(report: dict):
    """Fig. 9 (tests A, B: one panel per env) or Fig. 10 (IID: type x mic rows, env columns).

    Each panel starts with the undisrupted baseline (bar "none"; the dotted line is its total
    failure), and the title gives the trials behind every bar.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    rows, envs = report["conditions"], report["settings"]["envs"]
    base = {b["env"]: b for b in report.get("baseline", [])}
    s = report["settings"]
    n = s["repeats"] * s["starts"]
    team = world_note(s.get("team"))
    team = f", {team}" if team else ""
    per_bar = f"{n} trials per bar ({s['starts']} starts x {s['repeats']}), {s['cycles']} cycles"
    if report["test"] in ("A", "B"):
        fig = Figure(figsize=(4.8 * len(envs), 4.0))
        axes = np.atleast_1d(fig.subplots(1, len(envs)))
        for ax, e in zip(axes, envs, strict=True):
            sel = [r for r in rows if r["env"] == e]
            x = np.array([r["alpha_deg"] for r in sel])
            _with_baseline(ax, x, sel, base.get(e), width=12.0)
            ax.set_xlabel("angular displacement alpha (deg)")
            ax.set_ylabel("failed trials (%)")
            ax.set_title(f"Test {report['test']}, Env. {e}{team}", fontsize="medium")
        what = {
            "A": "R_AL hears each R_IR rotated by alpha about itself",
            "B": "each R_IR hears R_AL rotated by alpha about itself",
        }[report["test"]]
        head = f"Test {report['test']}: {what}, from cycle {s['from_cycle']} on; {per_bar}"
    else:
        cells = [(rt, mic) for rt in ("AL", "IR") for mic in MIC_NAMES]
        fig = Figure(figsize=(4.8 * len(envs), 2.7 * len(cells) + 0.6))
        axes = np.array(fig.subplots(len(cells), len(envs), squeeze=False))
        for i, (rt, mic) in enumerate(cells):
            for j, e in enumerate(envs):
                sel = [
                    r for r in rows if r["env"] == e and r["robot_type"] == rt and r["mic"] == mic
                ]
                x = np.array([r["reduction_pct"] for r in sel])
                ax = axes[i, j]
                _with_baseline(ax, x, sel, base.get(e), width=6.5)
                ax.set_title(
                    f"R_{rt} microphone {mic} disrupted, Env. {e}{team}", fontsize="medium"
                )
                ax.set_ylabel("failed trials (%)")
        for ax in axes[-1]:
            ax.set_xlabel("IID reduction (%)")
        head = (
            f"IID test: one microphone hears (1 - p) own + p other ear, from cycle "
            f"{s['from_cycle']} on; {per_bar}"
        )
    handles, labels = axes.flat[0].get_legend_handles_labels()
    handles, labels = handles[:3], labels[:3]
    handles.append(Line2D([], [], color="tab:red", ls=":", lw=1.2))
    # the heading and the legend wrap to the figure's width: one environment makes a narrow
    # figure, whose legend takes two columns and puts the long label on two lines
    narrow = len(envs) == 1
    sep = "\n" if narrow else " "
    labels.append(f'undisrupted baseline (bar "none";{sep}dotted: its failure %)')
    width, height = fig.get_figwidth(), fig.get_figheight()
    head_lines = textwrap.wrap(head, width=int(HEAD_CHARS_PER_INCH * width))
    ncol = 2 if narrow else 4
    legend_rows = -(-len(labels) // ncol) + narrow
    head_in = LINE_INCHES * len(head_lines) + 0.1
    fig.suptitle("\n".join(head_lines), fontsize="small", y=1 - 0.05 / height, va="top")
    fig.legend(handles, labels, loc="upper center", ncol=ncol, fontsize="small", frameon=False,
               bbox_to_anchor=(0.5, 1 - head_in / height))  # fmt: skip
    top_in = LINE_INCHES * legend_rows + 0.15  # tight_layout itself leaves room for suptitle
    fig.tight_layout(rect=(0, 0, 1, 1 - top_in / height))
    return fig


def disruption_files(test: str) -> dict[str, str]:
    """The files `write_disruption` writes for test A, B or iid."""
    return {"json": f"disrupt_{test}.json", "figure": f"disrupt_{test}.png"}


def write_disruption(out: str | os.PathLike, report: dict) -> dict[str, str]:
    out = Path(out)
    files = {k: out / name for k, name in disruption_files(report["test"]).items()}
    png = png_bytes(disruption_figure(report))
    write_json(files["json"], report)
    atomic_write_bytes(files["figure"], png)
    return {k: str(v) for k, v in files.items()}
