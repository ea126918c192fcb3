"""The sound analysis of a successful trial (paper sec. 8.3): components, self share, spectra."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from swarmjoco.analysis.trials import ATTEMPTS, find_trial, traced, trial_info
from swarmjoco.figures import png_bytes, robot_color, robot_style, trial_note, world_note
from swarmjoco.geometry import CONTROL_DT, ROBOT_KINDS
from swarmjoco.io import atomic_write_bytes, write_json
from swarmjoco.task import POSTEVALUATION, TaskConfig
from swarmjoco.trace import TrialTrace

MIC_NAMES = ("S1", "S2")


# ----------------------------------------------------------------------------------------------
# Sound (sec. 8.3)
def self_share(sound_self: np.ndarray, sound_nonself: np.ndarray, kinds=ROBOT_KINDS) -> dict:
    """mean(self) / (mean(self) + mean(non-self)): per robot and microphone, per robot, overall.

    Args:
      sound_self, sound_nonself: (T, N, 2) noise-free components.
      kinds: the robots' types (default the paper's team).
    """
    ms, mn = sound_self.mean(axis=0), sound_nonself.mean(axis=0)  # (N, 2)

    def share(a, b) -> float | None:
        tot = float(a + b)
        return float(a) / tot if tot > 0 else None

    per_robot = {}
    for r, kind in enumerate(kinds):
        name = f"robot{r}"
        entry = {"kind": kind}
        for m, mic in enumerate(MIC_NAMES):
            entry[mic] = share(ms[r, m], mn[r, m])
        entry["both"] = share(ms[r].sum(), mn[r].sum())
        per_robot[name] = entry
    return {"overall": share(ms.sum(), mn.sum()), "per_robot": per_robot}


def rotation_rate(heading: np.ndarray, dt: float = CONTROL_DT) -> np.ndarray:
    """Mean rotation rate (rad/s, counter-clockwise positive) of each robot.

    Args:
      heading: (T, R) headings in radians (wrapped or not).
    """
    h = np.unwrap(np.asarray(heading, dtype=float), axis=0)
    if h.shape[0] < 2:
        return np.zeros(h.shape[1:])
    return (h[-1] - h[0]) / ((h.shape[0] - 1) * dt)


def speeds(pose: np.ndarray, dt: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's mean linear speed (m/s, of its centre) and mean turning speed (rad/s, of
    |heading change| whatever its sense): a robot that wags on the spot turns fast and has no
    rotation rate; one that rotates on the spot has both (paper sec. 8.2, 9).

    Args:
      pose: (T, R, 3) x, y (m) and heading (rad) at the start of each cycle.
    """
    pose = np.asarray(pose, dtype=float)
    if pose.shape[0] < 2:
        return np.zeros(pose.shape[1]), np.zeros(pose.shape[1])
    step = np.linalg.norm(np.diff(pose[:, :, :2], axis=0), axis=2)
    turn = np.abs(np.diff(np.unwrap(pose[:, :, 2], axis=0), axis=0))
    return step.mean(axis=0) / dt, turn.mean(axis=0) / dt


def power_spectrum(x: np.ndarray, dt: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectrum of a signal along axis 0 (mean removed, Hann window)."""
    from scipy import signal  # here: scipy.signal takes a second to import

    return signal.periodogram(
        np.asarray(x, dtype=float), fs=1.0 / dt, window="hann", detrend="constant", axis=0
    )


def heading_spectrum(heading: np.ndarray, dt: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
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
    linear, turning = speeds(rec.pose[sl])
    kinds = rec.kinds
    robots = {}
    for r, name in enumerate(rec.layout.names):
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
            "kind": kinds[r],
            "rotation_rate_rad_s": float(rate[r]),
            "turns_per_s": float(rate[r] / (2 * np.pi)),
            "speed_m_s": float(linear[r]),
            "turning_speed_rad_s": float(turning[r]),
            "heading_peak_hz": _peak(fh, p_head[:, r], positive_only=False),
            "eta_emitted_mean": float(rec.eta_emitted[sl][:, r].mean()),
            "eta_emitted_std": float(rec.eta_emitted[sl][:, r].std()),
            "eta_emitted_peak_hz": _peak(f1, p_eta[:, r]),
            "mics": mics,
        }
    summary = {
        "cycles_analysed": int(heading.shape[0]),
        "skip_cycles": int(sl.start or 0),
        "self_share": self_share(s_self, s_non, kinds),
        "robots": robots,
        "conventions": {
            "self_share": "mean(self) / (mean(self) + mean(non-self)), noise-free components",
            "rotation_rate": "(unwrapped heading[end] - heading[start]) / duration, rad/s, CCW > 0",
            "speed": "mean distance its centre moves per cycle / 0.1 s, m/s",
            "turning_speed": "mean |heading change| per cycle / 0.1 s, rad/s, either sense",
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
    config: TaskConfig = POSTEVALUATION,
    skip_cycles: int = 0,
    require_success: bool = True,
    workers: int = 1,
) -> tuple[dict, TrialTrace, dict]:
    """Sec. 8.3 on one (successful) trial: summary, recording and spectra.

    `config`: the trial's rules (the postevaluation's) and the team and hardware (default the
    paper's)."""
    found = find_trial(genes, env, config, seed, attempts, require_success, workers)
    rec = traced(genes, found, config)
    summary, spectra = sound_summary(rec, skip_cycles)
    summary = {
        "kind": "swarmjoco sound analysis",
        "env": env,
        **_team(config),
        "trial": trial_info(found),
        **summary,
    }
    return summary, rec, spectra


def _team(config: TaskConfig) -> dict:
    """The team and hardware of an analysis's JSON: nothing for the paper's (its files as
    before), else Layout.describe()."""
    layout = config.layout
    return {} if layout.is_paper else {"team": layout.describe()}


def _csv(header: list[str], rows: np.ndarray) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([f"{v:.10g}" for v in row])
    return buf.getvalue()


def sound_timeseries_csv(rec: TrialTrace) -> str:
    cols, header = [rec.cycle, rec.time], ["cycle", "time_s"]
    for r, name in enumerate(rec.layout.names):
        cols += [rec.pose[:, r, 2], rec.eta_emitted[:, r]]
        header += [f"{name}_heading", f"{name}_eta_emitted"]
        for m, mic in enumerate(MIC_NAMES):
            cols += [rec.sound_self[:, r, m], rec.sound_nonself[:, r, m], rec.sound[:, r, m]]
            header += [f"{name}_{mic}_self", f"{name}_{mic}_nonself", f"{name}_{mic}_reading"]
    return _csv(header, np.column_stack(cols))


def sound_spectra_csv(spectra: dict) -> str:
    f, fh, ph = spectra["f"], spectra["fh"], spectra["heading"]
    cols, header = [f], ["frequency_hz"]
    for r in range(ph.shape[1]):
        name = f"robot{r}"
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
    n, kinds = rec.n_robots, rec.kinds
    mic_deg = rec.layout.mic_deg
    fig = Figure(figsize=(10, 9.5 * (n + 1) / 4))
    axes = fig.subplots(n + 1, 2, sharex=True)
    for r, name in enumerate(rec.layout.names):
        for m, mic in enumerate(MIC_NAMES):
            ax = axes[r, m]
            ax.plot(t, rec.sound_self[:, r, m], color="black", lw=0.8, label="self (own eta)")
            ax.plot(t, rec.sound_nonself[:, r, m], color="0.55", lw=0.6, label="non-self")
            ax.plot(
                t, rec.sound[:, r, m], color="tab:red", lw=0.4, alpha=0.6, label="reading (noisy)"
            )
            side = f"{'left' if mic == 'S1' else 'right'}, {mic_deg[m]:+g} deg"
            ax.set_title(f"{name} (R_{kinds[r]}) microphone {mic} ({side})",
                         fontsize="small", color=robot_color(r))  # fmt: skip
            ax.set_ylim(-0.02, 1.05)
            ax.set_ylabel("sound (0-1)", fontsize="small")
    axes[0, 1].legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for r in range(n):
        axes[n, 0].plot(t, np.unwrap(rec.pose[:, r, 2]), lw=1.0, **robot_style(r, kinds))
        axes[n, 1].plot(t, rec.eta_emitted[:, r], lw=1.0, **robot_style(r, kinds))
    axes[n, 0].set_title("heading, unwrapped (counter-clockwise > 0)", fontsize="small")
    axes[n, 0].set_ylabel("heading (rad)", fontsize="small")
    axes[n, 1].set_title("emitted sound intensity eta_emitted", fontsize="small")
    axes[n, 1].set_ylabel("eta_emitted (0-1)", fontsize="small")
    axes[n, 1].set_ylim(-0.02, 1.05)
    axes[n, 1].legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in axes[n]:
        ax.set_xlabel("time (s)")
    world = world_note(rec.layout.describe())
    world = f" ({world})" if world else ""
    fig.suptitle(
        f"Sound components and heading, Env. {env}{world}" + (f"\n{note}" if note else ""),
        fontsize="medium",
    )
    fig.tight_layout()

    fig2 = Figure(figsize=(11, 7.5 * n / 3))
    ax2 = fig2.subplots(n, 3)
    f = spectra["f"]
    for r, name in enumerate(rec.layout.names):
        colour = robot_color(r)
        for m, mic in enumerate(MIC_NAMES):
            ax = ax2[r, m]
            p = spectra["nonself"][:, r, m]
            ax.semilogy(f[1:], p[1:] + 1e-30, color=colour, lw=0.8)
            peak = _peak(f, p)
            if peak is not None:
                ax.axvline(peak, color="0.5", ls=":", lw=0.8)
                ax.text(peak, 0.95, f" peak {peak:.3f} Hz", transform=ax.get_xaxis_transform(),
                        fontsize="x-small", va="top")  # fmt: skip
            lo, hi = _zoom(f, p)
            ax.set_xlim(lo, hi)
            shown = p[1:][(f[1:] <= hi) & (p[1:] > 0)]
            if shown.size:  # the y range of what is shown, not of the whole band to 5 Hz
                ax.set_ylim(shown.min() / 3.0, shown.max() * 3.0)
            ax.set_title(f"{name} {mic}: non-self sound", fontsize="small", color=colour)
            ax.set_ylabel("power (sound units$^2$/Hz)", fontsize="small")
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
        f"Spectra, Env. {env}{world}. Sound: periodogram (Hann window, mean removed) of the "
        "noise-free non-self component\n(sound units$^2$/Hz); heading: |FFT(exp(i heading))/n|^2, "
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
