"""bench/rl_seed_table.py: per-seed cells of several evidence folders, read from their eval.csv files."""

from conftest import load_script
from test_bench_rl import write_run


def test_cells_per_seed_side_by_side_and_unrun_rows_left_out(tmp_path):
    mod = load_script("rl_seed_table")
    white, pink = tmp_path / "white", tmp_path / "pink"
    write_run(white, "a-v3", "sparse", 0, [0, 0, 0, 0, 0])
    write_run(pink, "a-v3", "sparse", 0, [0, 0.1, 0.6, 0.3, 0.4])
    write_run(pink, "a-v3", "sparse", 1, [0, 0, 0, 0.2, 0.5])
    text = mod.table([white, pink], ["white", "pink"], ["a-v3"], ["sparse"], [0, 1, 2])
    rows = [line for line in text.splitlines() if line.startswith("| a-v3")]
    assert rows == [
        "| a-v3 | sparse | 0 | 0.0 / 0.0, never, 0 of 5 | 0.4 / 0.6, 5000, 4 of 5 |",
        "| a-v3 | sparse | 1 | not run | 0.5 / 0.5, 10000, 2 of 5 |",
    ]  # seed 2 ran nowhere: no row
