"""`vt-slac compare --ray ADDRESS`: the grid's cells as Ray tasks, on a cluster or a local Ray instance.

Each cell is one Ray task that runs the cell's `vt-slac train` command (the same command the local runner starts:
a fresh run, or `--resume` of a started one) in a subprocess on whichever node Ray places it, asking for the cell's
CPUs (its torch threads) and, with `--device cuda`, one GPU. Ray schedules as many at once as the cluster's free
resources allow. Every node runs the project from its own installed environment (the same `uv sync`), and the run
folders and logs are written under `--out`, which must be a path every node can read and write (a shared
filesystem): that is where the figure, the table and a resubmitted grid find the cells' results and checkpoints.
Ray is an optional extra (`uv sync --extra ray`).
"""

from __future__ import annotations

from pathlib import Path

from vt_robosuite.app.tasks import UsageError

LOCAL = "local"  # --ray local: start a Ray instance on this machine (for trying a grid, and for the tests)


def _run_cell(command: list[str], log_path: str) -> int:
    """The body of a cell's Ray task: the train command, with this node's Python, logging to ``log_path``."""
    import subprocess
    import sys

    with open(log_path, "a") as log:
        return subprocess.run([sys.executable, *command[1:]], stdout=log, stderr=subprocess.STDOUT).returncode


def start_local_ray(ray, attempts: int = 3) -> None:
    """`ray.init()` for --ray local, tried again when the node did not come up in time.

    Ray gives a starting node a fixed 30 s (not configurable) for its raylet to register, and the raylet first waits
    for two Python agents to start: on a 2-core machine busy with other work that can run out. The processes a
    failed start spawned are this process's new children; they are killed before the next try."""
    import psutil

    me = psutil.Process()
    before = {child.pid for child in me.children(recursive=True)}
    for attempt in range(1, attempts + 1):
        try:
            ray.init(include_dashboard=False, log_to_driver=False)
            return
        except Exception as error:  # Ray raises a bare Exception for this one
            if "timed out during startup" not in str(error) or attempt == attempts:
                raise
        spawned = [child for child in me.children(recursive=True) if child.pid not in before]
        for child in spawned:
            try:
                child.kill()
            except psutil.NoSuchProcess:
                pass
        psutil.wait_procs(spawned, timeout=10)
        print(f"the local Ray node did not register within Ray's 30 s (a busy machine?): start {attempt + 1} of "
              f"{attempts}", flush=True)


def run_grid_on_ray(cells: list, commands: dict, out: Path, address: str, cpus_per_cell: int, gpus_per_cell: int,
                    on_finished=None) -> list:
    """Submit every cell's command as a Ray task and wait for them all; ``on_finished`` after each. Returns the
    failed cells."""
    import os

    # Ray's hook for drivers started by `uv run` would ship the working directory (run folders and checkpoints
    # included: gigabytes) to every worker and build a new environment there. Each node runs its own installed
    # environment instead, and the run folders live on the shared --out.
    os.environ.setdefault("RAY_ENABLE_UV_RUN_RUNTIME_ENV", "0")
    try:
        import ray
        from ray._private import ray_constants
    except ImportError:
        raise UsageError("--ray needs Ray: uv sync --extra ray (or pip install 'ray>=2.60')") from None
    ray_constants.RAY_ENABLE_UV_RUN_RUNTIME_ENV = False  # that variable's value, read at ray.init (ray was imported)
    started_here = not ray.is_initialized()
    if started_here:
        if address == LOCAL:
            start_local_ray(ray)
        else:
            try:
                ray.init(address=address, log_to_driver=False)
            except ConnectionError as error:
                raise UsageError(f"--ray {address}: no Ray cluster answers there ({error})") from None
    task = ray.remote(_run_cell).options(num_cpus=cpus_per_cell, num_gpus=gpus_per_cell, max_retries=0)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    pending = {}
    for cell in cells:
        print(f"submit {cell.name}: {' '.join(commands[cell][1:])}", flush=True)
        pending[task.remote(commands[cell], str((out / "logs" / f"{cell.name}.log").resolve()))] = cell
    failed = []
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            cell = pending.pop(done[0])
            try:
                code = ray.get(done[0])
            except ray.exceptions.RayError as error:  # the task itself died (a node lost): the cell resumes later
                print(f"FAILED {cell.name}: {error}", flush=True)
                failed.append(cell)
            else:
                print(f"{'done' if code == 0 else f'FAILED (exit {code})'} {cell.name}", flush=True)
                if code != 0:
                    failed.append(cell)
            if on_finished is not None:
                on_finished()
    finally:
        if started_here:
            ray.shutdown()
    return failed
