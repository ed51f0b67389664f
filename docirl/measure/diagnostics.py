"""Why a learned policy peaks and collapses: model error and uncertainty where the policy goes.

Evaluation-side only. At each evaluation the runner gives ``policy_diagnostics`` the real
transitions the current policy visited in the real environment (``evaluate_in_env(collect=True)``).
It measures, for logging and plotting (notebook 05), never for the learner:

* ``diag_model_error_policy`` / ``_data``: the model's one-sample error ||ŝ' - s'||² (mean over
  state dims, in units of the data's per-dimension s' std) on the policy's own real (s, a, s') and
  on offline data rows; ``diag_model_error_ratio`` = policy / data;
* ``diag_u_policy`` / ``_data`` / ``_ratio``: the uncertainty u the method uses (its Bellman
  penalty's, else CLARE's weight uncertainty) on the same inputs, and ``diag_penalty_*``: the
  penalty itself (Eq. 8) when the method has one. A penalty that "sees" the model's errors has
  ``diag_u_ratio`` rising with ``diag_model_error_ratio``;
* ``diag_u_error_spearman_policy``: Spearman's rank correlation between u and the one-sample error
  over the policy's visited rows (does u rank *where* on the policy's path the model is wrong?), and
  ``diag_u_error_spearman_pooled`` over those rows and the data rows together (does u also separate
  the policy's states from the data's as the error does?);
* ``diag_learned_return_env`` / ``_model``: the learned reward r_θ summed along the real episodes
  and along deterministic model rollouts of the same length from the same start states (the true
  reward is not available in the model, so both use r_θ); ``diag_return_gap`` = model - env.

Nothing here may change training: every random number comes from a private generator, torch's
global generator is restored afterwards (``torch.random.fork_rng``) and no learner state is
written (``tests/test_reward_leaks.py`` checks that a run with and without diagnostics trains
identically).
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import torch

from docirl.data.transitions import Transitions
from docirl.measure.analysis import spearman
from docirl.irl.penalty import PenaltyConfig, penalty_terms, uncertainty_u


def _u_config(learner: Any) -> Optional[PenaltyConfig]:
    """The uncertainty the method itself uses: its penalty's, else CLARE's weight uncertainty."""
    cfg = learner.config
    if cfg.penalty.kind != "none":
        return cfg.penalty
    return getattr(cfg, "weight_uncertainty", None)


def _error(learner: Any, obs, act, nxt, scale, gen) -> torch.Tensor:
    pred = torch.as_tensor(learner.model.sample(obs, act, n=1, generator=gen)[0]).to(learner.device)
    return (((pred - nxt) / scale) ** 2).mean(-1)  # [B]


@torch.no_grad()
def _model_learned_return(learner: Any, starts: torch.Tensor, lengths: list[int], gen: torch.Generator) -> float:
    """Mean over episodes of sum r_θ along deterministic model rollouts of the given lengths."""
    obs, alive = starts.clone(), torch.ones(starts.shape[0], dtype=torch.bool, device=learner.device)
    total = torch.zeros(starts.shape[0], device=learner.device)
    limit = torch.as_tensor(lengths, device=learner.device)
    for t in range(int(max(lengths))):
        act = learner.sac.actor.act(obs, deterministic=True)
        r = learner.reward(obs, act)
        active = alive & (t < limit)
        total = total + torch.where(active, r, torch.zeros_like(r))
        nxt = torch.as_tensor(learner.model.sample(obs, act, n=1, generator=gen)[0]).to(learner.device)
        finite = torch.isfinite(nxt).all(-1)
        done = torch.as_tensor(learner.done_fn(obs, act, torch.where(finite[:, None], nxt, obs)),
                               device=learner.device).bool()
        alive = alive & finite & ~done
        obs = torch.where(finite[:, None], nxt, obs)
        if not bool((alive & (t + 1 < limit)).any()):
            break
    return float(total.mean())


@torch.no_grad()
def policy_diagnostics(learner: Any, visited: Transitions, data_rows: int = 2000, seed: int = 0) -> dict[str, float]:
    """The ``diag_*`` metrics of the module docstring for the policy's real ``visited`` transitions."""
    if len(visited) == 0:
        raise ValueError("policy_diagnostics: no visited transitions")
    devices = [learner.device] if learner.device.type == "cuda" else []
    with torch.random.fork_rng(devices=devices):
        gen = torch.Generator(device=learner.device).manual_seed(seed)
        dev = learner.device
        p_obs = torch.as_tensor(visited.observations, dtype=torch.float32, device=dev)
        p_act = torch.as_tensor(visited.actions, dtype=torch.float32, device=dev)
        p_nxt = torch.as_tensor(visited.next_observations, dtype=torch.float32, device=dev)
        n_data = learner.data["observations"].shape[0]
        idx = torch.randperm(n_data, generator=gen, device=gen.device)[:data_rows].to(dev)
        d_obs, d_act, d_nxt = (learner.data[k][idx] for k in ("observations", "actions", "next_observations"))
        scale = learner.data["next_observations"].std(0) + 1e-6  # [obs_dim]
        err_p, err_d = _error(learner, p_obs, p_act, p_nxt, scale, gen), _error(learner, d_obs, d_act, d_nxt, scale, gen)
        out = {"diag_model_error_policy": float(err_p.mean()), "diag_model_error_data": float(err_d.mean())}
        out["diag_model_error_ratio"] = out["diag_model_error_policy"] / max(out["diag_model_error_data"], 1e-12)
        cfg = _u_config(learner)
        if cfg is not None and cfg.kind != "none":
            # the learner's own chunked call, with this private generator instead of the run's
            unc_p = learner.model_uncertainty(p_obs, p_act, generator=gen)
            unc_d = learner.model_uncertainty(d_obs, d_act, generator=gen)
            uu_p, uu_d = uncertainty_u(unc_p, cfg), uncertainty_u(unc_d, cfg)  # [N], [data_rows]
            u_p, u_d = float(uu_p.mean()), float(uu_d.mean())
            out.update(diag_u_policy=u_p, diag_u_data=u_d, diag_u_ratio=u_p / max(u_d, 1e-12),
                       diag_u_error_spearman_policy=spearman(uu_p.cpu().numpy(), err_p.cpu().numpy()),
                       diag_u_error_spearman_pooled=spearman(torch.cat([uu_p, uu_d]).cpu().numpy(),
                                                             torch.cat([err_p, err_d]).cpu().numpy()))
            if cfg is learner.config.penalty and cfg.active:
                pen_p = float(penalty_terms(unc_p, cfg, learner.u_scale, learner.z_scale)["penalty"].mean())
                pen_d = float(penalty_terms(unc_d, cfg, learner.u_scale, learner.z_scale)["penalty"].mean())
                out.update(diag_penalty_policy=pen_p, diag_penalty_data=pen_d)
        slices = visited.episode_slices()
        lengths = [s.stop - s.start for s in slices]
        r_env = learner.reward(p_obs, p_act)  # [N]
        out["diag_learned_return_env"] = float(np.mean([float(r_env[s].sum()) for s in slices]))
        out["diag_learned_return_model"] = _model_learned_return(learner, p_obs[[s.start for s in slices]],
                                                                 lengths, gen)
        out["diag_return_gap"] = out["diag_learned_return_model"] - out["diag_learned_return_env"]
    return out
