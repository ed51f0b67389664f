"""The README's generated blocks and each budget's ``reports/<budget>/RESULTS.md``, from the files
``make paper`` writes (the claims page's inputs, every output's ``.meta.json``, the executed
notebooks and the campaign plan). Nothing here holds a number of its own.

A generated block in ``README.md`` sits between ``<!-- generated:NAME -->`` and
``<!-- /generated:NAME -->``. ``update_readme`` rewrites every block from the files; ``stale_blocks``
names the blocks whose text differs from what the files give (``tests/test_front_page.py`` asserts
there are none, so no number in a block can drift from its source). Blocks:

* ``headline``: the claims of ``HEADLINE`` (claim | paper | ours | seeds | verdict) and the verdict
  counts per section, from ``docirl.claims.all_claims`` on ``reports/<budget>/``;
* ``commands``: the two commands with their measured times (``bench/make_test.py``'s report; the
  render time of the committed outputs);
* ``budgets``: per budget, what it runs, the hardware and time of its committed render, and the
  compute its plan still needs (``reports/<budget>/campaign.md``, the campaign's dry run);
* ``notebooks``: per notebook, the paper's artefact, what it teaches and its render time per budget.

``RESULTS.md`` groups every table and figure of a budget by the notebook that wrote it, each table
inline with its figures below and, as the reading, the notebook's own generated conclusion (its last
Markdown output), then the claims of that notebook's sections.
"""

from __future__ import annotations

import glob
import os
import re
from dataclasses import dataclass
from typing import Iterable, Optional

from docirl.config import Budget
from docirl.provenance import REPO_ROOT
from docirl.utils import atomic_path, read_json

BLOCK = re.compile(r"(<!-- generated:(?P<name>[a-z]+) -->\n)(?P<body>.*?)(<!-- /generated:(?P=name) -->)", re.S)
HEADLINE_BUDGET = "cpu"
"""The budget whose claims the README's headline shows (the default of ``make paper``)."""

HEADLINE: tuple[tuple[str, str], ...] = (
    ("Table I", "walker2d: DDM lower RMSD"),
    ("Table I", "ant: DDM lower RMSD"),
    ("Table I", "hopper: ensemble lower RMSD"),
    ("Table I", "halfcheetah: ensemble lower RMSD"),
    ("Fig. 2", "the ensemble (all members) has many more parameters"),
    ("Table II", "hopper-medium-v2: Ours above Off. ML-IRL"),
    ("Table II", "halfcheetah-medium-v2: Ours below Off. ML-IRL"),
    ("Table II", "hopper-medium-v2: Ours below CLARE"),
    ("Table II", "halfcheetah-medium-v2: Ours above CLARE"),
    ("Table III", "halfcheetah: the DDM improves ML-IRL"),
    ("Table III", "halfcheetah: TSR improves ML-IRL + DDM"),
    ("Theorem 2", "VE: the aleatoric uncertainty is bounded within [0, 1]"),
    ("Theorem 4", "sub-VP: g(t)² ≤ 1"),
    ("Eq. 7", "hopper-medium-v2: U_epistemic"),
)
"""The README's headline claims: (section, start of the claim's text on the claims page)."""


@dataclass(frozen=True)
class NotebookGuide:
    """One row of the README's notebook guide (text only: times come from the outputs)."""

    stem: str
    artefact: str
    """The paper's table, figure or equations the notebook reproduces."""
    teaches: str
    """What a reader learns from it."""


GUIDE: tuple[NotebookGuide, ...] = (
    NotebookGuide("00_datasets", "Table IV (datasets), the behaviour policies",
                  "what the data is: source, sizes, returns, state statistics"),
    NotebookGuide("01_aleatoric_bounds", "Theorems 1–4, Eq. 6",
                  "why the aleatoric term of a VE / VP / sub-VP SDE is bounded, in closed form and by Monte Carlo"),
    NotebookGuide("02_dynamics_models", "Table I, Fig. 2, Fig. 3",
                  "training the DDM, ScoreSDE variants and the ensemble; accuracy, size and convergence"),
    NotebookGuide("03_uncertainty", "Sec. III-B, Eq. 6–7",
                  "aleatoric and epistemic terms: where they rise and how well they rank the model's error"),
    NotebookGuide("04_transition_stability", "Eq. 8–9 (TSR)",
                  "Var[s'] and Z in both orientations, on the data and off it"),
    NotebookGuide("05_irl_comparison", "Table II",
                  "offline ML-IRL, CLARE, BC and Ours under one protocol, with diagnostics of each run"),
    NotebookGuide("06_ablation", "Table III", "one change per row: the DDM, the penalty, TSR, in ML-IRL and CLARE"),
)


# ----------------------------------------------------------------------------- reading the outputs
def output_metas(root: str) -> list[dict]:
    """Every table's and figure's ``.meta.json`` under ``root`` (``reports/<budget>``), each with
    ``name`` and ``folder`` (``tables`` / ``figures``) added."""
    metas = []
    for folder in ("tables", "figures"):
        for path in sorted(glob.glob(os.path.join(root, folder, "*.meta.json"))):
            meta = read_json(path, "an output's .meta.json")
            metas.append({**meta, "name": os.path.basename(path)[: -len(".meta.json")], "folder": folder})
    return metas


def _stem_of(notebook: str) -> Optional[str]:
    """``reports/cpu/notebooks/03_uncertainty-hopper-medium-v2.ipynb`` -> ``03_uncertainty``."""
    base = os.path.basename(str(notebook))
    m = re.match(r"^(\d\d_[a-z0-9_]+?)(?:-.*)?\.ipynb$", base)
    return m.group(1) if m and notebook.startswith("reports/") else None


def render_times(root: str) -> dict[str, dict]:
    """Per notebook stem: ``seconds`` (the longest ``wall_clock_s`` of its outputs, summed over its
    executed copies: the render time of the committed outputs, with whatever was cached), ``hardware``
    and ``dates`` (of those outputs). Outputs not written by ``make paper`` are left out."""
    per_copy: dict[tuple[str, str], dict] = {}
    for m in output_metas(root):
        stem = _stem_of(m.get("notebook", ""))
        wall = m.get("wall_clock_s")
        if stem is None or not isinstance(wall, (int, float)):
            continue
        entry = per_copy.setdefault((stem, m["notebook"]), {"seconds": 0.0, "hardware": set(), "dates": set()})
        entry["seconds"] = max(entry["seconds"], float(wall))
        entry["hardware"].add(m.get("hardware", "?"))
        entry["dates"].add(str(m.get("date", "?"))[:10])
    out: dict[str, dict] = {}
    for (stem, _), e in per_copy.items():
        agg = out.setdefault(stem, {"seconds": 0.0, "hardware": set(), "dates": set()})
        agg["seconds"] += e["seconds"]
        agg["hardware"] |= e["hardware"]
        agg["dates"] |= e["dates"]
    return out


def fmt_duration(seconds: float) -> str:
    """``42 s``, ``3 min``, ``1 h 05 min``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = round(seconds / 60)
    return f"{minutes} min" if minutes < 60 else f"{minutes // 60} h {minutes % 60:02d} min"


def campaign_summary(root: str) -> Optional[str]:
    """The totals of ``<root>/campaign.md`` (the campaign's dry run) with a link, or None when absent."""
    path = os.path.join(root, "campaign.md")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        for line in f:
            m = re.match(r"Missing: (\d+) cells, about ([\d.]+) core-hours", line)
            if m:
                return f"{m.group(1)} cells, about {m.group(2)} core-hours ([campaign.md]({os.path.relpath(path, REPO_ROOT)}))"
    raise ValueError(f"{path}: no 'Missing: N cells, about H core-hours' line (expected `campaign --dry-run`'s output)")


# ----------------------------------------------------------------------------- the blocks
def headline_claims(claims: Iterable, selection: Optional[Iterable[tuple[str, str]]] = None) -> list:
    """The claims of ``selection``, in its order; a selection entry that matches no claim or several
    is an error naming it (the claims page changed its wording)."""
    claims = list(claims)
    chosen = []
    for section, start in HEADLINE if selection is None else selection:
        hits = [c for c in claims if c.section == section and c.claim.startswith(start)]
        if len(hits) != 1:
            raise ValueError(f"front_page.HEADLINE: ({section!r}, {start!r}) matches {len(hits)} claims "
                             "of the claims page; expected exactly one")
        chosen.append(hits[0])
    return chosen


def headline_block(claims: Iterable, budget: str) -> str:
    """Markdown: the headline claims and the verdict counts per section. A claim whose numbers come from
    a render made before the ledger (``claims.PRE_LEDGER``) says so and links the ledger's records so far
    on the campaign page, which supersede it."""
    from docirl.campaign_records import records_anchor
    from docirl.claims import MATH_VERDICTS, PRE_LEDGER, VERDICTS, _md

    claims = list(claims)
    campaign_link = f"reports/{budget}/campaign.md#{records_anchor()}"
    lines = [f"At the `{budget}` budget, from [`reports/{budget}/claims.md`](reports/{budget}/claims.md) "
             "(all claims, with data, budget fraction, commit and notes):", "",
             "| section | claim | paper | ours | seeds | verdict | numbers from |", "|---|---|---|---|---|---|---|"]
    for c in headline_claims(claims):
        source = (f"{c.source} ({c.commit}), superseded: the ledger's [records so far]({campaign_link})"
                  if c.source == PRE_LEDGER else c.source or "—")
        lines.append(f"| {c.section} | {_md(c.claim)} | {_md(c.paper)} | {_md(c.ours)} | {_md(c.seeds or '—')} "
                     f"| **{c.verdict}** | {_md(source)} |")
    sections: dict[str, dict[str, int]] = {}
    for c in claims:
        if c.kind == "mathematics":
            continue
        group = c.section if c.section.startswith("Table") else ("Figures" if c.section.startswith("Fig")
                                                                 else "Uncertainty, TSR, Eq. 8")
        sections.setdefault(group, {v: 0 for v in VERDICTS})[c.verdict] += 1
    lines += ["", "| experimental claims | " + " | ".join(VERDICTS) + " |", "|---|" + "---|" * len(VERDICTS)]
    for group, counts in sections.items():
        lines.append(f"| {group} | " + " | ".join(str(counts[v]) for v in VERDICTS) + " |")
    maths = [c for c in claims if c.kind == "mathematics"]
    lines += ["", f"The paper's mathematics ({len(maths)} claims, checked by computation): "
              + ", ".join(f"{sum(c.verdict == v for c in maths)} {v}" for v in MATH_VERDICTS) + "."]
    return "\n".join(lines) + "\n"


def budgets_block(reports: str) -> str:
    """Markdown: per budget, its scale, the hardware and render time of its committed outputs and the
    compute its plan still lacks."""
    from docirl.config import BUDGETS

    lines = ["| budget | command | transitions per medium dataset | DDM training steps | IRL iterations | "
             "committed render: hardware, wall time | compute still missing (campaign dry run) |",
             "|---|---|---|---|---|---|---|"]
    for name, b in BUDGETS.items():
        root = os.path.join(reports, name)
        times = render_times(root) if os.path.isdir(root) else {}
        if times:
            hardware = "; ".join(sorted(set().union(*(t["hardware"] for t in times.values()))))
            render = f"{hardware}, {fmt_duration(sum(t['seconds'] for t in times.values()))}"
        else:
            render = "not rendered"
        missing = campaign_summary(root) if os.path.isdir(root) else None
        lines.append(f"| `{name}` | `make paper BUDGET={name}` | {b.dataset_transitions:,} | "
                     f"{b.dynamics_train_steps:,} | {b.irl_iterations:,} | {render} | {missing or '—'} |")
    return "\n".join(lines) + "\n"


def notebooks_block(reports: str, budgets: Iterable[str] = ("smoke", "cpu")) -> str:
    """Markdown: the notebook guide, with each notebook's render time per budget."""
    budgets = list(budgets)
    times = {b: render_times(os.path.join(reports, b)) for b in budgets}
    lines = ["| notebook | paper | what it teaches | " + " | ".join(f"render at `{b}`" for b in budgets) + " |",
             "|---|---|---|" + "---|" * len(budgets)]
    for g in GUIDE:
        cells = [fmt_duration(times[b][g.stem]["seconds"]) if g.stem in times[b] else "not rendered" for b in budgets]
        lines.append(f"| [`{g.stem}`](notebooks/src/{g.stem}.py) | {g.artefact} | {g.teaches} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def commands_block(reports: str, budget: str = HEADLINE_BUDGET) -> str:
    """Markdown: the two commands with their last measured wall time (``bench/make_test.py``'s
    ``reports/bench/make_test.json``; ``make paper``: the render time of ``budget``'s committed outputs,
    and ``bench/fresh_clone.py``'s fresh-clone ``COMPUTE=none`` render when measured)."""
    path = os.path.join(reports, "bench", "make_test.json")
    test = read_json(path, "bench/make_test.py's report") if os.path.exists(path) else None
    if test and test.get("returncode") == 0:
        busy = f", {test['busy_cores_other']:.1f} cores busy with other work" if test.get("busy_cores_other", 0) >= 0.5 else ""
        test_time = f"{fmt_duration(test['wall_s'])} ({test['hardware']}{busy}; commit {test['commit']}, {test['date'][:10]})"
    else:
        test_time = "not measured (`python bench/make_test.py`)"
    times = render_times(os.path.join(reports, budget))
    paper_time = (f"the committed `{budget}` outputs took {fmt_duration(sum(t['seconds'] for t in times.values()))} "
                  "to render, reading what was cached or in the ledger and computing the rest (the budgets "
                  "table gives the compute the plan still lacks)") if times else "not rendered"
    fresh_path = os.path.join(reports, "bench", f"fresh_clone-{budget}-compute-none.json")
    fresh = read_json(fresh_path, "bench/fresh_clone.py's report") if os.path.exists(fresh_path) else None
    if fresh and fresh.get("returncode") == 0:
        t, c = fresh["tables"], fresh["computed"]
        n = len(t["identical"]) + len(t["different"]) + len(t["not_rendered"])
        paper_time += (f"; on a fresh clone `make paper COMPUTE=none` took {fmt_duration(fresh['wall_s'])} with venv and data "
                       f"({fresh['hardware']}, commit {fresh['commit']}), {c['dynamics_fits']} fits and "
                       f"{c['irl_runs_trained']} IRL runs computed, {len(t['identical'])} of {n} tables identical to "
                       "the committed ones ([bench](reports/bench/"
                       f"{os.path.basename(fresh_path)[:-5]}.md))")
    return ("```bash\n"
            f"make paper   # sets up .venv, then renders every figure and table (BUDGET={budget})\n"
            "make test    # sets up .venv, then the unit tests and the nbval regression of the notebooks\n"
            "```\n\n"
            f"- `make test`: {test_time}\n- `make paper`: {paper_time}\n")


def readme_blocks(reports: Optional[str] = None, budget: str = HEADLINE_BUDGET) -> dict[str, str]:
    """Every generated block's text, from the files under ``reports``."""
    from docirl.claims import all_claims

    reports = reports or os.path.join(REPO_ROOT, "reports")
    return {"headline": headline_block(all_claims(os.path.join(reports, budget), budget), budget),
            "commands": commands_block(reports, budget),
            "budgets": budgets_block(reports), "notebooks": notebooks_block(reports)}


def _blocks_in(text: str, path: str) -> dict[str, str]:
    found = {m.group("name"): m.group("body") for m in BLOCK.finditer(text)}
    if not found:
        raise ValueError(f"{path}: no generated block (<!-- generated:NAME --> ... <!-- /generated:NAME -->)")
    return found


def stale_blocks(readme: Optional[str] = None, reports: Optional[str] = None) -> list[str]:
    """Names of the README's generated blocks whose text differs from what the files give, and of
    the blocks the README lacks."""
    readme = readme or os.path.join(REPO_ROOT, "README.md")
    with open(readme) as f:
        found = _blocks_in(f.read(), readme)
    want = readme_blocks(reports)
    return sorted(n for n in want if found.get(n) != want[n])


def update_readme(readme: Optional[str] = None, reports: Optional[str] = None) -> list[str]:
    """Rewrite the README's generated blocks (atomically); returns the names of those that changed.
    A block the README does not have is not added (its place is the README's choice)."""
    readme = readme or os.path.join(REPO_ROOT, "README.md")
    with open(readme) as f:
        text = f.read()
    found = _blocks_in(text, readme)
    want = readme_blocks(reports)
    unknown = sorted(set(found) - set(want))
    if unknown:
        raise ValueError(f"{readme}: unknown generated blocks {unknown}; expected some of {sorted(want)}")
    changed = sorted(n for n in found if found[n] != want[n])
    new = BLOCK.sub(lambda m: m.group(1) + want[m.group("name")] + m.group(4), text)
    if new != text:
        with atomic_path(readme) as tmp, open(tmp, "w") as f:
            f.write(new)
    return changed


# ----------------------------------------------------------------------------- RESULTS.md
def notebook_conclusion(path: str) -> Optional[str]:
    """The last Markdown output of an executed notebook (its generated conclusion), or None (no such
    notebook, or no Markdown output)."""
    if not os.path.exists(path):
        return None
    nb = read_json(path, "an executed notebook")
    last = None
    for cell in nb.get("cells", []):
        for out in cell.get("outputs", []) if cell.get("cell_type") == "code" else []:
            md = out.get("data", {}).get("text/markdown")
            if md:
                last = "".join(md) if isinstance(md, list) else md
    return last.strip() if last else None


def results_page(root: str, budget: str) -> str:
    """Markdown of ``<root>/RESULTS.md``: per notebook, each table inline, its figures, the
    notebook's conclusion as the reading, and the verdicts of the claims that cite its outputs."""
    from docirl.claims import all_claims

    claims = all_claims(root, budget)
    metas = output_metas(root)
    by_notebook: dict[str, list[dict]] = {}
    for m in metas:
        by_notebook.setdefault(m.get("notebook", "not recorded"), []).append(m)
    lines = [f"# Results at the `{budget}` budget", "",
             f"Generated by `docirl.front_page` from the outputs under `reports/{budget}/` (the last step of "
             f"`make paper BUDGET={budget}`); nothing here is typed. Verdicts: [claims.md](claims.md). "
             f"Provenance of every output: [index-{budget}.md](../index-{budget}.md).", ""]
    for notebook in sorted(by_notebook, key=lambda n: (_stem_of(n) is None, n)):
        outs = by_notebook[notebook]
        nb_rel = os.path.relpath(os.path.join(REPO_ROOT, notebook), root) if notebook.startswith("reports/") else None
        lines += [f"## {os.path.basename(notebook)}" + (f" ([notebook]({nb_rel}))" if nb_rel else ""), ""]
        for m in outs:
            if m["folder"] != "tables":
                continue
            md_path = os.path.join(root, "tables", f"{m['name']}.md")
            lines += [f"### {m['name']}", ""]
            if os.path.exists(md_path):  # the table's own file ends with its provenance line
                with open(md_path) as f:
                    lines += [f.read().strip(), ""]
            else:
                lines += [f"*{m.get('data_source', '?')}; seeds {m.get('seeds', '?')}; {m.get('hardware', '?')}; "
                          f"{m.get('date', '?')}; commit {m.get('commit', '?')}*", ""]
        for m in outs:
            if m["folder"] == "figures":
                png = next((f for f in m.get("files", []) if f.endswith(".png")), None)
                if png:
                    lines += [f"![{m['name']}](figures/{png})", ""]
                    if m.get("caption"):
                        lines += [f"*{m['name']}: {m['caption']}*", ""]
        cited = [c for c in claims if c.output and any(o["name"] in c.output for o in outs)]
        reading = notebook_conclusion(os.path.join(REPO_ROOT, notebook)) if nb_rel else None
        if reading or cited:
            lines += ["**Reading.**", ""]
        if reading:
            lines += [reading, ""]
        if cited:
            counts: dict[str, int] = {}
            for c in cited:
                counts[c.verdict] = counts.get(c.verdict, 0) + 1
            lines += ["Claims resting on these outputs: " + ", ".join(f"{n} {v}" for v, n in counts.items())
                      + " ([claims.md](claims.md)).", ""]
    return "\n".join(lines) + "\n"


def write_campaign_page(root: str, budget: "Budget") -> str:
    """Write ``<root>/campaign.md``: the campaign's dry run for ``budget`` (the cells its plan still
    lacks in the ledger, with their estimated cost; ``docirl.campaign.dry_run``), then the records of
    Tables II and III so far (``docirl.campaign_records``)."""
    from docirl.campaign import dry_run
    from docirl.campaign_records import recorded_runs, records_section

    path = os.path.join(root, "campaign.md")
    text = dry_run(budget) + "\n\n" + records_section(recorded_runs(budget), budget.name) + "\n"
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(text)
    return path


def write_tuning_page(root: str, budget: "Budget") -> str:
    """Write ``<root>/tuning.md``: the tuning protocol's choices and every tuning run
    (``docirl.tuning.plan.tuning_page``), then the learnability check
    (``docirl.tuning.learnability.learnability_section``), from the ledger."""
    from docirl.tuning.learnability import learnability_section
    from docirl.tuning.plan import tuning_page

    path = os.path.join(root, "tuning.md")
    text = tuning_page(budget) + "\n" + learnability_section(budget)
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(text)
    return path


def write_results_page(root: str, budget: str) -> str:
    """Write ``<root>/RESULTS.md`` atomically; returns its path."""
    path = os.path.join(root, "RESULTS.md")
    text = results_page(root, budget)
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(text)
    return path
