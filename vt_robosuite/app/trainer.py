"""The online SLAC loop: random collection, model pre-training, then env steps alternating with updates, periodic
evaluation, checkpoints that resume the same run, and the run's curve and video at the end. What a checkpoint
carries besides weights and replay is ``run_state``'s; the files a run leaves for people are ``report``'s."""

from __future__ import annotations

import json
import random
import signal
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from vt_robosuite.app import checkpoint as ckpt, report, rollout
from vt_robosuite.app.demos import load_demos, parse_demos, restore_demo_replay
from vt_robosuite.app.metrics import RunLogger
from vt_robosuite.app.progress import Progress
from vt_robosuite.app.run_config import RunConfig
from vt_robosuite.app.run_state import STATE_VERSION, Counters, capture_rng, check_resume_fits, restore_rng
from vt_robosuite.app.tasks import make_env


class Trainer:
    def __init__(self, config: RunConfig, run_dir: Path, resume: ckpt.LoadedCheckpoint | None = None,
                 progress: bool = True, init=None):
        """``init``: a SLAC module whose weights the new run starts from (`--init`); its model fields are the
        config's (``build_run_config(init=...)``)."""
        import torch

        self.config, self.run_dir, self.progress = config, Path(run_dir), progress
        self.schedule = config.schedule
        self.device = config.device
        self.stop_signal: str | None = None
        self.counters = Counters()
        self.baseline: dict | None = None
        self.last_eval: dict | None = None
        self.action_rng = np.random.default_rng(config.seed)
        self._seed_everything(config.seed)
        s = self.schedule
        self.env = make_env(config.task, camera_size=s.camera_size, curriculum=s.curriculum, occlusion=s.occlusion)
        self.eval_env = make_env(config.task, camera_size=s.camera_size, occlusion=s.occlusion)
        obs_space = self.env.observation_space
        action_dim = int(np.prod(self.env.action_space.shape))
        history_len = int(obs_space["wrench_history"].shape[0])
        height, width = obs_space["pixels"].shape[:2]
        if resume is None:
            from vt_robosuite.app.policy_io import build_slac

            self.slac = build_slac(config.slac_config(), action_dim, history_len, self.device)
            if init is not None:  # the policy's weights, fresh optimizers (train has checked that it fits the task)
                self.slac.load_state_dict(init.state_dict())
        else:
            self.slac = resume.slac.to(self.device)
            check_resume_fits(resume, config, action_dim, history_len)
        from vt_slac.replay import SequenceReplay

        # the replay's own torch generator draws the windows; its state is part of state_dict (exact resume)
        slac_config = config.slac_config()
        self.replay = SequenceReplay(self.schedule.replay_capacity, (3, height, width), action_dim, history_len,
                                     slac_config.seq_len, seed=config.seed,
                                     start_padding=slac_config.replay_start_padding)
        self.demo_source = parse_demos(self.schedule.demos, config.task)
        self.demos: SequenceReplay | None = None  # filled at the start of the run (or restored)
        self.history = rollout.make_history(self.slac)
        if resume is not None:
            self._restore(resume)
        self.logger = RunLogger(self.run_dir, self.counters.env_steps if resume else None, config.wandb,
                                self.run_dir.name, json.loads(config.to_json()))
        self.actor = rollout.SlacActor(self.slac, deterministic=False)
        self.losses: dict = {}
        self._episode_open = False
        self._episode_collecting = False  # whether the open episode began within the random collection
        self._checkpoint_pending = False  # a step interval passed: checkpoint at the end of this episode
        self._last_eval_seconds = 0.0
        self.stopped_by_budget = False
        self._ready = False  # see _replay_ready
        self._episode_return, self._episode_success, self._episode_length = 0.0, False, 0
        torch.backends.cudnn.benchmark = self.device.startswith("cuda")
        # the machine and code of this process, recorded with each checkpoint: taken once, since the code that runs
        # is what was imported at the start, whatever the checkout holds by the time of a save
        self.process_facts = {"hardware": report.hardware(config.device), "commit": report.source_commit()}

    # --- setup / state -------------------------------------------------------------------------------------------

    @staticmethod
    def _seed_everything(seed: int) -> None:
        import torch

        random.seed(seed)
        np.random.seed(seed)
        torch.manual_seed(seed)

    def _envs(self) -> dict:
        return {"train_env": self.env, "eval_env": self.eval_env}

    def trainer_state(self) -> dict:
        rng = capture_rng(self.action_rng, self._envs())
        return {
            "version": STATE_VERSION, "task": self.config.task, "encoder": self.config.encoder,
            "counters": asdict(self.counters), "baseline": self.baseline, "last_eval": self.last_eval,
            "optimizers": {name: opt.state_dict() for name, opt in self.slac.optimizers.items()},
            "rng": rng, "demos": None if self.demos is None else self.demos.state_dict(),
        }

    def _restore(self, resume: ckpt.LoadedCheckpoint) -> None:
        state = resume.trainer_state
        self.counters = Counters(**state["counters"])
        self.baseline, self.last_eval = state["baseline"], state["last_eval"]
        for name, opt in self.slac.optimizers.items():
            if name not in state["optimizers"]:
                raise ckpt.CheckpointError(f"{resume.path / ckpt.TRAINER_STATE} has no state for optimizer {name!r}")
            opt.load_state_dict(state["optimizers"][name])
        restore_rng(state["rng"], self.action_rng, self._envs())
        if resume.replay_state is None:
            raise ckpt.CheckpointError(f"{resume.path / ckpt.REPLAY} is missing: cannot resume without the replay")
        self.replay.load_state_dict(resume.replay_state)
        if state.get("demos") is not None:
            self.demos = restore_demo_replay(state["demos"], like=self.replay, seed=self.config.seed)

    def save(self, reason: str) -> Path | None:
        name = ckpt.checkpoint_name(self.counters.env_steps,
                                    self.counters.pretrain_updates if self._pretraining() else 0)
        self._sync_wall_time()
        meta = {"reason": reason, "env_steps": self.counters.env_steps, "task": self.config.task,
                "encoder": self.config.encoder, "seed": self.config.seed,
                "pretrain_updates": self.counters.pretrain_updates,
                # what compare reports for an unfinished run: its size, and the machine and code running it
                "parameters": report.count_parameters(self.slac), **self.process_facts}
        try:
            path = ckpt.save_checkpoint(self.run_dir, name, self.slac, self.trainer_state(), self.replay.state_dict(),
                                        keep=self.schedule.keep_checkpoints, meta=meta)
        except ckpt.CheckpointError as error:
            self._print(f"WARNING: {error}")
            path = None
        self._last_saved_at = time.monotonic()  # after a failed save too: the time rule retries an interval later
        return path

    def _checkpoint_overdue(self) -> bool:
        minutes = self.schedule.checkpoint_every_minutes
        return minutes is not None and time.monotonic() - self._last_saved_at >= 60.0 * minutes

    # --- the loop ------------------------------------------------------------------------------------------------

    def _pretraining(self) -> bool:
        return (not self._collecting() and self.counters.pretrain_updates < self.schedule.pretrain_model_updates
                and self._replay_ready())

    def _replay_ready(self) -> bool:
        """Whether the replay holds a sequence as long as an update samples (S + ac_windows_per_sequence frames).
        Updates wait for it: with no random collection (``initial_random_steps=0``, e.g. after --init), the
        actor's first steps fill the replay."""
        if not self._ready:
            self._ready = self.replay.num_sequence_starts(self.slac.config.ac_windows_per_sequence) > 0
        return self._ready

    def _collecting(self) -> bool:
        """Random actions: until initial_random_steps, and, where model pre-training follows, to the end of the
        episode in progress then, so that the pre-training and its checkpoint come between two episodes (a resume
        from there is exact)."""
        pretraining_next = self.counters.pretrain_updates < self.schedule.pretrain_model_updates
        return (self.counters.env_steps < self.schedule.initial_random_steps
                or (self._episode_open and self._episode_collecting and pretraining_next))

    def train(self) -> int:
        """Run to `total_env_steps` (or until SIGINT/SIGTERM). Returns the exit status."""
        self._session_start = self._last_saved_at = time.monotonic()
        self._wall_at_start = self.counters.wall_time_s
        self.counters.sessions += 1
        previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        c = self.counters
        self._progress = Progress(self.schedule.total_env_steps, c.env_steps, c.model_updates + c.actor_critic_updates,
                                  enabled=self.progress)
        try:
            if self.baseline is None:
                self._measure_baseline()
            if self.demos is None and self.demo_source.kind != "none" and self.stop_signal is None:
                self._collect_demos()
            if self.stop_signal is None:
                self._loop()
            if self.stop_signal is not None:
                path = self.save(f"signal {self.stop_signal}")
                if path is None:
                    self._print(f"ERROR: stopped by {self.stop_signal} at {self.counters.env_steps} env steps, but "
                                f"its checkpoint could not be written: {ckpt.describe_last_saved(self.run_dir)}")
                    return 1
                self._write_curve()
                self._print(f"stopped by {self.stop_signal} at {self.counters.env_steps} env steps; checkpoint "
                            f"{path}; resume with: vt-slac train --resume {self.run_dir}")
                return 0
            return self._finish()
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
            self._progress.close()
            self.logger.close()
            self.env.close()
            self.eval_env.close()

    def _on_signal(self, signum, frame) -> None:
        if self.stop_signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt  # a second Ctrl-C: stop now, the last complete checkpoint stays valid
        self.stop_signal = signal.Signals(signum).name

    def _measure_baseline(self) -> None:
        self._progress.phase("random baseline")
        summary = rollout.measure_random_baseline(self.eval_env, self.schedule, self.config.seed)
        self.baseline = summary.as_dict()
        (self.run_dir / report.BASELINE_FILE).write_text(json.dumps(self.baseline, indent=2))
        self.logger.scalars("baseline", {"success_rate": summary.success_rate, "return_mean": summary.return_mean}, 0)
        self._print(f"random policy: success {summary.success_rate:.2f}, return {summary.return_mean:.2f} "
                    f"over {summary.episodes} episodes")

    def _collect_demos(self) -> None:
        s = self.schedule
        self._progress.phase("expert demos" if self.demo_source.kind == "expert" else "reading demos")
        self.demos, summary = load_demos(self.demo_source, self.config.task, s.demo_noise, self.config.seed,
                                         s.camera_size, like=self.replay, occlusion=s.occlusion)
        self.logger.scalars("demos", summary.scalars(), 0)
        self._print(str(summary))

    def _start_episode(self):
        # The very first reset seeds the env; later ones continue its RNG (restored on resume).
        first = self.counters.env_steps == 0 and self.counters.episodes == 0
        obs, _ = self.env.reset(seed=self.config.seed if first else None)
        self.replay.add_first(obs)
        self.history.reset(obs)
        self._episode_collecting = self._collecting()  # before the episode opens: by the step count alone
        self._episode_open = True
        self._episode_return, self._episode_success, self._episode_length = 0.0, False, 0
        return obs

    def _out_of_time(self) -> bool:
        """True when the time budget could no longer cover the end of the run (last eval's cost, twice, for the
        final evaluation and the video, plus a checkpoint)."""
        budget = self.schedule.time_budget_s
        if budget is None:
            return False
        reserve = 2 * self._last_eval_seconds + 20.0
        return report.process_age_s() + reserve > budget

    def _loop(self) -> None:
        s, c = self.schedule, self.counters
        while self.stop_signal is None:
            if self._out_of_time():
                self.stopped_by_budget = True
                self._print(f"time budget of {s.time_budget_s:.0f} s reached at {c.env_steps} env steps: "
                            "finishing the run now")
                return
            if self._pretraining():
                self._pretrain()
                continue
            if c.env_steps >= s.total_env_steps:
                return
            if not self._episode_open:  # reset lazily: a checkpoint between episodes must precede the reset
                self._start_episode()
            self._env_step()

    def _pretrain(self) -> None:
        s, c = self.schedule, self.counters
        self._progress.phase("model pre-training")
        refresh_every = max(1, s.pretrain_model_updates // 50)
        log_every = max(1, s.pretrain_model_updates // 10)  # a line per tenth in a log without the bar
        started, updates_at_start = time.monotonic(), c.pretrain_updates
        while c.pretrain_updates < s.pretrain_model_updates and self.stop_signal is None:
            self._update_model()
            c.pretrain_updates += 1
            if c.pretrain_updates % refresh_every == 0:
                self._refresh_bar(f"pre-train {c.pretrain_updates}/{s.pretrain_model_updates}")
            if not self.progress and c.pretrain_updates % log_every == 0:
                per_update = (time.monotonic() - started) / (c.pretrain_updates - updates_at_start)
                self._print(f"model pre-training: {c.pretrain_updates}/{s.pretrain_model_updates} updates "
                            f"({per_update:.2f} s per update)")
            if c.pretrain_updates < s.pretrain_model_updates and self._checkpoint_overdue():
                self.save("periodic (time)")
        if self.stop_signal is None:
            self.logger.scalars("train", self.losses, c.env_steps)
            self.save("end of model pre-training")

    def _env_step(self) -> None:
        s, c = self.schedule, self.counters
        collecting = self._collecting()
        if collecting:
            action = self.action_rng.uniform(self.env.action_space.low, self.env.action_space.high).astype(np.float32)
        else:
            action = self.actor(self.history)
        obs, reward, terminated, truncated, info = self.env.step(action)
        c.env_steps += 1
        self._episode_return += float(reward)
        self._episode_success |= bool(info.get("is_success", False))
        self._episode_length += 1
        self.replay.add(action, float(reward), bool(terminated), obs, bool(terminated or truncated))
        self.history.append(action, obs)
        if not collecting and c.env_steps % s.update_every == 0 and self._replay_ready():
            self._update_round()
        self._progress.step()
        if c.env_steps % s.checkpoint_every_steps == 0 and c.env_steps < s.total_env_steps:
            self._checkpoint_pending = True
        if terminated or truncated:
            c.episodes += 1
            c.interval_episodes += 1
            c.interval_successes += int(self._episode_success)
            self._log_episode("collect" if collecting else "learn")
            if c.episodes % s.eval_every_episodes == 0:
                self._evaluate()
            self._episode_open = False
            overdue = c.env_steps < s.total_env_steps and self._checkpoint_overdue()
            # every periodic checkpoint waits for the episode's end, before the next reset: a resume from it replays
            # the very same run (one in mid-episode would start a new episode)
            if self._checkpoint_pending or overdue:
                self.save("periodic" if self._checkpoint_pending else "periodic (time)")
                self._checkpoint_pending = False

    def _update_round(self) -> None:
        """The configured model and actor-critic updates. Paired ones go through `SLAC.update`, which shares one
        sampled batch (and its encoder features) between both steps when the config allows it."""
        s, c = self.schedule, self.counters
        paired = min(s.model_updates_per_round, s.actor_critic_updates_per_round)
        for _ in range(paired):
            self._record_losses(self.slac.update(self.replay, demos=self.demos))
            c.model_updates += 1
            c.actor_critic_updates += 1
        for _ in range(s.model_updates_per_round - paired):
            self._update_model()
        for _ in range(s.actor_critic_updates_per_round - paired):
            cfg = self.slac.config
            windows = cfg.ac_windows_per_sequence
            batch = self.slac.sample(self.replay, cfg.ac_batch_size // windows, demos=self.demos, windows=windows)
            self._record_losses(self.slac.update_actor_critic(batch))
            c.actor_critic_updates += 1

    def _update_model(self) -> None:
        batch = self.slac.sample(self.replay, self.slac.config.model_batch_size, demos=self.demos)
        self._record_losses(self.slac.update_model(batch))
        self.counters.model_updates += 1

    def _record_losses(self, metrics: dict) -> None:
        # "model/model_loss" -> "model_loss": the CSV columns and the progress bar use the short names
        self.losses.update({k.rsplit("/", 1)[-1]: v for k, v in _floats(metrics).items()})

    def _evaluate(self) -> None:
        c = self.counters
        self._progress.phase("evaluating")
        started = time.monotonic()
        s = self.schedule
        stochastic = s.eval_episodes if s.eval_stochastic_episodes is None else s.eval_stochastic_episodes
        evaluation = rollout.evaluate(self.eval_env, self.slac, s.eval_episodes, rollout.eval_seed(self.config.seed),
                                      stochastic_episodes=stochastic)
        self._last_eval_seconds = time.monotonic() - started
        c.evaluations += 1
        self._sync_wall_time()
        self.last_eval = {"env_steps": c.env_steps, **evaluation.deterministic.as_dict()}
        if evaluation.stochastic is not None:
            self.last_eval["stochastic_success_rate"] = evaluation.stochastic.success_rate
        self.logger.evaluation(asdict(c), evaluation, self.losses)
        c.interval_episodes = c.interval_successes = 0
        self._refresh_bar()

    def _log_episode(self, phase: str) -> None:
        self._sync_wall_time()
        self.logger.episode(asdict(self.counters), self._episode_return, self._episode_success, self._episode_length,
                            phase, self.losses)
        self._refresh_bar()

    # --- the end of a run ----------------------------------------------------------------------------------------

    def _finish(self) -> int:
        c = self.counters
        if self.last_eval is None or self.last_eval["env_steps"] != c.env_steps:
            self._evaluate()
        video = self._record_video() if self.schedule.video else None
        if self.save("end of run") is None:  # not a finished run: no summary.json, a non-zero exit
            self._print(f"ERROR: the run reached {c.env_steps} env steps but its final checkpoint could not be "
                        f"written; {ckpt.describe_last_saved(self.run_dir)}. Free the space, then vt-slac train "
                        f"--resume {self.run_dir} redoes the rest.")
            return 1
        self._write_curve()
        self._sync_wall_time()
        report.write_summary(self.run_dir, self.config, asdict(c), final_eval=self.last_eval, baseline=self.baseline,
                             policy=self.slac, stopped_by_budget=self.stopped_by_budget, video=video)
        self._print(f"done: {c.env_steps} env steps in {c.wall_time_s / 60:.1f} min; final success "
                    f"{self.last_eval['success_rate']:.2f} (random {self.baseline['success_rate']:.2f}); "
                    f"run folder {self.run_dir}")
        return 0

    def _record_video(self) -> Path | None:
        self._progress.phase("recording video")
        return rollout.record_episode_video(self.slac, self.config.task, rollout.eval_seed(self.config.seed),
                                            self.run_dir / report.VIDEO_FILE, camera_size=self.schedule.camera_size,
                                            occlusion=self.schedule.occlusion)[1]

    def _write_curve(self) -> None:
        c = self.config
        report.write_curve(self.run_dir, self.baseline, f"{c.task} / {c.encoder} / seed {c.seed} ({c.preset})")

    # --- progress ------------------------------------------------------------------------------------------------

    def _sync_wall_time(self) -> None:
        self.counters.wall_time_s = self._wall_at_start + time.monotonic() - self._session_start

    def _refresh_bar(self, phase: str | None = None) -> None:
        c = self.counters
        self._progress.show(phase or ("collecting" if self._collecting() else "learning"),
                            c.model_updates + c.actor_critic_updates,
                            None if self.last_eval is None else self.last_eval["success_rate"])

    def _print(self, message: str) -> None:
        self._progress.print(message)


def _floats(values: dict) -> dict:
    return {k: float(v) for k, v in (values or {}).items() if np.ndim(v) == 0}
