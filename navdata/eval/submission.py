"""The three ways to submit a policy, resolved into one picklable `Submission`.

1. **object**: any Python object implementing `navdata.policy.Policy`, run
   in-process (reference policies, people's own scripts).
2. **code**: a directory with ``policy.py`` defining ``make_policy()``, a
   ``FILE.py[:factory]``, ``DIR:factory`` or an installed ``module:factory``;
   run only in sandboxed worker processes (`navdata.eval.sandbox`).
3. **weights**: a ``.safetensors`` file plus a JSON MLP config (beside it as
   ``NAME.json`` or given explicitly), or a directory holding ``actor.safetensors``
   and ``actor.json``; evaluated with numpy in the same sandboxed worker as code
   (`navdata.eval.mlp`); no submitted code runs.

Code and weights are copied once per evaluation (`Submission.prepared`) and hashed as
that copy, which is what every worker (and every restart) runs.

Built-in names: ``expert`` (A* + DWA, privileged), ``random``, ``goal-seeker``; they are
reserved: no other submission may use them as its name.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import re
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from navdata.eval.sandbox import (
    CodeSubmission,
    SandboxConfig,
    SandboxedPolicy,
    SubmissionError,
    check_config_file,
    parse_submission,
    prepare,
)
from navdata.sim.config import SimConfig

BUILTINS = ("expert", "random", "goal-seeker")
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+@/-]{0,95}")
"""Policy names in results and the leaderboard: letters, digits, ``._+-`` and the ``/@``
of a Hub id (``ORG/NAME@v1.0.0``), at most 96."""


def _folded(name: str) -> str:
    """`name` case-folded with its punctuation removed: ``Expert.`` and ``goal_seeker-``
    read as ``expert`` and ``goalseeker``."""
    return re.sub(r"[^0-9a-z]+", "", name.casefold())


def reserved_look_alike(name: str) -> str | None:
    """The reserved name that `name` is, or looks like on a leaderboard (case, punctuation,
    a first path component: ``Expert``, ``expert+``, ``expert/../random``), else None."""
    for part in (name, name.split("/", 1)[0]):
        for builtin in BUILTINS:
            if _folded(part) == _folded(builtin):
                return builtin
    return None


def check_policy_name(name: str, kind: str) -> str:
    """`name` if it is a valid, unreserved row name for a `kind` submission (one line):
    neither a reserved name nor a look-alike of one (`reserved_look_alike`), no empty,
    ``.`` or ``..`` path component."""
    if not NAME_RE.fullmatch(name) or any(p in ("", ".", "..") for p in name.split("/")):
        raise SubmissionError(f"policy name {name[:80]!r} is not allowed: use 1-96 letters, "
                              "digits and ._+-/@ (give --name)")
    like = reserved_look_alike(name) if kind != "builtin" else None
    if like is not None:
        what = "reserved for" if name in BUILTINS else "too much like the name of"
        raise SubmissionError(f"policy name {name!r} is {what} the reference policy "
                              f"{like!r} (give another --name)")
    return name


def default_policy_name(text: str) -> str:
    """A valid row name derived from a path component (other characters become ``-``)."""
    name = re.sub(r"[^A-Za-z0-9._+-]+", "-", text).strip("-._+")[:64]
    return name or "policy"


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
    target: CodeSubmission | None = None
    """What the sandboxed worker runs (code, weights); its snapshot once `prepared`."""

    @contextlib.contextmanager
    def prepared(self) -> Iterator[Submission]:
        """This submission with its files snapshotted and hashed (code, weights) for the
        duration of an evaluation; the snapshot is removed afterwards."""
        if self.target is None or self.target.snapshot is not None:
            yield self
            return
        from navdata.eval.snapshot import make_workdir, remove_workdir

        work = make_workdir()
        try:
            target = prepare(self.target, work, self.sandbox)
            yield replace(self, target=target, policy_hash=target.policy_hash)
        finally:
            remove_workdir(work)

    def build(self, n_envs: int = 1, sim_config: SimConfig | None = None) -> Any:
        """Instantiate the policy for `n_envs` envs of `sim_config` (starts the sandbox
        worker for code submissions)."""
        if self.kind == "object":
            return self.obj
        if self.kind == "builtin":
            return make_builtin(self.spec, n_envs, sim_config)
        assert self.target is not None
        policy = SandboxedPolicy(self.target, self.sandbox)
        try:
            policy.start()
        except BaseException:
            policy.close()
            raise
        return policy

    def describe(self) -> dict[str, Any]:
        """JSON-able metadata recorded in results."""
        d: dict[str, Any] = {"id": self.policy_id, "kind": self.kind, "hash": self.policy_hash}
        if self.kind == "weights":
            from navdata.eval.mlp import read_config

            assert self.target is not None and self.target.root is not None
            # the snapshot's config once prepared: what ran, not what the file says now
            d["config"] = read_config(self.target.root / self.target.config)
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
    """Resolve what the user passed (object, builtin name, weights file or directory, code
    path); `policy_id` (else a name derived from the path) is checked by
    `check_policy_name`."""
    sandbox = sandbox or SandboxConfig()
    if isinstance(policy, Submission):
        return policy
    if not isinstance(policy, (str, Path)):
        if not all(callable(getattr(policy, m, None)) for m in ("act", "reset")):
            raise SubmissionError(f"{type(policy).__name__} does not implement act() and reset()")
        return Submission("object", policy_id or type(policy).__name__, "", obj=policy)
    spec = str(policy)
    if spec.startswith("hf://"):  # pulled above eval: navdata.sources
        raise SubmissionError(f"{spec}: hf:// policies are pulled by navdata.evaluate / "
                              "navdata.sources.load_submission")
    if spec in BUILTINS:
        from navdata import __version__

        if policy_id is not None and policy_id != spec:
            check_policy_name(policy_id, "builtin-renamed")
        cfg = json.dumps(builtin_config(spec), sort_keys=True, default=str)
        h = hashlib.sha256(f"builtin:{spec}:{__version__}:{cfg}".encode()).hexdigest()
        return Submission("builtin", policy_id or spec, h, spec, sandbox=sandbox)
    path = Path(spec)
    if spec.endswith(".safetensors") or (path.is_dir() and not (path / "policy.py").exists()
                                         and (path / "actor.safetensors").exists()):
        return _weights_submission(path, config_path, sandbox, policy_id)
    sub = parse_submission(spec)
    derived = (sub.root.name if sub.root is not None and sub.entry == "policy.py"
               else Path(sub.entry).stem if sub.kind == "file" else sub.entry)
    name = check_policy_name(policy_id or default_policy_name(derived), "code")
    spec_abs = f"{sub.root / sub.entry}:{sub.factory}" if sub.root is not None else spec
    return Submission("code", name, "", spec_abs, sandbox=sandbox, target=sub)


def _weights_submission(path: Path, config_path: str | Path | None, sandbox: SandboxConfig,
                        policy_id: str | None) -> Submission:
    from navdata.eval.mlp import default_config_path, load_weights_policy

    wpath = path / "actor.safetensors" if path.is_dir() else path
    cpath = Path(config_path) if config_path is not None else default_config_path(wpath)
    # validated now (bounded reads, no code runs): one-line errors before anything starts
    if cpath.is_file():
        check_config_file(cpath)
    _, h = load_weights_policy(wpath, cpath, max_bytes=sandbox.copy_limit)
    from navdata.eval import exact

    exact.warm()  # compiled here, where numba can cache it for the sandboxed workers
    derived = path.resolve().name if path.is_dir() else wpath.stem
    name = check_policy_name(policy_id or default_policy_name(derived), "weights")
    wabs, cabs = wpath.resolve(), cpath.resolve()
    target = CodeSubmission(str(path), "weights", wabs.parent, wabs.name, "", "")
    if cabs.parent != wabs.parent:  # a config elsewhere: snapshot reads it by absolute path
        target = replace(target, config=str(cabs))
    else:
        target = replace(target, config=cabs.name)
    return Submission("weights", name, h, str(wabs), str(cabs), sandbox, target=target)
