"""Shared fixtures of the eval tests: a tiny standard-style suite and policy directories."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from navdata.eval.standard import SuiteBuildConfig, build_standard_suite

TINY = SuiteBuildConfig(worlds_per_family=1, tasks_per_world=2, time_factor=3.0,
                        min_steps=40, max_steps=250)


@pytest.fixture(scope="session")
def tiny_suite():
    """8 tasks (2 per family) from the test seeds, short step limits."""
    return build_standard_suite("test", TINY)


@pytest.fixture(scope="session")
def tiny_suite_file(tiny_suite, tmp_path_factory):
    path = tmp_path_factory.mktemp("suites") / "tiny.json"
    tiny_suite.save(path)
    return path


@pytest.fixture
def write_policy():
    """The `_write_policy` helper."""
    return _write_policy


def _write_policy(root: Path, act_body: str, *, header: str = "", name: str = "sub") -> Path:
    """A code submission directory whose act() runs `act_body` (obs in scope, n = batch)."""
    d = root / name
    d.mkdir(parents=True, exist_ok=True)
    src = f'''
import numpy as np
{header}

class Policy:
    privileged = False

    def reset(self, env_ids, *, worlds=None, goals=None):
        pass

    def act(self, obs):
        n = obs["state"].shape[0]
{textwrap.indent(textwrap.dedent(act_body), " " * 8)}

def make_policy():
    return Policy()
'''
    (d / "policy.py").write_text(src)
    return d


def assert_act_fails(submission: Path, config, reason: str) -> None:
    """Start `submission` sandboxed with `config`; its first act() must fail with `reason`."""
    import numpy as np

    from navdata.eval.sandbox import PolicyFailure, SandboxedPolicy

    obs = {"state": np.zeros((2, 40), np.float32), "scan": np.ones((2, 360), np.float32)}
    p = SandboxedPolicy(str(submission), config)
    p.start()
    try:
        with pytest.raises(PolicyFailure, match=reason):
            p.act(obs)
    finally:
        p.close()
