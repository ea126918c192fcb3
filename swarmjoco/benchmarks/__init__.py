"""What each part of the tool costs, measured: one module per job (docs/performance.md).

- `engine`: the trial pipeline against the MuJoCo-only limit, a physics replay of its own
  trajectories and a naive loop (`swarmjoco bench`, scripts/bench_cycle.py, bench_share.py);
- `evolution`: seconds per generation and the share outside evaluation (bench_evolution.py);
- `postevaluation`: a small postevaluation extrapolated to 2 x 1,200 trials
  (bench_postevaluation.py);
- `rendering`: frames drawn and encoded per second (bench_render.py);
- `envs`: environment steps per second of `parallel_env` against `batch_env(n)` (`swarmjoco
  bench --envs`).

Each module's `benchmark` (or the functions it names) returns a dict of figures; timings are
measured, never asserted, in the tests.
"""
