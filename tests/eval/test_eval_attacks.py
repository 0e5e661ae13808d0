"""Adversarial submissions: each attack fails with a clear reason and the run goes on.

Every test here is a submission that tries one thing a dishonest or careless submitter
might (read the suites, reach another evaluation, outlive the harness, connect to host
sockets, fork/thread bombs, memory spread over children, hostile files, forged frames).
"""

from __future__ import annotations

import os
import re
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
    try:
        os.setsid()  # refused by seccomp (one session per sandbox)
    except OSError:
        pass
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
    try:
        os.setsid()
    except OSError:
        os.setpgid(0, 0)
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


def test_shared_memory_counts_against_the_limit(tmp_path, write_policy):
    body = """
import mmap, os, time
for _ in range(3):
    if os.fork() == 0:
        m = mmap.mmap(-1, 450 << 20)  # MAP_SHARED | MAP_ANONYMOUS: shmem pages
        np.frombuffer(m, np.uint8)[::4096] = 1
        time.sleep(20)
        os._exit(0)
time.sleep(20)
return np.zeros((n, 2), np.float32)
"""
    cfg = SandboxConfig(step_timeout=15.0, startup_timeout=30.0, memory_limit=1 << 30)
    assert_act_fails(write_policy(tmp_path, body), cfg, "memory limit .* over all its processes")


def test_socket_buffers_cannot_hide_memory(tmp_path, write_policy):
    body = """
import socket, time
pairs = []
for _ in range(128):  # about 1 GB of kernel socket buffers, under a 512 MiB limit
    a, b = socket.socketpair()
    a.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 8 << 20)
    a.setblocking(False)
    try:
        while True:
            a.send(b"x" * 65536)
    except BlockingIOError:
        pass
    pairs.append((a, b))
time.sleep(3)
return np.zeros((n, 2), np.float32)
"""
    cfg = SandboxConfig(step_timeout=10.0, startup_timeout=30.0, memory_limit=512 << 20)
    assert_act_fails(write_policy(tmp_path, body), cfg, "PermissionError|memory limit")


def test_sockets_are_refused_but_the_worker_runs(tmp_path, write_policy):
    body = """
import socket
for family, kind in [(socket.AF_UNIX, socket.SOCK_STREAM), (socket.AF_INET, socket.SOCK_DGRAM),
                     (socket.AF_INET6, socket.SOCK_STREAM)]:
    try:
        socket.socket(family, kind)
        raise RuntimeError(f"socket {family} allowed")
    except PermissionError:
        pass
socket.if_nameindex()  # netlink: still there
return np.zeros((n, 2), np.float32)
"""
    with SandboxedPolicy(str(write_policy(tmp_path, body)), FAST) as p:
        assert p.act(_obs()).shape == (2, 2) and p.network_isolated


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


@pytest.mark.skipif(os.uname().machine != "x86_64", reason="the seccomp filter is x86-64 only")
def test_no_new_namespaces_nor_sessions(tmp_path, write_policy):
    """clone/clone3 with namespace flags (a user namespace would hold every capability, root
    harness or not) and setsid (a scheduling group of its own) are refused."""
    body = """
import ctypes, errno, os, threading
libc = ctypes.CDLL(None, use_errno=True)
libc.syscall.restype = ctypes.c_long
SIGCHLD = 17
def clone(flags):
    r = libc.syscall(56, ctypes.c_ulong(flags | SIGCHLD), 0, 0, 0, 0)
    if r == 0:
        os._exit(0)
    if r > 0:
        os.waitpid(r, 0)
        return 0
    return ctypes.get_errno()
for name, flag in [("user", 0x10000000), ("net", 0x40000000), ("mount", 0x00020000),
                   ("pid", 0x20000000), ("uts", 0x04000000), ("ipc", 0x08000000),
                   ("cgroup", 0x02000000), ("user+net", 0x50000000)]:
    if clone(flag) != errno.EPERM:
        raise RuntimeError(f"clone with a new {name} namespace allowed")
args = (ctypes.c_ulonglong * 11)(0x10000000, 0, 0, 0, SIGCHLD)
if libc.syscall(435, args, ctypes.c_size_t(88)) != -1 or ctypes.get_errno() != errno.ENOSYS:
    raise RuntimeError("clone3 not refused with ENOSYS")
try:
    os.setsid()
    raise RuntimeError("setsid allowed")
except PermissionError:
    pass
if clone(0) != 0:  # a plain fork still works, and so do threads (glibc falls back to clone)
    raise RuntimeError("plain clone refused")
t = threading.Thread(target=lambda: None)
t.start()
t.join()
pid = os.fork()
if pid == 0:
    os._exit(0)
os.waitpid(pid, 0)
return np.zeros((n, 2), np.float32)
"""
    with SandboxedPolicy(str(write_policy(tmp_path, body)), FAST) as p:
        assert p.act(_obs()).shape == (2, 2)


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


# --- a policy can neither veto its score nor reach the operator's terminal -------------------


@pytest.mark.parametrize("message", [
    "x\ud800",  # a lone surrogate: not encodable as UTF-8 (pyarrow, the terminal)
    "\x1b[2K\r\x1b[1Asuccess 1.000\u202e\n",  # erase the line, print a fake score
], ids=["lone-surrogate", "terminal-escapes"])
def test_hostile_exception_messages_are_recorded_safely(tmp_path, write_policy, tiny_suite_file,
                                                        capsys, caplog, message):
    from navdata.cli import main
    from navdata.eval.results import read_episodes, read_summary

    d = write_policy(tmp_path, f"raise ValueError({message!r})")
    out = tmp_path / "res"
    rc = main(["eval", "--policy", str(d), "--suite", str(tiny_suite_file), "--out", str(out),
               "--limit", "1", "--no-progress", "--step-timeout", "5"])
    err = capsys.readouterr().err
    assert rc == 0, err  # the policy's failure, not a harness error (exit 2)
    logged = err + "".join(r.getMessage() for r in caplog.records)
    assert "policy failure" in logged
    assert "\x1b" not in logged and "\r" not in logged and "\u202e" not in logged
    reasons = read_episodes(out)["failure_reason"]
    assert read_summary(out)["overall"]["failed"] == 1.0
    assert all("ValueError: x" in r or "\\x1b[2K" in r for r in reasons), reasons
    for r in reasons:
        assert r.encode("utf-8") and not any(ord(c) < 32 for c in r), r


@pytest.mark.parametrize("scale", ["NaN", "Infinity", "-Infinity", "1e400", "1" + "0" * 400,
                                   "[" + "1.0, " * 39 + "NaN]", "1, \"x\": " + "[" * 100
                                   + "]" * 100])
def test_non_finite_numbers_in_a_weights_config_are_refused(tmp_path, tiny_suite_file, capsys,
                                                            scale):
    from navdata.cli import main
    from navdata.eval.mlp import random_mlp_weights, save_mlp
    from navdata.eval.sandbox import CodeSubmission

    d = tmp_path / "actor"
    save_mlp(d / "actor.safetensors", random_mlp_weights([40, 8, 2], 0),
             {"architecture": "mlp", "layers": [40, 8, 2]})
    text = (d / "actor.json").read_text()
    (d / "actor.json").write_text(text.replace('"activation"', f'"input_scale": {scale}, '
                                               '"activation"'))
    out = tmp_path / "res"
    t0 = time.monotonic()
    assert main(["eval", "--policy", str(d), "--suite", str(tiny_suite_file), "--out", str(out),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("navdata: error: weights config"), err
    assert re.search(r"must (be a|hold) finite number|is nested deeper than 16", err), err
    assert "\n" not in err and not out.exists() and time.monotonic() - t0 < 10
    # the sandbox refuses it too, whoever builds the submission
    target = CodeSubmission(str(d), "weights", d, "actor.safetensors", "", "actor.json")
    with pytest.raises(ValueError, match="must (be a|hold) finite number|nested deeper"):
        SandboxedPolicy(target, FAST).start()


# --- --out and row names: a submission cannot take another's row -----------------------------


def _cli_error(capsys, argv, match):
    from navdata.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("navdata: error:") and "\n" not in err, err
    assert match in err, err


def test_out_never_replaces_another_policys_result_silently(tmp_path, tiny_suite_file, capsys):
    from navdata.cli import main
    from navdata.eval.results import read_summary

    suite = ["--suite", str(tiny_suite_file), "--limit", "1", "--no-progress"]
    ref, mine = tmp_path / "val" / "goal-seeker", tmp_path / "val" / "mine"
    assert main(["eval", "--policy", "goal-seeker", "--out", str(ref), *suite]) == 0
    assert main(["eval", "--policy", "random", "--name", "mine", "--out", str(mine),
                 *suite]) == 0
    assert main(["eval", "--policy", "random", "--name", "mine", "--out", str(mine),
                 *suite]) == 0  # its own row: rerun in place
    before = (ref / "summary.json").read_bytes()
    _cli_error(capsys, ["eval", "--policy", "random", "--name", "weights-ok", "--out",
                        str(ref), *suite], "a reference policy")
    _cli_error(capsys, ["eval", "--policy", "random", "--name", "weights-ok", "--out",
                        str(ref), "--force", *suite], "never replaced")
    assert (ref / "summary.json").read_bytes() == before
    _cli_error(capsys, ["eval", "--policy", "random", "--name", "other", "--out", str(mine),
                        *suite], "--force to replace it")
    assert read_summary(mine)["policy"] == "mine"
    assert main(["eval", "--policy", "random", "--name", "other", "--out", str(mine),
                 "--force", *suite]) == 0
    assert read_summary(mine)["policy"] == "other"


def test_out_refuses_a_symlinked_parent(tmp_path, tiny_suite_file, capsys):
    victim = tmp_path / "victim"
    (victim / "sub").mkdir(parents=True)
    (tmp_path / "results").symlink_to(victim)
    _cli_error(capsys, ["eval", "--policy", "random", "--suite", str(tiny_suite_file),
                        "--limit", "1", "--out", str(tmp_path / "results" / "sub" / "mine")],
               "is a symlink")
    assert list((victim / "sub").iterdir()) == []


@pytest.mark.parametrize("name", ["Expert", "expert.", "expert+", "goal-seeker-", "RANDOM",
                                  "Goal-Seeker", "expert/../random", "a/./b", "a//b"])
def test_look_alikes_of_reserved_names_are_refused(tmp_path, tiny_suite_file, capsys, name):
    _cli_error(capsys, ["eval", "--policy", "random", "--name", name, "--suite",
                        str(tiny_suite_file), "--limit", "1"], f"policy name {name!r}")


@pytest.mark.parametrize("links", [
    [("d", "."), ("x", "d/d/d/../../../../etc/shadow")],
    [("d", "."), ("x", "d/d/d/../../../etc/passwd")],
    [("a", "b"), ("b", "a")],
    [("up", "lib/.."), ("x", "up/../etc")],
], ids=["dot-chain", "dot-chain-lexically-inside", "loop", "parent-chain"])
def test_chained_links_leaving_the_submission_are_refused(tmp_path, write_policy, links):
    d = write_policy(tmp_path, "return np.zeros((n, 2), np.float32)")
    (d / "lib").mkdir()
    for name, target in links:
        os.symlink(target, d / name)
    with pytest.raises(SubmissionError, match="leaving the directory|link loop"):
        SandboxedPolicy(str(d), FAST).start()


def test_a_file_name_that_is_not_utf8_is_named(tmp_path, write_policy):
    d = write_policy(tmp_path, "return np.zeros((n, 2), np.float32)")
    name = b"bad\xff.txt"
    (d / os.fsdecode(name)).write_text("x")
    with pytest.raises(SubmissionError, match=re.escape(f"{name!r} has a name that is not "
                                                        "valid UTF-8")):
        SandboxedPolicy(str(d), FAST).start()


@pytest.mark.parametrize("size, reason", [
    (1000, r"returned 1000 bytes of actions \(said shape \(2, 2\)\), expected \(2, 2\) float32, "
           "16 bytes"),
    (8, r"returned 8 bytes of actions \(said shape \(2, 2\)\), expected \(2, 2\) float32"),
], ids=["oversized", "short"])
def test_a_payload_of_the_wrong_size_is_named_as_such(tmp_path, write_policy, size, reason):
    body = f"""
import json, struct, sys, time
fd = int(sys.argv[sys.argv.index("--fd-out") + 1])
header = json.dumps({{"type": "action", "arrays": [["action", [n, 2]]]}}).encode()
os.write(fd, struct.pack("<4sII", b"NDP1", len(header), {size}) + header + bytes({size}))
time.sleep(30)
"""
    assert_act_fails(write_policy(tmp_path, body, header="import os"), FAST, reason)


def test_a_killed_harness_leaves_no_snapshot_behind(tmp_path):
    from navdata.eval.snapshot import make_workdir, remove_workdir

    script = textwrap.dedent(f"""
        import sys, time
        from navdata.eval.snapshot import make_workdir
        d = make_workdir({str(tmp_path)!r})
        (d / "submission").mkdir()
        print(d, flush=True)
        time.sleep(60)
    """)
    procs = [subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
             for _ in range(2)]
    dead, alive = (p.stdout.readline().strip() for p in procs)
    procs[0].send_signal(signal.SIGKILL)
    procs[0].wait()
    try:
        mine = make_workdir(tmp_path)  # the next harness sweeps what dead ones left
        assert not os.path.exists(dead)
        assert os.path.isdir(alive) and oct(os.stat(alive).st_mode & 0o777) == "0o700"
        remove_workdir(mine)
        assert not mine.exists()
    finally:
        procs[1].kill()
        procs[1].wait()
