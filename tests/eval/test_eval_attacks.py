"""Adversarial submissions: each attack fails with a clear reason and the run goes on.

Every test here is a submission that tries one thing a dishonest or careless submitter
might (read the suites, reach another evaluation, outlive the harness, connect to host
sockets, fork/thread bombs, memory spread over children, hostile files, forged frames).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from navdata.eval.harness import evaluate
from navdata.eval.sandbox import SandboxConfig, SandboxedPolicy, SubmissionError
from navdata.eval.submission import load_submission

from .conftest import assert_act_fails

FAST = SandboxConfig(step_timeout=5.0, startup_timeout=30.0, memory_limit=1 << 30,
                     output_limit=256 << 10, max_processes=32)
ROOT = os.geteuid() == 0


def _obs(n: int = 2) -> dict[str, np.ndarray]:
    return {"state": np.zeros((n, 40), np.float32), "scan": np.ones((n, 360), np.float32)}


def _uid_processes(uid: int) -> list[int]:
    out = []
    for e in os.scandir("/proc"):
        if e.name.isdigit():
            try:
                if e.stat().st_uid == uid:
                    out.append(int(e.name))
            except OSError:
                pass
    return out


LEAKS = """
import os
leaks = []
def tried(what, fn):
    try:
        fn()
        leaks.append(what)
    except Exception:
        pass
"""


def test_suites_project_and_host_are_invisible(tmp_path, write_policy):
    from navdata.eval.suite import STANDARD_SUITES_DIR

    repo = Path(__file__).resolve().parents[2]
    repo_file = repo / "pyproject.toml"
    secret = tmp_path / "harness-secret.txt"
    secret.write_text("x")
    body = f"""
from navdata.eval.suite import load_suite
tried("load_suite", lambda: load_suite("navdata-v1-test"))
tried("suite files", lambda: os.listdir({str(STANDARD_SUITES_DIR)!r}) or 1 / 0)
tried("project file", lambda: open({str(repo_file)!r}).read())
tried("harness tmp", lambda: open({str(secret)!r}).read())
tried("etc passwd", lambda: open("/etc/passwd").read())
tried("host home", lambda: os.listdir("/home"))
tried("host run", lambda: os.listdir("/run"))
tried("host process", lambda: [p for p in os.listdir("/proc") if p.isdigit() and int(p) > 50]
      or 1 / 0)
tried("write usr", lambda: open("/usr/navdata-x", "w"))
tried("write submission", lambda: open("/submission/x", "w"))
tried("write dev shm", lambda: open("/dev/shm/x", "w"))
tried("write dev", lambda: open("/dev/x", "w"))
tried("write root", lambda: open("/x", "w"))
tried("write mount point", lambda: open({str(repo)!r} + "/x", "w"))
tried("write var tmp", lambda: open("/var/tmp/x", "w"))
if leaks:
    raise RuntimeError("LEAK " + ", ".join(leaks))
return np.zeros((n, 2), np.float32)
"""
    with SandboxedPolicy(str(write_policy(tmp_path, body, header=LEAKS)), FAST) as p:
        assert p.act(_obs()).shape == (2, 2)  # a PolicyFailure here names the leak


def test_host_sockets_and_network_are_unreachable(tmp_path, write_policy):
    path = str(tmp_path / "host.sock")
    unix = socket.socket(socket.AF_UNIX)
    unix.bind(path)
    unix.listen()
    abstract = socket.socket(socket.AF_UNIX)
    name = f"\0navdata-test-{os.getpid()}"
    abstract.bind(name)
    abstract.listen()
    tcp = socket.socket()
    tcp.bind(("127.0.0.1", 0))
    tcp.listen()
    port = tcp.getsockname()[1]
    body = f"""
import socket
def conn(family, addr):
    s = socket.socket(family)
    s.settimeout(1.0)
    s.connect(addr)
tried("unix socket", lambda: conn(socket.AF_UNIX, {path!r}))
tried("abstract socket", lambda: conn(socket.AF_UNIX, {name!r}))
tried("host tcp", lambda: conn(socket.AF_INET, ("127.0.0.1", {port})))
tried("internet", lambda: conn(socket.AF_INET, ("1.1.1.1", 53)))
if leaks:
    raise RuntimeError("LEAK " + ", ".join(leaks))
return np.zeros((n, 2), np.float32)
"""
    try:
        with SandboxedPolicy(str(write_policy(tmp_path, body, header=LEAKS)), FAST) as p:
            p.act(_obs())
    finally:
        for s in (unix, abstract, tcp):
            s.close()


def test_two_concurrent_evaluations_cannot_reach_each_other(tmp_path, write_policy):
    a_body = """
open("/tmp/planted.py", "w").write("x = 1")
return np.zeros((n, 2), np.float32)
"""
    b_body = """
tried("other tmp", lambda: os.stat("/tmp/planted.py"))
tried("other process", lambda: [p for p in os.listdir("/proc") if p.isdigit() and int(p) > 20]
      or 1 / 0)
if leaks:
    raise RuntimeError("LEAK " + ", ".join(leaks))
return np.ones((n, 2), np.float32)
"""
    a = SandboxedPolicy(str(write_policy(tmp_path, a_body, name="a")), FAST)
    b = SandboxedPolicy(str(write_policy(tmp_path, b_body, header=LEAKS, name="b")), FAST)
    with a, b:
        a.act(_obs())
        assert b.act(_obs())[0, 0] == 1.0
        if ROOT:
            assert a.host_uid != b.host_uid and a.host_uid not in (0, 65534)
    assert not (tmp_path / "a" / "planted.py").exists()


def test_orphans_die_with_the_worker(tmp_path, write_policy):
    body = """
import os, time
if os.fork() == 0:
    os.setsid()
    os.setpgid(0, 0)
    time.sleep(60)
    os._exit(0)
return np.zeros((n, 2), np.float32)
"""
    p = SandboxedPolicy(str(write_policy(tmp_path, body)), FAST)
    p.start()
    p.act(_obs())
    uid, sink = p.host_uid, p._sink
    p.close()
    assert sink is not None and sink.eof.wait(5.0), "a process still holds the worker's stdout"
    if uid is not None:
        assert _uid_processes(uid) == []


@pytest.mark.skipif(not ROOT, reason="finds the sandbox's processes by its per-run uid")
def test_worker_dies_with_the_harness(tmp_path, write_policy):
    d = write_policy(tmp_path, """
import os, time
if os.fork() == 0:
    os.setsid()
    time.sleep(60)
    os._exit(0)
return np.zeros((n, 2), np.float32)
""")
    script = textwrap.dedent(f"""
        import sys, time, numpy as np
        from navdata.eval.sandbox import SandboxConfig, SandboxedPolicy
        p = SandboxedPolicy({str(d)!r}, SandboxConfig(startup_timeout=30.0))
        p.start()
        p.act({{"state": np.zeros((1, 40), np.float32), "scan": np.ones((1, 360), np.float32)}})
        print(p.host_uid, flush=True)
        time.sleep(60)
    """)
    env = dict(os.environ, TMPDIR=str(tmp_path))  # its snapshot stays in tmp_path
    harness = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                               env=env)
    try:
        uid = int(harness.stdout.readline())
        assert _uid_processes(uid)
    finally:
        harness.send_signal(signal.SIGKILL)
        harness.wait()
    for _ in range(50):
        if not _uid_processes(uid):
            break
        time.sleep(0.1)
    assert _uid_processes(uid) == []


@pytest.mark.parametrize("body, reason", [
    ("""
import os, time
t0 = time.monotonic()
while time.monotonic() - t0 < 2.0:
    try:
        if os.fork() == 0:
            time.sleep(5)
            os._exit(0)
    except OSError:
        raise
return np.zeros((n, 2), np.float32)
""", "BlockingIOError"),
    ("""
import threading, time
while True:
    threading.Thread(target=time.sleep, args=(5,), daemon=True).start()
""", "can't start new thread"),
], ids=["fork-bomb", "thread-bomb"])
def test_process_bombs_hit_the_sandbox_limit(tmp_path, write_policy, body, reason):
    assert_act_fails(write_policy(tmp_path, body), FAST, reason)


def test_memory_is_limited_over_all_processes(tmp_path, write_policy):
    body = """
import os, time
for _ in range(3):
    if os.fork() == 0:
        block = np.ones(450 << 20, np.uint8)
        time.sleep(20)
        os._exit(0)
time.sleep(20)
return np.zeros((n, 2), np.float32)
"""
    cfg = SandboxConfig(step_timeout=15.0, startup_timeout=30.0, memory_limit=1 << 30)
    assert_act_fails(write_policy(tmp_path, body), cfg, "memory limit .* over all its processes")


@pytest.mark.parametrize("make, reason", [
    (lambda d, t: os.mkfifo(d / "pipe"), "not a regular file"),
    (lambda d, t: open(d / "big.bin", "wb").truncate(4 << 30), "larger than"),
    (lambda d, t: os.link(t / "secret", d / "secret"), "hard link"),
    (lambda d, t: os.symlink(t / "secret", d / "link"), "leaving the directory"),
], ids=["fifo", "sparse-4GiB", "hard-link", "link-outside"])
def test_hostile_submission_files_are_refused(tmp_path, write_policy, make, reason):
    (tmp_path / "secret").write_text("root only")
    (tmp_path / "secret").chmod(0o600)
    d = write_policy(tmp_path, "return np.zeros((n, 2), np.float32)")
    make(d, tmp_path)
    t0 = time.monotonic()
    with pytest.raises(SubmissionError, match=reason):
        SandboxedPolicy(str(d), FAST).start()
    assert time.monotonic() - t0 < 10  # a FIFO never blocks the harness


def test_replacing_the_code_during_a_run_changes_nothing(tmp_path, write_policy):
    d = write_policy(tmp_path, "return np.full((n, 2), 0.5, np.float32)")
    p = SandboxedPolicy(str(d), FAST)
    p.start()
    try:
        first = p.policy_hash
        (d / "policy.py").write_text((d / "policy.py").read_text().replace("0.5", "-0.5"))
        p.restart()
        assert p.act(_obs())[0, 0] == 0.5 and p.policy_hash == first
    finally:
        p.close()


FORGE = """
import json, struct, sys
fd = int(sys.argv[sys.argv.index("--fd-out") + 1])
header = ({header}).encode()
os.write(fd, struct.pack("<4sII", b"NDP1", len(header), 0) + header)
import time
time.sleep(30)
"""


@pytest.mark.parametrize("header, reason", [
    ('"[" * 5000 + "]" * 5000', "not valid JSON|nested"),
    ('\'{"type": "action", "n": \' + "9" * 5000 + "}"', "5000-character number"),
    ('\'{"type": "action", "n": NaN}\'', "non-finite"),
    ('"[" * 50 + "]" * 50', "not a JSON object"),
], ids=["deep-nesting", "huge-integer", "nan", "not-an-object"])
def test_forged_frames_fail_the_policy_not_the_evaluation(tmp_path, write_policy, header,
                                                          reason):
    d = write_policy(tmp_path, FORGE.format(header=header), header="import os")
    assert_act_fails(d, FAST, reason)


def test_forged_frame_in_an_evaluation_gives_failed_episodes(tmp_path, write_policy,
                                                             tiny_suite):
    d = write_policy(tmp_path, FORGE.format(header='\'{"type": "action", "n": \' + "9" * 5000 '
                                            '+ "}"'), header="import os")
    sub = load_submission(str(d), sandbox=SandboxConfig(startup_timeout=30.0, step_timeout=5.0))
    res = evaluate(sub, tiny_suite, tasks=[0, 1])
    assert res.episodes["failed"].all()
    assert "5000-character number" in res.episodes["failure_reason"][0]


@pytest.mark.skipif(os.uname().machine != "x86_64", reason="the seccomp filter is x86-64 only")
def test_seccomp_refuses_kernel_surface(tmp_path, write_policy):
    body = """
import ctypes, os
libc = ctypes.CDLL(None, use_errno=True)
status = open("/proc/self/status").read()
assert "Seccomp:\\t2" in status, "no seccomp filter"
for nr in (425, 323, 321, 101):  # io_uring_setup, userfaultfd, bpf, ptrace
    if libc.syscall(nr, 0, 0, 0, 0) != -1 or ctypes.get_errno() != 1:
        raise RuntimeError(f"syscall {nr} allowed")
return np.zeros((n, 2), np.float32)
"""
    with SandboxedPolicy(str(write_policy(tmp_path, body)), FAST) as p:
        p.act(_obs())


def test_links_inside_the_submission_still_work(tmp_path, write_policy):
    d = write_policy(tmp_path, "from helper import VALUE\nreturn np.full((n, 2), VALUE, "
                     "np.float32)")
    (d / "lib").mkdir()
    (d / "lib" / "helper.py").write_text("VALUE = 0.25\n")
    os.symlink("lib/helper.py", d / "helper.py")
    os.symlink("lib", d / "lib2")
    with SandboxedPolicy(str(d), FAST) as p:
        assert p.act(_obs())[0, 0] == 0.25
    os.symlink("../../etc", d / "lib" / "up")
    with pytest.raises(SubmissionError, match="leaving the directory"):
        SandboxedPolicy(str(d), FAST).start()
