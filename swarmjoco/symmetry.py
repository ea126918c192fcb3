"""Bilateral (mirror) symmetry of the genotype: the controllers that act alike on both sides.

The world is mirror-symmetric about the arena's north-south axis (x -> -x, docs/model.md,
Arena): Env. R is Env. L mirrored, the starts and the noise are drawn from mirror-symmetric
distributions, and every robot is left-right symmetric (IR_i mirrors IR_(14-i), AL1 at +67.5
degrees mirrors AL2 at -67.5, microphone S1 at +45 mirrors S2 at -45). A mirror image swaps the
network's inputs N1 <-> N4, N2 <-> N3 (IR: front-left/front-right, rear-left/rear-right; light:
AL1/AL2) and N5 <-> N6 (S2/S1), and its motors N12 <-> N13 (left/right wheel); N14 (eta) maps
to itself.

A genotype is *mirror-symmetric* when its network is unchanged by that swap together with a
fixed pairing of the interneurons (N7 <-> N8, N9 <-> N10, N11 on its own): every weight equals
the weight between the mirrored neurons, and every decay constant and bias its mirrored
neuron's. Such a controller does in a mirrored world exactly the mirror image of what it does in
the original one (up to the noise's draws), so its success in Env. R equals its success in
Env. L: it cannot make one turn only. It is still a genotype of the paper's model (84 genes,
the same network), one whose genes are tied in pairs. Of its 84 genes 46 are free (docs/model.md,
Mirror-symmetric genotypes). Bilaterally symmetric CTRNNs are common in evolutionary robotics
for this reason (e.g. Beer's chemotaxis and categorical-perception agents).

A mirror-symmetric group can be *released* into the whole genotype space without changing its
coordinates' meaning: in the release coordinates (`release_coordinates`) a genotype is its
symmetric part (the 46 pair means, `contract`) and its antisymmetric part (the 38 half-differences
of the tied pairs, shifted by 0.5 into [0, 1]); a symmetric genotype has every antisymmetric
coordinate at 0.5. A search in these coordinates can take smaller steps in the 38 directions that
break the symmetry than in the 46 that keep it (docs/search.md, The release).

Everything here is index bookkeeping on the gene layout of `swarmjoco.controllers.ctrnn`.
"""

from __future__ import annotations

import numpy as np

from swarmjoco.controllers import ctrnn

# The mirror image of each neuron, 0-based within its layer (docs/model.md, Controller).
MIRROR_SENSORY = (3, 2, 1, 0, 5, 4)  # N1 <-> N4, N2 <-> N3, N5 <-> N6
MIRROR_INTER = (1, 0, 3, 2, 4)  # N7 <-> N8, N9 <-> N10, N11
MIRROR_OUTPUT = (1, 0, 2)  # N12 <-> N13 (left/right wheel), N14 (eta)

# none: all 84 genes (the paper's); mirror: the 46 free genes of mirror-symmetric genotypes;
# release: all 84 genes in the release coordinates (CMA-ES only: a smaller initial step in the
# antisymmetric directions, params.release_ratio)
SYMMETRIES = ("none", "mirror", "release")


def _gene_mirror() -> np.ndarray:
    """perm[k]: the gene that gene k becomes in the mirror image of the network."""
    perm = np.arange(ctrnn.N_GENES)
    si, ii, io = MIRROR_SENSORY, MIRROR_INTER, MIRROR_OUTPUT
    for s in range(ctrnn.N_SENSORY):
        for i in range(ctrnn.N_INTER):
            perm[5 * s + i] = 5 * si[s] + ii[i]
    for j in range(ctrnn.N_INTER):
        for i in range(ctrnn.N_INTER):
            perm[30 + 5 * j + i] = 30 + 5 * ii[j] + ii[i]
    for j in range(ctrnn.N_INTER):
        for k in range(ctrnn.N_OUTPUT):
            perm[55 + 3 * j + k] = 55 + 3 * ii[j] + io[k]
    for i in range(ctrnn.N_INTER):
        perm[70 + i] = 70 + ii[i]  # decay constants of N7..N11; gene 75 (N14) is its own
        perm[77 + i] = 77 + ii[i]  # biases of N7..N11; 76 (sensory), 82 (N14), 83 (gain) own
    return perm


GENE_MIRROR = _gene_mirror()
# a gene's pair is {k, GENE_MIRROR[k]}; the smaller index stands for it in the free parameters
FREE_GENES = np.flatnonzero(np.arange(ctrnn.N_GENES) <= GENE_MIRROR)
N_FREE = len(FREE_GENES)  # 46
_POSITION = np.full(ctrnn.N_GENES, -1)
_POSITION[FREE_GENES] = np.arange(N_FREE)
# EXPAND[k]: the free parameter that gene k takes its value from
EXPAND = _POSITION[np.minimum(np.arange(ctrnn.N_GENES), GENE_MIRROR)]


def mirror(genes: np.ndarray) -> np.ndarray:
    """The mirror image of genotypes (..., 84): the controller that does the other side's turn."""
    genes = np.asarray(genes, dtype=float)
    out = np.empty_like(genes)
    out[..., GENE_MIRROR] = genes
    return out


def expand(free: np.ndarray) -> np.ndarray:
    """The mirror-symmetric genotypes (..., 84) of free parameters (..., 46)."""
    free = np.asarray(free, dtype=float)
    if free.shape[-1] != N_FREE:
        n = free.shape[-1]
        raise ValueError(f"a mirror-symmetric genotype has {N_FREE} free genes, got {n}")
    return free[..., EXPAND]


def contract(genes: np.ndarray) -> np.ndarray:
    """The free parameters (..., 46) of the symmetric genotype nearest to `genes` (..., 84).

    Each pair of tied genes becomes its mean (the least-squares projection onto the symmetric
    genotypes); for a symmetric genotype this gives back exactly its own genes.
    """
    genes = np.asarray(genes, dtype=float)
    paired = genes[..., GENE_MIRROR[FREE_GENES]]
    own = genes[..., FREE_GENES]
    return np.where(paired == own, own, 0.5 * (own + paired))


def is_symmetric(genes: np.ndarray) -> bool:
    """Whether a genotype (84,) equals its mirror image exactly."""
    genes = np.asarray(genes, dtype=float)
    return bool(np.array_equal(genes, genes[GENE_MIRROR]))


# the tied pairs {k, GENE_MIRROR[k]} with k < GENE_MIRROR[k] (38), by their smaller gene
PAIR_LOW = np.flatnonzero(np.arange(ctrnn.N_GENES) < GENE_MIRROR)
PAIR_HIGH = GENE_MIRROR[PAIR_LOW]
N_ANTISYMMETRIC = len(PAIR_LOW)  # 38 = 84 - 46


def release_coordinates(genes: np.ndarray) -> np.ndarray:
    """The release coordinates (..., 84) of genotypes (..., 84) in [0, 1]: the 46 free genes of
    the nearest symmetric genotype (`contract`), then for each tied pair (k, m) in PAIR_LOW
    order 0.5 + (gene_k - gene_m) / 2, all in [0, 1]; a symmetric genotype's last 38 are 0.5."""
    genes = np.asarray(genes, dtype=float)
    half = 0.5 * (genes[..., PAIR_LOW] - genes[..., PAIR_HIGH])
    return np.concatenate([contract(genes), 0.5 + half], axis=-1)


def from_release_coordinates(y: np.ndarray) -> np.ndarray:
    """The genotypes (..., 84) of release coordinates (..., 84): each tied pair (k, m) at its
    symmetric value plus and minus its half-difference y - 0.5, clipped to [0, 1] (the inverse
    of `release_coordinates` on genotypes in [0, 1])."""
    y = np.asarray(y, dtype=float)
    if y.shape[-1] != ctrnn.N_GENES:
        raise ValueError(f"release coordinates are {ctrnn.N_GENES} numbers, got {y.shape[-1]}")
    genes = expand(y[..., :N_FREE])
    half = y[..., N_FREE:] - 0.5
    genes[..., PAIR_LOW] += half
    genes[..., PAIR_HIGH] -= half
    return np.clip(genes, 0.0, 1.0)


def search_dimension(symmetry: str) -> int:
    """Genes an optimiser searches over: 84 (also in the release coordinates), or 46 for
    mirror-symmetric genotypes."""
    return N_FREE if symmetry == "mirror" else ctrnn.N_GENES
