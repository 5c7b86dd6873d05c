"""A small in-memory Hugging Face Hub on 127.0.0.1 for end-to-end tests of push and download.

It speaks the subset of the Hub's HTTP API that ``LeRobotDataset.push_to_hub`` and
``LeRobotDataset(repo_id, root=...)`` use through huggingface_hub 1.x (with
``HF_HUB_DISABLE_XET=1``): create repo, repo info, preupload (every file "regular": contents
go base64 inside the commit), commit (ndjson), branches, tags, refs, tree listing, resolve
(HEAD/GET), and the card validation call (which the client sends to huggingface.co; tests
route it here). Tokens map to user names; writing needs a token of the namespace's user.
Errors carry the Hub's ``X-Error-Code`` headers so the client raises its usual exceptions.
"""

from __future__ import annotations

import base64
import hashlib
import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, unquote, urlsplit

__all__ = ["LocalHub"]


def _git_blob_sha(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


class _Repo:
    def __init__(self, private: bool):
        self.private = private
        self.commits: dict[str, dict] = {}
        root = self._new_commit(None, {}, "initial commit")
        self.branches = {"main": root}
        self.tags: dict[str, str] = {}

    def _new_commit(self, parent: str | None, files: dict[str, bytes], message: str) -> str:
        sha = hashlib.sha1(f"{parent}{message}{time.time_ns()}{sorted(files)}".encode()).hexdigest()
        self.commits[sha] = {"parent": parent, "files": files}
        return sha

    def resolve(self, rev: str) -> str | None:
        if rev in self.branches:
            return self.branches[rev]
        if rev in self.tags:
            return self.tags[rev]
        if rev in self.commits:
            return rev
        return None


class LocalHub:
    """``with LocalHub(tokens={"tok": "alice"}) as hub: hub.url`` -> ``http://127.0.0.1:PORT``."""

    def __init__(self, tokens: dict[str, str]):
        self.tokens = dict(tokens)
        self.repos: dict[str, _Repo] = {}
        self.requests: list[tuple[str, str]] = []
        self.lock = threading.Lock()
        hub = self

        class Handler(_Handler):
            pass

        Handler.hub = hub
        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self.port = self._server.server_address[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self._thread = threading.Thread(target=self._server.serve_forever, name="local-hub", daemon=True)

    def __enter__(self) -> LocalHub:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=5)

    def files(self, repo_id: str, rev: str = "main") -> dict[str, bytes]:
        repo = self.repos[repo_id]
        return dict(repo.commits[repo.resolve(rev)]["files"])


class _Handler(BaseHTTPRequestHandler):
    hub: LocalHub
    protocol_version = "HTTP/1.1"

    def log_message(self, fmt, *args) -> None:  # keep test output clean
        pass

    # -- plumbing ------------------------------------------------------------------------
    def _body(self) -> bytes:
        n = int(self.headers.get("Content-Length") or 0)
        return self.rfile.read(n) if n else b""

    def _send(self, status: int, body: bytes | dict | list | str = b"", headers: dict | None = None,
              head_only: bool = False) -> None:
        if isinstance(body, (dict, list)):
            body = json.dumps(body).encode()
            ctype = "application/json"
        elif isinstance(body, str):
            body = body.encode()
            ctype = "text/plain"
        else:
            ctype = "application/octet-stream"
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if not head_only:
            self.wfile.write(body)

    def _error(self, status: int, message: str, code: str | None = None, head_only: bool = False) -> None:
        headers = {"X-Error-Message": message}
        if code:
            headers["X-Error-Code"] = code
        self._send(status, {"error": message}, headers, head_only=head_only)

    def _user(self) -> str | None:
        """The token's user; '' for no token; None for an unknown token."""
        auth = self.headers.get("Authorization", "")
        if not auth.startswith("Bearer "):
            return ""
        return self.hub.tokens.get(auth[len("Bearer "):])

    def _repo(self, repo_id: str, write: bool, head_only: bool = False) -> _Repo | None:
        user = self._user()
        if user is None:
            self._error(401, "Invalid credentials in Authorization header", head_only=head_only)
            return None
        repo = self.hub.repos.get(repo_id)
        if repo is None or (repo.private and user != repo_id.split("/")[0]):
            self._error(404, f"Repository {repo_id} not found", "RepoNotFound", head_only=head_only)
            return None
        if write and user != repo_id.split("/")[0]:
            self._error(403, f"You don't have the rights to write to {repo_id}", head_only=head_only)
            return None
        return repo

    # -- dispatch ------------------------------------------------------------------------
    def do_HEAD(self) -> None:
        self._dispatch("HEAD")

    def do_GET(self) -> None:
        self._dispatch("GET")

    def do_POST(self) -> None:
        self._dispatch("POST")

    def do_DELETE(self) -> None:
        self._dispatch("DELETE")

    def _dispatch(self, method: str) -> None:
        url = urlsplit(self.path)
        parts = [unquote(p) for p in url.path.split("/") if p]
        query = parse_qs(url.query)
        self.hub.requests.append((method, url.path))
        with self.hub.lock:
            try:
                self._route(method, parts, query)
            except Exception as exc:  # a bug in the test server: make it visible to the client
                self._error(500, f"local hub: {type(exc).__name__}: {exc}")

    def _route(self, method: str, p: list[str], query: dict) -> None:
        if method == "POST" and p == ["api", "validate-yaml"]:
            self._body()
            return self._send(200, {"errors": [], "warnings": []})
        if method == "GET" and p == ["api", "whoami-v2"]:
            user = self._user()
            if not user:
                return self._error(401, "Invalid credentials in Authorization header")
            return self._send(200, {"type": "user", "name": user, "auth": {"accessToken": {"role": "write"}}})
        if method == "POST" and p == ["api", "repos", "create"]:
            return self._create_repo()
        if len(p) >= 4 and p[0] == "api" and p[1] == "datasets":
            repo_id, rest = f"{p[2]}/{p[3]}", p[4:]
            return self._api(method, repo_id, rest, query)
        if len(p) >= 6 and p[0] == "datasets" and p[3] == "resolve":
            return self._resolve(method, f"{p[1]}/{p[2]}", p[4], "/".join(p[5:]))
        self._body()
        self._error(404, f"local hub: no route for {method} {self.path}")

    # -- endpoints -----------------------------------------------------------------------
    def _create_repo(self) -> None:
        body = json.loads(self._body() or b"{}")
        user = self._user()
        if user is None or user == "":
            return self._error(401, "Invalid credentials in Authorization header")
        namespace = body.get("organization") or user
        if namespace != user:
            return self._error(403, f"You don't have the rights to create a repo under {namespace}")
        if body.get("type") != "dataset":
            return self._error(400, "local hub: only dataset repos")
        repo_id = f"{namespace}/{body['name']}"
        if repo_id in self.hub.repos:
            return self._error(409, "You already created this dataset repo")
        self.hub.repos[repo_id] = _Repo(private=body.get("visibility") == "private" or bool(body.get("private")))
        self._send(200, {"url": f"{self.hub.url}/datasets/{repo_id}", "name": repo_id})

    def _api(self, method: str, repo_id: str, rest: list[str], query: dict) -> None:
        body = self._body()
        write = method in ("POST", "DELETE")
        repo = self._repo(repo_id, write)
        if repo is None:
            return
        if method == "GET" and (not rest or rest[0] == "revision"):
            rev = rest[1] if len(rest) > 1 else "main"
            sha = repo.resolve(rev)
            if sha is None:
                return self._error(404, f"Invalid rev id: {rev}", "RevisionNotFound")
            files = repo.commits[sha]["files"]
            return self._send(200, {"id": repo_id, "sha": sha, "private": repo.private, "tags": [],
                                    "siblings": [{"rfilename": f} for f in sorted(files)]})
        if method == "GET" and rest == ["refs"]:
            return self._send(200, {
                "branches": [{"name": b, "ref": f"refs/heads/{b}", "targetCommit": s} for b, s in repo.branches.items()],
                "tags": [{"name": t, "ref": f"refs/tags/{t}", "targetCommit": s} for t, s in repo.tags.items()],
                "converts": []})
        if method == "GET" and rest and rest[0] == "tree":
            sha = repo.resolve(rest[1]) if len(rest) > 1 else None
            if sha is None:
                return self._error(404, "Invalid rev id", "RevisionNotFound")
            prefix = "/".join(rest[2:])
            files = repo.commits[sha]["files"]
            entries = [{"type": "file", "path": f, "size": len(d), "oid": _git_blob_sha(d)}
                       for f, d in sorted(files.items()) if not prefix or f.startswith(prefix + "/")]
            return self._send(200, entries)
        if method == "POST" and len(rest) == 2 and rest[0] == "preupload":
            if repo.resolve(rest[1]) is None:
                return self._error(404, f"Invalid rev id: {rest[1]}", "RevisionNotFound")
            files = json.loads(body)["files"]
            return self._send(200, {"files": [{"path": f["path"], "uploadMode": "regular", "shouldIgnore": False}
                                              for f in files]})
        if method == "POST" and len(rest) == 2 and rest[0] == "commit":
            return self._commit(repo_id, repo, rest[1], body)
        if method == "POST" and len(rest) == 2 and rest[0] == "branch":
            start = json.loads(body or b"{}").get("startingPoint", "main")
            if rest[1] in repo.branches:
                return self._error(409, f"Reference already exists: refs/heads/{rest[1]}")
            sha = repo.resolve(start)
            if sha is None:
                return self._error(404, f"Invalid rev id: {start}", "RevisionNotFound")
            repo.branches[rest[1]] = sha
            return self._send(200, {})
        if method == "POST" and len(rest) == 2 and rest[0] == "tag":
            tag = json.loads(body)["tag"]
            sha = repo.resolve(rest[1])
            if sha is None:
                return self._error(404, f"Invalid rev id: {rest[1]}", "RevisionNotFound")
            if tag in repo.tags:
                return self._error(409, f"Tag {tag} already exists")
            repo.tags[tag] = sha
            return self._send(200, {})
        if method == "DELETE" and len(rest) == 2 and rest[0] == "tag":
            if repo.tags.pop(rest[1], None) is None:
                return self._error(404, f"Invalid rev id: {rest[1]}", "RevisionNotFound")
            return self._send(200, {})
        self._error(404, f"local hub: no route for {method} {self.path}")

    def _commit(self, repo_id: str, repo: _Repo, rev: str, body: bytes) -> None:
        if rev not in repo.branches:
            return self._error(404, f"Invalid rev id: {rev}", "RevisionNotFound")
        files = dict(repo.commits[repo.branches[rev]]["files"])
        summary = ""
        for line in body.splitlines():
            item = json.loads(line)
            key, value = item["key"], item["value"]
            if key == "header":
                summary = value.get("summary", "")
            elif key == "file":
                files[value["path"]] = base64.b64decode(value["content"])
            elif key == "deletedFile":
                files.pop(value["path"], None)
            elif key == "deletedFolder":
                files = {f: d for f, d in files.items() if not f.startswith(value["path"].rstrip("/") + "/")}
            else:
                return self._error(400, f"local hub: unsupported commit operation {key!r}")
        sha = repo._new_commit(repo.branches[rev], files, summary)
        repo.branches[rev] = sha
        self._send(200, {"commitUrl": f"{self.hub.url}/datasets/{repo_id}/commit/{sha}", "commitOid": sha,
                         "pullRequestUrl": None})

    def _resolve(self, method: str, repo_id: str, rev: str, path: str) -> None:
        head = method == "HEAD"
        repo = self._repo(repo_id, write=False, head_only=head)
        if repo is None:
            return
        sha = repo.resolve(rev)
        if sha is None:
            return self._error(404, f"Invalid rev id: {rev}", "RevisionNotFound", head_only=head)
        files = repo.commits[sha]["files"]
        if path not in files:
            return self._error(404, f"Entry not found: {path}", "EntryNotFound", head_only=head)
        data = files[path]
        self._send(200, data, {"X-Repo-Commit": sha, "ETag": f'"{_git_blob_sha(data)}"'}, head_only=head)
