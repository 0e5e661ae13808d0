"""The sandbox works however navdata is installed and whoever runs the harness.

* an interpreter (venv) under a 0700 directory the sandbox's identity cannot traverse;
* a non-root harness (a user made for the test with ``useradd``): the worker runs in a
  user namespace and cannot touch that user's files;

(A benign code submission scoring what it scores in-process: `test_eval_harness`.)
"""

from __future__ import annotations

import json
import os
import pwd
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from navdata.eval.isolation import find_bwrap

ROOT = os.geteuid() == 0
TEST_USER = "navdata-sbx"

SCRIPT = """
import json, sys
import numpy as np
from navdata.eval.sandbox import SandboxConfig, SandboxedPolicy
p = SandboxedPolicy(sys.argv[1], SandboxConfig(startup_timeout=60.0, max_processes=16))
with p:
    a = p.act({"state": np.zeros((2, 40), np.float32), "scan": np.ones((2, 360), np.float32)})
    print(json.dumps({"action": a[0].tolist(), "isolation": p.isolation()}))
"""

POLICY = """
import os
import numpy as np

class Policy:
    privileged = False
    def reset(self, env_ids, *, worlds=None, goals=None):
        pass
    def act(self, obs):
        ok = 1.0
        forked = 0
        try:
            for _ in range(50):  # the process limit holds here too
                if os.fork() == 0:
                    import time
                    time.sleep(2)
                    os._exit(0)
                forked += 1
        except OSError:
            pass
        if forked >= 16:
            ok = -2.0
        for path in {targets!r}:
            try:
                open(path, "w").write("overwritten")
                ok = -1.0
            except OSError:
                pass
        return np.full((obs["state"].shape[0], 2), ok, np.float32)

def make_policy():
    return Policy()
"""


def _submission(root: Path, targets: list[str]) -> Path:
    d = root / "sub"
    d.mkdir()
    (d / "policy.py").write_text(POLICY.format(targets=targets))
    return d


def _run(argv: list[str], **kw) -> dict:
    out = subprocess.run(argv, capture_output=True, text=True, timeout=180, **kw)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_interpreter_in_a_private_directory(tmp_path):
    private = tmp_path / "home"
    private.mkdir(mode=0o700)
    venv = private / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=120)
    site = next(venv.glob("lib/python*/site-packages"))
    here = next(p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir())
    (site / "navdata_test_parent.pth").write_text(f"import site; site.addsitedir({here!r})\n")
    os.chmod(private, 0o700)
    sub = _submission(tmp_path, [str(private / "x")])
    res = _run([str(venv / "bin" / "python"), "-c", SCRIPT, str(sub)], cwd="/")
    assert res["action"] == [1.0, 1.0]
    assert not (private / "x").exists()


def _test_user() -> pwd.struct_passwd:
    try:
        return pwd.getpwnam(TEST_USER)
    except KeyError:
        if shutil.which("useradd") is None:
            pytest.skip("useradd not installed")
        # may race with a concurrent run creating the same user: look it up either way
        subprocess.run(["useradd", "--no-create-home", "--shell", "/usr/sbin/nologin",
                        TEST_USER], capture_output=True, timeout=30)
        return pwd.getpwnam(TEST_USER)


def _reachable_binds() -> list[str]:
    """bwrap arguments that make this interpreter reachable for another user: directories
    it cannot traverse are replaced by a tmpfs holding just the needed paths."""
    needed = {Path(sys.base_prefix), Path(sys.prefix), Path(sys.executable).parent,
              Path(__file__).resolve().parents[2]}
    hidden: dict[Path, set[Path]] = {}
    for path in needed:
        for parent in reversed(path.parents):
            if parent != Path("/") and not parent.stat().st_mode & 0o001:
                hidden.setdefault(parent, set()).add(path)
                break
    args: list[str] = []
    for parent, paths in sorted(hidden.items()):
        args += ["--perms", "0755", "--tmpfs", str(parent)]
        for path in sorted(paths):
            for mid in reversed(path.parents):
                if mid.is_relative_to(parent) and mid != parent:
                    args += ["--perms", "0755", "--dir", str(mid)]
            args += ["--ro-bind", str(path), str(path)]
    return args


@pytest.mark.skipif(not ROOT, reason="needs root to create the test user (a non-root run "
                    "already tests a non-root harness)")
def test_non_root_harness_cannot_be_touched(tmp_path):
    if shutil.which("setpriv") is None:
        pytest.skip("setpriv (util-linux) not installed")
    user = _test_user()
    shared = Path(os.environ.get("TMPDIR", "/tmp")) / f"navdata-nonroot-{os.getpid()}"
    shared.mkdir(mode=0o755)
    try:
        own = shared / "harness-user-file.txt"
        own.write_text("mine")
        os.chown(own, user.pw_uid, user.pw_gid)
        sub = _submission(shared, [str(own), str(shared / "new.txt")])
        os.chmod(sub, 0o755)
        # the harness as TEST_USER: bwrap only to make this checkout's interpreter reachable
        # (it may live under /root); the harness inside then starts its own sandbox
        argv = [find_bwrap(), "--dev-bind", "/", "/", *_reachable_binds(), "--",
                "setpriv", f"--reuid={user.pw_uid}", f"--regid={user.pw_gid}",
                "--clear-groups", "--", sys.executable, "-c", SCRIPT, str(sub)]
        res = _run(argv, cwd="/", env={"PATH": "/usr/bin:/bin", "HOME": str(shared),
                                       "TMPDIR": str(shared)})
        assert res["isolation"]["identity"] == "user namespace"
        assert res["action"] == [1.0, 1.0]
        assert own.read_text() == "mine" and not (shared / "new.txt").exists()
    finally:
        shutil.rmtree(shared, ignore_errors=True)
