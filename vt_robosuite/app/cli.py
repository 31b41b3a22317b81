"""`vt-slac` console entry point: one subcommand per module, each with `add_arguments(parser)` and `run(args)`."""

from __future__ import annotations

import argparse
import importlib
import sys

# Exit status: 0 done, 2 a usage error (bad flags or paths, an unusable checkpoint or dataset: nothing was done),
# 1 the Hub could not do it (the message says what to do) or the work failed; a subcommand may return 1 itself.

# subcommand -> (module, one-line help). Modules are imported only when their subcommand runs, so
# `vt-slac --help` stays fast and a broken optional dependency only affects its own subcommand.
SUBCOMMANDS = {
    "train": ("vt_robosuite.app.train", "train SLAC online in a vt_robosuite task (default: the README's main job)"),
    "eval": ("vt_robosuite.app.evaluate", "evaluate a checkpoint (local folder or Hub id) in robosuite"),
    "compare": ("vt_robosuite.app.compare", "run a task x encoder x seed grid and draw the comparison"),
    "record": ("vt_robosuite.app.record", "record rollouts (expert or policy) as a LeRobotDataset"),
    "push": ("vt_robosuite.app.push", "upload a checkpoint with its model card to the Hugging Face Hub"),
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        argv = ["train"]  # the README's main job
    parser = argparse.ArgumentParser(prog="vt-slac")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{" + ",".join(SUBCOMMANDS) + "}")
    wanted = argv[0]
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sub_parser = sub.add_parser(name, help=help_text, description=help_text)
        sub_parser.set_defaults(_module=module_name)
        if name == wanted:
            importlib.import_module(module_name).add_arguments(sub_parser)
    args = parser.parse_args(argv)
    module = importlib.import_module(args._module)
    from vt_slac.cpu_memory import reuse_freed_memory  # process-wide malloc tuning: the program's, not a model's

    reuse_freed_memory()
    from vt_robosuite.app.checkpoint import CheckpointError
    from vt_robosuite.app.hub import HubError
    from vt_robosuite.app.tasks import UsageError

    try:
        return int(module.run(args) or 0)
    except (UsageError, CheckpointError) as error:
        print(f"vt-slac {args.command}: error: {error}", file=sys.stderr)
        return 2
    except HubError as error:  # one paragraph of advice
        print(f"vt-slac {args.command}: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
