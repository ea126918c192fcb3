"""The paper's analyses of an evolved group (sec. 8.2-8.5): sound, tests A/B and IID, trajectories.

- `sound_analysis` (sound.py): one successful trial; self and non-self sound components per
  microphone and every robot's heading over time, their spectra, the self share of what is heard
  and each robot's rotation rate (sec. 8.3).
- `disruption_sweep` (disruption.py): failure % by cause under test A or B (alpha 18..180 deg,
  Fig. 9) or the IID reduction (robot type x microphone x env x 10..100 %, Fig. 10) (sec. 8.4-8.5).
- `trajectory_analysis` (trajectory.py): the robots' paths in a successful trial over the arena
  (Fig. 7).
- `find_trial` (trials.py): the first successful trial among P1..P12, then the next repetitions.
- `failure_map` (failures.py, not the paper's: a diagnostic of the search): where the
  postevaluation's trials end at a collision, and which robot hit which wall or robot.

Trials use the postevaluation seeds of genotype index 0 (`seeds.postevaluation_seed`), so a
disruption sweep and `swarmjoco postevaluate` of the same genotype with the same seed share their
starts and noise: the undisturbed postevaluation is the sweep's control.
"""

from swarmjoco.analysis.disruption import (
    ALPHAS_DEG,
    CAUSE_COLOURS,
    DISRUPT_REPEATS,
    REDUCTIONS,
    Condition,
    Disruption,
    disruption_conditions,
    disruption_figure,
    disruption_files,
    disruption_sweep,
    write_disruption,
)
from swarmjoco.analysis.disruption import partial_dir as disruption_partial_dir
from swarmjoco.analysis.sound import (
    MIC_NAMES,
    _peak,  # noqa: F401 - the tests check the spectra's peak finder
    heading_spectrum,
    power_spectrum,
    rotation_rate,
    self_share,
    sound_analysis,
    sound_figures,
    sound_files,
    sound_summary,
    speeds,
    write_sound_analysis,
)
from swarmjoco.analysis.trajectory import (
    trajectory_analysis,
    trajectory_csv,
    trajectory_figure,
    trajectory_files,
    write_trajectory,
)
from swarmjoco.analysis.trials import ATTEMPTS, FoundTrial, find_trial

__all__ = [
    "ALPHAS_DEG",
    "ATTEMPTS",
    "CAUSE_COLOURS",
    "DISRUPT_REPEATS",
    "MIC_NAMES",
    "REDUCTIONS",
    "Condition",
    "Disruption",
    "FoundTrial",
    "disruption_conditions",
    "disruption_figure",
    "disruption_files",
    "disruption_partial_dir",
    "disruption_sweep",
    "find_trial",
    "heading_spectrum",
    "power_spectrum",
    "rotation_rate",
    "self_share",
    "sound_analysis",
    "sound_figures",
    "sound_files",
    "sound_summary",
    "speeds",
    "trajectory_analysis",
    "trajectory_csv",
    "trajectory_figure",
    "trajectory_files",
    "write_disruption",
    "write_sound_analysis",
    "write_trajectory",
]
