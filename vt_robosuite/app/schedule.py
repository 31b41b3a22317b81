"""Training schedules: what the loop does when (collection, pre-training, updates, evaluation, checkpoints).

The learning core's hyperparameters live in `vt_slac.config.SlacConfig`; a preset only overrides the few of them that
decide the cost of an update (`slac_overrides`), so the paper's values stay the defaults everywhere else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION
from vt_robosuite.envs.registration import task_spec


@dataclass
class Schedule:
    total_env_steps: int
    initial_random_steps: int  # uniform random actions before any learning (SLAC's initial collection)
    pretrain_model_updates: int  # latent-model updates on that data before the actor-critic starts
    update_every: int = 1  # env steps between update rounds
    model_updates_per_round: int = 1
    actor_critic_updates_per_round: int = 1
    eval_every_episodes: int = 10
    eval_episodes: int = 10  # deterministic episodes (the actor's mean action): the curve's headline
    # episodes with the actor's sampled actions (as it collects), on the same seeds; None: as many as eval_episodes
    eval_stochastic_episodes: int | None = None
    baseline_episodes: int = 10  # random-policy episodes measured in the same run, drawn as a line on the curve
    checkpoint_every_steps: int = 5_000  # at the first episode end after each multiple (a resume from it is exact)
    # Also checkpoint once this long has passed since the last checkpoint (None = off), so that a crash loses at
    # most this much of a slow run (VTT's model pre-training alone takes hours on a CPU): within the model
    # pre-training after an update, otherwise at the end of an episode, where a resume is exact.
    checkpoint_every_minutes: float | None = 30.0
    keep_checkpoints: int = 2
    replay_capacity: int = 100_000
    camera_size: int = 84
    video: bool = True
    # Wall-clock guard (seconds since the train command started, None = off): when the remaining budget would not cover
    # the final evaluation, video and checkpoint any more, learning stops early and the run ends normally
    # (summary.json says so). cpu-quick uses it so the README's job ends in time even on a busy machine.
    time_budget_s: float | None = None
    # Demonstrations (app/demos.py), loaded into a replay of their own before the random steps: "none" (the
    # paper's SLAC), "expert:N" (N scripted-expert episodes with Gaussian action noise of std demo_noise) or a
    # dataset recorded by `vt-slac record` (its folder or Hub id)
    demos: str = "none"
    demo_noise: float = 0.1
    # DoorOpen's curriculum (training episodes start with the door partly open, U(0, 0.6) rad, the original's;
    # evaluation is always closed). Without demonstrations it misleads: random actions open the closed door often
    # enough on their own, but push a partly open one shut, so backing away from the door earns more than
    # exploring (benchmarks/door_curriculum.py, docs/training.md) and never opens a closed door.
    curriculum: bool = False
    # Boxes between the camera and the workspace in training and evaluation episodes alike (envs/occluders.py:
    # none, low, high); the original benchmark has none
    occlusion: str = DEFAULT_OCCLUSION
    slac_overrides: dict = field(default_factory=dict)


def _paper(task: str) -> Schedule:
    # The original schedule: 10k random steps and 10k model pre-training updates (50k each for Push), then one model
    # and one actor-critic update per env step, evaluation every 10 episodes over 10 episodes. The total is not part
    # of the original recipe per task; 200k env steps is where its curves flatten out (override with --steps).
    warmup = 50_000 if task == "Push-v0" else 10_000
    return Schedule(
        total_env_steps=200_000,
        initial_random_steps=warmup,
        pretrain_model_updates=warmup,
        checkpoint_every_steps=10_000,
        curriculum=True,
    )


def _cpu_quick(task: str) -> Schedule:
    # The README's main job: `vt-slac train` (DoorOpen-v0, fusion) ends within 15 minutes on 2 CPU cores including
    # imports, env creation, the random baseline, the demonstrations, evaluations, the video and the checkpoints
    # (docs/training.md has the measured run). 20 scripted-expert episodes seed it (SLAC alone needs ~25k env
    # steps, hours on a CPU); 64 px images and a model batch of 8 sequences (32 actor-critic windows cut from them)
    # make an update cheap; one update round every 2 env steps. The time budget is a guard for a busy machine.
    return Schedule(
        total_env_steps=6_000,
        initial_random_steps=1_000,
        pretrain_model_updates=300,
        update_every=2,
        eval_every_episodes=5,
        eval_episodes=10,
        eval_stochastic_episodes=0,  # the 15-minute budget: the final `vt-slac eval` measures on 20 more
        baseline_episodes=10,
        checkpoint_every_steps=2_000,
        replay_capacity=8_000,
        camera_size=64,
        time_budget_s=870.0,
        demos="expert:20" if task_spec(task).expert else "none",
        curriculum=True,  # the demonstrations teach hooking first; the measured main job learns with it
        # vtt: 16-px patches tile the 64-px image (4x4 = 16 image tokens; the paper's 14-px patches need 84 or 56)
        # Imitation first: a behaviour-cloning weight 2.5x TD3+BC's and a low start temperature, so that the actor
        # and its exploration stay with the demonstrations while the critics are still noisy
        slac_overrides={"model_batch_size": 8, "ac_batch_size": 32, "ac_windows_per_sequence": 4,
                        "bc_weight": 1.0, "initial_alpha": 0.1, "vtt_patch_size": 16},
    )


def _cpu_learn(task: str) -> Schedule:
    # The schedule for learning curves on a CPU (hours, not the 15-minute main job): the original's 10k random
    # warm-up steps, a few thousand model pre-training updates, then one model and one actor-critic update per env
    # step, up to 30k env steps, evaluated on 20 episodes (mean action) and 20 more (sampled actions). The replay
    # holds 30k frames: every env step, but each episode also stores its reset frame and S + W - 2 = 14 padding
    # frames, so over 150-200 episodes the last 2-3k steps evict as many of the first random ones. Model batches of
    # 16 distinct sequences (128 actor-critic windows cut from them) at 64 px keep an update affordable on CPU.
    # PegInsertion sees the paper's 84 px: the hole's 7.6 mm of clearance asks more of the image than the door, and
    # at 64 px the cell stayed under 50 % to 30k env steps where at 84 px it passed it, in 1.3x the wall clock
    # (docs/training.md). vtt's 14-px patches tile 84 px (6x6 = 36 image tokens), 16-px ones 64 px.
    camera_size, vtt_patch_size = (84, 14) if task == "PegInsertion-v0" else (64, 16)
    return Schedule(
        total_env_steps=30_000,
        initial_random_steps=10_000,
        pretrain_model_updates=3_000,
        update_every=1,
        eval_every_episodes=10,
        eval_episodes=20,
        baseline_episodes=20,
        checkpoint_every_steps=2_500,
        replay_capacity=30_000,
        camera_size=camera_size,
        slac_overrides={"model_batch_size": 16, "ac_batch_size": 128, "vtt_patch_size": vtt_patch_size},
    )


PRESETS = {"cpu-quick": _cpu_quick, "cpu-learn": _cpu_learn, "paper": _paper}


def make_schedule(preset: str, task: str) -> Schedule:
    from vt_robosuite.app.tasks import UsageError

    if preset not in PRESETS:
        raise UsageError(f"unknown preset {preset!r}; valid presets: {', '.join(PRESETS)}")
    return PRESETS[preset](task)
