"""Where a dataset or a policy comes from: the one place ``hf://`` addresses are resolved.

A local path passes through; ``hf://ORG/NAME[@REV]`` is pulled from the Hugging Face Hub
and verified first (`navdata.hub`), and the local copy is handed down. This module sits
above `navdata.dataset` and `navdata.eval` (neither imports the Hub module): the
``navdata`` command and the public entry points `load`, `load_submission` and `evaluate`
(also ``navdata.load`` / ``navdata.evaluate``) call it.

    >>> import navdata
    >>> ds = navdata.load("hf://org/corridor-expert@v1.0.0")      # pulled, verified, opened
    >>> res = navdata.evaluate("hf://org/td3-corridor@v1.0.0", "navdata-v1-val")
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from navdata.dataset.reader import NavDataset
    from navdata.eval.harness import EvalResult
    from navdata.eval.submission import Submission

HF_SCHEME = "hf://"


def is_hub_address(source: object) -> bool:
    """Whether `source` is an ``hf://`` address (a str starting with it)."""
    return isinstance(source, str) and source.startswith(HF_SCHEME)


def dataset_path(source: str | Path) -> Path:
    """A local dataset directory for `source`: the path itself, or the verified local copy
    of an ``hf://ORG/NAME[@REV]`` dataset (downloaded once, `navdata.hub.resolve_dataset`)."""
    if is_hub_address(str(source)):
        from navdata.hub import resolve_dataset

        return Path(resolve_dataset(str(source)))
    return Path(source)


def policy_source(policy: Any, config_path: str | Path | None = None,
                  policy_id: str | None = None) -> tuple[Any, str | Path | None, str | None]:
    """(policy, config_path, policy_id) with an ``hf://`` weights-only policy replaced by
    its pulled, sha256-checked local weights, their config and the Hub id (an explicit
    `policy_id` wins); anything else passes through. Code is never pulled."""
    if not is_hub_address(policy):
        return policy, config_path, policy_id
    from navdata.hub import pull_policy

    weights, pulled_config, hub_id = pull_policy(policy)
    return str(weights), pulled_config, policy_id or hub_id


def load(source: str | Path) -> NavDataset:
    """Open a dataset directory or ``hf://ORG/NAME[@REV]`` (`navdata.dataset.load` after
    `dataset_path`)."""
    from navdata.dataset.reader import load as load_local

    return load_local(dataset_path(source))


def load_submission(policy: Any, *, config_path: str | Path | None = None,
                    policy_id: str | None = None, **kwargs: Any) -> Submission:
    """`navdata.eval.submission.load_submission`, also for ``hf://`` weights."""
    from navdata.eval.submission import load_submission as load_local

    policy, config_path, policy_id = policy_source(policy, config_path, policy_id)
    return load_local(policy, config_path=config_path, policy_id=policy_id, **kwargs)


def evaluate(policy: Any, suite: Any, **kwargs: Any) -> EvalResult:
    """`navdata.eval.evaluate`, also for an ``hf://`` weights-only policy."""
    from navdata.eval.harness import evaluate as evaluate_local
    from navdata.eval.submission import Submission

    if not isinstance(policy, Submission) and is_hub_address(policy):
        policy = load_submission(policy)
    return evaluate_local(policy, suite, **kwargs)
