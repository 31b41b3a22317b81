"""`vt-slac push`: upload a pretrained policy folder with its model card to the Hugging Face Hub.

    vt-slac push --policy.path runs/DoorOpen-v0/fusion/seed0/checkpoints/step_000200000/pretrained_model \\
                 --repo-id USER/vt-slac-dooropen-fusion [--private] [--revision BRANCH] [--dataset USER/NAME]

Uploads config.json, model.safetensors, the processors and train_config.json when present, the learning curve,
and a README.md model card rendered from vt_robosuite/app/hub_cards/model_card.md (see docs/hub.md for what the card reads).
"""

from __future__ import annotations

import argparse

from vt_robosuite.app import hub
from vt_robosuite.app.cards import DEFAULT_LICENSE
from vt_robosuite.app.repo_ids import check_repo_id
from vt_robosuite.app.tasks import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy.path", dest="policy_path", required=True, metavar="DIR",
                        help="pretrained policy folder (config.json + model.safetensors), e.g. "
                             "<run>/checkpoints/<step>/pretrained_model")
    parser.add_argument("--repo-id", dest="repo_id", required=True, metavar="USER/NAME",
                        help="model repo to create or update on the Hub")
    parser.add_argument("--private", action="store_true", help="create the repo as private (ignored if it exists)")
    parser.add_argument("--revision", default=None, metavar="BRANCH",
                        help="branch to commit to (created from main when missing); default main")
    parser.add_argument("--dataset", default=None, metavar="USER/NAME",
                        help="dataset the policy was trained on, for the card (default: what the run folder says)")
    parser.add_argument("--license", default=DEFAULT_LICENSE, help="license for the card (default %(default)s)")
    parser.add_argument("--dry-run", action="store_true",
                        help="no network: list the files that would be uploaded and print the model card")


def run(args: argparse.Namespace) -> int:
    check_repo_id(args.repo_id)  # a usage error (exit 2, in cli.main) before any file is read
    try:
        if args.dry_run:
            return _dry_run(args)
        url = hub.push_policy(args.policy_path, args.repo_id, private=True if args.private else None,
                              revision=args.revision, license=args.license, dataset=args.dataset)
    except FileNotFoundError as error:  # not a policy folder: a usage error (exit 2); Hub errors: cli.main
        raise UsageError(str(error)) from error
    print(f"Pushed {args.policy_path} to {args.repo_id}: {url}")
    return 0


def _dry_run(args: argparse.Namespace) -> int:
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory(prefix="vt-slac-push-") as staging:
        hub.stage_policy(args.policy_path, args.repo_id, Path(staging), license=args.license, dataset=args.dataset)
        names = sorted(p.name for p in Path(staging).iterdir())
        print(f"would upload to {args.repo_id}: {', '.join(names)}\n")
        print((Path(staging) / "README.md").read_text())
    return 0
