"""The cache folder every cache of srl_planner shares: where it is, on or off, its size bound.

The planner's built solvers (:mod:`srl_planner.planning.cache`) and the tuned PI gains
(:mod:`srl_planner.wearer.gain_cache`) keep their files in one folder (:func:`cache_dir`), each
file named ``<key>.<kind>`` with a 64-digit SHA-256 key. All the files of one key are one entry.

Size: after each write the folder is trimmed to ``$SRL_CACHE_MAX_MB`` MiB (default
:data:`DEFAULT_MAX_MB`), removing whole entries, least recently used first (a load marks its
entry used, :func:`mark_used`), never the entry just written (:func:`trim`). A process still
running on a removed library keeps it (the file lives on while it is open); a later load of a
removed entry rebuilds it. Other files in the folder are neither counted nor touched, but for
build folders and temporary files a killed process left (:data:`STALE_S`).

This module imports nothing heavy, so the command line checks the settings before any work.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from pathlib import Path

from .errors import InputError

__all__ = [
    "OFF_VALUES", "MAX_SIZE_ENV", "DEFAULT_MAX_MB", "KINDS", "STALE_S", "enabled_by_default", "cache_dir",
    "check_cache_dir", "max_size_bytes", "mark_used", "trim",
]  # fmt: skip

OFF_VALUES = ("off", "0", "no", "false")
"""Values of ``$SRL_CACHE`` that turn the disk cache off (case-insensitive)."""


def enabled_by_default() -> bool:
    """Whether planners use the disk cache unless told: yes, unless ``$SRL_CACHE`` is one of :data:`OFF_VALUES`."""
    return os.environ.get("SRL_CACHE", "").strip().lower() not in OFF_VALUES


MAX_SIZE_ENV = "SRL_CACHE_MAX_MB"
DEFAULT_MAX_MB = 2048.0  # [MiB] the panel hold's entry is 9 MB; `check` and the default `explore` sweep fill 76 MB


def cache_dir() -> Path:
    """The cache folder: ``$SRL_CACHE``, else ``$XDG_CACHE_HOME/srl_planner``, else ``~/.cache/srl_planner``.

    Absolute, with ``..`` and symbolic links resolved, so that every spelling of one folder names
    its files (and the libraries a stored solver refers to) alike.
    """
    env = os.environ.get("SRL_CACHE", "").strip()
    if env and env.lower() not in OFF_VALUES:
        folder = Path(env).expanduser()
    else:
        xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
        folder = (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "srl_planner"
    try:
        return folder.resolve()
    except (OSError, RuntimeError):  # a symbolic-link loop: the folder fails where it is used
        return folder.absolute()


def check_cache_dir() -> None:
    """Refuse a cache folder that can never be one: it, or the nearest part of its path that exists, is not a folder.

    A folder that cannot be written is allowed (the planners then build in memory); a missing one is made
    where it is first written.

    Raises:
        InputError: the disk cache is on and its folder names a file (or lies under one).
    """
    if not enabled_by_default():
        return
    folder = cache_dir()
    setting = next((v for v in ("SRL_CACHE", "XDG_CACHE_HOME") if os.environ.get(v, "").strip()), None)
    where = f"${setting} = {os.environ[setting].strip()!r}: " if setting else ""
    for part in (folder, *folder.parents):
        try:
            if not part.exists():
                continue
        except OSError:
            return  # an unreadable path: the folder fails where it is used, and the planners build in memory
        if not part.is_dir():
            name = "it" if part == folder else str(part)
            raise InputError(
                f"{where}{folder} cannot be the cache folder: {name} is a file, not a folder"
                f" (name a folder, made if missing, or set $SRL_CACHE=off)"
            )
        return


def max_size_bytes() -> int:
    """The cache folder's size bound: ``$SRL_CACHE_MAX_MB`` [MiB] if set, else :data:`DEFAULT_MAX_MB`.

    Raises:
        InputError: ``$SRL_CACHE_MAX_MB`` is not a finite number of MiB that is at least one byte.
    """
    text = os.environ.get(MAX_SIZE_ENV, "").strip()
    if not text:
        return int(DEFAULT_MAX_MB * 2**20)
    try:
        size = float(text) * 2**20
    except ValueError:
        size = math.nan
    if not (math.isfinite(size) and size >= 1.0):
        raise InputError(f"${MAX_SIZE_ENV} = {text!r} must be a size in MiB > 0 (default {DEFAULT_MAX_MB:g})")
    return int(size)


KINDS = ("casadi.json", "so", "o", "stage.json", "gains.json", "failed")
"""The kinds of file an entry has: ``<key>.<kind>``."""
STALE_S = 3600.0  # [s] a build folder or temporary file this old belongs to no running process (a killed one's)
_HEX = frozenset("0123456789abcdef")


def _entry_key(name: str) -> str | None:
    """The key a cache file belongs to (``<64 lower-case hex digits>.<kind>``), or ``None`` (not the cache's)."""
    key, dot, kind = name.partition(".")
    return key if dot and kind in KINDS and len(key) == 64 and _HEX.issuperset(key) else None


def mark_used(path: Path) -> None:
    """Mark the entry of ``path`` used now (its modification time), for :func:`trim`."""
    try:
        os.utime(path)
    except OSError:
        pass


def trim(keep: str | None = None) -> list[str]:
    """Remove the least recently used entries until the folder fits :func:`max_size_bytes`; never ``keep``.

    Also removes build folders (``.build-*``) and temporary files (``.tmp-*``) older than
    :data:`STALE_S`, left by a killed process. Returns the removed keys. A folder that cannot be
    listed is left as it is; so is every folder while ``$SRL_CACHE_MAX_MB`` is invalid (the
    command line and :class:`~srl_planner.planning.Planner` refuse it before any work, so a result
    just written is never lost to it).
    """
    try:
        limit = max_size_bytes()
    except InputError:
        return []
    entries: dict[str, list[tuple[str, int, float]]] = {}
    stale_before = time.time() - STALE_S
    try:
        with os.scandir(cache_dir()) as listing:
            for item in listing:
                if item.name.startswith((".build-", ".tmp-")):
                    _remove_stale(item, stale_before)
                    continue
                key = _entry_key(item.name)
                if key is None or not item.is_file(follow_symlinks=False):
                    continue
                st = item.stat(follow_symlinks=False)
                entries.setdefault(key, []).append((item.path, st.st_size, st.st_mtime))
    except OSError:
        return []
    total = sum(size for files in entries.values() for _, size, _ in files)
    removed: list[str] = []
    by_use = sorted((max(m for _, _, m in files), key) for key, files in entries.items() if key != keep)
    for _, key in by_use:
        if total <= limit:
            break
        for path, size, _ in entries[key]:
            try:
                os.unlink(path)
                total -= size
            except OSError:
                pass
        removed.append(key)
    return removed


def _remove_stale(item: os.DirEntry, stale_before: float) -> None:
    try:
        if item.stat(follow_symlinks=False).st_mtime >= stale_before:
            return  # another process may be writing it
        if item.is_dir(follow_symlinks=False):
            shutil.rmtree(item.path, ignore_errors=True)
        else:
            os.unlink(item.path)
    except OSError:
        pass
