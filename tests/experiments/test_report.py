import pytest

from docirl.experiments.report import TABLE2_METHODS, select_methods


def test_select_methods_keeps_the_table_order_and_names_bad_selections():
    assert select_methods(TABLE2_METHODS) == TABLE2_METHODS
    picked = select_methods(TABLE2_METHODS, ["ours", "mlirl"])  # an alias, and out of order
    assert picked == {"Off. ML-IRL": "mlirl", "Ours (+BC)": "ours-stability"}
    assert select_methods(TABLE2_METHODS, "clare") == {"CLARE": "clare"}
    with pytest.raises(KeyError, match=r"methods \(--methods\): unknown method 'nope'"):
        select_methods(TABLE2_METHODS, ["nope"])
    with pytest.raises(ValueError, match=r"\['ours-literal'\] not among this table's methods"):
        select_methods(TABLE2_METHODS, ["mlirl", "ours-literal"])
    with pytest.raises(ValueError, match="an empty selection"):
        select_methods(TABLE2_METHODS, [])
