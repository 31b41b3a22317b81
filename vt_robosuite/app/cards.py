"""The Hub cards: the model card of a vt_slac policy and the dataset card of a `vt-slac record` dataset.

- `render_model_card`: the model card of the facts `vt_robosuite.app.card_facts` reads around a checkpoint;
- `render_dataset_card`: the dataset card of a LeRobotDataset folder;
- `lerobot_train_model_card`: the card `lerobot-train --policy.push_to_hub` writes for a vt_slac policy.

Both from the templates in `vt_robosuite/app/hub_cards/`. No network here: `vt_robosuite.app.hub` uploads what these render.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from vt_robosuite.app.card_facts import CURVE_IMAGE_IN_REPO, LEROBOT_TRAIN_CONFIG, ModelCardFacts
from vt_robosuite.app.dataset_info import dataset_tasks, read_dataset_info
from vt_robosuite.app.repo_ids import is_hub_repo_id

# The card templates are package data (vt_robosuite/app/hub_cards/), read through importlib.resources so that a
# wheel or any non-editable install finds them (tests/test_packaging.py builds the wheel and loads them from it).
CARDS = resources.files("vt_robosuite.app") / "hub_cards"
MODEL_CARD_TEMPLATE = CARDS / "model_card.md"
DATASET_CARD_TEMPLATE = CARDS / "dataset_card.md"
NOT_REPORTED = "not reported"
CARD_TAGS = ("robotics", "visuo-tactile", "slac")
DEFAULT_LICENSE = "apache-2.0"


# --- model card -------------------------------------------------------------------------------------------------------


def _or_not_reported(value, fmt: str = "{}") -> str:
    return NOT_REPORTED if value in (None, "") else fmt.format(value)


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return NOT_REPORTED
    hours, rest = divmod(int(round(seconds)), 3600)
    if hours:
        return f"{hours} h {rest // 60:02d} min"
    return f"{rest // 60} min {rest % 60:02d} s" if rest >= 60 else f"{rest} s"


# How a reader installs what the card's commands need: the policy plugin and the env plugin (with the tasks), into
# an environment that has LeRobot 0.6.x or gets it from these packages' pins. uv, not plain pip: robosuite 1.5.2 pins
# mink==0.0.5 (numpy<2) against LeRobot's numpy>=2, and only uv can override a dependency's pin (overrides.txt).
INSTALL_COMMAND = "pip install uv && uv pip install ./policies ./lerobot_env . --overrides overrides.txt"
LEROBOT_EVAL_EPISODES, LEROBOT_EVAL_BATCH = 50, 10  # the card's lerobot-eval command: 50 episodes, 10 envs at once


def lerobot_eval_command(repo_id: str, task: str, image_size: int | None) -> str:
    """The exact `lerobot-eval` command that evaluates a vt_slac checkpoint in its task (the camera size the
    policy was trained on, parallel envs)."""
    return (f"lerobot-eval --policy.path={repo_id} --env.type=vt_robosuite --env.task={task} "
            + (f"--env.camera_size={image_size} " if image_size else "")
            + f"--eval.n_episodes={LEROBOT_EVAL_EPISODES} --eval.batch_size={LEROBOT_EVAL_BATCH} --policy.device=cpu")


def _eval_results(facts: ModelCardFacts) -> list | None:
    """The model-index entry, complete or absent: a success rate with the simulated task it was measured in and how
    (episodes, command). No entry when either the rate or the task is not reported."""
    from huggingface_hub import EvalResult

    if facts.eval_success_rate is None or not facts.task:
        return None
    from vt_robosuite.envs.registration import TASKS

    spec = TASKS.get(facts.task)
    simulator = "robosuite/MuJoCo" if spec is not None and spec.robosuite_class else "numpy (the ToyReach toy task)"
    protocol = {"simulator": simulator, "episodes": facts.eval_episodes}
    command = f"vt-slac eval {facts.eval_flags}" if facts.eval_flags else None
    if command:
        protocol["command"] = command
    return [EvalResult(task_type="robotics", task_name=f"simulated robot manipulation: {facts.task}",
                       dataset_type="vt_robosuite", dataset_name=f"vt_robosuite/{facts.task} (simulated rollouts)",
                       dataset_config=facts.task, dataset_split="evaluation episodes",
                       dataset_args={k: v for k, v in protocol.items() if v is not None},
                       metric_type="success_rate", metric_name="success rate",
                       metric_value=round(facts.eval_success_rate, 4))]


def render_model_card(facts: ModelCardFacts, repo_id: str, *, license: str = DEFAULT_LICENSE,
                      uploaded: list[str] | None = None, template: Traversable = MODEL_CARD_TEMPLATE,
                      tags: list[str] | tuple[str, ...] = ()):
    """A `huggingface_hub.ModelCard` from `hub_cards/model_card.md` (package data) with the metadata the Hub indexes."""
    from huggingface_hub import ModelCard, ModelCardData

    # the policy type as a tag, as LeRobot's own cards carry theirs (`act`, `diffusion`)
    tags = list(dict.fromkeys([*CARD_TAGS, "lerobot", "vt_slac", "vt_robosuite", *([facts.task] if facts.task else []),
                               *([f"encoder-{facts.encoder}"] if facts.encoder else []), *tags]))
    card_data = ModelCardData(
        license=license, library_name="lerobot", pipeline_tag="robotics", tags=tags,
        datasets=[facts.dataset] if facts.dataset and is_hub_repo_id(facts.dataset) else None,
        model_name=repo_id.split("/")[-1], eval_results=_eval_results(facts),
    )
    if facts.eval_ci95 is not None:
        card_data.success_rate_ci95 = [round(facts.eval_ci95[0], 4), round(facts.eval_ci95[1], 4)]
    success = NOT_REPORTED
    if facts.eval_success_rate is not None:
        success = f"{facts.eval_success_rate:.0%}"
        if facts.eval_successes is not None and facts.eval_episodes:
            success += f" ({facts.eval_successes}/{facts.eval_episodes} episodes)"
        elif facts.eval_episodes:
            success += f" over {facts.eval_episodes} episodes"
        success += (f", 95% interval {facts.eval_ci95[0]:.0%} to {facts.eval_ci95[1]:.0%}"
                    if facts.eval_ci95 else ", 95% interval not reported")
    task = facts.task or "<TASK>"
    context = dict(
        repo_id=repo_id,
        policy_type=_or_not_reported(facts.policy_type),
        task=_or_not_reported(facts.task),
        encoder=_or_not_reported(facts.encoder),
        env_steps=_or_not_reported(facts.env_steps, "{:,}"),
        gradient_updates=_or_not_reported(facts.gradient_updates, "{:,}"),
        wall_time=_duration(facts.wall_time_s),
        hardware=_or_not_reported(facts.hardware),
        device=_or_not_reported(facts.device),
        seed=_or_not_reported(facts.seed),
        dataset=_or_not_reported(facts.dataset),
        success=success,
        curve_image=CURVE_IMAGE_IN_REPO if facts.curve_image is not None else None,
        train_command=facts.train_command,
        resolved_config=facts.resolved_config.name if facts.resolved_config is not None else None,
        eval_command=f"vt-slac eval --policy.path {repo_id} {facts.eval_flags}" if facts.eval_flags else None,
        vt_eval_command=f"vt-slac eval --policy.path {repo_id} --task {task}",
        lerobot_eval_command=lerobot_eval_command(repo_id, task, facts.image_size),
        install_command=INSTALL_COMMAND,
        lerobot_eval_episodes=LEROBOT_EVAL_EPISODES,
        lerobot_eval_batch=LEROBOT_EVAL_BATCH,
        license=license,
        uploaded=uploaded or [],
        sources=facts.sources,
    )
    return ModelCard.from_template(card_data, template_str=template.read_text(encoding="utf-8"), **context)


def lerobot_train_model_card(policy_config, dataset_repo_id: str | None, *, license: str | None = None,
                             tags: list[str] | None = None, cfg=None, dataset_meta=None):
    """The card `lerobot-train --policy.push_to_hub` uploads for a vt_slac policy (`VTSlacPolicy.generate_model_card`
    calls this): the same template as `vt-slac push`, from what lerobot-train knows at the end of its run (its
    config, which it uploads as train_config.json beside the card, and the dataset's metadata)."""
    from vt_robosuite.envs.registration import TASKS

    task = getattr(getattr(cfg, "env", None), "task", None)
    if task is None and dataset_meta is not None:  # an offline run: the dataset's instruction names its task
        by_description = {spec.description: task_id for task_id, spec in TASKS.items()}
        found = {by_description.get(str(t)) for t in dataset_meta.tasks.index}
        task = found.pop() if len(found) == 1 else None
    facts = ModelCardFacts(
        policy_type=policy_config.type, task=task, encoder=getattr(policy_config, "encoder", None),
        gradient_updates=getattr(cfg, "steps", None), device=policy_config.device,
        seed=getattr(cfg, "seed", None), dataset=dataset_repo_id, image_size=getattr(policy_config, "image_size", None),
        train_command=(f"hf download {policy_config.repo_id} {LEROBOT_TRAIN_CONFIG} --local-dir .\n"
                       f"lerobot-train --config_path={LEROBOT_TRAIN_CONFIG}")
        if cfg is not None and getattr(policy_config, "repo_id", None) else None,
        resolved_config=Path(LEROBOT_TRAIN_CONFIG) if cfg is not None else None,
    )
    repo_id = getattr(policy_config, "repo_id", None) or f"USER/{policy_config.type}"
    return render_model_card(facts, repo_id, license=license or DEFAULT_LICENSE, tags=tags or ())


# --- dataset card -----------------------------------------------------------------------------------------------------


def render_dataset_card(root: Path, repo_id: str, *, license: str = DEFAULT_LICENSE, task: str | None = None,
                        record_command: str | None = None, tags: tuple[str, ...] = (),
                        template: Traversable = DATASET_CARD_TEMPLATE):
    """A `huggingface_hub.DatasetCard` from `hub_cards/dataset_card.md` for a LeRobotDataset folder."""
    from huggingface_hub import DatasetCard, DatasetCardData

    info = read_dataset_info(root)
    features = [
        {"name": name, "dtype": spec.get("dtype", "?"), "shape": tuple(spec.get("shape") or ()),
         "names": spec.get("names") if isinstance(spec.get("names"), list) else None}
        for name, spec in (info.get("features") or {}).items()
    ]
    card_data = DatasetCardData(
        license=license, task_categories=["robotics"],
        tags=list(dict.fromkeys([*CARD_TAGS, "LeRobot", "vt_robosuite", *([task] if task else []), *tags])),
        configs=[{"config_name": "default", "data_files": "data/*/*.parquet"}],
    )
    instruction = next(iter(dataset_tasks(root)), None)
    context = dict(
        repo_id=repo_id,
        task=_or_not_reported(task),
        task_id=task or "<TASK>",
        instruction=_or_not_reported(instruction),
        fps=_or_not_reported(info.get("fps")),
        episodes=_or_not_reported(info.get("total_episodes")),
        frames=_or_not_reported(info.get("total_frames")),
        robot_type=_or_not_reported(info.get("robot_type")),
        codebase_version=_or_not_reported(info.get("codebase_version")),
        features=features,
        record_command=record_command,
        license=license,
    )
    return DatasetCard.from_template(card_data, template_str=template.read_text(encoding="utf-8"), **context)
