"""Evolution of the shared CTRNN: the paper's GA, CMA-ES, OpenAI-ES, CMA-MAE and NSGA-II,
resumable and parallel.

One job per module: `params` (what decides a run, the TOML config), `optimisers` (the
optimisers behind ask/tell, one module each), `checkpoint` (a run's state on disk),
`generation` (a generation's population on its trials), `validation` (champion validation on
postevaluation starts), `run` (the run folder and the generation loop), `plots`,
`compare` (several runs against CPU-hours); the cost of a generation is measured by
`swarmjoco.benchmarks.evolution`.
docs/search.md describes the optimisers and the study that compares them.

Randomness: one integer seed per run rules all of it, split with `numpy.random.SeedSequence`
(the trial seeds of each generation, the initial genes, every optimiser's draws); each state is
in the checkpoint, and a trial's result never depends on the chunk or worker it ran in, so the
number of workers, the backend and a resume never change a result.
"""

from swarmjoco.evolution.checkpoint import RunState, load_checkpoint, read_meta, save_checkpoint
from swarmjoco.evolution.generation import evaluate, evaluate_chunk
from swarmjoco.evolution.optimisers import ALGORITHM_CLASSES, make_algorithm
from swarmjoco.evolution.optimisers.operators import breed, make_toolbox, select_roulette
from swarmjoco.evolution.optimisers.randomness import python_random
from swarmjoco.evolution.params import (
    ALGORITHMS,
    DEFAULT_GENERATIONS,
    DEFAULT_POPULATION,
    EvolutionError,
    EvolutionParams,
    Settings,
    ValidationParams,
    build_settings,
    fingerprint,
    read_config,
)
from swarmjoco.evolution.run import (
    ARCHIVE_PLOT,
    BEST,
    CHAMPION,
    CHECKPOINT,
    LOG,
    OUR_FILES,
    PLOT,
    POSTEVALUATIONS,
    TIMING_KEYS,
    GenerationReport,
    RunFolder,
    RunResult,
    evolve,
    prepare,
    read_log,
    run_directory,
    trial_seeds,
    validation_points,
)
from swarmjoco.parallel import DaskMap, ProcessMap, SerialMap, WorkerError, evaluation_map

__all__ = [
    "ALGORITHMS",
    "ALGORITHM_CLASSES",
    "ARCHIVE_PLOT",
    "BEST",
    "CHAMPION",
    "CHECKPOINT",
    "DEFAULT_GENERATIONS",
    "DEFAULT_POPULATION",
    "LOG",
    "OUR_FILES",
    "PLOT",
    "POSTEVALUATIONS",
    "TIMING_KEYS",
    "DaskMap",
    "EvolutionError",
    "EvolutionParams",
    "GenerationReport",
    "ProcessMap",
    "RunFolder",
    "RunResult",
    "RunState",
    "SerialMap",
    "Settings",
    "ValidationParams",
    "WorkerError",
    "breed",
    "build_settings",
    "evaluate",
    "evaluate_chunk",
    "evaluation_map",
    "evolve",
    "fingerprint",
    "load_checkpoint",
    "make_algorithm",
    "make_toolbox",
    "prepare",
    "python_random",
    "read_config",
    "read_log",
    "read_meta",
    "run_directory",
    "save_checkpoint",
    "select_roulette",
    "trial_seeds",
    "validation_points",
]
