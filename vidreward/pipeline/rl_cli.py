"""``vidreward rl`` and ``vidreward rl-compare`` flags."""

from __future__ import annotations

from pathlib import Path

from vidreward.pipeline.cli import _csv, subcommand


@subcommand("rl", "learn a Meta-World policy with a frozen video reward (SAC from state or DrQ-v2 from pixels)")
def _rl(p):
    from vidreward.rl_finetune.loop import RLConfig
    from vidreward.rl_finetune.rewards import REWARDS

    d = RLConfig.__dataclass_fields__
    p.add_argument("--task", required=True, help="Meta-World v3 task, e.g. drawer-open-v3")
    p.add_argument("--reward", required=True, choices=REWARDS,
                   help="sparse/oracle: the env's success / dense reward; ranking, rank2reward (Eq. 5 with an online "
                        "expert-vs-policy D), hold_r, hold_c: a trained model; gail/airl/vice: an online D alone; pixel: "
                        "negative pixel distance to the goal; constant: -1/3 every step (the distance rewards' initial "
                        "level, a control for their offset; with --plus-sparse)")  # fmt: skip
    p.add_argument("--reward-run", type=Path, default=Path("runs/default"), help="a `vidreward train` run folder")
    p.add_argument("--reward-model", default=None, metavar="FOLDER",
                   help="the model folder of --reward-run the reward reads (default: ranking for ranking/rank2reward, "
                        "hold_r, hold_c), e.g. hold_r-ens for a `train --ensemble hold_r=3` mean")  # fmt: skip
    p.add_argument("--expert-shards", type=lambda s: [Path(x) for x in _csv(s)],
                   default=[Path("data/shards"), Path("data/shards-eval")],
                   help="comma-separated shard dirs holding expert clips of the task (goal frames, D's positives)")  # fmt: skip
    p.add_argument("--goal-image", type=Path, default=None, help="an image file: the goal instead of the experts'")
    p.add_argument("--agent", default="sac", choices=["sac", "drqv2"], help="sac: from state; drqv2: from pixels")
    p.add_argument("--output", type=Path, required=True, help="run folder (eval.csv, train.csv, checkpoint.pt, ...)")
    helps = {
        "steps": "env steps in total, over all envs", "num_envs": "parallel env processes",
        "horizon": "steps per episode", "size": "frame size the agent and rewards see",
        "render_size": "rendered at this size, then resized and JPEG'd like the shards",
        "batch_size": "SAC batch", "seed_steps": "uniform random actions before learning starts",
        "n_step": "n-step returns (drqv2: 3 unless given)", "disc_every": "env steps between online D updates",
        "disc_resolution": "the online D sees frames downsampled to this size",
        "eval_every": "env steps between evaluations", "eval_episodes": "deterministic episodes per evaluation",
        "log_every": "env steps between train.csv rows", "threads": "torch threads in the learner",
        "utd": "gradient updates per env step", "alpha": "Rank2Reward Eq. 5 weight of the D term",
        "init_temperature": "SAC: the entropy temperature before it is tuned",
        "noise_beta": "SAC: exploration noise with spectrum 1/f^beta, drawn per episode (0 white, 1 pink)",
        "disc_grad_penalty": "WGAN-GP weight on the online D (DAC's regulariser; 0: none)",
        "expert_hold": "share of the online D's positives drawn from the expert clips' goal states (the expert "
                       "resting at its goal after the clip ends)",
    }  # fmt: skip
    for name in (
        "steps",
        "seed",
        "num_envs",
        "horizon",
        "size",
        "render_size",
        "batch_size",
        "seed_steps",
        "n_step",
        "disc_every",
        "disc_resolution",
        "eval_every",
        "eval_episodes",
        "log_every",
        "threads",
        "utd",
        "gamma",
        "alpha",
        "init_temperature",
        "noise_beta",
        "disc_grad_penalty",
        "expert_hold",
    ):  # int or float, as the field's default
        p.add_argument("--" + name.replace("_", "-"), type=type(d[name].default), default=d[name].default,
                       help=f"{helps.get(name, '')} (default {d[name].default})".lstrip())  # fmt: skip
    p.add_argument("--camera", default="corner", help="the camera the agent and reward see")
    p.add_argument(
        "--critic-layer-norm",
        action="store_true",
        help="SAC: a LayerNorm in each hidden layer of the critics (RLPD's stabiliser)",
    )
    p.add_argument(
        "--plus-sparse",
        action="store_true",
        help="add the sparse success reward to a learned reward, frozen or online-D (HOLD's setting)",
    )
    p.add_argument(
        "--always-render",
        action="store_true",
        help="render every training step even where the reward and agent use no pixels (speed comparisons)",
    )
    p.add_argument(
        "--deferred-scoring",
        action="store_true",
        help="score training frames with the frozen reward a batch per episode (when first sampled, else at the "
        "episode's end) instead of one frame per env every step: faster, the same rewards to float rounding",
    )
    p.add_argument(
        "--no-eval-learned-return",
        dest="eval_learned_return",
        action="store_false",
        help="render only the last evaluation (the others report success and env return; faster)",
    )
    p.add_argument("--device", default="cpu", help="cpu or cuda[:k] (learner and reward models)")
    p.add_argument(
        "--export-lerobot",
        type=Path,
        default=None,
        help="write the last evaluation's episodes as a LeRobot dataset here (a new folder)",
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --output from its checkpoint")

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
