"""Tables II and III with the paper's number in the column beside ours."""

import json
import os

import pandas as pd

from docirl import side_by_side
from docirl.provenance import NOT_RECORDED


def test_table2_puts_the_papers_value_next_to_ours_and_marks_docirls_control():
    ours = pd.DataFrame({"Off. ML-IRL": ["1.0 (1 seed)"], "Off. ML-IRL+BC (control)": ["2.0 (1 seed)"],
                         "CLARE": ["3.0 (1 seed)"], "Ours (+BC)": ["4.0 (1 seed)"]},
                        index=pd.Index(["hopper-medium-v2"], name="dataset"))
    df = side_by_side.table2_side_by_side(ours)
    assert list(df.columns) == ["Off. ML-IRL (ours)", "Off. ML-IRL (paper, D4RL)",
                                "Off. ML-IRL+BC (control) (ours)", "Off. ML-IRL+BC (control) (paper, D4RL)",
                                "CLARE (ours)", "CLARE (paper, D4RL)", "Ours (+BC) (ours)", "Ours (+BC) (paper, D4RL)"]
    row = df.loc["hopper-medium-v2"]
    assert row["Off. ML-IRL (paper, D4RL)"] == "1592.11±616.00" and row["Ours (+BC) (paper, D4RL)"] == "2089.00±221.73"
    assert row["Off. ML-IRL+BC (control) (paper, D4RL)"] == side_by_side.NOT_IN_PAPER
    assert row["Ours (+BC) (ours)"] == "4.0 (1 seed)"


def test_table3_pairs_our_dataset_with_the_papers_medium_expert_and_lists_tasks_not_run():
    ours = pd.DataFrame({"halfcheetah-medium-v2": ["10.0 (1 seed)", "9.0 (1 seed)", "5.0 (1 seed)"]},
                        index=pd.Index(["Ours (TSR stability)", "Ours (TSR literal, +BC)", "CLARE original"],
                                       name="ablation"))
    df = side_by_side.table3_side_by_side(ours)
    assert list(df.columns[:2]) == ["halfcheetah-medium-v2 (ours)", "halfcheetah-medium-expert-v2 (paper, D4RL)"]
    assert df.loc["Ours (TSR stability)", "halfcheetah-medium-expert-v2 (paper, D4RL)"] == "11211.83±459.43"
    assert df.loc["Ours (TSR literal, +BC)", "halfcheetah-medium-expert-v2 (paper, D4RL)"] == side_by_side.NOT_IN_PAPER
    assert df.loc["Ours (TSR stability)", "ant-medium-expert-v2 (ours)"] == "not run"
    assert df.loc["CLARE+DDM", "halfcheetah-medium-v2 (ours)"] == "not run"  # a paper row we did not run
    assert df.loc["CLARE+DDM", "ant-medium-expert-v2 (paper, D4RL)"] == "2669.87±267.14"


def test_write_side_by_side_keeps_the_source_tables_provenance(tmp_path):
    os.makedirs(tmp_path / "tables")
    pd.DataFrame({"Off. ML-IRL": ["1.0 (1 seed)"], "CLARE": ["3.0 (1 seed)"], "Ours (+BC)": ["4.0 (1 seed)"]},
                 index=pd.Index(["hopper-medium-v2"], name="dataset")).to_csv(tmp_path / "tables" / "table2-irl.csv")
    (tmp_path / "tables" / "table2-irl.meta.json").write_text(json.dumps(
        {"budget": "cpu", "data_source": "stand-in", "seeds": [0, 1], "hardware": "h", "date": "d",
         "files": ["table2-irl.md"]}))
    assert side_by_side.write_side_by_side(str(tmp_path), "cpu") == ["table2-vs-paper"]  # no table3-ablation
    meta = json.loads((tmp_path / "tables" / "table2-vs-paper.meta.json").read_text())
    assert meta["commit"] == NOT_RECORDED and meta["seeds"] == [0, 1] and "index --budget cpu" in meta["command"]
    assert "1592.11±616.00" in (tmp_path / "tables" / "table2-vs-paper.md").read_text()
