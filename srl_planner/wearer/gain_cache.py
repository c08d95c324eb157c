"""Tuned PI gains kept on disk across processes, keyed by everything they depend on.

Tuning the two PI loops (the bench tuning, then the arm's tuning on the linearised arm in
contact, and their margins) costs more than the simulation that uses the gains; the result is
a few numbers that depend only on the tuner's inputs. This module stores them in the cache
folder of the planner's built solvers (:func:`srl_planner.core.cache_folder.cache_dir`), on
and off by the same rule as the planner's disk cache (``SRL_CACHE=off`` turns both off).

The key is a SHA-256 of the format, the numpy / scipy / python-control versions, the source of
the modules that tune (so a change of the tuning code never reuses an old result) and the
caller's parts: the bench line's parameters (its full ``repr``) and the arm loops' matrices
(their bytes), so a changed design, posture or contact never reuses another's gains. A file
holds a JSON header line ``{"format", "key", "sha256"}`` and the JSON payload; a file whose
header, key or checksum does not match, or that does not parse, is removed and the value
recomputed. Files are written to a temporary name and renamed (atomic), and any failure to
read or write the folder falls back to computing (the value is the same either way).
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Callable
from pathlib import Path

from ..core.cache_folder import cache_dir, enabled_by_default, mark_used, trim
from ..core.checked_file import read_payload, write_payload

__all__ = ["FORMAT", "enabled", "gains_key", "load", "store", "stored", "cached"]

FORMAT = "srl_planner-gains-1"
_SOURCES = (
    "actuation/pi_tuning.py",
    "actuation/force_control.py",
    "actuation/line_model.py",
    "actuation/bench_reference.py",
    "actuation/loop_analysis.py",
    "simulation/linear.py",
    "wearer/tracking.py",
    "wearer/bench_gains.py",
    "wearer/gain_cache.py",
)
_DIGEST: list[str] = []


def enabled() -> bool:
    """Whether tuned gains are kept on disk: the planner's rule (on unless ``SRL_CACHE=off``)."""
    return enabled_by_default()


def _folder() -> Path:
    return cache_dir()


def _source_digest() -> str:
    if not _DIGEST:
        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha256()
        for name in _SOURCES:
            h.update((root / name).read_bytes())
        _DIGEST.append(h.hexdigest())
    return _DIGEST[0]


@functools.cache
def _versions() -> tuple[str, ...]:
    """The installed numpy, scipy and python-control versions (read once: 3 ms a lookup)."""
    from importlib.metadata import version  # not ``import control``: that would load matplotlib

    return tuple(version(name) for name in ("numpy", "scipy", "control"))


def gains_key(*parts) -> str:
    """SHA-256 of the format, the numeric libraries' versions, the tuning sources and ``parts`` (reprs)."""
    text = repr((FORMAT, _versions(), _source_digest(), parts))
    return hashlib.sha256(text.encode()).hexdigest()


def _path(key: str) -> Path:
    return _folder() / f"{key}.gains.json"


def load(key: str) -> dict | None:
    """The value stored under ``key``, or ``None`` (missing, stale or corrupted: the file is removed)."""
    path = _path(key)
    try:
        payload = read_payload(path, FORMAT, key)
        if payload is None:
            return None
        value = json.loads(payload)
        if not isinstance(value, dict):
            raise ValueError("payload is not an object")
        mark_used(path)
    except Exception:  # noqa: BLE001 - any defect of a cache file means: recompute it
        try:
            path.unlink()
        except OSError:
            pass
        return None
    return value


def store(key: str, value: dict) -> bool:
    """Write ``value`` (JSON-ready) under ``key``, atomically; ``False`` when the folder is not writable."""
    try:
        write_payload(_path(key), FORMAT, key, json.dumps(value, sort_keys=True).encode())
    except (OSError, TypeError, ValueError):
        return False
    trim(keep=key)
    return True


def stored(key_parts: tuple, decode: Callable[[dict], object]):
    """``decode`` of the value stored under the key of ``key_parts``, or ``None`` (none, or the cache off).

    A stored value that ``decode`` rejects counts as none (:func:`cached` recomputes it).
    """
    if not enabled():
        return None
    value = load(gains_key(*key_parts))
    if value is None:
        return None
    try:
        return decode(value)
    except (KeyError, TypeError, ValueError):
        return None


def cached(key_parts: tuple, compute: Callable[[], dict], decode: Callable[[dict], object]):
    """``decode`` of the value stored under the key of ``key_parts``, else of ``compute()`` (stored).

    With the cache off nothing is read or written. A stored value that ``decode`` rejects
    (``KeyError``, ``TypeError``, ``ValueError``) is recomputed and overwritten.
    """
    if not enabled():
        return decode(compute())
    found = stored(key_parts, decode)
    if found is not None:
        return found
    value = compute()
    store(gains_key(*key_parts), value)
    return decode(value)
