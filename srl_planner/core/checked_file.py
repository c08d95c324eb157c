"""Cache files that are never trusted blindly: a checksummed header line, then the payload.

The first line is the JSON header ``{"format", "key", "sha256"}`` (the payload's SHA-256); the
rest is the payload. A file is written under a temporary name in its folder and renamed into
place, so a concurrent reader never sees half a file. Used by the planner's built solvers
(:mod:`srl_planner.planning.cache`) and the tuned PI gains (:mod:`srl_planner.wearer.gain_cache`).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

__all__ = ["read_payload", "write_payload", "sha256_file"]


def read_payload(path: Path, fmt: str, key: str) -> bytes | None:
    """The payload of ``path``; ``None`` when it cannot be read (missing).

    Raises:
        ValueError: a header of another format or key, or a payload whose checksum does not match.
    """
    try:
        raw = Path(path).read_bytes()
    except OSError:
        return None
    header_line, sep, payload = raw.partition(b"\n")
    if not sep:
        raise ValueError("no header line")
    header = json.loads(header_line)
    if not isinstance(header, dict) or header.get("format") != fmt or header.get("key") != key:
        raise ValueError("stale header")
    if hashlib.sha256(payload).hexdigest() != header.get("sha256"):
        raise ValueError("checksum mismatch")
    return payload


def write_payload(path: Path, fmt: str, key: str, payload: bytes) -> None:
    """Write ``payload`` under a checksummed header to ``path``, atomically (its folder is created).

    Raises:
        OSError: the folder cannot be created or written.
    """
    path = Path(path)
    header = json.dumps({"format": fmt, "key": key, "sha256": hashlib.sha256(payload).hexdigest()}).encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=path.suffix)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(header + b"\n" + payload)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def sha256_file(path: Path) -> str:
    """SHA-256 of the file at ``path`` (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
