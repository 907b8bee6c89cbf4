"""Hidden Markov model numerics: small pure functions over arrays, all in log space.

Gaussian emissions with diagonal covariance. Many sequences travel as one
concatenated array ``X`` (N, F) plus ``lengths`` (hmmlearn's convention). The model
class in :mod:`derrt.models.hmm` only wires these together.

References: Rabiner, "A tutorial on hidden Markov models and selected applications
in speech recognition", Proc. IEEE 1989 (forward-backward, Baum-Welch re-estimation).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

LOG_2PI = float(np.log(2.0 * np.pi))


def logsumexp(a: np.ndarray, axis: int = -1) -> np.ndarray:
    """log(sum(exp(a))) along ``axis``, stable, with all -inf giving -inf."""
    m = a.max(axis=axis, keepdims=True)
    if not np.isfinite(m).all():
        m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.exp(a - m).sum(axis=axis, keepdims=True)) + m
    return out.squeeze(axis=axis)


def gaussian_log_density(x: np.ndarray, means: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """log N(x; mean_s, diag(var_s)) for every row of x (N, F) and state s: (N, S)."""
    diff = x[:, None, :] - means[None, :, :]                        # (N, S, F)
    return -0.5 * (np.einsum("nsf,nsf,sf->ns", diff, diff, 1.0 / variances)
                   + (np.log(variances).sum(axis=1) + x.shape[1] * LOG_2PI)[None])


def forward(log_pi: np.ndarray, log_a: np.ndarray, log_b: np.ndarray) -> tuple[float, np.ndarray]:
    """Forward pass: (log P(o_1..T), log alpha (T, S)) with alpha_t(s) = P(o_1..t, s_t = s)."""
    t_len, _ = log_b.shape
    alpha = np.empty_like(log_b)
    alpha[0] = log_pi + log_b[0]
    for t in range(1, t_len):
        alpha[t] = forward_step(alpha[t - 1], log_a) + log_b[t]
    return float(logsumexp(alpha[-1])), alpha


def forward_step(log_alpha: np.ndarray, log_a: np.ndarray) -> np.ndarray:
    """Predict the next state: log sum_i alpha(i) A(i, j), for one (S,) or many (k, S) alphas."""
    return logsumexp(log_alpha[..., :, None] + log_a, axis=-2)


def backward(log_a: np.ndarray, log_b: np.ndarray) -> np.ndarray:
    """log beta (T, S) with beta_t(s) = P(o_t+1..T | s_t = s)."""
    t_len, s = log_b.shape
    beta = np.zeros((t_len, s))
    for t in range(t_len - 2, -1, -1):
        beta[t] = logsumexp(log_a + (log_b[t + 1] + beta[t + 1])[None, :], axis=1)
    return beta


@dataclass(frozen=True)
class HMMParams:
    """Start, transition (log) probabilities and diagonal Gaussian emissions."""

    log_pi: np.ndarray      # (S,)
    log_a: np.ndarray       # (S, S), rows sum to one in probability space
    means: np.ndarray       # (S, F)
    variances: np.ndarray   # (S, F)

    def log_b(self, x: np.ndarray) -> np.ndarray:
        return gaussian_log_density(x, self.means, self.variances)


def sequences(x: np.ndarray, lengths: np.ndarray):
    """Yield each sequence of a concatenated array."""
    start = 0
    for n in lengths:
        yield x[start:start + n]
        start += n


def total_log_likelihood(params: HMMParams, x: np.ndarray, lengths: np.ndarray) -> float:
    return float(sum(forward(params.log_pi, params.log_a, params.log_b(seq))[0]
                     for seq in sequences(x, lengths)))


def em_step(params: HMMParams, x: np.ndarray, lengths: np.ndarray,
            variance_floor: float) -> tuple[HMMParams, float]:
    """One Baum-Welch iteration: (re-estimated parameters, log-likelihood of the *old* ones)."""
    s, f = params.means.shape
    pi_acc = np.zeros(s)
    a_acc = np.full((s, s), -np.inf)
    gammas, total = [], 0.0
    for seq in sequences(x, lengths):
        log_b = params.log_b(seq)
        ll, alpha = forward(params.log_pi, params.log_a, log_b)
        beta = backward(params.log_a, log_b)
        total += ll
        gamma = np.exp(alpha + beta - ll)                               # (T, S)
        gammas.append(gamma)
        pi_acc += gamma[0]
        if len(seq) > 1:
            xi = (alpha[:-1, :, None] + params.log_a[None] + (log_b[1:] + beta[1:])[:, None, :]) - ll
            a_acc = np.logaddexp(a_acc, logsumexp(xi, axis=0))
    gamma = np.concatenate(gammas)                                       # (N, S)
    weight = gamma.sum(axis=0)                                           # (S,)
    safe = np.maximum(weight, 1e-300)[:, None]
    means = (gamma.T @ x) / safe
    variances = (gamma.T @ (x * x)) / safe - means * means
    # a state no data visits keeps its old emission instead of collapsing
    unused = weight < 1e-10
    means[unused] = params.means[unused]
    variances[unused] = params.variances[unused]
    variances = np.maximum(variances, variance_floor)
    with np.errstate(divide="ignore", invalid="ignore"):  # rows never left: kept below
        log_pi = np.log(pi_acc / pi_acc.sum())
        a_rows = a_acc - logsumexp(a_acc, axis=1)[:, None]
    a_rows = np.where(np.isfinite(logsumexp(a_acc, axis=1))[:, None], a_rows, params.log_a)
    return HMMParams(log_pi, a_rows, means, variances), total


@dataclass
class ConvergenceMonitor:
    """Stops EM when the gain drops below ``tol``; warns if the likelihood ever falls."""

    tol: float = 1e-4
    n_iter: int = 100
    history: list[float] = field(default_factory=list)

    def report(self, log_likelihood: float) -> None:
        if self.history and log_likelihood < self.history[-1] - 1e-8 * max(1.0, abs(self.history[-1])):
            warnings.warn(f"EM lowered the log-likelihood: {self.history[-1]:.6f} -> {log_likelihood:.6f}",
                          RuntimeWarning, stacklevel=2)
        self.history.append(log_likelihood)

    @property
    def converged(self) -> bool:
        return len(self.history) >= self.n_iter or (
            len(self.history) >= 2 and self.history[-1] - self.history[-2] < self.tol)


def kmeans(x: np.ndarray, k: int, rng: np.random.Generator, n_iter: int = 50) -> np.ndarray:
    """Lloyd's k-means with k-means++ seeding (Arthur & Vassilvitskii 2007): (k, F) centres."""
    centres = [x[rng.integers(len(x))]]
    for _ in range(1, k):
        d2 = np.min(((x[:, None, :] - np.asarray(centres)[None]) ** 2).sum(-1), axis=1)
        p = d2 / d2.sum() if d2.sum() > 0 else np.full(len(x), 1.0 / len(x))
        centres.append(x[rng.choice(len(x), p=p)])
    c = np.asarray(centres, dtype=float)
    for _ in range(n_iter):
        label = np.argmin(((x[:, None, :] - c[None]) ** 2).sum(-1), axis=1)
        new = np.array([x[label == j].mean(axis=0) if np.any(label == j) else c[j] for j in range(k)])
        if np.allclose(new, c):
            break
        c = new
    return c


def initial_params(x: np.ndarray, n_states: int, rng: np.random.Generator,
                   variance_floor: float) -> HMMParams:
    """Means from k-means, the data's variance for every state, uniform-ish transitions."""
    means = kmeans(x, n_states, rng)
    var = np.maximum(np.var(x, axis=0), variance_floor)
    a = np.full((n_states, n_states), 0.5 / max(n_states - 1, 1))
    np.fill_diagonal(a, 0.5 if n_states > 1 else 1.0)
    return HMMParams(np.log(np.full(n_states, 1.0 / n_states)), np.log(a), means,
                     np.tile(var, (n_states, 1)))


def fit_hmm(x: np.ndarray, lengths: np.ndarray, n_states: int, rng: np.random.Generator, *,
            n_iter: int = 100, tol: float = 1e-4, variance_floor: float = 1e-3,
            init: HMMParams | None = None) -> tuple[HMMParams, ConvergenceMonitor]:
    """Baum-Welch from k-means initialisation until the monitor says converged."""
    params = init or initial_params(x, n_states, rng, variance_floor)
    monitor = ConvergenceMonitor(tol=tol, n_iter=n_iter)
    while True:
        new, ll = em_step(params, x, lengths, variance_floor)
        monitor.report(ll)
        if monitor.converged:
            break
        params = new
    return params, monitor
