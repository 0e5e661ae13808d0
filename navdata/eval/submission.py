"""The three ways to submit a policy, resolved into one picklable `Submission`.

1. **object**: any Python object implementing `navdata.policy.Policy`, run
   in-process (reference policies, people's own scripts).
2. **code**: a directory with ``policy.py`` defining ``make_policy()``, a
   ``FILE.py[:factory]``, ``DIR:factory`` or an importable ``module:factory``;
   run only in sandboxed worker processes (`navdata.eval.sandbox`).
3. **weights**: a ``.safetensors`` file plus a JSON MLP config (beside it as
   ``NAME.json`` or given explicitly), evaluated in-process with numpy
   (`navdata.eval.mlp`); no submitted code runs.

Built-in names: ``expert`` (A* + DWA, privileged), ``random``, ``goal-seeker``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navdata.eval.sandbox import SandboxConfig, SandboxedPolicy, SubmissionError, parse_submission
from navdata.sim.config import SimConfig

BUILTINS = ("expert", "random", "goal-seeker")


@dataclass(frozen=True)
class Submission:
    """A policy to evaluate, as a recipe `build()` can run in any process."""

    kind: str
    """``builtin``, ``object``, ``code`` or ``weights``."""
    policy_id: str
    """Human-readable id (leaderboard row name)."""
    policy_hash: str
    """sha256 identifying the policy's code/weights/config ("" for unhashable objects)."""
    spec: str = ""
    """Builtin name, code spec or weights path."""
    config_path: str | None = None
    """Weights config path (weights kind)."""
    sandbox: SandboxConfig = field(default_factory=SandboxConfig)
    """Limits of sandboxed code submissions."""
    obj: Any = None
    """The in-process object (object kind)."""

    def build(self, n_envs: int = 1, sim_config: SimConfig | None = None) -> Any:
        """Instantiate the policy for `n_envs` envs of `sim_config` (starts the sandbox
        worker for code submissions)."""
        if self.kind == "object":
            return self.obj
        if self.kind == "builtin":
            return make_builtin(self.spec, n_envs, sim_config)
        if self.kind == "weights":
            from navdata.eval.mlp import load_weights_policy

            return load_weights_policy(self.spec, self.config_path)[0]
        policy = SandboxedPolicy(parse_submission(self.spec), self.sandbox)
        policy.start()
        return policy

    def describe(self) -> dict[str, Any]:
        """JSON-able metadata recorded in results."""
        d: dict[str, Any] = {"id": self.policy_id, "kind": self.kind, "hash": self.policy_hash}
        if self.kind == "weights":
            from navdata.eval.mlp import check_config

            cpath = Path(self.config_path) if self.config_path else Path(self.spec).with_suffix(
                ".json")
            d["config"] = check_config(json.loads(cpath.read_text()))
        if self.kind == "builtin":
            d["config"] = builtin_config(self.spec)
        return d


def make_builtin(name: str, n_envs: int = 1, sim_config: SimConfig | None = None) -> Any:
    """A reference policy by name, for `n_envs` envs driven with `sim_config`."""
    from navdata.policies import GoalSeekerConfig, GoalSeekerPolicy, RandomPolicy

    sim_config = sim_config or SimConfig()
    if name == "random":
        return RandomPolicy(seed=0)
    if name == "goal-seeker":
        return GoalSeekerPolicy(GoalSeekerConfig(w_max=sim_config.robot.w_max))
    if name == "expert":
        try:
            from navdata.experts import ExpertPolicy
        except ImportError:  # not re-exported (yet)
            from navdata.experts.policy import ExpertPolicy

        return ExpertPolicy(n_envs, sim_config)
    raise SubmissionError(f"unknown built-in policy {name!r} (known: {', '.join(BUILTINS)})")


def builtin_config(name: str) -> dict[str, Any]:
    import dataclasses

    policy = make_builtin(name)
    cfg = getattr(policy, "config", None)
    if cfg is not None and dataclasses.is_dataclass(cfg):
        return {"name": name, **dataclasses.asdict(cfg)}
    return {"name": name, "seed": getattr(policy, "seed", None)}


def load_submission(policy: Any, *, config_path: str | Path | None = None,
                    sandbox: SandboxConfig | None = None, policy_id: str | None = None
                    ) -> Submission:
    """Resolve what the user passed (object, builtin name, weights or code path)."""
    from navdata import __version__

    sandbox = sandbox or SandboxConfig()
    if isinstance(policy, Submission):
        return policy
    if not isinstance(policy, (str, Path)):
        if not all(callable(getattr(policy, m, None)) for m in ("act", "reset")):
            raise SubmissionError(f"{type(policy).__name__} does not implement act() and reset()")
        return Submission("object", policy_id or type(policy).__name__, "", obj=policy)
    spec = str(policy)
    if spec.startswith("hf://"):  # weights-only from the Hub, sha256-checked; never code
        from navdata.hub import pull_policy

        weights, config_path, hub_id = pull_policy(spec)
        spec, policy_id = str(weights), policy_id or hub_id
    if spec in BUILTINS:
        cfg = json.dumps(builtin_config(spec), sort_keys=True, default=str)
        h = hashlib.sha256(f"builtin:{spec}:{__version__}:{cfg}".encode()).hexdigest()
        return Submission("builtin", policy_id or spec, h, spec, sandbox=sandbox)
    if spec.endswith(".safetensors"):
        from navdata.eval.mlp import load_weights_policy

        _, h = load_weights_policy(spec, config_path)  # validates now: one-line errors early
        name = policy_id or Path(spec).stem
        return Submission("weights", name, h, str(Path(spec).resolve()),
                          str(Path(config_path).resolve()) if config_path else None, sandbox)
    sub = parse_submission(spec)
    name = policy_id or (sub.root.name if sub.root is not None and sub.entry == "policy.py"
                         else Path(sub.entry).stem if sub.kind == "file" else sub.entry)
    spec_abs = f"{sub.root / sub.entry}:{sub.factory}" if sub.root is not None else spec
    return Submission("code", name, sub.policy_hash, spec_abs, sandbox=sandbox)
