"""A loopback stand-in for the Hugging Face Hub, just big enough for `huggingface_hub`'s real client.

Tests point ``HF_ENDPOINT`` at it (the ``loopback_hub`` fixture, hub_fixture.py) so that
push and pull go through exactly the client code users run, without any network. It speaks the parts of
the Hub HTTP API that huggingface_hub 1.33 uses for:

- ``HfApi.create_repo`` (``POST /api/repos/create``), ``create_branch``, ``create_tag`` / ``delete_tag``,
  ``list_repo_refs``;
- ``upload_folder`` / ``create_commit``: the README metadata check (``POST /api/validate-yaml``), the
  preupload check that decides "regular" versus "lfs" per file (``POST /api/{type}s/{id}/preupload/{rev}``),
  the classic Git LFS batch API (``POST /{id}.git/info/lfs/objects/batch``, then ``PUT`` the bytes and
  ``POST`` a verify) and the NDJSON commit (``POST /api/{type}s/{id}/commit/{rev}``);
- ``model_info`` / ``dataset_info`` / ``repo_info`` (with and without ``/revision/{rev}``), ``list_repo_tree``
  and ``list_repo_files``;
- ``hf_hub_download`` and ``snapshot_download`` (``HEAD``/``GET /{id}/resolve/{rev}/{path}`` with the
  ``X-Repo-Commit``, ``ETag`` / ``X-Linked-Etag`` and size headers the client relies on, and byte ranges).

Large files: with ``hf_xet`` installed, huggingface_hub 1.33 uploads LFS files through Xet storage, a
protocol this server does not speak. ``HF_HUB_DISABLE_XET=1`` (the documented switch, read into
``huggingface_hub.constants.HF_HUB_DISABLE_XET``) sends the client down the classic LFS batch path, which is
what the fixture sets. Downloads never use Xet here because responses carry no ``X-Xet-Hash`` header.

Access rules follow the real Hub closely enough for the error paths: a token maps to a user and a role
("write" or "read"); reading a private or missing repo without a token answers 401 (``X-Error-Code:
RepoNotFound``), with a token 404; writing without a token answers 401 and with a read token or into
someone else's namespace 403. Everything lives in memory (hub_state.py) and the server binds 127.0.0.1 on a free port.
"""

from __future__ import annotations

import base64
import fnmatch
import hashlib
import json
import re
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, unquote, urlsplit

import yaml
from hub_state import (
    DEFAULT_GITATTRIBUTES,
    LFS_SIZE_THRESHOLD,
    ApiError,
    Commit,
    HubState,
    Repo,
    lfs_patterns,
    lfs_pointer,
)

MAX_BODY_BYTES = 512 * 1024 * 1024  # refuse anything larger: a test has gone wrong
SOCKET_TIMEOUT_S = 30  # a stuck client cannot hold a handler thread forever

_REPO = r"(?P<repo>[^/]+/[^/]+)"
_API_REPO = re.compile(rf"^/api/(?P<kind>models|datasets)/{_REPO}(?P<rest>/.*)?$")
_LFS_BATCH = re.compile(rf"^/(?P<prefix>datasets/)?{_REPO}\.git/info/lfs/objects/batch$")
_RESOLVE = re.compile(rf"^/(?P<prefix>datasets/)?{_REPO}/resolve/(?P<rev>[^/]+)/(?P<path>.+)$")


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"  # keep-alive, as httpx expects; every answer carries Content-Length
    timeout = SOCKET_TIMEOUT_S
    server: "_Server"

    # --- plumbing ------------------------------------------------------------------------------------
    def log_message(self, format, *args):  # noqa: A002 - silence the default stderr log
        pass

    @property
    def state(self) -> HubState:
        return self.server.state

    @property
    def base_url(self) -> str:
        host, port = self.server.server_address[:2]
        return f"http://{host}:{port}"

    def _read_body(self) -> bytes:
        if self.headers.get("Transfer-Encoding", "").lower() == "chunked":
            chunks, total = [], 0
            while True:
                size = int(self.rfile.readline().split(b";")[0].strip() or b"0", 16)
                if size == 0:
                    while self.rfile.readline() not in (b"\r\n", b"\n", b""):
                        pass  # trailers
                    return b"".join(chunks)
                total += size
                if total > MAX_BODY_BYTES:
                    raise ApiError(413, "Request body too large")
                chunks.append(self.rfile.read(size))
                self.rfile.readline()
        length = int(self.headers.get("Content-Length") or 0)
        if length > MAX_BODY_BYTES:
            raise ApiError(413, "Request body too large")
        return self.rfile.read(length) if length else b""

    def _body(self) -> bytes:
        return self._request_body

    def _json_body(self):
        try:
            return json.loads(self._body() or b"{}")
        except json.JSONDecodeError as exc:
            raise ApiError(400, f"Malformed JSON body: {exc}") from exc

    def _send(self, status: int, body: bytes = b"", content_type: str = "application/json",
              headers: dict | None = None, head_only: bool = False, length: int | None = None):
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body) if length is None else length))
        for key, value in (headers or {}).items():
            self.send_header(key, value)
        self.end_headers()
        if not head_only and body:
            self.wfile.write(body)
        with self.state.lock:
            self.state.requests.append((self.command, self.path, status))

    def _send_json(self, payload, status: int = 200, headers: dict | None = None):
        self._send(status, json.dumps(payload).encode(), headers=headers)

    def _dispatch(self, method: str):
        try:
            # Read the whole body before anything can fail: an error answered with the body still unread would
            # leave it in the keep-alive connection, to be parsed as the next request.
            self._request_body = b""
            try:
                self._request_body = self._read_body()
            except ApiError:
                self.close_connection = True  # the rest of an oversized body is never read
                raise
            user, role = self.state.user_for(self.headers.get("Authorization"))
            with self.state.lock:
                handled = self._route(method, user, role)
            if not handled:
                raise ApiError(404, f"No route for {method} {urlsplit(self.path).path}")
        except ApiError as err:
            headers = {"X-Error-Message": err.message, **err.headers}
            if err.error_code:
                headers["X-Error-Code"] = err.error_code
            self._send_json({"error": err.message}, status=err.status, headers=headers)

    def do_GET(self):  # noqa: N802 - http.server's naming
        self._dispatch("GET")

    def do_HEAD(self):  # noqa: N802
        self._dispatch("HEAD")

    def do_POST(self):  # noqa: N802
        self._dispatch("POST")

    def do_PUT(self):  # noqa: N802
        self._dispatch("PUT")

    def do_DELETE(self):  # noqa: N802
        self._dispatch("DELETE")

    # --- routing -------------------------------------------------------------------------------------
    def _route(self, method: str, user: str | None, role: str | None) -> bool:
        url = urlsplit(self.path)
        path, query = url.path, parse_qs(url.query)
        if method == "POST" and path == "/api/repos/create":
            return self._create_repo(user, role)
        if method == "POST" and path == "/api/validate-yaml":
            return self._validate_yaml()
        if method == "GET" and path == "/api/whoami-v2":
            if user is None:
                raise ApiError(401, "Invalid credentials in Authorization header")
            self._send_json({"type": "user", "name": user, "auth": {"accessToken": {"role": role}}})
            return True
        if method == "PUT" and path.startswith("/_lfs/upload/"):
            return self._lfs_upload(path.removeprefix("/_lfs/upload/"))
        if method == "POST" and path == "/_lfs/verify":
            return self._lfs_verify()
        if match := _LFS_BATCH.match(path):
            repo_type = "dataset" if match["prefix"] else "model"
            return method == "POST" and self._lfs_batch(repo_type, match["repo"], user, role)
        if match := _RESOLVE.match(path):
            repo_type = "dataset" if match["prefix"] else "model"
            return method in ("GET", "HEAD") and self._resolve(
                repo_type, match["repo"], unquote(match["rev"]), unquote(match["path"]), user, method == "HEAD")
        if match := _API_REPO.match(path):
            repo_type = match["kind"].removesuffix("s")
            parts = [unquote(p) for p in (match["rest"] or "").split("/")[1:]]
            return self._repo_api(method, repo_type, match["repo"], parts, query, user, role)
        return False

    def _repo_api(self, method, repo_type, repo_id, parts, query, user, role) -> bool:
        head, args = (parts[0] if parts else ""), parts[1:]
        if method == "GET" and head == "":
            return self._repo_info(repo_type, repo_id, "main", user)
        if method == "GET" and head == "revision" and args:
            return self._repo_info(repo_type, repo_id, args[0], user)
        if method == "GET" and head == "tree" and args:
            recursive = query.get("recursive", ["false"])[0].lower() in ("1", "true")
            return self._tree(repo_type, repo_id, args[0], "/".join(args[1:]), recursive, user)
        if method == "GET" and head == "refs":
            return self._refs(repo_type, repo_id, user)
        if method == "POST" and head == "preupload" and args:
            return self._preupload(repo_type, repo_id, args[0], user, role)
        if method == "POST" and head == "commit" and args:
            return self._commit(repo_type, repo_id, args[0], user, role)
        if head in ("branch", "tag") and args:
            return self._ref_change(method, head, repo_type, repo_id, args[0], user, role)
        return False

    # --- repos ---------------------------------------------------------------------------------------
    def _create_repo(self, user, role) -> bool:
        payload = self._json_body()
        if user is None:
            raise ApiError(401, "You must be authenticated to create a repository")
        namespace = payload.get("organization") or user
        repo_id = f"{namespace}/{payload.get('name')}"
        repo_type = payload.get("type") or "model"
        if repo_type not in ("model", "dataset"):
            raise ApiError(400, f"This test Hub stores model and dataset repos, not {repo_type!r}")
        if role != "write" or namespace != user:
            raise ApiError(403, f"You don't have the rights to create a {repo_type} under the namespace {namespace}")
        url = f"{self.base_url}/{'datasets/' if repo_type == 'dataset' else ''}{repo_id}"
        if (repo_type, repo_id) in self.state.repos:
            raise ApiError(409, "You already created this repo", headers={})
        repo = Repo(repo_type=repo_type, repo_id=repo_id, private=payload.get("visibility") == "private")
        attributes = self.state.store_file(".gitattributes", DEFAULT_GITATTRIBUTES.encode(), lfs=False)
        repo.branches["main"] = self.state.new_commit(repo, None, "initial commit", {".gitattributes": attributes}).oid
        self.state.repos[(repo_type, repo_id)] = repo
        self._send_json({"url": url, "name": repo_id})
        return True

    def _validate_yaml(self) -> bool:
        content = self._json_body().get("content", "")
        match = re.match(r"^---\s*\n(.*?)\n---\s*\n", content, flags=re.DOTALL)
        errors = []
        if match:
            try:
                metadata = yaml.safe_load(match.group(1))
                if metadata is not None and not isinstance(metadata, dict):
                    errors.append({"message": "metadata must be a YAML mapping"})
            except yaml.YAMLError as exc:
                errors.append({"message": f"invalid YAML: {exc}"})
        self._send_json({"errors": errors, "warnings": []}, status=400 if errors else 200)
        return True

    def _commit_or_404(self, repo: Repo, revision: str) -> Commit:
        commit = repo.resolve(revision)
        if commit is None:
            raise ApiError(404, f"Invalid rev id: {revision}", "RevisionNotFound")
        return commit

    def _repo_info(self, repo_type, repo_id, revision, user) -> bool:
        repo = self.state.readable_repo(repo_type, repo_id, user)
        commit = self._commit_or_404(repo, revision)
        self._send_json({
            "id": repo_id, "author": repo.owner, "sha": commit.oid, "private": repo.private,
            "lastModified": commit.created_at, "createdAt": repo.commits[repo.branches["main"]].created_at,
            "disabled": False, "gated": False, "tags": [],
            "siblings": [{"rfilename": path} for path in sorted(commit.files)],
        })
        return True

    def _tree(self, repo_type, repo_id, revision, folder, recursive, user) -> bool:
        repo = self.state.readable_repo(repo_type, repo_id, user)
        commit = self._commit_or_404(repo, revision)
        prefix = f"{folder.strip('/')}/" if folder.strip("/") else ""
        entries, folders = [], {}
        for path, stored in sorted(commit.files.items()):
            if not path.startswith(prefix):
                continue
            relative = path[len(prefix):]
            parents = relative.split("/")[:-1]
            for depth in range(1, len(parents) + 1):  # every folder on the way down
                folder_path = prefix + "/".join(parents[:depth])
                folders.setdefault(folder_path, []).append(stored.git_oid)
            if recursive or not parents:
                entry = {"type": "file", "oid": stored.git_oid, "size": stored.size, "path": path}
                if stored.lfs:
                    entry["lfs"] = {"oid": stored.sha256, "size": stored.size,
                                    "pointerSize": len(lfs_pointer(stored.sha256, stored.size))}
                entries.append(entry)
        if prefix and not entries and not folders:
            raise ApiError(404, f"{folder} does not exist on {revision}", "EntryNotFound")
        for folder_path, child_oids in folders.items():
            if recursive or "/" not in folder_path[len(prefix):]:
                # a stand-in for git's tree id: stable for the same content, which is all clients use it for
                tree_oid = hashlib.sha1("".join(sorted(child_oids)).encode()).hexdigest()
                entries.append({"type": "directory", "oid": tree_oid, "size": 0, "path": folder_path})
        self._send_json(sorted(entries, key=lambda e: e["path"]))
        return True

    def _refs(self, repo_type, repo_id, user) -> bool:
        repo = self.state.readable_repo(repo_type, repo_id, user)

        def refs(kind, mapping):
            return [{"name": n, "ref": f"refs/{kind}/{n}", "targetCommit": oid} for n, oid in sorted(mapping.items())]

        self._send_json({"branches": refs("heads", repo.branches), "tags": refs("tags", repo.tags),
                         "converts": [], "pullRequests": []})
        return True

    def _ref_change(self, method, kind, repo_type, repo_id, name, user, role) -> bool:
        repo = self.state.writable_repo(repo_type, repo_id, user, role)
        mapping = repo.branches if kind == "branch" else repo.tags
        if method == "DELETE":
            if name not in mapping:
                raise ApiError(404, f"Invalid rev id: {name}", "RevisionNotFound")
            if kind == "branch" and name == "main":
                raise ApiError(403, "Cannot delete the default branch")
            del mapping[name]
            self._send_json({})
            return True
        if method != "POST":
            return False
        payload = self._json_body()
        if kind == "branch":  # POST /branch/{name} {"startingPoint": rev}
            start = self._commit_or_404(repo, payload.get("startingPoint") or "main")
            if name in repo.branches:
                raise ApiError(409, f"Reference refs/heads/{name} already exists")
            repo.branches[name] = start.oid
        else:  # POST /tag/{revision} {"tag": name}
            target = self._commit_or_404(repo, name)
            tag = payload.get("tag")
            if not tag:
                raise ApiError(400, "Missing tag name")
            if tag in repo.tags:
                raise ApiError(409, f"Reference refs/tags/{tag} already exists")
            repo.tags[tag] = target.oid
        self._send_json({})
        return True

    # --- upload --------------------------------------------------------------------------------------
    def _preupload(self, repo_type, repo_id, revision, user, role) -> bool:
        repo = self.state.writable_repo(repo_type, repo_id, user, role)
        commit = repo.resolve(revision)
        patterns = lfs_patterns(commit, self.state.blobs)
        answers = []
        for item in self._json_body().get("files", []):
            sample = base64.b64decode(item.get("sample", ""))
            lfs = (int(item.get("size", 0)) > LFS_SIZE_THRESHOLD or b"\0" in sample
                   or any(fnmatch.fnmatch(item["path"].split("/")[-1], p) for p in patterns))
            existing = commit.files.get(item["path"]) if commit else None
            answer = {"path": item["path"], "uploadMode": "lfs" if lfs else "regular", "shouldIgnore": False}
            if existing is not None:
                answer["oid"] = existing.sha256 if existing.lfs else existing.git_oid
            answers.append(answer)
        self._send_json({"files": answers, "commitOid": commit.oid if commit else None})
        return True

    def _lfs_batch(self, repo_type, repo_id, user, role) -> bool:
        self.state.writable_repo(repo_type, repo_id, user, role)
        payload = self._json_body()
        if payload.get("operation") != "upload":
            raise ApiError(400, "This test Hub only answers LFS upload batches")
        objects = []
        for obj in payload.get("objects", []):
            oid, size = obj["oid"], int(obj["size"])
            answer = {"oid": oid, "size": size, "authenticated": True}
            if oid not in self.state.blobs:  # absent "actions" tells the client the object is already stored
                answer["actions"] = {
                    "upload": {"href": f"{self.base_url}/_lfs/upload/{oid}?size={size}", "header": {}},
                    "verify": {"href": f"{self.base_url}/_lfs/verify", "header": {}},
                }
            objects.append(answer)
        self._send_json({"transfer": "basic", "objects": objects, "hash_algo": "sha256"})
        return True

    def _lfs_upload(self, oid: str) -> bool:
        # Like a presigned storage URL: the client sends no Authorization here; the oid is the capability.
        content = self._body()
        if hashlib.sha256(content).hexdigest() != oid:
            raise ApiError(400, f"Uploaded bytes do not hash to {oid}")
        self.state.blobs[oid] = content
        self._send(200, b"", headers={"ETag": f'"{oid}"'})
        return True

    def _lfs_verify(self) -> bool:
        payload = self._json_body()
        content = self.state.blobs.get(payload.get("oid", ""))
        if content is None or len(content) != int(payload.get("size", -1)):
            raise ApiError(404, f"LFS object {payload.get('oid')} was not uploaded")
        self._send_json({})
        return True

    def _commit(self, repo_type, repo_id, revision, user, role) -> bool:
        repo = self.state.writable_repo(repo_type, repo_id, user, role)
        if revision not in repo.branches:
            raise ApiError(404, f"Invalid rev id: {revision} is not a branch", "RevisionNotFound")
        parent = repo.commits[repo.branches[revision]]
        lines = [json.loads(line) for line in self._body().splitlines() if line.strip()]
        if not lines or lines[0].get("key") != "header":
            raise ApiError(400, "A commit starts with a header line")
        header = lines[0]["value"]
        if header.get("parentCommit") and not parent.oid.startswith(header["parentCommit"]):
            raise ApiError(412, "A commit has happened since the parent commit you gave")
        files = dict(parent.files)
        for line in lines[1:]:
            key, value = line.get("key"), line.get("value", {})
            path = value.get("path", "")
            if key == "file":
                content = base64.b64decode(value["content"]) if value.get("encoding") == "base64" else \
                    value["content"].encode()
                files[path] = self.state.store_file(path, content, lfs=False)
            elif key == "lfsFile":
                content = self.state.blobs.get(value["oid"])
                if content is None:
                    raise ApiError(422, f"LFS object {value['oid']} for {path} was never uploaded")
                files[path] = self.state.store_file(path, content, lfs=True)
            elif key == "deletedFile":
                if files.pop(path, None) is None:
                    raise ApiError(404, f"A file with this name doesn't exist: {path}", "EntryNotFound")
            elif key == "deletedFolder":
                prefix = path.rstrip("/") + "/"
                files = {p: f for p, f in files.items() if not p.startswith(prefix)}
            else:
                raise ApiError(400, f"This test Hub does not know commit operation {key!r}")
        commit = self.state.new_commit(repo, parent, header.get("summary", ""), files)
        repo.branches[revision] = commit.oid
        prefix = "datasets/" if repo_type == "dataset" else ""
        self._send_json({"success": True, "commitOid": commit.oid, "pullRequestUrl": None,
                         "commitUrl": f"{self.base_url}/{prefix}{repo_id}/commit/{commit.oid}"})
        return True

    # --- download ------------------------------------------------------------------------------------
    def _resolve(self, repo_type, repo_id, revision, path, user, head_only) -> bool:
        repo = self.state.readable_repo(repo_type, repo_id, user)
        commit = self._commit_or_404(repo, revision)
        stored = commit.files.get(path)
        if stored is None:
            raise ApiError(404, f"Entry not found: {path}", "EntryNotFound", headers={"X-Repo-Commit": commit.oid})
        content = self.state.blobs[stored.sha256]
        headers = {"X-Repo-Commit": commit.oid, "ETag": f'"{stored.etag}"', "Accept-Ranges": "bytes"}
        if stored.lfs:  # the Hub names LFS content by sha256 through these two headers
            headers["X-Linked-Etag"] = f'"{stored.sha256}"'
            headers["X-Linked-Size"] = str(stored.size)
        status, body = 200, content
        if range_header := self.headers.get("Range"):
            match = re.fullmatch(r"bytes=(\d+)-(\d*)", range_header.strip())
            if not match:
                raise ApiError(416, f"Unsupported range {range_header}")
            start = int(match[1])
            end = int(match[2]) if match[2] else len(content) - 1
            status, body = 206, content[start:end + 1]
            headers["Content-Range"] = f"bytes {start}-{start + len(body) - 1}/{len(content)}"
        self._send(status, body, content_type="application/octet-stream", headers=headers, head_only=head_only)
        return True


class _Server(ThreadingHTTPServer):
    daemon_threads = True  # handler threads never keep the test process alive
    state: HubState


class LoopbackHub:
    """Runs the server in a background thread; use as a context manager or call start()/stop().

    ``tokens`` maps a token to ``(user, role)``, role ``"write"`` or ``"read"``.
    """

    def __init__(self, tokens: dict[str, tuple[str, str]]):
        self.state = HubState(tokens)
        self._server: _Server | None = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        assert self._server is not None, "the loopback Hub is not running"
        host, port = self._server.server_address[:2]
        return f"http://{host}:{port}"

    def start(self) -> "LoopbackHub":
        self._server = _Server(("127.0.0.1", 0), _Handler)  # port 0: the OS picks a free one
        self._server.state = self.state
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05},
                                        name="loopback-hub", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        if self._server is None:
            return
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout_s)
        self._server, self._thread = None, None

    def __enter__(self) -> "LoopbackHub":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def requests_matching(self, method: str, pattern: str) -> list[tuple[str, str, int]]:
        """The logged requests with this method whose path matches the regex ``pattern``."""
        with self.state.lock:
            return [r for r in self.state.requests if r[0] == method and re.search(pattern, r[1])]
