"""The comparison's table: per task, encoder and occlusion level, env steps to 50% / 80% success (each seed's first
evaluation at or above it: mean ± std over the seeds that got there) beside the seed paper's, final success pooled
over seeds with its 95% interval, the paper's score, wall clock per 1k env steps and parameters, as rows
(comparison.csv) and markdown (comparison.md); and a line per run (comparison.runs.md): how far it got, its wall clock
per env step while learning and the machine that ran it last. `compare.py` runs the grid and collects each cell's
results for it."""

from __future__ import annotations

import numpy as np

from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION

THRESHOLDS = (0.5, 0.8)
# "Late success" pools each seed's last five evaluations (50 episodes at the presets' 10): whether a success holds,
# which the last evaluation alone answers with an interval of about ±0.3
LATE_EVALUATIONS = 5
# The seed paper's curves (its Figs. 4 and 5: seed 0, the original PyBullet benchmark): the env steps at which its
# score first reaches 12.5 and 20 (50 % and 80 % success), read off the figures. Its "ours" is the model of its text
# (our `fusion`) and of its published code (`fusion_seed`) alike; the input ablations have no row there.
SEED_PAPER_STEPS = {
    ("DoorOpen-v0", "fusion"): (24_500, 30_400), ("DoorOpen-v0", "poe"): (32_400, 35_000),
    ("DoorOpen-v0", "vtt"): (35_000, 40_400), ("DoorOpen-v0", "concat"): (34_200, 46_600),
    ("PegInsertion-v0", "fusion"): (26_200, 30_800), ("PegInsertion-v0", "poe"): (31_400, 32_700),
    ("PegInsertion-v0", "vtt"): (34_800, 40_600), ("PegInsertion-v0", "concat"): (34_200, 46_800),
}


def seed_paper_steps(task: str, encoder: str, occlusion: str = DEFAULT_OCCLUSION) -> tuple[int, int] | None:
    """The seed paper's env steps to 50 % and 80 % for this task and encoder (None where it has no curve: it has
    no occluders)."""
    if occlusion != DEFAULT_OCCLUSION:
        return None
    return SEED_PAPER_STEPS.get((task, "fusion" if encoder == "fusion_seed" else encoder))


def condition_label(encoder: str, occlusion: str) -> str:
    """A curve's and a row's name: the encoder, and the occlusion level where there is one."""
    return encoder if occlusion == DEFAULT_OCCLUSION else f"{encoder}, occlusion {occlusion}"


def steps_to(threshold: float, grid: np.ndarray, mean: np.ndarray) -> float | None:
    """The first evaluation step at which ``mean`` (one seed's curve, or the seed mean) reaches ``threshold``."""
    hit = np.nonzero(mean >= threshold)[0]
    return float(grid[hit[0]]) if hit.size else None


def steps_to_over_seeds(threshold: float, curves: list[tuple[np.ndarray, np.ndarray]]) -> dict:
    """Each seed's steps to ``threshold``: mean and std over the seeds that reached it, and how many did."""
    hits = [h for h in (steps_to(threshold, steps, success) for steps, success in curves) if h is not None]
    return {"mean": float(np.mean(hits)) if hits else None, "std": float(np.std(hits)) if hits else None,
            "reached": len(hits), "seeds": len(curves)}


def pooled_success(evaluations: list[tuple[float, int]]) -> tuple[float, float, float]:
    """Evaluations (success rate, episodes) pooled as one binomial sample: rate and 95% Wilson interval."""
    from vt_robosuite.app.stats import wilson_interval

    successes = sum(round(rate * episodes) for rate, episodes in evaluations)
    trials = sum(episodes for _, episodes in evaluations)
    if trials == 0:
        return float("nan"), float("nan"), float("nan")
    low, high = wilson_interval(successes, trials)
    return successes / trials, low, high


def _late(result: dict) -> list[tuple[float, int]]:
    """A run's last evaluations: (success rate, episodes) of each."""
    return list(zip(result["success"], result["episodes"]))[-LATE_EVALUATIONS:]


def random_levels(results: dict) -> dict:
    """The random policy's success rate per (task, occlusion level, seed), the mean over the runs that measured it:
    its episodes depend on those three (and the preset, one per grid), not on the encoder; their physics depends on
    the CPU, so runs on different machines can measure different levels."""
    measured = {}
    for cell, result in results.items():
        if result.get("random") is not None:
            measured.setdefault((cell.task, cell.occlusion, cell.seed), []).append(result["random"])
    return {key: float(np.mean(rates)) for key, rates in measured.items()}


def conditions(results: dict, tasks: list[str], encoders: list[str], occlusions: list[str]):
    """(task, encoder, occlusion, its cells with results) in the table's order, for every condition with any."""
    for task, encoder, occlusion in ((t, e, o) for t in tasks for e in encoders for o in occlusions):
        if cells := [c for c in results if (c.task, c.encoder, c.occlusion) == (task, encoder, occlusion)]:
            yield task, encoder, occlusion, cells


def table_rows(results: dict, tasks: list[str], encoders: list[str],
               occlusions: list[str] = (DEFAULT_OCCLUSION,)) -> list[dict]:
    """A row per task, encoder and occlusion level with results (``results``: cell -> compare's result; a cell has
    task, encoder, seed and occlusion)."""
    from vt_robosuite.app.plots import align_seeds
    from vt_robosuite.app.rollout import SCORE_PER_SUCCESS

    random = random_levels(results)  # a run that did not record its level takes the others' on the same episodes
    rows = []
    for task, encoder, occlusion, cells in conditions(results, tasks, encoders, occlusions):
        curves = [(results[c]["steps"], results[c]["success"]) for c in cells]
        grid, _ = align_seeds(curves)
        finals = np.array([results[c]["success"][-1] for c in cells])
        pooled, low, high = pooled_success([(results[c]["success"][-1], results[c]["episodes"][-1]) for c in cells])
        late, late_low, late_high = pooled_success([evaluation for c in cells for evaluation in _late(results[c])])
        row = {"task": task, "encoder": encoder, "occlusion": occlusion, "seeds": len(cells),
               "finished": sum(results[c]["finished"] for c in cells), "env_steps": int(grid[-1])}
        paper = seed_paper_steps(task, encoder, occlusion) or (None,) * len(THRESHOLDS)
        for threshold, paper_steps in zip(THRESHOLDS, paper):
            hit = steps_to_over_seeds(threshold, curves)
            key = f"steps_to_{int(threshold * 100)}pct"
            row.update({f"{key}_mean": hit["mean"], f"{key}_std": hit["std"], f"{key}_reached": hit["reached"],
                        f"seed_paper_{key}": paper_steps})
        randoms = [results[c]["random"] if results[c].get("random") is not None  # its own level first
                   else random.get((task, occlusion, c.seed)) for c in cells]
        randoms = [rate for rate in randoms if rate is not None]
        row.update(final_success_mean=float(finals.mean()), final_success_std=float(finals.std()),
                   final_success_pooled=pooled, final_success_ci_low=low, final_success_ci_high=high,
                   late_success_pooled=late, late_success_ci_low=late_low, late_success_ci_high=late_high,
                   random_success_rate=float(np.mean(randoms)) if randoms else None,
                   final_score=SCORE_PER_SUCCESS * float(finals.mean()),
                   wall_s_per_1k_steps=float(np.mean([results[c]["wall_per_1k"] for c in cells])),
                   parameters=next((results[c]["params"] for c in cells if results[c]["params"]), None))
        rows.append(row)
    return rows


def learning_seconds_per_step(rows: list[dict]) -> float | None:
    """A run's wall-clock seconds per env step while it learns, evaluations included: from its first evaluation
    after the actor-critic updates began to its last (None: fewer than two of those). Unlike the whole run's rate
    it leaves out the random steps (cheap) and the model's pre-training (dear), so that an unfinished run's rate
    reads like a finished one's."""
    learning = [r for r in rows if float(r.get("actor_critic_updates") or 0) > 0]
    if len(learning) < 2:
        return None
    first, last = learning[0], learning[-1]
    span = float(last["env_steps"]) - float(first["env_steps"])
    return (float(last["wall_time_s"]) - float(first["wall_time_s"])) / span if span > 0 else None


def run_rows(results: dict, tasks: list[str], encoders: list[str],
             occlusions: list[str] = (DEFAULT_OCCLUSION,)) -> list[dict]:
    """A row per run (cell) in the table's order, seeds ascending: the env steps it reached of how many, whether
    it finished, its wall clock while learning (``learning_seconds_per_step``) and the machine that ran it last."""
    rows = []
    for *_, cells in conditions(results, tasks, encoders, occlusions):
        for cell in sorted(cells, key=lambda c: c.seed):
            facts = results[cell].get("facts") or {}
            rows.append({"run": cell.name, "env_steps": int(results[cell]["steps"][-1]),
                         "target_env_steps": facts.get("target_env_steps"), "finished": results[cell]["finished"],
                         "learning_s_per_env_step": learning_seconds_per_step(results[cell].get("rows") or []),
                         "hardware": facts.get("hardware")})
    return rows


def runs_markdown(rows: list[dict]) -> str:
    lines = ["| run | env steps | finished | s / env step while learning | machine (the last to run it) |",
             "|---|---|---|---|---|"]
    for r in rows:
        target = f" of {r['target_env_steps']:,}" if r["target_env_steps"] else ""
        rate = "-" if r["learning_s_per_env_step"] is None else f"{r['learning_s_per_env_step']:.2f}"
        machine = r["hardware"] or "not recorded"
        lines.append(f"| {r['run']} | {r['env_steps']:,}{target} | {'yes' if r['finished'] else 'no'} | {rate} | "
                     f"{machine} |")
    return "\n".join(lines) + (
        "\n\nS / env step while learning: wall clock from a run's first evaluation after its actor-critic updates "
        "began to its last, evaluations included, over the env steps between them (its CSV's wall_time_s). Runs "
        "that shared a machine with other runs, or ran on another kind of CPU, are slower or faster for that: "
        "compare like with like. Machine: the CPU and torch threads of the process that finished the run, or that "
        "wrote an unfinished run's latest checkpoint; a run can have resumed on another machine.\n")


def markdown_table(rows: list[dict]) -> str:
    def steps(row, key):
        if not row[f"{key}_reached"]:
            return "not reached"
        return f"{row[f'{key}_mean']:,.0f} ± {row[f'{key}_std']:,.0f} ({row[f'{key}_reached']}/{row['seeds']})"

    def seed_paper(row):
        paper = [row[f"seed_paper_steps_to_{int(t * 100)}pct"] for t in THRESHOLDS]
        return "-" if None in paper else " / ".join(f"~{steps / 1000:.1f}k" for steps in paper)

    def interval(row, key="final"):
        low, high = row[f"{key}_success_ci_low"], row[f"{key}_success_ci_high"]
        return "?" if np.isnan(low) else f"[{low:.2f}, {high:.2f}]"

    lines = ["| task | encoder | seeds (finished) | env steps | steps to 50% | steps to 80% | seed paper: 50% / 80% | "
             f"final success (mean ± std) | 95% interval | late success (last {LATE_EVALUATIONS} evaluations) | "
             "random policy | score (25 x success) | wall-clock s / 1k env steps | parameters |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        params = f"{r['parameters'] / 1e6:.2f} M" if r["parameters"] else "?"
        random_policy = "?" if r["random_success_rate"] is None else f"{r['random_success_rate']:.2f}"
        lines.append(f"| {r['task']} | {condition_label(r['encoder'], r['occlusion'])} | {r['seeds']} "
                     f"({r['finished']}) | {r['env_steps']:,} | "
                     f"{steps(r, 'steps_to_50pct')} | {steps(r, 'steps_to_80pct')} | {seed_paper(r)} | "
                     f"{r['final_success_mean']:.2f} ± {r['final_success_std']:.2f} | {interval(r)} | "
                     f"{r['late_success_pooled']:.2f} {interval(r, 'late')} | "
                     f"{random_policy} | {r['final_score']:.1f} | {r['wall_s_per_1k_steps']:.1f} | {params} |")
    return "\n".join(lines) + (
        "\n\nSteps to X%: each seed's first evaluation at or above X% success (deterministic actor), mean ± std over "
        "the seeds that got there (how many of all seeds). The 95% interval (Wilson) pools every seed's last "
        "evaluation episodes. Late success: every seed's last evaluations pooled, with their 95% interval: whether a "
        "success held. Random policy: its success rate on the same evaluation episodes (uniform actions, "
        "measured at the start of each run, mean over seeds; the episodes are the same for every encoder, but the "
        "level can differ between kinds of CPU, since contact lets floating-point differences grow: docs/envs.md, "
        "Determinism). Score: the seed paper's metric, 25 x the mean final success rate. Seed paper: the env steps "
        "at which its curve (Figs. 4 and 5, seed 0, on the original PyBullet benchmark) first reaches 50% and 80%, "
        "read off the figures; its model is our fusion (its text) and fusion_seed (its published code).\n")
