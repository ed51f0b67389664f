"""The IRL tests' drift model, shared with the diagnostics tests."""

from tests.irl.conftest import drift_model  # noqa: F401 (a fixture)
