"""Session-wide test policy: with ``NAVDATA_STRICT_SKIPS=1`` (set by ``make test``, so by
CI) a skipped test fails the run unless its reason is on `ALLOWED_SKIPS`.

Skips exist so that a partial install (no pybullet, no Hub extra) can still run the rest;
in CI, where `make setup` installs every extra, a skip means a missing install that would
otherwise pass silently. The allowed reasons are the ones the project's own files cannot
provide (system tools, the machine's architecture, root or not) or an explicit opt-out.
"""

from __future__ import annotations

import os

import pytest

ALLOWED_SKIPS = {
    "Xvfb": "a virtual X display is a system package, not a pip dependency",
    "tkinter": "the Python build decides whether tkinter exists",
    "NAVDATA_SKIP_PEERS=1": "explicit opt-out of the lerobot peer tests",
    "x86-64 only": "the seccomp filter is written for x86-64",
    "per-run uid": "the per-run uid path needs a root harness",
    "needs root": "creating the test user needs root",
    "useradd not installed": "a system tool",
    "setpriv (util-linux) not installed": "a system tool",
    "needs /dev/zero": "a device node of the host",
    "a non-root run": "the non-root harness path, when CI runs as root",
}
"""Reason substring -> why a skip for it is acceptable even in CI."""

_skipped: list[tuple[str, str]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(
            report.longrepr)
        _skipped.append((report.nodeid, str(reason)))


def unexpected_skips(skipped: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """The (test, reason) pairs whose reason matches no `ALLOWED_SKIPS` entry."""
    return [(t, r) for t, r in skipped if not any(a in r for a in ALLOWED_SKIPS)]


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if os.environ.get("NAVDATA_STRICT_SKIPS") != "1":
        return
    bad = unexpected_skips(_skipped)
    if bad:
        reporter = session.config.pluginmanager.get_plugin("terminalreporter")
        lines = [f"{len(bad)} unexpected skip(s) (NAVDATA_STRICT_SKIPS=1: a missing "
                 "install must not pass silently; see tests/conftest.py):"]
        lines += [f"  {t}: {r}" for t, r in bad]
        if reporter is not None:
            reporter.write_line("\n".join(lines), red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
