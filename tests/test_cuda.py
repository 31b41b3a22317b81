"""`--device cuda`, where a GPU is present (skipped on CPU-only machines): every encoder's SLAC update on the GPU, a
tiny `vt-slac train --device cuda` run resumed on the GPU, and its checkpoint evaluated on the CPU."""

import json

import numpy as np
import pytest
import torch
from tiny_run import SETS

from vt_robosuite.app.cli import main
from vt_slac import ENCODERS, SLAC
from vt_slac.synthetic import random_replay, tiny_config

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")

A, K = 2, 5


@pytest.mark.parametrize("encoder", ENCODERS)
def test_every_encoder_updates_on_the_gpu(encoder):
    torch.manual_seed(0)
    slac = SLAC(tiny_config(encoder=encoder), A, K).to("cuda")
    replay = random_replay(slac.config, A, K, episodes=3, steps=20)  # a CPU replay, as training keeps it
    before = {n: p.detach().clone() for n, p in slac.named_parameters()}
    metrics = slac.update(replay)
    assert all(np.isfinite(v) for v in metrics.values()), metrics
    assert all(p.device.type == "cuda" for p in slac.parameters())
    moved = {n.split(".")[0] for n, p in slac.named_parameters() if not torch.equal(before[n], p)}
    assert {"encoder", "latent", "critic", "actor", "log_alpha"} <= moved


def test_train_on_the_gpu_resume_there_and_evaluate_on_the_cpu(tmp_path):
    run_dir = tmp_path / "toy"
    common = ["--task", "ToyReach-v0", "--no-progress", "--threads", "1", "--device", "cuda", *SETS,
              "--set", "video=false"]
    assert main(["train", "--out", str(run_dir), "--steps", "200", *common]) == 0
    assert json.loads((run_dir / "run.json").read_text())["device"] == "cuda"
    assert main(["train", "--resume", str(run_dir), "--steps", "300", "--device", "cuda", "--no-progress"]) == 0
    counters = json.loads((run_dir / "summary.json").read_text())["counters"]
    assert counters["env_steps"] == 300
    summary = tmp_path / "eval.json"
    assert main(["eval", "--policy.path", str(run_dir), "--episodes", "2", "--device", "cpu",
                 "--json", str(summary)]) == 0
    assert json.loads(summary.read_text())["episodes"] == 2
