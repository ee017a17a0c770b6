"""``vidreward eval`` flags."""

from __future__ import annotations

from pathlib import Path

from vidreward.pipeline.cli import _csv, subcommand


@subcommand("eval", "evaluate reward models: true-goal vs counterfactual-goal curves, metrics, Rerun, report")
def _eval(p):
    from vidreward.eval.baselines import BASELINES

    p.add_argument("--run", type=Path, required=True, help="a `vidreward train` run folder")
    p.add_argument("--shards", type=Path, required=True, help="frame shards to evaluate on")
    p.add_argument("--output", type=Path, required=True)
    p.add_argument("--split", default="val", choices=["val", "test", "all"])
    p.add_argument("--models", type=_csv, default=None, help="model folders of the run (default: all)")
    p.add_argument(
        "--baselines",
        type=_csv,
        default=None,
        help=f"references trained on nothing of ours, scored like the models (default: all: {', '.join(BASELINES)})",
    )
    p.add_argument("--clips", type=int, default=None, help="evaluate at most N clips")
    p.add_argument("--counterfactuals", type=int, default=3, help="K goals of each kind per clip")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--holdout-labels", type=_csv, default=[], help="evaluate only these labels/tasks")
    p.add_argument("--device", default="cpu")
    p.add_argument("--rrd-clips", type=int, default=8)

    def run(a):
        import json

        from vidreward.eval.evaluate import EvalConfig, evaluate
        from vidreward.eval.report import write_outputs
        from vidreward.pipeline.cli import _check_writable

        cfg = EvalConfig(run=a.run, shards=a.shards, output=a.output, split=a.split, models=a.models,
                         **({} if a.baselines is None else {"baselines": a.baselines}), clips=a.clips, counterfactuals=a.counterfactuals, seed=a.seed,
                         holdout_labels=a.holdout_labels, device=a.device, rrd_clips=a.rrd_clips)  # fmt: skip
        _check_writable(cfg.output)
        result = evaluate(cfg)
        write_outputs(cfg.output, result, cfg.rrd_clips, cfg.plot_clips)
        fmt = lambda v: "  n/a" if v is None else f"{v:.3f}"
        for name, m in result["metrics"]["models"].items():
            print(
                f"eval: {name:15s} voc {fmt(m['voc'])}  voc_other_goal {fmt(m['voc_other_goal'])}  cf_auroc "
                f"{fmt(m['cf_auroc'])}  same-task {fmt(m['cf_auroc_same_label'])}  misorder {fmt(m['misorder_rate'])}"
                + (f"  progress {fmt(m['progress_corr'])}" if m.get("progress_corr") is not None else "")
            )
        for note in result["metrics"]["notes"]:
            print(f"eval: note: {note}")
        print(f"eval: {json.dumps(str(cfg.output / 'report.md'))[1:-1]}, rerun {cfg.output / 'reward_curves.rrd'}")

    return run
