"""Measurements of dynamics models behind Table I, Fig. 2-3 and notebooks 02-04.

Metric conventions (as the paper's Table I magnitudes suggest): every number scores ONE sampled next state per input
(``n_average=1``; for the ensemble a random elite's Gaussian sample, for the DDM one sampler run)
unless ``n_average`` says otherwise. RMSD is over raw (unnormalised) state entries; Pearson is over
the flattened entries of s' and, because s' ≈ s inflates it, also over the flattened Δs = s' - s.
"""

from __future__ import annotations

import time
from typing import Any, Iterable, Optional

import numpy as np
import torch

from docirl.data.transitions import Transitions
from docirl.dynamics.base import prediction_metrics


def _arrays(data: Transitions, rows: Optional[int], device="cpu"):
    n = len(data) if rows is None else min(rows, len(data))
    return tuple(torch.as_tensor(getattr(data, k)[:n], device=device)
                 for k in ("observations", "actions", "next_observations"))


@torch.no_grad()
def heldout_metrics(model: Any, heldout: Transitions, rows: Optional[int] = None, seed: int = 0,
                    n_average: int = 1) -> dict[str, float]:
    """RMSD / Pearson(s') / Pearson(Δs) of the mean of ``n_average`` samples per held-out input."""
    obs, act, nxt = _arrays(heldout, rows, model.device)
    g = torch.Generator(device=model.device).manual_seed(seed)
    pred = model.sample(obs, act, n=n_average, generator=g).mean(dim=0)  # [B, d]
    return prediction_metrics(pred, obs, nxt)


def heldout_metrics_over_draws(model: Any, heldout: Transitions, rows: Optional[int], draws: int,
                               keys: Iterable[str] = ("rmsd", "pearson", "pearson_delta")) -> dict[str, float]:
    """``heldout_metrics`` of one sample per input over evaluation seeds 0 .. draws-1: ``{key}`` the
    mean and ``{key}_std`` the sample std (ddof=1; 0 for a single draw) of each of ``keys``."""
    per_draw = [heldout_metrics(model, heldout, rows=rows, seed=d) for d in range(draws)]
    out = {}
    for key in keys:
        v = np.array([m[key] for m in per_draw])
        out[key] = float(v.mean())
        out[f"{key}_std"] = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    return out


@torch.no_grad()
def accuracy_vs_nfe(ddm: Any, heldout: Transitions, samplers: Iterable[Any], rows: int = 5000,
                    seed: int = 0) -> list[dict]:
    """For each ``SamplerConfig``: NFE, one-sample held-out metrics and samples/s on ``rows`` inputs."""
    from docirl.dynamics.sampler import network_evaluations

    obs, act, nxt = _arrays(heldout, rows, ddm.device)
    out = []
    default = ddm.sampler_cfg
    try:
        for cfg in samplers:
            ddm.sampler_cfg = cfg
            g = torch.Generator(device=ddm.device).manual_seed(seed)
            start = time.perf_counter()
            pred = ddm.sample(obs, act, n=1, generator=g)[0]
            elapsed = time.perf_counter() - start
            out.append({"sampler": cfg.kind, "steps": cfg.steps, "nfe": network_evaluations(cfg),
                        **prediction_metrics(pred, obs, nxt), "samples_per_s": len(obs) / elapsed})
    finally:
        ddm.sampler_cfg = default
    return out


def shifted_inputs(data: Transitions, kind: str, rng: np.random.Generator, rows: int,
                   scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(obs, act) for an in- or out-of-distribution probe of ``rows`` dataset rows.

    ``data``: the dataset's own pairs; ``random_actions``: dataset states with uniform random
    actions in [-1, 1]; ``perturbed_states``: states moved by ``scale`` per-dimension standard
    deviations of Gaussian noise, dataset actions.
    """
    idx = rng.choice(len(data), size=min(rows, len(data)), replace=False)
    obs, act = data.observations[idx], data.actions[idx]
    if kind == "data":
        return obs, act
    if kind == "random_actions":
        return obs, rng.uniform(-1, 1, size=act.shape).astype(np.float32)
    if kind == "perturbed_states":
        noise = rng.normal(size=obs.shape) * data.observations.std(0) * scale
        return (obs + noise).astype(np.float32), act
    raise ValueError(f"shifted_inputs: kind must be data, random_actions or perturbed_states, got {kind!r}")


@torch.no_grad()
def sampling_throughput(model: Any, obs_dim: int, act_dim: int, batch: int = 50_000, repeats: int = 3,
                        seed: int = 0) -> float:
    """Next-state samples per second at ``batch`` inputs (best of ``repeats``), inputs ~ N(0, 1)."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(batch, obs_dim, generator=g).to(model.device)
    act = torch.rand(batch, act_dim, generator=g).mul(2).sub(1).to(model.device)
    model.sample(obs[:256], act[:256])  # warm-up
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        model.sample(obs, act, n=1)
        if str(model.device).startswith("cuda"):
            torch.cuda.synchronize()
        best = min(best, time.perf_counter() - start)
    return batch / best


PROBES = ("data", "random_actions", "perturbed_states")
POLICY_PROBE = "other_policy"
"""The probe of states and actions a *policy* visits, not the data's: see ``policy_probe``."""
OTHER_POLICY = {"medium": ("expert", 0.0), "expert": ("medium", 0.0), "medium-expert": ("expert", 0.3)}
"""Dataset level -> (behaviour policy whose visits probe it, Gaussian action noise). Medium-expert
data hold both policies' visits, so a noisy expert (std 0.3) stands for a policy that drifts."""


def policy_probe(task: str, level: str, rows: int, seed: int = 0
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(obs, act, true next obs) of ``rows`` transitions that docirl's behaviour policy of another
    level (``OTHER_POLICY``) visits in the real environment: states and actions where a policy
    goes, not random perturbations, which is where a learned policy takes the model (evaluation
    side: the real environment, as ``docirl.evaluate``)."""
    from docirl import policies
    from docirl.evaluate import evaluate_in_env

    if level not in OTHER_POLICY:
        raise KeyError(f"policy_probe: unknown level {level!r}; expected one of {sorted(OTHER_POLICY)}")
    other, noise = OTHER_POLICY[level]
    policy, rng = policies.load(task, other), np.random.default_rng(seed)

    def act(obs):
        a = np.asarray(policy.act(obs, deterministic=True), np.float32)
        return np.clip(a + noise * rng.standard_normal(a.shape), -1, 1) if noise else a

    parts, total, episode = [], 0, 0
    while total < rows:
        res = evaluate_in_env(act, task, episodes=1, seed=50_000 + 1000 * seed + episode, collect=True)
        parts.append(res.transitions)
        total, episode = total + len(res.transitions), episode + 1
    visited = Transitions.concatenate(parts)
    idx = rng.choice(len(visited), size=rows, replace=False)
    return visited.observations[idx], visited.actions[idx], visited.next_observations[idx]


def probe_inputs(data: Transitions, task: str, rows: int, seed: int = 0, level: Optional[str] = None
                 ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """{probe: (obs, act, true next obs)} for the in-distribution probe, two shifted ones and, when
    the dataset's ``level`` is given, the states and actions another policy visits (``policy_probe``).

    The true s' of every probe comes from the real simulator (``docirl.simulate``), so the
    off-data probes can be scored too.
    """
    from docirl.simulate import simulate_next_observations

    out = {}
    for k, kind in enumerate(PROBES):
        obs, act = shifted_inputs(data, kind, np.random.default_rng(seed + k), rows)
        out[kind] = (obs, act, simulate_next_observations(task, obs, act))
    if level is not None:
        out[POLICY_PROBE] = policy_probe(task, level, rows, seed)
    return out


SCALED_U = "U_scaled"
"""Key of the variant U' = aleatoric / mean_data(aleatoric) + epistemic / mean_data(epistemic): each term of
Eq. 8's U in units of its own mean on the data probe, so the aleatoric term, typically much larger
(docs/measurement-log.md#uncertainty-term-ratios), cannot drown the epistemic one. Not the paper's U;
reported beside it."""


@torch.no_grad()
def probe_uncertainties(model: Any, probes: dict, seed: int = 0, error_samples: int = 1,
                        **kwargs) -> dict[str, dict]:
    """{probe: {"terms": {name: Tensor[B]}, "error": ndarray[B]}}: every uncertainty term and the
    model's actual one-sample error (mean squared, in units of the true s' std of the data probe).

    With ``error_samples`` = n > 1 each probe also gets ``"expected_error"`` ``[B]``, the mean of the
    per-sample error over n samples (the first one included: a low-noise estimate of E[error | s, a],
    the quantity a penalty can hope to rank), and ``"second_error"`` ``[B]``, the error of an
    independent second sample (how predictable a single sample's error is at all). The extra samples are
    drawn after the first, so ``"error"`` and every term are the same as with n = 1. The expected
    error splits exactly into ``"bias_error"`` ``[B]``, the squared error of the n samples' mean, and
    ``"sample_spread"`` ``[B]``, the samples' variance about that mean (ddof 0):
    mean_i ||ŝ_i - s'||² = ||mean_i ŝ_i - s'||² + mean_i ||ŝ_i - mean_i ŝ_i||² (``error_decomposition_table``).
    Where the model has ``aleatoric`` and ``epistemic`` terms, ``U`` is their sum (Eq. 8) and
    ``U_scaled`` the variant of ``SCALED_U``.
    """
    if "data" not in probes:
        raise KeyError(f"probe_uncertainties: probes need a 'data' entry (the error's scale); got {sorted(probes)}")
    if error_samples < 1:
        raise ValueError(f"probe_uncertainties: error_samples must be >= 1, got {error_samples}")
    scale = np.asarray(probes["data"][2]).std(0) + 1e-6

    def sample_error(pred, nxt):  # [n, B, D], [B, D] -> [n, B]
        return (((pred - nxt) / scale) ** 2).mean(-1)

    def sample(obs, act, n, g):  # [n, B, D] raw next states
        return model.sample(obs, act, n=n, generator=g).cpu().numpy()

    out = {}
    for name, (obs, act, nxt) in probes.items():
        g = torch.Generator(device=model.device).manual_seed(seed)
        # DDM-like models take a generator (and K, M); the ensemble's heuristics are deterministic
        takes_generator = getattr(getattr(model, "config", None), "bayesian", None) is not None
        terms = model.uncertainty(obs, act, generator=g, **kwargs) if takes_generator \
            else model.uncertainty(obs, act)
        nxt = np.asarray(nxt)
        first_pred = sample(obs, act, 1, g)  # [1, B, D]
        first = sample_error(first_pred, nxt)  # [1, B]
        terms = {k: v.detach().cpu().numpy() for k, v in terms.items()}
        if "aleatoric" in terms and "epistemic" in terms:  # the DDM's U of the Ours penalty (Eq. 8)
            terms["U"] = terms["aleatoric"] + terms["epistemic"]
        out[name] = {"terms": terms, "error": first[0]}
        if error_samples > 1:
            preds = np.concatenate([first_pred, sample(obs, act, error_samples - 1, g)])  # [n, B, D]
            errors = sample_error(preds, nxt)  # [n, B]
            out[name]["second_error"] = errors[1]
            out[name]["expected_error"] = errors.mean(0)
            out[name]["bias_error"] = sample_error(preds.mean(0, keepdims=True), nxt)[0]
            out[name]["sample_spread"] = sample_error(preds, preds.mean(0)).mean(0)
    if "U" in out["data"]["terms"]:
        mean = {k: float(np.mean(out["data"]["terms"][k])) for k in ("aleatoric", "epistemic")}
        for per in out.values():
            per["terms"][SCALED_U] = sum(per["terms"][k] / max(mean[k], 1e-12) for k in mean)
    return out


def ood_table(measured: dict[str, dict]):
    """Median of every term (and of the actual error) per model and probe, with each term's ratio to
    its on-data median. ``measured``: model kind -> ``probe_uncertainties`` output."""
    import pandas as pd

    rows = []
    for kind, per_probe in measured.items():
        probes = list(per_probe)
        for term in per_probe["data"]["terms"]:
            row = {"model": kind, "term": term}
            base = np.median(per_probe["data"]["terms"][term])
            for probe in probes:
                row[probe] = np.median(per_probe[probe]["terms"][term])
                if probe != "data":
                    row[f"{probe} / data"] = row[probe] / base if base > 0 else float("nan")
            rows.append(row)
        rows.append({"model": kind, "term": "actual error",
                     **{p: np.median(per_probe[p]["error"]) for p in probes},
                     **{f"{p} / data": np.median(per_probe[p]["error"]) / np.median(per_probe["data"]["error"])
                        for p in probes if p != "data"}})
    return pd.DataFrame(rows).set_index(["model", "term"])


def calibration_table(measured: dict[str, dict]):
    """Spearman(term, actual one-sample error) per model, term and probe, and pooled over the probes
    (what a penalty faces: it must rank off-data inputs above on-data ones)."""
    import pandas as pd

    rows = []
    for kind, per_probe in measured.items():
        probes = list(per_probe)
        for term in per_probe["data"]["terms"]:
            row = {"model": kind, "term": term}
            for probe in probes:
                row[probe] = spearman(per_probe[probe]["terms"][term], per_probe[probe]["error"])
            row["pooled"] = spearman(np.concatenate([per_probe[p]["terms"][term] for p in probes]),
                                     np.concatenate([per_probe[p]["error"] for p in probes]))
            rows.append(row)
    return pd.DataFrame(rows).set_index(["model", "term"])


def _pooled_and_at(a_of, b_of, probes: list, probe: str) -> tuple[float, float]:
    """(Spearman pooled over ``probes``, Spearman on ``probe``) of ``a_of(p)`` against ``b_of(p)``,
    each a ``[B]`` array per probe name."""
    pooled = spearman(np.concatenate([a_of(p) for p in probes]), np.concatenate([b_of(p) for p in probes]))
    return pooled, spearman(a_of(probe), b_of(probe))


def common_target_table(measured: dict[str, dict], probe: str):
    """Spearman(term, error) with every model's uncertainty ranking every model's *expected* error.

    ``measured``: model kind -> ``probe_uncertainties(..., error_samples > 1)`` on the same probes (rows
    aligned). Index (model, term) of the uncertainty; columns ``"<target> error, pooled"`` and
    ``"<target> error, <probe>"`` per target model. Ranking the same target separates two causes of a low
    calibration Spearman: an uncertainty that misses where the model is wrong, and an error that is
    hard to rank at all (``error_noise_table``).
    """
    import pandas as pd

    targets = [k for k, per in measured.items() if "expected_error" in per["data"]]
    if not targets:
        raise KeyError("common_target_table: no model has 'expected_error'; call probe_uncertainties "
                       "with error_samples > 1")
    probes = list(next(iter(measured.values())))
    if probe not in probes:
        raise KeyError(f"common_target_table: probe {probe!r} not among {probes}")

    rows = []
    for kind, per_probe in measured.items():
        for term in per_probe["data"]["terms"]:
            row = {"model": kind, "term": term}
            for target in targets:
                row[f"{target} error, pooled"], row[f"{target} error, {probe}"] = _pooled_and_at(
                    lambda p: per_probe[p]["terms"][term], lambda p: measured[target][p]["expected_error"],
                    probes, probe)
            rows.append(row)
    return pd.DataFrame(rows).set_index(["model", "term"])


def error_noise_table(measured: dict[str, dict], probe: str):
    """How predictable each model's one-sample error is, whatever the uncertainty.

    Index: model; columns ``E[error] vs error`` (Spearman of the expected error, the best possible
    uncertainty, with the one-sample error that ``calibration_table`` ranks) and ``error vs 2nd
    sample`` (two independent samples' errors), each pooled over the probes and on ``probe``. A model
    whose own samples scatter widely (large aleatoric spread) has a low ceiling: no U can rank its
    one-sample error much better than this.
    """
    import pandas as pd

    rows = []
    for kind, per_probe in measured.items():
        if "expected_error" not in per_probe["data"]:
            continue
        row = {"model": kind}
        for key, name in (("expected_error", "E[error] vs error"), ("second_error", "error vs 2nd sample")):
            row[f"{name}, pooled"], row[f"{name}, {probe}"] = _pooled_and_at(
                lambda p: per_probe[p][key], lambda p: per_probe[p]["error"], list(per_probe), probe)
        rows.append(row)
    if not rows:
        raise KeyError("error_noise_table: no model has 'expected_error'; call probe_uncertainties with error_samples > 1")
    return pd.DataFrame(rows).set_index("model")


def _with_decomposition(measured: dict[str, dict], caller: str) -> list[str]:
    kinds = [k for k, per in measured.items() if "bias_error" in per["data"]]
    if not kinds:
        raise KeyError(f"{caller}: no model has 'bias_error'; call probe_uncertainties with error_samples > 1")
    return kinds


def error_decomposition_table(measured: dict[str, dict], probe: str):
    """Bias or spread: how much of each model's expected one-sample error is the error of its samples'
    mean (bias) rather than their scatter about it.

    E||ŝ - s'||² = ||E ŝ - s'||² + E||ŝ - E ŝ||² per input (``probe_uncertainties``' ``bias_error``
    and ``sample_spread``). Index: model; columns ``bias share, <p>`` = sum of bias / sum of expected
    error over the inputs of probe p (``data``, ``probe``, and all probes ``pooled``), and the median
    of each part on ``probe``. A model with a bias share near 1 draws samples that agree on a wrong s':
    a variance of its samples (its aleatoric term) cannot see that error.
    """
    import pandas as pd

    rows = []
    for kind in _with_decomposition(measured, "error_decomposition_table"):
        per_probe = measured[kind]
        if probe not in per_probe:
            raise KeyError(f"error_decomposition_table: probe {probe!r} not among {list(per_probe)}")

        def share(probes):
            bias = sum(float(np.sum(per_probe[p]["bias_error"])) for p in probes)
            return bias / max(sum(float(np.sum(per_probe[p]["expected_error"])) for p in probes), 1e-12)

        rows.append({"model": kind, "bias share, data": share(["data"]), f"bias share, {probe}": share([probe]),
                     "bias share, pooled": share(list(per_probe)),
                     f"median bias², {probe}": float(np.median(per_probe[probe]["bias_error"])),
                     f"median spread, {probe}": float(np.median(per_probe[probe]["sample_spread"]))})
    return pd.DataFrame(rows).set_index("model")


def spread_bias_ranking_table(measured: dict[str, dict], probe: str, target: str = "ddm"):
    """What each uncertainty term sees: Spearman of the term with its own model's sample spread and
    with its own model's bias² on ``probe``, and with ``target``'s bias² there (the DDM's, the
    error Ours' penalty has to find). Index (model, term); rows aligned across models as in
    ``common_target_table``."""
    import pandas as pd

    kinds = _with_decomposition(measured, "spread_bias_ranking_table")
    if target not in kinds:
        raise KeyError(f"spread_bias_ranking_table: target {target!r} has no 'bias_error'; models with one: {kinds}")
    rows = []
    for kind in kinds:
        if probe not in measured[kind]:
            raise KeyError(f"spread_bias_ranking_table: probe {probe!r} not among {list(measured[kind])}")
        per = measured[kind][probe]
        for term, values in per["terms"].items():
            rows.append({"model": kind, "term": term,
                         f"own spread, {probe}": spearman(values, per["sample_spread"]),
                         f"own bias², {probe}": spearman(values, per["bias_error"]),
                         f"{target} bias², {probe}": spearman(values, measured[target][probe]["bias_error"])})
    return pd.DataFrame(rows).set_index(["model", "term"])


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation (NaN when ``a`` or ``b`` is constant, e.g. the closed-form bound)."""
    from scipy.stats import spearmanr

    a, b = np.asarray(a), np.asarray(b)
    constant = np.allclose(a, a.flat[0]) or np.allclose(b, b.flat[0])
    return float("nan") if constant else float(spearmanr(a, b).statistic)


def tsr_table(measured_by_sampler: dict[str, dict]):
    """TSR (Eq. 9) per (sampler, probe): median Var[s'], the mean penalty per unit η of both
    orientations (``literal`` exp(-Var), ``stability`` 1 - exp(-Var)), the stability penalty
    relative to its value on the data probe, and Spearman(Var, one-step error).

    ``measured_by_sampler``: sampler label -> ``probe_uncertainties`` output (with ``tsr_var``)."""
    import pandas as pd

    from docirl.uncertainty import tsr

    rows = []
    for label, measured in measured_by_sampler.items():
        on_data = float(tsr(torch.as_tensor(measured["data"]["terms"]["tsr_var"]), "stability").mean())
        for probe in measured:
            var = torch.as_tensor(measured[probe]["terms"]["tsr_var"])
            stability = float(tsr(var, "stability").mean())
            rows.append({"sampler": label, "probe": probe, "median Var[s']": float(var.median()),
                         "literal exp(-Var)": float(tsr(var, "literal").mean()),
                         "stability 1-exp(-Var)": stability,
                         "stability / on data": stability / max(on_data, 1e-12),
                         "Spearman(Var, error)": spearman(var.numpy(), measured[probe]["error"])})
    return pd.DataFrame(rows).set_index(["sampler", "probe"])
