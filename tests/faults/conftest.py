"""Fixtures shared by the fault-injection tests: a one-subject simulated cohort and a
trained MVLR run on it (each built once per test module)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import simulate_cli


@pytest.fixture(scope="module")
def cohort(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("faults") / "cohort"
    simulate_cli(root, "--subjects", "1", "--trials", "4", "--duration", "2", "--seed", "1",
                 "--jobs", "1")
    return root


@pytest.fixture(scope="module")
def trained(cohort, tmp_path_factory) -> Path:
    from emgdz.workflows import train_run  # lazy: the fixture is built only where used

    run, _ = train_run(cohort, "S1", model="mvlr", n_train=3,
                       out=tmp_path_factory.mktemp("runs"))
    return Path(run)
