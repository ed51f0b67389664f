import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from docirl.experiments import reporting  # noqa: E402


def _meta():
    return reporting.provenance("smoke", "test data", [0])


def test_saved_outputs_leave_no_temporaries_and_a_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    out = reporting.resolve_out_dir(str(tmp_path), "smoke")
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    reporting.save_figure(fig, "f", out, _meta())
    reporting.save_table(pd.DataFrame({"a": [1.0]}), "t", out, _meta())
    assert sorted(os.listdir(os.path.join(out, "figures"))) == ["f.meta.json", "f.pdf", "f.png"]
    assert sorted(os.listdir(os.path.join(out, "tables"))) == ["t.csv", "t.md", "t.meta.json", "t.tex"]
    before = (tmp_path / "figures" / "f.png").read_bytes()

    def half_written(path, **kwargs):  # a crash in the middle of writing the file
        with open(path, "wb") as f:
            f.write(b"half a png")
        raise RuntimeError("disk full")

    monkeypatch.setattr(fig, "savefig", half_written)
    with pytest.raises(RuntimeError, match="disk full"):
        reporting.save_figure(fig, "f", out, _meta())
    assert (tmp_path / "figures" / "f.png").read_bytes() == before  # never half-written
    assert sorted(os.listdir(os.path.join(out, "figures"))) == ["f.meta.json", "f.pdf", "f.png"]
