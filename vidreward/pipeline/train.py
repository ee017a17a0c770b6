"""``vidreward train``: one training loop for every registered reward model.

The model owns its loss (``forward(batch) -> (loss, metrics)``) and its reward; this loop owns the
optimiser, validation, logging, checkpoints and distribution (DDP under ``torchrun``: gloo on CPU, NCCL
on GPU). A run folder per model::

    RUN/<model>/config.yaml      resolved train + model config, git commit, manifest fingerprint
    RUN/<model>/metrics.csv      step, train/loss, the model's own metrics, val/voc or val/auroc
    RUN/<model>/best.pt last.pt  checkpoints (model, optimiser, step, best score)
    RUN/<model>/best-raw.pt      with ``--ema``: best.pt serves the weights' moving average, this the raw weights
    RUN/rank2reward/spec.yaml    when ranking and discriminator are both trained: Eq. 5 with alpha
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing as mp
import os
import re
import subprocess
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch
import yaml
from torch.utils.data import DataLoader
from tqdm import tqdm

from vidreward.csvlog import CSVLog
from vidreward.datasets.sampler import ClipCache, ClipGroupSampler
from vidreward.datasets.shards import FrameShards, clip_classes, clip_sources, clip_views, same_view_first
from vidreward.eval.metrics import mean_voc, paired_cf_auroc
from vidreward.models import MODEL_VARIANTS, REWARD_MODELS, FrozenReward, ModelConfig, build_model
from vidreward.models.base import PAIRINGS
from vidreward.models.encoder import EncoderConfig, is_frozen
from vidreward.models.feature_cache import attach_feature_cache
from vidreward.nn import WeightEMA

log = logging.getLogger(__name__)
DEFAULT_MODELS = ("ranking", "discriminator", "hold_r", "hold_c")


PRECISIONS = ("fp32", "bf16", "auto")


def native_bf16(device: str) -> bool:
    """Whether ``device`` computes bfloat16 natively (else bf16 autocast is emulated, and slower than fp32)."""
    if device.startswith("cuda"):
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:  # not Linux: no way to tell, stay fp32
        return False
    return bool(re.search(r"\b(avx512_bf16|amx_bf16)\b", flags))


class TrainingDiverged(RuntimeError):
    """A non-finite loss; the last good checkpoint is kept."""


@dataclass
class TrainConfig:
    shards: Path  # frame shards from `vidreward shards`
    output: Path  # run folder; one sub-folder per model
    models: list[str] = field(default_factory=lambda: list(DEFAULT_MODELS))
    steps: int = 1500  # optimiser steps per model
    model_steps: dict[str, int] = field(default_factory=dict)  # per-model overrides of steps, e.g. {"ranking": 6000}
    ensemble: dict[str, int] = field(default_factory=dict)  # {"hold_r": 3}: also train that model with seeds seed+1,
    # seed+2 (folders hold_r-seed1, ...) and serve their mean as hold_r-ens (a spec.yaml; EnsembleReward)
    tta: dict[str, int] = field(default_factory=dict)  # {"hold_r": 8}: also serve that model (its -ens mean where
    # ensembled) averaged over the input and 7 fixed views drawn from its training zoom and shift, as hold_r-ens-tta
    # (a spec.yaml; vidreward.models.tta.AugmentedReward)
    ema: dict[str, float] = field(default_factory=dict)  # {"hold_r": 0.999}: serve (best.pt) that model's
    # exponential moving average of weights (vidreward.nn.WeightEMA), chosen on its own validation score; the raw
    # weights' best goes to best-raw.pt, both scores to metrics.csv
    groups: int = 16  # clips per batch (partner pairs); frames per batch = groups * frames_per_group
    frames_per_group: int = 8
    lr: float = 3e-4
    weight_decay: float = 1e-5
    device: str = "cpu"  # cpu | cuda
    seed: int = 0
    val_every: int = 250  # steps between validations (best.pt chosen by the model's val metric)
    val_clips: int = 64  # validation clips scored per validation
    num_workers: int = 1  # DataLoader worker processes
    resolution: int = 64
    encoder: str = "conv"  # conv | efficientnet_lite0 | resnet18 | resnet50 | r3m | dinov2 (vidreward.models.encoder)
    pretrained_path: str | None = None  # local weights for resnet* / r3m / dinov2 (efficientnet_lite0: from its wheel)
    finetune: bool = False  # train a pretrained trunk too; default frozen, its features cached beside the shards
    augment: bool = True
    rotate: float = 0.0  # max in-plane rotation (degrees) of the training augmentation; 0: none
    hflip: float = 0.0  # probability of a left-right mirror per training image; 0: none
    shared_draw: bool | list[str] = False  # one augmentation draw per partner pair of clips (frames, goals, start
    # frames): True for every goal-conditioned model, or a list of the models that train with it (e.g. ["hold_r"])
    cross_view_prob: float = 0.5  # multi-view data: groups with a goal and TCN positives from another view
    # goal-conditioned heads: concat | relational | early (vidreward.models.base.RewardModel.pair);
    # relational wins on the unseen camera and the egocentric view but fails two behaviour tests (docs/BENCHMARKS.md)
    pairing: str = "concat"
    model_pairing: dict[str, str] = field(default_factory=dict)  # per-model pairing, e.g. {"hold_r": "early_concat"}
    model_crop_scale: dict[str, float] = field(default_factory=dict)  # per-model random resized crop's smallest
    # side fraction (the encoder's default 0.8 elsewhere), e.g. {"ranking": 1.0}: shift and colour jitter only
    future_goals: dict[str, float] = field(default_factory=dict)  # per-model probability that a group's goal is a
    # frame inside its clip, not the last (HOLD Eq. 2's future goals; the sampler's future_goal_prob), e.g. {"ranking": 0.5}
    alpha: float = 0.5  # Rank2Reward Eq. 5 weight of the discriminator term
    holdout_labels: list[str] = field(default_factory=list)  # labels/tasks excluded from training
    val_fraction: float = 0.15  # carved from train (by clip) when the manifest has no validation split
    resume: bool = False
    force: bool = False
    threads: int | None = None  # torch CPU threads per process (default: all cores / world size / jobs)
    jobs: int = 1  # models trained at once, one process each (pays where cores outnumber one process's good threads)
    precision: str = "fp32"  # fp32 | bf16 (the image encoder's training forward in bfloat16 autocast; weights, heads,
    # losses, optimiser and validation stay fp32) |
    # auto (bf16 where the device computes it natively: a CPU with avx512_bf16 or amx_bf16, a bf16 GPU)

    def __post_init__(self) -> None:
        self.shards, self.output = Path(self.shards), Path(self.output)
        known = [*REWARD_MODELS, *MODEL_VARIANTS]
        bad = [m for m in self.models if m not in known]
        if bad:
            raise ValueError(f"unknown model(s) {', '.join(bad)}; choose from {', '.join(known)}")
        if self.steps < 1:
            raise ValueError(f"--steps must be positive, got {self.steps}")
        for flag, per_model in (("--model-steps", self.model_steps), ("--model-pairing", self.model_pairing),
                                ("--model-crop-scale", self.model_crop_scale), ("--ema", self.ema),
                                ("--future-goals", self.future_goals)):  # fmt: skip
            odd = [m for m in per_model if m not in known]
            if odd:
                raise ValueError(f"{flag} names {', '.join(odd)}; choose from {', '.join(known)}")
        for flag, counts, what in (("--ensemble", self.ensemble, "members"),
                                   ("--tta", self.tta, "draws (the input and a view)")):  # fmt: skip
            odd = [m for m in counts if m not in self.models]
            if odd:
                raise ValueError(
                    f"{flag} names {', '.join(odd)}, not trained in this run (--models {','.join(self.models)})"
                )
            if any(k < 2 for k in counts.values()):
                raise ValueError(f"{flag} needs at least 2 {what} per model, got {counts}")
        bad = [f"{m}={d}" for m, d in self.ema.items() if not 0.0 < d < 1.0]
        if bad:
            raise ValueError(f"--ema decays must be in (0, 1), got {', '.join(bad)}")
        bad = [f"{m}={p}" for m, p in self.future_goals.items() if not 0.0 <= p <= 1.0]
        if bad:
            raise ValueError(f"--future-goals probabilities must be in [0, 1], got {', '.join(bad)}")
        bad = [f"{m}={c}" for m, c in self.model_crop_scale.items() if not 0.0 < c <= 1.0]
        if bad:
            raise ValueError(f"--model-crop-scale must be in (0, 1], got {', '.join(bad)}")
        if any(n < 1 for n in self.model_steps.values()):
            raise ValueError(f"--model-steps must be positive, got {self.model_steps}")
        bad = sorted({p for p in self.model_pairing.values() if p not in PAIRINGS})
        if bad:
            raise ValueError(f"--model-pairing: unknown pairing {', '.join(bad)}; choose from {', '.join(PAIRINGS)}")
        if self.resume and self.force:
            raise ValueError("--resume and --force exclude each other")
        if self.device.startswith("cuda") and not torch.cuda.is_available():
            raise ValueError("--device cuda asked for, but no CUDA device is available")
        if self.val_every < 1:
            raise ValueError("--val-every must be positive")
        if self.jobs < 1:
            raise ValueError(f"--jobs must be positive, got {self.jobs}")
        if not 0.0 <= self.cross_view_prob <= 1.0:
            raise ValueError(f"--cross-view-prob must be in [0, 1], got {self.cross_view_prob}")
        if not isinstance(self.shared_draw, bool):
            self.shared_draw = list(self.shared_draw)
            if not self.shared_draw:
                raise ValueError("--shared-draw names no model; give it alone for every model, or name them")
            odd = [m for m in self.shared_draw if m not in known]
            if odd:
                raise ValueError(f"--shared-draw names {', '.join(odd)}; choose from {', '.join(known)}")
        # Early fusion shares one draw already: refused where asked for, by --pairing for the bare flag (a model's own
        # early --model-pairing then just keeps its draw) or by each named model's pairing.
        asked = [self.pairing] if self.shared_draw is True else [self.model_pairing.get(m, self.pairing)
                                                                 for m in self.shared_draw or []]  # fmt: skip
        early = [p for p in asked if p.startswith("early")]
        if early:
            raise ValueError(f"--shared-draw with --pairing {early[0]}: early fusion already augments each frame "
                             "with its goal in one draw")  # fmt: skip
        if self.cross_view_prob > 0 and "spatial" in {self.pairing, *self.model_pairing.values()}:
            log.warning(
                "--pairing spatial compares pixel-aligned images; --cross-view-prob %g gives it goals from "
                "another camera (use --cross-view-prob 0)",
                self.cross_view_prob,
            )
        shaping = [flag for flag, on in (("--rotate", self.rotate > 0), ("--hflip", self.hflip > 0),
                                         ("--model-crop-scale", bool(self.model_crop_scale))) if on]  # fmt: skip
        frozen = is_frozen(
            EncoderConfig(kind=self.encoder, pretrained_path=self.pretrained_path, finetune=self.finetune)
        )
        if shaping and (not self.augment or frozen):
            log.warning(
                "%s: no effect, the run trains without image augmentation (%s)",
                ", ".join(shaping),
                "--no-augment" if not self.augment else f"frozen {self.encoder} trunk; --finetune augments",
            )
        if self.precision not in PRECISIONS:
            raise ValueError(f"--precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}")
        if self.precision == "auto":
            self.precision = "bf16" if native_bf16(self.device) else "fp32"

    def members(self) -> list[tuple[str, str, TrainConfig]]:
        """What a run trains, in order: ``(model, folder, config)`` for every model of ``models``, then the extra
        ``--ensemble`` members (the same recipe with seeds ``seed + 1``, ...; folder ``<model>-seed<k>``)."""
        out = [(m, m, self) for m in self.models]
        for m, k in self.ensemble.items():
            out += [(m, f"{m}-seed{self.seed + i}", replace(self, seed=self.seed + i)) for i in range(1, k)]
        return out

    def steps_for(self, model: str) -> int:
        return self.model_steps.get(model, self.steps)

    def draws_shared(self, model: str | None) -> bool:
        """Whether ``model`` trains with one augmentation draw per partner pair of clips (``--shared-draw``)."""
        return self.shared_draw if isinstance(self.shared_draw, bool) else model in self.shared_draw

    def model_config(self, model: str | None = None) -> ModelConfig:
        """The model config ``model`` trains with (its ``--model-pairing`` override, else ``--pairing``)."""
        enc = EncoderConfig(kind=self.encoder, resolution=self.resolution, pretrained_path=self.pretrained_path,
                            augment=self.augment, finetune=self.finetune, rotate=self.rotate, hflip=self.hflip,
                            shared_draw=self.draws_shared(model))  # fmt: skip
        if model in self.model_crop_scale:
            enc.crop_scale = self.model_crop_scale[model]
        enc.augment = enc.augment and not is_frozen(enc)  # a frozen trunk's features are per frame
        if enc.shared_draw and not enc.augment:
            raise ValueError("--shared-draw needs training augmentation (off with --no-augment and for a frozen "
                             "pretrained encoder)")  # fmt: skip
        pairing = self.model_pairing.get(model, self.pairing)
        try:
            return ModelConfig(encoder=enc, pairing=pairing)
        except ValueError as err:  # ModelConfig names --pairing; say which flag the pairing came from
            if model not in self.model_pairing:
                raise
            raise ValueError(
                str(err).replace(f"--pairing {pairing}", f"--model-pairing {model}={pairing}", 1)
            ) from None


# model-config fields whose train flag has another name
FLAG_NAMES = {"kind": "encoder", "crop_scale": "model-crop-scale"}
# field: (switch, value it sets)
SWITCHES = {
    "augment": ("--no-augment", False),
    "finetune": ("--finetune", True),
    "shared_draw": ("--shared-draw", True),
}


def _flag_change(field: str, was, now) -> str:
    """How a user would read a changed model-config field: the flag they type, or the switch for booleans."""
    if field in SWITCHES:
        switch, on = SWITCHES[field]
        given = lambda v: "given" if v == on else "not given"
        return f"{switch} {given(was)} (now {given(now)})"
    return f"--{FLAG_NAMES.get(field, field).replace('_', '-')} {was} (now {now})"


def check_resumable(path: Path, saved: dict, mcfg: ModelConfig) -> None:
    """Refuse, in one line naming the flags, to resume a checkpoint whose model config differs from the one the
    flags give (it would fail as a state_dict shape error, or worse, load and train another model). A config
    saved before a field existed reads as that field's default. The weights file's location may move."""
    was = flatten(ModelConfig.from_dict(saved).to_dict())
    now = flatten(mcfg.to_dict())
    diff = [k for k in now if k != "encoder.pretrained_path" and was.get(k) != now[k]]
    if diff:
        flags = ", ".join(_flag_change(k.split(".")[-1], was.get(k), now[k]) for k in diff)
        raise ValueError(f"{path} was trained with {flags}; resume with the same flags")


# Train settings a resume may change: how long and where it runs, not what it trains on or how. The shards folder may
# move (the manifest fingerprint must match instead); the model config has its own check above, which also compares
# what the per-model settings (pairing and its overrides, the shared draw) give this model: adding
# ``--shared-draw hold_r`` to a run whose ranking model is finished changes nothing for the ranking model.
RESUMABLE = ("steps", "model_steps", "models", "resume", "force", "threads", "jobs", "device", "num_workers",
             "output", "shards", "pretrained_path", "precision", "pairing", "model_pairing", "shared_draw",
             "ensemble", "model_crop_scale", "tta")  # fmt: skip
# Per-model train settings ({model: value}): a resume compares only the resumed model's entry, so that e.g.
# ``--future-goals hold_r=0.5`` added to a run whose ranking model is finished leaves the ranking model resumable.
PER_MODEL = {"future_goals": "--future-goals", "ema": "--ema"}


def train_record(cfg: TrainConfig) -> dict:
    """``cfg`` as ``config.yaml``'s ``train`` entry holds it (paths as strings)."""
    return {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()}


def check_resumable_settings(out: Path, cfg: TrainConfig, fingerprint: str, model: str) -> None:
    """Refuse, in one line, to resume a model whose saved ``config.yaml`` was trained with other train settings
    (learning rate, seed, batch shape, held-out labels, ...) or on another manifest than ``cfg`` gives: the
    checkpoint would go on under a silently changed recipe, and ``config.yaml`` would then describe neither."""
    path = out / "config.yaml"
    if not path.exists():
        return
    saved = yaml.safe_load(path.read_text()) or {}
    was, now = saved.get("train", {}), train_record(cfg)
    # A setting saved before it existed reads as its default (the recipe then had it off), so that e.g. --ema added
    # on resuming an older run is refused like a changed one.
    defaults = {f.name: f.default if f.default is not MISSING else f.default_factory() for f in fields(TrainConfig)
                if f.default is not MISSING or f.default_factory is not MISSING}  # fmt: skip
    old = {k: was[k] if k in was else defaults[k] for k in now if k in was or k in defaults}
    changed = [f"{k} {old[k]!r} -> {now[k]!r}" for k in old if k not in (*RESUMABLE, *PER_MODEL) and old[k] != now[k]]
    for k, flag in PER_MODEL.items():
        mine = (old.get(k) or {}).get(model), (now.get(k) or {}).get(model)
        if mine[0] != mine[1]:
            changed.append(f"{flag} for {model} {mine[0]!r} -> {mine[1]!r}")
    if saved.get("manifest_fingerprint") not in (None, fingerprint):
        changed.append(f"manifest fingerprint {saved['manifest_fingerprint']} -> {fingerprint} (other shards)")
    if changed:
        raise ValueError(f"--resume with other settings than the model in {out}: {', '.join(changed)}")


def flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out.update(flatten(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def split_clips(shards: FrameShards, holdout: list[str], val_fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """Train and validation clip ids, by clip. Held-out labels/tasks are in neither."""
    df = shards.clips
    keep = np.ones(len(df), bool)
    if holdout:
        for col in ("label", "task", "class"):
            if col in df:
                keep &= ~df[col].astype(str).isin(holdout).to_numpy()
    df = df[keep]
    val_mask = df["split"].isin(["validation", "val"]).to_numpy()
    train_mask = df["split"].isin(["train"]).to_numpy()
    if not val_mask.any():
        rng = np.random.default_rng(seed)
        ids = df.loc[train_mask, "clip_id"].to_numpy()
        val_ids = (
            set(rng.choice(ids, size=max(1, int(round(val_fraction * len(ids)))), replace=False))
            if len(ids) > 2
            else set()
        )
        val_mask = df["clip_id"].isin(val_ids).to_numpy()
        train_mask = train_mask & ~val_mask
    return list(df.loc[train_mask, "clip_id"]), list(df.loc[val_mask, "clip_id"])


def train_cameras(shards: FrameShards, train_ids: list[str]) -> list[str]:
    """Cameras the training clips were shot from (eval marks the others as unseen views)."""
    rows = shards.clips.set_index("clip_id").loc[train_ids]
    return sorted(set(rows["camera"].dropna().astype(str))) if "camera" in rows else []


def git_commit() -> str:
    try:
        here = Path(__file__).resolve().parent
        return (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
            ).stdout.strip()
            or "unknown"
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"


class Validator:
    """Scores validation clips: VOC with the true goal, or (``val/auroc``) the paired counterfactual AUROC of
    each clip's frames under its own goal against the goal of another episode of the same class where there
    is one (never the same source video), from the same view where there is one; the hard case, so the metric
    does not saturate at once."""

    def __init__(self, shards: FrameShards, clip_ids: list[str], n: int, seed: int, size: int):
        rng = np.random.default_rng(seed)
        ids = list(clip_ids) if len(clip_ids) <= n else list(rng.choice(clip_ids, n, replace=False))
        cache = ClipCache(shards, size=size)
        self.clips = [cache(c) for c in ids]
        rows = shards.clips.set_index("clip_id").loc[ids].reset_index()
        classes, sources, views = clip_classes(rows), clip_sources(rows), clip_views(rows)
        self.other = []
        for i in range(len(ids)):
            pool = np.flatnonzero(sources != sources[i])
            same = pool[classes[pool] == classes[i]]
            pool = same_view_first(same if len(same) else pool, views, views[i])  # the view gives nothing away
            self.other.append(int(rng.choice(pool)) if len(pool) else None)

    def __call__(self, model, device: str) -> dict:
        was_training = model.training
        frozen = FrozenReward(model, device)
        out = {}
        if model.val_metric == "voc":
            curves = [frozen.reward(c, c[-1]) for c in self.clips]
            out["val/voc"] = mean_voc(curves)
        else:
            pairs = [(c, self.clips[j]) for c, j in zip(self.clips, self.other) if j is not None]
            true = [frozen.reward(c, c[-1]) for c, _ in pairs]
            cf = [[frozen.reward(c, o[-1])] for c, o in pairs]
            out["val/auroc"] = paired_cf_auroc(true, cf)
        model.train(was_training)
        return out


def _dist_info() -> tuple[int, int, int]:
    return int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1)), int(os.environ.get("LOCAL_RANK", 0))


def train_model(
    name: str,
    cfg: TrainConfig,
    shards: FrameShards,
    train_ids: list[str],
    val_ids: list[str],
    bar_position: int | None = None,
    folder: str | None = None,
) -> dict:
    """Train model ``name`` into ``cfg.output / folder`` (default: ``name``)."""
    rank, world, local_rank = _dist_info()
    device = cfg.device
    if device == "cuda" and world > 1:
        device = f"cuda:{local_rank}"
    folder = folder or name
    out, steps = cfg.output / folder, cfg.steps_for(name)
    last_path, best_path, raw_path = out / "last.pt", out / "best.pt", out / "best-raw.pt"
    start, best, best_raw, resumed = 0, -math.inf, -math.inf, None
    if out.exists() and any(out.iterdir()) and not cfg.force:
        if not cfg.resume:
            raise FileExistsError(f"{out} already exists; pass --resume to continue it or --force to overwrite it")
        if last_path.exists():
            resumed = torch.load(last_path, map_location="cpu", weights_only=False)
    if world > 1:
        torch.distributed.barrier()  # every rank has checked the folder before rank 0 writes to it
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    mcfg = cfg.model_config(name)
    model = build_model(name, mcfg).to(device)
    model.train_bf16 = cfg.precision == "bf16"
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    ema = WeightEMA(model.parameters(), cfg.ema[name]) if name in cfg.ema else None
    if resumed is not None:
        check_resumable(last_path, resumed.get("model_config", {}), mcfg)
        check_resumable_settings(out, cfg, shards.fingerprint(), name)
        model.load_state_dict(resumed["model"])
        opt.load_state_dict(resumed["optimizer"])
        start, best, best_raw = resumed["step"], resumed["best"], resumed.get("best_raw", -math.inf)
        if ema is not None and "ema" in resumed:
            ema.load_state_dict(resumed["ema"])
        if start >= steps:
            log.info("%s: already trained %d steps", name, start)
            return {"model": folder, "step": start, "best": best}
    if model.encoder.frozen:  # heads train on the cached features of every frame (computed once per shards)
        cache = attach_feature_cache([model], shards, [*train_ids, *val_ids], cfg.resolution)
        log.info("%s: frozen %s trunk, %d cached frame features; image augmentation off", name, cfg.encoder, len(cache))
        cache.computed = 0  # from here on: misses
    if rank == 0:
        meta = {"model": name, "train": train_record(cfg),
                "model_config": model.cfg.to_dict(), "git_commit": git_commit(),
                "manifest_fingerprint": shards.fingerprint(), "train_clips": len(train_ids), "val_clips": len(val_ids),
                "train_labels": sorted(set(clip_classes(shards.clips.set_index("clip_id").loc[train_ids]))),
                "train_cameras": train_cameras(shards, train_ids),
                "selection_clips": sorted(val_ids), "world_size": world}  # fmt: skip
        (out / "config.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    ddp = model
    if world > 1:
        ddp = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[local_rank] if device.startswith("cuda") else None
        )
    sampler = ClipGroupSampler(cfg.shards, train_ids, cfg.groups, cfg.frames_per_group, seed=cfg.seed,
                               start_step=start, rank=rank, pos_window_s=mcfg.pos_window_s,
                               size=cfg.resolution, cross_view_prob=cfg.cross_view_prob,
                               future_goal_prob=cfg.future_goals.get(name, 0.0))  # fmt: skip
    loader = DataLoader(sampler, batch_size=None, num_workers=cfg.num_workers,
                        persistent_workers=False, prefetch_factor=4 if cfg.num_workers else None)  # fmt: skip
    validator = Validator(shards, val_ids, cfg.val_clips, cfg.seed, cfg.resolution) if rank == 0 and val_ids else None
    metrics = CSVLog(out / "metrics.csv", resume=resumed is not None, keep_until=start) if rank == 0 else None

    def save(path: Path, step: int, averaged: bool = False) -> None:
        """``averaged``: the EMA weights as ``model`` (what best.pt serves); last.pt keeps the raw weights, which
        training resumes from, and the EMA beside them."""
        tmp = path.with_suffix(".pt.tmp")
        with ema.applied() if averaged else contextlib.nullcontext():
            state = {"model": model.state_dict(), "optimizer": opt.state_dict(), "step": step, "best": best,
                     "model_name": name, "model_config": model.cfg.to_dict()}  # fmt: skip
            if ema is not None:
                state.update(best_raw=best_raw, ema_decay=ema.decay, weights="ema" if averaged else "raw")
                if not averaged:
                    state["ema"] = ema.state_dict()
            torch.save(state, tmp)
        os.replace(tmp, path)

    model.train()
    bar = tqdm(total=steps, initial=start, desc=f"train {folder}", unit="step", disable=rank != 0, dynamic_ncols=True,
               position=bar_position)  # fmt: skip
    t0, running, step = time.time(), [], start
    val_key = "val/voc" if model.val_metric == "voc" else "val/auroc"
    for batch in loader:
        step = int(batch.pop("step")) + 1
        batch = {k: v.to(device, non_blocking=True) for k, v in batch.items()}
        torch.manual_seed(cfg.seed * 1_000_003 + step * 7919 + rank)  # augmentation noise, reproducible on resume
        loss, m = ddp(batch)
        if not torch.isfinite(loss):
            bar.close()
            raise TrainingDiverged(
                f"{name}: loss is {loss.item()} at step {step}; stopped, last good checkpoint kept at {last_path}"
            )
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if ema is not None:
            ema.update()
        running.append(loss.item())
        bar.update(1)
        if rank == 0 and (step % cfg.val_every == 0 or step == steps):
            row = {"step": step, "train/loss": float(np.mean(running)), "time_s": round(time.time() - t0, 2),
                   **{f"train/{k}": float(v) for k, v in m.items()}, val_key: float("nan")}  # fmt: skip
            running = []
            if validator is not None:
                if ema is not None:  # the raw weights' own best, beside the served average
                    raw = row[f"{val_key}_raw"] = validator(model, device)[val_key]
                    if raw >= best_raw or not raw_path.exists():
                        best_raw = raw
                        save(raw_path, step)
                with ema.applied() if ema is not None else contextlib.nullcontext():
                    row.update(validator(model, device))
                score = row[val_key]
                if score >= best or not best_path.exists():  # ties: the later step (a saturated metric)
                    best = score
                    save(best_path, step, averaged=ema is not None)
            metrics.write(row)
            save(last_path, step)
            bar.set_postfix(loss=f"{row['train/loss']:.3f}", **{val_key.split("/")[1]: f"{row[val_key]:.3f}"})
        if step >= steps:
            break
    bar.close()
    if model.feature_cache is not None:
        log.info("%s: %d frames ran through the frozen trunk during training and validation (cache misses)", name,
                 model.feature_cache.computed)  # fmt: skip
    if rank == 0 and not best_path.exists():
        save(best_path, step, averaged=ema is not None)
    return {"model": folder, "step": step, "best": best}


def _train_one(args: tuple) -> dict:
    name, folder, cfg, train_ids, val_ids, position, log_level, threads = args
    logging.basicConfig(level=log_level, format="%(levelname)s %(name)s: %(message)s")  # as the CLI set it up
    torch.set_num_threads(threads)  # the parent's count: a spawned process starts with all cores
    return train_model(name, cfg, FrameShards(cfg.shards), train_ids, val_ids, bar_position=position, folder=folder)


def train_in_processes(
    cfg: TrainConfig, jobs: int, train_ids: list[str], val_ids: list[str], threads: int
) -> list[dict]:
    """Train the models ``jobs`` at a time, one spawned process each, longest budget first (so the longest
    model never waits at the end); results in ``cfg.models`` order. Each model's run is the one a
    sequential run gives: its batches depend only on (seed, step), its initial weights on the seed."""
    members = cfg.members()
    order = sorted(members, key=lambda e: -cfg.steps_for(e[0]))
    if is_frozen(cfg.model_config().encoder):  # the shared trunk's features, computed once here, not per process
        attach_feature_cache([build_model(order[0][0], cfg.model_config())], FrameShards(cfg.shards),
                             [*train_ids, *val_ids], cfg.resolution)  # fmt: skip
    level = logging.getLogger().getEffectiveLevel()
    # Spawned (no fork of a process holding torch's thread pools), not daemonic (each has DataLoader workers).
    with ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn"), max_tasks_per_child=1) as pool:
        args = [(m, f, c, train_ids, val_ids, i, level, threads) for i, (m, f, c) in enumerate(order)]  # i: bar line
        pending = {a[1]: pool.submit(_train_one, a) for a in args}
        done = {f: fut.result() for f, fut in pending.items()}
    return [done[f] for _, f, _ in members]


def write_rank2reward_spec(cfg: TrainConfig) -> None:
    """``RUN/rank2reward/spec.yaml``: Eq. 5 over the served ranking model and discriminator, each part the mean of
    its seeds (``../<model>-ens``) where ``--ensemble`` trains it several times."""
    out = cfg.output / "rank2reward"
    out.mkdir(parents=True, exist_ok=True)
    ranking, disc = (f"../{served_name(cfg, m)}" for m in ("ranking", "discriminator"))
    spec = {"kind": "rank2reward", "equation": "Rank2Reward Eq. 5: log p_RF(s,g) + alpha * (log D - log(1 - D))",
            "ranking": ranking, "discriminator": disc, "alpha": cfg.alpha}  # fmt: skip
    (out / "spec.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))


def write_ensemble_specs(cfg: TrainConfig) -> None:
    """``<model>-ens/spec.yaml`` for every ``--ensemble`` model: the mean reward of its members."""
    for m in cfg.ensemble:
        out = cfg.output / f"{m}-ens"
        out.mkdir(parents=True, exist_ok=True)
        own = [(f, c.seed) for name, f, c in cfg.members() if name == m]
        spec = {"kind": "ensemble", "members": [f"../{f}" for f, _ in own], "seeds": [seed for _, seed in own]}
        (out / "spec.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))


def served_name(cfg: TrainConfig, model: str) -> str:
    """The folder a run serves ``model`` from: the seeds' mean where ``--ensemble`` trains it several times."""
    return f"{model}-ens" if model in cfg.ensemble else model


def write_tta_specs(cfg: TrainConfig) -> None:
    """``<served>-tta/spec.yaml`` for every ``--tta`` model: its served reward averaged over the input and fixed views
    drawn from the model's own training zoom and shift (``vidreward.models.tta``)."""
    for m, draws in cfg.tta.items():
        enc = cfg.model_config(m).encoder
        if not enc.augment:
            raise ValueError(f"--tta {m}: the model trains without augmentation, so there are no views to draw")
        served = served_name(cfg, m)
        out = cfg.output / f"{served}-tta"
        out.mkdir(parents=True, exist_ok=True)
        spec = {"kind": "tta", "member": f"../{served}", "draws": draws, "crop_scale": enc.crop_scale,
                "shift_pad": enc.shift_pad, "resolution": enc.resolution, "seed": cfg.seed}  # fmt: skip
        (out / "spec.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))


def run_train(cfg: TrainConfig) -> list[dict]:
    for m in cfg.models:  # every model's config is valid (e.g. its pairing fits the encoder) before any folder is made
        cfg.model_config(m)
    rank, world, local_rank = _dist_info()
    if world > 1 and not torch.distributed.is_initialized():
        backend = "nccl" if cfg.device.startswith("cuda") else "gloo"
        if backend == "nccl":
            torch.cuda.set_device(local_rank)
        torch.distributed.init_process_group(backend)
    jobs = min(cfg.jobs, len(cfg.members())) if world == 1 else 1  # under torchrun the ranks share each model
    if cfg.jobs > 1 and world > 1 and rank == 0:
        log.warning("--jobs %d: ignored under torchrun (the %d ranks train each model together)", cfg.jobs, world)
    threads = cfg.threads or max(1, (os.cpu_count() or 1) // world // jobs)
    torch.set_num_threads(threads)
    listed = [] if isinstance(cfg.shared_draw, bool) else cfg.shared_draw
    for flag, per_model in (("--model-steps", cfg.model_steps), ("--model-pairing", cfg.model_pairing),
                            ("--shared-draw", listed), ("--ema", cfg.ema),
                            ("--model-crop-scale", cfg.model_crop_scale), ("--future-goals", cfg.future_goals)):  # fmt: skip
        idle = [m for m in per_model if m not in cfg.models]
        if idle and rank == 0:
            log.warning(
                "%s %s: not trained in this run (--models %s); ignored", flag, ",".join(idle), ",".join(cfg.models)
            )
    shards = FrameShards(cfg.shards)
    train_ids, val_ids = split_clips(shards, cfg.holdout_labels, cfg.val_fraction, cfg.seed)
    if len(train_ids) < 2:
        raise ValueError(f"only {len(train_ids)} training clips in {cfg.shards} after holdout; need at least 2")
    results = []
    try:
        if jobs > 1:
            results = train_in_processes(cfg, jobs, train_ids, val_ids, threads)
        else:
            for name, folder, member_cfg in cfg.members():
                results.append(train_model(name, member_cfg, shards, train_ids, val_ids, folder=folder))
                if world > 1:
                    torch.distributed.barrier()
        if rank == 0 and {"ranking", "discriminator"} <= set(cfg.models):
            write_rank2reward_spec(cfg)
        if rank == 0:
            write_ensemble_specs(cfg)
            write_tta_specs(cfg)
    finally:
        if world > 1 and torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()
    return results
