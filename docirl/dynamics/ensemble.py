"""The Gaussian ensemble world model of Offline ML-IRL / MBPO (the paper's baseline, Sec. I).

E members ``T_i(s' | s, a) = N(s + mu_i(s, a), diag sigma_i^2(s, a))`` (paper Sec. I's
``{N(mu_i, Sigma_i)}_{i=1}^N``), each an MLP on z-scored [s, a] predicting the raw Δs = s' - s and
its log-variance, run as ONE batched matmul per layer (``VectorizedMLP``, weights [E, in, out]).

Training (MBPO recipe as used by ML-IRL): Gaussian NLL per member, log-variance soft-clamped
between learnable bounds (``max - softplus(max - v)``, then ``min + softplus(v - min)``, so it
lies in [min, max + log(1 + e^{min - max})]) with the loss term ``0.01 (sum max - sum min)``, per-layer L2 weight decay, a bootstrap resample of the
training rows per member, a random holdout split, and early stopping after ``patience`` epochs
in which no member's holdout MSE improves by more than 1 % relative; each member keeps its best
weights. Elites: the ``elites`` members with the lowest holdout MSE.

Uncertainty heuristics (MOPO family), over the ELITES only (the public ML-IRL code also used the
non-elite members, a defect not reproduced here); Var_i is the population variance (ddof = 0):

* ``mopo_max_std`` = max_i ||sigma_i(s, a)||_2;
* ``ensemble_var`` = mean_d [mean_i sigma_{i,d}^2 + Var_i(mu_{i,d})];
* ``ensemble_std`` = sqrt(ensemble_var).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Optional

import torch
from torch import nn
from torch.nn import functional as F

from docirl.data.transitions import Transitions
from docirl.dynamics.base import (DynamicsModel, DynamicsNormalizers, as_batch, check_transitions,
                                  prediction_metrics, read_checkpoint, write_checkpoint)
from docirl.nets import VectorizedMLP, check_precision, precision_context
from docirl.uncertainty import ensemble_heuristics


@dataclass(frozen=True)
class EnsembleConfig:
    """Hyper-parameters of the Gaussian ensemble (defaults of the public Offline ML-IRL code, Zeng et al. 2023)."""

    members: int = 7
    """Ensemble size E."""
    elites: int = 5
    """Members kept for sampling and uncertainty (lowest holdout MSE)."""
    hidden: tuple[int, ...] = (200, 200, 200, 200)
    """Hidden widths of every member (SiLU between layers)."""
    init_max_logvar: float = 0.5
    """Initial value of the learnable upper log-variance bound (per state dimension)."""
    init_min_logvar: float = -10.0
    """Initial value of the learnable lower log-variance bound."""
    logvar_bound_coef: float = 0.01
    """Weight of ``sum(max_logvar) - sum(min_logvar)`` in the loss."""
    lr: float = 1e-3
    """Adam learning rate."""
    weight_decays: tuple[float, ...] = (2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4)
    """L2 coefficient per layer (``decay * sum(W^2) / 2``); one per layer, len(hidden) + 1."""
    batch_size: int = 256
    """Rows per member per gradient step."""
    bootstrap: bool = True
    """Each member trains on its own resample (with replacement) of the training rows."""
    holdout_fraction: float = 0.2
    """Share of the training rows held out for early stopping and elite selection."""
    max_holdout: int = 5_000
    """At most this many holdout rows."""
    patience: int = 5
    """Stop after this many epochs without a > ``improvement`` relative holdout improvement."""
    improvement: float = 0.01
    """Relative holdout-MSE improvement that counts (1 %)."""
    max_epochs: Optional[int] = None
    """Epoch cap (None: only ``max_steps`` and early stopping end training)."""
    max_steps: int = 20_000
    """Gradient-step cap of ``fit`` (its ``steps`` argument overrides it)."""
    eval_rows: int = 2_000
    """Rows of ``heldout`` scored after each epoch."""
    seed: int = 0
    """Seed of initialisation, holdout split, bootstrap and minibatches."""
    precision: str = "fp32"
    """Matmul precision of the network's forward passes (training and sampling): ``fp32``, or ``bf16``
    (autocast: matmuls in bfloat16; weights, gradients, optimiser state and the output arithmetic
    stay float32)."""

    def __post_init__(self) -> None:
        check_precision(self.precision, "EnsembleConfig.precision")
        if not 1 <= self.elites <= self.members:
            raise ValueError(f"EnsembleConfig: need 1 <= elites <= members, got elites={self.elites}, "
                             f"members={self.members}")
        if len(self.weight_decays) != len(self.hidden) + 1:
            raise ValueError(f"EnsembleConfig.weight_decays needs len(hidden) + 1 = {len(self.hidden) + 1} "
                             f"entries, got {len(self.weight_decays)}")
        if not 0.0 < self.holdout_fraction < 1.0:
            raise ValueError(f"EnsembleConfig.holdout_fraction must be in (0, 1), got {self.holdout_fraction}")
        if self.init_min_logvar >= self.init_max_logvar:
            raise ValueError(f"EnsembleConfig: init_min_logvar ({self.init_min_logvar}) must be below "
                             f"init_max_logvar ({self.init_max_logvar})")
        for name in ("batch_size", "patience", "max_steps"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"EnsembleConfig.{name} must be >= 1, got {getattr(self, name)}")


class EnsembleNet(nn.Module):
    """E members in one ``VectorizedMLP`` plus the shared learnable log-variance bounds."""

    def __init__(self, in_dim: int, out_dim: int, config: EnsembleConfig):
        super().__init__()
        self.out_dim = out_dim
        self.mlp = VectorizedMLP(in_dim, 2 * out_dim, config.hidden, config.members, nn.SiLU)
        self.max_logvar = nn.Parameter(torch.full((out_dim,), float(config.init_max_logvar)))
        self.min_logvar = nn.Parameter(torch.full((out_dim,), float(config.init_min_logvar)))
        self.precision = config.precision

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        # x [B, in] or [E, B, in] -> (mean [E, B, d], logvar [E, B, d]), float32
        with precision_context(x.device, self.precision):
            out = self.mlp(x).float()
        mean, logvar = out.split(self.out_dim, dim=-1)
        logvar = self.max_logvar - F.softplus(self.max_logvar - logvar)  # soft clamp from above
        logvar = self.min_logvar + F.softplus(logvar - self.min_logvar)  # ... and from below
        return mean, logvar


class EnsembleDynamics(DynamicsModel):
    """Gaussian ensemble implementing the ``docirl.dynamics.base`` protocol."""

    kind = "ensemble"

    def __init__(self, obs_dim: int, act_dim: int, config: EnsembleConfig = EnsembleConfig(),
                 device: torch.device | str = "cpu"):
        if int(obs_dim) < 1 or int(act_dim) < 1:
            raise ValueError(f"EnsembleDynamics: obs_dim and act_dim must be >= 1, got {obs_dim}, {act_dim}")
        self.obs_dim, self.act_dim, self.config = int(obs_dim), int(act_dim), config
        self.device = torch.device(device)
        with torch.random.fork_rng(devices=[]):  # seeded init without touching the global RNG
            torch.manual_seed(config.seed)
            self.net = EnsembleNet(self.obs_dim + self.act_dim, self.obs_dim, config).to(self.device)
        self.norm: Optional[DynamicsNormalizers] = None
        self.elites: list[int] = list(range(config.elites))
        self.holdout_mse: list[float] = []
        self.steps_done, self.epochs_done = 0, 0
        self._gen = torch.Generator(device=self.device).manual_seed(config.seed)

    def modules_to_count(self) -> list[nn.Module]:
        return [self.net]

    def _require_fit(self) -> DynamicsNormalizers:
        if self.norm is None:
            raise RuntimeError("EnsembleDynamics: call fit() (or load a saved model) before predicting")
        return self.norm

    # ----------------------------------------------------------------------------- training
    def _loss(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        # x [E, b, in], y [E, b, d] -> scalar: sum over members of the Gaussian NLL + regularisers
        mean, logvar = self.net(x)
        nll = (((mean - y) ** 2) * torch.exp(-logvar) + logvar).mean(dim=(1, 2)).sum()
        bounds = self.config.logvar_bound_coef * (self.net.max_logvar.sum() - self.net.min_logvar.sum())
        decay = sum(wd * 0.5 * (layer.weight ** 2).sum()
                    for wd, layer in zip(self.config.weight_decays, self.net.mlp.layers))
        return nll + bounds + decay

    @torch.no_grad()
    def member_mse(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Per-member MSE of the mean Δs: x [N, in] (z-scored), y [N, d] (raw Δs) -> [E]."""
        return ((self.net(x)[0] - y) ** 2).mean(dim=(1, 2))

    def _arrays(self, data: Transitions, name: str) -> tuple[torch.Tensor, ...]:
        o = as_batch(data.observations, f"{name}.observations", self.obs_dim, self.device)
        a = as_batch(data.actions, f"{name}.actions", self.act_dim, self.device)
        n = as_batch(data.next_observations, f"{name}.next_observations", self.obs_dim, self.device)
        return self._require_fit().inputs(o, a), n - o, o, n  # inputs, Δs, s, s'

    def select_elites(self, data: Transitions) -> list[int]:
        """Set (and return) the elites: the members with the lowest mean-Δs MSE on ``data``."""
        check_transitions(data, "data", self.obs_dim, self.act_dim)
        x, y, _, _ = self._arrays(data, "data")
        mse = self.member_mse(x, y)
        self.holdout_mse = mse.tolist()
        self.elites = sorted(torch.argsort(mse)[: self.config.elites].tolist())
        return self.elites

    def fit(self, train: Transitions, heldout: Optional[Transitions] = None,
            steps: Optional[int] = None, progress: bool = True) -> dict[str, list[float]]:
        """Train with bootstrap, holdout early stopping and a gradient-step cap (module docstring).

        History per epoch: ``epoch``, ``step``, ``train_loss``, ``holdout_mse`` (mean over members)
        and, with ``heldout``, ``heldout_rmsd`` / ``heldout_pearson`` / ``heldout_pearson_delta``
        (one random-elite sample per input).
        """
        c = self.config
        check_transitions(train, "train", self.obs_dim, self.act_dim)
        if heldout is not None:
            check_transitions(heldout, "heldout", self.obs_dim, self.act_dim)
        max_steps = int(c.max_steps if steps is None else steps)
        if max_steps < 1:
            raise ValueError(f"fit: steps must be >= 1, got {max_steps}")
        if len(train) < 2:
            raise ValueError(f"fit: train needs at least 2 rows (train + holdout), got {len(train)}")
        if self.norm is None:  # statistics from the (first) training data only
            self.norm = DynamicsNormalizers.fit(train, "delta")
        x_all, y_all, _, _ = self._arrays(train, "train")
        perm = torch.randperm(len(train), generator=self._gen, device=self.device)
        n_hold = max(1, min(int(len(train) * c.holdout_fraction), c.max_holdout, len(train) - 1))
        x_hold, y_hold = x_all[perm[:n_hold]], y_all[perm[:n_hold]]
        x_tr, y_tr = x_all[perm[n_hold:]], y_all[perm[n_hold:]]
        n, e = len(x_tr), c.members
        rows = (torch.randint(n, (e, n), generator=self._gen, device=self.device) if c.bootstrap
                else torch.arange(n, device=self.device).expand(e, n))  # [E, N] per-member rows
        opt = torch.optim.Adam(self.net.parameters(), lr=c.lr)
        best = self.member_mse(x_hold, y_hold)  # [E]
        snapshot = {k: v.clone() for k, v in self.net.state_dict().items()}
        hist: dict[str, list[float]] = {"epoch": [], "step": [], "train_loss": [], "holdout_mse": []}
        stale, step0 = 0, self.steps_done
        while self.steps_done - step0 < max_steps and (c.max_epochs is None or len(hist["epoch"]) < c.max_epochs):
            order = torch.argsort(torch.rand(e, n, generator=self._gen, device=self.device), dim=1)
            epoch_rows, total, batches = torch.gather(rows, 1, order), 0.0, 0
            for start in range(0, n, c.batch_size):
                if self.steps_done - step0 >= max_steps:
                    break
                idx = epoch_rows[:, start:start + c.batch_size]  # [E, b]
                loss = self._loss(x_tr[idx], y_tr[idx])
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                self.steps_done, total, batches = self.steps_done + 1, total + float(loss.detach()), batches + 1
            self.epochs_done += 1
            mse = self.member_mse(x_hold, y_hold)
            improved = (best - mse) / best.clamp_min(1e-12) > c.improvement  # [E]
            if improved.any():
                best = torch.where(improved, mse, best)
                for k, v in self.net.state_dict().items():  # keep each improved member's weights
                    if v.dim() == 3 and v.shape[0] == e:
                        snapshot[k][improved] = v[improved]
            stale = 0 if improved.any() else stale + 1
            for key, val in (("epoch", self.epochs_done), ("step", self.steps_done),
                             ("train_loss", total / max(batches, 1)), ("holdout_mse", float(mse.mean()))):
                hist[key].append(val)
            if heldout is not None:
                for key, val in self.evaluate(heldout).items():
                    hist.setdefault(f"heldout_{key}", []).append(val)
            if progress:
                print(f"[ensemble] epoch {self.epochs_done} step {self.steps_done} "
                      f"loss {hist['train_loss'][-1]:.4g} holdout_mse {hist['holdout_mse'][-1]:.4g}")
            if stale >= c.patience:
                break
        snapshot.update(max_logvar=self.net.max_logvar.detach(), min_logvar=self.net.min_logvar.detach())
        self.net.load_state_dict(snapshot)
        mse = self.member_mse(x_hold, y_hold)
        self.holdout_mse = mse.tolist()
        self.elites = sorted(torch.argsort(mse)[: c.elites].tolist())
        return hist

    @torch.no_grad()
    def evaluate(self, data: Transitions, rows: Optional[int] = None, seed: int = 0) -> dict[str, float]:
        """One random-elite sample per input on up to ``rows`` rows: RMSD / Pearson (s', Δs)."""
        rows = min(len(data), rows or self.config.eval_rows)
        g = torch.Generator(device=self.device).manual_seed(seed)
        _, _, obs, nxt = self._arrays(data.subset(slice(0, rows)), "data")
        act = as_batch(data.actions[:rows], "data.actions", self.act_dim, self.device)
        return prediction_metrics(self.sample(obs, act, 1, g)[0], obs, nxt)

    # ----------------------------------------------------------------------------- prediction
    @torch.no_grad()
    def predict_members(self, obs: Any, act: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """Every member's next-state mean ``s + mu_i`` and std, raw units: ([E, B, d], [E, B, d])."""
        o, a = self._inputs(obs, act)
        mean, logvar = self.net(self._require_fit().inputs(o, a))
        return o + mean, torch.exp(0.5 * logvar)

    @torch.no_grad()
    def sample(self, obs: Any, act: Any, n: int = 1,
               generator: Optional[torch.Generator] = None) -> torch.Tensor:
        """``n`` next states per input, each from a uniformly drawn elite's Gaussian: [n, B, d]."""
        if int(n) < 1:
            raise ValueError(f"sample: n must be >= 1, got {n}")
        means, stds = self.predict_members(obs, act)  # [E, B, d]
        gen = generator if generator is not None else self._gen
        b = means.shape[1]
        elites = torch.as_tensor(self.elites, device=self.device)
        pick = elites[torch.randint(len(elites), (int(n), b), generator=gen, device=self.device)]  # [n, B]
        cols = torch.arange(b, device=self.device).expand(int(n), b)
        eps = torch.randn((int(n), b, self.obs_dim), generator=gen, device=self.device)
        return means[pick, cols] + stds[pick, cols] * eps

    @torch.no_grad()
    def uncertainty(self, obs: Any, act: Any, **kwargs: Any) -> dict[str, torch.Tensor]:
        """``docirl.uncertainty.ensemble_heuristics`` over the elites (raw units), each [B]:
        ``mopo_max_std``, ``ensemble_var``, ``ensemble_std`` (the penalty kind ``mopo_max_sigma`` reads
        ``mopo_max_std``)."""
        if kwargs:
            raise TypeError(f"EnsembleDynamics.uncertainty takes no options, got {sorted(kwargs)}")
        means, stds = self.predict_members(obs, act)
        return ensemble_heuristics(means[self.elites], stds[self.elites])

    # ----------------------------------------------------------------------------- persistence
    def save(self, directory: str) -> None:
        """``weights.pt`` (all members and bounds) + ``model.json`` (config, elites, normalisers)."""
        norm = self._require_fit()
        write_checkpoint(directory, self.kind, asdict(self.config), self.net.state_dict(), extra={
            "obs_dim": self.obs_dim, "act_dim": self.act_dim, "elites": self.elites,
            "holdout_mse": self.holdout_mse, "steps_done": self.steps_done,
            "epochs_done": self.epochs_done, "normalizers": norm.to_dict()})

    @classmethod
    def load(cls, directory: str, device: torch.device | str = "cpu") -> "EnsembleDynamics":
        meta, state = read_checkpoint(directory, cls.kind, device)
        cfg = dict(meta["config"])
        cfg.update(hidden=tuple(cfg["hidden"]), weight_decays=tuple(cfg["weight_decays"]))
        model = cls(meta["obs_dim"], meta["act_dim"], EnsembleConfig(**cfg), device)
        model.net.load_state_dict(state)
        model.norm = DynamicsNormalizers.from_dict(meta["normalizers"])
        model.elites = [int(i) for i in meta["elites"]]
        model.holdout_mse = [float(v) for v in meta["holdout_mse"]]
        model.steps_done, model.epochs_done = int(meta["steps_done"]), int(meta["epochs_done"])
        return model
