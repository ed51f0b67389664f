import math

import numpy as np
import pandas as pd
import pytest

from docirl import conclusions as cc


def test_leading_number_reads_table_cells():
    assert cc.leading_number("0.136±0.007") == pytest.approx(0.136)
    assert cc.leading_number("812.5 (1 seed)") == pytest.approx(812.5)
    assert cc.leading_number("-20.5±3.0 (2 seeds)") == pytest.approx(-20.5)
    assert cc.leading_number(3) == 3.0
    assert math.isnan(cc.leading_number("not run")) and math.isnan(cc.leading_number(None))


def test_compare_calls_small_differences_a_tie():
    assert cc.compare(1.0, 2.0, higher_is_better=False) == 1
    assert cc.compare(1.0, 2.0, higher_is_better=True) == -1
    assert cc.compare(1.0, 1.005, higher_is_better=True) == 0
    assert cc.compare(math.nan, 1.0, higher_is_better=True) == 0


def _table1(ddm_rmsd, ens_rmsd):
    index = pd.MultiIndex.from_tuples([("hopper-medium-v2", "ddm"), ("hopper-medium-v2", "ensemble")])
    return pd.DataFrame({"rmsd": [ddm_rmsd, ens_rmsd], "pearson_delta": [0.8, 0.7]}, index=index)


def test_dynamics_accuracy_flips_with_the_numbers_and_checks_the_paper_ordering():
    paper = {"hopper": {"ddm": 0.136, "ensemble": 0.116}}  # the paper: the ensemble ahead on hopper
    ddm_better = cc.dynamics_accuracy(_table1(0.10, 0.20), paper)
    assert "the DDM is more accurate" in ddm_better and "a different ordering" in ddm_better
    assert ddm_better.startswith("The DDM has the lower held-out RMSD on 1 of 1")
    assert "reproduced on 0 of 1" in ddm_better
    ens_better = cc.dynamics_accuracy(_table1(0.30, 0.20), paper)
    assert "the ensemble is more accurate" in ens_better and "same ordering" in ens_better
    assert "reproduced on 1 of 1" in ens_better and "50% RMSD difference" in ens_better
    assert "about equal" in cc.dynamics_accuracy(_table1(0.2, 0.2))


def test_model_size_says_when_the_paper_figure_does_not_hold():
    counts = pd.DataFrame({"ddm": [700_000.0], "ddm_means": [360_000.0], "ensemble": [900_000.0]},
                          index=pd.Index(["hopper-medium-v2"], name="dataset"))
    holds = cc.model_size(counts)
    assert "as the paper's Fig. 2 says" in holds and "has 1.29× the parameters" in holds and "2.50×" in holds
    assert "the DDM: 700,000;" in holds  # one dataset: one value, not a range
    counts["ensemble"] = 500_000.0
    fails = cc.model_size(counts)
    assert "Not the paper's Fig. 2" in fails and "hopper-medium-v2" in fails


def test_convergence_reports_the_final_value_and_who_gets_there_first():
    steps = np.array([1.0, 2.0, 3.0, 4.0])
    hist = {("hopper-medium-v2", "ddm"): (steps, np.array([[0.5, 0.9, 0.95, 0.96]]), [0]),
            ("hopper-medium-v2", "ensemble"): (steps, np.array([[0.2, 0.4, 0.6, 0.8]]), [0])}
    text = cc.convergence(hist, ["hopper-medium-v2"])
    assert "the DDM ends higher" in text and "the DDM gets there first" in text
    hist["hopper-medium-v2", "ensemble"] = (steps, np.array([[0.99, 0.99, 0.99, 0.99]]), [0])
    flipped = cc.convergence(hist, ["hopper-medium-v2"])
    assert "the ensemble ends higher" in flipped and "the ensemble gets there first" in flipped
    assert "not both models" in cc.convergence({}, ["hopper-medium-v2"])


def _calibration(u_pooled, u_probe):
    index = pd.MultiIndex.from_tuples([("ddm", "U"), ("ddm", "epistemic"), ("ensemble", "mopo_max_std"),
                                       ("ensemble", "ensemble_var")], names=["model", "term"])
    return pd.DataFrame({"other_policy": [u_probe, 0.1, 0.6, 0.5], "pooled": [u_pooled, 0.2, 0.7, 0.89]}, index=index)


def _ood(u_rise, err_rise):
    index = pd.MultiIndex.from_tuples([("ddm", "U"), ("ddm", "actual error"), ("ensemble", "mopo_max_std"),
                                       ("ensemble", "ensemble_var"), ("ensemble", "actual error")],
                                      names=["model", "term"])
    return pd.DataFrame({"other_policy / data": [u_rise, err_rise, 1.5, 3.0, 4.0]}, index=index)


def test_uncertainty_ranking_names_the_better_ranker_and_flips():
    worse = cc.uncertainty_ranking(_calibration(0.70, 0.3), _ood(1.2, 5.0), "other_policy", "halfcheetah-medium-v2")
    assert "heuristics rank their model's error **better**" in worse
    assert "0.7 for U vs 0.89 for `ensemble_var`" in worse  # the best heuristic pooled
    assert "0.3 for U vs 0.6 for `mopo_max_std`" in worse  # the best on the probe
    assert "does **not** keep up" in worse and "`ensemble_var` by 3." in worse
    better = cc.uncertainty_ranking(_calibration(0.95, 0.9), _ood(6.0, 5.0), "other_policy")
    assert "U ranks its model's error **better**" in better and "U grows at least as much as the error" in better
    with pytest.raises(KeyError, match="U"):
        cc.uncertainty_ranking(_calibration(0.7, 0.3).drop(index=[("ddm", "U")]), _ood(1, 1), "other_policy")
    assert "seed-ensemble" not in worse
    calibration = _calibration(0.70, 0.3)
    calibration.loc[cc.SEED_VARIANT, ["pooled", "other_policy"]] = [0.95, 0.1]
    both = cc.uncertainty_ranking(calibration, _ood(1.2, 5.0), "other_policy")
    assert "Spearman 0.95, better than `ensemble_var` and above the Bayesian DDM's 0.7" in both
    assert "Spearman 0.1, worse than `mopo_max_std` and not above the Bayesian DDM's 0.3" in both


def _common(u, heuristic):
    rows = [("ddm", "U"), ("ddm", "U_scaled"), ("ensemble", "ensemble_var"), ("ensemble", "mopo_max_std")]
    cols = [f"{t} error, {c}" for t in ("ddm", "ensemble") for c in ("pooled", "other_policy")]
    values = [[u] * 4, [u + 0.05] * 4, [heuristic] * 4, [heuristic - 0.1] * 4]
    return pd.DataFrame(values, index=pd.MultiIndex.from_tuples(rows, names=["model", "term"]), columns=cols)


def _noise():
    cols = ["E[error] vs error, pooled", "E[error] vs error, other_policy", "error vs 2nd sample, pooled",
            "error vs 2nd sample, other_policy"]
    return pd.DataFrame([[0.8, 0.7, 0.6, 0.5], [0.9, 0.85, 0.8, 0.75]], index=pd.Index(["ddm", "ensemble"], name="model"),
                        columns=cols)


def test_common_target_ranking_says_which_ranks_the_same_error_better():
    worse = cc.common_target_ranking(_common(0.6, 0.8), _noise(), "other_policy")
    assert "ranks it better than the DDM's U in every comparison" in worse
    assert "Spearman 0.6 for the DDM's U vs 0.8 for `ensemble_var` (the heuristic ranks it better)" in worse
    assert "`ddm` U_scaled 0.65" in worse
    assert "its expected error ranks it with Spearman 0.8 pooled (0.7 on `other_policy`); a second sample's error 0.6" in worse
    assert "U ranks it with Spearman 0.6, `mopo_max_std` (ML-IRL's penalty) with 0.7: U is the worse detector" in worse
    assert "Each uncertainty ranks its own model's error best" not in worse
    home = _common(0.6, 0.8)
    home.loc[("ddm", "U"), ["ddm error, pooled", "ddm error, other_policy"]] = [0.85, 0.8]
    home.loc[("ensemble", "ensemble_var"), "ddm error, pooled"] = 0.7
    said = cc.common_target_ranking(home, _noise(), "other_policy")
    assert "U ranks it with Spearman 0.8, `mopo_max_std` (ML-IRL's penalty) with 0.7: U is the better detector" in said
    assert "U 0.85 on the DDM's vs 0.6 on the ensemble's; `ensemble_var` 0.8 on the ensemble's vs 0.7 on the DDM's" in said
    mixed = _common(0.6, 0.8)
    mixed.loc[("ddm", "U"), "ensemble error, pooled"] = 0.9
    assert "the heuristic ranks it better in 3 of 4 comparisons" in cc.common_target_ranking(mixed, _noise(), "other_policy")
    assert "at least as well as the ensemble's best heuristic in every comparison" in cc.common_target_ranking(
        _common(0.9, 0.8), _noise(), "other_policy")
    with pytest.raises(KeyError, match="U"):
        cc.common_target_ranking(_common(0.6, 0.8).drop(index=[("ddm", "U")]), _noise(), "other_policy")


def _tsr(ratio):
    index = pd.MultiIndex.from_tuples([("variance", "data"), ("variance", "perturbed_states"),
                                       ("rollout", "data"), ("rollout", "perturbed_states")], names=["sampler", "probe"])
    return pd.DataFrame({"median Var[s']": [0.01, 0.02, 0.002, 0.004], "stability / on data": [1.0, ratio, 1.0, ratio],
                         "Spearman(Var, error)": [0.3, 0.5, 0.2, 0.4]}, index=index)


def test_tsr_orientation_follows_the_stability_ratio():
    assert "`literal` charges them less" in cc.tsr_orientation(_tsr(1.8), "variance")
    assert "does **not** charge them more" in cc.tsr_orientation(_tsr(0.9), "variance")
    assert "shrinks the spread" in cc.sampler_spread(_tsr(1.8), "variance", "rollout")
    with pytest.raises(KeyError, match="data"):
        cc.tsr_orientation(_tsr(1.0).drop(index=[("variance", "data")]), "variance")


def _per_seed(values):
    rows = [{"dataset": ds, "method": m, "seed": s, "value": v}
            for (ds, m), vs in values.items() for s, v in enumerate(vs)]
    return pd.DataFrame(rows, columns=["dataset", "method", "seed", "value"])


def test_irl_comparison_compares_with_the_paper_and_flips():
    paper = {"hopper-medium-v2": {"ours": 2089.0, "mlirl": 1592.0, "clare": 3015.0}}
    refs = {"hopper-medium-v2": {"random policy": 0.0, "expert": 3000.0}}
    baselines = {"ML-IRL": "mlirl", "CLARE": "clare", "ML-IRL+BC": ""}
    text = cc.irl_comparison(_per_seed({("hopper-medium-v2", "Ours"): [1000.0, 1200.0],
                                        ("hopper-medium-v2", "ML-IRL"): [400.0, 600.0],
                                        ("hopper-medium-v2", "CLARE"): [100.0, 100.0],
                                        ("hopper-medium-v2", "ML-IRL+BC"): [1100.0, 1300.0]}),
                             "Ours", baselines, paper, refs)
    assert "best is ML-IRL+BC (1,200)" in text
    assert "Ours − ML-IRL: +600 (larger than the seeds' spread) (paper +497: same sign)" in text
    # the spread of a difference is sqrt(std_a² + std_b²): stds 141 and 141 give 200, so +150 is within it
    close = cc.irl_comparison(_per_seed({("hopper-medium-v2", "Ours"): [1000.0, 1200.0],
                                         ("hopper-medium-v2", "ML-IRL"): [850.0, 1050.0]}), "Ours", {"ML-IRL": "mlirl"}, paper)
    assert "Ours − ML-IRL: +150 (within the seeds' spread)" in close
    assert "Ours − CLARE: +1,000" in text and "(paper -926: different sign)" in text
    assert "ahead in 2 of 2 comparison(s) here and in 1 of 2 in the paper" in text
    assert "37% of the way from a random policy" in text
    flipped = cc.irl_comparison(_per_seed({("hopper-medium-v2", "Ours"): [100.0],
                                           ("hopper-medium-v2", "ML-IRL"): [600.0]}), "Ours", {"ML-IRL": "mlirl"}, paper)
    assert "Ours − ML-IRL: -500 (one seed: no spread to compare with) (paper +497: different sign)" in flipped
    assert "ahead in 0 of 1" in flipped
    assert "has no finished run" in cc.irl_comparison(
        _per_seed({("hopper-medium-v2", "Ours"): [math.nan], ("hopper-medium-v2", "ML-IRL"): [1.0]}),
        "Ours", {"ML-IRL": "mlirl"})


def test_ablation_steps_reads_each_change_beside_the_paper():
    paper = {"CLARE original": {"hopper": 100.0}, "CLARE+DDM": {"hopper": 300.0}}
    steps = (("CLARE original", "CLARE+DDM", "the DDM in CLARE", ("CLARE original", "CLARE+DDM")),
             ("CLARE+DDM", "missing row", "never run", None))
    up = cc.ablation_steps(_per_seed({("hopper-medium-v2", "CLARE original"): [500.0],
                                      ("hopper-medium-v2", "CLARE+DDM"): [800.0]}), paper, steps)
    assert "the DDM in CLARE: hopper-medium-v2 500 → 800, +300" in up and "paper +200" in up
    assert "raised the return (by more than 1%) in 1 of 1" in up and "never run" not in up
    down = cc.ablation_steps(_per_seed({("hopper-medium-v2", "CLARE original"): [800.0],
                                        ("hopper-medium-v2", "CLARE+DDM"): [500.0]}), paper, steps)
    assert "-300" in down and "in 0 of 1" in down
    tiny = cc.ablation_steps(_per_seed({("hopper-medium-v2", "CLARE original"): [17.85],
                                        ("hopper-medium-v2", "CLARE+DDM"): [17.8]}), None, steps)
    assert "-0.05" in tiny and "in 0 of 1" in tiny


def test_collapse_diagnostics_reads_the_peak_and_says_whether_u_kept_up():
    from docirl.conclusions import collapse_diagnostics

    it = np.array([10, 20, 30])
    returns = {("halfcheetah-medium-v2", "ours"): (it, np.array([[100.0, 900.0, 300.0], [120.0, 1100.0, 500.0]]))}

    def diag(error, u):
        return {("halfcheetah-medium-v2", "ours", "diag_model_error_ratio"): (it, np.array([error, error])),
                ("halfcheetah-medium-v2", "ours", "diag_u_ratio"): (it, np.array([u, u])),
                ("halfcheetah-medium-v2", "ours", "diag_u_error_spearman_policy"): (it, np.array([[0.1, 0.4, 0.2]] * 2)),
                ("halfcheetah-medium-v2", "ours", "diag_return_gap"): (it, np.array([[0.0, 10.0, 2000.0]] * 2))}

    blind = collapse_diagnostics(returns, diag([1.0, 2.0, 6.0], [1.0, 1.5, 1.8]), ["halfcheetah-medium-v2"], ["ours"])
    assert "1,000 at its peak (iteration 20)" in blind and "400 at the end (iteration 30)" in blind
    assert "error ratio grew 3x and U's grew 1.2x" in blind and "did **not** keep up" in blind
    assert "0.4 → 0.2" in blind and "10 → 2,000" in blind
    # per seed 300 / 900 and 500 / 1100: median 0.39 of the own peak, a collapse with a measured cause
    assert "ends at 39% of its own peak (median over seeds): a **collapse** by the 80% test" in blind
    assert "**Measured cause**" in blind and "grew 3x) while the penalty's U grew 1.2x" in blind
    assert "the model's excess over the real learned return grew (10 → 2,000)" in blind  # above 0 at the peak already
    def with_gap(d, gap):
        return {**d, ("halfcheetah-medium-v2", "ours", "diag_return_gap"): (it, np.array([gap] * 2))}
    crossing = collapse_diagnostics(returns, with_gap(diag([1.0, 2.0, 6.0], [1.0, 1.5, 1.8]), [0.0, -10.0, 50.0]),
                                    ["halfcheetah-medium-v2"], ["ours"])
    assert "rose above the real one (-10 → 50)" in crossing
    # a negative gap that grows towards 0 is a shrinking under-estimate, not a model that over-promises
    below = with_gap(diag([1.0, 2.0, 6.0], [1.0, 1.5, 1.8]), [0.0, -2000.0, -700.0])
    said = collapse_diagnostics(returns, below, ["halfcheetah-medium-v2"], ["ours"])
    assert "under-estimate of the real learned return shrank (-2,000 → -700)" in said and "rose above" not in said
    kept_up_below = with_gap(diag([1.0, 2.0, 6.0], [1.0, 2.0, 8.0]), [0.0, -2000.0, -700.0])
    said = collapse_diagnostics(returns, kept_up_below, ["halfcheetah-medium-v2"], ["ours"])
    assert "over-promises" not in said and "gap growing only towards 0" in said
    falling = collapse_diagnostics(returns, diag([1.0, 4.0, 2.0], [1.0, 4.0, 1.0]), ["halfcheetah-medium-v2"], ["ours"])
    assert "the error ratio fell to 0.5x and U's fell to 0.25x" in falling
    seeing = collapse_diagnostics(returns, diag([1.0, 2.0, 6.0], [1.0, 2.0, 8.0]), ["halfcheetah-medium-v2"], ["ours"])
    assert "U kept up with the error" in seeing
    assert "**Measured cause**" not in seeing and "model over-promises" in seeing  # the gap still grew
    flat = {k: v for k, v in diag([1.0, 1.0, 1.0], [1.0, 1.0, 1.0]).items() if not k[2].endswith("gap")}
    assert "not explained by model error as measured here" in collapse_diagnostics(
        returns, flat, ["halfcheetah-medium-v2"], ["ours"])
    steady = {("hopper-medium-v2", "ours"): (it, np.array([[100.0, 900.0, 850.0], [120.0, 1000.0, 990.0]]))}
    assert "keeps 97% of its own peak (median over seeds): no collapse" in collapse_diagnostics(
        steady, {}, ["hopper-medium-v2"], ["ours"])
    nodiag = collapse_diagnostics(returns, {}, ["halfcheetah-medium-v2"], ["ours"])
    assert "a **collapse**" in nodiag and "No model-error diagnostics for this method, so no measured cause." in nodiag
    zero_at_peak = collapse_diagnostics(returns, diag([1.0, 0.0, 6.0], [1.0, 1.5, 1.8]), ["halfcheetah-medium-v2"], ["ours"])
    assert "No model-error diagnostics" in zero_at_peak and "keep up" not in zero_at_peak  # no factor from a 0 ratio
    assert collapse_diagnostics({}, {}, ["hopper-medium-v2"], ["ours"]) == "No finished runs with diagnostics."


def test_kept_fraction_is_the_median_over_seeds_of_end_over_own_peak():
    assert cc.kept_fraction(np.array([[1.0, 4.0, 2.0], [1.0, 2.0, 2.0], [0.0, 10.0, 1.0]])) == pytest.approx(0.5)
    assert cc.kept_fraction(np.array([[-5.0, -1.0, -3.0]])) != cc.kept_fraction(np.array([[-5.0, -1.0, -3.0]]))  # NaN
    assert cc.kept_fraction(np.array([3.0, 6.0, 6.0])) == pytest.approx(1.0)  # one seed, 1-D


def _decomposition(share, ensemble_share=0.3):
    return pd.DataFrame({"bias share, data": [0.4, 0.2], "bias share, other_policy": [share, ensemble_share]},
                        index=pd.Index(["ddm", "ensemble"], name="model"))


def _spread_bias(spread_rank, bias_rank, heuristic_on_ddm_bias, epistemic=0.6):
    rows = [("ddm", "U"), ("ddm", "aleatoric"), ("ddm", "epistemic"), ("ensemble", "mopo_max_std"),
            ("ensemble", "ensemble_var")]
    cols = ["own spread, other_policy", "own bias², other_policy", "ddm bias², other_policy"]
    values = [[spread_rank, bias_rank, bias_rank], [spread_rank, bias_rank, bias_rank], [0.7, epistemic, epistemic],
              [0.5, 0.6, heuristic_on_ddm_bias], [0.4, 0.5, 0.1]]
    return pd.DataFrame(values, index=pd.MultiIndex.from_tuples(rows, names=["model", "term"]), columns=cols)


def _term_sizes():
    index = pd.MultiIndex.from_tuples([("ddm", "aleatoric"), ("ddm", "epistemic")], names=["model", "term"])
    return pd.DataFrame({"data": [0.01, 0.0002]}, index=index)


def test_error_decomposition_names_bias_as_the_cause_only_when_measured():
    said = cc.error_decomposition(_decomposition(0.9), _spread_bias(0.5, 0.51, 0.71), "other_policy", _term_sizes())
    assert "on `other_policy` 90% of the DDM's expected one-sample error is bias" in said
    assert "(on the data 40%)" in said and "The ensemble's: 30%." in said
    assert "ranks the spread of its samples on `other_policy` with Spearman 0.5 and their bias with 0.51" in said
    assert "aleatoric 0.51, epistemic (Eq. 7) 0.6; U is mostly the aleatoric term (50x the epistemic one on the data, medians)." in said
    assert "`mopo_max_std` ranks the DDM's bias there with Spearman 0.71" in said
    assert "**Measured cause**" in said and "ranks that bias with 0.51; its epistemic term" in said
    assert "U, mostly the aleatoric term (50x the epistemic one on the data, medians), measures how much" in said
    assert "ranks the same bias with 0.71" in said
    without_sizes = cc.error_decomposition(_decomposition(0.9), _spread_bias(0.5, 0.51, 0.71), "other_policy")
    assert "**Measured cause**" in without_sizes and "50x" not in without_sizes
    epistemic_larger = _term_sizes().assign(data=[0.0002, 0.01])  # the size word follows the ratio
    said = cc.error_decomposition(_decomposition(0.9), _spread_bias(0.5, 0.51, 0.71), "other_policy", epistemic_larger)
    assert "U is mostly the epistemic term (50x the aleatoric one on the data, medians)." in said
    assert "mostly the aleatoric term" not in said
    # U ranks the bias as well as the heuristic does: no cause to name
    level = cc.error_decomposition(_decomposition(0.9), _spread_bias(0.6, 0.7, 0.7), "other_policy")
    assert "**Measured cause**" not in level and "at least as well as the ensemble's heuristic" in level
    spread = cc.error_decomposition(_decomposition(0.2), _spread_bias(0.95, 0.4, 0.66), "other_policy")
    assert "**Measured cause**" not in spread and "the bias does not explain" in spread
    with pytest.raises(KeyError, match="ddm"):
        cc.error_decomposition(_decomposition(0.9).drop(index=["ddm"]), _spread_bias(0.9, 0.4, 0.6), "other_policy")
    with pytest.raises(KeyError, match="columns"):
        cc.error_decomposition(_decomposition(0.9), _spread_bias(0.9, 0.4, 0.6), "data")


def test_difference_spread_combines_the_measured_stds():
    assert cc.difference_spread(3.0, 4.0) == pytest.approx(5.0)
    assert cc.difference_spread(3.0, float("nan")) == pytest.approx(3.0)  # one method with one seed
    assert cc.difference_spread(None, 2.0) == pytest.approx(2.0)
    assert math.isnan(cc.difference_spread(None, float("nan")))
