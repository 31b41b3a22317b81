"""Episodes in an environment: SLAC's actor (evaluation), the random policy (baseline), recorded ones."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from vt_robosuite.app.stats import wilson_interval

SCORE_PER_SUCCESS = 25.0  # the original paper reports 25 x success rate as its evaluation score


@dataclass
class Episode:
    episode_return: float
    success: bool  # `info["is_success"]` at any step of the episode
    length: int
    rewards: list = field(default_factory=list, repr=False)
    frames: list = field(default_factory=list, repr=False)
    wrenches: list = field(default_factory=list, repr=False)

    def discounted_return(self, gamma: float) -> float:
        return float(sum(r * gamma ** t for t, r in enumerate(self.rewards)))


@dataclass
class EvalSummary:
    episodes: int
    successes: int
    success_rate: float
    success_ci95: tuple[float, float]
    return_mean: float
    return_std: float
    score: float
    returns: list[float]

    def as_dict(self) -> dict:
        return asdict(self)


def summarize(episodes: list[Episode]) -> EvalSummary:
    returns = np.array([e.episode_return for e in episodes], dtype=float)
    successes = int(sum(e.success for e in episodes))
    n = len(episodes)
    return EvalSummary(n, successes, successes / n, wilson_interval(successes, n), float(returns.mean()),
                       float(returns.std()), SCORE_PER_SUCCESS * successes / n, returns.round(4).tolist())


def make_history(slac):
    """The learning core's observation history for `slac` (last S frames, last S-1 actions)."""
    from vt_slac.history import ObservationHistory

    return ObservationHistory(slac.config.seq_len, slac.action_dim)


def run_episode(env, seed: int | None, policy=None, record: bool = False, action_rng=None) -> Episode:
    """One episode. `policy(history) -> action`; None means uniform random actions from `action_rng`."""
    obs, info = env.reset(seed=seed)
    history = policy.new_history() if policy is not None else None
    if history is not None:
        history.reset(obs)
    episode = Episode(0.0, False, 0)
    if record:
        _record(env, obs, episode)
    while True:
        if policy is None:
            low, high = env.action_space.low, env.action_space.high
            action = action_rng.uniform(low, high).astype(np.float32)
        else:
            action = policy(history)
        obs, reward, terminated, truncated, info = env.step(action)
        episode.episode_return += float(reward)
        episode.rewards.append(float(reward))
        episode.length += 1
        episode.success |= bool(info.get("is_success", False))
        if history is not None:
            history.append(action, obs)
        if record:
            _record(env, obs, episode)
        if terminated or truncated:
            return episode


def _record(env, obs, episode: Episode) -> None:
    frame = env.render() if getattr(env, "render_mode", None) == "rgb_array" else None
    episode.frames.append(np.asarray(frame if frame is not None else obs["pixels"], dtype=np.uint8))
    episode.wrenches.append(np.asarray(obs["wrench"], dtype=np.float32))


class SlacActor:
    """SLAC's actor as a callable policy of the observation history: its mean action (``deterministic``) or a
    sample (as it collects). With ``start_values`` (a list), each episode's first action also appends the critics'
    value of it there (``SLAC.start_value``)."""

    def __init__(self, slac, deterministic: bool = True, start_values: list | None = None):
        self.slac, self.deterministic, self.start_values = slac, deterministic, start_values
        self._first_step = False

    def new_history(self):
        self._first_step = True
        return make_history(self.slac)

    def __call__(self, history) -> np.ndarray:
        import torch

        with torch.no_grad():
            action = np.asarray(self.slac.act(history, self.deterministic), dtype=np.float32)
            if self.start_values is not None and self._first_step:
                self.start_values.append(self.slac.start_value(history, action))
        self._first_step = False
        return action


def record_episode_video(slac, task: str, seed: int, path, *, camera_size: int, occlusion: str | None = None):
    """One deterministic episode in a rendering env, written to ``path`` as a video of the camera view with the
    wrist wrench beside it. Returns (the episode, the written path)."""
    from vt_robosuite.app.tasks import make_env
    from vt_robosuite.app.video import compose_frames, write_video

    env = make_env(task, camera_size=camera_size, occlusion=occlusion, render=True)
    was_training = slac.training
    slac.eval()
    try:
        episode = run_episode(env, seed, SlacActor(slac), record=True)
    finally:
        slac.train(was_training)
        env.close()
    fps = float(env.metadata["render_fps"])  # every task declares its control rate
    captions = [f"{task} {slac.config.encoder} step {i}" for i in range(len(episode.frames))]
    return episode, write_video(compose_frames(episode.frames, episode.wrenches, fps, captions), path, fps)


@dataclass
class Evaluation:
    """One evaluation of a policy: its mean action (``deterministic``, the curve's headline) and, where asked for, a
    sample from it as it acts when it collects (``stochastic``), on the same episode seeds; and, in the deterministic
    episodes, the critics' value of the first action against the discounted return that followed."""

    deterministic: EvalSummary
    stochastic: EvalSummary | None
    start_q: float
    start_return: float

    def scalars(self) -> dict:
        values = {"success_rate": self.deterministic.success_rate, "return_mean": self.deterministic.return_mean,
                  "score": self.deterministic.score, "start_q": self.start_q, "start_return": self.start_return}
        if self.stochastic is not None:
            values.update(stochastic_success_rate=self.stochastic.success_rate,
                          stochastic_return_mean=self.stochastic.return_mean)
        return values


def evaluate(env, slac, episodes: int, base_seed: int, stochastic_episodes: int = 0) -> Evaluation:
    """``episodes`` deterministic episodes and ``stochastic_episodes`` sampled ones. The evaluation draws from a
    torch generator state of its own (forked, seeded by ``base_seed``): a sampled action or a PoE feature here
    leaves the training's random stream as it was, so a run learns the same whether or not it evaluates."""
    import torch

    was_training = slac.training
    slac.eval()
    start_values: list[float] = []
    try:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(base_seed)
            actor = SlacActor(slac, start_values=start_values)
            shown = [run_episode(env, base_seed + i, actor) for i in range(episodes)]
            sampled = [run_episode(env, base_seed + i, SlacActor(slac, deterministic=False))
                       for i in range(stochastic_episodes)]
    finally:
        slac.train(was_training)
    gamma = slac.config.gamma
    return Evaluation(summarize(shown), summarize(sampled) if sampled else None, float(np.mean(start_values)),
                      float(np.mean([e.discounted_return(gamma) for e in shown])))


def random_baseline(env, episodes: int, base_seed: int, action_seed: int) -> EvalSummary:
    rng = np.random.default_rng(action_seed)
    return summarize([run_episode(env, base_seed + i, None, action_rng=rng) for i in range(episodes)])


def eval_seed(run_seed: int) -> int:
    """Evaluation episodes reuse the same seeds every time (and for the random baseline), so points compare."""
    return 1_000_000 + 10_000 * run_seed


def measure_random_baseline(env, schedule, run_seed: int) -> EvalSummary:
    """The random policy's level that a run measures before it learns: its evaluation episodes under uniform actions
    from a generator of their own (apart from the run's warm-up actions). `benchmarks/random_baseline.py` plays the
    same, to record it per machine."""
    return random_baseline(env, schedule.baseline_episodes, eval_seed(run_seed), action_seed=run_seed + 7)
