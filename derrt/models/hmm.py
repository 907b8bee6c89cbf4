"""``HMMSteering``: a hidden Markov model over the steps of good paths.

Discrete hidden states (default 3) with diagonal Gaussian emissions over each step's
observation, as the observer gives it (for ``Landmarks``: the step and the point in
the passage's frame). Trained by Baum-Welch on traces; numerics in
:mod:`derrt.models.hmm_math`.

The cached state is the log of the *predictive* distribution over the next hidden
state, ``log P(s_{t+1} | o_1..t)``, so a candidate's score is exactly the forward
recursion's increment::

    log P(o_1..t, o) - log P(o_1..t) = logsumexp_j( state_j + log b_j(o) )

and its next state is ``forward_step(state + log b(o) - score)``. At the root the
state is ``log pi``. Predictive probabilities are floored at 1e-300 (so a state the
chain can no longer enter is ~ -690, not -inf); the score is exact while no state's
log-emission lead exceeds ~690, far beyond what planning meets.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import _validate
from ..exceptions import DerrtError, InvalidInputError, NotFittedError
from ..observers import Landmarks, Observer, check_observer, refuse_agents
from ..seam import default_steering
from . import hmm_math


def _next_state(post: np.ndarray, total: np.ndarray, transition: np.ndarray) -> np.ndarray:
    """log of (posterior @ A), the predictive distribution; a state the chain can no
    longer enter gets log(1e-300) ~ -690 rather than -inf."""
    return np.log(np.maximum((post / total) @ transition, 1e-300))


class HMMSteering:
    """A Gaussian HMM that scores candidate steps (scikit-learn estimator contract)."""

    kind = "hmm"
    #: The training recipe that made this model (``derrt train NAME``), saved in its file; None: fitted by hand.
    recipe_: str | None = None
    #: What ``train()`` trained it on (recipe, traces, budget, map files), saved in its file; None: by hand.
    trained_on_: dict | None = None
    #: The derrt version that wrote its file (None: not loaded from a file, or written before versions were kept).
    derrt_version_: str | None = None

    def __init__(self, observer: Observer | None = None, *, n_states: int = 3, n_iter: int = 100,
                 tol: float = 1e-3, variance_floor: float = 1e-3, n_init: int = 1, seed: int = 0) -> None:
        self.n_states = _validate.integer("n_states", n_states, minimum=1)
        observer = observer if observer is not None else Landmarks()
        refuse_agents(check_observer(observer), self.kind, "AgentsHMMSteering")
        self.observer = observer
        self.n_iter = _validate.integer("n_iter", n_iter, minimum=1)
        self.tol = _validate.real("tol", tol, minimum=0.0)
        self.variance_floor = _validate.real("variance_floor", variance_floor, minimum=0.0, strict=True)
        self.n_init = _validate.integer("n_init", n_init, minimum=1)
        self.seed = _validate.integer("seed", seed, minimum=0)

    # -- the SequenceModel seam ------------------------------------------------------------
    @property
    def feature_names(self) -> tuple[str, ...]:
        return tuple(self.observer.feature_names)

    def initial_state(self, problem, step_size: float | None = None) -> np.ndarray:
        return self._params().log_pi.copy()

    def score(self, state, x_from, candidates, mu, features):
        # state (S,) and features (k, F); or, per pair, (pairs, S) and (k, pairs, F)
        joint = state + self._log_b(features)                        # (k, [pairs,] S)
        m = joint.max(axis=-1, keepdims=True)                        # emissions are finite
        post = np.exp(joint - m)                                     # unnormalised posterior
        total = post.sum(axis=-1, keepdims=True)
        log_p = (np.log(total) + m)[..., 0]                          # (k, [pairs])
        return log_p, _next_state(post, total, self._transition)

    def advance(self, state, x_from, x_to, features):
        return self.score(state, x_from, x_to[None], None, features[None])[1][0]

    # -- many expansions at once (the batched steer; the same numbers as one by one) -------
    def observe_rows(self, problem, x_from, candidates, step_size) -> np.ndarray:
        """The observer's features of B expansions: x_from (B, 2), candidates (B, k, 2) -> (B, k, F)."""
        return self.observer.observe_rows(problem, x_from, candidates, step_size)

    def score_rows(self, states, x_from, candidates, mu, features):
        """:meth:`score` for B expansions: states (B, S), features (B, k, F) -> (B, k) and (B, k, S)
        (the matrix products per expansion's (k, F) block, as one by one)."""
        return self.score(states[:, None], x_from, candidates, mu, features)

    def _log_b(self, obs: np.ndarray) -> np.ndarray:
        """Emission log-densities (k, S) as two small matrix products (the Gaussian's
        quadratic expanded), which is what makes scoring k candidates cheap."""
        self._params()
        quad, lin, const = self._emission_terms
        return (obs * obs) @ quad + obs @ lin + const

    def _set_params(self, params: hmm_math.HMMParams) -> None:
        """Store fitted parameters and the terms scoring derives from them."""
        self.params_ = params
        inv = 1.0 / params.variances                                           # (S, F)
        const = -0.5 * ((params.means ** 2 * inv).sum(1) + np.log(params.variances).sum(1)
                        + params.means.shape[1] * hmm_math.LOG_2PI)
        self._emission_terms = ((-0.5 * inv).T, (params.means * inv).T, const)  # (F, S), (F, S), (S,)
        self._transition = np.exp(params.log_a)

    # -- training --------------------------------------------------------------------------
    def observations(self, traces) -> tuple[np.ndarray, np.ndarray]:
        """Every trace's step observations, concatenated, plus lengths."""
        xs = []
        for i, path in enumerate(traces.paths):
            if len(path) < 2:
                continue
            xs.append(self.observer.observe(traces.problem(i), path[:-1], path[1:], traces.step_size))
        if not xs:
            raise InvalidInputError("the traces hold no path with at least one step")
        return np.concatenate(xs), np.array([len(x) for x in xs])

    def fit(self, traces) -> HMMSteering:
        x, lengths = self.observations(traces)
        rng = np.random.default_rng(self.seed)
        # EM finds a local optimum of its k-means start; keep the best of n_init starts by
        # the training likelihood (the first start is the one n_init = 1 gives)
        fits = [hmm_math.fit_hmm(x, lengths, self.n_states, rng, n_iter=self.n_iter, tol=self.tol,
                                 variance_floor=self.variance_floor) for _ in range(self.n_init)]
        finite = [fit for fit in fits if np.isfinite(fit[1].history[-1])]
        if not finite:
            raise DerrtError(f"EM diverged from every one of {self.n_init} starts (non-finite likelihood)")
        params, self.monitor_ = max(finite, key=lambda fit: fit[1].history[-1])
        self._set_params(params)
        self.step_size_ = float(traces.step_size)
        self.steering_ = default_steering(self)
        self.recipe_ = self.trained_on_ = None   # fitted by hand; train() records its recipe after fit
        return self

    def _params(self) -> hmm_math.HMMParams:
        try:
            return self.params_
        except AttributeError:
            raise NotFittedError("this HMMSteering is not fitted yet; call fit(traces) or load a model") from None

    # -- files -----------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        from .files import save_model

        p = self._params()
        save_model(path, self, {"log_pi": p.log_pi, "log_a": p.log_a, "means": p.means,
                                "variances": p.variances},
                   {"n_states": self.n_states, "step_size": self.step_size_,
                    "variance_floor": self.variance_floor})

    @classmethod
    def from_saved(cls, observer: Observer, hyper: dict, arrays: dict) -> HMMSteering:
        model = cls(observer, n_states=int(hyper["n_states"]), variance_floor=float(hyper["variance_floor"]))
        a = {}
        for name in ("log_pi", "log_a", "means", "variances"):
            v = np.asarray(arrays[name])
            if v.dtype.kind not in "fi":
                raise InvalidInputError(f"HMM parameter {name!r} is not numeric ({v.dtype})")
            a[name] = v.astype(float)
        s = model.n_states
        if a["means"].ndim != 2 or a["means"].shape[0] != s or a["log_a"].shape != (s, s) \
                or a["variances"].shape != a["means"].shape or a["log_pi"].shape != (s,):
            raise InvalidInputError(f"inconsistent HMM parameter shapes in the file ({s} states)")
        if not (np.isfinite(a["means"]).all() and np.isfinite(a["variances"]).all()
                and (a["variances"] > 0).all()):
            raise InvalidInputError("HMM emissions must be finite with positive variances")
        for name, rows in (("log_pi", a["log_pi"][None]), ("log_a", a["log_a"])):
            if np.isnan(rows).any() or not np.allclose(hmm_math.logsumexp(rows, axis=1), 0.0, atol=1e-6):
                raise InvalidInputError(f"HMM {name} is not a (log) probability distribution per row")
        params = hmm_math.HMMParams(a["log_pi"], a["log_a"], a["means"], a["variances"])
        f = params.means.shape[1]
        if f != len(model.feature_names):
            raise InvalidInputError(
                f"the model's emissions have {f} features but its observer {observer.name!r} "
                f"gives {len(model.feature_names)} ({', '.join(model.feature_names)})")
        model._set_params(params)
        model.step_size_ = _validate.real("step_size", hyper["step_size"], minimum=0.0, strict=True)
        model.steering_ = default_steering(model)
        return model
