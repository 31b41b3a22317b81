"""Figures: a run's learning curve and the encoder comparison (the paper's Figures 4/5 analog)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_run_curve(rows: list[dict], baseline: dict | None, path: Path, title: str,
                   train_rows: list[dict] | None = None) -> None:
    """Eval success rate and return against env steps, with the random policy measured in the same run as a line.

    `train_rows` (train_episodes.csv) adds the training episodes' return, faint: they use the stochastic actor (and,
    for DoorOpen under the paper preset, the curriculum's partly open door), so they show a trend, not the evaluation."""
    plt = _pyplot()
    steps = np.array([float(r["env_steps"]) for r in rows])
    success = np.array([float(r["eval_success_rate"]) for r in rows])
    returns = np.array([float(r["eval_return_mean"]) for r in rows])
    spread = np.array([float(r["eval_return_std"] or 0) for r in rows])
    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    ax_s.plot(steps, success, "o-", color="C0", label="SLAC (deterministic actor)")
    ax_r.plot(steps, returns, "o-", color="C0", label="SLAC (deterministic actor)")
    ax_r.fill_between(steps, returns - spread, returns + spread, color="C0", alpha=0.2)
    for column, style, color, label in (("stochastic_success_rate", "s--", "C1", "SLAC (sampled actions, same seeds)"),
                                        ("train_success_rate", "^:", "C2", "training episodes since the last eval")):
        points = [(float(r["env_steps"]), float(r[column])) for r in rows if r.get(column) not in (None, "")]
        if points:
            ax_s.plot(*zip(*points), style, color=color, ms=4, label=label)
    if train_rows:
        train_steps = np.array([float(r["env_steps"]) for r in train_rows])
        train_returns = np.array([float(r["episode_return"]) for r in train_rows])
        ax_r.plot(train_steps, train_returns, ".", color="0.6", ms=3, label="training episodes")
    if baseline:
        ax_s.axhline(baseline["success_rate"], color="C3", ls="--", label="random policy (this run)")
        ax_r.axhline(baseline["return_mean"], color="C3", ls="--", label="random policy (this run)")
    ax_s.set(xlabel="env steps", ylabel="eval success rate", ylim=(-0.03, 1.03), title="success")
    _score_axis(ax_s)
    ax_r.set(xlabel="env steps", ylabel="return (eval: mean ± std)", title="return")
    for ax in (ax_s, ax_r):
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_comparison(curves: dict, path: Path, metric: str = "eval_success_rate", random_levels: dict | None = None,
                    references: dict | None = None, styles: dict | None = None) -> None:
    """`curves[task][encoder]` = list of per-seed (steps, values) arrays; mean ± std across seeds on a shared grid.

    ``random_levels[task]``: the random policy's value, a dashed line. ``references[task][encoder]``: (steps, value)
    points of another source (the seed paper's), hollow markers in the encoder's colour. ``styles[encoder]``:
    (colour, line style); a curve without one takes the next unused colour and a solid line."""
    plt = _pyplot()
    tasks = list(curves)
    extra_artists = []  # what the saved canvas must hold beside the panels
    fig, axes = plt.subplots(1, len(tasks), figsize=(5 * len(tasks), 4.6), squeeze=False, constrained_layout=True)
    styles = dict(styles or {})  # an encoder keeps its style in every panel
    renderer, share = fig.canvas.get_renderer(), fig.bbox.width / len(tasks)  # a legend fits within its share
    for ax, task in zip(axes[0], tasks):
        references_drawn = set()
        for encoder, runs in curves[task].items():
            grid, values = align_seeds(runs)
            if grid.size == 0:
                continue
            colour, line = styles.setdefault(encoder, (f"C{len(styles)}", "-"))
            mean, std = values.mean(0), values.std(0)
            ax.plot(grid, mean, marker="o", ls=line, ms=3, color=colour, label=f"{encoder} (n={len(runs)})")
            ax.fill_between(grid, mean - std, mean + std, color=colour, alpha=0.2)
            points = tuple(((references or {}).get(task) or {}).get(encoder) or ())
            # once per panel: fusion_seed's points are fusion's (the paper has one model), and a second colour on the
            # same diamonds would hide the first
            if points and points not in references_drawn:
                x, y = zip(*points)
                ax.plot(x, y, "D", ms=7, mfc="none", mec=colour, mew=1.5)
                references_drawn.add(points)
        if references_drawn:  # one legend entry, in grey, for every encoder's points
            ax.plot([], [], "D", ms=7, mfc="none", mec="0.4", mew=1.5, label="seed paper: 50 % / 80 % first reached")
        if (random_levels or {}).get(task) is not None:
            ax.axhline(random_levels[task], color="0.4", ls="--", lw=1, label="random policy")
        ax.set(title=task, xlabel="env steps", ylabel=metric.replace("_", " "))
        if metric == "eval_success_rate":
            ax.set_ylim(-0.03, 1.03)
            # the seed paper's axis: score = 25 x success rate
            extra_artists.append(_score_axis(ax))
        ax.grid(alpha=0.3)
        # below the panel: inside it the legend would hide the late evaluations and the seed paper's points; in as
        # many columns (3 at most) as fit the panel's share of the figure, so that neighbouring legends do not overlap
        for ncol in (3, 2, 1):
            if ax.get_legend():
                ax.get_legend().remove()
            legend = ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol, frameon=False)
            if legend.get_window_extent(renderer).width <= share:
                break
        # out of the layout, so that a legend wider than its panel does not squeeze the panel; the saved canvas
        # grows to hold it instead
        legend.set_in_layout(False)
        extra_artists.append(legend)
    # a list of extra artists replaces matplotlib's default one, so the score axes are named too: without them the
    # rightmost panel's score label is cut off wherever no legend reaches past it
    fig.savefig(path, dpi=110, bbox_inches="tight", bbox_extra_artists=extra_artists, pad_inches=0.1)
    plt.close(fig)


def _score_axis(ax):
    """The seed paper's score (25 x success rate) as a second y axis beside a success-rate axis; returns it."""
    from vt_robosuite.app.rollout import SCORE_PER_SUCCESS as k

    score = ax.secondary_yaxis("right", functions=(lambda x: k * x, lambda y: y / k))
    score.set_ylabel("score (25 x success)")
    return score


def align_seeds(runs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Put seeds on the eval steps of the shortest run (linear interpolation), so mean/std are taken pointwise."""
    runs = [(np.asarray(s, float), np.asarray(v, float)) for s, v in runs if len(s)]
    if not runs:
        return np.array([]), np.zeros((0, 0))
    reference = min(runs, key=lambda r: r[0][-1])[0]
    return reference, np.stack([np.interp(reference, s, v) for s, v in runs])
