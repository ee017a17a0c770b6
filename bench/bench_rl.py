"""The RL benchmark: does a video reward make SAC learn faster than the sparse success reward?

Long and resumable: every run writes its evaluations as it goes, a finished run is skipped, an interrupted one
continues from its checkpoint; run it in the background over several sittings (``make bench-rl``)::

    nohup .venv/bin/python bench/bench_rl.py rewards --tasks drawer-close-v3,button-press-topdown-v3,faucet-close-v3 \
        --rewards sparse,pixel,hold_r,hold_c,rank2reward,gail,oracle --seeds 0,1,2 --steps 30000 --commit &

Suites:

- ``rewards``: ``vidreward rl`` (SAC from state) per task x reward x seed; the distances (``hold_r``, ``hold_c``,
  ``pixel``, ``random_encoder``) and the ``constant`` control add the sparse reward (HOLD's setting),
  ``rank2reward`` is Eq. 5 with the online discriminator.
- ``agent``: the agent check: ``vidreward rl --agent sac`` beside stable-baselines3's SAC (``bench/sb3_sac.py``)
  with the dense reward, same env, budget, envs and evaluation.
- ``summary``: only aggregate what is there (both suites).

Evidence, small and plain, committed (``--commit`` commits each finished run's files)::

    docs/results/rl/<task>/<reward>/seed<k>/eval.csv   step, success_rate, return_env, episodes
    docs/results/rl/<task>/<reward>/seed<k>/run.json   the exact command, versions, commit, wall time, steps/s
    docs/results/rl/summary.csv                        task, reward, n_seeds, budget, final success IQM, ci_lo,
                                                       ci_hi, steps_to_50, steps_to_80 (IQM curve), then
                                                       final_return_iqm, return_ci_lo, return_ci_hi (the last
                                                       evaluation's env return; per task, empty in ``all`` rows),
                                                       with ``--reference-results`` a ``source`` column
    docs/results/rl/summary.md, curves.png             the table and the per-task IQM curves with 95 % bands
    docs/results/rl/curves-vs-sparse.png               each reward against sparse, one panel per reward and task
    docs/results/rl/curves.csv                         task, reward, step, runs, success_iqm, band_lo, band_hi
    docs/results/rl/improvement.csv                    task, reward, against, runs, against_runs, p_improve, ci_lo,
                                                       ci_hi: rliable's probability of improvement in final success
    docs/results/<folder>/reference.json               the --reference-results (and --reference-rewards) a folder's
                                                       summary borrows: later runs and ``summary`` without the
                                                       flags reuse them (``--no-reference`` forgets them)

(``docs/results/rl-agent/`` for the agent suite.) Aggregation (rliable's IQM with stratified bootstrap intervals) and
figures: ``rl_summary.py``, ``rl_plots.py``; reward column names: ``rl_columns.py``. Run folders (checkpoints,
replay) live in ``bench/results/rl-work``.
"""

from __future__ import annotations

import argparse
import csv
import functools
import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # its siblings, when run as a script or loaded by path

from rl_columns import BENCH_REWARDS, check_variant, reward_variant  # noqa: E402
from rl_summary import read_eval, summarise  # noqa: E402

REPO = HERE.parent
DOCS = REPO / "docs" / "results"
WORK = HERE / "results" / "rl-work"
BENCH_TASKS = "drawer-close-v3,button-press-topdown-v3,faucet-close-v3"


def versions() -> dict:
    import importlib.metadata as md

    out = {}
    for pkg in ("vidreward", "torch", "mujoco", "metaworld", "gymnasium", "stable-baselines3", "rliable", "numpy"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "vidreward", "bench"], cwd=REPO, capture_output=True,
                           text=True).stdout.strip()  # fmt: skip
    out["commit"] = commit + ("+dirty" if dirty else "")
    out["machine"] = machine()
    return out


def machine() -> dict:
    """The CPU a run computed on: SAC turns last-digit float differences between CPUs into different runs, so two
    runs of one commit and seed agree only on the same kind of machine (docs/BENCHMARKS.md, "The 6,000-step HOLD-R
    in RL")."""
    import platform

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform()}


def finished(evidence: Path, steps: int) -> bool:
    rows = read_eval(evidence / "eval.csv")
    return bool(rows) and rows[-1]["step"] >= steps and (evidence / "run.json").exists()


def ours_command(task: str, reward: str, seed: int, a, work: Path) -> list[str]:
    """``vidreward rl`` for one run; evaluations only count successes, so only the last one is rendered."""
    reward, variant = reward_variant(reward)
    cmd = [sys.executable, "-m", "vidreward", "rl", "--task", task, "--reward", reward, "--seed", str(seed),
           "--steps", str(a.steps), "--eval-every", str(a.eval_every), "--eval-episodes", str(a.eval_episodes),
           "--horizon", str(a.horizon), "--utd", str(a.utd), "--log-every", str(a.eval_every), "--output", str(work),
           "--no-eval-learned-return"]  # fmt: skip
    if a.n_step is not None:
        cmd += ["--n-step", str(a.n_step)]
    if a.critic_layer_norm:
        cmd.append("--critic-layer-norm")
    if a.init_temperature is not None:
        cmd += ["--init-temperature", str(a.init_temperature)]
    if a.noise_beta is not None:
        cmd += ["--noise-beta", str(a.noise_beta)]
    from vidreward.rl_finetune.rewards import DISTANCE_REWARDS, FRAME_FREE_REWARDS, MODEL_REWARDS

    if reward not in FRAME_FREE_REWARDS:  # a model, a goal or D's positives
        cmd += ["--reward-run", a.reward_run, "--expert-shards", a.expert_shards]
    if a.reward_model is not None and reward in MODEL_REWARDS:
        cmd += ["--reward-model", a.reward_model]
    if reward in (*DISTANCE_REWARDS, "constant"):  # HOLD's setting, and the offset control beside it
        cmd.append("--plus-sparse")
    return cmd + variant


# What our SAC learns under: evidence run under other values is another agent, so a benchmark folder refuses to
# count it as a finished cell. A flag a command leaves out has vidreward rl's default (RLConfig's).
LEARNER_FIELDS = ("horizon", "utd", "n_step", "init_temperature", "noise_beta", "critic_layer_norm")


# bench/sb3_sac.py's settings a benchmark varies; their defaults are read from its parser.
SB3_FIELDS = ("--horizon", "--noise-beta")


@functools.cache
def sb3_defaults() -> dict:
    """``SB3_FIELDS`` with bench/sb3_sac.py's argparse defaults (the script is loaded by path, not imported)."""
    spec = importlib.util.spec_from_file_location("sb3_sac", HERE / "sb3_sac.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    parser = mod.build_parser()
    return {flag: parser.get_default(flag.lstrip("-").replace("-", "_")) for flag in SB3_FIELDS}


def learner_defaults() -> dict:
    """``LEARNER_FIELDS`` by flag, with vidreward rl's defaults (RLConfig's)."""
    from vidreward.rl_finetune.loop import RLConfig

    return {"--" + n.replace("_", "-"): RLConfig.__dataclass_fields__[n].default for n in LEARNER_FIELDS}


def flag_settings(cmd: list[str] | str, defaults: dict) -> dict:
    """The flags of ``defaults`` as ``cmd`` (a command, or run.json's string of one) sets them: a switch is on
    when present, a value is read as a float; a flag left out keeps its default."""
    tokens = cmd.split() if isinstance(cmd, str) else list(cmd)
    out = {}
    for flag, default in defaults.items():
        if isinstance(default, bool):
            out[flag] = flag in tokens or default
        else:
            out[flag] = float(tokens[tokens.index(flag) + 1]) if flag in tokens else float(default)
    return out


def learner_settings(cmd: list[str] | str) -> dict:
    """``LEARNER_FIELDS`` as ``cmd`` (a ``vidreward rl`` command) sets them, by flag."""
    return flag_settings(cmd, learner_defaults())


def check_same_learner(evidence: Path, cmd: list[str]) -> None:
    """Refuse to count a finished cell in ``evidence`` that our SAC ran under other settings than ``cmd``'s."""
    recorded = json.loads((evidence / "run.json").read_text()).get("command", "")
    if "vidreward rl" in recorded and "vidreward" in cmd:
        refuse_other_learner(evidence, learner_settings(recorded), learner_settings(cmd))
    elif "sb3_sac.py" in recorded and any(c.endswith("sb3_sac.py") for c in cmd):
        defaults = sb3_defaults()
        refuse_other_learner(evidence, flag_settings(recorded, defaults), flag_settings(cmd, defaults))


def refuse_other_learner(where: Path, old: dict, new: dict) -> None:
    diff = [f"{k} {old[k]} -> {new[k]}" for k in old if old[k] != new[k]]
    if diff:
        raise SystemExit(
            f"bench_rl: {where} was run with other agent settings ({', '.join(diff)}); "
            "give --results a folder of its own"
        )


def oracle_work(root: str, suite: str, task: str, seed: int) -> Path:
    """The work folder of our SAC on the dense reward: both the agent suite's "vidreward" and the rewards suite's
    "oracle", so one run serves both. An agent suite's folder ``X-agent`` pairs with the rewards suite's ``X``
    (``rl-agent`` with ``rl``, ``rl-pink-agent`` with ``rl-pink``); the defaults keep their old folder."""
    base = root.removesuffix("-agent") if suite == "agent" else root
    return WORK / "oracle" / task / f"seed{seed}" if base == "rl" else WORK / base / task / "oracle" / f"seed{seed}"


def check_same_work(work: Path, cmd: list[str]) -> None:
    """Refuse to copy a finished run of ``work`` (e.g. run by the other suite) that ran under other agent
    settings than ``cmd``'s, as its config.yaml records them (a field it predates ran at its default)."""
    import yaml

    config = work / "config.yaml"
    if "vidreward" not in cmd or not config.exists():
        return
    cfg, defaults = yaml.safe_load(config.read_text()), learner_defaults()
    old = {}
    for name, (flag, default) in zip(LEARNER_FIELDS, defaults.items()):
        value = cfg.get(name, default)
        old[flag] = bool(value) if isinstance(default, bool) else float(value)
    refuse_other_learner(work, old, learner_settings(cmd))


def reward_models(cmd: list[str]) -> dict | None:
    """The frozen model a ``vidreward rl`` command reads: its folder and the first 12 hex digits of the SHA-256 of its
    ``best.pt``, so runs of two trainings of the same folder name are told apart (None: no trained model read)."""
    import hashlib

    if "--reward-run" not in cmd:
        return None
    from vidreward.rl_finetune.rewards import MODEL_REWARDS

    reward = cmd[cmd.index("--reward") + 1]
    if reward not in MODEL_REWARDS:
        return None
    folder = cmd[cmd.index("--reward-model") + 1] if "--reward-model" in cmd else MODEL_REWARDS[reward]
    path = REPO / cmd[cmd.index("--reward-run") + 1] / folder
    best = path / "best.pt"
    digest = hashlib.sha256(best.read_bytes()).hexdigest()[:12] if best.exists() else None
    return {"folder": str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path), "best_pt_sha256": digest}


def lock_path(work: Path) -> Path:
    return work.parent / f"{work.name}.lock"


def claim(work: Path) -> int | None:
    """Take ``work``'s lock (``<work>.lock``, the holder's pid) for this process: None when taken, else the pid of
    the live process that holds it (another ``bench_rl.py`` on the same results folder, which resumes the run
    itself). A lock whose process is gone is taken over."""
    lock = lock_path(work)
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid():
                try:
                    os.kill(pid, 0)
                    return pid
                except ProcessLookupError:
                    pass
                except PermissionError:  # alive, another user's
                    return pid
            lock.unlink(missing_ok=True)  # stale (or ours): take it over
            continue
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return None
    return None


def release(work: Path) -> None:
    lock = lock_path(work)
    try:
        if int(lock.read_text().strip() or 0) == os.getpid():
            lock.unlink()
    except (OSError, ValueError):
        pass


def run_one(cmd: list[str], work: Path, evidence: Path, label: str, a) -> None:
    """Run (or resume) one run in ``work``; copy its eval.csv into ``evidence`` with run.json."""
    # A run stopped before its first checkpoint leaves eval.csv alone: `--resume` then starts it afresh (without
    # it `vidreward rl` refuses a folder that holds a run).
    started = (work / "checkpoint.pt").exists() or (work / "eval.csv").exists()
    if started and "--resume" not in cmd and "vidreward" in cmd:
        cmd = [*cmd, "--resume"]
    t0, vers, models = time.time(), versions(), reward_models(cmd)  # the code and model the run starts with
    done = read_eval(work / "eval.csv")
    if (work / "summary.json").exists() and done and done[-1]["step"] >= a.steps:  # run by the other suite
        check_same_work(work, cmd)
        print(f"[{time.strftime('%H:%M:%S')}] {label}: finished in {work}, copying its evidence", flush=True)
    else:
        print(f"[{time.strftime('%H:%M:%S')}] {label}: {' '.join(cmd)}", flush=True)
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "HF_HUB_OFFLINE": "1"}
        with (work.parent / f"{work.name}.log").open("a") as log:
            subprocess.run(cmd, check=True, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT)
    evidence.mkdir(parents=True, exist_ok=True)
    rows = read_eval(work / "eval.csv")
    with (evidence / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["step", "success_rate", "return_env", "episodes"])
        w.writeheader()
        for r in rows:
            w.writerow({"step": int(r["step"]), "success_rate": r["success_rate"], "return_env": round(r["return_env"], 3),
                        "episodes": int(r["episodes"])})  # fmt: skip
    sps = None
    train = work / "train.csv"
    if train.exists():
        with train.open() as f:
            tr = list(csv.DictReader(f))
        sps = float(tr[-1]["steps_per_s"]) if tr else None
    elif (work / "run.json").exists():
        sps = json.loads((work / "run.json").read_text()).get("steps_per_s")
    cmd_shown = [c.replace(str(REPO) + "/", "") for c in cmd]
    cmd_shown[0] = ".venv/bin/python" if cmd_shown[0] == sys.executable else cmd_shown[0]
    meta = {"command": " ".join(cmd_shown), "versions": vers, "wall_s_this_sitting": round(time.time() - t0, 1),
            "steps_per_s": sps, "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}  # fmt: skip
    if models is not None:
        meta["reward_model"] = models
    (evidence / "run.json").write_text(json.dumps(meta, indent=1) + "\n")
    if a.commit:
        commit([evidence], f"bench-rl: {label}")


def commit(paths: list[Path], message: str) -> None:
    rel = [str(p.relative_to(REPO)) for p in paths]
    for _ in range(5):  # another git command may hold the index lock for a moment
        add = subprocess.run(["git", "add", "--", *rel], cwd=REPO, capture_output=True)
        done = subprocess.run(["git", "commit", "-q", "-m", message, "--", *rel], cwd=REPO, capture_output=True)
        if add.returncode == 0 and done.returncode in (0, 1):
            return
        time.sleep(2)


def remember_reference(root: Path, results: str | None, rewards: list[str] | None, forget: bool) -> dict | None:
    """The reference a results folder's summary borrows from, kept in its ``reference.json``: given flags replace
    it, ``forget`` removes it, no flags read it back, so a later run of one cell rewrites the same table."""
    path = root / "reference.json"
    if forget:
        path.unlink(missing_ok=True)
        return None
    if results is not None:
        root.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"results": results, "rewards": rewards}, indent=1) + "\n")
    if not path.exists():
        return None
    kept = json.loads(path.read_text())
    if not (DOCS / kept["results"]).is_dir():
        raise SystemExit(
            f"{path}: reference folder {DOCS / kept['results']} is gone (give --reference-results or --no-reference)"
        )
    return kept


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("suite", choices=["rewards", "agent", "summary"])
    ap.add_argument("--tasks", default=BENCH_TASKS)
    ap.add_argument("--all-tasks", default=BENCH_TASKS,
                    help="the tasks the `all` rows aggregate (calibration-only tasks stay out)")  # fmt: skip
    ap.add_argument("--rewards", default=BENCH_REWARDS,
                    help="reward columns; NAME-holdH, NAME-gpL, NAME-holdH-gpL (rank2reward, gail, airl) run NAME "
                         "with --expert-hold H, --disc-grad-penalty L")  # fmt: skip
    ap.add_argument("--agents", default="vidreward,sb3", help="agent suite: which SACs")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--steps", type=int, default=30000)
    ap.add_argument("--eval-every", type=int, default=2500)
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument("--horizon", type=int, default=150)
    ap.add_argument("--utd", type=float, default=0.5)
    ap.add_argument("--n-step", type=int, default=None, help="our SAC's n-step returns (default: vidreward rl's, 1)")
    ap.add_argument("--critic-layer-norm", action="store_true", help="our SAC with LayerNorm critics")
    ap.add_argument(
        "--init-temperature",
        type=float,
        default=None,
        help="our SAC's initial entropy temperature (default: vidreward rl's, 0.1)",
    )
    ap.add_argument("--noise-beta", type=float, default=None,
                    help="our SAC's exploration noise 1/f^beta (default: vidreward rl's, 0 = white; 1 = pink)")  # fmt: skip
    ap.add_argument("--reward-run", default="runs/default")
    ap.add_argument("--expert-shards", default="data/shards,data/shards-eval")
    ap.add_argument("--reward-model", default=None,
                    help="the model folder of --reward-run the trained rewards read (e.g. hold_r-ens; give a --results "
                         "folder of its own, as the evidence keeps the reward's name)")  # fmt: skip
    ap.add_argument("--order", choices=["seed-major", "task-major"], default="seed-major",
                    help="seed-major: every task and reward gets seed 0 before any gets seed 1 (partial results stay balanced)")  # fmt: skip
    ap.add_argument("--commit", action="store_true", help="git-commit each finished run's evidence")
    ap.add_argument("--reference-results", default=None,
                    help="another folder under docs/results whose runs fill the cells (task, reward) of --results' "
                         "tasks that --results lacks, in its summary (e.g. the main benchmark's sparse runs beside a "
                         "study of one reward model); marked as read from there")  # fmt: skip
    ap.add_argument(
        "--reference-rewards",
        default=None,
        help="only these rewards' cells from --reference-results (comma-separated; default every one)",
    )
    ap.add_argument("--no-reference", action="store_true",
                    help="summarise --results from its own runs only, and forget the reference it remembered")  # fmt: skip
    ap.add_argument("--results", default=None,
                    help="evidence folder under docs/results (default rl, or rl-agent for the agent suite); a benchmark "
                         "with other settings (e.g. --horizon) needs its own, so that its runs never mix with these")  # fmt: skip
    a = ap.parse_args(argv)
    if a.noise_beta is not None:
        from vidreward.rl_finetune.sac import check_noise_beta

        try:
            check_noise_beta(a.noise_beta)
        except ValueError as e:
            ap.error(str(e))
    for name in a.rewards.split(",") if a.suite == "rewards" else []:
        try:
            check_variant(name)
        except ValueError as e:
            ap.error(f"--rewards {name}: {e}")
    seeds, tasks, all_tasks = [int(s) for s in a.seeds.split(",")], a.tasks.split(","), a.all_tasks.split(",")
    if a.suite == "agent":
        root = DOCS / (a.results or "rl-agent")
        names = a.agents.split(",")
    else:
        root = DOCS / (a.results or "rl")
        names = a.rewards.split(",")
    if a.reference_rewards and not a.reference_results:
        ap.error("--reference-rewards needs --reference-results (the folder to read those rewards' runs from)")
    if a.reference_results and a.no_reference:
        ap.error("--reference-results and --no-reference: give one")
    reference, ref_rewards = None, None
    if a.reference_results:
        reference = DOCS / a.reference_results
        if not reference.is_dir():
            ap.error(f"--reference-results {a.reference_results}: no folder {reference}")
        ref_rewards = a.reference_rewards.split(",") if a.reference_rewards else None
    if a.suite != "summary" or a.results:  # one folder, whose reference.json is kept (summary's default is two)
        remembered = remember_reference(root, a.reference_results, ref_rewards, a.no_reference)
        if remembered is not None and reference is None:
            reference, ref_rewards = DOCS / remembered["results"], remembered["rewards"]
    elif a.no_reference:
        ap.error("--no-reference needs --results (the folder whose remembered reference to forget)")
    jobs = [(s, t, n) for s in seeds for t in tasks for n in names]
    if a.order == "task-major":
        jobs.sort(key=lambda j: (j[1], j[2], j[0]))
    if a.suite != "summary":
        for seed, task, name in jobs:
            evidence = root / task / name / f"seed{seed}"
            shared = (a.suite == "agent" and name == "vidreward") or (a.suite == "rewards" and name == "oracle")
            work = (
                oracle_work(root.name, a.suite, task, seed)
                if shared
                else WORK / root.name / task / name / f"seed{seed}"
            )
            if a.suite == "agent" and name == "sb3":
                cmd = [sys.executable, str(HERE / "sb3_sac.py"), "--task", task, "--reward", "oracle", "--seed", str(seed),
                       "--steps", str(a.steps), "--eval-every", str(a.eval_every), "--eval-episodes", str(a.eval_episodes),
                       "--horizon", str(a.horizon), "--output", str(work)]  # fmt: skip
                if a.noise_beta is not None:
                    cmd += ["--noise-beta", str(a.noise_beta)]
            else:
                cmd = ours_command(task, "oracle" if a.suite == "agent" else name, seed, a, work)
            if finished(evidence, a.steps):
                check_same_learner(evidence, cmd)
                continue
            work.parent.mkdir(parents=True, exist_ok=True)
            label = f"{root.name} {task} {name} seed {seed}"
            holder = claim(work)
            if holder is not None:  # two lanes on one folder: the other one runs (or resumes) this cell
                print(
                    f"[{time.strftime('%H:%M:%S')}] {label}: run by pid {holder} ({lock_path(work)}), skipped",
                    flush=True,
                )
                continue
            if finished(evidence, a.steps):  # finished by the other lane between the two checks
                release(work)
                continue
            try:
                run_one(cmd, work, evidence, label, a)
            except subprocess.CalledProcessError as e:  # e.g. no expert clips of the task: say so, go on
                print(f"  failed (exit {e.returncode}); its log: {work.parent / (work.name + '.log')}", flush=True)
                continue
            finally:
                release(work)
            summarise(root, bench_tasks=all_tasks, reference=reference, reference_rewards=ref_rewards)
            if a.commit:
                commit(
                    [
                        root / "summary.csv",
                        root / "summary.md",
                        root / "curves.csv",
                        root / "curves.png",
                        *root.glob("curves-vs-*.png"),
                        *root.glob("improvement.csv"),
                        *root.glob("reference.json"),
                    ],
                    f"bench-rl: {root.name} summary",
                )
    summary_roots = [DOCS / a.results] if a.results else [DOCS / "rl-agent", DOCS / "rl"]
    for r in summary_roots if a.suite == "summary" else [root]:
        rows = summarise(r, bench_tasks=all_tasks, reference=reference, reference_rewards=ref_rewards)
        print((r / "summary.md").read_text() if rows else f"no finished runs under {r}")


if __name__ == "__main__":
    main()
