"""The paper's analyses of an evolved group (sec. 8.2-8.5): sound, tests A/B and IID, trajectories.

- `sound_analysis`: one successful trial; self and non-self sound components per microphone and
  every robot's heading over time, their spectra, the self share of what is heard and each
  robot's rotation rate (sec. 8.3).
- `disruption_sweep`: failure % by cause under test A or B (alpha 18..180 deg, Fig. 9) or the IID
  reduction (robot type x microphone x env x 10..100 %, Fig. 10) (sec. 8.4-8.5).
- `trajectory_analysis`: the robots' paths in a successful trial over the arena (Fig. 7).

Trials use the postevaluation seeds of genotype index 0 (`seeds.postevaluation_seed`), so a
disruption sweep and `swarmjoco postevaluate` of the same genotype with the same seed share their
starts and noise: the undisturbed postevaluation is the sweep's control.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal

from swarmjoco import engine as en
from swarmjoco import geometry as g
from swarmjoco import postevaluation as pe
from swarmjoco import task as tk
from swarmjoco.figures import draw_trajectories, png_bytes, robot_style, trial_note
from swarmjoco.geometry import ENVS
from swarmjoco.io import atomic_write_bytes, atomic_write_text, write_json
from swarmjoco.parallel import TrialJob, progress_bar, run_trial_jobs
from swarmjoco.seeds import postevaluation_seed
from swarmjoco.trace import TrialTrace, trace_trial

ATTEMPTS = 48  # trials tried (P1..P12, then the next repetition) before giving up on a success
ALPHAS_DEG = tuple(float(a) for a in range(18, 181, 18))  # tests A and B (sec. 8.4)
REDUCTIONS = tuple(p / 100.0 for p in range(10, 101, 10))  # IID test (sec. 8.5)
DISRUPT_REPEATS = 100
MIC_NAMES = ("S1", "S2")
# Fig. 9-10: black = time out without collision, light gray = robot-robot, dark gray = robot-wall
CAUSE_COLOURS = {"timeout": "black", "robot_robot": "0.78", "robot_wall": "0.40"}


# ----------------------------------------------------------------------------------------------
# Finding and tracing a trial
@dataclass(frozen=True)
class FoundTrial:
    trial: en.Trial
    key: pe.TrialKey
    attempt: int  # 0-based: how many trials were tried before it
    record: dict  # the trial's Results.record


def find_trial(
    genes: np.ndarray,
    env: str,
    config: tk.TaskConfig,
    seed: int = 0,
    attempts: int = ATTEMPTS,
    require_success: bool = True,
    workers: int = 1,
) -> FoundTrial:
    """The first successful trial among P1..P12 of repetition 0, then repetition 1, ...

    Args:
      genes: one genotype (84,).
      env: 'L' or 'R'.
      config: postevaluation rules (noise on, as in the paper's analyses).
      seed: run seed of the postevaluation seeds (genotype index 0).
      attempts: at most this many trials are tried (in rounds of 12).
      require_success: False takes the first trial (P1, repetition 0) whatever its end.

    Raises:
      ValueError: if no trial of the `attempts` succeeds.
    """
    pe.check_envs([env])
    if attempts < 1:
        raise ValueError(f"attempts must be >= 1, not {attempts}")
    genes = np.atleast_2d(genes)
    starts = tk.N_POSTEVALUATION_STARTS
    keys = [pe.TrialKey(0, env, a % starts, a // starts) for a in range(attempts)]
    if not require_success:
        keys = keys[:1]
    for first in range(0, len(keys), starts):
        batch = keys[first : first + starts]
        trials = [
            en.Trial(0, env, postevaluation_seed(seed, 0, env, k.start, k.repeat), k.start)
            for k in batch
        ]
        (res,) = run_trial_jobs(genes, [TrialJob(tuple(trials))], config, workers=workers)
        ok = np.flatnonzero(res.success) if require_success else np.array([0])
        if ok.size:
            i = int(ok[0])
            return FoundTrial(trials[i], batch[i], first + i, res.record(i))
    raise ValueError(
        f"no successful trial in Env. {env} within {attempts} attempts (P1..P12 x "
        f"{-(-attempts // starts)} repetitions, seed {seed}, {config.cycles} cycles); "
        "try more --attempts, another --seed, or --allow-failure to analyse the first trial"
    )


def _traced(genes: np.ndarray, found: FoundTrial, config: tk.TaskConfig) -> TrialTrace:
    """The found trial run again with an observer; its trace."""
    trace = trace_trial(genes, found.trial, config)
    # a trial's result depends only on its own seed: a re-run that differs is an engine bug
    if {k: trace.result[k] for k in found.record} != found.record:
        raise RuntimeError(f"the traced re-run of trial {found.key} differs from its first run")
    return trace


def _trial_info(found: FoundTrial) -> dict:
    return {
        "start": f"P{found.key.start + 1}",
        "repeat": found.key.repeat,
        "seed": found.trial.seed,
        "attempt": found.attempt,
        **found.record,
    }


# ----------------------------------------------------------------------------------------------
# Sound (sec. 8.3)
def self_share(sound_self: np.ndarray, sound_nonself: np.ndarray) -> dict:
    """mean(self) / (mean(self) + mean(non-self)): per robot and microphone, per robot, overall.

    Args:
      sound_self, sound_nonself: (T, 3, 2) noise-free components.
    """
    ms, mn = sound_self.mean(axis=0), sound_nonself.mean(axis=0)  # (3, 2)

    def share(a, b) -> float | None:
        tot = float(a + b)
        return float(a) / tot if tot > 0 else None

    per_robot = {}
    for r, name in enumerate(g.ROBOT_NAMES):
        entry = {"kind": g.ROBOT_KINDS[r]}
        for m, mic in enumerate(MIC_NAMES):
            entry[mic] = share(ms[r, m], mn[r, m])
        entry["both"] = share(ms[r].sum(), mn[r].sum())
        per_robot[name] = entry
    return {"overall": share(ms.sum(), mn.sum()), "per_robot": per_robot}


def rotation_rate(heading: np.ndarray, dt: float = g.CONTROL_DT) -> np.ndarray:
    """Mean rotation rate (rad/s, counter-clockwise positive) of each robot.

    Args:
      heading: (T, R) headings in radians (wrapped or not).
    """
    h = np.unwrap(np.asarray(heading, dtype=float), axis=0)
    if h.shape[0] < 2:
        return np.zeros(h.shape[1:])
    return (h[-1] - h[0]) / ((h.shape[0] - 1) * dt)


def power_spectrum(x: np.ndarray, dt: float = g.CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectrum of a signal along axis 0 (mean removed, Hann window)."""
    return signal.periodogram(
        np.asarray(x, dtype=float), fs=1.0 / dt, window="hann", detrend="constant", axis=0
    )


def heading_spectrum(
    heading: np.ndarray, dt: float = g.CONTROL_DT
) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided power of exp(i heading) along axis 0: the peak is at the signed rotation frequency.

    Positive frequencies are counter-clockwise turns. Returns frequencies (Hz, ascending) and
    power (normalised so a steady rotation gives 1 at its frequency).
    """
    z = np.exp(1j * np.asarray(heading, dtype=float))
    n = z.shape[0]
    f = np.fft.fftshift(np.fft.fftfreq(n, dt))
    p = np.abs(np.fft.fftshift(np.fft.fft(z, axis=0), axes=0) / n) ** 2
    return f, p


def _peak(f: np.ndarray, p: np.ndarray, positive_only: bool = True) -> float | None:
    sel = f > 0 if positive_only else np.ones_like(f, dtype=bool)
    if not sel.any() or not np.any(p[sel] > 0):
        return None
    return float(f[sel][np.argmax(p[sel])])


def sound_summary(rec: TrialTrace, skip_cycles: int = 0) -> tuple[dict, dict]:
    """The JSON summary of a recording and the spectra it rests on.

    Args:
      rec: the trial's recording.
      skip_cycles: leave out the first cycles (e.g. 100, the controllers' transient).
    """
    sl = slice(min(skip_cycles, max(0, len(rec.cycle) - 2)), None)
    s_self, s_non = rec.sound_self[sl], rec.sound_nonself[sl]
    heading = rec.pose[sl, :, 2]
    f1, p_non = power_spectrum(s_non)  # (F,), (F, 3, 2)
    _, p_read = power_spectrum(rec.sound[sl])
    _, p_eta = power_spectrum(rec.eta_emitted[sl])
    fh, p_head = heading_spectrum(heading)
    rate = rotation_rate(heading)
    robots = {}
    for r, name in enumerate(g.ROBOT_NAMES):
        mics = {}
        for m, mic in enumerate(MIC_NAMES):
            mics[mic] = {
                "self_mean": float(s_self[:, r, m].mean()),
                "nonself_mean": float(s_non[:, r, m].mean()),
                "nonself_std": float(s_non[:, r, m].std()),
                "reading_mean": float(rec.sound[sl][:, r, m].mean()),
                "reading_std": float(rec.sound[sl][:, r, m].std()),
                "nonself_peak_hz": _peak(f1, p_non[:, r, m]),
                "reading_peak_hz": _peak(f1, p_read[:, r, m]),
            }
        robots[name] = {
            "kind": g.ROBOT_KINDS[r],
            "rotation_rate_rad_s": float(rate[r]),
            "turns_per_s": float(rate[r] / (2 * np.pi)),
            "heading_peak_hz": _peak(fh, p_head[:, r], positive_only=False),
            "eta_emitted_mean": float(rec.eta_emitted[sl][:, r].mean()),
            "eta_emitted_std": float(rec.eta_emitted[sl][:, r].std()),
            "eta_emitted_peak_hz": _peak(f1, p_eta[:, r]),
            "mics": mics,
        }
    summary = {
        "cycles_analysed": int(heading.shape[0]),
        "skip_cycles": int(sl.start or 0),
        "self_share": self_share(s_self, s_non),
        "robots": robots,
        "conventions": {
            "self_share": "mean(self) / (mean(self) + mean(non-self)), noise-free components",
            "rotation_rate": "(unwrapped heading[end] - heading[start]) / duration, rad/s, CCW > 0",
            "spectra": "scipy.signal.periodogram (Hann, mean removed), fs = 10 Hz",
            "heading_peak_hz": "peak of |FFT(exp(i heading))|^2, signed: CCW > 0",
        },
    }
    spectra = {
        "f": f1,
        "nonself": p_non,
        "reading": p_read,
        "eta_emitted": p_eta,
        "fh": fh,
        "heading": p_head,
    }
    return summary, spectra


def sound_analysis(
    genes: np.ndarray,
    env: str,
    seed: int = 0,
    attempts: int = ATTEMPTS,
    cycles: int = tk.POSTEVALUATION_CYCLES,
    skip_cycles: int = 0,
    require_success: bool = True,
    workers: int = 1,
) -> tuple[dict, TrialTrace, dict]:
    """Sec. 8.3 on one (successful) trial: summary, recording and spectra."""
    config = tk.postevaluation_config(cycles)
    found = find_trial(genes, env, config, seed, attempts, require_success, workers)
    rec = _traced(genes, found, config)
    summary, spectra = sound_summary(rec, skip_cycles)
    summary = {
        "kind": "swarmjoco sound analysis",
        "env": env,
        "trial": _trial_info(found),
        **summary,
    }
    return summary, rec, spectra


def _csv(header: list[str], rows: np.ndarray) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([f"{v:.10g}" for v in row])
    return buf.getvalue()


def sound_timeseries_csv(rec: TrialTrace) -> str:
    cols, header = [rec.cycle, rec.time], ["cycle", "time_s"]
    for r, name in enumerate(g.ROBOT_NAMES):
        cols += [rec.pose[:, r, 2], rec.eta_emitted[:, r]]
        header += [f"{name}_heading", f"{name}_eta_emitted"]
        for m, mic in enumerate(MIC_NAMES):
            cols += [rec.sound_self[:, r, m], rec.sound_nonself[:, r, m], rec.sound[:, r, m]]
            header += [f"{name}_{mic}_self", f"{name}_{mic}_nonself", f"{name}_{mic}_reading"]
    return _csv(header, np.column_stack(cols))


def sound_spectra_csv(spectra: dict) -> str:
    f, fh, ph = spectra["f"], spectra["fh"], spectra["heading"]
    cols, header = [f], ["frequency_hz"]
    for r, name in enumerate(g.ROBOT_NAMES):
        # the two-sided heading spectrum, folded: counter-clockwise power at +f, clockwise at -f
        ccw = np.interp(f, fh, ph[:, r])
        cw = np.interp(-f, fh, ph[:, r])
        cols += [spectra["eta_emitted"][:, r], ccw, cw]
        header += [f"{name}_eta_emitted", f"{name}_heading_ccw", f"{name}_heading_cw"]
        for m, mic in enumerate(MIC_NAMES):
            cols += [spectra["nonself"][:, r, m], spectra["reading"][:, r, m]]
            header += [f"{name}_{mic}_nonself", f"{name}_{mic}_reading"]
    return _csv(header, np.column_stack(cols))


def _zoom(f: np.ndarray, p: np.ndarray, signed: bool = False) -> tuple[float, float]:
    """An x range that shows a spectrum's peak: up to 4 times its frequency (at least 0.25 Hz),
    within the computed band."""
    top = float(np.max(np.abs(f)))
    peak = _peak(f, p, positive_only=not signed)
    reach = top if peak is None else min(top, max(0.25, 4.0 * abs(peak)))
    return (-reach, reach) if signed else (0.0, reach)


def sound_figures(rec: TrialTrace, spectra: dict, env: str, trial: dict | None = None):
    """(time-series figure, spectra figure) of a sound recording."""
    from matplotlib.figure import Figure

    note = trial_note(trial)
    t = rec.time
    fig = Figure(figsize=(10, 9.5))
    axes = fig.subplots(4, 2, sharex=True)
    for r, name in enumerate(g.ROBOT_NAMES):
        for m, mic in enumerate(MIC_NAMES):
            ax = axes[r, m]
            ax.plot(t, rec.sound_self[:, r, m], color="black", lw=0.8, label="self (own eta)")
            ax.plot(t, rec.sound_nonself[:, r, m], color="0.55", lw=0.6, label="non-self")
            ax.plot(
                t, rec.sound[:, r, m], color="tab:red", lw=0.4, alpha=0.6, label="reading (noisy)"
            )
            side = "left, +45 deg" if mic == "S1" else "right, -45 deg"
            ax.set_title(f"{name} (R_{g.ROBOT_KINDS[r]}) microphone {mic} ({side})",
                         fontsize="small", color=robot_style(r)["color"])  # fmt: skip
            ax.set_ylim(-0.02, 1.05)
            ax.set_ylabel("sound (0-1)", fontsize="small")
    axes[0, 1].legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for r in range(3):
        axes[3, 0].plot(t, np.unwrap(rec.pose[:, r, 2]), lw=1.0, **robot_style(r))
        axes[3, 1].plot(t, rec.eta_emitted[:, r], lw=1.0, **robot_style(r))
    axes[3, 0].set_title("heading, unwrapped (counter-clockwise > 0)", fontsize="small")
    axes[3, 0].set_ylabel("heading (rad)", fontsize="small")
    axes[3, 1].set_title("emitted sound intensity eta_emitted", fontsize="small")
    axes[3, 1].set_ylabel("eta_emitted (0-1)", fontsize="small")
    axes[3, 1].set_ylim(-0.02, 1.05)
    axes[3, 1].legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in axes[3]:
        ax.set_xlabel("time (s)")
    fig.suptitle(
        f"Sound components and heading, Env. {env}" + (f"\n{note}" if note else ""),
        fontsize="medium",
    )
    fig.tight_layout()

    fig2 = Figure(figsize=(11, 7.5))
    ax2 = fig2.subplots(3, 3)
    f = spectra["f"]
    for r, name in enumerate(g.ROBOT_NAMES):
        colour = robot_style(r)["color"]
        for m, mic in enumerate(MIC_NAMES):
            ax = ax2[r, m]
            p = spectra["nonself"][:, r, m]
            ax.semilogy(f[1:], p[1:] + 1e-30, color=colour, lw=0.8)
            peak = _peak(f, p)
            if peak is not None:
                ax.axvline(peak, color="0.5", ls=":", lw=0.8)
                ax.text(peak, 0.95, f" peak {peak:.3f} Hz", transform=ax.get_xaxis_transform(),
                        fontsize="x-small", va="top")  # fmt: skip
            ax.set_xlim(*_zoom(f, p))
            ax.set_title(f"{name} {mic}: non-self sound", fontsize="small", color=colour)
            ax.set_ylabel("power (1/Hz)", fontsize="small")
            ax.set_xlabel("frequency (Hz)", fontsize="small")
        ax = ax2[r, 2]
        ph = spectra["heading"][:, r]
        ax.plot(spectra["fh"], ph, color=colour, lw=0.8)
        ax.set_xlim(*_zoom(spectra["fh"], ph, signed=True))
        peak = _peak(spectra["fh"], ph, positive_only=False)
        if peak is not None:
            ax.text(0.02, 0.95, f"peak {peak:+.3f} Hz", transform=ax.transAxes,
                    fontsize="x-small", va="top")  # fmt: skip
        ax.set_title(f"{name} heading (CCW > 0 Hz)", fontsize="small", color=colour)
        ax.set_ylabel("power (1 = steady turn)", fontsize="small")
        ax.set_xlabel("frequency (Hz)", fontsize="small")
    fig2.suptitle(
        f"Spectra, Env. {env}. Sound: periodogram (Hann window, mean removed) of the noise-free "
        "non-self component\n(sound units^2 per Hz); heading: |FFT(exp(i heading))/n|^2, "
        "signed frequency = turns per second" + (f"\n{note}" if note else ""),
        fontsize="small",
    )
    fig2.tight_layout()
    return fig, fig2


def sound_files(env: str) -> dict[str, str]:
    """The files `write_sound_analysis` writes for Env. `env`."""
    return {
        "json": f"sound_{env}.json",
        "timeseries": f"sound_{env}_timeseries.csv",
        "spectra": f"sound_{env}_spectra.csv",
        "figure": f"sound_{env}.png",
        "spectra_figure": f"sound_{env}_spectra.png",
    }


def write_sound_analysis(
    out: str | os.PathLike, summary: dict, rec: TrialTrace, spectra: dict
) -> dict[str, str]:
    out = Path(out)
    env = summary["env"]
    fig, fig2 = sound_figures(rec, spectra, env, summary.get("trial"))
    files = {k: out / name for k, name in sound_files(env).items()}
    payloads = {
        "timeseries": sound_timeseries_csv(rec).encode(),
        "spectra": sound_spectra_csv(spectra).encode(),
        "figure": png_bytes(fig),
        "spectra_figure": png_bytes(fig2),
    }
    summary = {**summary, "files": {k: v.name for k, v in files.items()}}
    for k, data in payloads.items():
        atomic_write_bytes(files[k], data)
    write_json(files["json"], summary)
    return {k: str(v) for k, v in files.items()}


# ----------------------------------------------------------------------------------------------
# Tests A, B and IID (sec. 8.4-8.5)
@dataclass(frozen=True)
class Condition:
    """One cell of a disruption sweep."""

    env: str
    disruption: en.Disruption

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
    pe.check_envs(envs)
    if test in ("A", "B"):
        alphas = ALPHAS_DEG if levels is None else tuple(float(a) for a in levels)
        return [Condition(e, en.Disruption(test, alpha_deg=a)) for e in envs for a in alphas]
    if test == "iid":
        reds = REDUCTIONS if levels is None else tuple(float(p) for p in levels)
        return [
            Condition(e, en.Disruption("iid", robot_type=rt, mic=m, reduction=p))
            for rt in ("AL", "IR")
            for m in (0, 1)
            for e in envs
            for p in reds
        ]
    raise ValueError(f"--test must be A, B or iid, not {test!r}")


def disruption_sweep(
    genes: np.ndarray,
    test: str,
    repeats: int = DISRUPT_REPEATS,
    cycles: int = tk.POSTEVALUATION_CYCLES,
    seed: int = 0,
    envs=ENVS,
    levels=None,
    workers: int = 1,
    scheduler: str | None = None,
    progress: bool = False,
) -> dict:
    """Failure % by cause in every condition of a test; JSON-ready."""
    conds = disruption_conditions(test, envs, levels)
    config = tk.postevaluation_config(cycles)
    per_env = {e: tuple(pe.postevaluation_trials(1, [e], repeats, seed)[0]) for e in envs}
    # the undisrupted trials (the postevaluation of these seeds) are the baseline of the figure
    jobs = [TrialJob(per_env[c.env], c.disruption) for c in conds]
    jobs += [TrialJob(per_env[e], None) for e in envs]
    total = sum(len(j.trials) for j in jobs)
    with progress_bar(total, f"test {test}", progress) as bar:
        results = run_trial_jobs(
            np.atleast_2d(genes), jobs, config, workers, scheduler, progress=bar.update
        )
    rows = [{**c.describe(), **pe.failure_summary(r)} for c, r in zip(conds, results, strict=False)]
    baseline = [
        {"env": e, **pe.failure_summary(r)}
        for e, r in zip(envs, results[len(conds) :], strict=True)
    ]
    return {
        "kind": "swarmjoco disruption test",
        "test": test,
        "settings": {
            "envs": list(envs),
            "repeats": repeats,
            "starts": tk.N_POSTEVALUATION_STARTS,
            "cycles": cycles,
            "seed": seed,
            "from_cycle": en.Disruption(test).from_cycle,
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
            ax.set_title(f"Test {report['test']}, Env. {e}", fontsize="medium")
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
                ax.set_title(f"R_{rt} microphone {mic} disrupted, Env. {e}", fontsize="medium")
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
    labels.append('undisrupted baseline (bar "none"; dotted: its failure %)')
    fig.suptitle(head, fontsize="small")
    fig.legend(handles, labels, loc="upper center", ncol=4, fontsize="small", frameon=False,
               bbox_to_anchor=(0.5, 1 - 0.35 / fig.get_figheight()))  # fmt: skip
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.6 / fig.get_figheight()))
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


# ----------------------------------------------------------------------------------------------
# Trajectories (sec. 8.2, Fig. 7)
def trajectory_analysis(
    genes: np.ndarray,
    env: str,
    seed: int = 0,
    attempts: int = ATTEMPTS,
    cycles: int = tk.POSTEVALUATION_CYCLES,
    require_success: bool = True,
    workers: int = 1,
) -> tuple[dict, TrialTrace]:
    config = tk.postevaluation_config(cycles)
    found = find_trial(genes, env, config, seed, attempts, require_success, workers)
    rec = _traced(genes, found, config)
    robots = [
        {
            "name": name,
            "kind": g.ROBOT_KINDS[r],
            "x": rec.pose[:, r, 0].tolist(),
            "y": rec.pose[:, r, 1].tolist(),
            "heading": rec.pose[:, r, 2].tolist(),
        }
        for r, name in enumerate(g.ROBOT_NAMES)
    ]
    summary = {
        "kind": "swarmjoco trajectory",
        "env": env,
        "light": list(g.LIGHT_POSITIONS[env]),
        "trial": _trial_info(found),
        "dt_s": g.CONTROL_DT,
        "pose": "at the start of each cycle t = 1..T (time (t - 1) dt), m and rad",
        "cycle": rec.cycle.tolist(),
        "robots": robots,
    }
    return summary, rec


def trajectory_csv(rec: TrialTrace) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["cycle", "time_s", "robot", "kind", "x", "y", "heading"])
    for i in range(len(rec.cycle)):
        for r, name in enumerate(g.ROBOT_NAMES):
            x, y, h = rec.pose[i, r]
            w.writerow([int(rec.cycle[i]), f"{rec.time[i]:.1f}", name, g.ROBOT_KINDS[r],
                        f"{x:.6f}", f"{y:.6f}", f"{h:.6f}"])  # fmt: skip
    return buf.getvalue()


def trajectory_figure(rec: TrialTrace, env: str, title: str = "", note: str = ""):
    """Fig. 7: paths over the walls and the light, start (circle) and end (square) marked."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 4.4))
    draw_trajectories(
        fig.add_subplot(), rec.pose, g.LIGHT_POSITIONS[env], title or f"Trajectories, Env. {env}",
        note,
    )  # fmt: skip
    fig.tight_layout()
    return fig


def trajectory_files(env: str) -> dict[str, str]:
    """The files `write_trajectory` writes for Env. `env`."""
    return {
        "json": f"trajectory_{env}.json",
        "csv": f"trajectory_{env}.csv",
        "figure": f"trajectory_{env}.png",
    }


def write_trajectory(out: str | os.PathLike, summary: dict, rec: TrialTrace) -> dict[str, str]:
    out = Path(out)
    env = summary["env"]
    t = summary["trial"]
    title = (
        f"Env. {env}, {t['start']} repetition {t['repeat']}: {t['end']} after {t['cycles']} cycles"
    )
    note = "" if t["end"] == "success" else "FAILED trial: not a success (--allow-failure)"
    files = {k: out / name for k, name in trajectory_files(env).items()}
    png = png_bytes(trajectory_figure(rec, env, title, note))
    atomic_write_text(files["csv"], trajectory_csv(rec))
    atomic_write_bytes(files["figure"], png)
    write_json(files["json"], {**summary, "files": {k: v.name for k, v in files.items()}})
    return {k: str(v) for k, v in files.items()}
