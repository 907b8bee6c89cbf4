"""HMM numerics against path enumeration (by hand, tiny cases) and against hmmlearn."""

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from derrt.models.hmm_math import HMMParams, em_step, fit_hmm, forward, gaussian_log_density, total_log_likelihood


def _random_params(rng, s, f):
    a = rng.random((s, s)) + 0.1
    pi = rng.random(s) + 0.1
    return HMMParams(np.log(pi / pi.sum()), np.log(a / a.sum(1, keepdims=True)),
                     rng.normal(0, 2, (s, f)), rng.uniform(0.3, 2.0, (s, f)))


def test_forward_equals_enumerating_every_state_path():
    rng = np.random.default_rng(0)
    p = _random_params(rng, 3, 2)
    x = rng.normal(0, 2, (4, 2))
    b = np.exp(p.log_b(x))
    pi, a = np.exp(p.log_pi), np.exp(p.log_a)
    total = 0.0
    for path in itertools.product(range(3), repeat=4):   # 81 paths
        prob = pi[path[0]] * b[0, path[0]]
        for t in range(1, 4):
            prob *= a[path[t - 1], path[t]] * b[t, path[t]]
        total += prob
    ll, alpha = forward(p.log_pi, p.log_a, p.log_b(x))
    assert ll == pytest.approx(np.log(total), rel=1e-12)


def test_textbook_discrete_emission_example():
    # Two states, emission probabilities given directly (log_b), hand-computed:
    # alpha1 = [0.6*0.5, 0.4*0.1] = [0.30, 0.04]
    # alpha2 = [(0.30*0.7 + 0.04*0.4)*0.4, (0.30*0.3 + 0.04*0.6)*0.3] = [0.0904, 0.0342]
    log_pi, log_a = np.log([0.6, 0.4]), np.log([[0.7, 0.3], [0.4, 0.6]])
    log_b = np.log([[0.5, 0.1], [0.4, 0.3]])
    ll, alpha = forward(log_pi, log_a, log_b)
    np.testing.assert_allclose(np.exp(alpha), [[0.30, 0.04], [0.0904, 0.0342]])
    assert ll == pytest.approx(np.log(0.1246))


def test_gaussian_density_matches_the_formula():
    x = np.array([[1.0, -2.0]])
    got = gaussian_log_density(x, np.array([[0.5, 0.0]]), np.array([[2.0, 0.5]]))[0, 0]
    want = -0.5 * (0.25 / 2.0 + 4.0 / 0.5 + np.log(2.0) + np.log(0.5) + 2 * np.log(2 * np.pi))
    assert got == pytest.approx(want)


def _hmmlearn_model(p):
    hmm = pytest.importorskip("hmmlearn.hmm")
    s = len(p.log_pi)
    m = hmm.GaussianHMM(n_components=s, covariance_type="diag", init_params="", params="stmc",
                        n_iter=1, min_covar=1e-12, covars_prior=0.0, covars_weight=1.0,
                        means_prior=0.0, means_weight=0.0)
    m.startprob_, m.transmat_ = np.exp(p.log_pi), np.exp(p.log_a)
    m.means_, m.covars_ = p.means, p.variances
    return m


def test_likelihood_and_one_em_step_match_hmmlearn():
    rng = np.random.default_rng(1)
    p = _random_params(rng, 3, 2)
    lengths = np.array([7, 12, 5])
    x = rng.normal(0, 2, (lengths.sum(), 2))
    ref = _hmmlearn_model(p)
    assert total_log_likelihood(p, x, lengths) == pytest.approx(ref.score(x, lengths), rel=1e-10)
    new, _ = em_step(p, x, lengths, variance_floor=1e-12)
    ref.fit(x, lengths)
    np.testing.assert_allclose(np.exp(new.log_pi), ref.startprob_, atol=1e-10)
    np.testing.assert_allclose(np.exp(new.log_a), ref.transmat_, atol=1e-10)
    np.testing.assert_allclose(new.means, ref.means_, atol=1e-10)
    np.testing.assert_allclose(new.variances, np.array([np.diag(c) for c in ref.covars_]), atol=1e-10)


@given(seed=st.integers(0, 10_000), s=st.integers(1, 4), f=st.integers(1, 3))
def test_em_never_lowers_the_likelihood(seed, s, f):
    rng = np.random.default_rng(seed)
    lengths = rng.integers(1, 15, rng.integers(1, 6))
    x = np.concatenate([rng.normal(rng.normal(0, 3, f), 1.0, (n, f)) for n in lengths])
    params, monitor = fit_hmm(x, lengths, s, rng, n_iter=30, tol=0.0, variance_floor=1e-3)
    h = np.array(monitor.history)
    assert np.all(np.diff(h) >= -1e-8 * np.maximum(1.0, np.abs(h[:-1])))
    assert np.all(params.variances >= 1e-3) and np.all(np.isfinite(params.means))
    np.testing.assert_allclose(np.exp(params.log_a).sum(axis=1), 1.0)
