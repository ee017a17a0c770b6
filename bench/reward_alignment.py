"""Does a video reward agree with the task's own dense reward on the states an RL policy visits?

Offline eval scores the models on expert clips; RL asks them about whatever the policy does. This script takes
RL runs' replay buffers (``replay.npz`` of runs that rendered their frames), scores every stored frame with each
frozen reward exactly as the RL stage would (same goal frame from the expert shards, same reward forms; the
D term of Rank2Reward is left out: it changes during a run) and reports, per run and reward, the Spearman
correlation with Meta-World's dense reward of the same transitions, pooled over the run and averaged within
episodes (does the reward rise when the task's reward rises during one episode?), the same within-episode
correlation with the hand's displacement from its start position (a progress shortcut), the within-episode
correlation with the dense reward on failing transitions only, over all episodes and over the run's first quarter of
episodes (what the reward pays for before the policy finds the goal, when it decides exploration), the AUROC of the reward
for transitions in a success state against the others (where the buffer holds both), and the share of transitions
not in a success state that the reward rates at least as high as the expert's own final frames (the median reward of
the last two frames of the task's expert clips, each scored with its clip's first frame as ``s_0``): states a
policy can sit in for the reward of the goal without doing the task.

The policy that collected a buffer was trained on one of these rewards, so on its own buffer a reward is
judged on states it led the policy to; a buffer collected under another reward (``gail``'s, say) is the less
selected test. Both are reported, with the reward each buffer was collected under.

    MUJOCO_GL=egl .venv/bin/python bench/reward_alignment.py \
        bench/results/rl-work/rl/faucet-close-v3/*/seed0 --output docs/results/rl-alignment

writes ``OUT/alignment.csv`` and ``OUT/alignment.md`` (with the reward run whose models scored each row;
``--reward-run`` scores the same buffers with another run's models) and ``OUT/episodes.csv`` (each reward's
per-episode mean and last value beside the dense return). A reward ``FORM:FOLDER`` (``hold_r:hold_r-ens-tta``)
scores FORM with the run's model in FOLDER, as ``vidreward rl --reward-model FOLDER`` would.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np
import yaml
from scipy.stats import rankdata, spearmanr

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from vidreward.rl_finetune.rewards import BASELINE_REWARDS, RewardFunction, RewardSpec, frozen_reward  # noqa: E402

REWARDS = ("hold_r", "hold_c", "ranking", "pixel", "random_encoder")


def score(fn: RewardFunction, frames: np.ndarray, episode: np.ndarray, resets: dict, batch: int = 256) -> np.ndarray:
    """``fn.base`` of every frame, a batch at a time; each frame's episode reset frame is its ``start`` (s_0)."""
    out = []
    for i in range(0, len(frames), batch):
        f, none = frames[i : i + batch], np.zeros(len(frames[i : i + batch]), np.float32)
        start = np.stack([resets[int(e)] for e in episode[i : i + batch]])
        out.append(fn.base(f, none, none > 0, start=start))
    return np.concatenate(out)


def within_episode(x: np.ndarray, y: np.ndarray, episode: np.ndarray) -> float:
    """Mean over episodes of the Spearman correlation of ``x`` and ``y`` across that episode's steps (episodes where
    either is constant are skipped)."""
    rs = []
    for e in np.unique(episode):
        m = episode == e
        if np.ptp(x[m]) > 0 and np.ptp(y[m]) > 0:
            rs.append(spearmanr(x[m], y[m]).statistic)
    return float(np.mean(rs)) if rs else float("nan")


def load_run(run: Path, rewards: list[str], reward_run: Path | None, expert_shards: list[Path] | None) -> tuple:
    """(config, replay arrays, {reward: score of every stored frame}) for one RL run folder; ``config["goal_level"]``
    holds each reward's median score of the expert clips' last two frames."""
    from vidreward.rl_finetune.expert import expert_clips

    cfg = yaml.safe_load((run / "config.yaml").read_text())
    data = dict(np.load(run / "replay.npz"))
    frames, episode = data["next_frame"], data["episode"]
    if frames.ndim != 4 or frames.shape[1] == 0:
        raise ValueError(f"{run}/replay.npz holds no frames (a run whose reward needs no pixels renders none)")
    resets = dict(zip(data["reset_ids"].tolist(), data["reset_frames"]))
    reward_run = reward_run or REPO / (cfg.get("reward_run") or "runs/default")
    shards = expert_shards or [REPO / p for p in cfg["expert_shards"]]
    clips, g = expert_clips(shards, cfg["task"], cfg["camera"], cfg["size"])
    ends = np.concatenate([c[-2:] for c in clips])
    ends_episode = np.repeat(np.arange(len(clips)), [len(c[-2:]) for c in clips])
    starts = dict(enumerate(c[0] for c in clips))
    scores, goal_level = {}, {}
    for n in rewards:
        form, folder = parse_reward(n)
        fn = frozen_reward(RewardSpec(form), clips[g][-1], cfg["size"], reward_run, model_folder=folder)
        scores[n] = score(fn, frames, episode, resets)
        goal_level[n] = float(np.median(score(fn, ends, ends_episode, starts)))
    cfg["goal_level"] = goal_level
    model_run = Path(reward_run).resolve()
    cfg["scored_by"] = model_run.relative_to(REPO) if model_run.is_relative_to(REPO) else model_run
    return cfg, data, scores


def parse_reward(name: str) -> tuple[str, str | None]:
    """``FORM[:FOLDER]`` → (FORM, FOLDER or None); FORM one of ``REWARDS``, FOLDER only for the model rewards."""
    form, sep, folder = name.partition(":")
    if form not in REWARDS:
        raise ValueError(f"--rewards: {form!r} is not one of {', '.join(REWARDS)}")
    if folder and form in BASELINE_REWARDS:
        raise ValueError(f"--rewards: {name!r}: {form} is an untrained baseline; it reads no model folder")
    if sep and not folder:
        raise ValueError(f"--rewards: {name!r} names no model folder after ':'")
    return form, folder or None


def first_episodes(episode: np.ndarray, fraction: float = 0.25) -> np.ndarray:
    """Per transition: whether its episode is among the first ``fraction`` of the run's episodes (ids count up in
    collection order; at least one episode)."""
    ids = np.unique(episode)
    return np.isin(episode, ids[: max(1, int(len(ids) * fraction))])


def hand_displacement(data: dict) -> np.ndarray:
    """Per transition: how far the hand (``next_state[:3]``) is from where it was at its episode's first step
    (``state[:3]`` of its earliest stored step), in metres. Expert clips all start from one hand pose, so a reward can
    learn "the arm has moved far" as progress; a reward that tracks this on off-expert states has learned that
    shortcut."""
    episode, t = data["episode"], data["t"]
    order = np.lexsort((t, episode))
    heads = order[np.r_[True, episode[order][1:] != episode[order][:-1]]]  # each episode's earliest step
    first = {int(episode[i]): data["state"][i, :3] for i in heads}
    start = np.stack([first[int(e)] for e in episode])
    return np.linalg.norm(data["next_state"][:, :3] - start, axis=1)


def success_auroc(x: np.ndarray, success: np.ndarray) -> float:
    """P(reward of a success transition > reward of a failure one), ties half; NaN without both kinds."""
    pos, n = int(success.sum()), len(success)
    if pos == 0 or pos == n:
        return float("nan")
    ranks = rankdata(x)
    return float((ranks[success].sum() - pos * (pos + 1) / 2) / (pos * (n - pos)))


def collected_under(cfg: dict) -> str:
    """The reward a buffer was collected under; for ``perturbed_rollouts.py`` folders with their noise levels, e.g.
    ``perturbed_expert(drift)``, so two such buffers of one task stay apart in a table."""
    return f"{cfg['reward']}({','.join(cfg['noise'])})" if "noise" in cfg else cfg["reward"]


def rated_at_goal(x: np.ndarray, success: np.ndarray, level: float) -> float:
    """Share of the transitions not in a success state whose reward is at least ``level``; NaN without any."""
    fail = ~success
    return float((x[fail] >= level).mean()) if fail.any() else float("nan")


def episode_rows(cfg: dict, data: dict, scores: dict) -> list[dict]:
    """Per episode and reward: the reward's mean and last value beside the episode's dense return and success, so a
    reader can ask whether a reward ranks whole episodes the way the task does (expert above aimless, say)."""
    rows, episode = [], data["episode"]
    for e in np.unique(episode):
        m = episode == e
        last = np.flatnonzero(m)[np.argmax(data["t"][m])]
        for name, r in scores.items():
            rows.append({"task": cfg["task"], "collected_under": collected_under(cfg), "seed": cfg["seed"], "episode": int(e),
                         "reward": name, "mean": round(float(r[m].mean()), 5), "last": round(float(r[last]), 5),
                         "dense_return": round(float(data["env_reward"][m].sum()), 2),
                         "success": int(data["success"][m].any())})  # fmt: skip
    return rows


def analyse(
    run: Path,
    rewards: list[str],
    reward_run: Path | None,
    expert_shards: list[Path] | None,
    episodes: list[dict] | None = None,
) -> list[dict]:
    """One row per reward for ``run``; ``episodes``, when given, is extended with ``episode_rows``."""
    cfg, data, scores = load_run(run, rewards, reward_run, expert_shards)
    env_r, episode, success = data["env_reward"], data["episode"], data["success"].astype(bool)
    disp = hand_displacement(data)
    fail = ~success
    early = fail & first_episodes(episode)
    if episodes is not None:
        episodes += episode_rows(cfg, data, scores)
    rows = []
    for name, r in scores.items():
        model_run = "-" if parse_reward(name)[0] in BASELINE_REWARDS else str(cfg["scored_by"])
        rows.append({"task": cfg["task"], "collected_under": collected_under(cfg), "seed": cfg["seed"], "reward": name,
                     "model_run": model_run,
                     "transitions": len(r), "success_frac": round(float(success.mean()), 4),
                     "spearman_pooled": round(float(spearmanr(r, env_r).statistic), 3),
                     "spearman_within_episode": round(within_episode(r, env_r, episode), 3),
                     "displacement_within_episode": round(within_episode(r, disp, episode), 3),
                     "failures_within_episode": round(within_episode(r[fail], env_r[fail], episode[fail]), 3),
                     "failures_first_quarter": round(within_episode(r[early], env_r[early], episode[early]), 3),
                     "success_auroc": round(success_auroc(r, success), 3),
                     "goal_level": round(cfg["goal_level"][name], 4),
                     "failures_rated_at_goal": round(rated_at_goal(r, success, cfg["goal_level"][name]), 4)})  # fmt: skip
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="RL run folders holding config.yaml and replay.npz")
    ap.add_argument("--rewards", default=",".join(REWARDS),
                    help="frozen rewards to score the frames with; FORM:FOLDER reads the run's model in FOLDER")  # fmt: skip
    ap.add_argument(
        "--reward-run", type=Path, default=None, help="default: each run's own --reward-run, else runs/default"
    )
    ap.add_argument("--expert-shards", default=None, help="comma-separated; default: each run's own")
    ap.add_argument("--output", type=Path, required=True)
    a = ap.parse_args()
    for name in a.rewards.split(","):
        try:
            parse_reward(name)
        except ValueError as e:
            ap.error(str(e))
    shards = [Path(p) for p in a.expert_shards.split(",")] if a.expert_shards else None
    rows, episodes = [], []
    for run in a.runs:
        try:
            rows += analyse(run, a.rewards.split(","), a.reward_run, shards, episodes)
        except (ValueError, FileNotFoundError, KeyError) as e:
            print(f"skipping {run}: {e}", file=sys.stderr)
    if not rows:
        sys.exit("no run could be analysed")
    a.output.mkdir(parents=True, exist_ok=True)
    for name, table in (("alignment.csv", rows), ("episodes.csv", episodes)):
        with (a.output / name).open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(table[0]))
            w.writeheader()
            w.writerows(table)
    head = (
        "| task | buffer collected under | seed | reward scored | model run | transitions | success frac | "
        "Spearman vs dense, pooled | within episodes | vs hand displacement, within episodes | within episodes, "
        "failing states | the same, first quarter of episodes | success AUROC | failures rated at least the expert's "
        "final frames |"
    )
    lines = [head, "|" + "---|" * 14]
    lines += [f"| {r['task']} | {r['collected_under']} | {r['seed']} | {r['reward']} | {r['model_run']} | {r['transitions']} | "
              f"{r['success_frac']} | {r['spearman_pooled']:.2f} | {r['spearman_within_episode']:.2f} | "
              f"{r['displacement_within_episode']:.2f} | {r['failures_within_episode']:.2f} | "
              f"{r['failures_first_quarter']:.2f} | {r['success_auroc']:.2f} | {r['failures_rated_at_goal']:.3f} |"
              for r in rows]  # fmt: skip
    (a.output / "alignment.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
