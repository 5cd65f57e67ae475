"""Tests of the Genesio–Tesi reference generator and of its dynamics classification."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tlfm_ros.core.chaos import _rk4_tangent, classify, largest_lyapunov
from tlfm_ros.core.reference import PRESETS, GenesioTesi, from_params, genesio_tesi

Y0 = (0.1, 0.1, 0.002)  # paper, below eq. (45)
PAPER = PRESETS["paper"]
CHAOTIC = PRESETS["chaotic"]


def test_presets_are_the_sources():
    assert PAPER == (-1.1, -1.2, -0.5)
    a, b, c = 0.44, 1.1, 1.0  # Genesio & Tesi 1992: y3' = -c y1 - b y2 - a y3 + y1²
    assert CHAOTIC == (-c, -b, -a)


def test_vector_field_matches_eq45():
    # p3 y3 + p2 y2 + p1 y1 + y1², worked by hand
    np.testing.assert_allclose(genesio_tesi(Y0, PAPER),
                               [0.1, 0.002, -0.001 - 0.12 - 0.11 + 0.01], rtol=0, atol=1e-15)
    np.testing.assert_allclose(genesio_tesi([1.0, -2.0, 3.0], PAPER),
                               [-2.0, 3.0, -1.5 + 2.4 - 1.1 + 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(genesio_tesi([-0.5, 0.0, 0.0], (2.0, 0.0, 0.0)),
                               [0.0, 0.0, -1.0 + 0.25], rtol=0, atol=1e-15)
    batch = genesio_tesi(np.array([[0.1, 1.0], [0.1, -2.0], [0.002, 3.0]]), PAPER)
    np.testing.assert_allclose(batch[2], [-0.221, 0.8], rtol=0, atol=1e-15)


def test_first_step_follows_vector_field():
    gen = GenesioTesi(dt=1e-4)
    gen.step()
    slope = (gen.state - np.array(Y0)) / gen.dt
    np.testing.assert_allclose(slope, genesio_tesi(Y0, PAPER), rtol=0, atol=1e-4)


def test_rk4_is_fourth_order():
    fine = GenesioTesi(CHAOTIC, (0.5, -0.3, 0.8), dt=1e-3).at_step(1000)
    errors = []
    for dt, n in ((0.1, 10), (0.05, 20), (0.025, 40)):
        yd, yd_dot, yd_ddot = GenesioTesi(CHAOTIC, (0.5, -0.3, 0.8), dt=dt).at_step(n)
        errors.append(max(abs(yd[0] - fine[0][0]), abs(yd_dot[0] - fine[1][0]),
                          abs(yd_ddot[0] - fine[2][0])))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 14.5) & (ratios < 17.5)), ratios


def test_at_step_bit_identical_to_stepping():
    gen = GenesioTesi(PAPER, Y0, scale=(1.0, 0.5), offset=(0.0, 0.2))
    stepped = []
    for _ in range(3000):
        stepped.append(gen.sample())
        gen.step()
    other = GenesioTesi(PAPER, Y0, scale=(1.0, 0.5), offset=(0.0, 0.2))
    for k in (0, 1, 1234, 2999, 17, 17, 0, 2500):  # forward, backward (replay), repeated
        got = other.at_step(k)
        assert other.k == k
        for a, b in zip(got, stepped[k]):
            assert a.tobytes() == b.tobytes()
    other.reset()
    assert other.k == 0 and other.state.tobytes() == np.array(Y0).tobytes()
    t, y = other.trajectory(2999)
    assert other.k == 0
    assert t[2999] == 2999 * 1e-3
    np.testing.assert_array_equal(y[:, 0], [s[0][0] for s in stepped])
    np.testing.assert_array_equal(y[:, 2], [s[2][0] for s in stepped])
    with pytest.raises(ValueError, match="k:"):
        other.at_step(-1)


def test_sample_scale_and_offset():
    gen = GenesioTesi(scale=(2.0, -0.5), offset=(0.3, -0.1))
    yd, yd_dot, yd_ddot = gen.sample()
    np.testing.assert_array_equal(yd, [0.3 + 2.0 * 0.1, -0.1 - 0.5 * 0.1])
    np.testing.assert_array_equal(yd_dot, [0.2, -0.05])
    np.testing.assert_array_equal(yd_ddot, [0.004, -0.001])
    assert yd.shape == yd_dot.shape == yd_ddot.shape == (2,)


def test_paper_preset_is_a_period4_limit_cycle():
    r = classify(PAPER, Y0)
    assert r["verdict"] == "periodic/limit cycle"
    assert abs(r["lyapunov"]) < 0.001
    assert r["order"] == 4
    assert r["period"] == pytest.approx(23.11, abs=0.01)
    assert r["pseudo_period"] == pytest.approx(5.778, abs=0.005)
    np.testing.assert_allclose(r["section_y1"], [0.642, 0.670, 1.046, 1.057], atol=0.002)
    # On the attractor the orbit is narrower than docs/control.md's y1 in [-0.50, 1.08],
    # y2 in [-0.65, 0.91]; those are the extremes of the transient (next test).
    expected = {"y1": (-0.486, 1.057), "y2": (-0.625, 0.890), "y3": (-0.840, 0.928)}
    for key, (lo, hi) in expected.items():
        assert r["ranges"][key] == pytest.approx((lo, hi), abs=0.002), key


def test_paper_preset_ranges_from_rest():
    _, y = GenesioTesi().trajectory(60_000)  # 60 s from y(0), transient included
    np.testing.assert_allclose(y.min(axis=0)[:2], [-0.4976, -0.6525], atol=5e-4)
    np.testing.assert_allclose(y.max(axis=0)[:2], [1.0800, 0.9083], atol=5e-4)


def test_lyapunov_exponents():
    assert abs(largest_lyapunov(PAPER, Y0)) < 0.01
    chaotic = largest_lyapunov(CHAOTIC, Y0)
    assert 0.07 < chaotic < 0.13
    # converged: doubling the averaging time moves the estimate by < 0.005 1/s
    assert abs(largest_lyapunov(CHAOTIC, Y0, duration_s=4000) - chaotic) < 0.005
    assert abs(largest_lyapunov(CHAOTIC, (0.5, 0.0, 0.1)) - chaotic) < 0.01
    assert abs(largest_lyapunov(PAPER, Y0, duration_s=1000)) < 0.002


def test_lyapunov_at_an_equilibrium_is_the_jacobian_spectral_abscissa():
    # y = 0 is an exact fixed point, so the exponent is max Re eig of the linearisation.
    for p in (PAPER, CHAOTIC, (-1.0, -2.0, -2.0)):
        abscissa = max(np.roots([1.0, -p[2], -p[1], -p[0]]).real)
        lam = largest_lyapunov(p, (0.0, 0.0, 0.0), transient_s=20, duration_s=1000)
        assert lam == pytest.approx(abscissa, abs=0.003), p


def test_tangent_matches_finite_difference():
    y, v = np.array([0.4, -0.2, 0.7]), np.array([0.3, -1.0, 0.5])
    eps, h = 1e-6, 1e-3
    plus, minus = y + eps * v, y - eps * v
    for _ in range(2000):
        for state in (plus, minus):
            _rk4_tangent(state, np.zeros(3), *CHAOTIC, h)
        _rk4_tangent(y, v, *CHAOTIC, h)
    np.testing.assert_allclose(v, (plus - minus) / (2 * eps), rtol=1e-6)


def test_classify_other_verdicts():
    chaotic = classify(CHAOTIC, Y0)
    assert chaotic["verdict"] == "chaotic" and chaotic["order"] is None
    assert classify(PAPER, (3.0, 0.0, 0.0))["verdict"] == "divergent"
    assert largest_lyapunov(PAPER, (3.0, 0.0, 0.0)) == math.inf
    stable = classify((-1.0, -2.0, -2.0), Y0, transient_s=50, duration_s=200)
    assert stable["verdict"] == "equilibrium"
    assert stable["lyapunov"] == pytest.approx(-0.5, abs=0.02)


def test_from_params():
    gen = from_params({"preset": "chaotic", "initial_state": [0.2, 0.0, 0.0],
                       "scale": [1.0, 0.5], "offset": [0.0, 0.1]}, dt=5e-4)
    assert gen.coefficients == CHAOTIC and gen.dt == 5e-4
    assert gen.initial_state == (0.2, 0.0, 0.0)
    np.testing.assert_array_equal(gen.sample()[0], [0.2, 0.2])
    custom = from_params({"preset": "custom", "coefficients": [-1, -2, -2]}, dt=1e-3)
    assert custom.coefficients == (-1.0, -2.0, -2.0)
    assert from_params({"preset": "paper", "coefficients": list(PAPER)}, 1e-3).coefficients \
        == PAPER
    default = from_params({}, 1e-3)
    assert default.coefficients == PAPER and default.initial_state == Y0


@pytest.mark.parametrize("section, key", [
    ({"preset": "lorenz"}, "reference.preset"),
    ({"preset": "custom"}, "reference.coefficients"),
    ({"preset": "custom", "coefficients": [1.0, 2.0]}, "reference.coefficients"),
    ({"preset": "paper", "coefficients": [-1.0, -1.1, -0.44]}, "reference.coefficients"),
    ({"initial_state": [0.1, 0.1]}, "reference.initial_state"),
    ({"initial_state": [0.1, float("nan"), 0.0]}, "reference.initial_state"),
    ({"initial_state": "0.1 0.1 0.0"}, "reference.initial_state"),
    ({"scale": [1.0, float("inf")]}, "reference.scale"),
    ({"offset": 0.0}, "reference.offset"),
    ({"ofset": [0.0, 0.0]}, "reference.ofset"),
])
def test_from_params_errors_name_the_key(section, key):
    with pytest.raises(ValueError, match=f"^{key.replace('.', '[.]')}:"):
        from_params(section, dt=1e-3)


def test_from_params_rejects_bad_dt():
    with pytest.raises(ValueError, match="dt"):
        from_params({}, dt=0.0)


def test_numba_cache_dir_is_used(tmp_path):
    root = Path(__file__).resolve().parents[3]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), PYTHONPATH=str(root))
    script = ("from tlfm_ros.core import chaos as c, reference as r\n"
              "c.largest_lyapunov(r.PRESETS['paper'], (0.1, 0.1, 0.002), duration_s=1.0)\n"
              "print(sum(c._lyapunov_kernel.stats.cache_hits.values()))\n")
    runs = [subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    assert list(tmp_path.rglob("*_lyapunov_kernel*.nbi"))
    assert runs == [["0"], ["1"]]
