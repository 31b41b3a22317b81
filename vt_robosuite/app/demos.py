"""Demonstrations for `vt-slac train --demos`: where they come from and the demo replay they fill.

``--demos expert:N`` rolls out the task's scripted expert for N episodes (Gaussian action noise of
``Schedule.demo_noise``, so the data also shows recoveries), in the evaluation condition (closed door) but on
seeds of their own. ``--demos PATH_OR_REPO_ID`` reads the episodes of a LeRobotDataset that `vt-slac record` wrote
(a local folder, or a Hub dataset repo, downloaded). ``--demos none`` trains SLAC as the paper does, from its own
experience only. The episodes go into a ``SequenceReplay`` of their own, sized to hold all of them, so nothing
evicts them; SLAC draws ``SlacConfig.demo_fraction`` of every batch from it (``SLAC.sample``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vt_robosuite.app.tasks import UsageError, make_env

NONE = "none"
EXPERT_PREFIX = "expert:"
DATASET = "dataset"
DEMO_SEED_OFFSET = 2_000_000  # demo episodes use seeds apart from training (seed) and evaluation (eval_seed)
DEMO_REPLAY_SEED_OFFSET = 1  # the demo replay's sampler: a generator apart from the training replay's (seed)


@dataclass(frozen=True)
class DemoSource:
    kind: str  # "none" | "expert" | "dataset"
    episodes: int = 0  # expert: how many
    dataset: str | None = None  # dataset: a local folder or a Hub repo id


def parse_demos(spec: str, task: str) -> DemoSource:
    """``none``, ``expert:N`` or a dataset's folder / Hub id -> a DemoSource, by spelling alone (no file is read:
    ``check_dataset`` opens a dataset). A UsageError names what is accepted (before any run folder is made)."""
    text = str(spec).strip()
    if text.lower() == NONE:
        return DemoSource(NONE)
    if text.startswith(EXPERT_PREFIX):
        count = text[len(EXPERT_PREFIX):]
        if not count.isdigit() or int(count) < 1:
            raise UsageError(f"--demos {spec}: expected expert:N with N a positive number of episodes")
        from vt_robosuite.envs.registration import task_spec

        if task_spec(task).expert is None:
            raise UsageError(f"--demos {spec}: task {task} has no scripted expert; use --demos none")
        return DemoSource("expert", int(count))
    if not text:
        raise UsageError("--demos: expected 'none', 'expert:N' or a recorded dataset's folder or Hub id")
    return DemoSource(DATASET, dataset=text)


@dataclass
class DemoEpisode:
    first: dict  # the reset observation
    steps: list  # (action, reward, terminated, next observation, episode end) per step
    success: bool

    def write_to(self, replay) -> None:
        replay.add_first(self.first)
        for step in self.steps:
            replay.add(*step)


def collect_expert_demos(task: str, episodes: int, noise: float, seed: int, camera_size: int,
                         occlusion: str | None = None) -> list[DemoEpisode]:
    """``episodes`` episodes of the task's scripted expert, in the evaluation condition (the run's occlusion
    included), on seeds of their own."""
    from vt_robosuite.envs.experts import make_expert

    env = make_env(task, camera_size=camera_size, occlusion=occlusion)
    recorded = []
    try:
        expert = make_expert(env, noise=noise, seed=seed + DEMO_SEED_OFFSET)
        for i in range(episodes):
            obs, _ = env.reset(seed=seed + DEMO_SEED_OFFSET + i)
            expert.reset()
            episode = DemoEpisode(obs, [], False)
            while True:
                action = expert.act(obs)
                obs, reward, terminated, truncated, info = env.step(action)
                episode.steps.append((action, float(reward), bool(terminated), obs, bool(terminated or truncated)))
                episode.success |= bool(info.get("is_success", False))
                if terminated or truncated:
                    break
            recorded.append(episode)
    finally:
        env.close()
    return recorded


def demo_replay(like, capacity: int, seed: int):
    """An empty SequenceReplay for ``capacity`` demo frames, shaped and padded as the training replay ``like``."""
    from vt_slac.replay import SequenceReplay

    return SequenceReplay(capacity, like.image_shape, like.action_dim, like.wrench_history_len, like.seq_len,
                          seed=seed, start_padding=like.start_padding)


def fill_demo_replay(episodes: list[DemoEpisode], like, seed: int):
    """A demo replay holding every frame of ``episodes`` (with each episode's start padding), so nothing evicts them."""
    capacity = sum(len(e.steps) + 1 for e in episodes) + len(episodes) * like.start_padding
    replay = demo_replay(like, capacity, seed)
    for episode in episodes:
        episode.write_to(replay)
    return replay


def restore_demo_replay(state: dict, like, seed: int):
    """The demo replay that ``load_demos`` made for the run of ``seed``, from its state in a checkpoint
    (``SequenceReplay.state_dict``)."""
    replay = demo_replay(like, int(state["capacity"]), seed + DEMO_REPLAY_SEED_OFFSET)
    replay.load_state_dict(state)
    return replay


@dataclass(frozen=True)
class DemoSummary:
    """What a run's demonstrations were: logged once at the start of the run."""

    episodes: int
    successes: int
    steps: int
    origin: str

    def scalars(self) -> dict:
        return {"episodes": self.episodes, "success_rate": self.successes / self.episodes, "steps": self.steps}

    def __str__(self) -> str:
        return (f"demonstrations: {self.episodes} {self.origin} ({self.steps} steps, success "
                f"{self.successes}/{self.episodes})")


def load_demos(source: DemoSource, task: str, noise: float, seed: int, camera_size: int, like,
               occlusion: str | None = None):
    """The demo replay of ``source`` (an expert's rollouts under ``occlusion``, or a recorded dataset's episodes as
    recorded; not ``none``), shaped as the training replay ``like``, and its DemoSummary."""
    if source.kind == "expert":
        episodes = collect_expert_demos(task, source.episodes, noise, seed, camera_size, occlusion)
        origin = f"expert episodes, action noise {noise}"
    else:
        episodes = load_dataset_demos(resolve_dataset(source.dataset))
        origin = f"episodes of {source.dataset}"
    summary = DemoSummary(len(episodes), sum(e.success for e in episodes), sum(len(e.steps) for e in episodes), origin)
    return fill_demo_replay(episodes, like, seed=seed + DEMO_REPLAY_SEED_OFFSET), summary


# --- recorded datasets (`vt-slac record`) ----------------------------------------------------------------------------


def resolve_dataset(spec: str) -> Path:
    """The folder of the dataset ``spec`` names: a local folder as it is, a Hub dataset repo USER/NAME downloaded
    into the Hub cache. A UsageError (or the Hub's advice, a HubError) when there is neither."""
    from vt_robosuite.app.hub import resolve_pretrained_path

    try:
        return resolve_pretrained_path(spec, repo_type="dataset")
    except FileNotFoundError as error:
        raise UsageError(f"--demos {spec}: {error} (a dataset recorded with `vt-slac record`)") from None


def check_dataset(root: Path, spec: str, task: str, camera_size: int) -> int:
    """Whether the dataset at ``root`` can seed a run of ``task`` at ``camera_size`` px: a LeRobotDataset of this
    task (its instruction), with episodes, the camera at the run's size and the task's wrench history and
    actions. Returns its number of episodes; a UsageError saying what differs otherwise."""
    from vt_robosuite.app.dataset_info import JOURNAL, dataset_tasks, read_dataset_info
    from vt_robosuite.envs.registration import task_spec
    from vt_robosuite.lerobot_env import IMAGE_KEY, OBS_WRENCH, OBS_WRENCH_HISTORY

    if (Path(root) / JOURNAL).exists():  # a recording was killed while it wrote an episode, or is writing one now
        raise UsageError(f"--demos {spec}: the dataset at {root} has an episode whose write did not finish; "
                         "`vt-slac record --resume` with its arguments rolls it back and continues the recording")
    try:
        info = read_dataset_info(root)
    except FileNotFoundError as error:
        raise UsageError(f"--demos {spec}: {error}") from None
    features = info.get("features") or {}
    episodes = int(info.get("total_episodes") or 0)
    if episodes < 1:
        raise UsageError(f"--demos {spec}: the dataset at {root} holds no episodes")
    the_task = task_spec(task)  # not `spec`: that is the --demos value the messages quote
    wanted = the_task.description
    tasks = dataset_tasks(root)
    if wanted not in tasks:
        raise UsageError(f"--demos {spec}: the dataset's task is {tasks or 'not recorded'}, this run's {task} is "
                         f"{wanted!r}; record demonstrations of {task} (vt-slac record --task {task})")
    _, history_len, action_dim = the_task.shapes
    required = {IMAGE_KEY: [camera_size, camera_size, 3], OBS_WRENCH: [6], OBS_WRENCH_HISTORY: [history_len, 6],
                "action": [action_dim], "next.reward": [1], "next.terminated": [1]}
    for key, shape in required.items():
        if key not in features:
            raise UsageError(f"--demos {spec}: the dataset has no {key!r}; it was not written by `vt-slac record` "
                             f"(features: {', '.join(features)})")
        found = list(features[key].get("shape") or [])
        if found != shape:
            if key == IMAGE_KEY:
                raise UsageError(f"--demos {spec}: the dataset's images are {found[0]}x{found[1]} px, this run's "
                                 f"camera is {camera_size}x{camera_size}; record with --camera-size {camera_size} "
                                 f"or train with --set camera_size={found[0]}")
            raise UsageError(f"--demos {spec}: the dataset's {key!r} has shape {found}, {task} has {shape}")
    return episodes


def load_dataset_demos(root: Path) -> list[DemoEpisode]:
    """The episodes of a checked dataset (``check_dataset``) as transitions. A frame holds the observation its
    action was taken from, so a step's next observation is the next frame's. The last step of an episode has none:
    a terminal one keeps its reward and done flag with its own frame repeated (nothing bootstraps from it, as
    LeRobot pads it for lerobot-train); a time-limit end has no next state to learn from and is left out."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from vt_robosuite.lerobot_env import IMAGE_KEY, OBS_WRENCH, OBS_WRENCH_HISTORY

    dataset = LeRobotDataset(f"local/{Path(root).name}", root=root, video_backend="pyav")
    columns = dataset.hf_dataset.with_format(None)
    index, terminated = np.asarray(columns["episode_index"]), np.asarray(columns["next.terminated"]).reshape(-1)
    actions = np.asarray(columns["action"], dtype=np.float32)
    rewards = np.asarray(columns["next.reward"], dtype=np.float32).reshape(-1)
    successes = np.asarray(columns["next.success"]).reshape(-1) if "next.success" in columns.column_names else None

    def observation(i: int) -> dict:
        frame = dataset[int(i)]
        pixels = (frame[IMAGE_KEY].permute(1, 2, 0).numpy() * 255.0).round().clip(0, 255).astype(np.uint8)
        return {"pixels": pixels, "wrench": frame[OBS_WRENCH].numpy(),
                "wrench_history": frame[OBS_WRENCH_HISTORY].numpy()}

    recorded = []
    for episode in np.unique(index):
        rows = np.flatnonzero(index == episode)
        kept = rows if terminated[rows[-1]] else rows[:-1]  # a time-limit end's last step is left out
        if len(kept) == 0:
            continue
        frames = [observation(i) for i in rows[: len(kept) + 1]]
        frames.append(frames[-1])  # a terminal step's next frame: its own, repeated
        demo = DemoEpisode(frames[0], [], bool(successes is not None and successes[rows].any()))
        for k, i in enumerate(kept):
            demo.steps.append((actions[i], float(rewards[i]), bool(terminated[i]), frames[k + 1], k == len(kept) - 1))
        recorded.append(demo)
    return recorded
