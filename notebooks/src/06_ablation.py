# %% [markdown]
# # 06 · Ablation (Table III): what DDM and TSR each contribute
#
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
from docirl.experiments import reporting
from docirl.config import get_budget
from docirl.data import load_dataset
from docirl.data.stats import source_label
from docirl.experiments.report import PAPER_TABLE3, TABLE3_ROWS, per_seed_values, results_table
from docirl.irl.statistics import statistics_frame
from docirl.experiments.runs import run_experiments

plots.set_style()
cfg = get_budget(budget)
seeds = list(cfg.ablation_seeds) if seeds is None else list(seeds)
datasets = list(cfg.ablation_datasets) if not datasets else list(datasets)
out_dir = reporting.resolve_out_dir(out_dir, budget)
results = reporting.results_root(results_dir)
sources = {ds: source_label(load_dataset(ds, budget=budget)) for ds in datasets}
meta = reporting.provenance(budget, ", ".join(sorted(set(sources.values()))), seeds, device, datasets=datasets)

# %%
# One worker process per CPU core (one on a GPU), one torch thread each; a run whose inputs changed
# (e.g. new behaviour policies, hence new data) is moved aside to `<run>.stale-<time>` and rerun.
summaries = run_experiments([(method, ds, seed) for ds in datasets for method in TABLE3_ROWS.values() for seed in seeds],
                            budget, out_dir=results, device=device, workers=workers, replace_stale=True)

# %% [markdown]
# ## Table III (ours)

# %%
table3 = results_table(results, budget, datasets, TABLE3_ROWS, seeds, key="final_return_mean").T
table3.index.name = "ablation"
reporting.save_table(table3, "table3-ablation", out_dir, meta,
                     caption="Table III (ours): raw return, mean±sample std over seeds; TSR in both orientations")
table3

# %% [markdown]
# Per-seed values, mean ± sample std (ddof = 1), and the IQM with its 95% stratified-bootstrap
# interval (`rliable`, `docirl.irl.statistics`); undefined (nan) with fewer than two seeds.

# %%
ablation_stats = statistics_frame(per_seed_values(results, budget, datasets, TABLE3_ROWS, seeds)).set_index("dataset")
reporting.save_table(ablation_stats.round(2), "table3-ablation-statistics", out_dir, meta,
                     caption="Table III (ours): per-seed raw returns, mean, sample std, IQM and its 95% CI")
ablation_stats

# %% [markdown]
# ## Table III as published (D4RL medium-expert), for comparison only

# %%
paper3 = pd.DataFrame(PAPER_TABLE3).T
paper3.index.name = "ablation (paper, D4RL)"
reporting.save_table(paper3, "table3-paper", out_dir, {**meta, "data_source": "the paper (D4RL)"},
                     caption="Table III as published (D4RL medium-expert)")
paper3
