"""The loopback Hub's repositories in memory: files, commits, branches and tags, a content-addressed blob store,
and the access rules (a token maps to a user and a role; private repos are hidden from everyone but their owner).
The HTTP side is hub_server.py."""

from __future__ import annotations

import hashlib
import json
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone

LFS_SIZE_THRESHOLD = 10 * 1024 * 1024  # the Hub stores files above this through LFS whatever their name

# The .gitattributes a new repo starts with. The preupload check reads the LFS patterns back from the
# repo's own .gitattributes, as the Hub does, so a repo can change them with a commit.
DEFAULT_GITATTRIBUTES = "".join(
    f"{pattern} filter=lfs diff=lfs merge=lfs -text\n"
    for pattern in (
        "*.safetensors", "*.bin", "*.pt", "*.pth", "*.ckpt", "*.npy", "*.npz", "*.parquet", "*.arrow",
        "*.mp4", "*.png", "*.jpg", "*.jpeg", "*.gz", "*.zip",
    )
)


def git_blob_oid(content: bytes) -> str:
    """The id git gives a file's content (what the Hub reports as a regular file's ``oid`` / ETag)."""
    return hashlib.sha1(b"blob %d\0" % len(content) + content).hexdigest()


def lfs_pointer(sha256: str, size: int) -> bytes:
    """The small pointer file git keeps in the tree for an LFS object."""
    return f"version https://git-lfs.github.com/spec/v1\noid sha256:{sha256}\nsize {size}\n".encode()


@dataclass(frozen=True)
class StoredFile:
    path: str
    size: int
    sha256: str  # key of the content in HubState.blobs
    lfs: bool
    content_oid: str  # git blob id of the content itself

    @property
    def git_oid(self) -> str:
        """What git keeps in the tree: the content, or for LFS files the pointer that names it."""
        return git_blob_oid(lfs_pointer(self.sha256, self.size)) if self.lfs else self.content_oid

    @property
    def etag(self) -> str:
        return self.sha256 if self.lfs else self.content_oid


@dataclass
class Commit:
    oid: str
    parent: str | None
    summary: str
    files: dict[str, StoredFile]
    created_at: str


@dataclass
class Repo:
    repo_type: str  # "model" or "dataset"
    repo_id: str
    private: bool
    commits: dict[str, Commit] = field(default_factory=dict)
    branches: dict[str, str] = field(default_factory=dict)  # name -> commit oid
    tags: dict[str, str] = field(default_factory=dict)

    @property
    def owner(self) -> str:
        return self.repo_id.split("/")[0]

    def resolve(self, revision: str) -> Commit | None:
        """A branch, a tag or a full commit id -> the commit (None when unknown)."""
        for prefix in ("refs/heads/", "refs/tags/"):
            revision = revision.removeprefix(prefix)
        oid = self.branches.get(revision) or self.tags.get(revision)
        if oid is None and revision in self.commits:
            oid = revision
        return self.commits.get(oid) if oid else None


class ApiError(Exception):
    """An HTTP error answer, with the headers huggingface_hub reads to pick its exception type."""

    def __init__(self, status: int, message: str, error_code: str | None = None, headers: dict | None = None):
        super().__init__(message)
        self.status, self.message, self.error_code, self.headers = status, message, error_code, headers or {}


class HubState:
    """Everything the server knows: users' tokens, repos, and a content-addressed blob store."""

    def __init__(self, tokens: dict[str, tuple[str, str]]):
        self.tokens = dict(tokens)  # token -> (user, "write" | "read")
        self.repos: dict[tuple[str, str], Repo] = {}
        self.blobs: dict[str, bytes] = {}  # sha256 hex -> content
        self.requests: list[tuple[str, str, int]] = []  # (method, path, status), for tests to inspect
        self.lock = threading.RLock()
        self._commit_counter = 0

    # --- storage -------------------------------------------------------------------------------------
    def store_file(self, path: str, content: bytes, lfs: bool) -> StoredFile:
        sha256 = hashlib.sha256(content).hexdigest()
        self.blobs[sha256] = content
        return StoredFile(path=path, size=len(content), sha256=sha256, lfs=lfs, content_oid=git_blob_oid(content))

    def new_commit(self, repo: Repo, parent: Commit | None, summary: str, files: dict[str, StoredFile]) -> Commit:
        self._commit_counter += 1
        seed = json.dumps([parent.oid if parent else None, summary, sorted(f.git_oid for f in files.values()),
                           self._commit_counter, time.time_ns()])
        commit = Commit(oid=hashlib.sha1(seed.encode()).hexdigest(), parent=parent.oid if parent else None,
                        summary=summary, files=files, created_at=_now())
        repo.commits[commit.oid] = commit
        return commit

    # --- access --------------------------------------------------------------------------------------
    def user_for(self, authorization: str | None) -> tuple[str | None, str | None]:
        """(user, role) for an ``Authorization`` header; (None, None) when absent; 401 when unknown."""
        if not authorization:
            return None, None
        token = authorization.removeprefix("Bearer ").strip()
        if token not in self.tokens:
            raise ApiError(401, "Invalid credentials in Authorization header")
        return self.tokens[token]

    def readable_repo(self, repo_type: str, repo_id: str, user: str | None) -> Repo:
        repo = self.repos.get((repo_type, repo_id))
        if repo is None or (repo.private and user != repo.owner):
            # the Hub does not reveal whether a private repo exists
            if user is None:
                raise ApiError(401, "Repository not found", "RepoNotFound")
            raise ApiError(404, "Repository not found", "RepoNotFound")
        return repo

    def writable_repo(self, repo_type: str, repo_id: str, user: str | None, role: str | None) -> Repo:
        if user is None:
            raise ApiError(401, "You must be authenticated to write to a repository")
        repo = self.readable_repo(repo_type, repo_id, user)
        if role != "write" or user != repo.owner:
            raise ApiError(403, f"You don't have the rights to write to {repo_type}s/{repo_id}")
        return repo


def _now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.000Z")


def lfs_patterns(commit: Commit | None, blobs: dict[str, bytes]) -> list[str]:
    attributes = commit.files.get(".gitattributes") if commit else None
    if attributes is None:
        return []
    lines = blobs[attributes.sha256].decode(errors="replace").splitlines()
    return [line.split()[0] for line in lines if "filter=lfs" in line and line.split()]
