"""`navdata push | pull | push-policy`: thin verbs over `navdata.hub` (the Hugging Face Hub)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "push", help="publish a dataset version on the Hugging Face Hub",
        description="Validate DIR, upload it to the dataset repo REPO_ID (created if needed) "
        "with its dataset card as README.md, tag the commit vX.Y.Z and move the LeRobot "
        "codebase tag v3.0 to it. An existing version tag with different content is refused. "
        "The token comes from HF_TOKEN or `hf auth login`; HF_ENDPOINT selects a mirror.",
    )
    p.add_argument("dir", type=Path, help="dataset directory")
    p.add_argument("repo_id", help="ORG/NAME")
    p.add_argument("--version", default=None,
                   help="semver X.Y.Z of this release (default: the dataset's own version)")
    p.add_argument("--private", action="store_true", help="create the repo private")
    p.add_argument("--revision", default="main", metavar="BRANCH",
                   help="branch to commit to (default main; created if needed)")
    p.set_defaults(func=_push)

    q = subparsers.add_parser(
        "pull", help="download and verify a dataset version from the Hugging Face Hub",
        description="Download REPO_ID at a version or revision into the Hugging Face cache "
        "(or --to DIR) and verify every file against the dataset's sha256 manifest before "
        "reporting success. Works offline from the cache once pulled; rerun to resume.",
    )
    q.add_argument("repo_id", help="ORG/NAME")
    which = q.add_mutually_exclusive_group()
    which.add_argument("--version", default=None, help="semver X.Y.Z (tag vX.Y.Z)")
    which.add_argument("--revision", default=None, help="branch, tag or commit (default main)")
    q.add_argument("--to", type=Path, default=None,
                   help="also place a verified copy here (a new or empty folder)")
    q.add_argument("--replay", action="store_true",
                   help="also verify by replay: re-simulate every episode (navdata validate "
                   "--replay)")
    q.set_defaults(func=_pull)

    r = subparsers.add_parser(
        "push-policy", help="publish a weights-only policy checkpoint with its model card",
        description="Upload CKPT_DIR/actor.safetensors and actor.json (a weights-only MLP, "
        "see navdata.eval.mlp) to the model repo REPO_ID with a model card whose metadata "
        "carries the files' sha256s and, with --results, the benchmark results.",
    )
    r.add_argument("ckpt_dir", type=Path, help="folder with actor.safetensors + actor.json")
    r.add_argument("repo_id", help="ORG/NAME")
    r.add_argument("--results", type=Path, default=None,
                   help="a `navdata eval --out` result dir (or its summary.json) of this policy")
    r.add_argument("--version", default=None, help="also tag the commit vX.Y.Z")
    r.add_argument("--private", action="store_true", help="create the repo private")
    r.add_argument("--revision", default="main", metavar="BRANCH", help="branch (default main)")
    r.set_defaults(func=_push_policy)


def _print_push(res: object) -> None:
    from navdata.hub import CODEBASE_TAG, PushResult

    assert isinstance(res, PushResult)
    if res.already_published:
        print(f"{res.repo_id}@{res.tag}: already published with identical content "
              f"(commit {res.commit[:12]})")
        return
    tags = ", ".join(t for t in (res.tag, CODEBASE_TAG if res.moved_codebase_tag else None) if t)
    print(f"{res.repo_id}: commit {res.commit[:12]}" + (f", tagged {tags}" if tags else ""))


def _push(args: argparse.Namespace) -> int:
    from navdata.hub import push_dataset

    _print_push(push_dataset(args.dir, args.repo_id, version=args.version,
                             private=args.private, branch=args.revision))
    return 0


def _pull(args: argparse.Namespace) -> int:
    from navdata.dataset import load
    from navdata.hub import pull_dataset

    root = pull_dataset(args.repo_id, version=args.version, revision=args.revision, to=args.to,
                        replay=args.replay)
    ds = load(root)
    how = "verified by replay" if args.replay else "verified"
    print(f"{root}  ({len(ds)} episodes, {ds.total_frames} frames, {how})")
    return 0


def _push_policy(args: argparse.Namespace) -> int:
    from navdata.hub import push_policy

    _print_push(push_policy(args.ckpt_dir, args.repo_id, results=args.results,
                            version=args.version, private=args.private, branch=args.revision))
    return 0
