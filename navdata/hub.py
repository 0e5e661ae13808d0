"""Publish and pull navdata datasets and weights-only policies on the Hugging Face Hub.

All Hub code lives here (`huggingface_hub`, the ``hub`` extra, imported lazily)::

    push_dataset("out/corridor", "org/corridor-expert", version="1.0.0")   # tags v1.0.0, moves v3.0
    root = pull_dataset("org/corridor-expert", revision="v1.0.0")          # verified snapshot
    navdata.load("hf://org/corridor-expert@v1.0.0")                        # the same, then open it
    push_policy("ckpt/", "org/td3-corridor", results="results/td3")        # weights + card
    weights, config, name = pull_policy("hf://org/td3-corridor@v1.0.0")    # verified, never run

Trust: a dataset is handed on only after every file matched the sha256 manifest of its
``meta/navdata.json`` (`verify_dataset`); a failed check leaves nothing behind (the bad cache
entries are evicted, the target folder is never half-written). A policy is handed on only
after its two files matched the sha256s its model card's metadata carries. Only the
weights-only format (`navdata.eval.mlp`) travels: no code from the Hub is downloaded or run.
Tokens come from huggingface_hub's own mechanisms (``HF_TOKEN``, the login cache) and are
never printed, logged or written anywhere. ``HF_ENDPOINT``, ``HF_HOME`` and
``HF_HUB_CACHE`` are read at each call (not at import), so a mirror can be chosen per call.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import shutil
import string
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navdata.dataset import format as fmt
from navdata.resources import resource_dir

log = logging.getLogger(__name__)

CODEBASE_TAG = "v" + fmt.CODEBASE_VERSION.lstrip("v")
"""The tag lerobot resolves dataset revisions through (``v3.0``); moved to the newest version."""
WEIGHTS_FILE = "actor.safetensors"
CONFIG_FILE = "actor.json"
MODEL_CARD_PATH = resource_dir("cards") / "model_card.md"
HF_URI_PREFIX = "hf://"
_REPO_ID = re.compile(r"^[A-Za-z0-9][\w.-]{0,95}/[A-Za-z0-9][\w.-]{0,95}$")
_SEMVER = re.compile(r"^(0|[1-9]\d*)\.(0|[1-9]\d*)\.(0|[1-9]\d*)$")


class HubError(ValueError):
    """A push or pull that cannot go on (one-line message; the CLI prints it, exit 2)."""


@dataclass(frozen=True)
class PushResult:
    """What a push left on the Hub."""

    repo_id: str
    commit: str
    """Commit id the version tag points at."""
    tag: str | None
    """Version tag (``vX.Y.Z``) or None."""
    moved_codebase_tag: bool
    """Whether ``v3.0`` now points at this commit."""
    already_published: bool = False
    """The tag existed with identical content: nothing was uploaded."""


# --- names ---------------------------------------------------------------------------------


def parse_repo_id(text: str) -> str:
    """``ORG/NAME`` as the Hub spells it, or HubError."""
    s = str(text)
    if not _REPO_ID.match(s) or ".." in s or "--" in s or s.endswith((".git", ".")):
        raise HubError(f"invalid repo id {s!r}: expected ORG/NAME (letters, digits, '-', '_', "
                       "'.'; at most 96 characters each)")
    return s


def parse_version(text: str) -> str:
    """``X.Y.Z`` (a leading ``v`` is accepted), or HubError."""
    s = str(text)
    core = s[1:] if s.startswith("v") else s
    if not _SEMVER.match(core):
        raise HubError(f"version {s!r} is not semver X.Y.Z (e.g. 1.0.0)")
    return core


def _semver_key(tag: str) -> tuple[int, ...] | None:
    core = tag[1:] if tag.startswith("v") else None
    return tuple(int(x) for x in core.split(".")) if core and _SEMVER.match(core) else None


def parse_hf_uri(uri: str) -> tuple[str, str | None]:
    """``hf://ORG/NAME[@REV]`` -> (repo id, revision or None)."""
    if not str(uri).startswith(HF_URI_PREFIX):
        raise HubError(f"{uri!r} is not an hf://ORG/NAME[@REV] address")
    body = str(uri)[len(HF_URI_PREFIX):]
    repo, _, rev = body.partition("@")
    if "@" in body and not rev:
        raise HubError(f"{uri!r}: empty revision after '@'")
    return parse_repo_id(repo), rev or None


def _revision(version: str | None, revision: str | None) -> str:
    if version is not None and revision is not None:
        raise HubError("give --version or --revision, not both")
    if version is not None:
        return "v" + parse_version(version)
    return revision or "main"


# --- the client ----------------------------------------------------------------------------


def _hub() -> Any:
    try:
        import huggingface_hub
    except ImportError:
        raise HubError("the Hub needs huggingface_hub: pip install 'navdata[hub]'") from None
    return huggingface_hub


def _endpoint() -> str | None:
    return os.environ.get("HF_ENDPOINT") or None


def _cache_dir() -> str | None:
    env = os.environ
    if env.get("HF_HUB_CACHE"):
        return env["HF_HUB_CACHE"]
    return os.path.join(env["HF_HOME"], "hub") if env.get("HF_HOME") else None


def _api(*, write: bool) -> Any:
    hub = _hub()
    token = hub.get_token()
    if write and not token:
        raise HubError("no Hugging Face token: set HF_TOKEN or run `hf auth login` (a token "
                       "with write access is needed to push)")
    return hub.HfApi(endpoint=_endpoint(), token=token or None)


def _explain(e: BaseException, what: str) -> HubError:
    """One line for a huggingface_hub / transport failure (never a token: the client's
    messages carry the URL and the server's reply only)."""
    errors = _hub().errors
    where = _endpoint() or "https://huggingface.co"
    if isinstance(e, errors.RevisionNotFoundError):
        return HubError(f"{what}: revision not found on {where}")
    if isinstance(e, errors.RepositoryNotFoundError):
        return HubError(f"{what}: repository not found on {where} (or no access with this token)")
    if isinstance(e, errors.HfHubHTTPError):
        status = getattr(getattr(e, "response", None), "status_code", "?")
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        return HubError(f"{what}: the Hub answered HTTP {status} ({first})")
    if isinstance(e, (errors.LocalEntryNotFoundError, errors.OfflineModeIsEnabled)):
        return HubError(f"{what}: cannot reach {where} and it is not in the local cache")
    return HubError(f"{what}: cannot reach {where} ({type(e).__name__}: "
                    f"{str(e).splitlines()[0] if str(e) else 'connection failed'})")


def _is_transport_error(e: BaseException) -> bool:
    errors = _hub().errors
    known = (errors.HfHubHTTPError, errors.LocalEntryNotFoundError,
             errors.OfflineModeIsEnabled, ConnectionError, TimeoutError)
    mod = type(e).__module__.split(".")[0]
    return isinstance(e, known) or mod.startswith(("httpx", "httpcore", "requests", "urllib3",
                                                   "h11"))


def _call(what: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
    try:
        return fn(*args, **kwargs)
    except HubError:
        raise
    except Exception as e:
        if _is_transport_error(e):
            raise _explain(e, what) from None
        raise


def _download(repo_id: str, repo_type: str, rev: str, **kwargs: Any) -> Path:
    """snapshot_download into the cache; an unknown revision of an existing repo is named
    as such with the tags there are (some servers answer both with "repo not found")."""
    hub = _hub()
    what = f"{repo_id}@{rev}"
    try:
        return Path(hub.snapshot_download(repo_id, repo_type=repo_type, revision=rev,
                                          endpoint=_endpoint(), cache_dir=_cache_dir(),
                                          token=hub.get_token(), **kwargs))
    except Exception as e:
        if not _is_transport_error(e):
            raise
        if isinstance(e, hub.errors.RepositoryNotFoundError) and rev != "main":
            try:
                refs = hub.HfApi(endpoint=_endpoint()).list_repo_refs(
                    repo_id, repo_type=repo_type, token=hub.get_token())
            except Exception:
                refs = None
            if refs is not None:
                tags = ", ".join(sorted(t.name for t in refs.tags)) or "none"
                raise HubError(f"{what}: revision not found (tags: {tags})") from None
        raise _explain(e, what) from None


# --- content comparison (is this tag already that content?) -----------------------------------


def _git_blob_sha1(path: Path) -> str:
    h = hashlib.sha1()
    h.update(f"blob {path.stat().st_size}\0".encode())
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _same_content(api: Any, repo_id: str, repo_type: str, rev: str, folder: Path) -> bool:
    """Whether revision `rev` holds exactly the files of `folder` (LFS by sha256, regular
    files by git blob id; ``.gitattributes`` ignored)."""
    hub = _hub()
    tree = _call(f"{repo_id}@{rev}", api.list_repo_tree, repo_id, repo_type=repo_type,
                 revision=rev, recursive=True)
    remote = {f.path: f for f in tree if isinstance(f, hub.hf_api.RepoFile)
              and f.path != ".gitattributes"}
    local = {p.relative_to(folder).as_posix(): p for p in folder.rglob("*")
             if p.is_file() and not p.name.startswith(".")}
    if set(remote) != set(local):
        return False
    for rel, f in remote.items():
        lfs = getattr(f, "lfs", None)
        want = lfs.sha256 if lfs else f.blob_id
        got = fmt.sha256_file(local[rel]) if lfs else _git_blob_sha1(local[rel])
        if want != got:
            return False
    return True


def _publish(api: Any, repo_id: str, repo_type: str, folder: Path, *, version: str | None,
             private: bool, branch: str, message: str, codebase_tag: bool) -> PushResult:
    """Create the repo, upload `folder` as the whole tree of `branch`, tag it."""
    tag = f"v{version}" if version else None
    what = f"{repo_id}"
    tags: dict[str, str] = {}
    try:
        refs = api.list_repo_refs(repo_id, repo_type=repo_type)
        tags = {t.name: t.target_commit for t in refs.tags}
    except Exception as e:
        if not isinstance(e, _hub().errors.RepositoryNotFoundError):
            if _is_transport_error(e):
                raise _explain(e, what) from None
            raise
    if tag and tag in tags:
        if not _same_content(api, repo_id, repo_type, tag, folder):
            raise HubError(f"{repo_id}: tag {tag} already exists with different content; "
                           "publish a new version instead (tags are never overwritten)")
        log.info("%s@%s already holds exactly this content: nothing to upload", repo_id, tag)
        return PushResult(repo_id, tags[tag], tag, tags.get(CODEBASE_TAG) == tags[tag], True)
    _call(what, api.create_repo, repo_id, repo_type=repo_type, private=private, exist_ok=True)
    if branch != "main":
        _call(what, api.create_branch, repo_id, repo_type=repo_type, branch=branch,
              exist_ok=True)
    info = _call(what, api.upload_folder, repo_id=repo_id, repo_type=repo_type,
                 folder_path=str(folder), revision=branch, commit_message=message,
                 delete_patterns=["*"])
    commit = info.oid
    moved = False
    if tag:
        _call(f"{what} tag {tag}", api.create_tag, repo_id, tag=tag, revision=commit,
              repo_type=repo_type, tag_message=message)
        newer = [t for t in tags if (_semver_key(t) or ()) > tuple(map(int, version.split(".")))]
        if codebase_tag and not newer:
            if CODEBASE_TAG in tags:
                _call(f"{what} tag {CODEBASE_TAG}", api.delete_tag, repo_id, tag=CODEBASE_TAG,
                      repo_type=repo_type)
            _call(f"{what} tag {CODEBASE_TAG}", api.create_tag, repo_id, tag=CODEBASE_TAG,
                  revision=commit, repo_type=repo_type)
            moved = True
        elif codebase_tag:
            log.info("%s: %s stays on the newer version %s", repo_id, CODEBASE_TAG,
                     max(newer, key=lambda t: _semver_key(t) or ()))
    return PushResult(repo_id, commit, tag, moved)


# --- datasets --------------------------------------------------------------------------------


def card_header(text: str) -> dict[str, Any]:
    """The YAML metadata block of a card (``---`` ... ``---`` at the top), or HubError."""
    import yaml

    if not text.startswith("---\n") or "\n---" not in text[3:]:
        raise HubError("card has no YAML header (--- ... --- at the top)")
    block = text[4:text.index("\n---", 3)]
    try:
        meta = yaml.safe_load(block)
    except yaml.YAMLError as e:
        raise HubError(f"card YAML header is invalid: {str(e).splitlines()[0]}") from None
    if not isinstance(meta, dict):
        raise HubError("card YAML header is not a mapping")
    return meta


def check_dataset_card(text: str) -> None:
    """The Hub header a dataset card needs: license, robotics, LeRobot + navdata tags, configs."""
    meta = card_header(text)
    tags = set(meta.get("tags") or [])
    files = [c.get("data_files") for c in meta.get("configs") or [] if isinstance(c, dict)]
    missing = [name for name, ok in (
        ("license", bool(meta.get("license"))),
        ("task_categories: robotics", "robotics" in (meta.get("task_categories") or [])),
        ("tags: LeRobot, navdata", {"LeRobot", "navdata"} <= tags),
        ("configs data_files: data/*/*.parquet", "data/*/*.parquet" in files),
    ) if not ok]
    if missing:
        raise HubError(f"dataset card header lacks {', '.join(missing)}")


def _stage_dataset(root: Path, tmp: Path) -> Path:
    """`root` itself when its README.md is a dataset card with the Hub header (the writer
    renders it; published byte for byte); else a hard-linked copy with the card rendered
    from ``meta/navdata.json`` and its manifest entry updated."""
    from navdata.dataset.card import render_card

    readme = root / fmt.README_PATH
    try:
        check_dataset_card(readme.read_text())
        return root
    except (OSError, UnicodeDecodeError, HubError) as e:
        log.info("%s: README.md is no dataset card (%s); publishing a rendered one", root, e)
    meta = fmt.read_json(root / fmt.NAVDATA_PATH, fmt.NAVDATA_PATH)
    card = render_card(meta, meta["summary"])
    check_dataset_card(card)
    stage = tmp / "dataset"
    shutil.copytree(root, stage, copy_function=_link_or_copy,
                    ignore=shutil.ignore_patterns(".*"))
    (stage / fmt.README_PATH).unlink(missing_ok=True)
    fmt.atomic_write_bytes(stage / fmt.README_PATH, card.encode())
    meta["files"][fmt.README_PATH] = {"sha256": fmt.sha256_file(stage / fmt.README_PATH),
                                      "bytes": len(card.encode())}
    (stage / fmt.NAVDATA_PATH).unlink()
    fmt.write_json(stage / fmt.NAVDATA_PATH, fmt.seal_meta(meta))  # its self-hash renewed
    return stage


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def push_dataset(root: str | Path, repo_id: str, *, version: str | None = None,
                 private: bool = False, branch: str = "main") -> PushResult:
    """Validate `root`, upload it as the whole tree of `branch` of dataset repo `repo_id`
    (created if needed, README.md = the dataset card), tag ``v<version>`` (default: the
    dataset's own version) and move ``v3.0`` to it unless a newer version exists.
    An existing version tag with different content is refused, never overwritten."""
    from navdata.dataset import validate

    repo_id = parse_repo_id(repo_id)
    root = Path(root)
    problems = validate(root)
    if problems:
        raise HubError(f"{root} is not a valid dataset ({len(problems)} problem(s)), first: "
                       f"{problems[0]}")
    meta = fmt.read_json(root / fmt.NAVDATA_PATH, fmt.NAVDATA_PATH)
    if version is None and not meta.get("dataset_version"):
        raise HubError(f"{root}: the dataset records no version; pass --version X.Y.Z")
    version = parse_version(version if version is not None else meta["dataset_version"])
    if version != meta.get("dataset_version"):
        log.warning("publishing as version %s; the dataset itself says %s", version,
                    meta.get("dataset_version"))
    api = _api(write=True)
    preset = meta.get("preset", {}).get("name", "dataset")
    with tempfile.TemporaryDirectory(prefix="navdata-push-") as tmp:
        folder = _stage_dataset(root, Path(tmp))
        result = _publish(api, repo_id, "dataset", folder, version=version, private=private,
                          branch=branch, message=f"navdata {preset} v{version}",
                          codebase_tag=True)
    log.info("pushed %s -> %s@%s (commit %s)", root, repo_id, result.tag, result.commit[:12])
    return result


def verify_dataset(root: str | Path, *, replay: bool = False) -> tuple[list[str], list[str]]:
    """(problems, bad files): every manifest file present with its sha256, nothing
    unlisted beside it, then the full `navdata.dataset.validate` (with `replay`, also every
    episode re-simulated and compared bit for bit). Bad files are the relative paths
    whose bytes are wrong (evicted from the cache on a failed pull)."""
    from navdata.dataset import validate

    root = Path(root)
    try:
        meta = fmt.read_json(root / fmt.NAVDATA_PATH, fmt.NAVDATA_PATH)
        manifest = dict(meta["files"])
    except (fmt.DatasetFormatError, KeyError, TypeError) as e:
        what = str(e) if isinstance(e, fmt.DatasetFormatError) else "no sha256 manifest"
        return [f"unverifiable: {what}"], [fmt.NAVDATA_PATH]
    # a cache snapshot's files link to the repo's blobs (snapshots/<sha>/ -> ../../blobs/)
    within = root.parent.parent if root.parent.name == "snapshots" else None
    bad, problems = [], []
    for rel, entry in manifest.items():
        try:
            p = fmt.manifest_path(root, rel, within)  # never a path outside the dataset
        except fmt.DatasetFormatError as e:
            problems.append(str(e))
            continue
        if not isinstance(entry, dict) or fmt.sha256_file(p) != entry.get("sha256"):
            problems.append(f"{rel}: sha256 mismatch (corrupt or tampered)")
            bad.append(rel)
    extra = sorted(p.relative_to(root).as_posix() for p in root.rglob("*")
                   if p.is_file() and not p.name.startswith("."))
    problems += [f"{rel}: not in the manifest" for rel in extra
                 if rel not in manifest and rel != fmt.NAVDATA_PATH]
    if not problems:
        problems = validate(root, links_within=within, replay=replay)
    return problems, bad


def _evict(snapshot: Path, bad: list[str]) -> None:
    """Remove a failed snapshot from the cache: its links, and the blobs of bad files."""
    for rel in bad:
        p = snapshot / rel
        if p.is_symlink():
            Path(os.path.realpath(p)).unlink(missing_ok=True)
    shutil.rmtree(snapshot, ignore_errors=True)


def _drop_partial_snapshot(repo_id: str, rev: str) -> None:
    """After a failed download: remove the half-built snapshot folder (links only), so no
    reader of the cache sees it; the complete blobs and the ``.incomplete`` part stay, so a
    retry resumes where this one stopped."""
    cache = Path(_cache_dir() or _hub().constants.HF_HUB_CACHE)
    folder = cache / ("datasets--" + repo_id.replace("/", "--"))
    ref = folder / "refs" / rev
    sha = rev if re.fullmatch(r"[0-9a-f]{40}", rev) else (
        ref.read_text().strip() if ref.is_file() else None)
    snap = folder / "snapshots" / sha if sha else None
    if snap is not None and snap.is_dir() and verify_dataset(snap)[0]:
        shutil.rmtree(snap, ignore_errors=True)


def pull_dataset(repo_id: str, *, version: str | None = None, revision: str | None = None,
                 to: str | Path | None = None, replay: bool = False) -> Path:
    """Download dataset repo `repo_id` at ``v<version>`` / `revision` (default main) into the
    Hugging Face cache, verify every file (`verify_dataset`) and return its folder, or with
    `to` a complete copy there (written beside it, then renamed: never half-written).
    Works offline from the cache once pulled; an interrupted download resumes on retry.
    `replay`: also verify the download by replay (`navdata validate --replay`)."""
    repo_id = parse_repo_id(repo_id)
    rev = _revision(version, revision)
    what = f"{repo_id}@{rev}"
    try:
        snap = _download(repo_id, "dataset", rev)
    except HubError:
        _drop_partial_snapshot(repo_id, rev)
        raise
    problems, bad = verify_dataset(snap, replay=replay)
    if problems:
        _evict(snap, bad)
        raise HubError(f"{what}: download failed verification, nothing kept "
                       f"({len(problems)} problem(s)), first: {problems[0]}")
    log.info("%s: %d files verified against meta/navdata.json", what,
             len(fmt.read_json(snap / fmt.NAVDATA_PATH, fmt.NAVDATA_PATH)["files"]) + 1)
    return snap if to is None else _place(snap, Path(to), what)


def _place(snap: Path, dst: Path, what: str) -> Path:
    if dst.exists() and (not dst.is_dir() or any(dst.iterdir())):
        same = (dst / fmt.NAVDATA_PATH).is_file() and (
            (dst / fmt.NAVDATA_PATH).read_bytes() == (snap / fmt.NAVDATA_PATH).read_bytes())
        if same and not verify_dataset(dst)[0]:
            return dst
        raise HubError(f"{dst} exists and is not this dataset; choose an empty or new folder")
    partial = dst.with_name(f".{dst.name}.partial")
    shutil.rmtree(partial, ignore_errors=True)
    try:
        shutil.copytree(snap, partial, ignore=shutil.ignore_patterns(".*"))
        problems, _ = verify_dataset(partial)
        if problems:
            raise HubError(f"{what}: copy to {dst} failed verification: {problems[0]}")
        if dst.exists():
            dst.rmdir()
        os.replace(partial, dst)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    return dst


def resolve_dataset(uri: str) -> Path:
    """``hf://ORG/NAME[@REV]`` -> a verified local folder (for `navdata.dataset.load`)."""
    repo_id, rev = parse_hf_uri(uri)
    return pull_dataset(repo_id, revision=rev)


# --- policies --------------------------------------------------------------------------------


def _sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def render_model_card(name: str, policy_hash: str, config: dict[str, Any],
                      files: dict[str, str], summary: dict[str, Any] | None) -> str:
    """The model card: Hub YAML metadata (navdata files' sha256s, policy hash, and with a
    result summary the suite name, hash and metrics as ``model-index``) + the template."""
    import yaml

    meta: dict[str, Any] = {
        "license": "apache-2.0", "library_name": "navdata",
        "tags": ["navdata", "robotics", "reinforcement-learning", "navigation", "lidar"],
        "navdata": {"format": "weights-only", "policy_hash": policy_hash,
                    "files": {k: {"sha256": v} for k, v in files.items()}},
    }
    rows = "No benchmark results were published with this policy."
    suite = "—"
    if summary is not None:
        o = summary["overall"]
        keys = ("success", "spl", "collision", "timeout")
        meta["navdata"]["results"] = {
            "suite": summary["suite"], "suite_hash": summary["suite_hash"],
            "suite_version": summary.get("suite_version"), **{k: o[k] for k in keys},
            "episodes": o["episodes"]}
        meta["model-index"] = [{"name": name, "results": [{
            "task": {"type": "robotics", "name": "mapless 2D-laser navigation"},
            "dataset": {"type": "navdata-suite", "name": summary["suite"],
                        "revision": summary["suite_hash"]},
            "metrics": [{"type": k, "name": k, "value": float(o[k])} for k in keys]}]}]
        suite = f"`{summary['suite']}` (hash `{summary['suite_hash'][:16]}`)"
        rows = "| metric | value |\n| --- | --- |\n" + "\n".join(
            f"| {k} | {float(o[k]):.3f} |" for k in keys) + f"\n| episodes | {o['episodes']} |"
    try:
        template = MODEL_CARD_PATH.read_text()
    except OSError as e:
        raise OSError(f"model card template {MODEL_CARD_PATH}: {e.strerror or e}") from None
    return string.Template(template).substitute(
        metadata=yaml.safe_dump(meta, sort_keys=True).rstrip("\n"), name=name,
        policy_hash=policy_hash, layers=config["layers"], activation=config["activation"],
        output=config["output"], suite=suite, results_table=rows)


def push_policy(ckpt_dir: str | Path, repo_id: str, *, results: str | Path | None = None,
                version: str | None = None, private: bool = False,
                branch: str = "main") -> PushResult:
    """Publish a weights-only checkpoint (``actor.safetensors`` + ``actor.json`` in
    `ckpt_dir`) as model repo `repo_id` with a model card; `results` (a result dir or its
    summary.json, of this very policy) puts the benchmark numbers into the card's metadata."""
    from navdata.eval.mlp import check_config, load_weights_policy
    from navdata.eval.results import read_summary

    repo_id = parse_repo_id(repo_id)
    ckpt = Path(ckpt_dir)
    wpath, cpath = ckpt / WEIGHTS_FILE, ckpt / CONFIG_FILE
    _, policy_hash = load_weights_policy(wpath, cpath)  # one-line errors for a bad checkpoint
    summary = read_summary(results) if results is not None else None
    if summary is not None and summary.get("policy_hash") != policy_hash:
        raise HubError(f"{results}: results are for policy hash "
                       f"{str(summary.get('policy_hash'))[:12]}, this checkpoint is "
                       f"{policy_hash[:12]}")
    version = parse_version(version) if version is not None else None
    api = _api(write=True)
    blobs = {WEIGHTS_FILE: wpath.read_bytes(), CONFIG_FILE: cpath.read_bytes()}
    card = render_model_card(repo_id, policy_hash,
                             check_config(json.loads(blobs[CONFIG_FILE])),
                             {k: _sha256_bytes(v) for k, v in blobs.items()}, summary)
    with tempfile.TemporaryDirectory(prefix="navdata-push-policy-") as tmp:
        stage = Path(tmp)
        for name, data in blobs.items():
            (stage / name).write_bytes(data)
        (stage / "README.md").write_text(card)
        if summary is not None:
            (stage / "eval").mkdir()
            (stage / "eval" / "summary.json").write_text(
                json.dumps(summary, indent=1, sort_keys=True) + "\n")
        return _publish(api, repo_id, "model", stage, version=version, private=private,
                        branch=branch, message=f"navdata policy {policy_hash[:12]}",
                        codebase_tag=False)


def pull_policy(uri: str) -> tuple[Path, Path, str]:
    """``hf://ORG/NAME[@REV]`` -> (weights path, config path, policy id), both files checked
    against the sha256s in the model card's metadata. Only ``actor.safetensors``,
    ``actor.json`` and ``README.md`` are downloaded: no code ever comes from the Hub."""
    repo_id, rev = parse_hf_uri(uri)
    rev = rev or "main"
    what = f"{repo_id}@{rev}"
    snap = _download(repo_id, "model", rev,
                     allow_patterns=[WEIGHTS_FILE, CONFIG_FILE, "README.md"])
    readme = snap / "README.md"
    try:
        files = card_header(readme.read_text())["navdata"]["files"]
        want = {k: str(files[k]["sha256"]) for k in (WEIGHTS_FILE, CONFIG_FILE)}
    except (OSError, KeyError, TypeError, HubError):
        raise HubError(f"{what}: not a navdata weights-only policy (its model card carries no "
                       "sha256 of actor.safetensors and actor.json); refusing it") from None
    for name, sha in want.items():
        p = snap / name
        if not p.is_file() or fmt.sha256_file(p) != sha:
            _evict(snap, [name])
            raise HubError(f"{what}: {name} is missing or does not match its sha256 in the "
                           "model card; refusing it (nothing kept)")
    return (*_private_copy(snap, want, what), f"{repo_id}@{rev}")


def _private_copy(snap: Path, want: dict[str, str], what: str) -> tuple[Path, Path]:
    """The verified files copied out of the cache (whose entries are symlinks into its blob
    store, which the harness refuses to follow) into a private temporary directory, removed
    at exit; each copy is checked against its sha256 again."""
    import atexit
    import shutil
    import tempfile

    tmp = Path(tempfile.mkdtemp(prefix="navdata-hf-policy-"))
    atexit.register(shutil.rmtree, tmp, True)
    for name, sha in want.items():
        shutil.copyfile(snap / name, tmp / name)
        if fmt.sha256_file(tmp / name) != sha:
            raise HubError(f"{what}: {name} changed while it was copied out of the cache")
    return tmp / WEIGHTS_FILE, tmp / CONFIG_FILE
