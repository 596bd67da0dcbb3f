"""What a teacher's weight files are, by content: a cache entry made with a checkpoint belongs to
the file's bytes, not to where it lies (a moved file keeps its entry, a file replaced in place
gets a new one). Hashing a large file takes seconds, so each hash is remembered by the file's
resolved path, size and modification time in `<cache root>/.file_hashes.json`.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
from pathlib import Path

from data_modules.atomic import atomic_file

# the teacher settings that name weight or feature files
FILE_KEYS = ("checkpoint", "text_checkpoint", "model_path", "path")
MEMO = ".file_hashes.json"
CHUNK = 1 << 20


def _digest(path: Path) -> str:
    h = hashlib.sha1()
    if path.is_dir():  # a model folder (e.g. a sentence-transformers model): every file in it, by name
        for f in sorted(p for p in path.rglob("*") if p.is_file()):
            h.update(str(f.relative_to(path)).encode())
            h.update(_digest(f).encode())
        return h.hexdigest()
    with open(path, "rb") as fh:
        while block := fh.read(CHUNK):
            h.update(block)
    return h.hexdigest()


def content_hash(path: Path, memo_dir: Path) -> str:
    """sha1 of a file's (or folder's) content, remembered under `memo_dir` by path, size and mtime."""
    path = Path(path).resolve()
    stat = path.stat()
    key = f"{path}|{stat.st_size}|{stat.st_mtime_ns}"
    memo_path = Path(memo_dir) / MEMO
    memo_path.parent.mkdir(parents=True, exist_ok=True)
    with open(memo_path.with_name(MEMO + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        memo = json.loads(memo_path.read_text()) if memo_path.is_file() else {}
        if key not in memo:
            memo[key] = _digest(path)
            with atomic_file(memo_path) as tmp:
                tmp.write_text(json.dumps(memo, indent=1))
        return memo[key]


def by_content(settings: dict, memo_dir: Path) -> dict:
    """`settings` (a teacher's resolved config) with every existing file or folder named under one
    of FILE_KEYS, at any depth, replaced by {"sha1": its content hash}."""

    def walk(value, key=None):
        if isinstance(value, dict):
            return {k: walk(v, k) for k, v in value.items()}
        if key in FILE_KEYS and isinstance(value, str) and Path(value).exists():
            return {"sha1": content_hash(Path(value), memo_dir)}
        return value

    return walk(settings)
