"""The jobs of one trial: `analyze trajectory` and `sound` (Fig. 7, sec. 8.3), and the films
of `render` (MP4) and `record` (MCAP)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from swarmjoco.analysis import (
    ATTEMPTS,
    sound_analysis,
    sound_files,
    trajectory_analysis,
    trajectory_files,
    write_sound_analysis,
    write_trajectory,
)
from swarmjoco.argv import changed_words, controller_words, world_words
from swarmjoco.controllers import heuristic
from swarmjoco.controllers.ctrnn import load_genotype
from swarmjoco.io import check_output_file
from swarmjoco.jobs.common import (
    OUTPUT_ORDER,
    ReadsGenotype,
    check_task,
    genes_of,
    postevaluation_task,
    wrote,
)
from swarmjoco.postevaluation import prepare_out_dir
from swarmjoco.rendering import VideoOptions
from swarmjoco.task import POSTEVALUATION, TaskConfig, parse_start, preset
from swarmjoco.trace import trace_trial
from swarmjoco.trials import Trial

# the recording (the foxglove-sdk) and the renderer's functions are imported by the films that
# need them; VideoOptions is a value (the rendering module makes no GL context on import)


@dataclass(frozen=True)
class Analyze(ReadsGenotype):
    """`swarmjoco analyze trajectory|sound`: one trial of one genotype in one environment (Fig.
    7, sec. 8.3) under `task` (postevaluation rules), the `attempts`-th postevaluation trial at
    most (None: the first trial, analysed whether or not it succeeds: --allow-failure);
    `skip_cycles` (sound) are left out of its summary and spectra."""

    analysis: str  # "trajectory" or "sound"
    genotype: str | None  # None with the heuristic controller
    env: str
    out: str
    task: TaskConfig = POSTEVALUATION
    attempts: int | None = None
    seed: int = 0
    skip_cycles: int = 0

    def __post_init__(self) -> None:
        postevaluation_task(self.task, f"analyze {self.analysis}")

    @property
    def argv(self) -> list[str]:
        trial = ["--allow-failure"] if self.attempts is None else ["--attempts", str(self.attempts)]
        return [
            "analyze", self.analysis, *controller_words(self.genotype, self.task),
            "--env", self.env, "--out", self.out, "--cycles", str(self.task.cycles),
            *world_words(self.task), *trial,
            *changed_words([("seed", self.seed, 0), ("skip_cycles", self.skip_cycles, 0)]),
        ]  # fmt: skip

    def _files(self) -> dict:
        if self.analysis == "trajectory":
            return trajectory_files(self.env)
        if self.analysis == "sound":
            return sound_files(self.env)
        raise ValueError(f"no single-trial analysis {self.analysis!r}; trajectory or sound")

    @property
    def outputs(self) -> tuple[Path, ...]:
        # the data first, then the figures, then the summary: the order a reproduction's
        # settings.json has always been keyed by (its first output)
        names = sorted(self._files().values(), key=lambda n: OUTPUT_ORDER.index(Path(n).suffix))
        return tuple(Path(self.out) / n for n in names)

    def run(self, force: bool = False) -> list[str]:
        files = self._files()
        genes = genes_of(self.genotype, self.task)
        out = prepare_out_dir(self.out, files.values(), force=force)
        attempts = ATTEMPTS if self.attempts is None else self.attempts
        strict = self.attempts is not None
        if self.analysis == "trajectory":
            summary, rec = trajectory_analysis(
                genes, self.env, self.seed, attempts, self.task, require_success=strict
            )
            written = write_trajectory(out, summary, rec)
            f = summary.get("formation")
            extra = [] if f is None else [
                f"R_AL behind the R_IRs in {100 * f['al_behind_share']:.1f}% of the cycles "
                f"(mean lead {f['al_lead_mean_m']:+.3f} m)"
            ]  # fmt: skip
        else:
            summary, rec, spectra = sound_analysis(
                genes, self.env, self.seed, attempts, self.task, self.skip_cycles,
                require_success=strict,
            )  # fmt: skip
            written = write_sound_analysis(out, summary, rec, spectra)
            extra = [f"self share of what is heard: {summary['self_share']['overall']:.3f}"]
            extra += [
                f"{name} ({r['kind']}): rotation {r['rotation_rate_rad_s']:+.3f} rad/s, "
                f"turning {r['turning_speed_rad_s']:.3f} rad/s, speed {r['speed_m_s']:.3f} m/s"
                for name, r in summary["robots"].items()
            ]
        t = summary["trial"]
        first = (
            f"Env. {self.env}: {t['start']} repetition {t['repeat']}, {t['end']} after "
            f"{t['cycles']} cycles"
        )
        return [first, *extra, wrote(written)]


def one_trial(genotype: str | None, env: str, seed: int, start: str, task: TaskConfig) -> dict:
    """The genes, the trial (`seed` and `start`, P1.. or random) and the task rules of one
    trial, as `trace_trial` takes them (film, view, live)."""
    trial_start = parse_start(start, task.layout.n_starts)
    genes = load_genotype(genotype)[0] if task.controller == "ctrnn" else heuristic.default_params()
    return {"genes": genes, "trial": Trial(0, env, seed, trial_start), "config": task}


@dataclass(frozen=True)
class Film(ReadsGenotype):
    """`swarmjoco render` (an MP4 as `video` says: its frame size, rate, camera and samples) or
    `swarmjoco record` (an MCAP file) of one trial: `seed` and `start` (P1.., or random) name
    it, `task` its rules (evolution's or the postevaluation's, its length and noise, team,
    hardware and controller)."""

    command: str  # "render" or "record"
    genotype: str | None  # None with the heuristic controller
    env: str
    out: str
    seed: int
    start: str
    task: TaskConfig = POSTEVALUATION
    video: VideoOptions = VideoOptions()  # render's; record has no frames
    progress: bool = False  # render: a bar of the frames on stderr, if it is a terminal

    def __post_init__(self) -> None:
        mode_preset = preset(self.task.mode, cycles=self.task.cycles, noise=self.task.noise)
        check_task(self.task, mode_preset, self.command)

    @property
    def argv(self) -> list[str]:
        t, v, d = self.task, self.video, VideoOptions()
        sizes = [
            (k, getattr(v, k), getattr(d, k)) for k in ("width", "height", "camera", "samples")
        ]
        video = ["--every", str(v.every), "--fps", f"{v.fps:g}", *changed_words(sizes)]
        return [
            self.command, *controller_words(self.genotype, t), "--env", self.env,
            "--out", self.out, "--mode", t.mode, "--cycles", str(t.cycles), *world_words(t),
            "--seed", str(self.seed), "--start", self.start,
            *([] if t.noise else ["--noise", "off"]),
            *(video if self.command == "render" else []),
        ]  # fmt: skip

    @property
    def outputs(self) -> tuple[Path, ...]:
        return (Path(self.out),)

    def run(self, force: bool = False) -> list[str]:
        if self.command not in ("render", "record"):
            raise ValueError(f"a film is made by render or record, not {self.command!r}")
        options = self.video if self.command == "render" else None
        trial = one_trial(self.genotype, self.env, self.seed, self.start, self.task)
        suffix = ".mp4" if self.command == "render" else ".mcap"
        out = check_output_file(Path(self.out), suffix, force=force)
        log = trace_trial(**trial)
        r = log.result
        team = "" if log.layout.is_paper else f" (team {','.join(log.kinds)})"
        if options is None:
            from swarmjoco.recording import write_mcap

            path = write_mcap(log, out)
            return [
                f"wrote {path}{team}: {log.n_cycles} cycles ({log.n_cycles * 0.1:.1f} s), end "
                f"{r['end']}, fitness {r['fitness']:.2f} cm, final distance "
                f"{r['final_distance']:.3f} m, success {str(r['success']).lower()}"
            ]
        from swarmjoco.rendering import render_video

        bar = None
        if self.progress and sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=len(options.frame_rows(log)), unit="frame", leave=False)
        try:
            n = render_video(log, out, options, progress=None if bar is None else bar.update)
        finally:
            if bar is not None:
                bar.close()
        return [
            f"wrote {self.out}{team}: {n} frames {options.width}x{options.height} at "
            f"{options.fps:g} fps ({options.speed:g}x real time); trial: {log.n_cycles} cycles, "
            f"end {r['end']}, fitness {r['fitness']:.2f} cm"
        ]
