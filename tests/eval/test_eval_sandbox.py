"""Sandboxed code submissions: the protocol works, and every misbehaviour is stopped."""

from __future__ import annotations

import os

import numpy as np
import pytest

from navdata.eval.protocol import ProtocolError, decode_arrays, encode_frame, read_frame
from navdata.eval.sandbox import (
    PolicyFailure,
    SandboxConfig,
    SandboxedPolicy,
    SubmissionError,
    parse_submission,
)

from .conftest import assert_act_fails

FAST = SandboxConfig(step_timeout=2.0, startup_timeout=30.0, memory_limit=1 << 30,
                     output_limit=256 << 10)
GOOD = "return np.tile(np.array([0.5, -0.25], np.float32), (n, 1))"


def _obs(n: int = 3) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {"state": rng.random((n, 40), dtype=np.float32),
            "scan": rng.random((n, 360), dtype=np.float32)}


def test_frame_round_trip_and_size_checks():
    a = np.arange(6, dtype=np.float32).reshape(3, 2)
    frame = encode_frame({"type": "action"}, [("action", a)])
    r, w = os.pipe()
    os.write(w, frame)
    header, payload = read_frame(r)
    assert header["type"] == "action"
    np.testing.assert_array_equal(decode_arrays(header, payload)["action"], a)
    os.write(w, frame)
    with pytest.raises(ProtocolError, match="too large"):
        read_frame(r, max_payload=8)
    os.close(r)
    os.close(w)
    with pytest.raises(ProtocolError, match="trailing"):
        decode_arrays({"arrays": [["a", [1]]]}, b"\0" * 8)


def test_good_submission_runs_isolated(tmp_path, write_policy):
    with SandboxedPolicy(str(write_policy(tmp_path, GOOD)), FAST) as p:
        p.reset(np.arange(3))
        a = p.act(_obs())
        iso = p.isolation()
    np.testing.assert_array_equal(a, np.tile([0.5, -0.25], (3, 1)).astype(np.float32))
    assert iso["kind"] == "bubblewrap" and iso["network_isolated"] is True
    assert iso["pid_namespace"] is True
    assert iso["identity"] == ("per-run uid" if os.geteuid() == 0 else "user namespace")


def test_worker_sees_clean_environment(tmp_path, write_policy):
    os.environ["NAVDATA_SECRET_TEST"] = "leak"
    body = """
import os
ok = "NAVDATA_SECRET_TEST" not in os.environ and os.getcwd() != "/work"
return np.full((n, 2), 0.5 if ok else -0.5, np.float32)
"""
    try:
        with SandboxedPolicy(str(write_policy(tmp_path, body)), FAST) as p:
            a = p.act(_obs(1))
    finally:
        del os.environ["NAVDATA_SECRET_TEST"]
    assert a[0, 0] == 0.5


@pytest.mark.parametrize(
    "body, header, reason",
    [
        ("raise RuntimeError('boom')", "", "policy raised RuntimeError: boom"),
        ("import time\ntime.sleep(60)", "", "timed out"),
        ("return np.zeros((n + 1, 2), np.float32)", "", "shape"),
        ("""import sys
sys.stdout.write("x" * (4 << 20))
sys.stdout.flush()
return np.zeros((n, 2), np.float32)""", "", "printed more than"),
        ("big = np.ones(1 << 31, np.uint8)\nreturn np.zeros((n, 2), np.float32)", "",
         "memory"),
        ("import os\nos._exit(3)", "", "exit status 3"),
    ],
    ids=["raises", "hangs", "wrong-shape", "prints-megabytes", "exhausts-memory", "exits"],
)
def test_misbehaviour_is_stopped(tmp_path, write_policy, body, header, reason):
    assert_act_fails(write_policy(tmp_path, body, header=header), FAST, reason)


def test_failure_at_import_is_reported(tmp_path, write_policy):
    d = write_policy(tmp_path, GOOD, header="raise ImportError('no such thing')")
    with pytest.raises(PolicyFailure, match="ImportError: no such thing"):
        SandboxedPolicy(str(d), FAST).start()


def test_privileged_submission_refused(tmp_path, write_policy):
    d = write_policy(tmp_path, GOOD)
    (d / "policy.py").write_text((d / "policy.py").read_text().replace(
        "privileged = False", "privileged = True"))
    with pytest.raises(PolicyFailure, match="cannot be privileged"):
        SandboxedPolicy(str(d), FAST).start()


def test_bad_submission_specs(tmp_path, write_policy):
    with pytest.raises(SubmissionError, match="does not exist"):
        parse_submission(str(tmp_path / "nope"))
    with pytest.raises(SubmissionError, match="has no policy.py"):
        parse_submission(str(tmp_path))
    (tmp_path / "x.txt").write_text("")
    with pytest.raises(SubmissionError, match="not a .py file"):
        parse_submission(str(tmp_path / "x.txt"))
    sub = parse_submission(f"{write_policy(tmp_path, GOOD)}/policy.py:make_policy")
    assert sub.kind == "file" and sub.factory == "make_policy"
    assert parse_submission("some.module:factory").kind == "module"


def test_limits_record_who_enforces_them(tmp_path, write_policy, monkeypatch):
    from navdata.eval import isolation

    monkeypatch.delenv(isolation.CGROUP_ENV, raising=False)
    with SandboxedPolicy(str(write_policy(tmp_path, GOOD)), FAST) as p:
        p.act(_obs())
        iso = p.isolation()
    assert iso["enforcement"] == {"memory": "watcher", "cpu_share": "one session"}
    # a delegated cgroup v2 directory (here a stand-in: this host delegates none): each
    # sandbox gets a child with the memory limit, and its processes are moved into it first
    fake = tmp_path / "cg"
    fake.mkdir()
    (fake / "cgroup.subtree_control").write_text("cpu memory pids\n")
    monkeypatch.setenv(isolation.CGROUP_ENV, str(fake))
    made = []
    real = isolation.SandboxCgroup.__init__

    def init(self, parent, memory_limit, max_processes):
        made.append(self)
        real(self, parent, memory_limit, max_processes)

    monkeypatch.setattr(isolation.SandboxCgroup, "__init__", init)
    monkeypatch.setattr(isolation.SandboxCgroup, "remove", lambda self: None)
    orig_write = isolation.SandboxCgroup._write

    def write(self, name, value, required=False):  # a real cgroup has these files already
        (self.path / name).touch()
        orig_write(self, name, value, required)

    monkeypatch.setattr(isolation.SandboxCgroup, "_write", write)
    with SandboxedPolicy(str(write_policy(tmp_path, GOOD, name="b")), FAST) as p:
        p.act(_obs())
        iso = p.isolation()
    assert iso["enforcement"] == {"memory": "cgroup", "cpu_share": "cgroup"}
    (cg,) = made
    assert (cg.path / "memory.max").read_text() == str(FAST.memory_limit)
    assert (cg.path / "memory.oom.group").read_text() == "1"
    assert (cg.path / "cgroup.procs").read_text().strip() == "0"  # written by the sandbox's sh
    monkeypatch.setenv(isolation.CGROUP_ENV, str(tmp_path / "none"))
    with pytest.raises(isolation.SandboxUnavailable, match="not a cgroup v2 directory"):
        SandboxedPolicy(str(write_policy(tmp_path, GOOD, name="c")), FAST).start()
