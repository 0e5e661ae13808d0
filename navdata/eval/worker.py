"""The sandboxed side of a code submission: ``python -I -m navdata.eval.worker``.

Started only by `navdata.eval.sandbox.SandboxedPolicy` (never run by hand): a
fresh interpreter in isolated mode (``-I``: no PYTHON* variables, no user site,
no script directory on ``sys.path``), with a minimal environment, a temporary
working directory, its stdout/stderr captured by the parent, and the protocol
on two inherited pipe file descriptors (see `navdata.eval.protocol`).

It runs inside bubblewrap (`navdata.eval.isolation`); the submission's snapshot is
at ``/submission``. Order of events: set resource limits (address space, processes,
CPU, file size, no core), report ``hello`` (pid, uid, whether the network is isolated:
only the loopback interface exists), import the submission (or load the weights) and
build the policy, report ``ready``, then serve ``reset`` / ``act`` until
``close``. Any exception from the submission is reported as one ``error`` frame
and the worker exits.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import resource
import socket
import sys
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from navdata.eval.protocol import decode_arrays, encode_frame, read_frame, write_frame

MAX_OPEN_FILES = 1024
"""Open files of each sandboxed process (RLIMIT_NOFILE)."""


def _set_limits(mem_bytes: int, cpu_s: int, fsize_bytes: int, nproc: int = 0) -> None:
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    _, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    files = MAX_OPEN_FILES if hard == resource.RLIM_INFINITY else min(hard, MAX_OPEN_FILES)
    resource.setrlimit(resource.RLIMIT_NOFILE, (files, files))  # bounds pipe buffers too
    if nproc > 0:  # counts every process and thread of this (unique) identity
        resource.setrlimit(resource.RLIMIT_NPROC, (nproc, nproc))
    if mem_bytes > 0:
        resource.setrlimit(resource.RLIMIT_AS, (mem_bytes, mem_bytes))
    if cpu_s > 0:
        resource.setrlimit(resource.RLIMIT_CPU, (cpu_s, cpu_s + 5))
    if fsize_bytes > 0:
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize_bytes, fsize_bytes))


def _load_exact_evaluator() -> None:
    """Weights submissions: load the exact evaluator's compiled kernels (navdata's own code)
    before the limits, so that the address-space limit bounds the weights, not the JIT.

    The sandbox mounts the package read-only, where numba cannot use its cache and would
    recompile every kernel (about 4 s per worker): the kernels an unsandboxed run wrote to
    the package's ``__pycache__`` are copied into a cache under the private /tmp first
    (numba's ``NUMBA_CACHE_DIR`` layout). None there: numba compiles (same bits, slower start).
    """
    import hashlib
    import shutil

    import navdata.eval

    src = Path(os.path.abspath(os.path.dirname(navdata.eval.__file__)))  # as numba sees it
    cache = Path(os.environ.get("TMPDIR", "/tmp")) / "navdata-numba-cache"
    dest = cache / f"{src.name}_{hashlib.sha1(str(src).encode()).hexdigest()}"
    try:
        dest.mkdir(parents=True, exist_ok=True)
        for f in (src / "__pycache__").glob("exact.*.nb[ic]"):
            shutil.copyfile(f, dest / f.name)
        os.environ["NUMBA_CACHE_DIR"] = str(cache)
    except OSError:
        pass  # no writable /tmp: numba picks its own locator
    from navdata.eval import exact  # numba reads NUMBA_CACHE_DIR on import

    exact.warm()


def network_isolated() -> bool:
    """True when the only network interface is loopback (a fresh network namespace)."""
    try:
        names = [name for _, name in socket.if_nameindex()]
    except OSError:
        return False
    return names == ["lo"] or names == []


def load_factory(spec: dict[str, Any]) -> Any:
    """The submission's factory callable, from a file path or an importable module (for
    ``weights``: a factory of the MLP policy, loaded from the snapshot with bounded reads)."""
    if spec["kind"] == "weights":
        from navdata.eval.mlp import load_weights_policy

        return lambda: load_weights_policy(spec["path"], spec["config"],
                                           max_bytes=int(spec["max_bytes"]))[0]
    if spec["kind"] == "file":
        path = Path(spec["path"])
        sys.path.insert(0, str(path.parent))
        mod_spec = importlib.util.spec_from_file_location("navdata_submission", path)
        if mod_spec is None or mod_spec.loader is None:
            raise ImportError(f"cannot import {path}")
        module = importlib.util.module_from_spec(mod_spec)
        sys.modules["navdata_submission"] = module
        mod_spec.loader.exec_module(module)
    else:
        module = importlib.import_module(spec["module"])
    factory = getattr(module, spec["factory"], None)
    if not callable(factory):
        raise AttributeError(f"submission has no callable {spec['factory']!r}")
    return factory


def _error_message(e: BaseException) -> str:
    text = f"{type(e).__name__}: {e}".strip().splitlines()
    return (text[0] if text else type(e).__name__)[:500]


def serve(policy: Any, fd_in: int, fd_out: int) -> int:
    """Answer frames until ``close``; returns the exit status."""
    while True:
        header, payload = read_frame(fd_in)
        kind = header.get("type")
        if kind == "close":
            return 0
        try:
            if kind == "reset":
                ids = np.asarray(header["env_ids"], dtype=np.int64)
                policy.reset(ids, worlds=None, goals=None)
                write_frame(fd_out, encode_frame({"type": "ok"}))
            elif kind == "act":
                obs = {k: v.copy() for k, v in decode_arrays(header, payload).items()}
                actions = np.asarray(policy.act(obs))
                if not np.issubdtype(actions.dtype, np.number):
                    raise TypeError(f"policy returned non-numeric actions (dtype {actions.dtype})")
                write_frame(fd_out, encode_frame({"type": "action"}, [("action", actions)]))
            else:
                raise ValueError(f"unknown message type {kind!r}")
        except BaseException as e:  # noqa: BLE001 - everything a submission raises is reported
            traceback.print_exc()
            write_frame(fd_out, encode_frame({"type": "error", "message": _error_message(e)}))
            return 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="navdata.eval.worker")
    ap.add_argument("--fd-in", type=int, required=True)
    ap.add_argument("--fd-out", type=int, required=True)
    ap.add_argument("--spec", required=True, help="JSON: submission spec and limits")
    args = ap.parse_args(argv)
    spec = json.loads(args.spec)
    if spec["kind"] == "weights":
        _load_exact_evaluator()
    _set_limits(int(spec["mem_bytes"]), int(spec["cpu_s"]), int(spec["fsize_bytes"]),
                int(spec.get("nproc", 0)))
    hello = {"type": "hello", "pid": os.getpid(), "network_isolated": network_isolated(),
             "uid": os.getuid()}
    write_frame(args.fd_out, encode_frame(hello))
    try:
        policy = load_factory(spec)()
        for attr in ("act", "reset"):
            if not callable(getattr(policy, attr, None)):
                raise TypeError(f"the policy object has no {attr}() method")
        privileged = bool(getattr(policy, "privileged", False))
    except BaseException as e:  # noqa: BLE001
        traceback.print_exc()
        write_frame(args.fd_out, encode_frame({"type": "error", "message": _error_message(e)}))
        return 1
    write_frame(args.fd_out, encode_frame({"type": "ready", "privileged": privileged}))
    return serve(policy, args.fd_in, args.fd_out)


if __name__ == "__main__":
    sys.exit(main())
