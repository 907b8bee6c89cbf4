"""A recurrent model of a body's next step in SE(2): DeRRT*'s sequence model for a footprint.

It follows the path from the root to a node through :class:`derrt.pose_observers.BodyView`'s
observations (the step in the body's frame, the goal, the way to it, the clearance around
the body) and gives a Gaussian mixture over the next step ``(forward, left, turn)`` in the
body's frame over the steering range. The steer (:class:`derrt.pose_steering.PoseModelSteer`)
scores its candidates by that density, mixed with the classic steer.

Architecture: the observation -> ``tanh(Linear)`` (embed) -> a GRU cell (hidden state =
the node's cached state) -> a linear head giving ``components`` mixture weights, means and
log standard deviations (diagonal) in 3-D. Trained with PyTorch by maximum likelihood on
teacher paths (:func:`fit`: each step predicted from the state after the steps before it);
planning runs the same numbers in NumPy (float64), with no torch call in the loop.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from .. import _validate
from ..exceptions import DerrtError, InvalidInputError, NotFittedError
from ..pose_observers import BodyView
from ..seam import SteeringSettings

__all__ = ["PoseGRUSteering"]

#: Bounds on the head's log standard deviations (in steering ranges).
LOG_STD = (-4.0, 1.0)


class PoseGRUSteering:
    """A GRU over a body's steps in SE(2) (module docstring). ``fit(sequences, step_size)`` takes
    each teacher path as its observations: row 0 the start seen as a zero step, row t the step
    from pose t - 1 to pose t (``BodyView.observe``)."""

    kind = "pose_gru"
    recipe_: str | None = None
    trained_on_: dict | None = None
    derrt_version_: str | None = None

    def __init__(self, observer: BodyView | None = None, *, hidden: int = 32, embed: int = 32,
                 components: int = 3, epochs: int = 150, batch_size: int = 32, lr: float = 3e-3,
                 val_fraction: float = 0.15, patience: int = 15, seed: int = 0) -> None:
        for name, v in (("hidden", hidden), ("embed", embed), ("components", components), ("epochs", epochs),
                        ("batch_size", batch_size), ("patience", patience)):
            _validate.integer(name, v, minimum=1)
        _validate.real("lr", lr, minimum=0.0, strict=True)
        if not 0.0 <= _validate.real("val_fraction", val_fraction, minimum=0.0) < 1.0:
            raise InvalidInputError(f"val_fraction must be in [0, 1), got {val_fraction}")
        self.observer = observer if observer is not None else BodyView()
        if not isinstance(self.observer, BodyView):
            raise InvalidInputError(f"PoseGRUSteering watches steps in SE(2) through a BodyView, got "
                                    f"{self.observer!r}")
        self.hidden, self.embed, self.components = hidden, embed, components
        self.epochs, self.batch_size, self.lr = epochs, batch_size, lr
        self.val_fraction, self.patience, self.seed = val_fraction, patience, _validate.integer("seed", seed,
                                                                                               minimum=0)

    @property
    def feature_names(self) -> tuple[str, ...]:
        return tuple(self.observer.feature_names)

    def _weights(self) -> dict:
        try:
            return self.weights_
        except AttributeError:
            raise NotFittedError("this PoseGRUSteering is not fitted yet; call fit() or load a model") from None

    # -- the SequenceModel seam ----------------------------------------------------------------
    def initial_state(self, problem, step_size: float) -> np.ndarray:
        """The state after seeing the start as a zero step."""
        start = np.asarray(problem.start, dtype=float)
        features = self.observer.observe(problem, start, start[None], step_size)[0]
        return self.advance(np.zeros(self.hidden), start, start, features)

    def score(self, state, x_from, candidates, mu, features):
        """The mixture's log-density at each candidate's step (features[:, :3]); no next states
        (a node's state is computed when it is first expanded)."""
        return self.log_density(state, np.asarray(features, dtype=float)[:, :3]), None

    def advance(self, state, x_from, x_to, features):
        w = self._weights()
        x = np.tanh(w["embed.weight"] @ np.asarray(features, dtype=float) + w["embed.bias"])
        h = np.asarray(state, dtype=float)
        gi = w["gru.weight_ih"] @ x + w["gru.bias_ih"]
        gh = w["gru.weight_hh"] @ h + w["gru.bias_hh"]
        n = self.hidden
        r = 1.0 / (1.0 + np.exp(-(gi[:n] + gh[:n])))
        z = 1.0 / (1.0 + np.exp(-(gi[n:2 * n] + gh[n:2 * n])))
        cand = np.tanh(gi[2 * n:] + r * gh[2 * n:])
        return (1.0 - z) * cand + z * h

    def mixture(self, state) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The node's next-step mixture: log weights (c,), means (c, 3), log standard deviations (c, 3)."""
        w = self._weights()
        out = w["head.weight"] @ np.asarray(state, dtype=float) + w["head.bias"]
        c = self.components
        logits, means = out[:c], out[c:4 * c].reshape(c, 3)
        log_std = np.clip(out[4 * c:].reshape(c, 3), *LOG_STD)
        return logits - _logsumexp(logits), means, log_std

    def log_density(self, state, steps: np.ndarray) -> np.ndarray:
        """The mixture's log-density at (m, 3) steps."""
        log_w, means, log_std = self.mixture(state)
        z = (steps[:, None, :] - means) * np.exp(-log_std)
        comp = -0.5 * (z * z).sum(axis=2) - log_std.sum(axis=1) - 1.5 * math.log(2.0 * math.pi)
        return _logsumexp(comp + log_w, axis=1)

    # -- training ------------------------------------------------------------------------------
    def observations(self, problem, path: np.ndarray, step_size: float) -> np.ndarray:
        """A path's observations as training sees them: row 0 the start as a zero step, row t the
        step from pose t - 1 to pose t."""
        path = np.asarray(path, dtype=float)
        first = self.observer.observe(problem, path[0], path[:1], step_size)
        if len(path) == 1:
            return first
        return np.concatenate([first, self.observer.observe(problem, path[:-1], path[1:], step_size)])

    def fit(self, traces) -> PoseGRUSteering:
        """Fit on a :class:`derrt.TraceSet` of SE(2) paths (``traces.problem(i)`` rebuilds each one's
        problem, whose body the observer sees)."""
        sequences = [self.observations(traces.problem(i), path, traces.step_size)
                     for i, path in enumerate(traces.paths)]
        return self.fit_sequences(sequences, traces.step_size)

    def fit_sequences(self, sequences: list[np.ndarray], step_size: float) -> PoseGRUSteering:
        """Fit on observation sequences (:meth:`observations`) taken at steps of ``step_size``."""
        import torch

        seqs = [np.asarray(s, dtype=np.float32) for s in sequences if len(s) >= 2]
        if not seqs:
            raise InvalidInputError("fit needs teacher paths of at least one step")
        width = len(self.feature_names)
        if any(s.ndim != 2 or s.shape[1] != width for s in seqs):
            raise InvalidInputError(f"every sequence must be (T, {width}) observations of the body_view observer")
        torch.manual_seed(self.seed)
        rng = np.random.default_rng(self.seed)
        order = rng.permutation(len(seqs))
        n_val = min(int(round(self.val_fraction * len(seqs))), len(seqs) - 1)
        val, train = [seqs[i] for i in order[:n_val]], [seqs[i] for i in order[n_val:]]
        net = _Net(width, self.embed, self.hidden, self.components)
        opt = torch.optim.Adam(net.parameters(), lr=self.lr)
        best, best_state, stale, history = math.inf, None, 0, []
        for _ in range(self.epochs):
            net.train()
            losses = []
            batches = max(1, math.ceil(len(train) / self.batch_size))
            for idx in np.array_split(rng.permutation(len(train)), batches):
                loss = net.nll(*_pad([train[i] for i in idx]))
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
                opt.step()
                losses.append(loss.item())
            net.eval()
            with torch.no_grad():
                v = float(net.nll(*_pad(val))) if val else float(np.mean(losses))
            history.append((float(np.mean(losses)), v))
            if not np.isfinite(history[-1]).all():
                raise DerrtError(f"training diverged (non-finite loss in epoch {len(history)}); try a smaller lr")
            if v < best - 1e-4:
                best, best_state, stale = v, copy.deepcopy(net.state_dict()), 0
            else:
                stale += 1
                if stale >= self.patience:
                    break
        net.load_state_dict(best_state)
        self.weights_ = {k: v.detach().double().numpy() for k, v in net.state_dict().items()}
        self.weights_ = {k.replace("_l0", ""): v for k, v in self.weights_.items()}
        self.history_, self.best_val_nll_ = history, best
        self.step_size_ = _validate.real("step_size", step_size, minimum=0.0, strict=True)
        self.steering_ = SteeringSettings(step_size=self.step_size_)
        return self

    # -- files ---------------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        from .files import save_model

        save_model(path, self, {f"w.{k}": v for k, v in self._weights().items()},
                   {"hidden": self.hidden, "embed": self.embed, "components": self.components,
                    "step_size": self.step_size_})

    @classmethod
    def from_saved(cls, observer, hyper: dict, arrays: dict) -> PoseGRUSteering:
        model = cls(observer, hidden=int(hyper["hidden"]), embed=int(hyper["embed"]),
                    components=int(hyper["components"]))
        width, h, e, c = len(model.feature_names), model.hidden, model.embed, model.components
        shapes = {"embed.weight": (e, width), "embed.bias": (e,), "gru.weight_ih": (3 * h, e),
                  "gru.weight_hh": (3 * h, h), "gru.bias_ih": (3 * h,), "gru.bias_hh": (3 * h,),
                  "head.weight": (7 * c, h), "head.bias": (7 * c,)}
        weights = {}
        for k, shape in shapes.items():
            v = np.asarray(arrays.get(f"w.{k}"))
            if v.shape != shape or v.dtype.kind != "f" or not np.isfinite(v).all():
                raise InvalidInputError(f"pose_gru weight {k!r}: expected finite floats of shape {shape}, "
                                        f"got {v.dtype} {v.shape}")
            weights[k] = v.astype(float)
        model.weights_ = weights
        model.step_size_ = _validate.real("step_size", hyper["step_size"], minimum=0.0, strict=True)
        model.steering_ = SteeringSettings(step_size=model.step_size_)
        return model


def _logsumexp(x: np.ndarray, axis: int | None = None) -> np.ndarray:
    top = np.max(x, axis=axis, keepdims=True)
    out = np.log(np.exp(x - top).sum(axis=axis, keepdims=True)) + top
    return out.squeeze() if axis is None else np.squeeze(out, axis=axis)


def _pad(seqs: list[np.ndarray]):
    """Inputs (rows 0..T-1), targets (rows 1..T, the step) and a mask, padded to one length."""
    import torch

    t = max(len(s) for s in seqs) - 1
    x = np.zeros((len(seqs), t, seqs[0].shape[1]), np.float32)
    y = np.zeros((len(seqs), t, 3), np.float32)
    mask = np.zeros((len(seqs), t), np.float32)
    for i, s in enumerate(seqs):
        n = len(s) - 1
        x[i, :n], y[i, :n], mask[i, :n] = s[:-1], s[1:, :3], 1.0
    return torch.as_tensor(x), torch.as_tensor(y), torch.as_tensor(mask)


def _net_class():
    import torch
    from torch import nn

    class Net(nn.Module):
        def __init__(self, width: int, embed: int, hidden: int, components: int) -> None:
            super().__init__()
            self.embed = nn.Linear(width, embed)
            self.gru = nn.GRU(embed, hidden, batch_first=True)
            self.head = nn.Linear(hidden, 7 * components)
            self.components = components

        def nll(self, x, y, mask):
            h, _ = self.gru(torch.tanh(self.embed(x)))
            out = self.head(h)
            c = self.components
            log_w = torch.log_softmax(out[..., :c], dim=-1)
            means = out[..., c:4 * c].reshape(*out.shape[:2], c, 3)
            log_std = out[..., 4 * c:].reshape(*out.shape[:2], c, 3).clamp(*LOG_STD)
            z = (y[..., None, :] - means) * torch.exp(-log_std)
            comp = -0.5 * (z * z).sum(-1) - log_std.sum(-1) - 1.5 * math.log(2.0 * math.pi)
            ll = torch.logsumexp(comp + log_w, dim=-1)
            return -(ll * mask).sum() / mask.sum().clamp(min=1.0)

    return Net


def _Net(width: int, embed: int, hidden: int, components: int):
    return _net_class()(width, embed, hidden, components)
