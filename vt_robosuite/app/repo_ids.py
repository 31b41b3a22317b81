"""Hub repo ids as they enter the app (`--repo-id`, a Hub id given where a folder could be): one check for all."""

from __future__ import annotations


def check_repo_id(value: str, flag: str = "--repo-id", *, not_a_folder: bool = False) -> str:
    """`value` when it is a Hub repo id USER/NAME, else a UsageError naming `flag`, the value and the rule broken.

    The one check for every repo id that enters the app (record, push, a Hub id given to eval or record): it is
    huggingface_hub's own validator plus a required namespace. An id also names a folder
    (`$HF_LEROBOT_HOME/<id>`, the Hub cache), so `../x`, `a/b/c` or `/abs` must never pass. `not_a_folder`: the
    value could also have been a local folder, and the message says there is none.
    """
    from huggingface_hub.utils import HFValidationError, validate_repo_id

    from vt_robosuite.app.tasks import UsageError

    text = str(value)
    try:
        validate_repo_id(text)
        if text.count("/") != 1:
            raise HFValidationError(f"The namespace (a user or organisation) is missing, e.g. alice/{text}.")
    except HFValidationError as error:
        folder = "no such local folder, and " if not_a_folder else ""
        raise UsageError(f"{flag} {text!r}: {folder}not a Hub repo id of the form USER/NAME. {error}") from None
    return text


def is_hub_repo_id(value: str) -> bool:
    """Whether `check_repo_id` accepts `value`."""
    from vt_robosuite.app.tasks import UsageError

    try:
        check_repo_id(value)
    except UsageError:
        return False
    return True
