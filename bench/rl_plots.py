"""The RL benchmark's figures: every reward's IQM curve per task (curves.png), and each reward against the
reference in a panel of its own (curves-vs-sparse.png)."""

from __future__ import annotations

import textwrap
from pathlib import Path


def panel_tasks(curves: dict) -> list[str]:
    """The panels' tasks: the tasks in order, then ``all`` where there is one."""
    return sorted({t for t, _ in curves if t != "all"}) + (["all"] if any(t == "all" for t, _ in curves) else [])


def reward_colours(names: list[str], reference: str) -> dict:
    """One colour per reward, the same in every panel of a figure: tab10's ten strong colours first, then their light shades, the
    reference (``sparse``; ``sb3`` in the agent suite) black."""
    import matplotlib.pyplot as plt

    others = [r for r in names if r != reference]
    cmap = plt.get_cmap("tab20")  # its even entries are tab10's strong colours, the odd ones their light shades
    order = [*range(0, 20, 2), *range(1, 20, 2)]
    return {r: cmap(order[i % 20]) for i, r in enumerate(others)} | {reference: (0.0, 0.0, 0.0, 1.0)}


def plot(curves: dict, path: Path, reference: str = "sparse") -> None:
    """Every reward's IQM curve with its 95 % band, one panel per task (and ``all``); the reference dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = panel_tasks(curves)
    colour = reward_colours(sorted({r for _, r in curves}), reference)
    cols = min(3, len(tasks))
    rows = -(-len(tasks) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
    for (task, reward), (steps, curve, band, runs) in sorted(curves.items()):
        ax = axes.flat[tasks.index(task)]
        ref = reward == reference
        ax.plot(steps, curve, label=f"{reward} (n={sum(runs)})", color=colour[reward], ls="--" if ref else "-",
                lw=2 if ref else 1.3, zorder=3 if ref else 2)  # fmt: skip
        ax.fill_between(steps, band[:, 0], band[:, 1], color=colour[reward], alpha=0.12)
        ax.set_title("all tasks (IQM over every run)" if task == "all" else task)
        ax.set_xlabel("env steps")
        ax.set_ylabel("success rate (IQM over seeds)")
        ax.set_ylim(-0.03, 1.03)
    for i, ax in enumerate(axes.flat):
        if i < len(tasks):
            ax.legend(fontsize=6.5, loc="upper left", framealpha=0.8)
        else:
            ax.set_axis_off()
    fig.suptitle("SAC success rate, IQM over seeds with 95 % stratified bootstrap bands", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_against(curves: dict, verdicts: dict, path: Path, reference: str = "sparse") -> None:
    """The issue's comparison one pair at a time: a row per reward, a column per task (and ``all``), each panel
    that reward's IQM curve and 95 % band over the reference's (grey, dashed), titled with the final intervals'
    verdict and the probability of improvement (``verdicts[(task, reward)]``, a line of text)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = panel_tasks(curves)
    rewards = sorted({r for _, r in curves if r != reference})
    if not rewards or not any((t, reference) in curves for t in tasks):
        return
    fig, axes = plt.subplots(len(rewards), len(tasks), figsize=(2.6 * len(tasks), 1.75 * len(rewards)),
                             squeeze=False, sharex=True, sharey=True)  # fmt: skip
    for i, reward in enumerate(rewards):
        for j, task in enumerate(tasks):
            ax = axes[i, j]
            if (task, reward) not in curves:
                ax.text(0.5, 0.5, "not run", ha="center", va="center", fontsize=7, color="0.5", transform=ax.transAxes)
            for name, ls, c in ((reference, "--", "0.35"), (reward, "-", "tab:blue")):
                if (task, name) not in curves:
                    continue
                steps, curve, band, runs = curves[(task, name)]
                ax.plot(steps, curve, ls=ls, color=c, lw=1.3)
                ax.fill_between(steps, band[:, 0], band[:, 1], color=c, alpha=0.18)
            head = ("all tasks" if task == "all" else task) + "\n" if i == 0 else ""
            if (task, reward) in curves:
                n = sum(curves[(task, reward)][3])
                ax.set_title(f"{head}n={n}, {verdicts.get((task, reward), '—')}", fontsize=6)
            elif head:
                ax.set_title(head, fontsize=6.5)
            ax.set_ylim(-0.03, 1.03)
            ax.tick_params(labelsize=6)
            if j == 0:
                ax.set_ylabel(reward, fontsize=6.5)
    title = f"each reward (blue) against {reference} (grey, dashed): success IQM over seeds, 95 % bands; x: env steps"
    # about 14 characters an inch at 8 pt: wrapped, or a figure of one or two tasks cuts the title at both edges
    lines = textwrap.wrap(title, width=int(14 * fig.get_figwidth()))
    fig.suptitle("\n".join(lines), fontsize=8, y=0.998, va="top")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.06 * len(lines) / fig.get_figheight()))
    fig.savefig(path, dpi=110)
    plt.close(fig)
