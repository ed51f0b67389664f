"""The README's generated blocks and RESULTS.md (``docirl.front_page``)."""

import json
import os
import re

import pytest

from docirl import front_page as fp
from docirl.claims import Claim
from docirl.provenance import REPO_ROOT

README = os.path.join(REPO_ROOT, "README.md")

# What a number outside a generated block may be: a reference to the paper or a notebook, part of a
# name (D4RL, v5), or one of the deviations' formulas. Anything else is a measured number typed by hand.
ALLOWED_NUMBERS = (
    r"\b(?:Eq\.|Theorems?|Tables?|notebooks?|Fig\.)\s*(?:[\dIVX]+(?:\s*(?:[-–,]|and)\s*)?)+",
    r"\b[A-Za-z][A-Za-z\-]*\d[A-Za-z\d]*\b",
    r"\[0, 1\]", r"g² ≤ 1", r"= 1 − exp",
)


def _prose(text: str) -> str:
    """The README without its generated blocks, fenced code, inline code and link targets."""
    text = fp.BLOCK.sub("", text)
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"`[^`]*`", "", text)
    return re.sub(r"\]\([^)]*\)", "]", text)


def stray_numbers(text: str) -> list[str]:
    prose = _prose(text)
    for pattern in ALLOWED_NUMBERS:
        prose = re.sub(pattern, "", prose)
    return [prose[max(0, m.start() - 30): m.end() + 30].replace("\n", " ") for m in re.finditer(r"\d", prose)]


def test_the_readme_is_short_and_its_generated_blocks_match_the_files():
    with open(README) as f:
        text = f.read()
    assert len(text.splitlines()) <= 200
    assert set(fp._blocks_in(text, README)) == {"headline", "commands", "budgets", "notebooks"}
    assert fp.stale_blocks() == [], "run `python -m docirl.pipeline index --budget cpu` (make paper's last step)"


def test_no_number_outside_the_generated_blocks_of_the_readme():
    with open(README) as f:
        assert stray_numbers(f.read()) == []


def test_the_number_check_flags_a_typed_measurement():
    assert stray_numbers("Ours ended at 1298 on hopper.") != []
    assert stray_numbers("See Eq. 8-9, Theorems 1–4 and notebook 01 on D4RL.") == []
    assert stray_numbers("<!-- generated:x -->\n1298\n<!-- /generated:x -->\n") == []


def _claim(section, text, verdict="reproduced"):
    return Claim(section=section, claim=text, paper="1 vs 2", ours="3 vs 4", difference="", verdict=verdict, seeds="0, 1")


def test_headline_names_a_selection_that_matches_no_claim_or_several():
    claims = [_claim("Table I", "ant: DDM lower RMSD than the ensemble"), _claim("Table I", "ant: DDM lower RMSD, again")]
    with pytest.raises(ValueError, match="matches 2 claims"):
        fp.headline_claims(claims, [("Table I", "ant: DDM lower RMSD")])
    with pytest.raises(ValueError, match="matches 0 claims"):
        fp.headline_claims(claims, [("Table II", "ant")])
    assert fp.headline_claims(claims, [("Table I", "ant: DDM lower RMSD than")]) == claims[:1]


def test_headline_block_counts_verdicts_per_section(monkeypatch):
    claims = [_claim("Table I", "a"), _claim("Table I", "b", "not run"), _claim("Eq. 7", "d", "inconclusive"),
              Claim("Theorem 2", "c", "", "", "", "does not hold", kind="mathematics")]
    monkeypatch.setattr(fp, "HEADLINE", (("Table I", "a"),))
    text = fp.headline_block(claims, "cpu")
    assert "| Table I | a | 1 vs 2 | 3 vs 4 | 0, 1 | **reproduced** | — |" in text
    from docirl.claims import PRE_LEDGER

    claims[0].source, claims[0].commit = PRE_LEDGER, "abc1234"
    assert (f"| **reproduced** | {PRE_LEDGER} (abc1234), superseded: the ledger's [records so far]"
            "(reports/cpu/campaign.md#recorded-so-far-tables-ii-and-iii-the-frozen-settings) |") in fp.headline_block(claims, "cpu")
    assert "| Table I | 1 | 0 | 0 | 1 | 0 |" in text and "| Uncertainty, TSR, Eq. 8 | 0 | 0 | 1 | 0 | 0 |" in text
    assert "mathematics (1 claims, checked by computation): 0 holds, 1 does not hold, 0 not run." in text


@pytest.mark.parametrize("seconds, text", [(5, "5 s"), (89, "89 s"), (90, "2 min"), (3599, "1 h 00 min"),
                                           (3 * 3600 + 5 * 60, "3 h 05 min")])
def test_durations_read_right(seconds, text):
    assert fp.fmt_duration(seconds) == text


def _write_output(root, folder, name, notebook, wall, **extra):
    os.makedirs(os.path.join(root, folder), exist_ok=True)
    files = [f"{name}.png"] if folder == "figures" else [f"{name}.md"]
    meta = {"notebook": notebook, "wall_clock_s": wall, "hardware": "some cpu", "date": "2030-01-01 00:00 UTC",
            "files": files, "data_source": "stand-in", "seeds": [0], "commit": "abc", **extra}
    with open(os.path.join(root, folder, f"{name}.meta.json"), "w") as f:
        json.dump(meta, f)
    if folder == "tables":
        with open(os.path.join(root, folder, f"{name}.md"), "w") as f:
            f.write("| a |\n|---|\n| 1 |\n")


def test_render_times_take_each_copy_s_last_output_and_sum_the_copies(tmp_path):
    root = str(tmp_path)
    _write_output(root, "tables", "t1", "reports/x/notebooks/03_uncertainty-hopper-medium-v2.ipynb", 100.0)
    _write_output(root, "figures", "f1", "reports/x/notebooks/03_uncertainty-hopper-medium-v2.ipynb", 250.0)
    _write_output(root, "tables", "t2", "reports/x/notebooks/03_uncertainty-ant-medium-v2.ipynb", 50.0)
    _write_output(root, "tables", "t3", "interactive (not run by make paper)", 9999.0)
    times = fp.render_times(root)
    assert set(times) == {"03_uncertainty"} and times["03_uncertainty"]["seconds"] == 300.0


def test_results_page_shows_each_table_its_figure_with_caption_and_the_notebook_s_conclusion(tmp_path, monkeypatch):
    root = str(tmp_path / "reports" / "x")
    nb_rel = "reports/x/notebooks/06_ablation.ipynb"
    _write_output(root, "tables", "table3-ablation", nb_rel, 10.0)
    _write_output(root, "figures", "ablation-learning-curves", nb_rel, 12.0, caption="Return against iteration.")
    os.makedirs(os.path.join(root, "notebooks"))
    with open(os.path.join(root, "notebooks", "06_ablation.ipynb"), "w") as f:
        json.dump({"cells": [{"cell_type": "code", "outputs": [{"data": {"text/markdown": ["first"]}}]},
                             {"cell_type": "code", "outputs": [{"data": {"text/markdown": ["The conclusion."]}}]}]}, f)
    monkeypatch.setattr(fp, "REPO_ROOT", str(tmp_path))
    monkeypatch.setattr("docirl.claims.all_claims", lambda r, b: [
        Claim("Table III", "x", "", "", "", "not reproduced", output="tables/table3-ablation.md")])
    page = fp.results_page(root, "x")
    assert "### table3-ablation" in page and "| 1 |" in page
    assert "![ablation-learning-curves](figures/ablation-learning-curves.png)" in page
    assert "Return against iteration." in page and "The conclusion." in page and "first" not in page
    assert "1 not reproduced" in page


def test_update_readme_rewrites_known_blocks_and_refuses_unknown_ones(tmp_path, monkeypatch):
    monkeypatch.setattr(fp, "readme_blocks", lambda reports=None: {"headline": "new\n"})
    path = tmp_path / "README.md"
    path.write_text("top\n<!-- generated:headline -->\nold\n<!-- /generated:headline -->\nend\n")
    assert fp.stale_blocks(str(path)) == ["headline"]
    assert fp.update_readme(str(path)) == ["headline"]
    assert path.read_text() == "top\n<!-- generated:headline -->\nnew\n<!-- /generated:headline -->\nend\n"
    assert fp.stale_blocks(str(path)) == []
    path.write_text("<!-- generated:bogus -->\nx\n<!-- /generated:bogus -->\n")
    with pytest.raises(ValueError, match="unknown generated blocks"):
        fp.update_readme(str(path))
    path.write_text("no blocks\n")
    with pytest.raises(ValueError, match="no generated block"):
        fp.update_readme(str(path))


def test_the_campaign_totals_are_read_from_its_dry_run_and_a_malformed_page_is_named(tmp_path):
    assert fp.campaign_summary(str(tmp_path)) is None  # no dry run written
    (tmp_path / "campaign.md").write_text("# plan\n\nMissing: 57 cells, about 0.1 core-hours (0.1 h on 1 worker(s)).\n")
    assert fp.campaign_summary(str(tmp_path)).startswith("57 cells, about 0.1 core-hours ([campaign.md](")
    (tmp_path / "campaign.md").write_text("# plan\n\nnothing here\n")
    with pytest.raises(ValueError, match="campaign.md"):
        fp.campaign_summary(str(tmp_path))
