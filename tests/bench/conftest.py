"""The bench scripts are files, not package modules: fixtures load them by path."""

import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def load_script(name: str):
    if str(REPO / "bench") not in sys.path:  # a script imports its siblings (rl_summary, eval_table), as when run
        sys.path.insert(0, str(REPO / "bench"))
    spec = importlib.util.spec_from_file_location(name, REPO / "bench" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def bench_rl():
    return load_script("bench_rl")


@pytest.fixture(scope="module")
def rl_summary():
    return load_script("rl_summary")


@pytest.fixture(scope="module")
def rl_plots():
    return load_script("rl_plots")


@pytest.fixture(scope="module")
def rl_columns():
    return load_script("rl_columns")


@pytest.fixture(scope="module")
def occupancy():
    return load_script("disc_occupancy")


@pytest.fixture(scope="module")
def sb3_sac():
    return load_script("sb3_sac")


@pytest.fixture(scope="module")
def alignment():
    return load_script("reward_alignment")


@pytest.fixture(scope="module")
def transfer_table():
    return load_script("transfer_table")


@pytest.fixture(scope="module")
def quality_table():
    return load_script("quality_table")


@pytest.fixture(scope="module")
def perturbed():
    return load_script("perturbed_rollouts")


@pytest.fixture(scope="module")
def sweep():
    return load_script("view_sweep")


@pytest.fixture(scope="module")
def replay_rewards():
    return load_script("replay_rewards")


@pytest.fixture(scope="module")
def ensemble_table():
    return load_script("ensemble_table")
