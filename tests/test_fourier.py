"""Tests of the Fourier basis of the critic (Konidaris et al. 2011; I2NAC paper, section 5: order 7)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sb3_i2nac.fourier import (
    DEFAULT_MAX_FEATURES,
    FourierBasis,
    choose_coupling,
    fourier_coefficients,
    fourier_features,
    num_coupled_features,
)

PI = math.pi
PAPER_LOW = np.array([-PI, -15.0])
PAPER_HIGH = np.array([PI, 15.0])


# --- coefficients ------------------------------------------------------------------------------------------


def test_full_coefficients_order7_2d() -> None:
    c = fourier_coefficients(2, 7)
    assert c.shape == (64, 2)
    assert len({tuple(row) for row in c.tolist()}) == 64
    assert c.min() == 0 and c.max() == 7
    np.testing.assert_array_equal(c, np.round(c))
    np.testing.assert_array_equal(c[0], [0.0, 0.0])
    # every pair (i, j) in {0..7}^2 appears
    assert {tuple(int(v) for v in row) for row in c} == {(i, j) for i in range(8) for j in range(8)}


@pytest.mark.parametrize("dim,order", [(1, 0), (1, 5), (3, 2), (4, 1)])
def test_full_coefficients_count_and_order(dim: int, order: int) -> None:
    c = fourier_coefficients(dim, order)
    assert c.shape == ((order + 1) ** dim, dim)
    # lexicographic order, last dimension fastest: the same as a C-order index grid
    grid = np.indices((order + 1,) * dim).reshape(dim, -1).T
    np.testing.assert_array_equal(c, grid)


@pytest.mark.parametrize("coupling", [None, 1])
@pytest.mark.parametrize("order", [3, 7])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_fourier_features_equal_double_loop(dim: int, order: int, coupling: int | None) -> None:
    # the kernel's angle-addition recurrence (and its outer-product path for the full 2-D basis, and the
    # general path for a coupled one) against cos(pi c . x) summed by hand
    rng = np.random.default_rng(dim)
    c = fourier_coefficients(dim, order, coupling)
    x = rng.uniform(0.0, 1.0, size=(7, dim))
    got = fourier_features(x, c)
    assert got.shape == (7, c.shape[0])
    for b in range(x.shape[0]):
        for i in range(c.shape[0]):
            s = 0.0
            for j in range(dim):
                s += c[i, j] * x[b, j]
            assert got[b, i] == pytest.approx(math.cos(math.pi * s), abs=1e-13)
    # unbatched input
    np.testing.assert_allclose(fourier_features(x[0], c), got[0], rtol=0, atol=1e-14)
    # any leading batch shape
    np.testing.assert_allclose(
        fourier_features(x[:6].reshape(2, 3, dim), c), got[:6].reshape(2, 3, -1), rtol=0, atol=1e-14
    )


def test_fourier_features_1d_written_out() -> None:
    x = np.array([[0.0], [0.25], [0.5], [1.0]])
    got = fourier_features(x, fourier_coefficients(1, 3))
    expected = np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [1.0, math.sqrt(0.5), 0.0, -math.sqrt(0.5)],
            [1.0, 0.0, -1.0, 0.0],
            [1.0, -1.0, 1.0, -1.0],
        ]
    )
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("dim,order,k", [(2, 7, 1), (3, 3, 1), (3, 3, 2), (4, 7, 2), (4, 2, 3), (3, 2, 5)])
def test_coupled_coefficients(dim: int, order: int, k: int) -> None:
    c = fourier_coefficients(dim, order, coupling=k)
    expected_count = sum(math.comb(dim, j) * order**j for j in range(min(k, dim) + 1))
    assert num_coupled_features(dim, order, k) == expected_count
    assert c.shape == (expected_count, dim)
    assert np.all(np.count_nonzero(c, axis=1) <= k)
    brute = np.array(
        [row for row in itertools.product(range(order + 1), repeat=dim) if np.count_nonzero(row) <= k],
        dtype=np.float64,
    )
    np.testing.assert_array_equal(c, brute)
    np.testing.assert_array_equal(c[0], np.zeros(dim))


def test_num_coupled_features_hand_numbers() -> None:
    assert num_coupled_features(4, 7, 1) == 1 + 4 * 7  # 29
    assert num_coupled_features(4, 7, 2) == 29 + 6 * 49  # 323
    assert num_coupled_features(4, 7, 3) == 323 + 4 * 343  # 1695
    assert num_coupled_features(4, 7, 4) == 8**4
    assert num_coupled_features(2, 7, 2) == 64


def test_choose_coupling() -> None:
    assert DEFAULT_MAX_FEATURES == 1024
    assert choose_coupling(2, 7, "auto", 1024) is None  # the paper's 64-feature basis
    assert choose_coupling(4, 7, "auto", 1024) == 2  # CartPole-like: 4096 full, 1695 at k = 3, 323 at k = 2
    assert choose_coupling(4, 7, "auto", 1695) == 3
    assert choose_coupling(4, 7, "auto", 4096) is None
    assert choose_coupling(4, 7, 1, 1024) == 1
    assert choose_coupling(2, 7, None, 64) is None
    with pytest.raises(ValueError, match=r"max_fourier_features=20.*fourier_order"):
        choose_coupling(4, 7, "auto", 20)  # even coupling 1 has 29 features
    with pytest.raises(ValueError, match="max_fourier_features=1024"):
        choose_coupling(4, 7, 3, 1024)  # explicit coupling too large
    with pytest.raises(ValueError, match="max_fourier_features=63"):
        choose_coupling(2, 7, None, 63)  # explicit full basis too large
    with pytest.raises(ValueError, match="fourier_coupling"):
        choose_coupling(2, 7, "full", 1024)


def test_fourier_coefficients_bad_arguments() -> None:
    with pytest.raises(ValueError, match="fourier_order"):
        fourier_coefficients(2, -1)
    with pytest.raises(ValueError, match="fourier_coupling"):
        fourier_coefficients(2, 3, coupling=0)
    with pytest.raises(ValueError, match="dimension"):
        fourier_coefficients(0, 3)


# --- FourierBasis ------------------------------------------------------------------------------------------


def test_basis_on_paper_bounds() -> None:
    basis = FourierBasis(PAPER_LOW, PAPER_HIGH, order=7)
    assert basis.num_features == 64
    assert basis.coupling is None
    assert not basis.has_unbounded
    np.testing.assert_allclose(basis.normalize(PAPER_LOW), [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(basis.normalize(PAPER_HIGH), [1.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(basis.normalize(np.array([0.0, 0.0])), [0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(basis.normalize(np.array([PI / 2, -7.5])), [0.75, 0.25], atol=1e-15)
    # outside the bounds: clipped
    np.testing.assert_allclose(basis.normalize(np.array([10.0, -100.0])), [1.0, 0.0], atol=0)
    np.testing.assert_allclose(basis.normalize(np.array([-4.0, 16.0])), [0.0, 1.0], atol=0)
    # batched
    obs = np.array([[-PI, -15.0], [PI, 15.0], [0.0, 0.0]])
    np.testing.assert_allclose(basis.normalize(obs), [[0, 0], [1, 1], [0.5, 0.5]], atol=1e-15)
    # features at the low corner are all 1 (cos 0); at the midpoint cos(pi (i + j) / 2)
    np.testing.assert_allclose(basis.features(PAPER_LOW), np.ones(64), atol=1e-14)
    mid = basis.features(np.array([0.0, 0.0]))
    expected_mid = [math.cos(PI * (i + j) / 2) for i in range(8) for j in range(8)]
    np.testing.assert_allclose(mid, expected_mid, atol=1e-13)


def test_basis_features_equal_direct_formula() -> None:
    rng = np.random.default_rng(3)
    basis = FourierBasis(PAPER_LOW, PAPER_HIGH, order=7)
    obs = rng.uniform(PAPER_LOW * 1.2, PAPER_HIGH * 1.2, size=(9, 2))
    f_np = basis.features(obs)
    assert isinstance(f_np, np.ndarray) and f_np.dtype == np.float64
    assert f_np.shape == (9, 64)
    # direct: cos(pi c . x) with x = clip((s - low) / (high - low))
    x = np.clip((obs - PAPER_LOW) / (PAPER_HIGH - PAPER_LOW), 0.0, 1.0)
    direct = np.array([[math.cos(PI * (i * r[0] + j * r[1])) for i in range(8) for j in range(8)] for r in x])
    np.testing.assert_allclose(f_np, direct, rtol=0, atol=1e-12)


def test_basis_user_bounds_override() -> None:
    basis = FourierBasis(np.array([-np.inf, -1.0]), np.array([np.inf, 1.0]), order=3, bounds=([-2.0, -1.0], [2.0, 1.0]))
    assert not basis.has_unbounded
    np.testing.assert_allclose(basis.normalize(np.array([1.0, 0.5])), [0.75, 0.75], atol=1e-15)
    with pytest.raises(ValueError, match="fourier_bounds"):
        FourierBasis(PAPER_LOW, PAPER_HIGH, bounds=([0.0, 0.0], [1.0, 0.0]))


def squash(x: np.ndarray, mean: float, std: float) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh((x - mean) / (2.0 * std)))


def test_unbounded_dimensions_running_statistics() -> None:
    low, high = np.array([-np.inf, -1.0]), np.array([np.inf, 1.0])
    basis = FourierBasis(low, high, order=3)
    assert basis.has_unbounded
    xs = np.array([-3.0, -0.5, 0.0, 0.7, 4.0])
    obs = np.stack([xs, np.zeros_like(xs)], axis=1)
    # before any statistics: mean 0, std 1
    got = basis.normalize(obs)
    np.testing.assert_allclose(got[:, 0], squash(xs, 0.0, 1.0), rtol=1e-14)
    np.testing.assert_allclose(got[:, 1], 0.5, atol=1e-15)  # the bounded dimension stays linear

    rng = np.random.default_rng(4)
    samples = np.stack([rng.normal(3.0, 2.5, size=200), rng.uniform(-1, 1, size=200)], axis=1)
    basis.update_statistics(samples[:150])
    for row in samples[150:]:
        basis.update_statistics(row)  # one row at a time is the same Welford recursion
    mean = samples[:, 0].mean()
    std_pop = np.std(samples[:, 0])  # ddof = 0: the code uses m2 / count
    std = math.sqrt(np.var(samples[:, 0]) + 1e-8)  # the code's variance floor of 1e-8
    assert float(basis.count) == 200.0
    np.testing.assert_allclose(basis.mean.numpy(), samples.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(basis.m2.numpy() / 200.0, samples.var(axis=0), rtol=1e-10)
    assert std == pytest.approx(std_pop, rel=1e-8)

    at_mean = basis.normalize(np.array([mean, 0.0]))
    assert at_mean[0] == pytest.approx(0.5, abs=1e-14)
    probe = np.array([[-2.0, 0.2], [3.0, -1.0], [8.0, 2.0]])
    got = basis.normalize(probe)
    np.testing.assert_allclose(got[:, 0], squash(probe[:, 0], mean, std), rtol=1e-12)
    np.testing.assert_allclose(got[:, 0], squash(probe[:, 0], mean, std_pop), rtol=1e-8)
    np.testing.assert_allclose(got[:, 1], [0.6, 0.0, 1.0], atol=1e-15)
    # the features are those of the normalised inputs
    np.testing.assert_allclose(basis.features(probe), fourier_features(got, basis.coefficients.numpy()), atol=1e-14)

    # the statistics are buffers: saved and restored with the state dict
    state = basis.state_dict()
    for key in ("count", "mean", "m2"):
        assert key in state
    assert float(state["count"]) == 200.0
    fresh = FourierBasis(low, high, order=3)
    assert not np.allclose(fresh.features(probe), basis.features(probe))
    fresh.load_state_dict(state)
    np.testing.assert_array_equal(fresh.features(probe), basis.features(probe))


def test_bounded_basis_ignores_statistics() -> None:
    basis = FourierBasis(PAPER_LOW, PAPER_HIGH, order=7)
    before = basis.features(np.array([1.0, 2.0]))
    basis.update_statistics(np.array([[100.0, 200.0], [-50.0, 3.0]]))
    np.testing.assert_array_equal(basis.features(np.array([1.0, 2.0])), before)


def test_cartpole_like_basis_auto_coupling() -> None:
    low = np.array([-4.8, -np.inf, -0.418, -np.inf])
    high = -low
    basis = FourierBasis(low, high, order=7)
    assert basis.coupling == 2
    assert basis.num_features == 323
    assert basis.features(np.zeros(4)).shape == (323,)
    with pytest.raises(ValueError, match="max_fourier_features"):
        FourierBasis(low, high, order=7, max_features=20)
    with pytest.raises(ValueError, match="max_fourier_features"):
        FourierBasis(low, high, order=7, coupling=3)


@pytest.mark.parametrize("order", [-1, 1.5, True, "7"])
def test_bad_fourier_order(order: object) -> None:
    with pytest.raises(ValueError, match="fourier_order"):
        FourierBasis(PAPER_LOW, PAPER_HIGH, order=order)  # type: ignore[arg-type]


@pytest.mark.parametrize("dim", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("order", [0, 1, 3])
@pytest.mark.parametrize("coupling", [None, 1, 2, 4])
def test_generated_coefficients_equal_the_enumeration(dim: int, order: int, coupling: int | None) -> None:
    """The coefficients generated by coupling are exactly the filtered enumeration of (order + 1)^d tuples,
    row for row (the same set, in the same lexicographic order)."""
    expected = [
        row
        for row in itertools.product(range(order + 1), repeat=dim)
        if coupling is None or np.count_nonzero(row) <= coupling
    ]
    np.testing.assert_array_equal(fourier_coefficients(dim, order, coupling), np.array(expected).reshape(-1, dim))


@pytest.mark.parametrize(("dim", "coupling"), [(11, 1), (11, 2), (17, 1), (17, 2), (105, 1)])
def test_generated_coefficients_in_high_dimensions(dim: int, coupling: int) -> None:
    """MuJoCo's dimensions (Hopper 11, Walker2d/HalfCheetah 17, Ant 105): every row distinct, within the
    coupling, in lexicographic order, as many as the closed form counts."""
    c = fourier_coefficients(dim, 7, coupling)
    assert c.shape == (num_coupled_features(dim, 7, coupling), dim)
    assert (np.count_nonzero(c, axis=1) <= coupling).all() and c.min() == 0 and c.max() == 7
    assert len({tuple(row) for row in c.astype(int)}) == c.shape[0]
    keys = [tuple(row) for row in c.astype(int)]
    assert keys == sorted(keys)
