"""bench/disc_occupancy.py: its rollouts are the policies it claims, and its table counts what it says."""

import numpy as np


def test_the_stalled_expert_stops_halfway_and_the_full_one_finishes(occupancy):
    frames, success = occupancy.rollout("door-close-v3", "expert", 5000, 150, "corner", 32)
    assert frames.shape == (150, 32, 32, 3) and success.any()
    first = int(np.argmax(success))
    stall, stall_success = occupancy.rollout("door-close-v3", "stall", 5000, 150, "corner", 32)
    assert not stall_success.any()
    np.testing.assert_array_equal(stall[: first // 2 - 1], frames[: first // 2 - 1])  # the same expert until then
    late = stall[first // 2 + 10 :].astype(int)  # then zero actions: it falls behind the finishing expert
    assert np.abs(frames[first // 2 + 10 :].astype(int) - late).mean() > 5.0


def test_the_table_counts_the_d_seeds_that_prefer_stopping_short(occupancy):
    base = {"task": "t-v3", "hold": 0.0, "grad_penalty": 0.0, "expert_clip_logit": 0.0, "expert_goal_logit": 0.0,
            "expert_logit_before_success": -1.0, "expert_logit_after_success": -2.0, "random_return_logit": -5.0,
            "random_return_gail": 1.0}  # fmt: skip
    rows = [
        {**base, "disc_seed": 0, "expert_return_logit": -3.0, "stall_return_logit": -1.0, "expert_return_gail": 2.0,
         "stall_return_gail": 3.0},
        {**base, "disc_seed": 1, "expert_return_logit": -1.0, "stall_return_logit": -2.0, "expert_return_gail": 4.0,
         "stall_return_gail": 3.0},
    ]  # fmt: skip
    line = occupancy.table(rows).splitlines()[2]
    assert line.startswith("| t-v3 | 0 | 0 | 2 | -2 / -2 / -5 | 3 / 3 / 1 |") and line.endswith("| 1 / 1 of 2 |")


def test_an_out_of_range_share_is_refused_before_any_rendering(occupancy, monkeypatch, capsys):
    import pytest

    monkeypatch.setattr(occupancy, "probe", lambda *a, **k: pytest.fail("the probe started"))
    with pytest.raises(SystemExit):
        occupancy.main(["--tasks", "door-close-v3", "--holds", "0,1.5"])
    assert "--expert-hold is a share of D's positives in [0, 1), got 1.5" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        occupancy.main(["--tasks", "door-close-v3", "--grad-penalties", "-1"])
    assert "--disc-grad-penalty must be a finite weight >= 0" in capsys.readouterr().err
