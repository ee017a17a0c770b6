"""bench/replay_rewards.py on a run folder written like vidreward rl writes one: a replay whose success frames are
white and failure frames black, and a D trained to prefer white."""

import csv

import numpy as np
import pytest
import torch
import yaml

from vidreward.rl_finetune.discriminator import OnlineDiscriminator


def write_run(folder, reward="gail", n=40, checkpoint=True, base=None):
    folder.mkdir(parents=True)
    success = np.zeros(n, bool)
    success[10:20] = success[30:] = True
    frames = np.where(success[:, None, None, None], 255, 0).astype(np.uint8) * np.ones((n, 16, 16, 3), np.uint8)
    np.savez(folder / "replay.npz", next_frame=frames, success=success, base=np.zeros(n, np.float32) if base is None
             else base, env_reward=success * 10.0, episode=np.arange(n) // 10, t=np.arange(n) % 10)  # fmt: skip
    cfg = {"task": "door-close-v3", "reward": reward, "seed": 0, "alpha": 0.5, "plus_sparse": False,
           "disc_resolution": 16, "disc_grad_penalty": 0.0, "expert_hold": 0.0}  # fmt: skip
    (folder / "config.yaml").write_text(yaml.safe_dump(cfg))
    if checkpoint:
        torch.manual_seed(0)
        d = OnlineDiscriminator(16)
        for _ in range(30):
            d.update(frames[success][:8], frames[~success][:8])
        torch.save({"disc": d.state_dict()}, folder / "checkpoint.pt")
    return frames, success


def rows_of(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_windows_score_success_above_failure_with_the_runs_last_d(tmp_path, replay_rewards):
    write_run(tmp_path / "gail")
    assert replay_rewards.main([str(tmp_path / "gail"), "--window", "20", "--output", str(tmp_path / "out")]) == 0
    rows = rows_of(tmp_path / "out/windows.csv")
    assert [(int(r["window_start"]), int(r["window_end"])) for r in rows] == [(0, 20), (20, 40)]
    assert [float(r["success_share"]) for r in rows] == [0.5, 0.5]
    assert [int(r["success_episodes"]) for r in rows] == [1, 1] and [int(r["episodes"]) for r in rows] == [2, 2]
    for r in rows:  # GAIL's term softplus(logit) of a D that learned white = expert
        assert float(r["reward_gap"]) > 0 and float(r["reward_success"]) == pytest.approx(float(r["d_term_success"]))
        assert float(r["dense_success"]) == 10.0 and float(r["dense_failure"]) == 0.0
    md = (tmp_path / "out/windows.md").read_text()
    assert "| 0–20 | 0.50 (1/2) |" in md
    assert f"`bench/replay_rewards.py {tmp_path / 'gail'} --window 20 --output {tmp_path / 'out'}`" in md
    line = next(
        x for x in md.splitlines() if x.startswith("| gail | door-close-v3 | gail (hold 0.0, gp 0.0) | 2 of 2 |")
    )
    ok, late_fail = (float(v) for v in line.split("|")[-2].split(" / "))
    assert ok == pytest.approx(np.mean([float(r["reward_success"]) for r in rows]), abs=2e-3)  # equal counts
    assert late_fail == pytest.approx(float(rows[1]["reward_failure"]), abs=2e-3) and ok > late_fail


def test_rank2reward_adds_its_stored_base_to_alpha_times_the_logit(tmp_path, replay_rewards):
    base = np.linspace(-1, 0, 40).astype(np.float32)
    frames, success = write_run(tmp_path / "r2r", reward="rank2reward", base=base)
    assert replay_rewards.main([str(tmp_path / "r2r"), "--window", "40", "--output", str(tmp_path / "out")]) == 0
    (row,) = rows_of(tmp_path / "out/windows.csv")
    d = OnlineDiscriminator(16)
    d.load_state_dict(torch.load(tmp_path / "r2r/checkpoint.pt", weights_only=False)["disc"])
    logit = d.logit(frames)
    assert float(row["base_success"]) == pytest.approx(base[success].mean(), abs=1e-5)
    assert float(row["reward_success"]) == pytest.approx((base + 0.5 * logit)[success].mean(), abs=1e-4)
    assert float(row["reward_failure"]) == pytest.approx((base + 0.5 * logit)[~success].mean(), abs=1e-4)


def test_a_reward_without_d_reports_its_stored_base(tmp_path, replay_rewards):
    base = np.where(np.arange(40) >= 30, 1.0, 0.0).astype(np.float32)
    write_run(tmp_path / "sparse", reward="sparse", checkpoint=False, base=base)
    assert replay_rewards.main([str(tmp_path / "sparse"), "--window", "40", "--output", str(tmp_path / "o")]) == 0
    (row,) = rows_of(tmp_path / "o/windows.csv")
    assert float(row["reward_success"]) == pytest.approx(0.5) and float(row["reward_failure"]) == 0.0


def test_bad_folders_are_refused_before_any_scoring(tmp_path, replay_rewards, capsys):
    write_run(tmp_path / "ok")
    write_run(tmp_path / "nockpt", checkpoint=False)
    (tmp_path / "empty").mkdir()
    for bad, says in (("empty", "no config.yaml"), ("nockpt", "keeps no checkpoint.pt")):
        rc = replay_rewards.main([str(tmp_path / "ok"), str(tmp_path / bad), "--output", str(tmp_path / "out")])
        assert rc == 2 and says in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing written for the good folder either
    with pytest.raises(SystemExit):
        replay_rewards.main([str(tmp_path / "ok"), "--window", "0", "--output", str(tmp_path / "out")])
