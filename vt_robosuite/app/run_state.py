"""What a `vt-slac train` run carries across a resume besides the weights and the replay: its counters, every random
generator it draws from, and the check that a checkpoint belongs to the run that resumes it."""

from __future__ import annotations

import random
from dataclasses import asdict, dataclass

import numpy as np

from vt_robosuite.app import checkpoint as ckpt

STATE_VERSION = 1


@dataclass
class Counters:
    env_steps: int = 0
    episodes: int = 0  # completed training episodes (an episode cut by a resume is not counted)
    model_updates: int = 0  # including pre-training
    actor_critic_updates: int = 0
    pretrain_updates: int = 0
    evaluations: int = 0
    wall_time_s: float = 0.0  # summed over every session of this run
    sessions: int = 0
    # training episodes since the last evaluation, and how many of them succeeded (the evaluation logs their rate)
    interval_episodes: int = 0
    interval_successes: int = 0


def capture_rng(action_rng: np.random.Generator, envs: dict) -> dict:
    """The state of Python's, numpy's and torch's global generators, the random-action generator and each env's own
    (``envs``: name -> gymnasium env), so that a resumed run draws exactly what the uninterrupted one would."""
    import torch

    rng = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state(),
           "actions": action_rng.bit_generator.state,
           **{name: _env_rng_state(env) for name, env in envs.items()}}
    if torch.cuda.is_available():
        rng["cuda"] = torch.cuda.get_rng_state_all()
    return rng


def restore_rng(rng: dict, action_rng: np.random.Generator, envs: dict) -> None:
    """The inverse of ``capture_rng``."""
    import torch

    random.setstate(rng["python"])
    np.random.set_state(rng["numpy"])
    torch.set_rng_state(rng["torch"])
    if "cuda" in rng and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(rng["cuda"])
    action_rng.bit_generator.state = rng["actions"]
    for name, env in envs.items():
        if rng.get(name) is not None:
            env.unwrapped.np_random.bit_generator.state = rng[name]


def check_resume_fits(resume: ckpt.LoadedCheckpoint, config, action_dim: int, history_len: int) -> None:
    """CheckpointError unless ``resume`` was saved by a run of ``config`` (encoder, SlacConfig, task) in an env of
    these shapes."""
    stored = resume.slac.config
    path = resume.path / ckpt.POLICY_DIR / "config.json"
    if stored.encoder != config.encoder:
        raise ckpt.CheckpointError(f"{path} holds encoder {stored.encoder!r} but the run uses {config.encoder!r}")
    wanted = config.slac_config()
    if asdict(stored) != asdict(wanted):
        diff = {k: (v, getattr(wanted, k)) for k, v in asdict(stored).items() if v != getattr(wanted, k)}
        raise ckpt.CheckpointError(f"{path} does not match the run's config (checkpoint, run): {diff}")
    built = (resume.slac.action_dim, resume.slac.wrench_history_len)
    if built != (action_dim, history_len):
        raise ckpt.CheckpointError(f"{path} was built for action_dim, wrench_history_len = {built}; task {config.task} "
                                   f"has action_dim={action_dim}, wrench_history_len={history_len}")
    state = resume.trainer_state
    if state.get("task") != config.task or state.get("encoder") != config.encoder:
        raise ckpt.CheckpointError(f"{resume.path / ckpt.TRAINER_STATE} is from task {state.get('task')!r} / "
                                   f"encoder {state.get('encoder')!r}, the run is {config.task!r} / "
                                   f"{config.encoder!r}")


def _env_rng_state(env):
    try:
        return env.unwrapped.np_random.bit_generator.state
    except AttributeError:
        return None
