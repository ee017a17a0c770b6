"""bench/bench_rl.py (commands, locks, resume) and its aggregation (rl_summary.py, rl_plots.py): the summary
table is recomputed from the runs' own eval.csv files."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

STEPS = [0, 2500, 5000, 7500, 10000]


def write_run(root: Path, task: str, reward: str, seed: int, success: list[float]) -> None:
    d = root / task / reward / f"seed{seed}"
    d.mkdir(parents=True)
    with (d / "eval.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "success_rate", "return_env", "episodes"])
        for s, v in zip(STEPS, success):
            w.writerow([s, v, 10 * v, 10])
    (d / "run.json").write_text("{}")


def test_summary_rows_intervals_and_versus(tmp_path, rl_summary):
    for seed in range(3):
        write_run(tmp_path, "a-v3", "sparse", seed, [0, 0, 0, 0.1 * seed, 0.2])
        write_run(tmp_path, "a-v3", "hold_r", seed, [0, 0.5, 0.8, 0.9, 1.0])
        write_run(tmp_path, "b-v3", "sparse", seed, [0, 0, 0, 0, 0])
        write_run(tmp_path, "b-v3", "hold_r", seed, [0, 0, 0.6, 0.6, 0.6 + 0.1 * seed])
    write_run(tmp_path, "calib-v3", "sparse", 0, [0, 0, 0, 0, 1.0])  # a calibration-only task
    rows = {(r["task"], r["reward"]): r for r in rl_summary.summarise(tmp_path, bench_tasks=["a-v3", "b-v3"])}
    hr = rows[("a-v3", "hold_r")]
    assert hr["n_seeds"] == 3 and hr["budget"] == 10000 and hr["final_success_iqm"] == pytest.approx(1.0)
    assert (hr["steps_to_50"], hr["steps_to_80"]) == (2500, 5000)
    assert rows[("a-v3", "sparse")]["steps_to_50"] is None
    # "all" pools every run of the benchmark tasks (not the calibration task): IQM of the six final values.
    final = np.array([1.0, 1.0, 1.0, 0.6, 0.7, 0.8])
    assert rows[("all", "hold_r")]["final_success_iqm"] == pytest.approx(rl_summary.iqm(final), abs=1e-3)
    lo, hi = rows[("all", "hold_r")]["ci_lo"], rows[("all", "hold_r")]["ci_hi"]
    assert lo <= rl_summary.iqm(final) <= hi and hi <= 1.0
    assert rows[("all", "sparse")]["final_success_iqm"] == pytest.approx(rl_summary.iqm([0.2] * 3 + [0] * 3), abs=1e-3)
    # Each run's final value counts: the table on disk is the one returned.
    with (tmp_path / "summary.csv").open() as f:
        assert {(r["task"], r["reward"]) for r in csv.DictReader(f)} == set(rows)
    table = (tmp_path / "summary.md").read_text()
    line = next(x for x in table.splitlines() if x.startswith("| a-v3 | hold_r |"))
    assert line.endswith("| yes | above | 2500 |")  # above sparse from the midpoint; intervals apart from 2,500 on
    assert "| 1.00 [1.00, 1.00] | 10 [10, 10] |" in line  # every seed's final env return is 10 x 1.0
    assert (hr["final_return_iqm"], rows[("all", "hold_r")]["final_return_iqm"]) == (10.0, None)  # per task only
    b = rows[("b-v3", "hold_r")]  # final returns 6, 7, 8: IQM 7, the interval within the runs' range
    assert b["final_return_iqm"] == pytest.approx(7.0) and 6.0 <= b["return_ci_lo"] <= 7.0 <= b["return_ci_hi"] <= 8.0
    main, other = table.split("Other tasks (calibration")
    assert "| all | hold_r |" in main and "calib-v3" not in main  # calibration runs in a table of their own
    line = next(x for x in other.splitlines() if x.startswith("| calib-v3 | sparse |"))
    assert "— (1 seed)" not in line and line.endswith("| — | — | — |")
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    assert (tmp_path / "curves-vs-sparse.png").stat().st_size > 10_000  # each reward's own panel beside sparse
    with (tmp_path / "curves.csv").open() as f:
        points = {(r["task"], r["reward"], int(r["step"])): r for r in csv.DictReader(f)}
    p = points[("a-v3", "sparse", 7500)]  # 0.0, 0.1, 0.2: its IQM is the middle run
    assert (int(p["runs"]), float(p["success_iqm"])) == (3, pytest.approx(0.1))
    assert float(p["band_lo"]) <= 0.1 <= float(p["band_hi"]) and float(p["band_hi"]) <= 0.2
    assert points[("all", "hold_r", 10000)]["runs"] == "6"


def test_first_step_tolerates_float_means(rl_summary):
    curve = np.array([0.0, (1 + 0.4 + 1) / 3, 1.0])
    assert rl_summary.first_step([0, 10, 20], curve, 0.8) == 10
    assert rl_summary.first_step([0, 10, 20], np.zeros(3), 0.5) is None


def test_stratified_bootstrap_resamples_within_task(rl_summary):
    # One run per task: every resample is the same set, so the interval collapses to the point estimate.
    lo, hi = rl_summary.stratified_bootstrap_ci([np.array([0.2]), np.array([0.9])], reps=50)
    assert lo == pytest.approx(hi) == pytest.approx(rl_summary.iqm([0.2, 0.9]))


def test_stratified_bootstrap_matches_rliable_per_resample(rl_summary):
    # The vectorised IQM over resamples gives the interval that rliable's IQM of each resample in turn gives.
    per_task = [np.array([0.0, 0.3, 1.0]), np.array([0.1, 0.8, 0.9, 1.0]), np.array([0.5, 0.6])]
    rng = np.random.default_rng(3)
    stats = [rl_summary.iqm(np.concatenate([x[rng.integers(0, len(x), len(x))] for x in per_task])) for _ in range(200)]
    expected = (np.percentile(stats, 2.5), np.percentile(stats, 97.5))
    assert rl_summary.stratified_bootstrap_ci(per_task, reps=200, seed=3) == pytest.approx(expected)


def test_pooled_rows_compare_intervals_when_one_task_has_a_single_seed(tmp_path, rl_summary):
    for seed in range(3):
        write_run(tmp_path, "a-v3", "sparse", seed, [0, 0, 0, 0, 0])
        write_run(tmp_path, "a-v3", "hold_r", seed, [0, 0.5, 0.8, 0.9, 1.0])
    write_run(tmp_path, "b-v3", "sparse", 0, [0, 0, 0, 0, 0])  # one seed each on the second task
    write_run(tmp_path, "b-v3", "hold_r", 0, [0, 0, 1.0, 1.0, 1.0])
    rl_summary.summarise(tmp_path, bench_tasks=["a-v3", "b-v3"])
    table = (tmp_path / "summary.md").read_text().splitlines()
    b_row = next(x for x in table if x.startswith("| b-v3 | hold_r |"))
    assert b_row.endswith("| — (1 seed) | — |")  # one run per interval: not compared
    all_row = next(x for x in table if x.startswith("| all | hold_r |"))
    assert "≥ 1 per task, 4 runs" in all_row and all_row.endswith("| yes | above | 2500 |")  # 4 pooled runs vs 4


def test_pooled_rows_are_not_compared_when_runs_per_task_differ(tmp_path, rl_summary):
    """hold_r with 3 runs on the task it solves and 2 on the one it fails would outweigh sparse's 3 and 3."""
    for seed in range(3):
        write_run(tmp_path, "a-v3", "sparse", seed, [0, 0, 0, 0.9, 0.9])
        write_run(tmp_path, "a-v3", "hold_r", seed, [0, 0.5, 1.0, 1.0, 1.0])
        write_run(tmp_path, "b-v3", "sparse", seed, [0, 0, 0, 0, 0])
    for seed in range(2):
        write_run(tmp_path, "b-v3", "hold_r", seed, [0, 0, 0, 0, 0])
    rl_summary.summarise(tmp_path, bench_tasks=["a-v3", "b-v3"])
    table = (tmp_path / "summary.md").read_text().splitlines()
    all_row = next(x for x in table if x.startswith("| all | hold_r |"))
    assert "≥ 2 per task, 5 runs" in all_row and all_row.endswith("| — (unequal runs per task) | — | — |")
    a_row = next(x for x in table if x.startswith("| a-v3 | hold_r |"))
    assert a_row.endswith("| yes | above | 2500 |")  # per task the comparison stands
    b_row = next(x for x in table if x.startswith("| b-v3 | hold_r |"))
    assert b_row.endswith("| no | overlap | never |")  # 2 seeds against 3 on one task: still compared


def test_run_one_resumes_a_run_stopped_before_its_first_checkpoint(tmp_path, bench_rl, rl_summary):
    """A run killed after its step-0 evaluation (eval.csv, no checkpoint.pt) is rerun with --resume, which
    `vidreward rl` needs to take the folder; its evidence is copied from the rerun's eval.csv."""
    import sys
    from types import SimpleNamespace

    work, evidence = tmp_path / "work" / "seed0", tmp_path / "evidence" / "seed0"
    work.mkdir(parents=True)
    (work / "eval.csv").write_text("step,success_rate,return_env,return_learned,episodes\n0,0.0,1.0,0.0,10\n")
    script = (
        "import pathlib, sys; w = pathlib.Path(sys.argv[1]); (w / 'argv.txt').write_text(' '.join(sys.argv[2:])); "
        "(w / 'eval.csv').write_text('step,success_rate,return_env,return_learned,episodes\\n0,0.0,1.0,0.0,10\\n"
        "20,0.5,2.0,0.0,10\\n')"
    )
    bench_rl.run_one(
        [sys.executable, "-c", script, str(work), "vidreward"],
        work,
        evidence,
        "t",
        SimpleNamespace(steps=20, commit=False),
    )
    assert (work / "argv.txt").read_text().split() == ["vidreward", "--resume"]
    rows = rl_summary.read_eval(evidence / "eval.csv")
    assert [r["step"] for r in rows] == [0, 20] and rows[-1]["success_rate"] == 0.5
    meta = json.loads((evidence / "run.json").read_text())
    assert meta["versions"]["machine"]["cpu"] and meta["versions"]["machine"]["cores"] >= 1


def test_ours_command_passes_agent_options_only_when_asked(tmp_path, bench_rl):
    from argparse import Namespace

    a = Namespace(steps=1000, eval_every=500, eval_episodes=2, horizon=150, utd=0.5, reward_run="runs/x",
                  expert_shards="data/shards", n_step=None, critic_layer_norm=False, init_temperature=None,
                  reward_model=None, noise_beta=None)  # fmt: skip
    cmd = bench_rl.ours_command("drawer-close-v3", "sparse", 0, a, tmp_path)
    assert "--n-step" not in cmd and "--reward-run" not in cmd and "--critic-layer-norm" not in cmd
    assert "--init-temperature" not in cmd and "--reward-model" not in cmd and "--noise-beta" not in cmd
    a.n_step, a.critic_layer_norm, a.init_temperature, a.reward_model = 3, True, 0.01, "hold_r-ens"
    a.noise_beta = 1.0
    cmd = bench_rl.ours_command("drawer-close-v3", "hold_r", 0, a, tmp_path)
    assert cmd[cmd.index("--n-step") + 1] == "3" and "--plus-sparse" in cmd and "--reward-run" in cmd
    assert "--critic-layer-norm" in cmd and cmd[cmd.index("--init-temperature") + 1] == "0.01"
    assert cmd[cmd.index("--reward-model") + 1] == "hold_r-ens" and cmd[cmd.index("--noise-beta") + 1] == "1.0"
    assert "--reward-model" not in bench_rl.ours_command("drawer-close-v3", "pixel", 0, a, tmp_path)
    cmd = bench_rl.ours_command("drawer-close-v3", "random_encoder", 0, a, tmp_path)  # HOLD's form, untrained encoder
    assert "--plus-sparse" in cmd and "--reward-model" not in cmd and "--expert-shards" in cmd
    cmd = bench_rl.ours_command("drawer-close-v3", "constant", 0, a, tmp_path)  # the offset control: + sparse, no model
    assert "--plus-sparse" in cmd and "--reward-run" not in cmd and "--expert-shards" not in cmd


def test_bands_apart_from_needs_every_later_evaluation_apart(rl_summary):
    """A band that separates at 5,000 steps, touches sparse's at 7,500 and separates again counts from 10,000 on."""
    steps = [0, 2500, 5000, 7500, 10000]
    hold = np.array([[0, 0, 0.9, 0.5, 1.0], [0, 0, 1.0, 0.6, 1.0], [0, 0, 0.9, 0.6, 0.9]])
    sparse = np.array([[0, 0, 0.1, 0.5, 0.2], [0, 0, 0.0, 0.5, 0.1], [0, 0, 0.1, 0.6, 0.0]])
    curves = {("t", r): rl_summary.curve_row("t", r, [m], steps)[1] for r, m in (("hold_r", hold), ("sparse", sparse))}
    assert rl_summary.bands_apart_from(curves, "t", "hold_r", "sparse") == 10000
    assert rl_summary.bands_apart_from(curves, "t", "sparse", "hold_r") is None


def test_a_finished_cell_of_another_agent_setting_is_refused_not_counted(tmp_path, bench_rl):
    ev = tmp_path / "rl" / "a-v3" / "sparse" / "seed0"
    ev.mkdir(parents=True)
    white = ".venv/bin/python -m vidreward rl --task a-v3 --reward sparse --seed 0 --horizon 150 --output w/x"
    (ev / "run.json").write_text(json.dumps({"command": white}))
    same = ["python", "-m", "vidreward", "rl", "--task", "a-v3", "--output", "elsewhere", "--noise-beta", "0"]
    bench_rl.check_same_learner(ev, same)  # left-out flags are vidreward rl's defaults: the same agent
    pink = [*same[:-1], "1.0"]
    with pytest.raises(SystemExit, match=r"other agent settings \(--noise-beta 0.0 -> 1.0\)"):
        bench_rl.check_same_learner(ev, pink)
    with pytest.raises(SystemExit, match="--n-step 1.0 -> 3.0"):
        bench_rl.check_same_learner(ev, [*same, "--n-step", "3"])
    assert bench_rl.learner_settings(white + " --critic-layer-norm")["--critic-layer-norm"] is True


def test_an_out_of_range_noise_beta_is_refused_before_any_run(tmp_path, bench_rl, monkeypatch, capsys):
    monkeypatch.setattr(bench_rl, "DOCS", tmp_path)
    monkeypatch.setattr(bench_rl, "run_one", lambda *a, **k: pytest.fail("a run started"))
    with pytest.raises(SystemExit):
        bench_rl.main(["rewards", "--tasks", "reach-v3", "--rewards", "sparse", "--noise-beta", "3"])
    assert "--noise-beta must be in [0, 2]" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_every_agent_folder_sets_our_sac_beside_sb3s(tmp_path, rl_summary):
    for folder in ("rl-agent", "rl-pink-agent"):
        for seed in range(2):
            write_run(tmp_path / folder, "a-v3", "sb3", seed, [0, 0, 0, 0.5, 0.5])
            write_run(tmp_path / folder, "a-v3", "vidreward", seed, [0, 0, 0.5, 1.0, 1.0])
        rl_summary.summarise(tmp_path / folder, bench_tasks=["a-v3"])
        md = (tmp_path / folder / "summary.md").read_text()
        assert "| task | agent |" in md and "IQM above sb3's at every evaluation" in md
        assert "| a-v3 | vidreward | 2 | 10000 | 1.00 [1.00, 1.00] |" in md and "| yes | above |" in md


def test_the_oracle_run_is_shared_by_paired_agent_and_rewards_folders(bench_rl):
    w = bench_rl.oracle_work
    assert (
        w("rl-agent", "agent", "a-v3", 1)
        == w("rl", "rewards", "a-v3", 1)
        == bench_rl.WORK / "oracle" / "a-v3" / "seed1"
    )
    assert w("rl-pink-agent", "agent", "a-v3", 0) == w("rl-pink", "rewards", "a-v3", 0)
    assert w("rl-pink", "rewards", "a-v3", 0) == bench_rl.WORK / "rl-pink" / "a-v3" / "oracle" / "seed0"
    assert w("rl-pink-agent", "agent", "a-v3", 0) != w("rl", "rewards", "a-v3", 0)


def test_a_finished_work_folder_of_other_agent_settings_is_not_copied(tmp_path, bench_rl, rl_summary):
    """The other suite's finished oracle run is copied only when it ran under the same learner settings."""
    from types import SimpleNamespace

    import yaml

    from vidreward.rl_finetune.loop import RLConfig

    work, evidence = tmp_path / "work", tmp_path / "evidence"
    work.mkdir()
    (work / "eval.csv").write_text("step,success_rate,return_env,episodes\n0,0.0,1.0,10\n20,0.5,2.0,10\n")
    (work / "summary.json").write_text("{}")
    cfg = {k: RLConfig.__dataclass_fields__[k].default for k in bench_rl.LEARNER_FIELDS}
    (work / "config.yaml").write_text(yaml.safe_dump({**cfg, "noise_beta": 1.0}))
    a = SimpleNamespace(steps=20, commit=False)
    cmd = ["python", "-m", "vidreward", "rl", "--noise-beta", "1.0"]
    with pytest.raises(SystemExit, match=r"--noise-beta 1.0 -> 0.0"):
        bench_rl.run_one(cmd[:4], work, evidence, "t", a)
    assert not evidence.exists()
    bench_rl.run_one(cmd, work, evidence, "t", a)
    assert rl_summary.read_eval(evidence / "eval.csv")[-1]["success_rate"] == 0.5
    (work / "config.yaml").write_text(yaml.safe_dump({k: v for k, v in cfg.items() if k != "noise_beta"}))
    with pytest.raises(SystemExit, match=r"--noise-beta 0.0 -> 1.0"):  # a config from before the field: white
        bench_rl.run_one(cmd, work, evidence, "t", a)
    bench_rl.run_one(cmd[:4], work, evidence, "t", a)


def test_a_finished_sb3_cell_of_other_exploration_noise_is_refused(tmp_path, bench_rl):
    ev = tmp_path / "rl-pink-agent" / "a-v3" / "sb3" / "seed0"
    ev.mkdir(parents=True)
    white = ".venv/bin/python bench/sb3_sac.py --task a-v3 --reward oracle --seed 0 --horizon 150 --output w"
    (ev / "run.json").write_text(json.dumps({"command": white}))
    cmd = ["python", "bench/sb3_sac.py", "--task", "a-v3", "--horizon", "150"]
    bench_rl.check_same_learner(ev, [*cmd, "--noise-beta", "0.0"])
    with pytest.raises(SystemExit, match=r"--noise-beta 0.0 -> 1.0"):
        bench_rl.check_same_learner(ev, [*cmd, "--noise-beta", "1.0"])


def test_an_sb3_flag_left_out_reads_sb3_sacs_own_default(tmp_path, bench_rl, sb3_sac):
    ev = tmp_path / "a-v3" / "sb3" / "seed0"
    ev.mkdir(parents=True)
    (ev / "run.json").write_text(json.dumps({"command": "python bench/sb3_sac.py --task a-v3 --output w"}))
    horizon = sb3_sac.build_parser().get_default("horizon")
    bench_rl.check_same_learner(ev, ["python", "bench/sb3_sac.py", "--horizon", str(horizon), "--noise-beta", "0"])
    with pytest.raises(SystemExit, match=rf"--horizon {float(horizon)} -> {float(horizon + 50)}"):
        bench_rl.check_same_learner(ev, ["python", "bench/sb3_sac.py", "--horizon", str(horizon + 50)])


def test_summary_puts_rank2reward_beside_gail(tmp_path, rl_summary):
    for seed in range(3):
        write_run(tmp_path, "a-v3", "sparse", seed, [0, 0, 0, 0, 0.2])
        write_run(tmp_path, "a-v3", "gail", seed, [0, 0, 0, 0, 0])
        write_run(tmp_path, "a-v3", "rank2reward", seed, [0, 0.2, 0.6, 0.8, 1.0])
        write_run(tmp_path, "b-v3", "sparse", seed, [0, 0, 0, 0, 0])
        write_run(tmp_path, "b-v3", "gail", seed, [0, 0.5, 0.5, 0.5, 0.5])
        write_run(tmp_path, "b-v3", "rank2reward", seed, [0, 0, 0, 0.1, 0.1])
    rl_summary.summarise(tmp_path, bench_tasks=["a-v3", "b-v3"])
    table = (tmp_path / "summary.md").read_text().split("rank2reward against gail")[1]
    a = next(x for x in table.splitlines() if x.startswith("| a-v3 |"))
    assert a == "| a-v3 | 1.00 [1.00, 1.00] | 0.00 [0.00, 0.00] | 0.52 / 0.00 | yes | yes | above | 1.00 [1.00, 1.00] |"
    b = next(x for x in table.splitlines() if x.startswith("| b-v3 |"))
    assert "| 0.04 / 0.40 | no | no | below | 0.00 [0.00, 0.00] |" in b
    pooled = next(x for x in table.splitlines() if x.startswith("| all |"))
    assert pooled.endswith("| 0.50 [0.50, 0.50] |")  # wins every pair on a, loses every pair on b


def test_summary_has_no_rank2reward_table_without_both(tmp_path, rl_summary):
    write_run(tmp_path, "a-v3", "sparse", 0, [0, 0.2])
    write_run(tmp_path, "a-v3", "gail", 0, [0, 0.1])
    rl_summary.summarise(tmp_path)
    assert "against gail" not in (tmp_path / "summary.md").read_text()


def test_a_hold_variant_runs_its_reward_with_expert_hold_in_a_folder_of_its_own(
    tmp_path, bench_rl, rl_summary, rl_columns
):
    from argparse import Namespace

    a = Namespace(steps=1000, eval_every=500, eval_episodes=2, horizon=150, utd=0.5, reward_run="runs/x",
                  expert_shards="data/shards", n_step=None, critic_layer_norm=False, init_temperature=None,
                  reward_model=None, noise_beta=None)  # fmt: skip
    cmd = bench_rl.ours_command("door-close-v3", "rank2reward-hold0.5", 0, a, tmp_path)
    assert cmd[cmd.index("--reward") + 1] == "rank2reward" and cmd[cmd.index("--expert-hold") + 1] == "0.5"
    assert "--expert-hold" not in bench_rl.ours_command("door-close-v3", "rank2reward", 0, a, tmp_path)
    assert rl_columns.reward_variant("hold_r-hold0.5") == ("hold_r-hold0.5", [])  # no D: no variant
    assert rl_columns.reward_variant("gail-hold0.5-gp10") == (
        "gail",
        ["--expert-hold", "0.5", "--disc-grad-penalty", "10"],
    )
    assert rl_columns.reward_variant("gail-gp10") == ("gail", ["--disc-grad-penalty", "10"])
    assert rl_columns.reward_variant("gail-gp10-hold0.5") == ("gail-gp10-hold0.5", [])  # one order only
    assert rl_columns.reward_variant("gail-hold0.5-gp10-sparse") == (
        "gail",
        ["--expert-hold", "0.5", "--disc-grad-penalty", "10", "--plus-sparse"],
    )
    cmd = bench_rl.ours_command("door-close-v3", "gail-sparse", 0, a, tmp_path)
    assert cmd[cmd.index("--reward") + 1] == "gail" and cmd.count("--plus-sparse") == 1
    assert rl_columns.reward_variant("gail-sparse-gp10") == ("gail-sparse-gp10", [])  # -sparse comes last
    assert rl_columns.variant_parent("gail-hold0.5-gp10-sparse") == "gail-hold0.5-gp10"
    assert rl_columns.variant_parent("gail-hold0.5-gp10") == "gail"
    for seed in range(2):
        write_run(tmp_path, "a-v3", "sparse", seed, [0, 0, 0, 0, 0.2])
        write_run(tmp_path, "a-v3", "rank2reward", seed, [0, 0.2, 0.6, 0.0, 0.0])
        write_run(tmp_path, "a-v3", "rank2reward-hold0.5", seed, [0, 0.2, 0.6, 0.8, 1.0])
        write_run(tmp_path, "a-v3", "gail-hold0.5", seed, [0, 0, 0, 0.5, 0.5])
        write_run(tmp_path, "a-v3", "gail-hold0.5-sparse", seed, [0, 0, 0.5, 0.5, 1.0])
    rl_summary.summarise(tmp_path, bench_tasks=["a-v3"])
    md = (tmp_path / "summary.md").read_text()
    assert "| a-v3 | rank2reward-hold0.5 | 2 |" in md
    plain = md.split("rank2reward-hold0.5 against rank2reward")[1].split("\n\n")[1]
    assert (
        "| a-v3 | 1.00 [1.00, 1.00] | 0.00 [0.00, 0.00] | 0.52 / 0.16 | yes | no | above |" in plain
    )  # equal at the midpoint
    assert "rank2reward-hold0.5 against gail-hold0.5 " in md and "gail-hold0.5 against gail " not in md
    with_sparse = md.split("gail-hold0.5-sparse against gail-hold0.5 ")[1].split("\n\n")[1]
    assert (
        "| a-v3 | 1.00 [1.00, 1.00] | 0.50 [0.50, 0.50] | 0.40 / 0.20 | yes | no | above |" in with_sparse
    )  # equal at 4
    assert "gail-hold0.5-sparse against gail " not in md


def test_run_json_names_the_frozen_model_a_run_read(tmp_path, bench_rl, monkeypatch):
    monkeypatch.setattr(bench_rl, "REPO", tmp_path)
    (tmp_path / "runs/x/ranking").mkdir(parents=True)
    (tmp_path / "runs/x/ranking/best.pt").write_bytes(b"weights")
    cmd = ["python", "-m", "vidreward", "rl", "--reward", "rank2reward", "--reward-run", "runs/x"]
    import hashlib

    assert bench_rl.reward_models(cmd) == {
        "folder": "runs/x/ranking",
        "best_pt_sha256": hashlib.sha256(b"weights").hexdigest()[:12],
    }
    assert (
        bench_rl.reward_models(["python", "-m", "vidreward", "rl", "--reward", "gail", "--reward-run", "runs/x"])
        is None
    )
    assert bench_rl.reward_models(["python", "-m", "vidreward", "rl", "--reward", "sparse"]) is None


def test_a_folder_without_the_benchmark_tasks_still_gets_its_plot(tmp_path, rl_summary):
    write_run(tmp_path, "door-close-v3", "rank2reward", 0, [0, 0.3, 0, 0, 0])
    rl_summary.summarise(tmp_path, bench_tasks=["drawer-close-v3", "faucet-close-v3"])
    assert (tmp_path / "curves.png").stat().st_size > 0
    assert "| door-close-v3 | rank2reward | 1 |" in (tmp_path / "summary.md").read_text()
    assert not (tmp_path / "curves-vs-sparse.png").exists()  # no sparse run: nothing to set beside


def test_every_reward_keeps_a_colour_of_its_own_and_the_reference_is_black(rl_plots):
    names = [f"r{i}" for i in range(14)] + ["sparse"]
    colour = rl_plots.reward_colours(names, "sparse")
    assert colour["sparse"] == (0.0, 0.0, 0.0, 1.0)
    assert len({colour[n] for n in names}) == len(names)  # 14 rewards, no colour used twice (tab10 had 10)
    assert rl_plots.reward_colours(names, "sparse") == colour  # deterministic: the same names, the same colours


def test_a_variant_of_out_of_range_values_is_refused_before_any_run(tmp_path, bench_rl, monkeypatch, capsys):
    monkeypatch.setattr(bench_rl, "DOCS", tmp_path)
    monkeypatch.setattr(bench_rl, "run_one", lambda *a, **k: pytest.fail("a run started"))
    with pytest.raises(SystemExit):
        bench_rl.main(["rewards", "--tasks", "reach-v3", "--rewards", "sparse,gail-hold1.5"])
    assert "--rewards gail-hold1.5: --expert-hold is a share of D's positives in [0, 1)" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a variant's parts out of order is no reward at all
        bench_rl.main(["rewards", "--tasks", "reach-v3", "--rewards", "sparse,gail-sparse-hold0.5"])
    assert "--rewards gail-sparse-hold0.5: not a vidreward rl reward" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
    assert not any(tmp_path.iterdir())


def test_a_reference_folder_fills_the_cells_a_study_lacks_and_says_so(tmp_path, rl_summary):
    study, ref = tmp_path / "study", tmp_path / "main"
    for seed in range(3):
        write_run(study, "a-v3", "rank2reward", seed, [0, 0.5, 0.8, 0.9, 1.0])
        write_run(ref, "a-v3", "sparse", seed, [0, 0, 0, 0.1 * seed, 0.2])
        write_run(ref, "a-v3", "rank2reward", seed, [0, 0, 0, 0, 0])  # the study has this cell: its own counts
        write_run(ref, "b-v3", "sparse", seed, [0, 0, 0, 0, 0])  # a task the study did not run: left out
    rows = {(r["task"], r["reward"]): r for r in rl_summary.summarise(study, reference=ref)}
    assert set(rows) == {("a-v3", "rank2reward"), ("a-v3", "sparse")}
    assert rows[("a-v3", "rank2reward")]["final_success_iqm"] == pytest.approx(1.0)
    assert (rows[("a-v3", "rank2reward")]["source"], rows[("a-v3", "sparse")]["source"]) == ("", "main")
    table = (study / "summary.md").read_text()
    line = next(x for x in table.splitlines() if x.startswith("| a-v3 | rank2reward |"))
    assert line.endswith("| yes | above | 2500 |")  # compared with the reference's sparse runs
    assert "Read from `docs/results/main` (runs of that folder, not this one's): a-v3 sparse." in table
    assert not (study / "a-v3" / "sparse").exists()  # nothing copied
    write_run(ref, "a-v3", "gail", 0, [0, 0, 0, 0, 0])
    rows = {(r["task"], r["reward"]) for r in rl_summary.summarise(study, reference=ref, reference_rewards=["sparse"])}
    assert rows == {("a-v3", "rank2reward"), ("a-v3", "sparse")}  # only the rewards asked for
    rl_summary.summarise(study)  # without the reference: only the study's own runs, no source column
    with (study / "summary.csv").open() as f:
        got = list(csv.DictReader(f))
    assert [(r["task"], r["reward"]) for r in got] == [("a-v3", "rank2reward")] and "source" not in got[0]


def test_a_missing_reference_folder_is_refused(tmp_path, bench_rl, monkeypatch, capsys):
    monkeypatch.setattr(bench_rl, "DOCS", tmp_path)
    with pytest.raises(SystemExit):
        bench_rl.main(["summary", "--results", "x", "--reference-results", "nope"])
    assert "--reference-results nope: no folder" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # rewards to borrow without a folder to borrow them from
        bench_rl.main(["summary", "--results", "x", "--reference-rewards", "sparse"])
    assert "--reference-rewards needs --reference-results" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_a_cell_held_by_a_live_lane_is_skipped_and_a_stale_lock_taken_over(tmp_path, bench_rl):
    """Two `bench_rl.py` lanes on one results folder: the second skips a cell whose lock names a live process (the
    first resumes it itself) and takes over a lock whose process is gone."""
    import os
    import subprocess
    import sys

    work = tmp_path / "work" / "seed0"
    work.parent.mkdir(parents=True)
    lock = tmp_path / "work" / "seed0.lock"
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        lock.write_text(str(other.pid))
        assert bench_rl.claim(work) == other.pid and lock.read_text() == str(other.pid)
    finally:
        other.kill()
        other.wait()
    assert bench_rl.claim(work) is None and lock.read_text() == str(os.getpid())  # the dead holder's lock
    assert bench_rl.claim(work) is None  # our own lock is ours again
    bench_rl.release(work)
    assert not lock.exists()
    lock.write_text("12345678")  # another process's lock (no such pid): release leaves it alone
    bench_rl.release(work)
    assert lock.exists()


def test_the_rewards_suite_skips_a_cell_another_lane_runs(tmp_path, bench_rl, monkeypatch, capsys):
    import subprocess
    import sys

    monkeypatch.setattr(bench_rl, "DOCS", tmp_path / "docs")
    monkeypatch.setattr(bench_rl, "WORK", tmp_path / "work")
    ran = []
    monkeypatch.setattr(bench_rl, "run_one", lambda cmd, work, *a, **k: ran.append(work.name))
    monkeypatch.setattr(bench_rl, "summarise", lambda *a, **k: [])
    (tmp_path / "work" / "x" / "reach-v3" / "sparse").mkdir(parents=True)
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (tmp_path / "work" / "x" / "reach-v3" / "sparse" / "seed0.lock").write_text(str(other.pid))
        bench_rl.main(["rewards", "--results", "x", "--tasks", "reach-v3", "--rewards", "sparse", "--seeds", "0,1"])
    finally:
        other.kill()
        other.wait()
    assert ran == ["seed1"]
    assert f"reach-v3 sparse seed 0: run by pid {other.pid}" in capsys.readouterr().out
    assert not (tmp_path / "work" / "x" / "reach-v3" / "sparse" / "seed1.lock").exists()  # released after its run


def test_probability_of_improvement_matches_rliable_and_allows_unequal_runs(rl_summary):
    from rliable import metrics

    rng = np.random.default_rng(0)
    x, y = rng.integers(0, 11, (5, 3)) / 10, rng.integers(0, 11, (4, 3)) / 10  # runs x tasks, with ties
    ours = rl_summary.improvement_probability([x[:, t] for t in range(3)], [y[:, t] for t in range(3)])
    assert ours == pytest.approx(metrics.probability_of_improvement(x, y))
    # Runs may differ per task: each task's share of winning pairs, then their mean.
    xs, ys = [np.array([1.0, 1.0]), np.array([0.0, 0.5, 1.0])], [np.array([0.0] * 4), np.array([0.5])]
    assert rl_summary.improvement_probability(xs, ys) == pytest.approx((1.0 + 0.5) / 2)
    lo, hi = rl_summary.improvement_ci(xs, ys, reps=500)
    assert lo <= 0.75 <= hi and hi <= 1.0
    assert rl_summary.improvement_ci([np.ones(3)], [np.zeros(4)], reps=200) == (1.0, 1.0)


def test_summary_reports_the_probability_of_improvement_over_sparse(tmp_path, rl_summary):
    for seed in range(3):
        write_run(tmp_path, "a-v3", "sparse", seed, [0, 0, 0, 0, 0.1 * seed])  # ends 0.0, 0.1, 0.2
        write_run(tmp_path, "a-v3", "hold_r", seed, [0, 0.5, 0.8, 0.9, 1.0])
        write_run(tmp_path, "b-v3", "sparse", seed, [0, 0, 0, 0, 0.5])
    write_run(tmp_path, "b-v3", "hold_r", 0, [0, 0, 0, 0, 0.5])  # one run, tied with every sparse run
    rl_summary.summarise(tmp_path, bench_tasks=["a-v3", "b-v3"])
    with (tmp_path / "improvement.csv").open() as f:
        rows = {(r["task"], r["reward"]): r for r in csv.DictReader(f)}
    a, b = rows[("a-v3", "hold_r")], rows[("b-v3", "hold_r")]
    assert (float(a["p_improve"]), float(a["ci_lo"]), float(a["ci_hi"])) == (1.0, 1.0, 1.0)  # every pair won
    assert float(b["p_improve"]) == 0.5 and b["ci_lo"] == ""  # ties count half; one run, no interval
    assert float(rows[("all", "hold_r")]["p_improve"]) == pytest.approx(0.75)  # defined with unequal runs
    table = (tmp_path / "summary.md").read_text()
    line = next(x for x in table.splitlines() if x.startswith("| hold_r | 1.00"))
    assert line == "| hold_r | 1.00 [1.00, 1.00] (3 v 3) | 0.50 [—, 1 run] (1 v 3) | 0.75 [—, 1 run] (4 v 6) |"


def test_a_folder_remembers_its_reference_for_later_summaries(tmp_path, bench_rl, monkeypatch, capsys):
    """A cell finished later (bench_rl rewards without the reference flags) rewrites the same table, borrowed
    cells included; --no-reference forgets them."""
    monkeypatch.setattr(bench_rl, "DOCS", tmp_path)
    for seed in range(2):
        write_run(tmp_path / "study", "a-v3", "rank2reward", seed, [0, 0.5, 0.8, 0.9, 1.0])
        write_run(tmp_path / "main", "a-v3", "sparse", seed, [0, 0, 0, 0.1, 0.2])
        write_run(tmp_path / "main", "a-v3", "gail", seed, [0, 0, 0, 0, 0])
    args = ["summary", "--results", "study", "--all-tasks", "a-v3"]
    bench_rl.main([*args, "--reference-results", "main", "--reference-rewards", "sparse"])
    assert json.loads((tmp_path / "study" / "reference.json").read_text()) == {"results": "main", "rewards": ["sparse"]}

    def cells():
        with (tmp_path / "study" / "summary.csv").open() as f:
            return {(r["task"], r["reward"], r.get("source")) for r in csv.DictReader(f)}

    assert cells() == {("a-v3", "rank2reward", ""), ("a-v3", "sparse", "main")}
    (tmp_path / "study" / "summary.csv").unlink()
    bench_rl.main(args)  # no flags: the remembered reference
    assert cells() == {("a-v3", "rank2reward", ""), ("a-v3", "sparse", "main")}
    bench_rl.main([*args, "--no-reference"])
    assert cells() == {("a-v3", "rank2reward", None)} and not (tmp_path / "study" / "reference.json").exists()
    with pytest.raises(SystemExit):
        bench_rl.main([*args, "--no-reference", "--reference-results", "main"])
    assert "--reference-results and --no-reference: give one" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # summary's default two folders: nothing named to forget it in
        bench_rl.main(["summary", "--no-reference"])
    assert "--no-reference needs --results" in capsys.readouterr().err
    (tmp_path / "study" / "reference.json").write_text('{"results": "gone", "rewards": null}')
    with pytest.raises(SystemExit, match="reference folder .*gone is gone"):
        bench_rl.main(args)
