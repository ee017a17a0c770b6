"""Wall time of `vidreward train` for the four models, as `make train` runs them, in settings side by side
(``--settings``, default ``base,seq,jobs``):

- ``base``: the code of ``--base`` (a commit; checked out into a temporary git worktree), models one after another
  with all cores' threads (what `make train` did before); ``base_bf16`` the same in ``--precision bf16``;
- ``seq``: this checkout, models one after another, ``--precision fp32``;
- ``jobs``: this checkout, ``--jobs N`` (N models at once, cores / N threads each);
- ``bf16``: this checkout, models one after another, ``--precision bf16`` (the image encoder's training forward
  under bfloat16 autocast).

The budget keeps `make demo`'s proportions (ranking twice the others) at a fraction of its steps, so the ratio of
walls is what `make demo`'s training stage gains. Settings alternate over ``--repeats`` rounds (the machine is shared
and noisy; quote the medians). Needs training shards (`make shards`)::

    .venv/bin/python bench/bench_train_jobs.py --base 82efecf --output docs/results/train-speed/jobs.json
    .venv/bin/python bench/bench_train_jobs.py --settings seq,bf16 --output docs/results/train-speed/bf16.json
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODELS = ("ranking", "discriminator", "hold_r", "hold_c")


SETTINGS = ("base", "base_bf16", "seq", "jobs", "bf16")


def train_cmd(code: Path, shards: Path, out: Path, steps: int, jobs: int, precision: str | None) -> list[str]:
    cmd = [sys.executable, "-m", "vidreward", "train", "--shards", str(shards), "--output", str(out),
           "--models", ",".join(MODELS), "--steps", str(steps), "--model-steps", f"ranking={2 * steps}",
           "--val-every", str(max(1, steps // 2))]  # fmt: skip
    return cmd + (["--jobs", str(jobs)] if jobs > 1 else []) + (["--precision", precision] if precision else [])


def steps_per_s(run: Path) -> dict[str, float]:
    """Each model's steps / its own training time (metrics.csv's last row)."""
    out = {}
    for m in MODELS:
        with open(run / m / "metrics.csv") as f:
            last = list(csv.DictReader(f))[-1]
        out[m] = round(int(last["step"]) / float(last["time_s"]), 2)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default=None, help="commit whose code is the baseline (setting base)")
    ap.add_argument("--settings", default="base,seq,jobs", help=f"comma-separated, from {','.join(SETTINGS)}; "
                    "speed-ups are against the first")  # fmt: skip
    ap.add_argument("--shards", type=Path, default=ROOT / "data" / "shards")
    ap.add_argument("--steps", type=int, default=300, help="steps of discriminator, HOLD-R, HOLD-C (ranking: twice)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--output", type=Path, required=True)
    a = ap.parse_args()
    names = [n for n in a.settings.split(",") if n]
    if a.repeats < 1 or a.steps < 1 or a.jobs < 2:
        ap.error("--repeats and --steps must be positive and --jobs at least 2 (the setting it compares)")
    if not names or set(names) - set(SETTINGS):
        ap.error(f"--settings: choose from {','.join(SETTINGS)}, got {a.settings!r}")
    uses_base = bool({"base", "base_bf16"} & set(names))
    if uses_base and not a.base:
        ap.error("settings base and base_bf16 need --base COMMIT")
    if not (a.shards / "manifest.parquet").exists():
        sys.exit(f"bench_train_jobs: no manifest.parquet in {a.shards} (run `make shards` first)")
    tmp = Path(tempfile.mkdtemp(prefix="train-jobs-"))
    base = tmp / "base"
    if uses_base:
        subprocess.run(["git", "worktree", "add", "--detach", "-f", str(base), a.base], cwd=ROOT, check=True,
                       capture_output=True)  # fmt: skip
    known = {
        "base": (base, 1, None),
        "base_bf16": (base, 1, "bf16"),
        "seq": (ROOT, 1, "fp32"),
        "jobs": (ROOT, a.jobs, "fp32"),
        "bf16": (ROOT, 1, "bf16"),
    }
    settings = {n: known[n] for n in names}
    walls: dict[str, list[float]] = {k: [] for k in settings}
    rates: dict[str, list[dict]] = {k: [] for k in settings}
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "PYTHONPATH": ""}
    try:
        for r in range(a.repeats):
            for name, (code, jobs, precision) in settings.items():
                out = tmp / f"{name}-{r}"
                t0 = time.perf_counter()
                res = subprocess.run(train_cmd(code, a.shards.resolve(), out, a.steps, jobs, precision), cwd=code, env=env,
                                     capture_output=True, text=True)  # fmt: skip
                if res.returncode:
                    sys.exit(f"bench_train_jobs: {name} failed: {res.stderr.strip().splitlines()[-1]}")
                walls[name].append(round(time.perf_counter() - t0, 1))
                rates[name].append(steps_per_s(out))
                print(f"round {r} {name}: {walls[name][-1]} s {rates[name][-1]}", flush=True)
                shutil.rmtree(out)
    finally:
        if uses_base:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in walls.items()}
    ref = names[0]
    result = {"command": " ".join(sys.argv), "base": a.base, "steps": a.steps, "jobs": a.jobs, "cores": os.cpu_count(),
              "wall_s": walls, "median_wall_s": med, "steps_per_s": rates, "speedup_against": ref,
              f"speedup_vs_{ref}": {k: round(med[ref] / v, 2) for k, v in med.items()},
              # round by round (the settings of a round ran back to back): the figure to quote when the machine drifts
              f"round_speedups_vs_{ref}": {k: [round(r / w, 2) for r, w in zip(walls[ref], v)] for k, v in walls.items()}}  # fmt: skip
    a.output.parent.mkdir(parents=True, exist_ok=True)
    a.output.write_text(json.dumps(result, indent=1))
    print(json.dumps({"median_walls": result[f"speedup_vs_{ref}"], "rounds": result[f"round_speedups_vs_{ref}"]}))


if __name__ == "__main__":
    main()
