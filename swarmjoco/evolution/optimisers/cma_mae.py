"""CMA-MAE (Fontaine & Nikolaidis 2023) on pyribs, with an elite archive robust to noisy scores
(docs/search.md, cma-mae)."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from swarmjoco.evolution.checkpoint import CMAMAEState
from swarmjoco.evolution.generation import descriptors
from swarmjoco.evolution.optimisers.protocol import Candidate
from swarmjoco.evolution.optimisers.randomness import init_rng
from swarmjoco.evolution.optimisers.reparametrised import search_space
from swarmjoco.evolution.optimisers.ribs_state import record_ribs, restore_ribs
from swarmjoco.evolution.params import MAE_MEASURES, EvolutionError, EvolutionParams


def reflect_to_unit(x: np.ndarray) -> np.ndarray:
    """Reflective boundary handling: R -> [0, 1], the identity on [0, 1], mirrored at each bound
    (a triangle wave of period 2). The emitters adapt on the unreflected samples."""
    y = np.mod(np.asarray(x, dtype=float), 2.0)
    return np.where(y > 1.0, 2.0 - y, y)


def mae_grid(params: EvolutionParams) -> tuple[tuple[int, int], list[tuple[float, float]]]:
    """Bins per axis and their ranges. The turn contingency takes the values j/h, h = trials/2
    (j = -h..h): 2h + 1 bins of width 1/h centred on them; another descriptor has mae_bins bins
    over its range (params.MAE_MEASURES)."""
    dims, ranges = [], []
    for name in params.mae_measures:
        low, high = MAE_MEASURES[name]
        if name == "turn_contingency":
            h = params.trials // 2
            dims.append(2 * h + 1)
            ranges.append((low - 0.5 / h, high + 0.5 / h))
        else:
            dims.append(params.mae_bins)
            ranges.append((low, high))
    return (dims[0], dims[1]), ranges


@functools.cache
def _numpy_cma():
    """ribs's CMA-ES with its two numba kernels written in numpy: the same update, without
    numba's compilation (seconds per process) at a run's first generation."""
    from ribs.emitters.opt import CMAEvolutionStrategy

    class NumpyCMAEvolutionStrategy(CMAEvolutionStrategy):
        @staticmethod
        def _transform_and_check_sol(unscaled_params, transform_mat, mean, lower, upper):
            solutions = (transform_mat @ unscaled_params.T).T + mean[None, :]
            return solutions, (solutions < lower[None, :]) | (solutions > upper[None, :])

        @staticmethod
        def _calc_cov_update(cov, c1a, cmu, c1, pc, sigma, rank_mu_update, weights):
            rank_one_update = c1 * np.outer(pc, pc)
            return (
                cov * (1 - c1a - cmu * np.sum(weights))
                + rank_one_update * c1
                + rank_mu_update * cmu / (sigma**2)
            )

    return NumpyCMAEvolutionStrategy


ELITE_FIELDS = ("genes", "n", "fsum", "msum", "csum", "esum")
THRESHOLD_MIN = -1.0  # cm: CMA-MAE's initial cell threshold


class CMAMAE:
    """CMA-MAE on pyribs: CMA-ES emitters improving a grid archive of behaviour descriptors.

    The main archive (ribs GridArchive with CMA-MAE's threshold learning rate) steers the
    emitters; each emitter's samples are reflected into [0, 1] (reflect_to_unit). Beside it an
    elite archive keeps, per cell, one genotype with the mean of its evaluations (fitness and
    descriptors, up to mae_max_evaluations of them): each generation mae_resamples evaluations go
    first to challengers (a genotype whose first score beat a cell's mean, which replaces the
    elite only once its own mean over as many evaluations still does), then to the elites with
    the fewest evaluations; an elite whose mean descriptors leave its cell moves to the cell they
    name. Validation candidates: the two best confident elites (at least 3 evaluations, or all if
    none) and the two best with a mean turn contingency >= 0.5. docs/search.md, cma-mae.
    """

    def __init__(self, params: EvolutionParams):
        self.params = params
        self.dim, self.initial = search_space(params)
        self.dims, self.ranges = mae_grid(params)
        self.cells = self.dims[0] * self.dims[1]
        self.batch = params.population // params.mae_emitters
        self.queue_size = max(1, 4 * params.mae_resamples)

    # -- ribs objects, rebuilt from the state ------------------------------------------------
    def _build(self, st: CMAMAEState):
        from ribs.archives import GridArchive
        from ribs.emitters import EvolutionStrategyEmitter
        from ribs.schedulers import Scheduler

        p, m = self.params, st.meta
        archive = GridArchive(
            solution_dim=self.dim,
            dims=self.dims,
            ranges=self.ranges,
            learning_rate=p.mae_learning_rate,
            # below every fitness (>= 0 cm): any genotype fills an empty cell, so the archive
            # has an elite for an emitter's restart even when a whole batch scores 0
            threshold_min=THRESHOLD_MIN,
            seed=int(m["ribs_seeds"][0]),
        )
        emitters = [
            EvolutionStrategyEmitter(
                archive,
                x0=st.arrays["x0"][i],
                sigma0=p.mae_sigma,
                ranker="imp",
                es=_numpy_cma(),
                selection_rule="mu",
                restart_rule="basic",
                batch_size=self.batch,
                seed=int(m["ribs_seeds"][1 + i]),
            )
            for i in range(p.mae_emitters)
        ]
        ribs_meta = m.get("ribs_state")
        if ribs_meta is not None:
            arrays = {k[5:]: v for k, v in st.arrays.items() if k.startswith("ribs:")}
            restore_ribs(archive, "archive", arrays, ribs_meta)
            for i, em in enumerate(emitters):
                restore_ribs(em, f"emitter{i}", arrays, ribs_meta)
        return archive, emitters, Scheduler(archive, emitters, add_mode="batch")

    def _store(self, st: CMAMAEState, archive, emitters) -> None:
        """Write the ribs objects' state into `st` (arrays and JSON)."""
        arrays: dict = {}
        meta: dict = {}
        record_ribs(archive, "archive", arrays, meta, ())
        # ribs leaves an empty cell's entries, and the tail of its list of occupied cells,
        # uninitialised (np.empty) and never reads them: zeros there, so that a checkpoint is
        # a function of the run alone (the keys name where ribs keeps those; which cells are
        # occupied comes from ribs's public archive API)
        empty = np.ones(archive.cells, dtype=bool)
        empty[archive.data("index")] = False
        for key, value in arrays.items():
            if key.startswith("archive._store._fields[") and value.shape[:1] == empty.shape:
                value[empty] = 0
        arrays["archive._store._props[occupied_list]"][len(archive) :] = 0
        for i, em in enumerate(emitters):
            record_ribs(em, f"emitter{i}", arrays, meta, (archive,))
        kept = {k: v for k, v in st.arrays.items() if not k.startswith("ribs:")}
        st.arrays = {**kept, **{f"ribs:{k}": v for k, v in arrays.items()}}
        st.meta = {**st.meta, "ribs_state": meta}

    def init(self, seed: int) -> CMAMAEState:
        p = self.params
        rng = init_rng(seed)
        x0 = rng.uniform(0.0, 1.0, size=(p.mae_emitters, self.dim))
        if self.initial is not None:
            x0[:] = self.initial
        ribs_seeds = [int(x) for x in rng.integers(0, 2**63 - 1, size=1 + p.mae_emitters)]
        st = CMAMAEState(
            rng=rng.bit_generator.state,
            meta={"ribs_seeds": ribs_seeds, "restarts": 0},
            arrays={"x0": x0, **self._empty_elites(0, "challenger_")},
        )
        st.arrays.update(self._empty_elites(self.cells, "elite_"))
        archive, emitters, _ = self._build(st)
        self._store(st, archive, emitters)
        return st

    def _empty_elites(self, n: int, prefix: str) -> dict:
        return {
            f"{prefix}genes": np.zeros((n, self.dim)),
            f"{prefix}n": np.zeros(n, dtype=np.int64),
            f"{prefix}fsum": np.zeros(n),
            f"{prefix}msum": np.zeros((n, 2)),
            f"{prefix}csum": np.zeros(n),
            f"{prefix}esum": np.zeros(n),
        }

    # -- ask / tell ------------------------------------------------------------------------------
    def ask(self, st: CMAMAEState) -> tuple[np.ndarray, CMAMAEState]:
        archive, emitters, scheduler = self._build(st)
        x = np.array(scheduler.ask(), dtype=float)
        plan = self._resample_plan(st)
        a = st.arrays
        again = [a[f"{kind}_genes"][i] for kind, i in plan]
        st = dataclasses.replace(st, pending=(archive, emitters, scheduler, x, plan))
        return reflect_to_unit(np.vstack([x, *again]) if again else x), st

    def _resample_plan(self, st: CMAMAEState) -> list[tuple[str, int]]:
        """Which entries are re-evaluated this generation: challengers (best mean first), then
        elites with fewer than mae_max_evaluations (fewest evaluations, then best mean, first)."""
        a, slots = st.arrays, self.params.mae_resamples
        qn = a["challenger_n"]
        order = np.argsort(-a["challenger_fsum"] / np.maximum(qn, 1), kind="stable")
        plan = [("challenger", int(i)) for i in order[:slots]]
        n = a["elite_n"]
        open_ = np.flatnonzero((n > 0) & (n < self.params.mae_max_evaluations))
        mean = a["elite_fsum"][open_] / n[open_]
        order = open_[np.lexsort((-mean, n[open_]))]
        plan += [("elite", int(i)) for i in order[: slots - len(plan)]]
        return plan

    def _cell(self, archive, measures: np.ndarray) -> np.ndarray:
        return np.asarray(archive.index_of(np.atleast_2d(measures)), dtype=int)

    def tell(self, st: CMAMAEState, genes: np.ndarray, fitness: np.ndarray, ev=None):
        if ev is None:
            raise EvolutionError("cma-mae needs the behaviour descriptors of its evaluation")
        p = self.params
        archive, emitters, scheduler, x, plan = st.pending
        st = dataclasses.replace(st, meta=dict(st.meta), arrays=dict(st.arrays), pending=None)
        d = descriptors(ev, p.task.layout)
        measures = np.column_stack([d[name] for name in p.mae_measures])
        measures = np.nan_to_num(measures, nan=0.0)
        c, eta = d["turn_contingency"], d["eta_emitted"]
        k = len(x)
        scheduler.tell(np.asarray(fitness[:k], dtype=float), measures[:k])
        a = st.arrays
        # the re-evaluated entries leave their place and come back as contenders
        contenders = []
        for j, (kind, i) in enumerate(plan):
            row = {f: np.array(a[f"{kind}_{f}"][i]) for f in ELITE_FIELDS}
            r = k + j
            row["n"] += 1
            row["fsum"] += fitness[r]
            row["msum"] += measures[r]
            row["csum"] += c[r]
            row["esum"] += eta[r]
            contenders.append(row)
        elites = {f: np.array(a[f"elite_{f}"]) for f in ELITE_FIELDS}
        for kind, i in plan:
            if kind == "elite":
                elites["n"][i] = 0
        taken = {i for kind, i in plan if kind == "challenger"}
        keep = np.array([i not in taken for i in range(len(a["challenger_n"]))], dtype=bool)
        queue = [
            {f: np.array(a[f"challenger_{f}"][i]) for f in ELITE_FIELDS}
            for i in np.flatnonzero(keep)
        ]
        contenders.sort(key=lambda r: -r["fsum"] / r["n"])  # stable: the plan's order in ties
        for i in range(k):
            contenders.append(
                {
                    "genes": np.array(x[i]),
                    "n": np.array(1),
                    "fsum": np.array(float(fitness[i])),
                    "msum": np.array(measures[i]),
                    "csum": np.array(float(c[i])),
                    "esum": np.array(float(eta[i])),
                }
            )
        for row in contenders:
            self._place(archive, elites, queue, row)
        queue.sort(key=lambda r: -r["fsum"] / r["n"])
        queue = queue[: self.queue_size]
        a.update({f"elite_{f}": elites[f] for f in ELITE_FIELDS})
        for f in ELITE_FIELDS:
            empty = self._empty_elites(0, "")[f]
            a[f"challenger_{f}"] = np.array([r[f] for r in queue]) if queue else empty
        self._store(st, archive, emitters)
        restarts = int(sum(em.restarts for em in emitters))
        st.meta["restarts"] = restarts
        st.generation += 1
        filled = elites["n"] > 0
        means = elites["fsum"][filled] / elites["n"][filled]
        return st, {
            "archive_elites": int(filled.sum()),
            "archive_best": float(means.max()) if filled.any() else 0.0,
            "archive_qd_score": float(np.sum(means)),
            "mae_archive_cells": int(archive.stats.num_elites),
            "challengers": len(queue),
            "resampled": len(plan),
            "emitter_restarts": restarts,
        }

    def _place(self, archive, elites: dict, queue: list, row: dict) -> None:
        """A contender (one genotype, the sums of its n evaluations) meets the cell its mean
        descriptors name: it takes an empty cell; it replaces a worse elite once it has as many
        evaluations (or mae_max_evaluations); with fewer it waits in the challenger queue."""
        n = int(row["n"])
        cell = int(self._cell(archive, row["msum"] / n)[0])
        mean = float(row["fsum"]) / n
        n0 = int(elites["n"][cell])
        if n0 == 0 or (
            mean > elites["fsum"][cell] / n0 and n >= min(n0, self.params.mae_max_evaluations)
        ):
            for f in ELITE_FIELDS:
                elites[f][cell] = row[f]
        elif mean > elites["fsum"][cell] / n0:
            queue.append(row)

    # -- validation candidates ---------------------------------------------------------------
    def elites(self, st: CMAMAEState) -> dict[str, np.ndarray]:
        """The elite archive: cell, genes, evaluations and means of the filled cells."""
        a = st.arrays
        cells = np.flatnonzero(a["elite_n"] > 0)
        n = a["elite_n"][cells]
        return {
            "cell": cells,
            "genes": a["elite_genes"][cells],
            "n": n,
            "fitness": a["elite_fsum"][cells] / n,
            "measures": a["elite_msum"][cells] / n[:, None],
            "turn_contingency": a["elite_csum"][cells] / n,
            "eta_emitted": a["elite_esum"][cells] / n,
        }

    def candidates(
        self, st: CMAMAEState, genes: np.ndarray, fitness: np.ndarray
    ) -> list[Candidate]:
        e = self.elites(st)
        out = []
        confident = np.flatnonzero(e["n"] >= min(3, self.params.mae_max_evaluations))
        pool = confident if len(confident) else np.arange(len(e["n"]))
        order = pool[np.argsort(-e["fitness"][pool], kind="stable")]
        out += [(f"top{r + 1}", reflect_to_unit(e["genes"][i])) for r, i in enumerate(order[:2])]
        turners = np.flatnonzero(e["turn_contingency"] >= 0.5)
        order = turners[np.argsort(-e["fitness"][turners], kind="stable")]
        out += [(f"turner{r + 1}", reflect_to_unit(e["genes"][i])) for r, i in enumerate(order[:2])]
        return out
