"""``vidreward train`` flags."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vidreward.pipeline.cli import _csv, subcommand


def _per_model(value: str, valid, convert):
    """argparse ``type`` for a per-model override, ``MODEL=VALUE,...`` -> {model: convert(VALUE)}, e.g.
    ``ranking=6000,hold_r=3000`` -> {"ranking": 6000, "hold_r": 3000}."""

    def parse(text: str) -> dict:
        out = {}
        for item in _csv(text):
            name, sep, v = item.partition("=")
            if not sep or not valid(v.strip()):
                raise argparse.ArgumentTypeError(f"expected MODEL={value}, got {item!r}")
            out[name.strip()] = convert(v.strip())
        return out

    return parse


_model_steps = _per_model("STEPS", str.isdigit, int)
_model_pairing = _per_model("PAIRING", bool, str)
_ensemble = _per_model("K", str.isdigit, int)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


_ema = _per_model("DECAY", _is_float, float)
_model_crop_scale = _per_model("SCALE", _is_float, float)
_future_goals = _per_model("P", _is_float, float)


@subcommand("train", "train reward models (ranking, discriminator, hold_r, hold_c) from frame shards")
def _train(p):
    from vidreward.models.base import PAIRINGS
    from vidreward.models.encoder import ENCODERS
    from vidreward.pipeline.train import DEFAULT_MODELS, TrainConfig

    d = TrainConfig.__dataclass_fields__
    p.add_argument("--shards", type=Path, required=True)
    p.add_argument("--output", type=Path, required=True, help="run folder")
    p.add_argument("--models", type=_csv, default=list(DEFAULT_MODELS))
    p.add_argument("--steps", type=int, default=d["steps"].default, help="optimiser steps per model")
    p.add_argument("--model-steps", type=_model_steps, default={}, metavar="MODEL=N,...",
                   help="per-model overrides of --steps, e.g. ranking=6000")  # fmt: skip
    p.add_argument("--ensemble", type=_ensemble, default={}, metavar="MODEL=K,...",
                   help="also train MODEL with seeds --seed+1 ... --seed+K-1 (folders MODEL-seedN) and serve the "
                        "mean of the K as MODEL-ens, e.g. hold_r=3")  # fmt: skip
    p.add_argument("--tta", type=_ensemble, default={}, metavar="MODEL=K,...",
                   help="also serve MODEL (its -ens mean where ensembled) averaged over the input and K-1 fixed views "
                        "drawn from its training zoom and shift, as MODEL[-ens]-tta (test-time augmentation; K times "
                        "the scoring cost), e.g. hold_r=8")  # fmt: skip
    p.add_argument("--ema", type=_ema, default={}, metavar="MODEL=DECAY,...",
                   help="serve MODEL's exponential moving average of weights (best.pt, chosen on its own validation "
                        "score; the raw weights' best in best-raw.pt), e.g. hold_r=0.999")  # fmt: skip
    p.add_argument("--batch-size", type=int, default=None, help="frames per batch (groups x frames-per-group)")
    p.add_argument("--frames-per-group", type=int, default=d["frames_per_group"].default)
    p.add_argument("--lr", type=float, default=d["lr"].default)
    p.add_argument("--device", default="cpu")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--val-every", type=int, default=d["val_every"].default)
    p.add_argument("--num-workers", type=int, default=d["num_workers"].default)
    p.add_argument("--resolution", type=int, default=d["resolution"].default)
    p.add_argument("--encoder", default=d["encoder"].default, choices=list(ENCODERS),
                   help="conv: from scratch; efficientnet_lite0: ImageNet weights from its PyPI wheel; resnet18|resnet50|"
                        "r3m, dinov2: weights from --pretrained-path. Pretrained trunks are frozen (features cached) unless --finetune")  # fmt: skip
    p.add_argument(
        "--pretrained-path",
        default=None,
        help="local weights: torchvision state_dict (resnet*), R3M model.pt, DINOv2 *_pretrain.pth",
    )
    p.add_argument("--finetune", action="store_true", help="train the pretrained trunk too (no feature cache)")
    p.add_argument("--no-augment", action="store_true")
    p.add_argument("--rotate", type=float, default=d["rotate"].default, metavar="DEG",
                   help="training augmentation: rotate each frame in the image plane by up to DEG degrees (0: off; "
                        "180: any orientation)")  # fmt: skip
    p.add_argument("--hflip", type=float, default=d["hflip"].default, metavar="P",
                   help="training augmentation: mirror each image left-right with probability P (0: off); a frame "
                        "and its goal are mirrored independently, so features cannot keep which way things move on screen")  # fmt: skip
    p.add_argument("--shared-draw", nargs="?", type=_csv, const=True, default=False, metavar="MODELS",
                   help="training augmentation: one crop/shift/colour draw per partner pair of clips (their frames, goals "
                        "and start frames), so a frame and its goal stay pixel-aligned as in RL (always on with --pairing "
                        "spatial); alone for every goal-conditioned model, or for the models named, e.g. hold_r")  # fmt: skip
    p.add_argument("--cross-view-prob", type=float, default=0.5,
                   help="share of groups whose goal and TCN positives come from another view of the episode")  # fmt: skip
    p.add_argument("--pairing", default=d["pairing"].default, choices=list(PAIRINGS),
                   help="how goal-conditioned heads see a frame and its goal: concat [f(s), f(g), f(s)f(g)] (default) or "
                        "relational [f(s)-f(g), |f(s)-f(g)|] (the head never sees either alone) or early (frame and goal stacked as "
                        "one 6-channel image into the conv encoder; HOLD-C keeps its per-frame encoder) or spatial (their "
                        "feature maps compared location by location)")  # fmt: skip
    p.add_argument("--model-pairing", type=_model_pairing, default={}, metavar="MODEL=PAIRING,...",
                   help=f"per-model overrides of --pairing ({'|'.join(PAIRINGS)}), e.g. hold_r=early_concat")  # fmt: skip
    p.add_argument("--model-crop-scale", type=_model_crop_scale, default={}, metavar="MODEL=SCALE,...",
                   help="per-model smallest side fraction of the training augmentation's random resized crop (default "
                        "0.8 for every model; 1 keeps the shift and colour jitter and drops the zoom), e.g. ranking=1")  # fmt: skip
    p.add_argument("--future-goals", type=_future_goals, default={}, metavar="MODEL=P,...",
                   help="per-model probability that a training group's goal is a frame inside its clip rather than the "
                        "last (HOLD Eq. 2's future goals; the clip is cut there), e.g. ranking=0.5; default none")  # fmt: skip
    p.add_argument("--alpha", type=float, default=d["alpha"].default, help="Rank2Reward Eq. 5 weight")
    p.add_argument("--holdout-labels", type=_csv, default=[], help="labels/tasks excluded from training")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads per process (default: cores / jobs)")
    p.add_argument("--jobs", type=int, default=d["jobs"].default,
                   help="models trained at once, one process each (default 1: one after another)")  # fmt: skip
    p.add_argument("--precision", default=d["precision"].default, choices=["fp32", "bf16", "auto"],
                   help="forward pass in bfloat16 autocast (bf16), fp32, or auto: bf16 where the CPU (avx512_bf16, "
                        "amx_bf16) or GPU computes it natively; weights, optimiser and validation stay fp32")  # fmt: skip
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", help="continue from last.pt")
    g.add_argument("--force", action="store_true", help="overwrite an existing run")

    def run(a):
        from vidreward.pipeline.cli import UserError
        from vidreward.pipeline.train import TrainingDiverged, run_train

        groups = 16
        if a.batch_size is not None:
            if a.batch_size % (2 * a.frames_per_group):
                raise UserError(f"--batch-size must be a multiple of 2 x --frames-per-group ({2 * a.frames_per_group})")
            groups = a.batch_size // a.frames_per_group
        if not (a.shards / "manifest.parquet").exists():
            raise UserError(f"no manifest.parquet in {a.shards} (run `vidreward shards` first)")
        cfg = TrainConfig(
            shards=a.shards, output=a.output, models=a.models, steps=a.steps, model_steps=a.model_steps, ensemble=a.ensemble, tta=a.tta, ema=a.ema, groups=groups,
            frames_per_group=a.frames_per_group, lr=a.lr, device=a.device, seed=a.seed, val_every=a.val_every,
            num_workers=a.num_workers, resolution=a.resolution, encoder=a.encoder, pretrained_path=a.pretrained_path,
            finetune=a.finetune,
            augment=not a.no_augment, rotate=a.rotate, hflip=a.hflip, shared_draw=a.shared_draw,
            cross_view_prob=a.cross_view_prob, pairing=a.pairing,
            model_pairing=a.model_pairing, model_crop_scale=a.model_crop_scale, future_goals=a.future_goals,
            alpha=a.alpha,
            holdout_labels=a.holdout_labels, resume=a.resume,
            force=a.force, threads=a.threads, jobs=a.jobs, precision=a.precision,
        )  # fmt: skip
        try:
            results = run_train(cfg)
        except TrainingDiverged as err:
            print(f"vidreward train: error: {err}", file=sys.stderr)
            sys.exit(1)
        for r in results:
            print(
                f"train: {r['model']}: {r['step']} steps, best validation {r['best']:.4f} -> {cfg.output / r['model']}"
            )

    return run
