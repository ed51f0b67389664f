# %% [markdown]
# # 06 · Ablation (Table III): what DDM and TSR each contribute

# %% [markdown]
# **Running this notebook.** Interactively: `make lab` (JupyterLab on `notebooks/` with the project's
# kernel), then open `06_ablation.ipynb`; the budget (`smoke`, `cpu` or `paper`), the dataset and the seeds
# are set in the parameters cell below. The source of truth is `notebooks/src/06_ablation.py`: the `.ipynb`
# is built from it (`python -m docirl.pipeline build --execute notebooks/src/06_ablation.py`, which also
# re-runs the committed copy at `smoke`), so an edit made only in the notebook is lost at the next build.
# Run interactively (`out_dir = None`), its figures and tables go to
# `reports/interactive/<budget>/figures/` and `.../tables/` (not tracked by git); `make paper` and
# `python -m docirl.pipeline run 06_ablation --budget <budget>` write to `reports/<budget>/` instead.
#
# **Cost.** `reports/index-<budget>.md` lists, for every figure and table this notebook writes at that
# budget, the wall-clock time its run took to reach it (with what it read cached or in the ledger).
# At `cpu` every (row, dataset, seed) is an IRL run with its own dynamics model: hours of fits and
# runs unless `ledger/` holds their records or `results/<budget>/irl/` their finished runs (then it
# only reads them).

# %% [markdown]
# The six rows of the paper's Table III — the originals, each with the DDM swapped in for the ensemble,
# CLARE with DDM and TSR, and the full method — on the budget's ablation datasets (the paper: Ant,
# HalfCheetah and Walker2d medium-expert). Every row that uses TSR is run in **both orientations**
# (notebook 04): `stability` (penalises Var[s'], the text's intent) and `literal` (−η·exp(−Var) exactly as
# Eq. 8–9 are printed, i.e. a variance bonus plus a constant).
#
# ML-IRL + DDM and Ours both use the BC term that docirl gives ML-IRL's SAC inside the DDM (notebook 05);
# their labels say "+BC". The original ML-IRL row has no BC term, so docirl adds a control row,
# **ML-IRL + BC** (ensemble with the same BC term): ML-IRL → ML-IRL + BC changes the BC term only,
# ML-IRL + BC → ML-IRL + DDM the model only.
#
# Raw returns in the real environment, mean ± std over the budget's ablation seeds; the paper's numbers
# (D4RL) are shown separately and labelled as such.

# %% tags=["parameters"]
dataset = "hopper-medium-v2"
budget = "smoke"
seeds = None                  # None: the budget's ablation seeds
device = "cpu"
out_dir = None
datasets = None               # None: the budget's ablation datasets
results_dir = None
workers = None                # parallel runs (None: one per CPU core, one on a GPU)

# %%
import pandas as pd

from docirl import plots
from docirl.experiments import (PAPER_TABLE3, TABLE3_ROWS, curves_with_final, irl_jobs, load_dataset, per_seed_values,
                                provenance, reference_returns, reporting, results_table, run_experiments, setup,
                                source_label, statistics_frame)

cfg, seeds, datasets, out_dir, results = setup(budget, seeds, datasets, out_dir, results_dir, experiment="ablation")
sources = {ds: source_label(load_dataset(ds, cfg)) for ds in datasets}
meta = reporting.provenance(budget, ", ".join(sorted(set(sources.values()))), seeds, device, datasets=datasets)

# %%
# One worker process per CPU core (one on a GPU), one torch thread each; a run whose inputs changed
# (e.g. new behaviour policies, hence new data) is moved aside to `<run>.stale-<time>` and rerun.
from docirl.experiments import run_records

summaries = run_experiments(irl_jobs(TABLE3_ROWS.values(), datasets, seeds), cfg, out_dir=results, device=device,
                            workers=workers, replace_stale=True)
meta["ledger"] = run_records.sources_phrase(results, budget, datasets, TABLE3_ROWS.values(), seeds)  # which runs the ledger gave
print(meta["ledger"])

# %% [markdown]
# ## Table III (ours)

# %%
table3 = results_table(results, budget, datasets, TABLE3_ROWS, seeds, key="final_return_mean").T
table3.index.name = "ablation"
reporting.save_table(table3, "table3-ablation", out_dir, meta,
                     caption=f"Table III (ours): raw return, {provenance.seeds_phrase(seeds)}; TSR in both orientations")
table3

# %% [markdown]
# Per-seed values, mean ± sample std (ddof = 1), and the IQM with its 95% stratified-bootstrap
# interval (`rliable`, `docirl.irl.statistics`) from five seeds on; with fewer, the range of the seeds
# (`interval` says which) and no interval (nan).

# %%
ablation_stats = statistics_frame(per_seed_values(results, budget, datasets, TABLE3_ROWS, seeds)).set_index("dataset")
reporting.save_table(ablation_stats.round(2), "table3-ablation-statistics", out_dir, meta,
                     caption="Table III (ours): per-seed raw returns, mean, sample std, IQM and its 95% CI")
ablation_stats

# %% [markdown]
# ## Learning curves of the ablation rows
# Real return against IRL iteration, one panel per dataset: the mean over seeds thick, the range of
# the seeds shaded (with more than one seed), the last point (dot) the final evaluation of the table
# above. The dashed lines of a colour are the `literal` TSR orientation of the same row; horizontal
# lines are a random policy, the offline data's mean trajectory return and the expert.

# %%
references = {ds: reference_returns(ds, cfg) for ds in datasets}
ablation_curves = {(ds, label): curves_with_final(results, budget, ds, method, seeds)
                   for ds in datasets for label, method in TABLE3_ROWS.items()}
fig = plots.learning_curves_figure(
    ablation_curves, datasets, TABLE3_ROWS, references,
    note=f"{budget} budget, {', '.join(sorted(set(sources.values())))}, seeds {seeds}; periodic points: "
         f"min(5, {cfg.eval_episodes}) deterministic episodes; final point: {cfg.eval_episodes} episodes (Table III).",
    spread="band")
reporting.save_figure(fig, "ablation-learning-curves", out_dir, meta,
                      caption="Real return (true reward, evaluation only) of each Table III row's policy against IRL "
                              f"iteration, one panel per dataset: the mean over seeds {seeds} "
                              + ("(one seed: no spread to show)" if len(seeds) == 1 else "with the seeds' range shaded")
                              + ", the dot the final evaluation (the Table III value); a dashed line is the literal TSR "
                              "orientation of the row of its colour. Horizontal lines, labelled in the panel: a random "
                              "policy, the offline data's mean trajectory return and the expert. Look at what each "
                              "change between rows (the DDM, TSR, its orientation, the BC term) does to the final return.")

# %% [markdown]
# ## Table III as published (D4RL medium-expert), for comparison only

# %%
paper3 = pd.DataFrame(PAPER_TABLE3).T
paper3.index.name = "ablation (paper, D4RL)"
reporting.save_table(paper3, "table3-paper", out_dir,
                     provenance.published(meta, [f"{task}-medium-expert-v2" for task in paper3.columns]),
                     caption="Table III as published (D4RL medium-expert)")
paper3

# %% [markdown]
# ## What we see
# Built from the per-seed final returns above (so it stays true when the numbers change): each line
# is one change between two rows of Table III, what it does to the mean return on each dataset here,
# and, where the paper has both rows, the change it reports on D4RL.

# %%
from IPython.display import Markdown
from docirl.experiments import conclusions

paper_rows = {row: {task: conclusions.leading_number(v) for task, v in cells.items()} for row, cells in PAPER_TABLE3.items()}
Markdown(f"{budget} budget, {', '.join(sorted(set(sources.values())))}, seeds {seeds}. "
         + conclusions.ablation_steps(per_seed_values(results, budget, datasets, TABLE3_ROWS, seeds), paper_rows))
