"""Mirror-symmetric genotypes (swarmjoco.symmetry): the gene pairing, and the mirror image of a
trial (docs/model.md, Mirror-symmetric genotypes)."""

import numpy as np
import pytest

from swarmjoco import controller as ctl
from swarmjoco import symmetry as sym
from swarmjoco.physics import SwarmPhysics


def test_pairing_by_hand():
    m = sym.GENE_MIRROR
    # sensory N1 (s=0) -> inter N7 (i=0) is gene 0; its mirror is N4 (s=3) -> N8 (i=1): 5*3+1
    assert m[0] == 16
    # N5 (s=4, sound S2) -> N11 (i=4, its own mirror): gene 24 <-> N6 -> N11: gene 29
    assert m[24] == 29
    # N11 -> N11 (30 + 5*4 + 4 = 54) is its own mirror; N7 -> N9 (30 + 0 + 2) <-> N8 -> N10
    assert m[54] == 54 and m[32] == 30 + 5 * 1 + 3
    # N7 -> N12 (left wheel, 55) <-> N8 -> N13 (right wheel, 55 + 3 + 1); N11 -> N14 own
    assert m[55] == 59 and m[55 + 3 * 4 + 2] == 69
    # taus N7 <-> N8, N9 <-> N10, N11 and N14 own; biases likewise; sensory bias and gain own
    assert list(m[70:76]) == [71, 70, 73, 72, 74, 75]
    assert list(m[77:82]) == [78, 77, 80, 79, 81]
    assert m[76] == 76 and m[82] == 82 and m[83] == 83
    assert np.array_equal(m[m], np.arange(84))  # an involution
    # free genes: 15 + 13 + 8 + 4 + 1 + 3 + 1 + 1
    assert sym.N_FREE == 46


def test_expand_contract_mirror():
    rng = np.random.default_rng(0)
    z = rng.uniform(size=(3, sym.N_FREE))
    genes = sym.expand(z)
    assert genes.shape == (3, 84)
    for row in genes:
        assert sym.is_symmetric(row)
    assert np.array_equal(sym.contract(genes), z)
    a = rng.uniform(size=84)
    assert not sym.is_symmetric(a)
    b = sym.mirror(a)
    assert np.array_equal(sym.mirror(b), a)
    # the projection: each tied pair at its mean
    p = sym.expand(sym.contract(a))
    assert p[0] == pytest.approx(0.5 * (a[0] + a[16]))
    with pytest.raises(ValueError, match="46 free genes"):
        sym.expand(np.zeros(84))


def _mirrored(pose: np.ndarray) -> np.ndarray:
    out = pose.copy()
    out[:, 0] = -pose[:, 0]
    out[:, 2] = np.pi - pose[:, 2]
    return out


def _trajectory(genes: np.ndarray, env: str, pose: np.ndarray, cycles: int):
    ph = SwarmPhysics(env)
    ph.reset(pose)
    net = ctl.decode(genes)
    y = np.zeros((3, ctl.N_NEURONS))
    poses, etas = [], []
    for _ in range(cycles):
        y = ctl.ctrnn_step(y, ph.inputs(), net)
        wheels, eta = ctl.motor_outputs(y, net)
        ph.step(wheels, eta)
        poses.append(ph.pose())
        etas.append(eta)
    return np.array(poses), np.array(etas), ph.collisions


@pytest.mark.parametrize("seed", [1, 2])
def test_a_symmetric_controller_mirrors_its_trial(seed):
    """Noise off: a symmetric genotype from a mirrored start in the mirrored environment drives
    every robot along the mirror image of its path (x -> -x, heading -> pi - heading) and emits
    the same sound, cycle by cycle."""
    rng = np.random.default_rng(seed)
    genes = sym.expand(rng.uniform(size=sym.N_FREE))
    pose = np.array([[0.0, 0.12, -1.2], [0.104, -0.06, 2.9], [-0.104, -0.06, 0.4]])
    cycles = 300
    pl, el, cl = _trajectory(genes, "L", pose, cycles)
    pr, er, cr = _trajectory(genes, "R", _mirrored(pose), cycles)
    assert np.abs(pl - pl[0]).max() > 0.01  # the robots move
    np.testing.assert_allclose(pr[..., 0], -pl[..., 0], atol=1e-9)
    np.testing.assert_allclose(pr[..., 1], pl[..., 1], atol=1e-9)
    dh = np.angle(np.exp(1j * (pr[..., 2] - (np.pi - pl[..., 2]))))
    np.testing.assert_allclose(dh, 0.0, atol=1e-9)
    np.testing.assert_allclose(er, el, atol=1e-9)
    assert cl == cr


def test_an_asymmetric_controller_does_not():
    rng = np.random.default_rng(5)
    genes = rng.uniform(size=84)
    pose = np.array([[0.0, 0.12, -1.2], [0.104, -0.06, 2.9], [-0.104, -0.06, 0.4]])
    pl, _, _ = _trajectory(genes, "L", pose, 300)
    pr, _, _ = _trajectory(genes, "R", _mirrored(pose), 300)
    assert np.abs(pr[..., 0] + pl[..., 0]).max() > 1e-3
