"""The navdata benchmark: suites, submissions, the batched harness, metrics, results.

    from navdata.eval import evaluate, load_suite, write_result
    result = evaluate("expert", "navdata-v1-test")      # or a Policy object, a code
    write_result(result, "results/expert")               # submission path, a .safetensors

Modules: `suite` (the suite format), `standard` (navdata-v1-val/test), `private`
(private suites from a secret seed), `submission` (the three submission kinds),
`sandbox` + `worker` + `protocol` + `isolation` + `snapshot` (sandboxed code and weights
submissions: bubblewrap, limits, the snapshot copy), `mlp` (weights-only), `harness`
(`evaluate`), `metrics`, `results`, `leaderboard`.

Names are imported lazily so that ``python -m navdata.eval.worker`` stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Suite": "suite", "SuiteTask": "suite", "SuiteError": "suite", "load_suite": "suite",
    "seal_suite_file": "suite", "SUITE_FORMAT": "suite",
    "SuiteBuildConfig": "standard", "build_standard_suite": "standard",
    "build_standard_suites": "standard",
    "Submission": "submission", "load_submission": "submission", "BUILTINS": "submission",
    "SandboxConfig": "sandbox", "SandboxedPolicy": "sandbox", "PolicyFailure": "sandbox",
    "SubmissionError": "sandbox", "SandboxUnavailable": "isolation",
    "build_private_suite": "private", "create_secret": "private",
    "MLPPolicy": "mlp", "WeightsError": "mlp", "load_weights_policy": "mlp", "save_mlp": "mlp",
    "EvalConfig": "harness", "EvalResult": "harness", "evaluate": "harness",
    "summarize": "metrics", "wilson_interval": "metrics", "bootstrap_interval": "metrics",
    "write_result": "results", "read_summary": "results", "read_episodes": "results",
    "write_leaderboard": "leaderboard",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'navdata.eval' has no attribute {name!r}")
    return getattr(importlib.import_module(f"navdata.eval.{mod}"), name)
