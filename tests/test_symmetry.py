"""Mirror-symmetric genotypes (swarmjoco.symmetry): the gene pairing, and the mirror image of a
trial (docs/model.md, Mirror-symmetric genotypes)."""

import numpy as np
import pytest

from swarmjoco import symmetry as sym
from swarmjoco.controllers import ctrnn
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
    net = ctrnn.decode(genes)
    y = np.zeros((3, ctrnn.N_NEURONS))
    poses, etas = [], []
    for _ in range(cycles):
        y = ctrnn.ctrnn_step(y, ph.inputs(), net)
        wheels, eta = ctrnn.motor_outputs(y, net)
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


def test_the_postevaluation_starts_map_onto_themselves():
    """Mirrored (x -> -x), each start P_k is a start P_k' with R_AL (robot 2) at the mirrored
    place and the two R_IRs (interchangeable) on the other two: P1..P12 as a set is symmetric."""
    from swarmjoco import task as tk

    def places(k):
        a = np.deg2rad(tk.start_angles(k))
        return np.round(0.12 * np.stack([np.cos(a), np.sin(a)], axis=-1), 12)

    images = []
    for k in range(12):
        p = places(k) * np.array([-1.0, 1.0])
        match = [
            j
            for j in range(12)
            if np.allclose(places(j)[2], p[2])
            and {tuple(r) for r in places(j)[:2]} == {tuple(r) for r in np.round(p[:2], 12)}
        ]
        assert len(match) == 1, k
        images.append(match[0])
    assert sorted(images) == list(range(12))
    # an N-pointing triangle with R_AL on its north vertex (P1) is its own mirror image
    assert images[0] == 0


# ----------------------------------------------------------------------------------------------
# Searching mirror-symmetric genotypes (symmetry = "mirror")
def _tiny(**kw):
    from swarmjoco import evolution as evo

    base = dict(population=6, cycles=30, generations=3, seed=7, validation_interval=0.07,
                validation_repeats=1, validation_cycles=40, symmetry="mirror")  # fmt: skip
    return evo.build_settings(None, {**base, **kw})


@pytest.mark.parametrize("algorithm", ["ga", "cmaes", "openai-es"])
def test_every_optimiser_evaluates_and_writes_only_symmetric_genotypes(tmp_path, algorithm):
    from swarmjoco import evolution as evo

    evo.evolve(tmp_path, _tiny(algorithm=algorithm), progress=False)
    run = tmp_path / "run-00"
    st = evo.load_checkpoint(run / evo.CHECKPOINT)
    assert st.evaluated.shape == (6, 84)
    assert all(sym.is_symmetric(row) for row in st.evaluated)
    assert st.evaluated.min() >= 0.0 and st.evaluated.max() <= 1.0
    for name in (evo.BEST, evo.CHAMPION):
        genes, meta = ctrnn.load_genotype(run / name)
        assert sym.is_symmetric(genes)
    assert meta["config"]["symmetry"] == "mirror"
    assert all(sym.is_symmetric(np.array(d["genes"])) for d in evo.read_log(run / evo.LOG))
    assert st.identity["symmetry"] == "mirror"


def test_the_optimisers_search_the_46_free_genes():
    from swarmjoco import evolution as evo
    from swarmjoco.evolution.optimisers import make_algorithm

    p = evo.EvolutionParams(algorithm="cmaes", symmetry="mirror")
    assert p.population == 4 + int(3 * np.log(46)) == 15  # pycma's default for 46 dimensions
    algo = make_algorithm(p)
    assert algo.init(seed=1).strategy.N == 46
    ga = make_algorithm(evo.EvolutionParams(symmetry="mirror"))
    assert ga.init(seed=1).population.shape == (80, 46)
    # the paper's setting leaves the key out of the identity, so earlier runs resume
    assert "symmetry" not in evo.EvolutionParams().identity(0)
    assert evo.EvolutionParams().population == 80
    assert evo.EvolutionParams(algorithm="cmaes").population == 17


def test_an_initial_genotype_starts_from_its_symmetric_projection(tmp_path):
    from swarmjoco import evolution as evo
    from swarmjoco.evolution.optimisers import make_algorithm

    genes = np.linspace(0.0, 1.0, 84)
    p = evo.EvolutionParams(algorithm="openai-es", symmetry="mirror", initial_genotype=tuple(genes))
    algo = make_algorithm(p)
    centre = algo.init(seed=2).centre
    assert centre.shape == (46,)
    # gene 0 (N1 -> N7) is tied to gene 16 (N4 -> N8): the centre starts at their mean
    assert centre[0] == pytest.approx((genes[0] + genes[16]) / 2)


def test_symmetric_runs_resume_and_shard_identically(tmp_path):
    from swarmjoco import evolution as evo

    evo.evolve(tmp_path / "a", _tiny(algorithm="cmaes", generations=2), progress=False)
    evo.evolve(tmp_path / "a", _tiny(algorithm="cmaes", generations=4), progress=False)
    with evo.evaluation_map(workers=2) as m:
        evo.evolve(tmp_path / "b", _tiny(algorithm="cmaes", generations=4), map=m, progress=False)
    la = [{k: v for k, v in d.items() if k not in evo.TIMING_KEYS and k != "validation"}
          for d in evo.read_log(tmp_path / "a" / "run-00" / evo.LOG)]  # fmt: skip
    lb = [{k: v for k, v in d.items() if k not in evo.TIMING_KEYS and k != "validation"}
          for d in evo.read_log(tmp_path / "b" / "run-00" / evo.LOG)]  # fmt: skip
    assert la == lb and len(la) == 4


def test_a_bad_symmetry_is_refused_with_one_line(tmp_path, capsys):
    from swarmjoco import cli

    cfg = tmp_path / "c.toml"
    cfg.write_text('symmetry = "left"\n')
    assert cli.main(["evolve", "--out", str(tmp_path / "o"), "--config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "symmetry must be one of none, mirror, release, not 'left'" in err[0]
    assert not (tmp_path / "o").exists()
