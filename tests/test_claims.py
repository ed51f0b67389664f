"""The claims page: cell parsing, the verdict rules, and each claim family on small synthetic result
tables whose numbers flip the verdict; the committed pages match what the code generates."""

import json
import os

import pandas as pd
import pytest

from docirl import claims
from docirl.experiments import reporting
from docirl.claims import (DOES_NOT_HOLD, HOLDS, INCONCLUSIVE, NOT_CHECKED, NOT_RUN, REFUTED, REPRODUCED)

ROOT = reporting.REPO_ROOT


def _table(root, name, df, meta=None):
    os.makedirs(os.path.join(root, "tables"), exist_ok=True)
    df.to_csv(os.path.join(root, "tables", f"{name}.csv"))
    meta = {"budget": "smoke", "data_source": "docirl stand-in (not D4RL)", "seeds": [0, 1], "commit": "abc1234",
            "files": [f"{name}.md"], **(meta or {})}
    with open(os.path.join(root, "tables", f"{name}.meta.json"), "w") as f:
        json.dump(meta, f)


def _by_claim(rows, text):
    found = [r for r in rows if text in r.claim]
    assert len(found) == 1, f"{text!r}: {[r.claim for r in rows]}"
    return found[0]


def test_parse_cell_reads_every_cell_format_and_names_a_bad_one():
    assert claims.parse_cell("1476.9±847.5 (2 seeds)") == claims.Cell(1476.9, 847.5, 2)
    assert claims.parse_cell("15.5 (1 seed)") == claims.Cell(15.5, None, 1)
    assert claims.parse_cell("0.240±0.006") == claims.Cell(0.24, 0.006, None)
    assert claims.parse_cell("-865") == claims.Cell(-865.0)
    assert claims.parse_cell("not run") is None and claims.parse_cell("") is None
    with pytest.raises(ValueError, match="'about 3'"):
        claims.parse_cell("about 3")


def test_the_interval_rule_decides_reproduced_refuted_and_inconclusive():
    C = claims.Cell
    # Welch's interval of 5 - 4 with std 0.1 over 3 seeds each excludes 0 upwards
    lo, hi = claims.difference_interval(C(5.0, 0.1, 3), C(4.0, 0.1, 3))
    assert lo > 0 and hi < 2 and abs((lo + hi) / 2 - 1.0) < 1e-9
    assert claims.difference_interval(C(5.0, 0.1), C(4.0, 0.1), 3, 3) == (lo, hi)  # seeds from the output's meta
    assert claims.difference_interval(C(5.0), C(4.0, 0.1, 3)) is None  # one seed: no interval
    assert claims.compare_seeds(2.0, 1.0, C(5.0, 0.1, 3), C(4.0, 0.1, 3))[0] == REPRODUCED
    assert claims.compare_seeds(2.0, 1.0, C(4.0, 0.1, 3), C(5.0, 0.1, 3))[0] == REFUTED
    assert claims.compare_seeds(1.0, 2.0, C(4.0, 0.1, 3), C(5.0, 0.1, 3))[0] == REPRODUCED
    assert claims.compare_seeds(2.0, 1.0, C(5.0, 3.0, 2), C(4.0, 3.0, 2))[0] == INCONCLUSIVE  # wide interval
    verdict, note = claims.compare_seeds(2.0, 1.0, C(5.0, None, 1), C(4.0, None, 1))
    assert verdict == INCONCLUSIVE and note == "one seed: no interval"
    # lower is better (RMSD): the paper's DDM 0.5 below the ensemble's 0.7, ours too
    assert claims.compare_seeds(0.5, 0.7, C(0.4, 0.01, 3), C(0.6, 0.01, 3), lower_is_better=True)[0] == REPRODUCED
    assert claims.compare_seeds(0.5, 0.7, C(0.6, 0.01, 3), C(0.4, 0.01, 3), lower_is_better=True)[0] == REFUTED
    # equality at the paper's precision
    assert claims.compare_seeds(0.998, 0.998, C(0.9952, 0.0001, 3), C(0.9950, 0.0001, 3), tol=0.0005)[0] == REPRODUCED
    assert claims.compare_seeds(0.998, 0.998, C(0.994, 0.0001, 3), C(0.995, 0.0001, 3), tol=0.0005)[0] == REFUTED
    assert claims.compare_seeds(2.0, 1.0, None, C(4.0))[0] == NOT_RUN
    assert claims.compare_seeds(2.0, 1.0, C(float("nan")), C(4.0))[0] == NOT_RUN
    assert claims.check(True) == REPRODUCED and claims.check(False) == REFUTED and claims.check(None) == NOT_RUN
    assert claims.check_one_run(True) == (INCONCLUSIVE, "points the paper's way on one seed")
    assert claims.math_check(False) == DOES_NOT_HOLD and claims.math_check(True) == HOLDS
    assert claims.majority(9, 12, [REPRODUCED, REPRODUCED, INCONCLUSIVE]) == REPRODUCED
    assert claims.majority(9, 12, [REPRODUCED, INCONCLUSIVE]) == INCONCLUSIVE  # half is not most
    assert claims.majority(9, 12, [REFUTED, REFUTED, REPRODUCED]) == REFUTED
    assert claims.majority(9, 12, []) == NOT_RUN


@pytest.mark.parametrize("ours, mlirl, verdict", [(2000.0, 1500.0, REPRODUCED), (1500.0, 2000.0, REFUTED),
                                                   (1600.0, 1500.0, INCONCLUSIVE)])
def test_table2_verdict_follows_the_interval_of_our_difference(tmp_path, ours, mlirl, verdict):
    # the paper: hopper-medium Ours 2089.00 above ML-IRL 1592.11, below CLARE 3015.37
    df = pd.DataFrame({"Off. ML-IRL": [f"{mlirl}±10.0 (5 seeds)"], "CLARE": ["100.0±5.0 (5 seeds)"],
                       "Ours (+BC)": [f"{ours}±100.0 (5 seeds)"]}, index=pd.Index(["hopper-medium-v2"], name="dataset"))
    _table(str(tmp_path), "table2-irl", df)
    rows = claims.table2_claims(str(tmp_path), "smoke")
    row = _by_claim(rows, "hopper-medium-v2: Ours above Off. ML-IRL")
    assert row.verdict == verdict and row.commit == "abc1234" and row.seeds == "0, 1"
    assert row.output == "tables/table2-irl.md" and row.data.startswith("stand-in")
    assert row.note.startswith("95% CI of ours (Ours − Off. ML-IRL): [")
    assert row.difference == "— (stand-in: compare signs only)"  # ours − paper only on the same data
    assert _by_claim(rows, "hopper-medium-v2: Ours below CLARE").verdict == REFUTED
    assert _by_claim(rows, "walker2d-medium-v2: Ours above Off. ML-IRL").verdict == claims.OUTSIDE  # smoke: hopper only
    eq8 = _by_claim(rows, "Eq. 8")
    assert eq8.verdict == verdict  # one dataset run: its verdict is the majority
    assert "9 of 12" in eq8.paper


def test_table2_prints_ours_minus_the_paper_on_d4rl_data_only(tmp_path):
    df = pd.DataFrame({"Off. ML-IRL": ["1500.0±10.0 (5 seeds)"], "CLARE": ["100.0±5.0 (5 seeds)"],
                       "Ours (+BC)": ["2000.0±10.0 (5 seeds)"]}, index=pd.Index(["hopper-medium-v2"], name="dataset"))
    _table(str(tmp_path), "table2-irl", df, {"data_source": "D4RL (hopper_medium-v2.hdf5)"})
    row = _by_claim(claims.table2_claims(str(tmp_path), "smoke"), "hopper-medium-v2: Ours above Off. ML-IRL")
    assert row.difference == f"{500.0 - (2089.00 - 1592.11):+.1f} (ours − paper, of the gap)"


def test_table2_accepts_the_labels_of_reports_rendered_before_the_bc_labels(tmp_path):
    df = pd.DataFrame({"Off. ML-IRL": ["1.0 (1 seed)"], "CLARE": ["3.0 (1 seed)"], "Ours": ["2.0 (1 seed)"]},
                      index=pd.Index(["hopper-medium-v2"], name="dataset"))
    _table(str(tmp_path), "table2-irl", df)
    rows = claims.table2_claims(str(tmp_path), "smoke")
    assert _by_claim(rows, "hopper-medium-v2: Ours above Off. ML-IRL").verdict == INCONCLUSIVE  # one seed
    assert _by_claim(rows, "hopper-medium-v2: Ours above Off. ML-IRL").note == "one seed: no interval"


def test_table3_verdicts_name_the_level_substitution(tmp_path):
    rows_ = ["Ours (TSR stability, +BC)", "Off. ML-IRL original", "Off. ML-IRL+DDM (+BC)", "CLARE original",
             "CLARE+DDM", "CLARE+DDM+TSR (stability)"]
    values = [10.0, 5.0, 7.0, 1.0, 3.0, 2.0]  # CLARE+DDM+TSR below CLARE+DDM: the paper has it above
    df = pd.DataFrame({"halfcheetah-medium-v2": [f"{v} (1 seed)" for v in values]}, index=pd.Index(rows_, name="ablation"))
    _table(str(tmp_path), "table3-ablation", df, {"seeds": [0]})
    rows = claims.table3_claims(str(tmp_path), "smoke")
    assert _by_claim(rows, "halfcheetah: the DDM improves ML-IRL").verdict == INCONCLUSIVE  # one seed
    df = pd.DataFrame({"halfcheetah-medium-v2": [f"{v}±0.1 (3 seeds)" for v in values]}, index=pd.Index(rows_, name="ablation"))
    _table(str(tmp_path), "table3-ablation", df, {"seeds": [0, 1, 2]})
    rows = claims.table3_claims(str(tmp_path), "smoke")
    assert _by_claim(rows, "halfcheetah: the DDM improves ML-IRL").verdict == REPRODUCED
    tsr = _by_claim(rows, "halfcheetah: TSR improves CLARE + DDM")
    assert tsr.verdict == REFUTED and "halfcheetah-medium-expert-v2" in tsr.data
    assert _by_claim(rows, "ant: the DDM improves CLARE").verdict == claims.OUTSIDE  # smoke plans no ant
    assert len(rows) == 6 * 3


def _table1(root, ddm_rmsd):
    paper = pd.DataFrame({"Halfcheetah": ["0.710±0.045 / 0.989±0.001", "0.669±0.031 / 0.990±0.001"],
                          "Walker2D": ["0.535±0.026 / 0.979±0.002", "0.680±0.030 / 0.966±0.003"],
                          "Hopper": ["0.136±0.007 / 0.998±0.001", "0.116±0.015 / 0.998±0.001"],
                          "Ant": ["0.452±0.010 / 0.884±0.004", "0.852±0.014 / 0.695±0.010"]},
                         index=pd.Index(["Diffusion (paper, D4RL)", "Ensemble (paper, D4RL)"], name="RMSD / Pearson"))
    _table(root, "table1-paper", paper, {"data_source": "the paper (D4RL)"})
    ours = pd.DataFrame({"method": ["Diffusion (DDM)", "Ensemble"], "RMSD ↓": [f"{ddm_rmsd}±0.01", "0.5±0.01"],
                         "Pearson s' ↑": ["0.99±0.001", "0.95±0.001"], "Pearson Δs ↑": ["0.9±0.0", "0.8±0.0"]},
                        index=pd.Index(["ant-medium-v2", "ant-medium-v2"], name="dataset"))
    _table(root, "table1-dynamics", ours, {"seeds": [0, 1, 2]})


@pytest.mark.parametrize("ddm_rmsd, verdict", [(0.4, REPRODUCED), (0.6, REFUTED), (0.505, INCONCLUSIVE)])
def test_table1_ordering_flips_with_our_rmsd(tmp_path, ddm_rmsd, verdict):
    _table1(str(tmp_path), ddm_rmsd)
    rows = claims.table1_claims(str(tmp_path), "smoke")
    assert _by_claim(rows, "ant: DDM lower RMSD").verdict == verdict
    assert _by_claim(rows, "ant: DDM higher Pearson").verdict == REPRODUCED
    assert _by_claim(rows, "hopper: DDM and ensemble equal in Pearson").verdict == NOT_RUN
    fig3 = _by_claim(claims.figure_claims(str(tmp_path), "smoke"), "converges to a higher Pearson")
    assert fig3.verdict == NOT_RUN  # walker2d not run


def test_fig2_reads_the_counts_from_the_executed_notebook(tmp_path):
    text = ("                       Diffusion (DDM)  Ensemble\ndataset\n"
            "hopper-medium-v2                712990    896176\n")
    nb = {"cells": [{"cell_type": "code", "outputs": [{"output_type": "stream", "name": "stdout", "text": text}]}]}
    os.makedirs(tmp_path / "notebooks")
    (tmp_path / "notebooks" / "02_dynamics_models.ipynb").write_text(json.dumps(nb))
    assert claims.parameter_counts(str(tmp_path))[0] == {"hopper-medium-v2": (712990, 896176)}
    assert claims.figure_claims(str(tmp_path), "smoke")[0].verdict == REPRODUCED
    nb["cells"][0]["outputs"][0]["text"] = text.replace("896176", "612990")
    (tmp_path / "notebooks" / "02_dynamics_models.ipynb").write_text(json.dumps(nb))
    assert claims.figure_claims(str(tmp_path), "smoke")[0].verdict == REFUTED


def test_fig2_reads_todays_counts_table_from_the_notebook_the_figure_names(tmp_path):
    # notebook 02 prints parameter_counts' columns (ddm, ddm_means, ensemble); a dataset selection's render
    # has the selection in its name, and the figure's meta.json says which notebook drew it
    text = ("                       ddm  ddm_means  ensemble\ndataset                                        \n"
            "walker2d-medium-v2  724102     363331    925672\nant-medium-v2       741406     371983    970632\n")
    nb = {"cells": [{"cell_type": "code", "outputs": [{"output_type": "stream", "name": "stdout", "text": text}]}]}
    name = "02_dynamics_models-walker2d-medium-v2+ant-medium-v2.ipynb"
    os.makedirs(tmp_path / "notebooks")
    os.makedirs(tmp_path / "figures")
    (tmp_path / "notebooks" / name).write_text(json.dumps(nb))
    assert claims.parameter_counts(str(tmp_path)) == (None, "")  # no figure meta names it, no default render
    (tmp_path / "figures" / "fig2-parameters.meta.json").write_text(json.dumps({"notebook": f"reports/smoke/notebooks/{name}"}))
    counts, where = claims.parameter_counts(str(tmp_path))
    assert counts == {"walker2d-medium-v2": (724102, 925672), "ant-medium-v2": (741406, 970632)}
    assert where == f"notebooks/{name}"


@pytest.mark.parametrize("ve_closed, verdict", [(0.999996, HOLDS), (2499.9999, DOES_NOT_HOLD)])
def test_theorem2_unit_interval_flips_with_the_closed_form(tmp_path, ve_closed, verdict):
    df = pd.DataFrame({"closed form": [ve_closed, 10.05, 9.55], "quadrature": [ve_closed, 10.05, 9.55],
                       "sup g²": [12.4, 20.0, 19.99], "relative error": [0.0, 0.0, 0.0]},
                      index=pd.Index(["VE (σ 0.01→50)", "VP (β 0.1→20)", "sub-VP (β 0.1→20)"], name="SDE"))
    _table(str(tmp_path), "aleatoric-bounds", df, {"data_source": "analytic (no data)"})
    rows = claims.theorem_claims(str(tmp_path), "smoke")
    assert _by_claim(rows, "within [0, 1]").verdict == verdict
    assert _by_claim(rows, "g(t)² ≤ 1").verdict == DOES_NOT_HOLD
    assert _by_claim(rows, "VP: ∫₀ᵀ β").verdict == HOLDS
    assert {r.kind for r in rows} == {"mathematics"}
    assert {r.section for r in rows} == {"Theorem 1", "Theorem 2", "Theorem 3", "Theorem 4"}
    assert rows[0].seeds == "none (analytic)" and rows[0].budget == "n/a (closed forms)"


@pytest.mark.parametrize("perturbed_var, verdict", [(0.03, "points the paper's way"), (0.005, "points the other way")])
def test_eq9_verdicts_flip_with_the_variance_on_shifted_inputs(tmp_path, perturbed_var, verdict):
    import math

    probes = {"data": 0.01, "random_actions": 0.02, "perturbed_states": perturbed_var}
    df = pd.DataFrame({"median Var[s']": probes, "literal exp(-Var)": {p: math.exp(-v) for p, v in probes.items()},
                       "stability 1-exp(-Var)": {p: 1 - math.exp(-v) for p, v in probes.items()},
                       "Spearman(Var, error)": {p: 0.5 for p in probes}})
    df.index.name = "probe"
    _table(str(tmp_path), "tsr-hopper-medium-v2", df)
    rows = claims.uncertainty_claims(str(tmp_path), "smoke")
    row = _by_claim(rows, "Var[s'] (TSR) is larger")
    assert row.verdict == INCONCLUSIVE and row.note.startswith(verdict)  # one seed: the direction, no verdict
    # exp(-Var) as printed is largest where Var is smallest: never the intent whichever way Var goes
    assert _by_claim(rows, "as printed penalises").verdict == DOES_NOT_HOLD


def test_uncertainty_claims_flip_with_the_ratios_and_the_rank_correlations(tmp_path):
    ood = pd.DataFrame({"model": ["ddm", "ddm"], "term": ["aleatoric_bound", "epistemic"], "data": [0.5, 1.0],
                        "random_actions": [0.5, 1.2], "random_actions / data": [None, 1.2],
                        "perturbed_states": [0.5, 0.9], "perturbed_states / data": [None, 0.9]})
    _table(str(tmp_path), "uncertainty-ood-hopper-medium-v2", ood.set_index("model"))
    cal = pd.DataFrame({"model": ["ddm", "ensemble"], "term": ["epistemic", "ensemble_std"], "data": [0.5, 0.5],
                        "random_actions": [0.5, 0.5], "perturbed_states": [0.5, 0.5], "pooled": [0.8, 0.7]})
    _table(str(tmp_path), "uncertainty-calibration-hopper-medium-v2", cal.set_index("model"))
    rows = claims.uncertainty_claims(str(tmp_path), "smoke")
    assert _by_claim(rows, "U_aleatoric (Eq. 6)").verdict == DOES_NOT_HOLD  # the same on every input
    assert _by_claim(rows, "U_epistemic (Eq. 7").note.startswith("points the other way")  # 0.9x on perturbed states
    assert _by_claim(rows, "ranks model errors better").note.startswith("points the paper's way")  # 0.8 vs 0.7
    assert not [r for r in rows if "own error where another policy goes" in r.claim]  # not rendered: no row
    same = pd.DataFrame({"model": ["ddm", "ddm", "ensemble", "ensemble"], "term": ["U", "epistemic", "mopo_max_std",
                                                                                   "ensemble_var"],
                         "ddm error, pooled": [0.9, 0.9, 0.1, 0.1], "ddm error, other_policy": [0.6, 0.9, 0.7, 0.5]})
    _table(str(tmp_path), "uncertainty-common-target-hopper-medium-v2", same.set_index("model"))
    row = _by_claim(claims.uncertainty_claims(str(tmp_path), "smoke"), "own error where another policy goes")
    assert row.note.startswith("points the other way") and "U 0.6" in row.ours and "mopo_max_std 0.7" in row.ours
    same.loc[0, "ddm error, other_policy"] = 0.75
    _table(str(tmp_path), "uncertainty-common-target-hopper-medium-v2", same.set_index("model"))
    assert _by_claim(claims.uncertainty_claims(str(tmp_path), "smoke"),
                     "own error where another policy goes").note.startswith("points the paper's way")


def test_the_page_covers_every_claim_family_even_with_nothing_rendered(tmp_path):
    page = claims.render(claims.all_claims(str(tmp_path), "smoke"), "smoke")
    for section in ("Table I", "Fig. 2", "Fig. 3", "Table II", "Table III", "Theorem 1", "Theorem 2",
                    "Theorem 3", "Theorem 4", "Eq. 6", "Eq. 7", "Eq. 8", "Eq. 9"):
        assert f"| {section} |" in page or f"- {section}: " in page, section  # a row, or outside the budget
    assert NOT_CHECKED not in page.split("| section |")[1]  # nothing rendered: every row is not run
    assert page.index("## Experiments") < page.index("| Table I |") < page.index("## The paper's mathematics") \
        < page.index("| Theorem 1 |")
    assert claims.VERDICT_RULE in page
    path = claims.write_claims(str(tmp_path), "smoke")
    assert open(path).read() == page


@pytest.mark.parametrize("budget", ["cpu", "smoke"])
def test_committed_claims_pages_are_what_the_code_generates_from_the_committed_results(budget):
    root = os.path.join(ROOT, "reports", budget)
    committed = os.path.join(root, "claims.md")
    assert os.path.exists(committed), f"{committed} missing: run python -m docirl.pipeline index --budget {budget}"
    assert open(committed).read() == claims.page_text(root, budget), (
        f"{committed} is stale: run python -m docirl.pipeline index --budget {budget}")


def test_the_claims_page_says_which_tables_came_from_the_ledger(tmp_path):
    import json

    from docirl.claims import ledger_lines

    (tmp_path / "tables").mkdir()
    (tmp_path / "tables" / "table2-irl.meta.json").write_text(json.dumps(
        {"files": [], "ledger": "3 of 4 cells from the ledger (commit abc; AMD EPYC; 2026-12-20), 1 computed here"}))
    (tmp_path / "tables" / "old.meta.json").write_text(json.dumps({"files": []}))
    text = "\n".join(ledger_lines(str(tmp_path)))
    assert "`table2-irl`: 3 of 4 cells from the ledger" in text and "1 tables carry no ledger note" in text
    assert ledger_lines(str(tmp_path / "nothing")) == []


def test_each_claim_says_where_its_number_comes_from_and_the_page_counts_the_superseded(tmp_path):
    """A table without a ledger note is a render made before the ledger: its claims say so (column
    *source*), and the page counts them per section; one with ledger cells says ``ledger records``."""
    df = pd.DataFrame({"Off. ML-IRL": ["1500.0±10.0 (2 seeds)"], "CLARE": ["100.0±5.0 (2 seeds)"],
                       "Ours (+BC)": ["2000.0±10.0 (2 seeds)"]}, index=pd.Index(["hopper-medium-v2"], name="dataset"))
    _table(str(tmp_path), "table2-irl", df)
    rows = claims.table2_claims(str(tmp_path), "smoke")
    run = _by_claim(rows, "hopper-medium-v2: Ours above Off. ML-IRL")
    assert run.source == claims.PRE_LEDGER
    text = claims.render(rows, "smoke")
    assert "**Superseded numbers:** 3 claims with a verdict (Table II: 2, Eq. 8: 1)" in text
    assert claims.PRE_LEDGER in text.split("## Experiments")[1]
    _table(str(tmp_path), "table2-irl", df, {"ledger": "4 of 4 cells from the ledger (commit abc; X; 2026-12-21), "
                                                       "0 computed here"})
    rows = claims.table2_claims(str(tmp_path), "smoke")
    assert _by_claim(rows, "hopper-medium-v2: Ours above Off. ML-IRL").source == "ledger records"
    assert "Superseded numbers" not in claims.render(rows, "smoke")
    assert claims.number_source({"ledger": "0 of 3 cells from the ledger, 3 computed here"}) == "computed at render"
    assert claims.number_source({}, "analytic") == "closed forms" and claims.number_source({}) == ""


def test_the_one_change_steps_read_table2_by_the_same_rule_and_stay_out_of_the_counts(tmp_path):
    assert claims.step_lines(str(tmp_path), "smoke") == []  # no Table II rendered: no block
    df = pd.DataFrame({"BC": ["3000.0±10.0 (5 seeds)"], "Off. ML-IRL": ["1500.0±10.0 (5 seeds)"],
                       "Off. ML-IRL+DDM, no penalty (+BC, control)": ["2000.0±500.0 (5 seeds)"],
                       "Ours (+BC)": ["2100.0±500.0 (5 seeds)"]},
                      index=pd.Index(["hopper-medium-v2"], name="dataset"))
    _table(str(tmp_path), "table2-irl", df)
    lines = claims.step_lines(str(tmp_path), "smoke")
    rows = {line.split(" | ")[1]: line for line in lines if line.startswith("| hopper")}
    assert len(rows) == len(claims.TABLE2_STEPS)
    assert "| A below B |" in rows["IRL adds to cloning the demonstrations"]  # 1500 vs 3000, tight
    assert "| inconclusive |" in rows["the penalty U + TSR helps (the paper's claim, isolated)"]  # +100 within ±500
    assert "| not run |" in rows["CLARE adds to cloning the demonstrations"]  # no CLARE column
    assert "commit abc1234" in lines[2] and "seeds 0, 1" in lines[2]
    text = claims.render([], "smoke", baselines=lines)
    assert "(0 claims)" in text and "one-change steps" in text  # shown, not counted as the paper's claims


def test_cells_from_seeds_give_the_steps_the_same_cells_as_the_rendered_table():
    per_seed = pd.DataFrame({"dataset": ["hopper-medium-v2"] * 3, "method": ["BC", "BC", "Ours (+BC)"],
                             "seed": [0, 1, 0], "value": [10.0, 14.0, 7.0]})
    cells = claims.cells_from_seeds(per_seed)
    assert cells["hopper-medium-v2", "bc"] == claims.Cell(12.0, pytest.approx(2 ** 0.5 * 2), 2)
    assert cells["hopper-medium-v2", "ours-stability"] == claims.Cell(7.0, None, 1)  # one seed: no std
    rows = claims.step_rows(cells, ["hopper-medium-v2"])
    assert {r["verdict"] for r in rows} == {"not run"}  # no step has both of its columns here


def test_claims_outside_the_budget_plan_are_listed_once_not_counted_as_not_run(tmp_path):
    df = pd.DataFrame({"Off. ML-IRL": ["1500.0±10.0 (5 seeds)"], "CLARE": ["100.0±5.0 (5 seeds)"],
                       "Ours (+BC)": ["2000.0±10.0 (5 seeds)"]}, index=pd.Index(["hopper-medium-v2"], name="dataset"))
    _table(str(tmp_path), "table2-irl", df)
    cpu = {c.claim.split(":")[0]: c.verdict for c in claims.table2_claims(str(tmp_path), "cpu") if ":" in c.claim}
    assert cpu["walker2d-medium-v2"] == NOT_RUN  # planned at cpu, still missing
    assert cpu["hopper-expert-v2"] == claims.OUTSIDE  # no cpu cell plans it
    paper = {c.claim.split(":")[0]: c.verdict for c in claims.table2_claims(str(tmp_path), "paper") if ":" in c.claim}
    assert paper["hopper-expert-v2"] == NOT_RUN  # the paper budget plans it
    t3 = {c.claim.split(":")[0]: c.verdict for c in claims.table3_claims(str(tmp_path), "cpu")}
    assert t3["walker2d"] == claims.OUTSIDE and t3["halfcheetah"] == NOT_RUN
    text = claims.render(claims.table2_claims(str(tmp_path), "cpu") + claims.table3_claims(str(tmp_path), "cpu"), "cpu")
    assert "- Table II: 16 claims, on " in text and "- Table III: 12 claims, on ant, walker2d" in text
    assert "hopper-expert-v2: Ours" not in text.split("## Experiments")[1]  # no row of its own


def test_superseded_numbers_are_counted_per_section_and_point_to_the_records_so_far():
    def claim(section, verdict, source):
        return claims.Claim(section=section, claim="c", paper="", ours="", difference="", verdict=verdict,
                            source=source)

    lines = claims.pre_ledger_lines([claim("Table II", INCONCLUSIVE, claims.PRE_LEDGER),
                                     claim("Table II", REFUTED, claims.PRE_LEDGER),
                                     claim("Table II", NOT_RUN, claims.PRE_LEDGER),
                                     claim("Table III", INCONCLUSIVE, "ledger records")])
    assert lines[0].startswith("**Superseded numbers:** 2 claims with a verdict (Table II: 2) read outputs")
    assert "[campaign.md](campaign.md#recorded-so-far-tables-ii-and-iii-the-frozen-settings)" in lines[0]
    assert claims.pre_ledger_lines([claim("Table I", REPRODUCED, "ledger records")]) == []
