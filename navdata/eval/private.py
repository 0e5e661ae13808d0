"""Private test suites: drawn from a secret seed that never reaches a submission.

Public suites are public: anyone can embed their worlds (or regenerate them from the
documented seed ranges) in a submission, so a public-test score can never rule out
memorisation. A private suite is built like a standard one (`SuiteBuildConfig`), but its
world seeds come from a secret: ``HMAC-SHA256(secret, "family:i")``, mapped above every
public seed range (`navdata.worlds.SEED_SPLITS`), so they are disjoint from train, val
and test and unpredictable without the secret.

The secret lives in a file outside the repository (`create_secret`, mode 0600; refused
inside the navdata package or a checkout of it). The suite file it produces must be kept
private too (it names its seeds); it is marked ``build.private = true`` and every result
on it carries ``"private": true``, which the leaderboard shows beside the public scores
(and ranks by). A submission never sees either file: the sandbox mounts only the
runtime and the submission's own snapshot. See ``docs/official-eval.md``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import json
import os
import secrets
from pathlib import Path

from navdata.eval.standard import SUITE_VERSION, SuiteBuildConfig, build_suite
from navdata.eval.suite import Suite, SuiteError

SECRET_FORMAT = "navdata.secret/1"
PRIVATE_SEED_BASE = 1 << 31
"""Private world seeds are in [PRIVATE_SEED_BASE, 2 * PRIVATE_SEED_BASE), above every split."""


def _checkout_root() -> Path:
    import navdata

    return Path(navdata.__file__).resolve().parents[1]


def check_outside(path: Path) -> None:
    """Raise SuiteError unless a secret's `path` lies outside the checkout and the package."""
    p = path.resolve()
    root = _checkout_root()
    pkg = root / "navdata"
    inside_checkout = (root / "pyproject.toml").is_file() and p.is_relative_to(root)
    if p.is_relative_to(pkg) or inside_checkout:
        raise SuiteError(f"the secret {path} must be kept outside the repository and the "
                         f"installed package ({root})")


def create_secret(path: str | Path) -> Path:
    """Write a new random secret to `path` (mode 0600; refuses to overwrite)."""
    path = Path(path)
    check_outside(path)
    doc = {"format": SECRET_FORMAT, "secret": secrets.token_hex(32)}
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise SuiteError(f"secret file {path} exists already") from None
    with os.fdopen(fd, "w") as f:
        f.write(json.dumps(doc) + "\n")
    return path


def read_secret(path: str | Path) -> bytes:
    """The secret bytes of a secret file (outside the repository; not group/world-readable)."""
    path = Path(path)
    check_outside(path)
    try:
        st = path.stat()
        doc = json.loads(path.read_text()) if st.st_size < 4096 else None
    except FileNotFoundError:
        raise SuiteError(f"secret file not found: {path} (create one with "
                         "`navdata suite build --private --new-secret`)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise SuiteError(f"cannot read secret file {path}: {e}") from None
    if st.st_mode & 0o077:
        raise SuiteError(f"secret file {path} is readable by others (chmod 600 it)")
    if not (isinstance(doc, dict) and doc.get("format") == SECRET_FORMAT
            and isinstance(doc.get("secret"), str) and len(doc["secret"]) >= 32):
        raise SuiteError(f"{path} is not a {SECRET_FORMAT} file")
    return bytes.fromhex(doc["secret"])


def private_seeds(secret: bytes, family: str, n: int) -> list[int]:
    """`n` distinct world seeds of `family` derived from `secret`."""
    out: list[int] = []
    i = 0
    while len(out) < n:
        mac = hmac.new(secret, f"{family}:{i}".encode(), hashlib.sha256).digest()
        seed = PRIVATE_SEED_BASE + int.from_bytes(mac[:8], "little") % PRIVATE_SEED_BASE
        if seed not in out:
            out.append(seed)
        i += 1
    return out


def build_private_suite(secret_path: str | Path, config: SuiteBuildConfig | None = None,
                        name: str | None = None) -> Suite:
    """The private suite of the secret in `secret_path` (same sizes as the standard ones)."""
    from navdata.worlds import FAMILIES

    cfg = config or SuiteBuildConfig()
    secret = read_secret(secret_path)
    secret_id = hashlib.sha256(b"navdata-secret-id:" + secret).hexdigest()[:12]
    name = name or f"navdata-v{SUITE_VERSION}-private-{secret_id[:8]}"
    seeds = {fam: private_seeds(secret, fam, cfg.worlds_per_family) for fam in FAMILIES}
    build = {"split": "private", "private": True, "secret_id": secret_id,
             "config": dataclasses.asdict(cfg)}
    desc = (f"navdata private suite v{SUITE_VERSION}: {cfg.worlds_per_family} worlds x "
            f"{cfg.tasks_per_world} tasks per family from secret seeds (keep this file private)")
    return build_suite(name, seeds, cfg, build, desc)
