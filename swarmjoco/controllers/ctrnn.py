"""The paper's controller (sec. 6-7; docs/model.md, Controller): a 14-neuron CTRNN, its genotype.

N1-N6 sensory, N7-N11 inter, N12-N14 output (0-based: 0-5, 6-10, 11-13). Every array carries
leading batch axes; a network state is (..., 14) and the parameters are per genotype, so a batch
of trials with different genotypes is one set of einsums. The genotype is 84 genes in [0, 1]
(`decode`), kept in JSON files (`load_genotype`, `save_genotype`); `CTRNN` is the network as the
engine's controller (swarmjoco.controllers.protocol.Controller).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarmjoco.geometry import CONTROL_DT, MAX_WHEEL_SPEED

N_GENES = 84
N_NEURONS = 14
N_SENSORY, N_INTER, N_OUTPUT = 6, 5, 3
SENSORY = slice(0, 6)
INTER = slice(6, 11)
OUTPUT = slice(11, 14)
TAU_FIXED = 0.1  # s: sensory neurons and the motor neurons N12, N13
DT = CONTROL_DT

# Gene layout (docs/model.md, Controller). Inside each weight block the source neuron is the
# slow index.
GENES_SENSORY_INTER = slice(0, 30)  # gene 5 s + i: sensory s -> inter i, [-6, 6]
GENES_INTER_INTER = slice(30, 55)  # gene 30 + 5 j + i: inter j -> inter i, [-10, 10]
GENES_INTER_OUTPUT = slice(55, 70)  # gene 55 + 3 j + k: inter j -> output k, [-10, 10]
GENES_TAU = slice(70, 76)  # N7..N11, N14: tau = 10 ** (-1 + 2.3 gene)
GENE_SENSORY_BIAS = 76  # shared by N1..N6, [-4, -2]
GENES_INTER_BIAS = slice(77, 82)  # N7..N11, [-5, 5]
GENE_ETA_BIAS = 82  # N14, [-5, 5]
GENE_GAIN = 83  # g, [1, 13]


def _lin(gene: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return lo + (hi - lo) * gene


@dataclass
class Network:
    """Decoded CTRNN parameters for a batch of genotypes (leading axes ...)."""

    w_sensory_inter: np.ndarray  # (..., 6, 5)  [source, target]
    w_inter_inter: np.ndarray  # (..., 5, 5)
    w_inter_output: np.ndarray  # (..., 5, 3)
    tau: np.ndarray  # (..., 14) s
    bias: np.ndarray  # (..., 14); N12, N13 have none (0)
    gain: np.ndarray  # (...)

    def take(self, index: np.ndarray) -> Network:
        """The networks at `index` along the first batch axis (e.g. one per trial)."""
        return Network(*(getattr(self, f)[index] for f in self.__dataclass_fields__))


def decode(genes: np.ndarray) -> Network:
    """Map genes in [0, 1] to network parameters (docs/model.md, Controller), vectorised."""
    genes = np.asarray(genes, dtype=float)
    if genes.shape[-1] != N_GENES:
        raise ValueError(f"a genotype has {N_GENES} genes, got {genes.shape[-1]}")
    lead = genes.shape[:-1]
    w_si = _lin(genes[..., GENES_SENSORY_INTER], -6.0, 6.0).reshape(*lead, 6, 5)
    w_ii = _lin(genes[..., GENES_INTER_INTER], -10.0, 10.0).reshape(*lead, 5, 5)
    w_io = _lin(genes[..., GENES_INTER_OUTPUT], -10.0, 10.0).reshape(*lead, 5, 3)
    tau = np.full((*lead, N_NEURONS), TAU_FIXED)
    tau_genes = 10.0 ** (-1.0 + 2.3 * genes[..., GENES_TAU])
    tau[..., INTER] = tau_genes[..., :5]
    tau[..., 13] = tau_genes[..., 5]
    bias = np.zeros((*lead, N_NEURONS))
    bias[..., SENSORY] = _lin(genes[..., GENE_SENSORY_BIAS], -4.0, -2.0)[..., None]
    bias[..., INTER] = _lin(genes[..., GENES_INTER_BIAS], -5.0, 5.0)
    bias[..., 13] = _lin(genes[..., GENE_ETA_BIAS], -5.0, 5.0)
    gain = _lin(genes[..., GENE_GAIN], 1.0, 13.0)
    return Network(w_si, w_ii, w_io, tau, bias, gain)


def sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _sigmoid_inplace(x: np.ndarray) -> np.ndarray:
    """`sigmoid` written into x: the same four operations (negate, exp, 1 + e, 1 / that)."""
    np.negative(x, out=x)
    np.exp(x, out=x)
    np.add(1.0, x, out=x)
    np.divide(1.0, x, out=x)
    return x


def ctrnn_step(y: np.ndarray, inputs: np.ndarray, net: Network, dt: float = DT) -> np.ndarray:
    """One forward-Euler step of Eq. 3, strictly: all derivatives at the state y of the cycle start.

    Args:
      y: (..., R, 14) cell potentials (R robots share their trial's network).
      inputs: (..., R, 6) sensory perturbations I.
      net: parameters with batch axes (...) matching y's leading axes.

    Returns:
      the new (..., R, 14) potentials. Sensory: y + dt/tau (-y + g I); inter: fed by every
      sensory and interneuron firing rate sigma(y + beta); outputs: fed by the interneurons.
    """
    # The operations of Eq. 3 as written (sigma, the weighted sums, y + dt/tau (drive - y)),
    # element by element in the same order, done in place in two work arrays: no temporaries.
    rate = np.add(y, net.bias[..., None, :])
    _sigmoid_inplace(rate)
    drive = np.empty_like(y)
    np.multiply(net.gain[..., None, None], inputs, out=drive[..., SENSORY])
    drive[..., INTER] = rate[..., SENSORY] @ net.w_sensory_inter
    drive[..., INTER] += rate[..., INTER] @ net.w_inter_inter
    drive[..., OUTPUT] = rate[..., INTER] @ net.w_inter_output
    np.subtract(drive, y, out=drive)
    np.multiply(dt / net.tau[..., None, :], drive, out=drive)
    np.add(y, drive, out=drive)
    return drive


def motor_outputs(y: np.ndarray, net: Network) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds (..., R, 2) in m/s and emitted intensity eta (..., R) from the potentials.

    speed = -0.065 + 0.13 sigma(y12 or y13) (no bias); eta = sigma(y14 + beta14).
    """
    wheels = _sigmoid_inplace(np.array(y[..., 11:13]))
    np.multiply(2.0 * MAX_WHEEL_SPEED, wheels, out=wheels)
    np.add(-MAX_WHEEL_SPEED, wheels, out=wheels)
    eta = _sigmoid_inplace(np.add(y[..., 13], net.bias[..., None, 13]))
    return wheels, eta


class CTRNN:
    """The paper's controller through the engine's protocol: `ctrnn_step` then `motor_outputs`,
    its state the 14 cell potentials of every robot."""

    name = "ctrnn"
    n_params = N_GENES

    def decode(self, params: np.ndarray) -> Network:
        return decode(params)

    def initial_state(self, n_trials: int, n_robots: int) -> np.ndarray:
        return np.zeros((n_trials, n_robots, N_NEURONS))

    def step(self, state, inputs, params, kinds):
        y = ctrnn_step(state, inputs, params)
        wheels, eta = motor_outputs(y, params)
        return y, wheels, eta


# ----------------------------------------------------------------------------------------------
# Genotype files
class GenotypeError(ValueError):
    """A genotype file or array that cannot be used."""


def validate_genes(genes: Any, source: str = "genotype") -> np.ndarray:
    """Return genes as a float array of 84 values in [0, 1], or raise GenotypeError saying why.

    Strict: a gene must be a number; a string ("0.5") or a boolean (true) is refused like NaN
    and 1.5 are, rather than being converted.
    """
    if isinstance(genes, list | tuple):
        for i, x in enumerate(genes):
            if isinstance(x, bool | np.bool_) or not isinstance(x, int | float | np.number):
                raise GenotypeError(f"{source}: gene {i} = {x!r} is not a number")
    elif isinstance(genes, np.ndarray) and genes.dtype.kind not in "fiu":
        raise GenotypeError(f"{source}: genes must be numbers, not an array of {genes.dtype}")
    try:
        arr = np.asarray(genes, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GenotypeError(f"{source}: genes must be numbers ({exc})") from None
    if arr.ndim != 1 or arr.size != N_GENES:
        raise GenotypeError(f"{source}: expected {N_GENES} genes, found {arr.size}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise GenotypeError(f"{source}: gene {bad} is not finite")
    if np.any((arr < 0.0) | (arr > 1.0)):
        bad = int(np.flatnonzero((arr < 0.0) | (arr > 1.0))[0])
        raise GenotypeError(f"{source}: gene {bad} = {float(arr[bad])!r} is outside [0, 1]")
    return arr


def load_genotype(path: str | Path) -> tuple[np.ndarray, dict]:
    """Read a genotype JSON file: {"genes": [84 floats in [0, 1]], ...free metadata}."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise GenotypeError(f"{path}: no such file") from None
    except OSError as exc:
        raise GenotypeError(f"{path}: cannot read ({exc.strerror})") from None
    if not text.strip():
        raise GenotypeError(f'{path}: empty file (a genotype is {{"genes": [84 numbers]}})')
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise GenotypeError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(obj, dict) or "genes" not in obj:
        raise GenotypeError(f'{path}: expected a JSON object with a "genes" list')
    genes = validate_genes(obj["genes"], source=str(path))
    meta = {k: v for k, v in obj.items() if k != "genes"}
    return genes, meta


def genotype_document(genes: np.ndarray, **meta: Any) -> dict:
    """The JSON object of a genotype file."""
    genes = validate_genes(genes)
    doc = {"genes": [float(x) for x in genes]}
    for key, value in meta.items():
        doc[key] = value
    return doc


def save_genotype(path: str | Path, genes: np.ndarray, **meta: Any) -> None:
    """Write a genotype file atomically (the old file, if any, survives a crash)."""
    from swarmjoco.io import atomic_write_text

    doc = genotype_document(genes, **meta)
    atomic_write_text(Path(path), json.dumps(doc, indent=1, allow_nan=False) + "\n")
