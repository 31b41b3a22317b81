"""benchmarks/results_page.py writes docs/results.md from a comparison's files: a line per cell read from its CSV and
JSON (late success pooled over the last 5 evaluations, the first evaluations at 50 % and 80 %), the table as
`vt-slac compare` wrote it."""

import csv
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from results_page import page  # noqa: E402


def test_a_cell_line_says_what_its_files_hold(tmp_path):
    results = tmp_path / "comparison"
    results.mkdir()
    (results / "comparison.md").write_text("| task | encoder |\n|---|---|\n| DoorOpen-v0 | fusion |")
    facts = {"task": "DoorOpen-v0", "encoder": "fusion", "seed": 1, "occlusion": "none", "finished": False,
             "target_env_steps": 30000, "random_success_rate": 0.25, "hardware": "a CPU"}
    (results / "DoorOpen-v0-fusion-s1.json").write_text(json.dumps(facts))
    rates = [0.0, 0.3, 0.6, 0.9, 0.8, 1.0, 0.7]  # the last 5 pool to 0.8 over 100 episodes
    with open(results / "DoorOpen-v0-fusion-s1.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, ["env_steps", "eval_success_rate", "eval_episodes", "stochastic_success_rate",
                                         "stochastic_episodes", "start_q", "start_return"])
        writer.writeheader()
        for i, rate in enumerate(rates):
            writer.writerow({"env_steps": 1000 * (i + 1), "eval_success_rate": rate, "eval_episodes": 20,
                             "stochastic_success_rate": 0.5, "stochastic_episodes": 20, "start_q": -120.4,
                             "start_return": -98.0})
    text = page(results, "comparison", tmp_path / "docs" / "results.md")
    line = next(line for line in text.splitlines() if line.startswith("- "))
    assert "**DoorOpen-v0 fusion seed 1** (unfinished, at 7,000 of 30,000; 7 evaluations)" in line
    assert "at >= 50 %: 3,000, at >= 80 %: 4,000" in line
    assert "late success, mean action: 0.80 (100 episodes)" in line and "sampled actions: 0.50" in line
    assert "random policy: 0.25" in line and "start value -120 against a discounted return of -98" in line
    assert "| DoorOpen-v0 | fusion |" in text and "](../comparison/comparison.png)" in text
