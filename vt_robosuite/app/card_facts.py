"""What a model card says about a checkpoint, read from the files vt-slac train, vt-slac eval, lerobot-train and
lerobot-eval write in and around its folder (docs/hub.md lists them and which wins). Nothing is estimated: a value
no file reports stays None. `vt_robosuite.app.cards` renders these facts.
"""

from __future__ import annotations

import csv
import json
import shlex
from dataclasses import dataclass, field
from pathlib import Path

from vt_robosuite.app.checkpoint import MANIFEST
from vt_robosuite.app.metrics import EVAL_CSV
from vt_robosuite.app.report import CURVE_FILE, SUMMARY_FILE
from vt_robosuite.app.run_config import RUN_FILE
from vt_robosuite.app.stats import wilson_interval

CURVE_IMAGE_IN_REPO = "learning_curve.png"

# Where the card's numbers come from (see docs/hub.md). Files next to config.json win over the run folder's.
# `vt-slac eval --json DIR/eval_summary.json` (the name docs/hub.md gives), lerobot-eval's own summary
EVAL_SUMMARY_FILES = ("eval_summary.json", "eval_info.json")
CURVE_FILES = (CURVE_FILE, CURVE_IMAGE_IN_REPO)  # a run's own, or a pulled policy's
LEROBOT_TRAIN_CONFIG = "train_config.json"  # lerobot-train's resolved config
RUN_FOLDER_SEARCH_DEPTH = 3  # <run>/checkpoints/<step>/pretrained_model -> <run>
ONLINE_DATA = "none: collected online in the simulator by `vt-slac train`"


@dataclass
class ModelCardFacts:
    """What a model card says about a checkpoint; None means the checkpoint's files did not report it."""

    policy_type: str | None = None
    task: str | None = None
    encoder: str | None = None
    env_steps: int | None = None
    gradient_updates: int | None = None
    wall_time_s: float | None = None
    hardware: str | None = None
    device: str | None = None
    seed: int | None = None
    dataset: str | None = None
    train_command: str | None = None
    eval_episodes: int | None = None
    eval_successes: int | None = None
    eval_success_rate: float | None = None
    eval_ci95: tuple[float, float] | None = None
    eval_flags: str | None = None  # `vt-slac eval` flags of the reported evaluation, rendered with the repo id
    curve_image: Path | None = None
    resolved_config: Path | None = None  # the run's full resolved config, uploaded beside the card
    image_size: int | None = None  # camera side the policy expects (lerobot-eval needs --env.camera_size)
    sources: list[str] = field(default_factory=list)  # the files the facts came from, shown in the card


def read_json_object(path: Path) -> dict | None:
    """The JSON object in ``path``; None when the file is missing, unreadable or not an object."""
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def _as_int(value) -> int | None:
    try:
        return int(float(value))
    except (TypeError, ValueError):
        return None


def _as_float(value) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def find_run_folder(policy_dir: Path) -> Path | None:
    """The training run a pretrained-policy folder belongs to: itself or the nearest of its 3 parents holding
    `run.json` or `metrics.csv` (vt-slac train lays out <run>/checkpoints/<step>/pretrained_model); None if none."""
    policy_dir = Path(policy_dir).resolve()
    for candidate in [policy_dir, *policy_dir.parents][: RUN_FOLDER_SEARCH_DEPTH + 1]:
        if (candidate / RUN_FILE).is_file() or (candidate / EVAL_CSV).is_file():
            return candidate
    return None


def collect_model_card_facts(policy_dir: Path) -> ModelCardFacts:
    """Read what a checkpoint reports about itself; see docs/hub.md. All files are optional but config.json, and an
    earlier source wins over a later one for the same fact:

    1. `config.json` (LeRobot policy config): `type`, `encoder`, `device`, `image_size`.
    2. `train_config.json` next to config.json (lerobot-train): dataset.repo_id, env.task, seed; the gradient
       updates are the checkpoint folder's name (`<out>/checkpoints/000500/pretrained_model`).
    3. `../manifest.json` (a vt-slac train checkpoint): meta.env_steps / task / encoder / seed of this checkpoint.
    4. The run folder (`find_run_folder`): `run.json` (task, encoder, seed, device); `summary.json` (end of run:
       counters, final_eval, hardware) and the `metrics.csv` row, each only when its env_steps are this
       checkpoint's, so an earlier checkpoint never borrows the final numbers.
    5. Evaluation: `eval_summary.json` (`vt-slac eval --json`) or `eval_info.json` (lerobot-eval) next to
       config.json, else in the run folder; else the matching summary.json final_eval or metrics.csv row.
    6. Learning curve: `curve.png` (vt-slac train) or `learning_curve.png` (a pulled policy) next to config.json,
       else in the run folder.

    Nothing is estimated: a value no file reports stays None and the card prints "not reported". The 95% interval
    is the one a file reports, or the Wilson interval of the reported successes and episodes.
    """
    policy_dir = Path(policy_dir)
    facts = ModelCardFacts()

    def take(source: Path, **values):
        used = False
        for name, value in values.items():
            if value not in (None, "") and getattr(facts, name) in (None, ""):
                setattr(facts, name, value)
                used = True
        if used and str(source) not in facts.sources:
            facts.sources.append(str(source))

    run_dir = find_run_folder(policy_dir)
    folders = [policy_dir] + ([run_dir] if run_dir is not None and run_dir != policy_dir.resolve() else [])

    config = read_json_object(policy_dir / "config.json") or {}
    take(policy_dir / "config.json", policy_type=config.get("type"), encoder=config.get("encoder"),
         device=config.get("device"), image_size=_as_int(config.get("image_size")))
    if (lerobot := read_json_object(policy_dir / LEROBOT_TRAIN_CONFIG)) is not None:
        # lerobot-train names each checkpoint folder by its optimizer step (<out>/checkpoints/000500/pretrained_model);
        # the config's `steps` is the planned total, not this checkpoint's.
        step_folder = policy_dir.resolve().parent.name
        take(policy_dir / LEROBOT_TRAIN_CONFIG, dataset=(lerobot.get("dataset") or {}).get("repo_id"),
             task=(lerobot.get("env") or {}).get("task"), seed=_as_int(lerobot.get("seed")),
             gradient_updates=int(step_folder) if step_folder.isdigit() else None)
    manifest_path = policy_dir.resolve().parent / MANIFEST
    if (manifest := read_json_object(manifest_path)) is not None and isinstance(manifest.get("meta"), dict):
        meta = manifest["meta"]
        take(manifest_path, env_steps=_as_int(meta.get("env_steps")), task=meta.get("task"),
             encoder=meta.get("encoder"), seed=_as_int(meta.get("seed")))

    def same_checkpoint(env_steps) -> bool:
        return facts.env_steps is None or _as_int(env_steps) == facts.env_steps

    matched_eval: tuple[Path, dict] | None = None  # the run's own evaluation at this checkpoint, if any
    if run_dir is not None:
        if (run := read_json_object(run_dir / RUN_FILE)) is not None:
            take(run_dir / RUN_FILE, task=run.get("task"), encoder=run.get("encoder"), seed=_as_int(run.get("seed")),
                 device=run.get("device"), hardware=run.get("hardware"), dataset=run.get("dataset") or ONLINE_DATA,
                 train_command=_vt_train_command(run), resolved_config=run_dir / RUN_FILE)
        summary = read_json_object(run_dir / SUMMARY_FILE)
        counters = (summary or {}).get("counters") or {}
        if summary is not None and same_checkpoint(counters.get("env_steps")):
            take(run_dir / SUMMARY_FILE, env_steps=_as_int(counters.get("env_steps")),
                 gradient_updates=_as_int(counters.get("model_updates")),
                 wall_time_s=_as_float(counters.get("wall_time_s")), hardware=summary.get("hardware"))
            final = summary.get("final_eval")
            if isinstance(final, dict) and same_checkpoint(final.get("env_steps")):
                matched_eval = (run_dir / SUMMARY_FILE, final)
        if (run_dir / EVAL_CSV).is_file():
            with open(run_dir / EVAL_CSV, newline="") as handle:
                rows = [r for r in csv.DictReader(handle) if same_checkpoint(r.get("env_steps"))]
            if rows:
                row = rows[-1]
                take(run_dir / EVAL_CSV, env_steps=_as_int(row.get("env_steps")),
                     gradient_updates=_as_int(row.get("model_updates")), wall_time_s=_as_float(row.get("wall_time_s")))
                if matched_eval is None and row.get("eval_success_rate") not in (None, ""):
                    rate, episodes = _as_float(row["eval_success_rate"]), _as_int(row.get("eval_episodes"))
                    matched_eval = (run_dir / EVAL_CSV, {
                        "success_rate": rate, "episodes": episodes,
                        "successes": round(rate * episodes) if rate is not None and episodes else None})

    for folder in folders:
        found = next(((folder / n, _eval_summary(d)) for n in EVAL_SUMMARY_FILES
                      if (d := read_json_object(folder / n)) is not None), None)
        if found is not None:
            _take_eval(facts, *found, take)
            break
    if facts.eval_success_rate is None and matched_eval is not None:
        _take_eval(facts, *matched_eval, take)
    for folder in folders:
        image = next((folder / n for n in CURVE_FILES if (folder / n).is_file()), None)
        if image is not None:
            take(image, curve_image=image)
            break
    return facts


def _vt_train_command(run: dict) -> str | None:
    """The `vt-slac train` command that rebuilds a run.json: its flags plus a `--set` for every schedule or SLAC
    field that differs from what those flags alone resolve to (asked of the app's own `build_run_config`)."""
    if not all(run.get(k) not in (None, "") for k in ("task", "encoder", "seed", "preset")):
        return None
    schedule = run.get("schedule") or {}
    words = ["vt-slac", "train", "--task", run["task"], "--encoder", run["encoder"], "--seed", str(run["seed"]),
             "--preset", run["preset"]]
    if schedule.get("total_env_steps"):
        words += ["--steps", str(schedule["total_env_steps"])]
    if run.get("device"):
        words += ["--device", run["device"]]
    if run.get("wandb"):
        words.append("--wandb")
    try:
        from vt_robosuite.app.run_config import build_run_config

        base = json.loads(build_run_config(run["task"], run["encoder"], int(run["seed"]), run["preset"],
                                           run.get("device") or "cpu", schedule.get("total_env_steps")).to_json())
    except Exception:  # an older or newer run.json than this app understands: the flags alone, run.json has the rest
        return shlex.join(words)
    for section in ("schedule", "slac"):
        for key, value in sorted((run.get(section) or {}).items()):
            if key not in ("total_env_steps", "slac_overrides", "encoder") and base[section].get(key) != value:
                words += ["--set", f"{section}.{key}={_flag_value(value)}"]
    return shlex.join(words)


def _flag_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))


def _eval_summary(data: dict) -> dict:
    """An evaluation summary in the card's terms; lerobot-eval's `eval_info.json` gives `overall.pc_success` (a
    percentage) and `overall.n_episodes`, and the per-episode `successes` under `per_task`."""
    overall = data.get("overall")
    if not isinstance(overall, dict) or "pc_success" not in overall:
        return data
    per_episode = [s for task in data.get("per_task") or [] for s in (task.get("metrics") or {}).get("successes", [])]
    episodes = _as_int(overall.get("n_episodes")) or len(per_episode) or None
    successes = sum(bool(s) for s in per_episode) if per_episode and len(per_episode) == episodes else None
    return {"episodes": episodes, "successes": successes, "success_rate": _as_float(overall["pc_success"]) / 100}


def _take_eval(facts: ModelCardFacts, source: Path, summary: dict, take) -> None:
    """An evaluation as `vt-slac eval` and vt-slac train's final evaluation write it (episodes, successes,
    success_rate, success_ci95), or lerobot-eval's after `_eval_summary`; the Wilson interval where none is given."""
    episodes, successes = _as_int(summary.get("episodes")), _as_int(summary.get("successes"))
    rate = _as_float(summary.get("success_rate"))
    if rate is None and successes is not None and episodes:
        rate = successes / episodes
    interval = summary.get("success_ci95")
    if isinstance(interval, (list, tuple)) and len(interval) == 2:
        interval = (float(interval[0]), float(interval[1]))
    elif successes is not None and episodes:
        interval = wilson_interval(successes, episodes)
    else:
        interval = None
    take(source, task=summary.get("task"), eval_episodes=episodes, eval_successes=successes,
         eval_success_rate=rate, eval_ci95=interval, eval_flags=_vt_eval_flags(summary))


def _vt_eval_flags(summary: dict) -> str | None:
    """The `vt-slac eval` flags that produced a `vt-slac eval --json` summary (it records task, episodes, seed and
    occlusion); the card puts them after `--policy.path <repo id>`."""
    if not all(summary.get(k) not in (None, "") for k in ("policy", "task", "episodes", "seed")):
        return None
    words = ["--task", str(summary["task"]), "--episodes", str(summary["episodes"]), "--seed", str(summary["seed"])]
    if summary.get("occlusion") not in (None, "", "default"):
        words += ["--occlusion", str(summary["occlusion"])]
    return shlex.join(words)
