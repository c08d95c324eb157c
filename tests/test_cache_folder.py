"""The cache folder's rules (srl_planner.core.cache_folder): one name per folder, a size bound, LRU eviction."""

from __future__ import annotations

import os
import time

import casadi as ca
import numpy as np
import pytest

from srl_planner.core.cache_folder import MAX_SIZE_ENV, STALE_S, cache_dir, max_size_bytes, trim
from srl_planner.core.errors import InputError
from srl_planner.planning import cache
from srl_planner.wearer import gain_cache

MiB = 2**20


def _entry(folder, key_char: str, kinds: dict[str, int], age_s: float) -> str:
    """Files ``<key>.<kind>`` of the given sizes [bytes], last used ``age_s`` ago; returns the key."""
    key = key_char * 64
    when = time.time() - age_s
    folder.mkdir(parents=True, exist_ok=True)
    for kind, size in kinds.items():
        path = folder / f"{key}.{kind}"
        path.write_bytes(b"\0" * size)
        os.utime(path, (when, when))
    return key


def test_every_spelling_of_one_folder_names_it_alike(monkeypatch, tmp_path):
    real = tmp_path / "cache"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    names = set()
    for spelling in (str(real), f"{real}/../cache", f"{real}/", str(tmp_path / "link")):
        monkeypatch.setenv("SRL_CACHE", spelling)
        names.add(cache_dir())
        assert cache.library_path("k") == real.resolve() / "k.so"
    assert names == {real.resolve()}
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SRL_CACHE", "cache")  # relative: the folder under the working directory, absolute
    assert cache_dir() == real.resolve()


def test_the_size_bound_is_read_and_checked(monkeypatch):
    monkeypatch.delenv(MAX_SIZE_ENV, raising=False)
    assert max_size_bytes() == int(cache.DEFAULT_MAX_MB * MiB)
    monkeypatch.setenv(MAX_SIZE_ENV, "0.5")
    assert max_size_bytes() == MiB // 2
    for bad in ("0", "-3", "nan", "inf", "lots", "1e308", "1e-9"):  # 1e308: no finite byte count; 1e-9: under a byte
        monkeypatch.setenv(MAX_SIZE_ENV, bad)
        with pytest.raises(InputError, match=rf"\${MAX_SIZE_ENV} = '{bad}' must be a size in MiB > 0"):
            max_size_bytes()


def test_trim_removes_whole_entries_least_recently_used_first_never_the_kept_one(monkeypatch, tmp_path):
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    oldest = _entry(tmp_path, "a", {"casadi.json": MiB, "so": MiB, "failed": 10}, age_s=300)
    middle = _entry(tmp_path, "b", {"casadi.json": MiB}, age_s=200)
    newest = _entry(tmp_path, "c", {"gains.json": MiB}, age_s=100)
    kept = _entry(tmp_path, "d", {"casadi.json": 2 * MiB}, age_s=400)  # the oldest, but just written
    (tmp_path / ".tmp-x.json").write_bytes(b"\0" * MiB)  # another process's file being written
    (tmp_path / "notes.txt").write_bytes(b"\0" * MiB)  # not the cache's
    monkeypatch.setenv(MAX_SIZE_ENV, "4.5")  # 7 MiB of entries
    assert trim(keep=kept) == [oldest]  # 2 MiB + 10 bytes freed: 5 MiB left
    assert not any(p.name.startswith(oldest) for p in tmp_path.iterdir())
    monkeypatch.setenv(MAX_SIZE_ENV, "3")
    assert trim(keep=kept) == [middle]
    assert trim(keep=kept) == []  # within the bound now
    assert {p.name for p in tmp_path.iterdir()} == {
        f"{newest}.gains.json",
        f"{kept}.casadi.json",
        ".tmp-x.json",
        "notes.txt",
    }
    monkeypatch.setenv(MAX_SIZE_ENV, "0.001")
    assert trim(keep=kept) == [newest] and (tmp_path / f"{kept}.casadi.json").exists()


def test_trim_leaves_a_missing_folder_alone(monkeypatch, tmp_path):
    monkeypatch.setenv("SRL_CACHE", str(tmp_path / "never-made"))
    assert trim() == []


def _tiny_built() -> cache.Built:
    x = ca.SX.sym("x")
    solver = ca.nlpsol("tiny", "ipopt", {"x": x, "f": (x - 1) ** 2}, {"ipopt.print_level": 0, "print_time": False})
    return cache.Built(
        solver=solver, plugin="ipopt", lbg=np.zeros(0), ubg=np.zeros(0), tau=ca.Function("tau", [x], [x])
    )


def test_storing_trims_and_loading_marks_an_entry_used(monkeypatch, tmp_path):
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    monkeypatch.delenv(MAX_SIZE_ENV, raising=False)
    assert cache.store_built("e" * 64, _tiny_built()) and gain_cache.store("f" * 64, {"kp": 1.0})
    for path in tmp_path.iterdir():  # both last used long ago
        os.utime(path, (1e9, 1e9))
    assert cache.load_built("e" * 64) is not None  # used now: the gains become the least recently used
    stale = _entry(tmp_path, "0", {"casadi.json": MiB}, age_s=10**6)
    monkeypatch.setenv(MAX_SIZE_ENV, str((os.path.getsize(tmp_path / f"{'e' * 64}.casadi.json") + 2000) / MiB))
    assert gain_cache.store("1" * 64, {"kp": 2.0})  # a write trims: the stale entry, then the unused gains
    assert not (tmp_path / f"{stale}.casadi.json").exists() and not (tmp_path / f"{'f' * 64}.gains.json").exists()
    assert (tmp_path / f"{'e' * 64}.casadi.json").exists() and gain_cache.load("1" * 64) == {"kp": 2.0}
    monkeypatch.setenv(MAX_SIZE_ENV, "0.0001")
    assert cache.store_built("2" * 64, _tiny_built())  # written, kept, everything else removed
    assert [p.name.split(".")[0] for p in tmp_path.iterdir()] == ["2" * 64]


def test_trim_touches_only_the_caches_files_and_what_a_killed_process_left(monkeypatch, tmp_path):
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    monkeypatch.setenv(MAX_SIZE_ENV, "0.001")
    old = time.time() - 2 * STALE_S
    foreign = [tmp_path / ("A" * 64 + ".casadi.json"), tmp_path / ("a" * 64 + ".tar.gz"), tmp_path / "notes.txt"]
    for path in foreign:  # upper-case hex, an unknown kind, another name: not the cache's
        path.write_bytes(b"\0" * MiB)
        os.utime(path, (old, old))
    stale_dir, fresh_dir = tmp_path / ".build-killed", tmp_path / ".build-running"
    for folder in (stale_dir, fresh_dir):
        folder.mkdir()
        (folder / "stage.o").write_bytes(b"\0" * 100)
    stale_tmp, fresh_tmp = tmp_path / ".tmp-killed.json", tmp_path / ".tmp-writing.json"
    stale_tmp.write_bytes(b"x")
    fresh_tmp.write_bytes(b"x")
    for path in (stale_dir, stale_tmp):
        os.utime(path, (old, old))
    assert trim() == []
    assert all(p.exists() for p in foreign) and fresh_dir.exists() and fresh_tmp.exists()
    assert not stale_dir.exists() and not stale_tmp.exists()


def test_an_invalid_bound_is_refused_by_the_planner_and_never_loses_a_write(monkeypatch, tmp_path):
    from srl_planner import Arm
    from srl_planner.planning import Planner

    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    monkeypatch.setenv(MAX_SIZE_ENV, "abc")
    with pytest.raises(InputError, match=MAX_SIZE_ENV):
        Planner(Arm.default(), disk_cache=True)
    Planner(Arm.default(), disk_cache=False)  # no disk cache: the bound does not matter
    assert gain_cache.store("3" * 64, {"kp": 1.0}) and trim() == []  # written, and the folder left as it is
    assert gain_cache.load("3" * 64) == {"kp": 1.0}
