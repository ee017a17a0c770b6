"""``vidreward rl`` and ``vidreward rl-compare`` flags."""

from __future__ import annotations

from pathlib import Path

from vidreward.pipeline.cli import _csv, subcommand


@subcommand("rl", "learn a Meta-World policy with a frozen video reward (SAC from state or DrQ-v2 from pixels)")
def _rl(p):
    from vidreward.rl_finetune.loop import RLConfig
    from vidreward.rl_finetune.rewards import REWARDS

    d = RLConfig.__dataclass_fields__
    p.add_argument("--task", required=True)
    p.add_argument("--reward", required=True, choices=REWARDS)
    p.add_argument("--reward-run", type=Path, default=Path("runs/default"))
    p.add_argument("--expert-shards", type=lambda s: [Path(x) for x in _csv(s)],
                   default=[Path("data/shards"), Path("data/shards-eval")], help="comma-separated shard dirs")  # fmt: skip
    p.add_argument("--goal-image", type=Path, default=None)
    p.add_argument("--agent", default="sac", choices=["sac", "drqv2"])
    p.add_argument("--output", type=Path, required=True)
    for name in ("steps", "seed", "num_envs", "horizon", "size", "render_size", "batch_size", "seed_steps", "n_step",
                 "disc_every", "disc_resolution", "eval_every", "eval_episodes", "log_every", "threads"):  # fmt: skip
        p.add_argument("--" + name.replace("_", "-"), type=int, default=d[name].default)
    for name in ("utd", "gamma", "alpha"):
        p.add_argument("--" + name, type=float, default=d[name].default)
    p.add_argument("--camera", default="corner")
    p.add_argument("--plus-sparse", action="store_true")
    p.add_argument("--always-render", action="store_true",
                   help="render every training step even where the reward and agent use no pixels (speed comparisons)")
    p.add_argument("--no-eval-learned-return", dest="eval_learned_return", action="store_false",
                   help="render only the last evaluation (the others report success and env return; faster)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--export-lerobot", type=Path, default=None)
    p.add_argument("--resume", action="store_true")

    def run(a):
        from vidreward.rl_finetune.loop import run_rl
        from vidreward.rl_finetune.rewards import MODEL_REWARDS

        kw = {k: getattr(a, k) for k in d if hasattr(a, k)}
        if a.reward not in MODEL_REWARDS:
            kw["reward_run"] = None
        if a.reward in ("sparse", "oracle"):
            kw["expert_shards"] = None
        cfg = RLConfig(**kw)
        summary = run_rl(cfg)
        print(f"rl: {cfg.task} {cfg.reward}: {summary['step']} steps, final success {summary['final_success_rate']:.2f}"
              f" -> {cfg.output}")  # fmt: skip

    return run


@subcommand("rl-compare", "plot success-rate learning curves of several `vidreward rl` outputs")
def _compare(p):
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--output", type=Path, required=True, help="PNG file")

    def run(a):
        from vidreward.rl_finetune.outputs import compare_plot

        curves = compare_plot(a.runs, a.output)
        print(f"rl-compare: {len(curves)} curves -> {a.output}")

    return run
