"""Loopback servers for the Hub tests: a real olah mirror, a push stand-in, a flaky proxy.

- `OlahServer`: the real `olah` (a Hub-protocol server) in offline mode serving local git
  repositories under ``MIRRORS/{datasets,models}/ORG/NAME`` (branch main, tags as revisions).
- `HubStandIn`: a small local *stand-in* for the Hub's write endpoints (repo create,
  validate-yaml, preupload, commit, branch, tag create/delete, refs, tree, revision),
  enough for the real `huggingface_hub` client's create_repo / upload_folder / create_tag.
  It commits into git repositories in the same MIRRORS layout, so olah serves what was
  pushed. It is not the Hub: no LFS, no permissions beyond one bearer token.
- `FlakyProxy`: forwards to another server and, while ``broken``, cuts downloads of one
  file after a few bytes (to test failed and resumed downloads).

Run by hand: ``python tests/hub/hubservers.py MIRRORS`` serves MIRRORS with olah until ^C.
"""

from __future__ import annotations

import base64
import http.client
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

OLAH_CLI = Path(sys.executable).with_name("olah-cli")
_GIT_ENV = {"GIT_AUTHOR_NAME": "navdata-test", "GIT_AUTHOR_EMAIL": "test@navdata.invalid",
            "GIT_COMMITTER_NAME": "navdata-test", "GIT_COMMITTER_EMAIL": "test@navdata.invalid",
            "GIT_AUTHOR_DATE": "2026-01-01T00:00:00Z", "GIT_COMMITTER_DATE": "2026-01-01T00:00:00Z"}


def git(repo: Path, *args: str, stdin: bytes | None = None, env: dict | None = None) -> str:
    full = {**os.environ, **_GIT_ENV, **(env or {})}
    out = subprocess.run(["git", "-C", str(repo), *args], input=stdin, capture_output=True,
                         env=full, timeout=60, check=True)
    return out.stdout.decode().strip()


def serve_folder(mirrors: Path, repo_id: str, src: Path, tags: list[str],
                 repo_type: str = "datasets") -> Path:
    """A git repository at MIRRORS/<type>/ORG/NAME holding `src` as one commit on main,
    tagged with each of `tags`."""
    repo = mirrors / repo_type / repo_id
    repo.mkdir(parents=True)
    shutil.copytree(src, repo, dirs_exist_ok=True)
    git(repo, "init", "-q", "-b", "main")
    git(repo, "add", "-A")
    git(repo, "commit", "-q", "-m", "publish")
    for t in tags:
        git(repo, "tag", t)
    return repo


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_port(port: int, proc: subprocess.Popen | None, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"server exited with {proc.returncode}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise RuntimeError(f"nothing listens on 127.0.0.1:{port} after {timeout} s")


class OlahServer:
    """`olah-cli` on 127.0.0.1 in offline mode over `mirrors`; a context manager."""

    def __init__(self, mirrors: Path, work: Path) -> None:
        self.mirrors, self.work = Path(mirrors), Path(work)
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> OlahServer:
        self.work.mkdir(parents=True, exist_ok=True)
        cfg = self.work / "olah.toml"
        cfg.write_text(
            f'[basic]\nhost = "127.0.0.1"\nport = {self.port}\nmirrors-path = ["{self.mirrors}"]\n'
            f'repos-path = "{self.work / "cache"}"\nmetadata-cache-ttl = 0\n'
            "[accessibility]\noffline = true\n")
        self.log = open(self.work / "olah.out", "wb")
        self.proc = subprocess.Popen([str(OLAH_CLI), "-c", str(cfg), "--log-path",
                                      str(self.work / "logs")], stdout=self.log,
                                     stderr=subprocess.STDOUT, cwd=self.work)
        try:
            _wait_port(self.port, self.proc)
        except RuntimeError:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self.log.close()


class _Server(ThreadingHTTPServer):
    daemon_threads = True


class _Threaded:
    """A ThreadingHTTPServer on 127.0.0.1:<free port> in a thread; a context manager."""

    handler: type[BaseHTTPRequestHandler]

    def __enter__(self) -> Any:
        self.httpd = _Server(("127.0.0.1", 0), self.handler)
        self.httpd.owner = self  # type: ignore[attr-defined]
        self.port = self.httpd.server_address[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(10)


_ROUTE = re.compile(r"^/api/(models|datasets)/([^/]+/[^/]+)/(refs|tree|revision|preupload|"
                    r"commit|branch|tag)(?:/(.*))?$")


class _StandInHandler(BaseHTTPRequestHandler):
    def log_message(self, *args: Any) -> None:
        return

    @property
    def hub(self) -> HubStandIn:
        return self.server.owner  # type: ignore[attr-defined]

    def _reply(self, status: int, body: Any, headers: dict | None = None) -> None:
        data = json.dumps(body).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        self.wfile.write(data)

    def _body(self) -> bytes:
        n = int(self.headers.get("Content-Length") or 0)
        return self.rfile.read(n) if n else b""

    def _handle(self, method: str) -> None:
        self.hub.requests.append((method, self.path))
        auth = self.headers.get("Authorization", "")
        self.hub.auth_headers.append(auth)
        path, _, query = self.path.partition("?")
        body = self._body() if method in ("POST", "PUT") else b""
        write = method != "GET" and path != "/api/validate-yaml"
        if write and auth != f"Bearer {self.hub.token}":
            return self._reply(401, {"error": "Invalid credentials in Authorization header"})
        try:
            status, out, hdrs = self.hub.dispatch(method, path, query, body)
        except KeyError as e:
            status, out, hdrs = 404, {"error": f"not found: {e}"}, {"X-Error-Code":
                                                                    "RevisionNotFound"}
        self._reply(status, out, hdrs)

    def do_GET(self) -> None:  # noqa: N802
        self._handle("GET")

    def do_POST(self) -> None:  # noqa: N802
        self._handle("POST")

    def do_DELETE(self) -> None:  # noqa: N802
        self._handle("DELETE")


class HubStandIn(_Threaded):
    """A local stand-in for the Hub's write API over git repos in `mirrors` (see module)."""

    handler = _StandInHandler

    def __init__(self, mirrors: Path, token: str) -> None:
        self.mirrors, self.token = Path(mirrors), token
        self.requests: list[tuple[str, str]] = []
        self.auth_headers: list[str] = []
        self.commits: list[dict[str, Any]] = []
        self.created: list[dict[str, Any]] = []
        self.lock = threading.Lock()

    def repo(self, kind: str, repo_id: str) -> Path:
        return self.mirrors / kind / repo_id

    def dispatch(self, method: str, path: str, query: str, body: bytes) -> tuple:
        if path == "/api/validate-yaml":
            return 200, {"errors": [], "warnings": []}, None
        if path == "/api/repos/create" and method == "POST":
            return self._create(json.loads(body))
        m = _ROUTE.match(path)
        if not m:
            return 404, {"error": f"stand-in has no route {method} {path}"}, None
        kind, repo_id, what, rest = m.group(1), m.group(2), m.group(3), m.group(4) or ""
        repo = self.repo(kind, repo_id)
        if not repo.exists():
            return 404, {"error": "Repository not found"}, {"X-Error-Code": "RepoNotFound"}
        with self.lock:
            return getattr(self, f"_{what}")(method, repo, rest, query, body)

    def _create(self, req: dict) -> tuple:
        kind = (req.get("type") or "model") + "s"
        repo_id = f"{req['organization']}/{req['name']}"
        repo = self.repo(kind, repo_id)
        if repo.exists():
            return 409, {"error": "You already created this repo", "url": repo_id}, None
        repo.mkdir(parents=True)
        git(repo, "init", "-q", "-b", "main")
        blob = git(repo, "hash-object", "-w", "--stdin", stdin=b"*.parquet binary\n")
        self._write_commit(repo, "main", {".gitattributes": blob}, "initial commit", None)
        self.created.append(req)
        return 200, {"url": f"{self.url}/{kind}/{repo_id}"}, None

    def _files(self, repo: Path, rev: str) -> dict[str, tuple[str, int]]:
        out = git(repo, "ls-tree", "-r", "-l", "--full-tree", rev)
        files = {}
        for line in filter(None, out.splitlines()):
            meta, name = line.split("\t", 1)
            _, _, oid, size = meta.split()
            files[name] = (oid, int(size))
        return files

    def _sha(self, repo: Path, rev: str) -> str:
        try:
            return git(repo, "rev-parse", "--verify", f"{rev}^{{commit}}")
        except subprocess.CalledProcessError:
            raise KeyError(rev) from None

    def _write_commit(self, repo: Path, branch: str, files: dict[str, str], msg: str,
                      parent: str | None) -> str:
        index = repo / ".git" / "standin-index"
        index.unlink(missing_ok=True)
        env = {"GIT_INDEX_FILE": str(index)}
        for name, oid in sorted(files.items()):
            git(repo, "update-index", "--add", "--cacheinfo", f"100644,{oid},{name}", env=env)
        tree = git(repo, "write-tree", env=env)
        index.unlink(missing_ok=True)
        sha = git(repo, "commit-tree", tree, "-m", msg, *(["-p", parent] if parent else []))
        git(repo, "update-ref", f"refs/heads/{branch}", sha)
        return sha

    def _refs(self, method, repo, rest, query, body) -> tuple:
        out: dict[str, list] = {"branches": [], "tags": [], "converts": []}
        lines = git(repo, "for-each-ref", "--format=%(refname) %(objectname)")
        for line in filter(None, lines.splitlines()):
            ref, sha = line.split()
            for prefix, group in (("refs/heads/", "branches"), ("refs/tags/", "tags")):
                if ref.startswith(prefix):
                    out[group].append({"name": ref[len(prefix):], "ref": ref,
                                       "targetCommit": sha})
        return 200, out, None

    def _tree(self, method, repo, rest, query, body) -> tuple:
        rev = rest.split("/", 1)[0]
        sha = self._sha(repo, rev)
        items = [{"type": "file", "oid": oid, "size": size, "path": name}
                 for name, (oid, size) in sorted(self._files(repo, sha).items())]
        return 200, items, None

    def _revision(self, method, repo, rest, query, body) -> tuple:
        sha = self._sha(repo, rest)
        siblings = [{"rfilename": n} for n in sorted(self._files(repo, sha))]
        return 200, {"id": repo.parent.name + "/" + repo.name, "sha": sha,
                     "siblings": siblings, "private": False}, None

    def _preupload(self, method, repo, rest, query, body) -> tuple:
        try:
            current = self._files(repo, self._sha(repo, rest))
        except KeyError:
            current = {}
        files = [{"path": f["path"], "uploadMode": "regular", "shouldIgnore": False,
                  "oid": current.get(f["path"], (None,))[0]}
                 for f in json.loads(body)["files"]]
        return 200, {"files": files}, None

    def _commit(self, method, repo, rest, query, body) -> tuple:
        branch = rest
        parent = self._sha(repo, branch)
        files = {k: v[0] for k, v in self._files(repo, parent).items()}
        header, added, deleted = {}, [], []
        for line in filter(None, body.split(b"\n")):
            item = json.loads(line)
            key, value = item["key"], item["value"]
            if key == "header":
                header = value
            elif key == "file":
                data = base64.b64decode(value["content"])
                files[value["path"]] = git(repo, "hash-object", "-w", "--stdin", stdin=data)
                added.append(value["path"])
            elif key == "deletedFile":
                files.pop(value["path"], None)
                deleted.append(value["path"])
            elif key == "deletedFolder":
                pre = value["path"].rstrip("/") + "/"
                for k in [k for k in files if k.startswith(pre)]:
                    files.pop(k)
                deleted.append(value["path"])
            else:
                return 400, {"error": f"stand-in does not accept {key!r} (no LFS)"}, None
        sha = self._write_commit(repo, branch, files, header.get("summary", "commit"), parent)
        self.commits.append({"repo": repo, "branch": branch, "sha": sha, "added": added,
                             "deleted": deleted, "summary": header.get("summary")})
        where = f"{repo.parent.parent.name}/{repo.parent.name}/{repo.name}"
        return 200, {"commitUrl": f"{self.url}/{where}/commit/{sha}", "commitOid": sha,
                     "pullRequestUrl": None}, None

    def _branch(self, method, repo, rest, query, body) -> tuple:
        try:
            self._sha(repo, f"refs/heads/{rest}")
            return 409, {"error": "Reference already exists"}, None
        except KeyError:
            git(repo, "update-ref", f"refs/heads/{rest}", self._sha(repo, "main"))
            return 200, {}, None

    def _tag(self, method, repo, rest, query, body) -> tuple:
        if method == "DELETE":
            self._sha(repo, f"refs/tags/{rest}")
            git(repo, "update-ref", "-d", f"refs/tags/{rest}")
            return 200, {}, None
        tag = json.loads(body)["tag"]
        try:
            self._sha(repo, f"refs/tags/{tag}")
            return 409, {"error": f"Tag {tag} already exists"}, None
        except KeyError:
            git(repo, "update-ref", f"refs/tags/{tag}", self._sha(repo, rest))
            return 200, {}, None


class _ProxyHandler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def log_message(self, *args: Any) -> None:
        return

    def _forward(self, method: str) -> None:
        proxy: FlakyProxy = self.server.owner  # type: ignore[attr-defined]
        rng = self.headers.get("Range")
        proxy.seen.append((method, self.path, rng))
        conn = http.client.HTTPConnection("127.0.0.1", proxy.upstream_port, timeout=30)
        headers = {k: v for k, v in self.headers.items() if k.lower() not in ("host", "range")}
        conn.request(method, self.path, headers=headers)
        resp = conn.getresponse()
        body = resp.read()
        status, extra = resp.status, {}
        m = re.fullmatch(r"bytes=(\d+)-", rng or "")
        if method == "GET" and m and resp.status == 200:  # olah ignores Range; a CDN would not
            first = int(m.group(1))
            status, body = 206, body[first:]
            extra["Content-Range"] = f"bytes {first}-{first + len(body) - 1}/{first + len(body)}"
        self.send_response(status)
        for k, v in resp.getheaders():
            if k.lower() not in ("transfer-encoding", "connection", "content-length"):
                self.send_header(k, v)
        for k, v in extra.items():
            self.send_header(k, v)
        length = resp.getheader("Content-Length") if method == "HEAD" else None
        self.send_header("Content-Length", length or str(len(body)))
        self.end_headers()
        if proxy.broken and method == "GET" and self.path.split("?")[0].endswith(proxy.target):
            if not proxy.cut_done:  # the first try gets a few bytes, every retry none
                self.wfile.write(body[: proxy.cut_after])
                self.wfile.flush()
                proxy.cut_done = True
            self.close_connection = True
            self.connection.shutdown(socket.SHUT_RDWR)
            return
        self.wfile.write(body)

    def do_GET(self) -> None:  # noqa: N802
        self._forward("GET")

    def do_HEAD(self) -> None:  # noqa: N802
        self._forward("HEAD")


class FlakyProxy(_Threaded):
    """Forwards to 127.0.0.1:`upstream_port`, answering ``Range: bytes=N-`` itself (olah
    ignores it); while `broken`, the first GET of a path ending in `target` gets its headers
    and `cut_after` bytes, every later one none, then the connection drops."""

    handler = _ProxyHandler

    def __init__(self, upstream_port: int, target: str, cut_after: int = 4096) -> None:
        self.upstream_port, self.target, self.cut_after = upstream_port, target, cut_after
        self.broken = True
        self.cut_done = False
        self.seen: list[tuple[str, str, str | None]] = []


if __name__ == "__main__":
    with OlahServer(Path(sys.argv[1]).resolve(), Path(sys.argv[1]).resolve() / ".olah") as s:
        print(f"olah serving {sys.argv[1]} at {s.url} (HF_ENDPOINT={s.url}); ^C to stop")
        try:
            s.proc.wait()  # type: ignore[union-attr]
        except KeyboardInterrupt:
            pass
