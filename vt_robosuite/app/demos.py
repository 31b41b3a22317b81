"""Demonstrations for `vt-slac train --demos`: where they come from and the demo replay they fill.

``--demos expert:N`` rolls out the task's scripted expert for N episodes (Gaussian action noise of
``Schedule.demo_noise``, so the data also shows recoveries), in the evaluation condition (closed door) but on
seeds of their own. ``--demos none`` trains SLAC as the paper does, from its own experience only. The episodes go
into a ``SequenceReplay`` of their own, sized to hold all of them, so nothing evicts them; SLAC draws
``SlacConfig.demo_fraction`` of every batch from it (``SLAC.sample``).
"""

from __future__ import annotations

from dataclasses import dataclass

from vt_robosuite.app.tasks import UsageError, make_env

NONE = "none"
EXPERT_PREFIX = "expert:"
DEMO_SEED_OFFSET = 2_000_000  # demo episodes use seeds apart from training (seed) and evaluation (eval_seed)


@dataclass(frozen=True)
class DemoSource:
    kind: str  # "none" | "expert"
    episodes: int = 0


def parse_demos(spec: str, task: str) -> DemoSource:
    """``none`` or ``expert:N`` -> a DemoSource; a UsageError naming what is accepted otherwise (before any run
    folder is made)."""
    text = str(spec).strip()
    if text.lower() == NONE:
        return DemoSource(NONE)
    if text.startswith(EXPERT_PREFIX):
        count = text[len(EXPERT_PREFIX):]
        if not count.isdigit() or int(count) < 1:
            raise UsageError(f"--demos {spec}: expected expert:N with N a positive number of episodes")
        from vt_robosuite.envs.registration import TASK_IDS

        if task not in TASK_IDS:  # every robosuite task has a scripted expert (envs/experts.py)
            raise UsageError(f"--demos {spec}: task {task} has no scripted expert; use --demos none")
        return DemoSource("expert", int(count))
    raise UsageError(f"--demos {spec}: expected 'none' or 'expert:N' (N scripted-expert episodes)")


@dataclass
class DemoEpisode:
    first: dict  # the reset observation
    steps: list  # (action, reward, terminated, next observation, episode end) per step
    success: bool

    def write_to(self, replay) -> None:
        replay.add_first(self.first)
        for step in self.steps:
            replay.add(*step)


def collect_expert_demos(task: str, episodes: int, noise: float, seed: int, camera_size: int) -> list[DemoEpisode]:
    """``episodes`` episodes of the task's scripted expert, in the evaluation condition, on seeds of their own."""
    from vt_robosuite.envs.experts import make_expert

    env = make_env(task, train=False, camera_size=camera_size)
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
