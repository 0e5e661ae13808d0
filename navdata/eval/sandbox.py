"""Run a submission (code or weights) in an isolated worker process, over pipes.

`SandboxedPolicy` implements the `navdata.policy.Policy` protocol on the parent
side: every `reset`/`act` is one framed request to a ``python -I -m
navdata.eval.worker`` process (`navdata.eval.protocol`) that runs inside bubblewrap
(`navdata.eval.isolation`: own PID/network/mount namespaces and identity, read-only
runtime, a snapshot of the submission, a private ``/tmp``, whole-sandbox process and
memory limits, dies with the harness). The submission directory is copied once
(`navdata.eval.snapshot`) and hashed as that copy; restarts run the same copy.

The worker is also limited by `resource.setrlimit` (address space, processes, CPU
seconds, file size, no core) and stopped by the parent when a step takes longer than
`SandboxConfig.step_timeout`, when the whole run exceeds `SandboxConfig.total_timeout`,
when its processes together hold more than `SandboxConfig.memory_limit`, or when it
prints more than `SandboxConfig.output_limit` bytes.

Policy failures raise `PolicyFailure` (one-line reason): the harness records the
affected episodes as failed and may `restart()`. The harness's own failures (no
bwrap, a worker that cannot even start the interpreter and report ``hello``) raise
`SandboxUnavailable`: they are errors of the evaluation, never scores.
"""

from __future__ import annotations

import json
import logging
import math
import os
import signal
import subprocess
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from navdata.eval import isolation
from navdata.eval.isolation import SUBMISSION_MOUNT, MemoryWatcher, SandboxUnavailable
from navdata.eval.protocol import (
    PayloadTooLarge,
    PipeTimeout,
    ProtocolError,
    clean_text,
    encode_frame,
    read_frame,
    write_frame,
)
from navdata.eval.snapshot import (
    SnapshotError,
    SnapshotLimits,
    make_workdir,
    remove_workdir,
    take_snapshot,
)

log = logging.getLogger(__name__)

WORKER_HEADER_BYTES = 64 << 10
"""Largest frame header the harness accepts from a worker [bytes]."""


class PolicyFailure(RuntimeError):
    """The policy misbehaved (raised, hung, bad output, ...); the message is the reason."""


class SubmissionError(ValueError):
    """A submission that cannot be loaded at all (missing path, bad spec): one line."""


@dataclass(frozen=True)
class SandboxConfig:
    """Limits of a sandboxed submission."""

    step_timeout: float = 10.0
    """Wall-clock limit for one reset or act call [s]."""
    startup_timeout: float = 120.0
    """Wall-clock limit for starting the worker and building the policy [s]."""
    total_timeout: float = 3600.0
    """Wall-clock limit for the whole evaluation of this submission [s]."""
    memory_limit: int = 4 << 30
    """Memory of the sandbox's processes together (resident, anonymous) and address-space
    limit of each (RLIMIT_AS) [bytes]."""
    max_processes: int = 64
    """Processes and threads of the sandbox together (RLIMIT_NPROC of its identity)."""
    cpu_limit: int = 3600
    """CPU-time limit of the worker (RLIMIT_CPU) [s]."""
    file_size_limit: int = 64 << 20
    """Largest file the worker may write (RLIMIT_FSIZE), also the size of its /tmp [bytes]."""
    output_limit: int = 1 << 20
    """stdout+stderr the worker may print before it is stopped [bytes]."""
    copy_limit: int = 256 << 20
    """Largest submission directory (or weights file) copied into the sandbox [bytes]."""
    seccomp: bool = True
    """Block rarely needed, kernel-surface-widening syscalls (`isolation.seccomp_filter`)."""

    def __post_init__(self) -> None:
        import math

        for name in ("step_timeout", "startup_timeout", "total_timeout"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v <= 30 * 86400):
                raise ValueError(f"SandboxConfig.{name} must be in (0, 30 days] s, got {v!r}")
        for name in ("memory_limit", "max_processes", "cpu_limit", "file_size_limit",
                     "output_limit", "copy_limit"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 0 < v < 1 << 50):
                raise ValueError(f"SandboxConfig.{name} must be a positive int, got {v!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class CodeSubmission:
    """A resolved submission: where its files are and what the worker runs."""

    spec: str
    """What the user passed (path, ``path:factory``, ``module:factory``, weights path)."""
    kind: str
    """``file`` (a file inside `root`), ``module`` (an importable, installed module) or
    ``weights`` (`entry` and `config` inside `root`, an MLP; no submitted code runs)."""
    root: Path | None
    """Directory snapshotted into the sandbox (``file``, ``weights``)."""
    entry: str
    """File name relative to `root`, or dotted module name (``module``)."""
    factory: str = "make_policy"
    """Name of the zero-argument callable that returns the policy (``file``, ``module``)."""
    config: str = ""
    """Weights config file name relative to `root` (``weights``)."""
    snapshot: Path | None = None
    """The snapshot copy that runs (set by `prepare`), mounted at /submission."""
    policy_hash: str = ""
    """sha256 of the snapshot (``file``/``weights``) or of the spec (``module``)."""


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


FLOAT32_MAX = 3.4028234663852886e38
"""Largest magnitude of a number in a weights config (what float32 holds)."""


MAX_CONFIG_DEPTH = 16
"""Deepest nesting of lists/objects accepted in a weights config."""


def check_config_values(config: Any, what: str = "weights config") -> None:
    """Refuse (one-line `SubmissionError`) a parsed JSON config holding a number that is not
    finite or beyond float32 (``NaN``, ``Infinity``, ``1e400``: the result files could not
    record it), a string that is not valid UTF-8 (a lone surrogate) or nesting deeper than
    `MAX_CONFIG_DEPTH` (writing the result would exceed the recursion limit)."""
    todo: list[tuple[str, Any, int]] = [("", config, 0)]
    while todo:
        where, v, depth = todo.pop()
        if depth > MAX_CONFIG_DEPTH:
            raise SubmissionError(f"{what} is nested deeper than {MAX_CONFIG_DEPTH} levels")
        if isinstance(v, dict):
            todo += [(f"{where}.{k}" if where else str(k), x, depth + 1) for k, x in v.items()]
            todo += [(where, k, depth + 1) for k in v if isinstance(k, str)]
        elif isinstance(v, list):
            todo += [(f"{where}[{i}]", x, depth + 1) for i, x in enumerate(v)]
        elif isinstance(v, str):
            try:
                v.encode("utf-8")
            except UnicodeEncodeError:
                raise SubmissionError(f"{what}: {clean_text(where, 80)!r} holds a string "
                                      "that is not valid UTF-8") from None
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            try:
                ok = math.isfinite(float(v)) and abs(float(v)) <= FLOAT32_MAX
            except OverflowError:
                ok = False
            if not ok:
                raise SubmissionError(f"{what}: {clean_text(where, 80)!r} must be a finite "
                                      f"number (at most {FLOAT32_MAX:.4g} in magnitude), "
                                      f"got {clean_text(v, 40)}")


def check_config_file(path: Path) -> None:
    """`check_config_values` on the JSON file `path` as parsed (before any other check of it:
    a number no float holds must be refused here, with its key, not fail a conversion later);
    a file that cannot be read or parsed is left to the weights loader's own errors."""
    from navdata.eval.mlp import CONFIG_MAX_BYTES
    from navdata.eval.snapshot import read_bounded

    try:
        doc = json.loads(read_bounded(path, CONFIG_MAX_BYTES).decode())
    except (SnapshotError, UnicodeDecodeError, ValueError, RecursionError):
        return
    check_config_values(doc)


def prepare(sub: CodeSubmission, workdir: Path, config: SandboxConfig) -> CodeSubmission:
    """Snapshot `sub` into `workdir`/submission (once per evaluation) and hash the copy."""
    import hashlib

    if sub.kind == "module":
        h = hashlib.sha256(f"module:{sub.entry}:{sub.factory}".encode()).hexdigest()
        return replace(sub, policy_hash=h)
    dest = workdir / "submission"
    assert sub.root is not None
    try:
        if sub.kind == "weights":
            from navdata.eval.mlp import read_config, snapshot_weights

            check_config_file(sub.root / sub.config)
            digest = snapshot_weights(sub.root / sub.entry, sub.root / sub.config, dest,
                                      config.copy_limit)
            check_config_values(read_config(dest / "actor.json"))  # the copy that runs
            return replace(sub, root=dest, entry="actor.safetensors", config="actor.json",
                           snapshot=dest, policy_hash=digest)
        limits = SnapshotLimits(max_bytes=config.copy_limit, max_file_bytes=config.copy_limit)
        digest = take_snapshot(sub.root, dest, limits)
    except SnapshotError as e:
        raise SubmissionError(str(e)) from None
    import hashlib as _h

    h = _h.sha256(f"file:{sub.entry}:{sub.factory}\n{digest}".encode()).hexdigest()
    return replace(sub, snapshot=dest, policy_hash=h)


class _OutputSink:
    """Drains the worker's stdout/stderr; keeps the first bytes; flags overflow."""

    def __init__(self, fd: int, limit: int, on_overflow: Any) -> None:
        self.head = bytearray()
        self.total = 0
        self.overflow = False
        self.eof = threading.Event()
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
            self.eof.set()

    def join(self, timeout: float = 2.0) -> None:
        self._thread.join(timeout)

    def last_line(self) -> str:
        lines = [ln for ln in self.head.decode(errors="replace").splitlines() if ln.strip()]
        return clean_text(lines[-1]) if lines else ""


def _grow_pipe(fd: int, size: int = 1 << 20) -> None:
    """Make the pipe hold a whole observation frame (400 envs: 640 KB), so that one step is
    one write and one read instead of a ping-pong of 64 KiB chunks (each a context switch,
    costly on a loaded machine); best effort, up to /proc/sys/fs/pipe-max-size."""
    import fcntl

    try:
        with open("/proc/sys/fs/pipe-max-size") as f:
            size = min(size, int(f.read()))
        fcntl.fcntl(fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), size)
    except (OSError, ValueError):
        pass


def _shape(header: Mapping[str, Any]) -> str:
    try:
        return str(tuple(header["arrays"][0][1]))[:40]
    except (KeyError, IndexError, TypeError):
        return "?"


class SandboxedPolicy:
    """A submission running in a sandboxed worker (implements `navdata.policy.Policy`).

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
        self._watch: MemoryWatcher | None = None
        self._own_dir: Path | None = None
        self._cgroup: isolation.SandboxCgroup | None = None
        self._cgroup_used = False
        self._deadline: float | None = None
        self.network_isolated: bool | None = None
        self.worker_uid: int | None = None
        self.host_uid: int | None = None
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

    @property
    def policy_hash(self) -> str:
        return self.submission.policy_hash

    def start(self) -> None:
        """Spawn the worker and build the policy; `PolicyFailure` if the policy fails,
        `SandboxUnavailable` if the harness cannot start a worker at all."""
        cfg = self.config
        if self._deadline is None:
            self._deadline = time.monotonic() + cfg.total_timeout
        if self.submission.snapshot is None and self.submission.kind != "module":
            self._own_dir = make_workdir()
            try:
                self.submission = prepare(self.submission, self._own_dir, cfg)
            except BaseException:
                remove_workdir(self._own_dir)
                self._own_dir = None
                raise
        self.starts += 1
        try:
            self._spawn(self._spec())
        except BaseException:
            self._shutdown()
            raise

    def _spec(self) -> dict[str, Any]:
        sub, cfg = self.submission, self.config
        spec: dict[str, Any] = {"mem_bytes": cfg.memory_limit, "cpu_s": cfg.cpu_limit,
                                "fsize_bytes": cfg.file_size_limit, "nproc": cfg.max_processes,
                                "kind": sub.kind, "factory": sub.factory}
        if sub.kind == "module":
            spec["module"] = sub.entry
        elif sub.kind == "weights":
            spec.update(path=f"{SUBMISSION_MOUNT}/{sub.entry}",
                        config=f"{SUBMISSION_MOUNT}/{sub.config}", max_bytes=cfg.copy_limit)
        else:
            spec["path"] = f"{SUBMISSION_MOUNT}/{sub.entry}"
        return spec

    def _argv(self, seccomp_fd: int | None) -> list[str]:
        uid = isolation.pick_uid() if os.geteuid() == 0 else None
        self.host_uid = uid
        prefix = isolation.bwrap_argv(isolation.find_bwrap(), self.submission.snapshot,
                                      uid=uid, tmp_bytes=self.config.file_size_limit,
                                      seccomp_fd=seccomp_fd)
        return prefix

    def _spawn(self, spec: dict[str, Any]) -> None:
        cfg = self.config
        seccomp = isolation.seccomp_filter() if cfg.seccomp else None
        sec_fd = None
        if seccomp is not None:
            sec_fd = os.memfd_create("navdata-seccomp", 0)
            os.write(sec_fd, seccomp)
            os.lseek(sec_fd, 0, os.SEEK_SET)
        cmd_r, cmd_w = os.pipe()
        rep_r, rep_w = os.pipe()
        _grow_pipe(cmd_w)
        out_r, out_w = os.pipe()
        fds = (cmd_r, rep_w) + ((sec_fd,) if sec_fd is not None else ())
        try:
            parent = isolation.delegated_cgroup()
            if parent is not None:
                self._cgroup = isolation.SandboxCgroup(parent, cfg.memory_limit,
                                                       cfg.max_processes)
                self._cgroup_used = True
            prefix = self._cgroup.command() if self._cgroup is not None else []
            argv = [*prefix, *self._argv(sec_fd), *isolation.worker_command(),
                    "--fd-in", str(cmd_r), "--fd-out", str(rep_w), "--spec", json.dumps(spec)]
            self._proc = subprocess.Popen(
                argv, stdin=subprocess.DEVNULL, stdout=out_w, stderr=out_w, pass_fds=fds,
                cwd="/", env=self._env(), start_new_session=True,
            )
        except OSError as e:
            raise SandboxUnavailable(f"cannot start the sandbox: {e}") from None
        finally:
            for fd in (*fds, out_w):
                os.close(fd)
        os.set_blocking(cmd_w, False)
        self._cmd, self._rep = cmd_w, rep_r
        self._sink = _OutputSink(out_r, cfg.output_limit, self._kill)
        self._watch = MemoryWatcher(self._proc.pid, cfg.memory_limit, lambda used: self._kill())
        try:
            hello = self._expect("hello", cfg.startup_timeout)
        except PolicyFailure as e:
            detail = self._sink.last_line() if self._sink is not None else ""
            raise SandboxUnavailable(f"the sandboxed worker could not start ({e}"
                                     f"{'; ' + detail if detail else ''})") from None
        self.network_isolated = bool(hello.get("network_isolated"))
        uid = hello.get("uid")
        self.worker_uid = uid if isinstance(uid, int) and not isinstance(uid, bool) else None
        ready = self._expect("ready", cfg.startup_timeout)
        if ready.get("privileged"):
            self._fail("code submissions cannot be privileged (privileged = True)")

    def restart(self) -> None:
        self._shutdown(keep_snapshot=True)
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

    @staticmethod
    def _env() -> dict[str, str]:
        env = {"PATH": "/usr/bin:/bin", "HOME": "/tmp", "LANG": "C.UTF-8", "TMPDIR": "/tmp",
               "PYTHONDONTWRITEBYTECODE": "1", "MPLBACKEND": "Agg"}
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "NUMBA_NUM_THREADS"):
            env[var] = "1"
        return env

    def _kill(self) -> None:
        proc = self._proc
        if proc is not None and proc.poll() is None:
            isolation.kill_tree(proc.pid)

    def _shutdown(self, keep_snapshot: bool = False) -> None:
        self._kill()
        if self._watch is not None:
            self._watch.stop()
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
        if self._cgroup is not None:
            self._cgroup.remove()
            self._cgroup = None
        if self._own_dir is not None and not keep_snapshot:
            remove_workdir(self._own_dir)
            self._own_dir = None
            self.submission = replace(self.submission, snapshot=None)

    # --- requests ---------------------------------------------------------------------------

    def _fail(self, reason: str) -> None:
        self._kill()
        raise PolicyFailure(reason)

    def _memory_reason(self) -> str:
        return (f"policy exceeded its memory limit ({self.config.memory_limit >> 20} MiB "
                "over all its processes)")

    def _expect(self, kind: str, timeout: float, max_payload: int = 0) -> dict[str, Any]:
        assert self._deadline is not None
        deadline = min(time.monotonic() + timeout, self._deadline)
        try:
            header, payload = read_frame(self._rep, deadline=deadline, max_payload=max_payload,
                                         max_header=WORKER_HEADER_BYTES)
        except PipeTimeout:
            if self._watch is not None and self._watch.exceeded:
                self._fail(self._memory_reason())
            if time.monotonic() >= self._deadline:
                self._fail(f"total time limit of {self.config.total_timeout:g} s exceeded")
            self._fail(f"policy timed out (no answer within {timeout:g} s)")
        except PayloadTooLarge as e:
            self._kill()
            if kind == "action" and e.header.get("type") == "action":
                self._fail(f"policy returned {e.size} bytes of actions (said shape "
                           f"{_shape(e.header)}), expected ({max_payload // 8}, 2) float32, "
                           f"{max_payload} bytes")
            self._fail(f"worker protocol error: {e}")
        except ProtocolError as e:
            self._fail(self._death_reason(str(e)))  # waits for the exit status first
        if header.get("type") == "error":
            message = clean_text(header.get("message", ""))
            if message.startswith("MemoryError"):
                self._fail(f"policy exhausted its memory limit ({self.config.memory_limit} bytes)")
            self._fail(f"policy raised {message}")
        if header.get("type") != kind:
            self._fail(f"worker sent {str(header.get('type'))[:40]!r}, expected {kind!r}")
        header["_payload"] = payload
        return header

    def _death_reason(self, detail: str) -> str:
        assert self._proc is not None
        if self._sink is not None and self._sink.overflow:
            return f"policy printed more than {self.config.output_limit} bytes"
        if self._watch is not None and self._watch.exceeded:
            return self._memory_reason()
        if "closed" not in detail:
            return f"worker protocol error: {detail}"
        try:
            rc = self._proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            return f"worker protocol error: {detail}"
        if self._sink is not None:
            self._sink.join()
        tail = self._sink.last_line() if self._sink is not None else ""
        if "MemoryError" in tail or (self._cgroup is not None and self._cgroup.oom_killed()):
            return f"policy exhausted its memory limit ({self.config.memory_limit} bytes)"
        if rc == -signal.SIGXCPU or "CPU time limit" in tail:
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
            if _shape(header) == str((n, 2)):  # the header's shape, not the bytes sent
                self._fail(f"policy returned {len(payload)} bytes of actions (said shape "
                           f"({n}, 2)), expected ({n}, 2) float32, {n * 8} bytes")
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

    @property
    def enforcement(self) -> dict[str, str]:
        """Who enforces the memory limit and the CPU share: ``cgroup`` (the kernel, in a
        delegated cgroup v2: `isolation.delegated_cgroup`) or, on a host without one, the
        harness's ``watcher`` (its anonymous and shared memory; not the kernel's own
        buffers: sockets are refused, pipes bounded by RLIMIT_NOFILE) and ``one session``
        (one scheduling group per sandbox: setsid refused)."""
        cg = self._cgroup_used
        return {"memory": "cgroup" if cg else "watcher",
                "cpu_share": "cgroup" if cg else "one session"}

    def isolation(self) -> dict[str, Any]:
        """What the result metadata records about this sandbox."""
        return {
            "kind": "bubblewrap",
            "network_isolated": self.network_isolated,
            "identity": "per-run uid" if self.host_uid is not None else "user namespace",
            "worker_uid": None if self.host_uid is not None else self.worker_uid,
            "pid_namespace": True,
            "seccomp": self.config.seccomp and isolation.seccomp_filter() is not None,
            "enforcement": self.enforcement,
            "limits": self.config.to_dict(),
        }
