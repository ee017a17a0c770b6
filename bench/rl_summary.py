"""The RL benchmark's aggregation: summary.csv, summary.md, curves.csv and the plots of one results folder,
recomputed from its runs' own ``eval.csv`` files.

Aggregation: the interquartile mean over runs (``rliable.metrics.aggregate_iqm``) with a 95 % stratified bootstrap
interval (runs resampled with replacement within each task, as ``rliable.library.StratifiedBootstrap``; that class
is not used because its ``arch`` dependency does not import with pandas 3). ``bench_rl.py summary`` runs it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from rl_columns import is_variant, reward_variant, variant_parent
from rl_plots import plot, plot_against


def read_eval(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open() as f:
        return [{k: float(v) for k, v in r.items() if k in ("step", "success_rate", "return_env", "episodes")}
                for r in csv.DictReader(f)]  # fmt: skip


def iqm(x: np.ndarray) -> float:
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(x, float).reshape(-1, 1)))


def stratified_bootstrap_ci(per_task: list[np.ndarray], reps: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % percentile interval of the IQM over all runs of all tasks; ``per_task`` holds each task's run scores,
    and runs are resampled with replacement within each task (rliable's stratified bootstrap)."""
    from scipy.stats import trim_mean

    rng = np.random.default_rng(seed)
    # The draws in the order of one resample at a time; the IQM (rliable's: a 25 % trimmed mean) of all resamples
    # in one call, since a call per resample cost most of a summary's minutes.
    samples = np.stack([np.concatenate([x[rng.integers(0, len(x), len(x))] for x in per_task]) for _ in range(reps)])
    stats = trim_mean(samples.astype(float), 0.25, axis=1)
    return float(np.percentile(stats, 2.5)), float(np.percentile(stats, 97.5))


def collect(root: Path) -> dict[tuple[str, str], list[list[dict]]]:
    groups: dict[tuple[str, str], list[list[dict]]] = {}
    for ev in sorted(root.glob("*/*/seed*/eval.csv")):
        task, reward = ev.parts[-4], ev.parts[-3]
        rows = read_eval(ev)
        if rows:
            groups.setdefault((task, reward), []).append(rows)
    return groups


def first_step(steps: list[float], curve: np.ndarray, level: float) -> int | None:
    hit = np.flatnonzero(curve >= level - 1e-9)  # (1 + 0.4 + 1) / 3 is 0.7999... in floats
    return int(steps[hit[0]]) if len(hit) else None


def success_matrix(runs: list[list[dict]], steps: list[float], key: str = "success_rate") -> np.ndarray:
    """(runs, steps) success rates (or another eval.csv column, ``key``) at ``steps``."""
    return np.array([[next(r[key] for r in rows if r["step"] == s) for s in steps] for rows in runs])


def final_return(runs: list[list[dict]], steps: list[float]) -> dict:
    """IQM and 95 % bootstrap interval of the evaluation episodes' env return at the last shared step: where no
    reward succeeds, whether a reward moves the policy toward the task (Meta-World's dense reward) or away."""
    last = success_matrix(runs, steps[-1:], "return_env")[:, 0]
    lo, hi = stratified_bootstrap_ci([last])
    return {"final_return_iqm": round(iqm(last), 1), "return_ci_lo": round(lo, 1), "return_ci_hi": round(hi, 1)}


def curve_row(task: str, reward: str, per_task: list[np.ndarray], steps: list[float]) -> tuple[dict, tuple]:
    """The summary row and the IQM curve with its 95 % band of one reward on one task (or on all tasks together:
    ``per_task`` then holds one (runs, steps) matrix per task); the curve carries the runs per task."""
    curve = np.array([iqm(np.concatenate([m[:, j] for m in per_task])) for j in range(len(steps))])
    band = np.array([stratified_bootstrap_ci([m[:, j] for m in per_task], seed=j) for j in range(len(steps))])
    lo, hi = stratified_bootstrap_ci([m[:, -1] for m in per_task])
    runs = tuple(len(m) for m in per_task)
    row = {"task": task, "reward": reward, "n_seeds": sum(runs) if task != "all" else min(runs),
           "budget": int(steps[-1]), "final_success_iqm": round(curve[-1], 3), "ci_lo": round(lo, 3),
           "ci_hi": round(hi, 3), "steps_to_50": first_step(steps, curve, 0.5), "steps_to_80": first_step(steps, curve, 0.8)}  # fmt: skip
    return row, (steps, curve, band, runs)


def versus(curves: dict, rows: dict, task: str, reward: str, against: str) -> tuple[str, str, str]:
    """The issue's two tests of a reward against the reference (``sparse``; ``sb3`` in the agent suite) on one task:
    is its IQM curve above the reference's at every shared evaluation from the midpoint of the budget on, and do
    the final 95 % intervals not overlap (``above``/``below``/``overlap``)? Third: the step from which its 95 % band
    stays above the reference's (``bands_apart_from``; ``never``), where intervals are compared at all."""
    if reward == against or (task, against) not in curves:
        return "—", "—", "—"
    (s_a, c_a, _, k_a), (s_b, c_b, _, k_b) = curves[(task, reward)], curves[(task, against)]
    shared = sorted(set(s_a) & set(s_b))
    if not shared:  # the agent suite: evaluations at different steps (episode boundaries vs exact multiples)
        return "— (different eval steps)", "—", "—"
    if (
        task == "all" and k_a != k_b
    ):  # pooled over tasks, runs per task differ: the pooled IQMs weight the tasks differently
        return "— (unequal runs per task)", "—", "—"
    half = [x for x in shared if x >= shared[-1] / 2]
    above = all(c_a[s_a.index(x)] > c_b[s_b.index(x)] for x in half)
    a, b = rows[(task, reward)], rows[(task, against)]
    if min(sum(k_a), sum(k_b)) < 2:  # runs behind each interval (all: pooled)
        return ("yes" if above else "no"), "— (1 seed)", "—"
    apart = "above" if a["ci_lo"] > b["ci_hi"] else "below" if a["ci_hi"] < b["ci_lo"] else "overlap"
    since = bands_apart_from(curves, task, reward, against)
    return ("yes" if above else "no"), apart, ("never" if since is None else str(since))


def bands_apart_from(curves: dict, task: str, reward: str, against: str) -> int | None:
    """The first shared evaluation step from which ``reward``'s 95 % band lies above ``against``'s at every later
    evaluation to the end of the budget (None: not even at the last one)."""
    (s_a, _, b_a, _), (s_b, _, b_b, _) = curves[(task, reward)], curves[(task, against)]
    shared = sorted(set(s_a) & set(s_b))
    first = None
    for x in reversed(shared):
        if b_a[s_a.index(x), 0] <= b_b[s_b.index(x), 1]:
            break
        first = int(x)
    return first


def pair_table(curves: dict, rows: dict, tasks: list[str], reward: str, against: str, finals: dict) -> list[str]:
    """summary.md's lines comparing ``reward`` with ``against`` head to head (the issue's "rank2reward at least
    matches gail") on every task both ran: final IQMs, the mean IQM over the shared evaluations (the area under the
    curve), whether ``reward``'s final IQM is at least ``against``'s, ``versus``'s two interval tests, and the
    probability that ``reward``'s run ends above ``against``'s (``finals``: each (task, reward)'s final successes;
    ``all``: over the tasks of ``tasks`` both ran)."""
    out = []
    for task in tasks:
        if (task, reward) not in curves or (task, against) not in curves:
            continue
        (s_a, c_a, _, _), (s_b, c_b, _, _) = curves[(task, reward)], curves[(task, against)]
        shared = sorted(set(s_a) & set(s_b))
        if not shared:
            continue
        auc_a = float(np.mean([c_a[s_a.index(x)] for x in shared]))
        auc_b = float(np.mean([c_b[s_b.index(x)] for x in shared]))
        a, b = rows[(task, reward)], rows[(task, against)]
        above, apart, _ = versus(curves, rows, task, reward, against)
        matches = "yes" if a["final_success_iqm"] >= b["final_success_iqm"] else "no"
        ts = (
            [t for t in tasks if t != "all" and (t, reward) in finals and (t, against) in finals]
            if task == "all"
            else [task]
        )
        p = improvement_cell(*improvement([finals[(t, reward)] for t in ts], [finals[(t, against)] for t in ts]))
        out.append(f"| {task} | {a['final_success_iqm']:.2f} [{a['ci_lo']:.2f}, {a['ci_hi']:.2f}] | "
                   f"{b['final_success_iqm']:.2f} [{b['ci_lo']:.2f}, {b['ci_hi']:.2f}] | {auc_a:.2f} / {auc_b:.2f} | "
                   f"{matches} | {above} | {apart} | {p} |")  # fmt: skip
    if not out:
        return []
    return ["", f"{reward} against {against} (the tasks both ran, the same budget; seeds as run, see the seeds column above):", "",
            f"| task | {reward} final IQM [95 % CI] | {against} final IQM [95 % CI] | mean IQM over the evaluations "
            f"({reward} / {against}) | {reward}'s final IQM at least {against}'s | IQM above {against}'s at every "
            f"evaluation from the midpoint | final 95 % CIs apart from {against}'s | P({reward}'s run ends above "
            f"{against}'s) [95 % CI] |",
            "|---|---|---|---|---|---|---|---|", *out]  # fmt: skip


def improvement_probability(xs: list[np.ndarray], ys: list[np.ndarray]) -> float:
    """rliable's probability of improvement of X over Y: per task the share of (X run, Y run) pairs where X scores
    higher, ties counting half (the Mann-Whitney U over nx * ny), then the mean over tasks. ``xs``/``ys`` hold each
    task's run scores; unlike rliable's matrix form the runs may differ per task and between X and Y."""
    return float(np.mean([pair_wins(x[None], y[None])[0] for x, y in zip(xs, ys)]))


def pair_wins(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per row of (reps, nx) and (reps, ny) score samples: P(X > Y) + P(X = Y) / 2 over all pairs."""
    d = x[:, :, None] - y[:, None, :]
    return (d > 0).mean(axis=(1, 2)) + 0.5 * (d == 0).mean(axis=(1, 2))


def improvement_ci(xs: list[np.ndarray], ys: list[np.ndarray], reps: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % percentile interval of ``improvement_probability``: X's and Y's runs resampled with replacement,
    independently and within each task (rliable's ``StratifiedIndependentBootstrap``)."""
    rng = np.random.default_rng(seed)
    per_task = [pair_wins(x[rng.integers(0, len(x), (reps, len(x)))], y[rng.integers(0, len(y), (reps, len(y)))])
                for x, y in zip(xs, ys)]  # fmt: skip
    stats = np.mean(per_task, axis=0)
    return float(np.percentile(stats, 2.5)), float(np.percentile(stats, 97.5))


def improvement(xs: list[np.ndarray], ys: list[np.ndarray]) -> tuple[float, float | None, float | None]:
    """``improvement_probability`` with its ``improvement_ci``, rounded; no interval (None) where a side has a single
    run, which has no spread to resample."""
    p = round(improvement_probability(xs, ys), 3)
    if min(len(v) for v in xs + ys) < 2:
        return p, None, None
    lo, hi = improvement_ci(xs, ys)
    return p, round(lo, 3), round(hi, 3)


def improvement_cell(p: float, lo: float | None, hi: float | None) -> str:
    return f"{p:.2f} " + ("[—, 1 run]" if lo is None else f"[{lo:.2f}, {hi:.2f}]")


def improvement_rows(finals: dict, tasks: list[str], against: str) -> list[dict]:
    """Each reward's probability of improvement over ``against`` in final success, per task both ran and over
    ``tasks`` (``all``: the mean of the per-task probabilities, rliable's aggregate, so runs per task may differ);
    ``finals``: each (task, reward)'s final successes."""
    out = []
    for reward in sorted({r for _, r in finals if r != against}):
        cells = [t for t in tasks if (t, reward) in finals and (t, against) in finals]
        others = sorted(t for t, r in finals if r == reward and t not in tasks and (t, against) in finals)
        groups = [([t], t) for t in cells + others] + ([(cells, "all")] if len(cells) == len(tasks) > 1 else [])
        for ts, name in groups:
            xs, ys = [finals[(t, reward)] for t in ts], [finals[(t, against)] for t in ts]
            p, lo, hi = improvement(xs, ys)
            out.append({"task": name, "reward": reward, "against": against, "runs": sum(len(x) for x in xs),
                        "against_runs": sum(len(y) for y in ys), "p_improve": p, "ci_lo": lo, "ci_hi": hi})  # fmt: skip
    return out


def improvement_table(rows: list[dict], tasks: list[str], against: str, name: str = "reward") -> list[str]:
    """summary.md's table of ``improvement_rows``: a row per reward, a column per benchmark task and ``all``."""
    rows = [r for r in rows if r["task"] in tasks or r["task"] == "all"]
    if not rows:
        return []
    cols = [*tasks, "all"]
    cell = {(r["reward"], r["task"]): f"{improvement_cell(r['p_improve'], r['ci_lo'], r['ci_hi'])} "
            f"({r['runs']} v {r['against_runs']})" for r in rows}  # fmt: skip
    return ["", f"Probability of improvement over {against} in final success (rliable's P(X > Y): the share of "
            f"(run, {against} run) pairs where the {name}'s run ends higher, ties counting half, averaged over "
            "tasks; 95 % stratified independent bootstrap interval; runs in brackets; above 0.5 with the interval "
            "above 0.5 is a reliable improvement; `all` pools the tasks without needing equal runs per task):", "",
            f"| {name} | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols),
            *(f"| {rw} | " + " | ".join(cell.get((rw, t), "—") for t in cols) + " |"
              for rw in sorted({r["reward"] for r in rows}))]  # fmt: skip


def write_curves(curves: dict, path: Path) -> None:
    """Every IQM curve point with its 95 % band and runs: the numbers behind curves.png."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["task", "reward", "step", "runs", "success_iqm", "band_lo", "band_hi"])
        for (task, reward), (steps, curve, band, runs) in sorted(curves.items()):
            for j, step in enumerate(steps):
                w.writerow([task, reward, int(step), sum(runs), round(float(curve[j]), 3), round(float(band[j, 0]), 3),
                            round(float(band[j, 1]), 3)])  # fmt: skip


def with_reference(
    groups: dict, reference: Path, rewards: list[str] | None = None
) -> tuple[dict, list[tuple[str, str]]]:
    """``groups`` plus the (task, reward) cells of ``reference`` (another results folder) that ``groups`` lacks, for
    the tasks ``groups`` ran (and only ``rewards``, if given): e.g. a study of one reward model sets the main
    benchmark's sparse runs beside its own without copying their files. Returns the merged groups and the cells
    read from ``reference``."""
    tasks = {t for t, _ in groups}
    extra = {
        k: v
        for k, v in collect(reference).items()
        if k[0] in tasks and k not in groups and (rewards is None or k[1] in rewards)
    }
    return groups | extra, sorted(extra)


def source(reference: Path | None, cells: list[tuple[str, str]], borrowed: list[tuple[str, str]]) -> dict:
    """summary.csv's ``source`` column (only with a reference folder): the folder a row's runs were read from,
    empty for this folder's own, ``mixed`` for an ``all`` row that pools both."""
    if reference is None:
        return {}
    n = sum(c in borrowed for c in cells)
    return {"source": "" if n == 0 else reference.name if n == len(cells) else f"mixed ({reference.name})"}


def summarise(
    root: Path,
    budget: int | None = None,
    bench_tasks: list[str] | None = None,
    reference: Path | None = None,
    reference_rewards: list[str] | None = None,
) -> list[dict]:
    """summary.csv, summary.md and curves.png (the benchmark tasks and ``all``) of every run under ``root``; runs
    are cut at ``budget`` and only steps every seed of a (task, reward) has reached count. A reward run on every one of ``bench_tasks``
    (default: every task there) also gets an ``all`` row: the IQM over all its runs of those tasks (rliable's
    aggregate), at the steps they share; calibration-only tasks then stay out of it. With ``reference`` (another
    results folder), the cells of ``root``'s tasks that ``root`` lacks (of ``reference_rewards``, default every
    reward) are read from there, and the table says so
    (``source`` column of summary.csv, a line under summary.md's table)."""
    groups, borrowed = collect(root), []
    if reference is not None:
        groups, borrowed = with_reference(groups, reference, reference_rewards)
    out, curves, mats = [], {}, {}
    for (task, reward), runs in sorted(groups.items()):
        steps = sorted(set.intersection(*[{r["step"] for r in rows} for rows in runs]))
        if budget is not None:
            steps = [s for s in steps if s <= budget]
        mats[(task, reward)] = (steps, success_matrix(runs, steps))
        row, curves[(task, reward)] = curve_row(task, reward, [mats[(task, reward)][1]], steps)
        out.append(row | final_return(runs, steps) | source(reference, [(task, reward)], borrowed))
    tasks = sorted(bench_tasks or {t for t, _ in groups})
    for reward in sorted({r for _, r in groups}):
        if len(tasks) < 2 or any((t, reward) not in mats for t in tasks):
            continue
        steps = sorted(set.intersection(*[set(mats[(t, reward)][0]) for t in tasks]))
        if not steps:
            continue
        per_task = [mats[(t, reward)][1][:, [mats[(t, reward)][0].index(s) for s in steps]] for t in tasks]
        row, curves[("all", reward)] = curve_row("all", reward, per_task, steps)
        returns = dict.fromkeys(("final_return_iqm", "return_ci_lo", "return_ci_hi"))  # returns: per task only
        out.append(row | returns | source(reference, [(t, reward) for t in tasks], borrowed))
    if not out:
        return out
    with (root / "summary.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(out[0]))
        w.writeheader()
        w.writerows(out)
    agent_suite = root.name == "rl-agent" or root.name.endswith("-agent")  # e.g. rl-pink-agent
    against = "sb3" if agent_suite else "sparse"
    name = "agent" if agent_suite else "reward"
    lines = [f"| task | {name} | seeds | budget | final success IQM [95 % CI] | final env return IQM [95 % CI] | "
             f"steps to 50 % | steps to 80 % | "
             f"IQM above {against}'s at every evaluation from the midpoint | final 95 % CIs apart from {against}'s | "
             f"95 % bands above {against}'s from step to the end |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    by_key = {(r["task"], r["reward"]): r for r in out}
    header, rest = lines[:], []
    for r in out:
        s50, s80 = (r[k] if r[k] is not None else "> budget" for k in ("steps_to_50", "steps_to_80"))
        seeds = (
            r["n_seeds"]
            if r["task"] != "all"
            else f"≥ {r['n_seeds']} per task, {sum(curves[('all', r['reward'])][3])} runs"
        )
        above, apart, since = versus(curves, by_key, r["task"], r["reward"], against)
        ret = (
            "—"
            if r["final_return_iqm"] is None or np.isnan(r["final_return_iqm"])
            else (f"{r['final_return_iqm']:.0f} [{r['return_ci_lo']:.0f}, {r['return_ci_hi']:.0f}]")
        )
        line = (f"| {r['task']} | {r['reward']} | {seeds} | {r['budget']} | {r['final_success_iqm']:.2f} "
                f"[{r['ci_lo']:.2f}, {r['ci_hi']:.2f}] | {ret} | {s50} | {s80} | {above} | {apart} | {since} |")  # fmt: skip
        (lines if r["task"] in tasks or r["task"] == "all" else rest).append(line)
    if borrowed:
        cells = ", ".join(f"{t} {r}" for t, r in borrowed)
        lines += ["", f"Read from `docs/results/{reference.name}` (runs of that folder, not this one's): {cells}."]
    finals = {k: m[:, -1] for k, (_, m) in mats.items()}
    improvement = improvement_rows(finals, tasks, against)
    lines += improvement_table(improvement, tasks, against, name)
    if improvement:
        with (root / "improvement.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(improvement[0]))
            w.writeheader()
            w.writerows(improvement)
    if rest:  # tasks outside the benchmark (calibration runs) in a table of their own
        lines += ["", "Other tasks (calibration; not in the `all` rows):", "", *header, *rest]
    lines += pair_table(curves, by_key, [*tasks, "all"], "rank2reward", "gail", finals)
    for variant in sorted({r for _, r in groups if is_variant(r)}):  # each against its parent, and gail's
        base = reward_variant(variant)[0]
        lines += pair_table(curves, by_key, [*tasks, "all"], variant, variant_parent(variant), finals)
        if base == "rank2reward":
            lines += pair_table(curves, by_key, [*tasks, "all"], variant, "gail" + variant.removeprefix(base), finals)
    (root / "summary.md").write_text("\n".join(lines) + "\n")
    write_curves(curves, root / "curves.csv")
    # the benchmark tasks' curves; a folder that ran none of them (e.g. a study on one task) plots what it ran
    shown = {k: v for k, v in curves.items() if k[0] in tasks or k[0] == "all"} or curves
    plot(shown, root / "curves.png", against)
    verdicts = {k: f"final {versus(curves, by_key, *k, against)[1]}" for k in shown}
    for r in improvement:  # and the probability of improvement, where it has an interval
        if (r["task"], r["reward"]) in verdicts and r["ci_lo"] is not None:
            verdicts[(r["task"], r["reward"])] += f", P(>) {r['p_improve']:.2f} [{r['ci_lo']:.2f}, {r['ci_hi']:.2f}]"
    plot_against(shown, verdicts, root / f"curves-vs-{against}.png", against)
    return out
