"""CTRNN and genotype checks against numbers worked out by hand (docs/model.md, Controller)."""

import json
import math

import numpy as np
import pytest

from swarmjoco.controllers import ctrnn


def sig(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


@pytest.mark.parametrize(
    "gene, w_si, w_ii, tau, b_s, b_i, gain",
    [
        (0.0, -6.0, -10.0, 0.1, -4.0, -5.0, 1.0),
        (0.5, 0.0, 0.0, 10**0.15, -3.0, 0.0, 7.0),
        (1.0, 6.0, 10.0, 10**1.3, -2.0, 5.0, 13.0),
    ],
)
def test_decoding_range_ends_and_midpoints(gene, w_si, w_ii, tau, b_s, b_i, gain):
    net = ctrnn.decode(np.full(84, gene))
    assert np.allclose(net.w_sensory_inter, w_si)
    assert np.allclose(net.w_inter_inter, w_ii)
    assert np.allclose(net.w_inter_output, w_ii)  # inter->output shares the [-10, 10] range
    assert np.allclose(net.tau[6:11], tau) and math.isclose(net.tau[13], tau)
    # sensory neurons and the motor neurons N12, N13 keep tau = 0.1 and have no gene
    assert np.allclose(net.tau[[0, 1, 2, 3, 4, 5, 11, 12]], 0.1)
    assert np.allclose(net.bias[:6], b_s) and np.allclose(net.bias[6:11], b_i)
    assert math.isclose(net.bias[13], b_i) and net.bias[11] == 0.0 and net.bias[12] == 0.0
    assert math.isclose(float(net.gain), gain)


def test_gene_layout_source_is_the_slow_index():
    genes = np.full(84, 0.5)
    genes[5 * 2 + 3] = 1.0  # sensory 2 -> inter 3: +6
    genes[30 + 5 * 4 + 1] = 0.0  # inter 4 -> inter 1: -10
    genes[55 + 3 * 1 + 2] = 1.0  # inter 1 -> output 2 (N14): +10
    genes[75] = 0.0  # sixth decay constant belongs to N14: tau 0.1
    net = ctrnn.decode(genes)
    assert net.w_sensory_inter[2, 3] == 6.0 and np.count_nonzero(net.w_sensory_inter) == 1
    assert net.w_inter_inter[4, 1] == -10.0 and np.count_nonzero(net.w_inter_inter) == 1
    assert net.w_inter_output[1, 2] == 10.0 and np.count_nonzero(net.w_inter_output) == 1
    assert math.isclose(net.tau[13], 0.1)


def test_one_euler_step_by_hand():
    # All weights 0 (gene 0.5) except sensory N1 -> N7 (gene 0: 0.75 -> +3) and N7 -> N12
    # (gene 55: 1.0 -> +10). Gain gene 0.25 -> g = 4. Taus of inter and N14 at gene 0.5.
    genes = np.full(84, 0.5)
    genes[0] = 0.75
    genes[55] = 1.0
    genes[83] = 0.25
    net = ctrnn.decode(genes)
    y0 = np.zeros((1, 3, 14))
    inputs = np.zeros((1, 3, 6))
    inputs[0, :, 0] = 0.5
    y1 = ctrnn.ctrnn_step(y0, inputs, net)[0, 0]
    # sensory: dt/tau = 1, so y = g I = 2.0
    assert math.isclose(y1[0], 2.0)
    # N7: derivative at the old state: sensory firing sigma(0 + beta_s) = sigma(-3)
    tau_i = 10**0.15
    d7 = 3.0 * sig(-3.0)
    assert math.isclose(y1[6], 0.1 / tau_i * d7, rel_tol=1e-12)
    # N12: fed by sigma(y7 + 0) at the old state = 0.5, weight 10, dt/tau = 1 -> 5
    assert math.isclose(y1[11], 5.0)
    assert y1[12] == 0.0
    # N14: 0 + (0.1/tau)(0 - 0) = 0
    assert y1[13] == 0.0
    wheels, eta = ctrnn.motor_outputs(ctrnn.ctrnn_step(y0, inputs, net), net)
    assert math.isclose(wheels[0, 0, 0], -0.065 + 0.13 * sig(5.0))
    assert math.isclose(wheels[0, 0, 1], -0.065 + 0.13 * 0.5)
    assert math.isclose(eta[0, 0], sig(0.0 + 0.0))
    # Second step: N7 now sees sigma(2 - 3) (a sensory value reaches the interneurons one
    # cycle later) and its own potential decays.
    y2 = ctrnn.ctrnn_step(ctrnn.ctrnn_step(y0, inputs, net), inputs, net)[0, 0]
    y7 = 0.1 / tau_i * d7
    expected = y7 + 0.1 / tau_i * (3.0 * sig(-1.0) - y7)
    assert math.isclose(y2[6], expected, rel_tol=1e-12)
    # N12 at step 2 uses sigma(y7 at step 1): 10 * sigma(y7)
    assert math.isclose(y2[11], 10.0 * sig(y7), rel_tol=1e-12)


def test_batch_of_networks_matches_each_alone():
    rng = np.random.default_rng(3)
    genes = rng.uniform(size=(5, 84))
    nets = ctrnn.decode(genes)
    y = rng.normal(size=(5, 3, 14))
    inputs = rng.uniform(size=(5, 3, 6))
    together = ctrnn.ctrnn_step(y, inputs, nets)
    for k in range(5):
        alone = ctrnn.ctrnn_step(y[k : k + 1], inputs[k : k + 1], ctrnn.decode(genes[k : k + 1]))
        assert np.array_equal(together[k], alone[0])


def test_genotype_file_roundtrip_and_rejections(tmp_path):
    genes = np.linspace(0, 1, 84)
    path = tmp_path / "g.json"
    ctrnn.save_genotype(path, genes, fitness=12.5, seed=3)
    loaded, meta = ctrnn.load_genotype(path)
    assert np.array_equal(loaded, genes) and meta == {"fitness": 12.5, "seed": 3}

    def bad(text: str, message: str) -> None:
        p = tmp_path / "bad.json"
        p.write_text(text)
        with pytest.raises(ctrnn.GenotypeError, match=message):
            ctrnn.load_genotype(p)

    bad(json.dumps({"genes": [0.5] * 83}), "expected 84 genes, found 83")
    bad(json.dumps({"genes": [0.5] * 83 + [1.5]}), "gene 83 = 1.5 is outside")
    bad(json.dumps({"genes": [0.5] * 83 + [-0.1]}), "outside")
    bad('{"genes": [' + ", ".join(["0.5"] * 83) + ", NaN]}", "gene 83 is not finite")
    bad('{"genes": [0.5, ', "not valid JSON")
    bad(json.dumps([0.5] * 84), 'JSON object with a "genes"')
    bad(json.dumps({"genes": ["a"] * 84}), "gene 0 = 'a' is not a number")
    with pytest.raises(ctrnn.GenotypeError, match="no such file"):
        ctrnn.load_genotype(tmp_path / "missing.json")


@pytest.mark.parametrize(
    "gene, shown",
    [("0.5", "'0.5'"), (True, "True"), (False, "False"), (None, "None"), ([0.5], r"\[0.5\]")],
)
def test_genotype_file_refuses_a_gene_that_is_not_a_number(tmp_path, gene, shown):
    """A string or a boolean gene is refused like NaN and 1.5, naming the gene (here gene 7)."""
    genes = [0.5] * 84
    genes[7] = gene
    p = tmp_path / "g.json"
    p.write_text(json.dumps({"genes": genes}))
    with pytest.raises(ctrnn.GenotypeError, match=rf"gene 7 = {shown} is not a number"):
        ctrnn.load_genotype(p)
    with pytest.raises(ctrnn.GenotypeError, match="not a number"):
        ctrnn.validate_genes(genes)
    with pytest.raises(ctrnn.GenotypeError, match="not an array of bool"):
        ctrnn.validate_genes(np.ones(84, dtype=bool))
    assert ctrnn.validate_genes([1, 0] * 42).tolist() == [1.0, 0.0] * 42  # integers are numbers
