"""A snapshot of a submission directory: copied once, checked, hashed as the copy that runs.

`take_snapshot(src, dest)` copies the files of `src` into `dest` (a fresh directory the
harness owns) and returns the sha256 of what it wrote. It refuses, with a one-line
`SnapshotError`:

* special files (FIFOs, sockets, devices) — the walk holds directory descriptors
  (`os.fwalk`), every file is opened relative to them with ``O_NOFOLLOW | O_NONBLOCK``
  and checked with ``fstat`` on the open descriptor, so a FIFO never blocks and a file
  or directory swapped for a link during the copy is never followed;
* hard links (a regular file with more than one link: it may be a link to a file the
  submitter could not read, made in a shared directory);
* symbolic links that leave the directory (absolute, ``..`` past its top, or through other
  links: every link of the copy is resolved as the kernel will, `_resolves_inside`) and
  link loops; links inside it are copied as links;
* names (and link targets) that are not valid UTF-8, naming the file;
* files or totals larger than `SnapshotLimits` — sizes are the real ones: the bytes read
  are counted while copying (at most the limit plus one byte is ever read, in 1 MiB chunks),
  so a sparse multi-GiB file fails fast and never lands in memory.

Directories named in `SKIP` (``__pycache__``, ``.git``, virtualenvs) and ``*.pyc`` are not
copied. The copy is made world-readable (files 0644, directories 0755) so that the sandbox's
own identity can read it through the read-only bind mount; its parent stays private.
"""

from __future__ import annotations

import hashlib
import os
import posixpath
import stat
from dataclasses import dataclass
from pathlib import Path

SKIP = frozenset({"__pycache__", ".git", ".venv", ".pytest_cache", ".ruff_cache"})
_CHUNK = 1 << 20


class SnapshotError(ValueError):
    """A submission directory that cannot be snapshotted (one-line message)."""


@dataclass(frozen=True)
class SnapshotLimits:
    """Bounds of a snapshot."""

    max_bytes: int = 256 << 20
    """Total bytes copied [bytes]."""
    max_file_bytes: int = 256 << 20
    """Largest single file [bytes]."""
    max_files: int = 10_000
    """Files and directories copied [count]."""


def _check_fd(fd: int, rel: str) -> None:
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise SnapshotError(f"submission file {rel} is not a regular file (FIFO, socket or "
                            "device)")
    if st.st_nlink > 1:
        os.close(fd)
        raise SnapshotError(f"submission file {rel} is a hard link ({st.st_nlink} links)")


_FLAGS = os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)


def _open_at(name: str, dir_fd: int, rel: str) -> int:
    """An fd of the regular file `name` in the directory `dir_fd` (never a link)."""
    try:
        fd = os.open(name, _FLAGS, dir_fd=dir_fd)
    except OSError as e:
        raise SnapshotError(f"cannot open submission file {rel}: {e.strerror}") from None
    _check_fd(fd, rel)
    return fd


def _copy_fd(fd: int, dest: Path, limit: int, rel: str, h: hashlib._Hash) -> int:
    """Copy at most `limit` bytes from `fd` to `dest`, hashing; return the size."""
    n = 0
    with open(dest, "xb") as out:
        while chunk := os.read(fd, min(_CHUNK, limit + 1 - n)):
            n += len(chunk)
            if n > limit:
                raise SnapshotError(f"submission file {rel} is larger than {limit} bytes")
            h.update(chunk)
            out.write(chunk)
    os.chmod(dest, 0o644)
    return n


def _link_target(name: str, dir_fd: int, rel: str) -> str:
    """The target of the symlink `name`, if it stays inside the submission (lexically:
    inside the sandbox it resolves against the snapshot, which holds nothing else)."""
    target = os.readlink(name, dir_fd=dir_fd)
    resolved = posixpath.normpath(posixpath.join(posixpath.dirname(rel), target))
    if posixpath.isabs(target) or resolved == ".." or resolved.startswith("../"):
        raise SnapshotError(f"submission file {rel} is a link leaving the directory")
    return target


def _utf8(rel: str, what: str = "name") -> None:
    try:
        rel.encode()
    except UnicodeEncodeError:
        raise SnapshotError(f"submission file {os.fsencode(rel)!r} has a {what} that is not "
                            "valid UTF-8 (rename it)") from None


MAX_LINK_HOPS = 40
"""Symbolic links followed while resolving one link of a snapshot (as the kernel does)."""


def _resolves_inside(dest: Path, rel: str) -> bool:
    """Whether the link `rel` of the snapshot `dest` resolves inside it, following every link
    on the way as the kernel will in the sandbox (``d -> .`` then ``x -> d/d/../..``: outside,
    although ``x`` alone reads as inside); a loop or more than `MAX_LINK_HOPS` links: no."""
    hops = 0

    def walk(stack: list[str], target: str) -> list[str] | None:
        nonlocal hops
        if posixpath.isabs(target):
            return None
        stack = list(stack)
        for comp in target.split("/"):
            if comp in ("", "."):
                continue
            if comp == "..":
                if not stack:
                    return None
                stack.pop()
                continue
            stack.append(comp)
            here = dest.joinpath(*stack)
            if here.is_symlink():
                hops += 1
                if hops > MAX_LINK_HOPS:
                    return None
                resolved = walk(stack[:-1], os.readlink(here))
                if resolved is None:
                    return None
                stack = resolved
        return stack

    return walk(posixpath.dirname(rel).split("/") if "/" in rel else [],
                posixpath.basename(rel)) is not None


def take_snapshot(src: str | Path, dest: str | Path,
                  limits: SnapshotLimits | None = None) -> str:
    """Copy `src` into the new directory `dest` (see module docstring); return the sha256
    over the relative paths and contents of what was copied. The walk holds directory file
    descriptors (`os.fwalk`) and opens every file relative to them without following links,
    so swapping a directory for a link during the copy cannot redirect it."""
    limits = limits or SnapshotLimits()
    root = Path(os.path.realpath(src))
    if not root.is_dir():
        raise SnapshotError(f"submission directory not found: {src}")
    dest = Path(dest)
    dest.mkdir(mode=0o755)
    total = count = 0
    links: list[str] = []
    digest = hashlib.sha256()
    for dirpath, dirnames, filenames, dir_fd in os.fwalk(root, follow_symlinks=False):
        here = posixpath.relpath(dirpath, root) if dirpath != str(root) else ""
        entries = sorted(dirnames + filenames)
        dirnames[:] = sorted(d for d in dirnames if d not in SKIP)
        for name in entries:
            if name in SKIP or name.endswith(".pyc"):
                continue
            count += 1
            if count > limits.max_files:
                raise SnapshotError(f"submission has more than {limits.max_files} files")
            rel = posixpath.join(here, name) if here else name
            _utf8(rel)
            st = os.stat(name, dir_fd=dir_fd, follow_symlinks=False)
            if stat.S_ISLNK(st.st_mode):
                target = _link_target(name, dir_fd, rel)
                _utf8(rel, "link target")
                _utf8(target, "link target")
                os.symlink(target, dest / rel)
                links.append(rel)
                digest.update(rel.encode() + b"\0->" + target.encode() + b"\0")
            elif stat.S_ISDIR(st.st_mode):
                (dest / rel).mkdir(mode=0o755)
            else:
                fd = _open_at(name, dir_fd, rel)
                h = hashlib.sha256()
                try:
                    budget = min(limits.max_file_bytes, limits.max_bytes - total)
                    total += _copy_fd(fd, dest / rel, budget, rel, h)
                finally:
                    os.close(fd)
                digest.update(rel.encode() + b"\0" + h.digest())
    for rel in links:  # in the copy, which nobody else can change
        if not _resolves_inside(dest, rel):
            raise SnapshotError(f"submission file {rel} is a link leaving the directory "
                                "(through other links) or a link loop")
    return digest.hexdigest()


WORKDIR_PREFIX = "navdata-snap-"
"""Prefix of the harness's private snapshot directories (in the temporary directory)."""
_held: dict[str, int] = {}


def make_workdir(parent: str | Path | None = None) -> Path:
    """A fresh private (0700) directory for snapshots, locked (``flock`` on the directory,
    released by the kernel when the harness dies, however it dies). Directories of dead
    harnesses (unlocked, owned by this user) are removed first: a killed harness leaves
    nothing behind for long."""
    import fcntl
    import tempfile

    sweep_workdirs(parent)
    path = tempfile.mkdtemp(prefix=WORKDIR_PREFIX, dir=parent)
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    _held[path] = fd
    return Path(path)


def remove_workdir(path: str | Path) -> None:
    """Remove a `make_workdir` directory and release its lock."""
    import shutil

    shutil.rmtree(path, ignore_errors=True)
    fd = _held.pop(str(path), None)
    if fd is not None:
        os.close(fd)


def sweep_workdirs(parent: str | Path | None = None) -> list[str]:
    """Remove the `make_workdir` directories that no live process holds; return them."""
    import fcntl
    import shutil
    import tempfile

    root = str(parent) if parent is not None else tempfile.gettempdir()
    removed = []
    try:
        entries = list(os.scandir(root))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(WORKDIR_PREFIX) or entry.path in _held:
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.geteuid():
                continue
            fd = os.open(entry.path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            continue  # a live harness holds it
        finally:
            os.close(fd)
        shutil.rmtree(entry.path, ignore_errors=True)
        removed.append(entry.path)
    return removed


def read_bounded(path: str | Path, limit: int) -> bytes:
    """The bytes of the regular file `path`, refusing links, hard links, special files and
    anything longer than `limit` bytes (never reads more than ``limit + 1``)."""
    p = Path(path)
    if p.is_symlink():
        raise SnapshotError(f"{p} is a symbolic link: pass the file it points to")
    try:
        fd = os.open(p, _FLAGS)
    except OSError as e:
        raise SnapshotError(f"cannot open {p}: {e.strerror}") from None
    _check_fd(fd, str(p))
    try:
        chunks, n = [], 0
        while chunk := os.read(fd, min(_CHUNK, limit + 1 - n)):
            n += len(chunk)
            if n > limit:
                raise SnapshotError(f"{p} is larger than {limit} bytes")
            chunks.append(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)
