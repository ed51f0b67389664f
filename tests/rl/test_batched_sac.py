"""Seed-batched SAC: S seeds trained as one batched update equal each seed trained alone by SAC."""

import io

import numpy as np
import pytest
import torch

from docirl.rl.batched_sac import SeedBatchedSAC, stack_batches
from docirl.rl.sac import SAC, SACConfig, TanhGaussianActor

OBS, ACT, B = 5, 2, 64
SEEDS = (3, 0, 11)
CFG = SACConfig(hidden=(32, 32), batch_size=B)


def _batch(rng, n=B):
    return {"observations": torch.as_tensor(rng.normal(size=(n, OBS)), dtype=torch.float32),
            "actions": torch.as_tensor(rng.uniform(-1, 1, (n, ACT)), dtype=torch.float32),
            "next_observations": torch.as_tensor(rng.normal(size=(n, OBS)), dtype=torch.float32),
            "terminals": torch.as_tensor(rng.random(n) < 0.3, dtype=torch.float32),
            "rewards": torch.as_tensor(rng.normal(size=n), dtype=torch.float32)}


def _expert(rng, n=32):
    return {"observations": torch.as_tensor(rng.normal(size=(n, OBS)), dtype=torch.float32),
            "actions": torch.as_tensor(rng.uniform(-0.9, 0.9, (n, ACT)), dtype=torch.float32)}


def _single_params(agent: SAC) -> dict[str, torch.Tensor]:
    """Actor (as [in, out]), critic and target weights and log α of a single-seed agent."""
    linears = [m for m in agent.actor.trunk if isinstance(m, torch.nn.Linear)]
    out = {f"actor.{i}.w": m.weight.detach().t() for i, m in enumerate(linears)}
    out.update({f"actor.{i}.b": m.bias.detach() for i, m in enumerate(linears)})
    for name, net in (("critic", agent.critic), ("target", agent.critic_target)):
        for i, layer in enumerate(net.layers):
            out[f"{name}.{i}.w"], out[f"{name}.{i}.b"] = layer.weight.detach(), layer.bias.detach()[:, 0]
    out["log_alpha"] = agent.log_alpha.detach()
    return out


def _seed_params(agent: SeedBatchedSAC, s: int) -> dict[str, torch.Tensor]:
    E = agent.config.n_critics
    out = {f"actor.{i}.w": m.weight.detach()[s] for i, m in enumerate(agent.actor.layers)}
    out.update({f"actor.{i}.b": m.bias.detach()[s, 0] for i, m in enumerate(agent.actor.layers)})
    for name, net in (("critic", agent.critic), ("target", agent.critic_target)):
        for i, layer in enumerate(net.layers):
            out[f"{name}.{i}.w"] = layer.weight.detach()[s * E:(s + 1) * E]
            out[f"{name}.{i}.b"] = layer.bias.detach()[s * E:(s + 1) * E, 0]
    out["log_alpha"] = agent.log_alpha.detach()[s]
    return out


def _run_single(seed, batches, experts, config, reward_fn=None):
    torch.manual_seed(seed)
    agent = SAC(OBS, ACT, config)
    metrics = [agent.update(b, reward_fn=reward_fn, expert_batch=e) for b, e in zip(batches, experts)]
    return agent, metrics


@pytest.mark.parametrize("bc_weight,precision,tol", [(0.0, "fp32", 1e-5), (0.25, "fp32", 1e-5),
                                                      (0.25, "bf16", 1e-4)])
def test_batched_seeds_equal_single_seed_runs(rng, bc_weight, precision, tol):
    """3 seeds x 30 updates: each seed's parameters and losses are those of SAC run alone in the same
    precision (observed: equal to the last bit or within 3e-8)."""
    cfg = SACConfig(hidden=(32, 32), batch_size=B, bc_weight=bc_weight, actor_lr=1e-3, critic_lr=1e-3,
                    alpha_lr=1e-3, precision=precision)
    n = 30
    batches = [[_batch(rng) for _ in range(n)] for _ in SEEDS]  # per-seed data streams
    experts = [[_expert(rng) if bc_weight else None for _ in range(n)] for _ in SEEDS]
    torch.manual_seed(1234)
    before = torch.get_rng_state()
    batched = SeedBatchedSAC(OBS, ACT, SEEDS, cfg)
    assert torch.equal(torch.get_rng_state(), before)  # construction leaves the global generator alone
    for s, seed in enumerate(SEEDS):  # identical initialisation
        torch.manual_seed(seed)
        ref = _single_params(SAC(OBS, ACT, cfg))
        got = _seed_params(batched, s)
        assert all(torch.equal(ref[k], got[k]) for k in ref)
    batched_metrics = []
    for i in range(n):
        stacked = stack_batches([batches[s][i] for s in range(len(SEEDS))])
        exp = stack_batches([experts[s][i] for s in range(len(SEEDS))]) if bc_weight else None
        batched_metrics.append(batched.update(stacked, expert_batch=exp))
    assert batched.num_updates == n
    for s, seed in enumerate(SEEDS):
        single, single_metrics = _run_single(seed, batches[s], experts[s], cfg)
        ref, got = _single_params(single), _seed_params(batched, s)
        for k in ref:
            torch.testing.assert_close(got[k], ref[k], rtol=10 * tol, atol=tol,
                                       msg=lambda m: f"seed {seed} {k}: {m}")
            assert got[k].dtype == torch.float32
        for i in range(n):
            for k, v in single_metrics[i].items():
                assert batched_metrics[i][k][s] == pytest.approx(v, rel=10 * tol, abs=tol), (seed, i, k)
        obs = rng.normal(size=(7, OBS)).astype(np.float32)
        np.testing.assert_allclose(batched.act(np.stack([obs] * 3))[s], single.act(obs), atol=1e-5)
    # the seeds really differ (independent initialisations and data)
    assert not torch.allclose(_seed_params(batched, 0)["actor.0.w"], _seed_params(batched, 1)["actor.0.w"])


def test_reward_fn_and_actor_export(rng):
    """A batched reward_fn gets [S, B, ...] inputs; actor_state_dict loads into TanhGaussianActor."""
    agent = SeedBatchedSAC(OBS, ACT, (0, 1), CFG)
    b = stack_batches([_batch(rng), _batch(rng)])
    seen = {}

    def reward_fn(obs, act, next_obs):
        seen["shape"] = obs.shape
        return obs.sum(-1) - act.sum(-1)

    m = agent.update({k: v for k, v in b.items() if k != "rewards"}, reward_fn=reward_fn)
    assert seen["shape"] == (2, B, OBS) and len(m["critic_loss"]) == 2
    assert m["reward_mean"][1] == pytest.approx(float((b["observations"][1].sum(-1) - b["actions"][1].sum(-1)).mean()),
                                                rel=1e-5)
    actor = TanhGaussianActor(OBS, ACT, CFG.hidden)
    actor.load_state_dict(agent.actor_state_dict(1))
    obs = rng.normal(size=(4, OBS)).astype(np.float32)
    np.testing.assert_allclose(actor.act(torch.as_tensor(obs)).numpy(), agent.act(np.stack([obs, obs]))[1], atol=1e-6)
    with pytest.raises(ValueError, match=r"leading seed dimension of 2"):
        agent.update(_batch(rng))
    with pytest.raises(KeyError, match="no 'rewards' and no reward_fn"):
        agent.update({k: v for k, v in b.items() if k != "rewards"})
    with pytest.raises(ValueError, match="at least one seed"):
        SeedBatchedSAC(OBS, ACT, (), CFG)


def test_state_dict_round_trip_continues_identically(rng):
    a1 = SeedBatchedSAC(OBS, ACT, (5, 6), CFG)
    for _ in range(4):
        a1.update(stack_batches([_batch(rng), _batch(rng)]))
    buf = io.BytesIO()
    torch.save(a1.state_dict(), buf)
    buf.seek(0)
    a2 = SeedBatchedSAC(OBS, ACT, (5, 6), CFG)
    a2.load_state_dict(torch.load(buf, weights_only=False))
    batches = [stack_batches([_batch(rng), _batch(rng)]) for _ in range(3)]
    for agent in (a1, a2):  # weights, Adam moments and the per-seed generators restored
        for b in batches:
            agent.update(b)
    for s in range(2):
        p1, p2 = _seed_params(a1, s), _seed_params(a2, s)
        assert all(torch.equal(p1[k], p2[k]) for k in p1)
    with pytest.raises(ValueError, match=r"seeds=\[5, 6\]"):
        SeedBatchedSAC(OBS, ACT, (5, 7), CFG).load_state_dict(a1.state_dict())


def test_seed_state_dicts_are_sac_checkpoints_both_ways(rng):
    """A seed of a batched run saved in SAC's format continues identically in a single-seed SAC, and a
    batched agent loaded from per-seed SAC checkpoints continues as the batched run."""
    cfg = SACConfig(hidden=(16, 16), batch_size=B, bc_weight=0.0)
    batched = SeedBatchedSAC(OBS, ACT, (2, 7), cfg)
    for _ in range(4):
        batched.update(stack_batches([_batch(rng), _batch(rng)]))
    states = [batched.seed_state_dict(s) for s in range(2)]
    gen_states = [g.get_state() for g in batched.generators]
    more = [[_batch(rng) for _ in range(3)] for _ in range(2)]
    reloaded = SeedBatchedSAC(OBS, ACT, (2, 7), cfg)
    buf = io.BytesIO()
    torch.save(states, buf)
    buf.seek(0)
    reloaded.load_seed_state_dicts(torch.load(buf, weights_only=False))
    for g, st in zip(reloaded.generators, gen_states):
        g.set_state(st)
    for i in range(3):
        for agent in (batched, reloaded):
            agent.update(stack_batches([more[0][i], more[1][i]]))
    for s in range(2):
        p1, p2 = _seed_params(batched, s), _seed_params(reloaded, s)
        assert all(torch.equal(p1[k], p2[k]) for k in p1)
        single = SAC(OBS, ACT, cfg)
        single.load_state_dict(states[s])
        torch.set_rng_state(gen_states[s])  # the single-seed agent samples from the global generator
        for b in more[s]:
            single.update(b)
        ref = _single_params(single)
        for k, v in _seed_params(batched, s).items():
            torch.testing.assert_close(v, ref[k], rtol=1e-4, atol=1e-5)
    with pytest.raises(ValueError, match="different numbers of updates"):
        reloaded.load_seed_state_dicts([states[0], {**states[1], "num_updates": 9}])
