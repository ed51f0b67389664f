"""The notebook pipeline behind ``make paper``: papermill runs, Make rules, ``reports/index.md``.

    python -m docirl.pipeline makefile --budget cpu --datasets "hopper-medium-v2 ..."  > rules.mk
    python -m docirl.pipeline run 00_datasets --budget cpu --dataset hopper-medium-v2
    python -m docirl.pipeline index --budget cpu
    python -m docirl.pipeline check --budget cpu --datasets "..." --device cpu   # validate only
    python -m docirl.pipeline strip notebooks/*.ipynb
    python -m docirl.pipeline verify --budget cpu --sample 3     # recompute 3 ledger records' start

Every argument is validated before any work (``argument_error``): a wrong one exits with a message
naming it (and its ``make`` variable) and the valid values, and writes nothing.

Executed notebooks go to ``reports/<budget>/notebooks/``, figures and tables to
``reports/<budget>/{figures,tables}/``. Every notebook takes the papermill parameters
``dataset, budget, seeds, device, out_dir``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import glob
import os
import sys
from dataclasses import dataclass

from docirl.experiments.reporting import REPO_ROOT, hardware_description, read_meta
from docirl.utils import atomic_path


@dataclass(frozen=True)
class NotebookSpec:
    """A notebook of the pipeline and what it applies to."""

    stem: str
    """File name without ``.ipynb`` in ``notebooks/``."""
    scope: str
    """``dataset``: run once per dataset; ``global``: once per budget (uses ``datasets``)."""
    title: str
    """What it reproduces, for the index."""
    own_datasets: bool = False
    """A global notebook with datasets of its own in the budget (the ablation's): it gets the
    ``datasets`` parameter only when the user selected datasets, else it uses the budget's own
    (``Budget.dynamics_datasets``, ``Budget.comparison_datasets``, ``Budget.ablation_datasets``)."""
    every_used_dataset: bool = False
    """A dataset notebook that runs on every dataset the selection uses, including the budget's own
    datasets of the ``own_datasets`` notebooks (notebook 00 documents each dataset that any table uses)."""


NOTEBOOKS: tuple[NotebookSpec, ...] = (
    NotebookSpec("00_datasets", "dataset", "Datasets: source, size, returns, state statistics",
                 every_used_dataset=True),
    NotebookSpec("01_aleatoric_bounds", "global", "Theorems 1-4: closed forms of the aleatoric bound"),
    NotebookSpec("02_dynamics_models", "global", "Table I, Fig. 2, Fig. 3: DDM vs ensemble accuracy",
                 own_datasets=True),
    NotebookSpec("03_uncertainty", "dataset", "Aleatoric / epistemic terms vs ensemble heuristics, calibration"),
    NotebookSpec("04_transition_stability", "dataset", "TSR (Eq. 9): Var[s'] and both orientations of Z"),
    NotebookSpec("05_irl_comparison", "global", "Table II: ML-IRL vs CLARE vs Ours, learning curves, rewards",
                 own_datasets=True),
    NotebookSpec("06_ablation", "global", "Table III: ablation of DDM and TSR (both orientations)",
                 own_datasets=True),
)


def notebook_specs() -> list[NotebookSpec]:
    """The pipeline notebooks that exist in ``notebooks/``."""
    return [n for n in NOTEBOOKS if os.path.exists(source_path(n.stem))]


def source_path(stem: str) -> str:
    return os.path.join(REPO_ROOT, "notebooks", f"{stem}.ipynb")


def report_dir(budget: str) -> str:
    return os.path.join(REPO_ROOT, "reports", budget)


def output_path(spec: NotebookSpec, budget: str, dataset: str | None,
                datasets: list[str] | None = None) -> str:
    """The executed notebook's path. A global notebook run on a dataset selection other than the
    budget's default gets the selection in its name, so each selection is its own Make target."""
    if spec.scope == "dataset":
        suffix = f"-{dataset}"
    elif datasets and not is_default_selection(budget, datasets):
        suffix = "-" + "+".join(datasets)
    else:
        suffix = ""
    return os.path.join(report_dir(budget), "notebooks", f"{spec.stem}{suffix}.ipynb")


def _spec(stem: str) -> NotebookSpec:
    for n in NOTEBOOKS:
        if n.stem == stem:
            return n
    raise KeyError(f"unknown notebook {stem!r}; expected one of {[n.stem for n in NOTEBOOKS]}")


def is_default_selection(budget: str, datasets: list[str]) -> bool:
    """Whether ``datasets`` is the budget's own dataset list (what ``make paper`` selects by default)."""
    from docirl.config import get_budget

    return list(datasets) == list(get_budget(budget).default_datasets("irl"))


def notebook_datasets(spec: NotebookSpec, budget: str, datasets: list[str]) -> list[str] | None:
    """The ``datasets`` parameter ``spec`` gets: the selection, or None (the notebook's own budget
    default, e.g. ``Budget.ablation_datasets``) when nothing was selected and the notebook has its own."""
    if spec.own_datasets and is_default_selection(budget, datasets):
        return None
    return list(datasets)


def used_datasets(budget: str, datasets: list[str]) -> list[str]:
    """Every dataset a selection touches: ``datasets`` plus, under the budget's default selection,
    the budget's Table I, Table II and ablation datasets (in that order, without repeats)."""
    from docirl.config import get_budget

    out = list(datasets)
    if is_default_selection(budget, datasets):
        b = get_budget(budget)
        own = b.default_datasets("dynamics") + b.default_datasets("comparison") + b.default_datasets("ablation")
        out += [d for d in dict.fromkeys(own) if d not in out]
    return out


from docirl.experiments.arguments import DEVICE_PATTERN  # noqa: E402  (one definition of a valid device)
"""Devices the notebooks accept (``--device``, make's ``DEVICE``)."""


def argument_error(budget: str | None = None, datasets: list[str] | None = None, dataset: str | None = None,
                   stem: str | None = None, device: str | None = None,
                   methods: list[str] | None = None) -> str | None:
    """The first problem with the pipeline's arguments, naming the argument (and its ``make``
    variable) and the valid values; None when they are all valid. Arguments left None (``methods``:
    or empty) are not checked; ``methods`` must name Table II methods of a notebook in
    ``METHOD_SELECTION_NOTEBOOKS``. ``$DOCIRL_COMPUTE`` (make's ``COMPUTE``) is always checked."""
    from docirl.config import ALL_DATASETS, BUDGETS
    from docirl.ledger import compute_mode

    try:
        compute_mode()
    except ValueError as exc:
        return f"{exc} (make's COMPUTE)"
    if budget is not None and budget not in BUDGETS:
        return f"unknown budget {budget!r} (--budget, make's BUDGET); expected one of {sorted(BUDGETS)}"
    bad = [d for d in datasets or [] if d not in ALL_DATASETS]
    if bad:
        return f"unknown dataset(s) {bad} (--datasets, make's DATASETS); expected names from {list(ALL_DATASETS)}"
    if stem is not None and stem not in [n.stem for n in NOTEBOOKS]:
        return f"unknown notebook {stem!r}; expected one of {[n.stem for n in NOTEBOOKS]}"
    if dataset is not None and dataset not in ALL_DATASETS:
        return f"unknown dataset {dataset!r} (--dataset); expected one of {list(ALL_DATASETS)}"
    if stem is not None and _spec(stem).scope == "dataset" and not dataset:
        return f"notebook {stem} runs per dataset: pass --dataset (one of {list(ALL_DATASETS)})"
    if device is not None and not DEVICE_PATTERN.match(device):
        return f"unknown device {device!r} (--device, make's DEVICE); expected cpu, cuda or cuda:<index>"
    if methods:
        if stem not in METHOD_SELECTION_NOTEBOOKS:
            return f"--methods applies to {list(METHOD_SELECTION_NOTEBOOKS)} only, not {stem}"
        from docirl.experiments.report import TABLE2_METHODS, select_methods

        try:
            select_methods(TABLE2_METHODS, methods)
        except (KeyError, ValueError) as exc:
            return str(exc.args[0])
    return None


METHOD_SELECTION_NOTEBOOKS = ("05_irl_comparison",)
"""Notebooks with a ``methods`` parameter (``--methods``: render a subset of Table II's methods)."""


def run(stem: str, budget: str, dataset: str | None, datasets: list[str], device: str = "cpu",
        methods: list[str] | None = None) -> str:
    """Execute one notebook with papermill; the output appears only when execution succeeded.
    The arguments are validated before a kernel starts (``argument_error``: ``ValueError``).
    ``methods`` (notebook 05 only): render only these of Table II's methods (docirl names); the
    recorded command is then this module's command line, which ``make paper`` has no variable for.
    With ``DOCIRL_COMPUTE=none`` (``make paper COMPUTE=none``: render from the ledger alone) the
    recorded command says so and the output is left out of date for make (``mark_out_of_date``), so
    the next ``make paper`` renders it again, computing what the ledger lacked."""
    problem = argument_error(budget, datasets, dataset, stem, device, methods)
    if problem:
        raise ValueError(f"pipeline run: {problem}")
    from docirl.ledger import may_compute
    from docirl.provenance import make_command, pipeline_command, run_environment

    spec = _spec(stem)
    # out_dir relative to the kernel's cwd (notebooks/): no machine's absolute path in the notebook
    params = {"budget": budget, "device": device,
              "out_dir": os.path.relpath(report_dir(budget), os.path.join(REPO_ROOT, "notebooks")),
              "dataset": dataset or datasets[0], "datasets": notebook_datasets(spec, budget, datasets)}
    out = output_path(spec, budget, dataset, datasets)
    selection = [] if is_default_selection(budget, datasets) else datasets
    if methods:
        params["methods"] = list(methods)
        command = pipeline_command(stem, budget, selection, device, methods)
    else:
        command = make_command(budget, selection) + (f" DEVICE={device}" if device != "cpu" else "")
    ledger_only = not may_compute()  # validates $DOCIRL_COMPUTE before a kernel starts
    if ledger_only:
        command += " COMPUTE=none"
    env = run_environment(os.path.relpath(out, REPO_ROOT), command)
    saved = {key: os.environ.get(key) for key in env}
    os.environ.update(env)  # the kernel inherits these: every meta.json records them
    try:
        done = execute(stem, out, params)
        if ledger_only:
            mark_out_of_date(done)
        return done
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def mark_out_of_date(path: str) -> None:
    """Set ``path``'s modification time to the epoch: make then finds it older than every
    prerequisite and remakes it (an output rendered with ``COMPUTE=none`` may lack cells that a
    computing render fills)."""
    os.utime(path, (0, 0))


def execute(stem: str, out: str, parameters: dict) -> str:
    """Execute ``notebooks/<stem>.ipynb`` with papermill ``parameters`` into ``out`` (stripped).
    ``out`` appears only when execution succeeded; a failed run leaves ``<out>.partial.ipynb``
    with the traceback and raises papermill's ``PapermillExecutionError``. Beside ``out`` it writes
    ``docirl.provenance.inputs_path(out)``: the ledger records the render read and those it looked for in vain."""
    import papermill

    from docirl.ledger import INPUTS_ENV
    from docirl.provenance import inputs_path

    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    tmp = out[: -len(".ipynb")] + ".partial.ipynb"
    log = out[: -len(".ipynb")] + ".inputs.partial.jsonl"
    if os.path.exists(log):
        os.remove(log)  # a failed render's lookups
    saved = os.environ.get(INPUTS_ENV)
    os.environ[INPUTS_ENV] = log  # the kernel (and its workers) log every record looked up or written
    try:
        papermill.execute_notebook(source_path(stem), tmp, parameters=parameters, kernel_name="python3",
                                   cwd=os.path.join(REPO_ROOT, "notebooks"), progress_bar=False)
    finally:
        if saved is None:
            os.environ.pop(INPUTS_ENV, None)
        else:
            os.environ[INPUTS_ENV] = saved
    strip(tmp)
    write_inputs(log, inputs_path(out))
    os.replace(tmp, out)
    return out


def write_inputs(log: str, path: str) -> None:
    """``path`` (atomically): ``{"read": {record: sha256}, "missing": [record]}`` from the inputs log
    ``log`` of one render (``docirl.ledger.log_input``; no log: the render looked up no record), which
    is then removed. ``docirl.provenance.up_to_date`` compares it with the ledger."""
    import json

    from docirl.ledger import read_input_log

    entries = read_input_log(log) if os.path.exists(log) else {}
    body = {"read": {p: sha for p, sha in sorted(entries.items()) if sha is not None},
            "missing": sorted(p for p, sha in entries.items() if sha is None)}
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        json.dump(body, f, indent=1, sort_keys=True)
        f.write("\n")
    if os.path.exists(log):
        os.remove(log)


def strip(path: str) -> None:
    """Remove metadata noise (execution timings, papermill bookkeeping, widget state)."""
    import nbformat

    nb = nbformat.read(path, as_version=4)
    nb.metadata.pop("papermill", None)
    nb.metadata.pop("widgets", None)
    nb.metadata.get("language_info", {}).pop("version", None)
    for cell in nb.cells:
        for key in ("execution", "papermill", "collapsed", "scrolled", "jupyter"):
            cell.metadata.pop(key, None)
        if cell.cell_type == "code":  # progress-bar widgets: meaningless without the widget state
            cell.outputs = [o for o in cell.outputs
                            if "application/vnd.jupyter.widget-view+json" not in o.get("data", {})
                            and not _is_cache_notice(o, path)]
    with atomic_path(path) as tmp:
        nbformat.write(nb, tmp)


def _is_cache_notice(output: dict, notebook: str) -> bool:
    """Whether ``output`` is a stderr stream of only ``StaleResultWarning`` notices (a cached result
    moved aside; about the machine's cache, not the results). They are printed here, for whoever
    runs ``make paper``, instead of being committed inside the notebook."""
    from docirl.paper.store import StaleResultWarning

    if output.get("output_type") != "stream" or output.get("name") != "stderr":
        return False
    text = "".join(output.get("text", ""))
    if StaleResultWarning.__name__ not in text:
        return False
    print(f"{os.path.basename(notebook)}: {text.strip()}", file=sys.stderr)
    return True


def build(source: str, out: str | None = None) -> str:
    """Convert a percent-format source (``notebooks/src/NN_name.py``) to an unexecuted notebook with
    jupytext (the pairing ``notebooks/jupytext.toml`` declares: ``ipynb`` with ``src//py:percent``).

    Cells start at lines ``# %%`` (code; ``# %% tags=["parameters"]`` adds tags) or
    ``# %% [markdown]``. Cell ids are stable (``cell-NN``: rebuilding gives no id churn in git) and only
    the cells' tags and the kernel are kept as metadata.
    """
    import jupytext
    import nbformat

    nb = jupytext.read(source, fmt="py:percent")
    for i, cell in enumerate(nb.cells):
        cell.id = f"cell-{i:02d}"
        cell.metadata = nbformat.NotebookNode({"tags": cell.metadata["tags"]} if cell.metadata.get("tags") else {})
    nb.metadata = nbformat.NotebookNode({"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"},
                                         "language_info": {"name": "python"}})
    out = out or os.path.join(REPO_ROOT, "notebooks", os.path.basename(source)[:-3] + ".ipynb")
    with atomic_path(out) as tmp:
        nbformat.write(nb, tmp)
    return out


def execute_committed(stem: str) -> str:
    """Execute ``notebooks/<stem>.ipynb`` in place at its default (smoke) parameters, stripped:
    this is the version committed and compared by nbval."""
    return execute(stem, source_path(stem), {})


def _record_prerequisites(out: str) -> str:
    """`` $(wildcard ...)`` of the ledger records the last render of ``out`` read or looked for in
    vain (``docirl.provenance.inputs_path``; empty when it has none): a record that changes, or appears, is then newer
    than the output and make renders it again."""
    from docirl.provenance import recorded_inputs

    body = recorded_inputs(out)  # an absolute ``out``: os.path.join keeps it
    if body is None:
        return ""
    paths = sorted(set(body["read"]) | set(body["missing"]))
    paths = [p for p in paths if not os.path.isabs(p) and " " not in p]
    return f" $(wildcard {' '.join(paths)})" if paths else ""


def makefile(budget: str, datasets: list[str], device: str) -> str:
    """Make rules: each executed notebook depends on its source, the package code, the behaviour
    policies (new policies, new stand-in data), the venv stamp and the ledger records its last render
    read or looked for in vain (``_record_prerequisites``). The stamp is what makes a fresh
    clone recompute: its committed reports are as old as its checkout, the venv it builds is newer."""
    outs, rules = [], []
    for spec in notebook_specs():
        if spec.scope == "global":
            targets = [None]
        else:
            targets = used_datasets(budget, datasets) if spec.every_used_dataset else datasets
        for ds in targets:
            out = os.path.relpath(output_path(spec, budget, ds, datasets), REPO_ROOT)
            outs.append(out)
            ds_arg = f" --dataset {ds}" if ds else ""
            records = _record_prerequisites(os.path.join(REPO_ROOT, out))
            rules.append(
                f"{out}: notebooks/{spec.stem}.ipynb $(PKG_SOURCES) $(POLICY_ASSETS) $(VENV_STAMP){records}\n"
                f"\t$(PY) -m docirl.pipeline run {spec.stem} --budget {budget}{ds_arg} "
                f"--datasets \"{' '.join(datasets)}\" --device {device}\n"
            )
    header = f"PAPER_OUTPUTS := {' '.join(outs)}\n"
    return header + "\n".join(rules)


def write_index(budget: str) -> str:
    """``reports/index-<budget>.md``: every notebook, figure and table of the budget with its
    provenance (commit, notebook, wall-clock time, command) and whether it is up to date with its
    inputs: the ledger records its render read and its notebook (``docirl.provenance.up_to_date``). First writes the budget's side-by-side Tables II/III
    (``docirl.side_by_side``), its claims page (``docirl.claims``), ``RESULTS.md`` and the campaign's
    dry run (``docirl.front_page``) from the result files there; last, the README's generated blocks."""
    from docirl.claims import write_claims
    from docirl.provenance import NOT_RECORDED, PAPER_SOURCE, PUBLISHED, up_to_date
    from docirl.side_by_side import write_side_by_side

    problem = argument_error(budget)
    if problem:
        raise ValueError(f"pipeline index: {problem}")
    from docirl.config import get_budget

    b = get_budget(budget)
    root = report_dir(budget)
    reports = os.path.join(REPO_ROOT, "reports")
    if os.path.isdir(os.path.join(root, "tables")):
        write_side_by_side(root, budget)
    if os.path.isdir(root):
        from docirl.tuning import clare_diagnosis

        if clare_diagnosis.has_tuning_grid(b):
            clare_diagnosis.write_diagnosis(root, b)  # before the claims page, which reads it
    claims = write_claims(root, budget) if os.path.isdir(root) else None
    if os.path.isdir(root):
        from docirl.front_page import write_campaign_page, write_results_page, write_tuning_page

        write_results_page(root, budget)
        write_campaign_page(root, b)
        write_tuning_page(root, b)
    lines = [f"# docirl reports ({budget} budget)", "",
             f"Generated {_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M UTC} on "
             f"{hardware_description()}. Each entry lists the budget, data source and seeds that "
             "produced it, the commit, notebook and command that regenerate it, and whether it is up to "
             "date: stale when a ledger record its render read changed, a record it looked for in vain "
             "exists now, or its notebook changed; code changed since is named but leaves the numbers "
             "current (outputs rendered before their inputs were recorded use the code rule).", ""]
    from docirl.front_page import fmt_duration, render_times

    times = render_times(root) if os.path.isdir(root) else {}
    if times:
        lines += [f"Rendering these outputs took {fmt_duration(sum(t['seconds'] for t in times.values()))} "
                  "(each notebook's time to its last output, with the results it read cached or in the ledger; "
                  f"`campaign.md` for the compute behind them).", ""]
    if claims:
        lines += [f"**[Claims of the paper, checked]({os.path.relpath(claims, reports)})**", ""]
    if os.path.exists(os.path.join(root, "tuning.md")):
        lines += [f"**[Tuning protocol: every choice and run]({os.path.relpath(os.path.join(root, 'tuning.md'), reports)})**", ""]
    if os.path.exists(os.path.join(root, "clare-diagnosis.md")):
        lines += ["**[Why CLARE's reward barely moves: the measurements on the tuning seeds]"
                  f"({os.path.relpath(os.path.join(root, 'clare-diagnosis.md'), reports)})**", ""]
    lines += ["## Executed notebooks", ""]
    for nb in sorted(glob.glob(os.path.join(root, "notebooks", "*.ipynb"))):
        if nb.endswith(".partial.ipynb"):
            continue
        lines.append(f"- [{os.path.basename(nb)}]({os.path.relpath(nb, reports)})")
    staleness: dict = {}
    for kind in ("tables", "figures"):
        lines += ["", f"## {kind.capitalize()}", "",
                  "| output | budget | data source | seeds | hardware | date | commit | notebook | wall clock | "
                  "regenerate | up to date? |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for meta_path in sorted(glob.glob(os.path.join(root, kind, "*.meta.json"))):
            m = read_meta(meta_path)
            first = os.path.join(os.path.dirname(meta_path), m["files"][0])
            name = os.path.basename(meta_path)[: -len(".meta.json")]
            notebook = m.get("notebook", NOT_RECORDED)
            source = (f"notebooks/{os.path.basename(notebook).split('-')[0].removesuffix('.ipynb')}.ipynb"
                      if notebook.startswith("reports/") else None)
            wall = m.get("wall_clock_s", NOT_RECORDED)
            wall = f"{wall:.0f} s" if isinstance(wall, (int, float)) else wall
            key = (m.get("commit"), source, notebook)  # one verdict per render, not per output
            if key not in staleness:
                staleness[key] = up_to_date(m, source)
            stale = staleness[key]
            if m.get("data_source") == PAPER_SOURCE:  # the paper's numbers: neither our seeds nor our machine
                m = {**m, "seeds": PUBLISHED, "hardware": PUBLISHED}
            lines.append(f"| [{name}]({os.path.relpath(first, reports)}) | {m['budget']} | {m['data_source']} | "
                         f"{m['seeds']} | {m['hardware']} | {m['date']} | {m.get('commit', NOT_RECORDED)} | "
                         f"{notebook} | {wall} | `{m.get('command', NOT_RECORDED)}` | {stale} |")
    index = os.path.join(reports, f"index-{budget}.md")
    text = "\n".join(lines) + "\n"
    with atomic_path(index) as tmp, open(tmp, "w") as f:
        f.write(text)
    _write_top_index()
    from docirl.front_page import update_readme

    update_readme()  # the README's generated blocks, from the files just written
    return index


def _write_top_index() -> None:
    """``reports/index.md``: each budget's claims page first, then its index, then the benchmarks."""
    reports = os.path.join(REPO_ROOT, "reports")
    pages = sorted(glob.glob(os.path.join(reports, "index-*.md")))
    budgets = [os.path.basename(p)[6:-3] for p in pages]
    lines = ["# docirl reports", "", "Claims of the paper, checked one by one (generated from the result files):", ""]
    lines += [f"- [{b}](" + f"{b}/claims.md)" for b in budgets if os.path.exists(os.path.join(reports, b, "claims.md"))]
    lines += ["", "Every output, one page per budget (see README for what each budget means):", ""]
    lines += [f"- [{b}](index-{b}.md)" for b in budgets]
    bench = sorted(glob.glob(os.path.join(reports, "bench", "*.md")))
    if bench:
        lines += ["", "Benchmarks (`make bench`, [reports/bench/](bench/)):", ""]
        lines += [f"- [{os.path.basename(p)[:-3]}](bench/{os.path.basename(p)})" for p in bench]
    path = os.path.join(reports, "index.md")
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")


def _verify(args) -> int:
    """``verify``: print one row per drawn record; exit status 1 when any record differs."""
    from docirl.verify import CROSS_CPU_TOLERANCE, DEFAULT_TOLERANCE, cpu_relation, verify_sample

    problem = argument_error(args.budget)
    if problem or args.sample < 1 or args.iterations < 1 or args.steps < 1:
        print(f"docirl.pipeline verify: {problem or '--sample, --iterations and --steps must be >= 1'}",
              file=sys.stderr)
        return 2
    tol = DEFAULT_TOLERANCE if args.tolerance is None else args.tolerance
    try:
        rows = verify_sample(args.budget, args.sample, args.results, args.ledger, args.seed, args.iterations,
                             args.steps, tol)
    except ValueError as exc:
        print(f"docirl.pipeline verify: {exc}", file=sys.stderr)
        return 2
    print(f"| record | kind | values compared | largest abs diff | largest rel diff | where | made on | verdict |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        relation = cpu_relation(r["same cpu"])
        print(f"| {r['record']} | {r['kind']} | {r.get('compared', '—')} | {r.get('abs', float('nan')):.3g} | "
              f"{r.get('rel', float('nan')):.3g} | {r.get('column') or r.get('why', '—')} | {r['made on']}"
              f"{f' ({relation})' if relation else ''} | {r['verdict']} |")

    print(f"\ntolerance: relative difference <= {tol:g} for a record made on this CPU; made on another: "
          + ", ".join(f"{k} {'not comparable by recomputation' if v is None else f'<= {v:g}'}"
                      for k, v in CROSS_CPU_TOLERANCE.items()) + " (docs/ledger.md)")
    return 1 if any(r["verdict"].startswith("differs") for r in rows) else 0


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    mk = sub.add_parser("makefile")
    mk.add_argument("--budget", required=True)
    mk.add_argument("--datasets", default="")
    mk.add_argument("--device", default="cpu")
    r = sub.add_parser("run")
    r.add_argument("stem")
    r.add_argument("--budget", required=True)
    r.add_argument("--dataset", default=None)
    r.add_argument("--datasets", default="")
    r.add_argument("--device", default="cpu")
    r.add_argument("--methods", default="", help="notebook 05: only these of Table II's methods (docirl names)")
    i = sub.add_parser("index")
    i.add_argument("--budget", required=True)
    c = sub.add_parser("check", help="validate --budget / --datasets / --device (what make paper passes)")
    c.add_argument("--budget", required=True)
    c.add_argument("--datasets", default="")
    c.add_argument("--device", default="cpu")
    v = sub.add_parser("verify", help="recompute the beginning of N ledger records and compare")
    v.add_argument("--budget", required=True)
    v.add_argument("--sample", type=int, default=3)
    v.add_argument("--seed", type=int, default=0, help="which records are drawn")
    v.add_argument("--results", default="results")
    v.add_argument("--ledger", default=None)
    v.add_argument("--iterations", type=int, default=2, help="IRL iterations rerun per IRL record")
    v.add_argument("--steps", type=int, default=500, help="gradient steps refit per dynamics record")
    v.add_argument("--tolerance", type=float, default=None, help="largest relative difference accepted")
    s = sub.add_parser("strip")
    s.add_argument("paths", nargs="+")
    b = sub.add_parser("build", help="notebooks/src/*.py -> notebooks/*.ipynb (and --execute at smoke)")
    b.add_argument("sources", nargs="+")
    b.add_argument("--execute", action="store_true")
    args = p.parse_args(argv)
    from docirl.config import get_budget

    if args.cmd in ("makefile", "run", "index", "check"):  # every argument, before any work
        problem = argument_error(args.budget, getattr(args, "datasets", "").split(),
                                 getattr(args, "dataset", None), getattr(args, "stem", None),
                                 getattr(args, "device", None), getattr(args, "methods", "").split())
        if problem:
            sys.exit(f"docirl.pipeline {args.cmd}: {problem}")
    if args.cmd in ("makefile", "run"):
        datasets = args.datasets.split() or list(get_budget(args.budget).default_datasets("irl"))
        from docirl.experiments.parallel import resolve_backend  # the notebooks' job grids read it: fail before any runs

        try:
            resolve_backend()
        except ValueError as exc:
            sys.exit(f"make paper BACKEND=... / {exc}")
    if args.cmd == "check":
        return
    if args.cmd == "verify":
        sys.exit(_verify(args))
    if args.cmd == "makefile":
        sys.stdout.write(makefile(args.budget, datasets, args.device))
    elif args.cmd == "run":
        print(run(args.stem, args.budget, args.dataset, datasets, args.device, args.methods.split() or None))
    elif args.cmd == "index":
        print(write_index(args.budget))
    elif args.cmd == "build":
        for src in args.sources:
            out = build(src)
            if args.execute:
                execute_committed(os.path.basename(out)[:-6])
            print(out)
    else:
        for path in args.paths:
            strip(path)


if __name__ == "__main__":
    main()
