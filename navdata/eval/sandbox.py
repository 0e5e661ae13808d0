"""Run a code submission in an isolated worker process and talk to it over pipes.

`SandboxedPolicy` implements the `navdata.policy.Policy` protocol on the parent
side: every `reset`/`act` is one framed request to a ``python -I -m
navdata.eval.worker`` process (`navdata.eval.protocol`), which is

* spawned with `subprocess` in a fresh session, with a minimal environment
  (`PATH`, `HOME`, `LANG`, single-threaded BLAS/OpenMP), a temporary working
  directory holding a copy of the submission, and stdin closed;
* in its own network namespace (``unshare --net`` as root, else ``unshare -r -n``
  where user namespaces allow; `isolation()` reports what the worker itself saw,
  so ``network_isolated: false`` in a result means it was not guaranteed) and, where
  possible, its own PID namespace (nothing it spawns outlives it);
* run as user ``nobody`` when the harness runs as root (``setpriv``);
* limited by `resource.setrlimit` (address space, CPU seconds, file size, no core);
* stopped by the parent (SIGKILL to its process group) when a step takes longer
  than `SandboxConfig.step_timeout`, when the whole run exceeds
  `SandboxConfig.total_timeout`, or when it prints more than
  `SandboxConfig.output_limit` bytes; its output is kept in a bounded buffer.

Failures raise `PolicyFailure` with a one-line reason; the harness records the
affected episodes as failed and may `restart()` the worker.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navdata.eval.protocol import (
    PayloadTooLarge,
    PipeTimeout,
    ProtocolError,
    encode_frame,
    read_frame,
    write_frame,
)

log = logging.getLogger(__name__)

NOBODY = 65534
_SKIP = {"__pycache__", ".git", ".venv", ".pytest_cache", ".ruff_cache"}


class PolicyFailure(RuntimeError):
    """The policy misbehaved (raised, hung, bad output, ...); the message is the reason."""


class SubmissionError(ValueError):
    """A submission that cannot be loaded at all (missing path, bad spec): one line."""


@dataclass(frozen=True)
class SandboxConfig:
    """Limits of a sandboxed code submission."""

    step_timeout: float = 10.0
    """Wall-clock limit for one reset or act call [s]."""
    startup_timeout: float = 120.0
    """Wall-clock limit for starting the worker and building the policy [s]."""
    total_timeout: float = 3600.0
    """Wall-clock limit for the whole evaluation of this submission [s]."""
    memory_limit: int = 4 << 30
    """Address-space limit of the worker (RLIMIT_AS) [bytes]."""
    cpu_limit: int = 3600
    """CPU-time limit of the worker (RLIMIT_CPU) [s]."""
    file_size_limit: int = 64 << 20
    """Largest file the worker may write (RLIMIT_FSIZE) [bytes]."""
    output_limit: int = 1 << 20
    """stdout+stderr the worker may print before it is stopped [bytes]."""
    copy_limit: int = 256 << 20
    """Largest submission directory copied into the sandbox [bytes]."""
    drop_privileges: bool = True
    """Run the worker as user nobody when the harness runs as root."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class CodeSubmission:
    """A resolved code submission: where its code is and which factory builds the policy."""

    spec: str
    """What the user passed (path, ``path:factory`` or ``module:factory``)."""
    kind: str
    """``file`` (a file inside `root`) or ``module`` (an importable module)."""
    root: Path | None
    """Directory copied into the sandbox (``file`` kind)."""
    entry: str
    """File name relative to `root` (``file``) or dotted module name (``module``)."""
    factory: str
    """Name of the zero-argument callable that returns the policy."""

    @property
    def policy_hash(self) -> str:
        """sha256 over the submission's files (``file``) or its spec (``module``)."""
        h = hashlib.sha256(f"{self.kind}:{self.entry}:{self.factory}\n".encode())
        if self.root is not None:
            for path in sorted(_files(self.root)):
                h.update(str(path.relative_to(self.root)).encode() + b"\0")
                data = os.readlink(path).encode() if path.is_symlink() else path.read_bytes()
                h.update(hashlib.sha256(data).digest())
        return h.hexdigest()


def _files(root: Path) -> list[Path]:
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if d not in _SKIP)
        out.extend(Path(dirpath) / f for f in filenames if not f.endswith(".pyc"))
        out.extend(Path(dirpath) / d for d in dirnames if (Path(dirpath) / d).is_symlink())
    return out


def parse_submission(spec: str) -> CodeSubmission:
    """Resolve ``DIR`` (``DIR/policy.py:make_policy``), ``DIR:factory``, ``FILE.py[:factory]``
    or ``package.module:factory``; a missing path is a one-line `SubmissionError`."""
    if Path(spec).exists():
        target, factory = spec, "make_policy"
    elif ":" in spec:
        target, factory = spec.rsplit(":", 1)
    else:
        raise SubmissionError(f"policy path does not exist: {spec}")
    if not factory.isidentifier():
        raise SubmissionError(f"bad factory name {factory!r} in submission spec {spec!r}")
    path = Path(target)
    if path.is_dir():
        if not (path / "policy.py").is_file():
            raise SubmissionError(f"submission directory {path} has no policy.py")
        return CodeSubmission(spec, "file", path.resolve(), "policy.py", factory)
    if path.is_file():
        if path.suffix != ".py":
            raise SubmissionError(f"submission file {path} is not a .py file")
        return CodeSubmission(spec, "file", path.resolve().parent, path.name, factory)
    if "/" in target or path.suffix == ".py" or not all(
        part.isidentifier() for part in target.split(".")
    ):
        raise SubmissionError(f"policy path does not exist: {target}")
    return CodeSubmission(spec, "module", None, target, factory)


@functools.lru_cache(maxsize=1)
def _net_prefix() -> tuple[str, ...]:
    """The command prefix that puts the worker in a new network namespace, if any works."""
    unshare = shutil.which("unshare")
    if unshare is None:
        return ()
    # a new PID namespace too where possible: when the worker dies, the kernel kills
    # everything it spawned, even processes that left its process group
    pid = ("--pid", "--fork", "--kill-child")
    root = [(unshare, "--net", *pid, "--"), (unshare, "--net", "--")]
    candidates = root if os.geteuid() == 0 else []
    candidates += [(unshare, "-r", "-n", *pid, "--"), (unshare, "-r", "-n", "--")]
    for prefix in candidates:
        try:
            rc = subprocess.run([*prefix, "true"], capture_output=True, timeout=10).returncode
        except (OSError, subprocess.SubprocessError):
            continue
        if rc == 0:
            return prefix
    return ()


def _drop_prefix(cfg: SandboxConfig) -> tuple[str, ...]:
    setpriv = shutil.which("setpriv")
    if not cfg.drop_privileges or os.geteuid() != 0 or setpriv is None:
        return ()
    return (setpriv, f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups", "--")


class _OutputSink:
    """Drains the worker's stdout/stderr; keeps the first bytes; flags overflow."""

    def __init__(self, fd: int, limit: int, on_overflow: Any) -> None:
        self.head = bytearray()
        self.total = 0
        self.overflow = False
        self._keep = min(limit, 64 << 10)
        self._limit = limit
        self._on_overflow = on_overflow
        self._thread = threading.Thread(target=self._run, args=(fd,), daemon=True)
        self._thread.start()

    def _run(self, fd: int) -> None:
        try:
            while chunk := os.read(fd, 1 << 16):
                self.total += len(chunk)
                if len(self.head) < self._keep:
                    self.head += chunk[: self._keep - len(self.head)]
                if self.total > self._limit and not self.overflow:
                    self.overflow = True
                    self._on_overflow()
        except OSError:
            pass
        finally:
            os.close(fd)

    def join(self, timeout: float = 2.0) -> None:
        self._thread.join(timeout)

    def last_line(self) -> str:
        lines = [ln for ln in self.head.decode(errors="replace").splitlines() if ln.strip()]
        return lines[-1][:300] if lines else ""


def _shape(header: Mapping[str, Any]) -> str:
    try:
        return str(tuple(header["arrays"][0][1]))
    except (KeyError, IndexError, TypeError):
        return "?"


class SandboxedPolicy:
    """A code submission running in a worker process (implements `navdata.policy.Policy`).

    Call `start()` (or use it as a context manager), then `reset`/`act` as with
    any policy; `restart()` after a `PolicyFailure`; `close()` at the end.
    """

    privileged = False

    def __init__(self, submission: CodeSubmission | str, config: SandboxConfig | None = None):
        self.submission = (
            parse_submission(submission) if isinstance(submission, str) else submission
        )
        self.config = config or SandboxConfig()
        self._proc: subprocess.Popen[bytes] | None = None
        self._sink: _OutputSink | None = None
        self._tmp: Path | None = None
        self._deadline: float | None = None
        self.network_isolated: bool | None = None
        self.worker_uid: int | None = None
        self.starts = 0

    # --- lifecycle --------------------------------------------------------------------------

    def __enter__(self) -> SandboxedPolicy:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def time_exhausted(self) -> bool:
        return self._deadline is not None and time.monotonic() >= self._deadline

    def start(self) -> None:
        """Spawn the worker and build the policy; `PolicyFailure` if that fails."""
        cfg = self.config
        if self._deadline is None:
            self._deadline = time.monotonic() + cfg.total_timeout
        self.starts += 1
        self._tmp = Path(tempfile.mkdtemp(prefix="navdata-worker-"))
        try:
            self._spawn(self._prepare(self._tmp))
        except BaseException:
            self._shutdown()
            raise

    def _spawn(self, spec: dict[str, Any]) -> None:
        cfg = self.config
        assert self._tmp is not None
        cmd_r, cmd_w = os.pipe()
        rep_r, rep_w = os.pipe()
        out_r, out_w = os.pipe()
        argv = [*_net_prefix(), *_drop_prefix(cfg), sys.executable, "-I", "-m",
                "navdata.eval.worker", "--fd-in", str(cmd_r), "--fd-out", str(rep_w),
                "--spec", json.dumps(spec)]
        try:
            self._proc = subprocess.Popen(
                argv, stdin=subprocess.DEVNULL, stdout=out_w, stderr=out_w,
                pass_fds=(cmd_r, rep_w), cwd=self._tmp, env=self._env(self._tmp),
                start_new_session=True,
            )
        finally:
            for fd in (cmd_r, rep_w, out_w):
                os.close(fd)
        os.set_blocking(cmd_w, False)
        self._cmd, self._rep = cmd_w, rep_r
        self._sink = _OutputSink(out_r, cfg.output_limit, self._kill)
        hello = self._expect("hello", cfg.startup_timeout)
        self.network_isolated = bool(hello.get("network_isolated"))
        self.worker_uid = hello.get("uid")
        ready = self._expect("ready", cfg.startup_timeout)
        if ready.get("privileged"):
            self._fail("code submissions cannot be privileged (privileged = True)")

    def restart(self) -> None:
        self._shutdown()
        self.start()

    def close(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            try:
                write_frame(self._cmd, encode_frame({"type": "close"}),
                            deadline=time.monotonic() + 1.0)
                self._proc.wait(timeout=2.0)
            except (OSError, ProtocolError, subprocess.TimeoutExpired):
                pass
        self._shutdown()

    def _prepare(self, tmp: Path) -> dict[str, Any]:
        sub, cfg = self.submission, self.config
        spec: dict[str, Any] = {"mem_bytes": cfg.memory_limit, "cpu_s": cfg.cpu_limit,
                                "fsize_bytes": cfg.file_size_limit, "factory": sub.factory}
        if sub.kind == "file":
            assert sub.root is not None
            size = sum(p.lstat().st_size for p in _files(sub.root))
            if size > cfg.copy_limit:
                raise SubmissionError(
                    f"submission directory {sub.root} is too large ({size} bytes)"
                )
            dest = tmp / "submission"
            # symlinks stay links: the worker (nobody) must not read what they point at
            # through a copy made by the harness (root)
            shutil.copytree(sub.root, dest, symlinks=True,
                            ignore=shutil.ignore_patterns(*_SKIP, "*.pyc"))
            spec.update(kind="file", path=str(dest / sub.entry))
        else:
            spec.update(kind="module", module=sub.entry, sys_path=[os.getcwd()])
        (tmp / "home").mkdir()
        if _drop_prefix(cfg):
            for dirpath, _, filenames in os.walk(tmp):
                os.chown(dirpath, NOBODY, NOBODY)
                for f in filenames:
                    os.chown(os.path.join(dirpath, f), NOBODY, NOBODY)
        return spec

    @staticmethod
    def _env(tmp: Path) -> dict[str, str]:
        env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp / "home"), "LANG": "C.UTF-8",
               "TMPDIR": str(tmp), "PYTHONDONTWRITEBYTECODE": "1", "MPLBACKEND": "Agg"}
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "NUMBA_NUM_THREADS"):
            env[var] = "1"
        return env

    def _kill(self) -> None:
        proc = self._proc
        if proc is not None and proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                proc.kill()

    def _shutdown(self) -> None:
        self._kill()
        if self._proc is not None:
            try:
                self._proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                log.warning("worker %d did not exit after SIGKILL", self._proc.pid)
            for fd in (self._cmd, self._rep):
                try:
                    os.close(fd)
                except OSError:
                    pass
            if self._sink is not None:
                self._sink.join()
            self._proc = None
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    # --- requests ---------------------------------------------------------------------------

    def _fail(self, reason: str) -> None:
        self._kill()
        raise PolicyFailure(reason)

    def _expect(self, kind: str, timeout: float, max_payload: int = 0) -> dict[str, Any]:
        assert self._deadline is not None
        deadline = min(time.monotonic() + timeout, self._deadline)
        try:
            header, payload = read_frame(self._rep, deadline=deadline, max_payload=max_payload)
        except PipeTimeout:
            if time.monotonic() >= self._deadline:
                self._fail(f"total time limit of {self.config.total_timeout:g} s exceeded")
            self._fail(f"policy timed out (no answer within {timeout:g} s)")
        except PayloadTooLarge as e:
            self._kill()
            if kind == "action" and e.header.get("type") == "action":
                self._fail(f"policy returned actions of shape {_shape(e.header)}, "
                           f"expected ({max_payload // 8}, 2)")
            self._fail(f"worker protocol error: {e}")
        except ProtocolError as e:
            self._fail(self._death_reason(str(e)))
        if header.get("type") == "error":
            message = str(header.get("message", ""))[:300]
            if message.startswith("MemoryError"):
                self._fail(f"policy exhausted its memory limit ({self.config.memory_limit} bytes)")
            self._fail(f"policy raised {message}")
        if header.get("type") != kind:
            self._fail(f"worker sent {header.get('type')!r}, expected {kind!r}")
        header["_payload"] = payload
        return header

    def _death_reason(self, detail: str) -> str:
        assert self._proc is not None
        if self._sink is not None and self._sink.overflow:
            return f"policy printed more than {self.config.output_limit} bytes"
        try:
            rc = self._proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            return f"worker protocol error: {detail}"
        if self._sink is not None:
            self._sink.join()
        tail = self._sink.last_line() if self._sink is not None else ""
        if "MemoryError" in tail or rc == -signal.SIGKILL and "memory" in tail.lower():
            return f"policy exhausted its memory limit ({self.config.memory_limit} bytes)"
        if rc == -signal.SIGXCPU:
            return f"policy exceeded its CPU limit ({self.config.cpu_limit} s)"
        what = f"signal {-rc}" if rc < 0 else f"exit status {rc}"
        return f"worker died ({what}){': ' + tail if tail else ''}"

    def reset(self, env_ids: np.ndarray, *, worlds: Sequence[Any] | None = None,
              goals: np.ndarray | None = None) -> None:
        ids = [int(i) for i in np.asarray(env_ids).reshape(-1)]
        self._send({"type": "reset", "env_ids": ids})
        self._expect("ok", self.config.step_timeout)

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        state = np.asarray(obs["state"], dtype=np.float32)
        n = state.shape[0]
        self._send({"type": "act", "n": n},
                   [("state", state), ("scan", np.asarray(obs["scan"], dtype=np.float32))])
        header = self._expect("action", self.config.step_timeout, max_payload=n * 2 * 4)
        payload = header.pop("_payload")
        spec = header.get("arrays")
        if not (isinstance(spec, list) and len(spec) == 1 and isinstance(spec[0], list)
                and len(spec[0]) == 2 and spec[0][1] == [n, 2] and len(payload) == n * 8):
            self._fail(f"policy returned actions of shape {_shape(header)}, expected ({n}, 2)")
        return np.frombuffer(payload, "<f4").reshape(n, 2).copy()

    def _send(self, header: dict[str, Any], arrays: Sequence[tuple[str, np.ndarray]] = ()) -> None:
        if self._proc is None:
            raise PolicyFailure("worker is not running")
        assert self._deadline is not None
        deadline = min(time.monotonic() + self.config.step_timeout, self._deadline)
        try:
            write_frame(self._cmd, encode_frame(header, arrays), deadline=deadline)
        except PipeTimeout:
            self._fail(f"policy timed out (not reading within {self.config.step_timeout:g} s)")
        except OSError:
            self._fail(self._death_reason("pipe closed"))

    def isolation(self) -> dict[str, Any]:
        """What the result metadata records about this sandbox."""
        return {
            "kind": "subprocess",
            "network_isolated": self.network_isolated,
            "network_note": None if self.network_isolated else
            "network isolation was not guaranteed (no network namespace available)",
            "worker_uid": self.worker_uid,
            "pid_namespace": "--pid" in _net_prefix(),
            "limits": self.config.to_dict(),
        }
