"""Safe output folders: atomic files, no writing through symlinks, one run's files only, one writer at a time.

:class:`OutputDir` is the one way the command line writes a run's files into a
folder (``plan --out DIR``, ``explore --out DIR``):

* :meth:`OutputDir.prepare` checks the folder before any work is done: it is
  created if missing, refused if it is a file, and it must be writable (its lock
  file is created), so a bad ``--out`` fails at once, not after planning.
* :meth:`OutputDir.writing` takes an exclusive lock (``fcntl.flock`` on
  ``.srl-plan.lock``; a second run into the same folder waits for it, up to
  ``lock_timeout_s``, then fails with a clear message), and stages every file in
  a fresh private folder inside ``DIR``. When the run's files are all written they
  are moved into place with ``os.replace``: each file appears whole, and an
  existing symlink of that name is replaced by the file, never followed (so no
  file outside the folder is ever written). Then the outputs of earlier runs
  that this run did not write are removed: the known output names
  (:data:`KNOWN_OUTPUTS`), and another name the previous manifest lists only while
  the file still holds what that run wrote (its SHA-256 in the manifest), so a
  user's file is never removed, even one a damaged or forged manifest lists. The
  manifest ``.srl-plan-manifest.json`` lists what this run wrote, with each
  file's SHA-256.

:func:`write_file_atomic` and :func:`produce_file_atomic` write one file the same way (a
temporary name in the same folder, then ``os.replace``) and touch nothing else; ``actuator --out
DIR`` writes its plots so too, beside whatever else the folder holds
(:func:`srl_planner.report.writing.draw_in_place`).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
import stat
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from ..core.checked_file import sha256_file
from ..core.errors import OutputError

__all__ = [
    "OutputDir",
    "Staging",
    "write_file_atomic",
    "produce_file_atomic",
    "private_folder",
    "move_into_place",
    "LOCK_NAME",
    "MANIFEST_NAME",
    "KNOWN_OUTPUTS",
    "package_version",
]

LOCK_NAME = ".srl-plan.lock"
MANIFEST_NAME = ".srl-plan-manifest.json"
# Every file name an srl-plan run writes into an output folder: a folder written by an older
# version (no manifest) still loses the outputs this run does not rewrite.
KNOWN_OUTPUTS = (
    "plan.json",
    "trajectory.csv",
    "joint_torques.png",
    "joint_motion.png",
    "contact_force.png",
    "allocation.png",
    "scene.html",
    "wearer_load.png",
    "tracking.png",
    "explore.json",
    "coverage.png",
)
LOCK_TIMEOUT_S = 600.0  # [s] longest wait for another run writing into the same folder
_POLL_S = 0.05  # [s]


def package_version() -> str:
    """The installed srl-planner version (the package's ``__version__`` when not installed)."""
    from importlib import metadata

    try:
        return metadata.version("srl-planner")
    except metadata.PackageNotFoundError:
        from .. import __version__

        return __version__


def _strerror(exc: OSError) -> str:
    return exc.strerror or str(exc)


def write_file_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and ``os.replace``.

    A symlink at ``path`` is replaced by the file (never followed); a folder at ``path`` is refused.

    Raises:
        OutputError: naming the path and the reason (read-only file system, no permission, ...).
    """
    raw = data.encode() if isinstance(data, str) else data

    def write(tmp: Path) -> None:
        tmp.write_bytes(raw)

    return produce_file_atomic(path, write)


def produce_file_atomic(path: str | Path, producer: Callable[[Path], object]) -> Path:
    """Let ``producer(tmp)`` write the file under its own name in a private folder beside ``path``, then move it.

    The file appears whole or not at all (``os.replace``); a symlink at ``path`` is replaced (never
    followed), a folder at ``path`` is refused. Nothing else in the folder is touched.

    Raises:
        OutputError: naming the path and the reason (read-only file system, no permission, ...).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir() and not path.is_symlink():
        raise OutputError(f"{path}: is a folder; give a file name")
    with private_folder(folder, f".{path.name}.", for_path=path) as private:
        tmp = private / path.name  # the file's own name: writers such as matplotlib pick the format from it
        try:
            producer(tmp)
        except OSError as exc:
            raise OutputError(f"{path}: cannot write ({_strerror(exc)})") from None
        return move_into_place(tmp, path)


@contextlib.contextmanager
def private_folder(folder: Path, prefix: str, *, for_path: Path | None = None) -> Iterator[Path]:
    """A fresh private folder inside ``folder``, removed with what it still holds however the block ends.

    Raises:
        OutputError: ``folder`` cannot be written (naming ``for_path``, the file meant to be written, if given).
    """
    try:
        private = Path(tempfile.mkdtemp(prefix=prefix, suffix=".tmp", dir=folder))
    except OSError as exc:
        what = f"{for_path}: cannot write into {folder}" if for_path else f"{folder}: cannot write into this folder"
        raise OutputError(f"{what} ({_strerror(exc)})") from None
    try:
        yield private
    finally:
        shutil.rmtree(private, ignore_errors=True)


def move_into_place(tmp: Path, path: Path) -> Path:
    """Move the finished file ``tmp`` to ``path`` whole (``os.replace``: a symlink there is replaced, never followed).

    Raises:
        OutputError: naming ``path`` and the reason.
    """
    try:
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({_strerror(exc)})") from None
    return path


def _digest(path: Path) -> str | None:
    """SHA-256 of the regular file ``path`` (``None``: not a regular file, or unreadable)."""
    try:
        return sha256_file(path) if stat.S_ISREG(os.lstat(path).st_mode) else None
    except OSError:
        return None


@dataclass
class Staging:
    """The files of one run, written into a private folder before they are moved into place.

    Attributes:
        folder: the private staging folder (inside the output folder).
        names: the file names staged so far, by role (``{"json": "plan.json"}``).
    """

    folder: Path
    names: dict[str, str] = field(default_factory=dict)

    def path(self, role: str, name: str) -> Path:
        """Where to write the output ``name`` (a plain file name) for ``role``; records it."""
        if not name or name != Path(name).name or name.startswith(".") or name in (".", ".."):
            raise OutputError(f"{name!r}: an output must be a plain file name")
        if name in self.names.values() and self.names.get(role) != name:
            raise OutputError(f"{name!r} is written twice in one run")
        self.names[role] = name
        return self.folder / name

    def write(self, role: str, name: str, data: bytes | str) -> Path:
        """Write ``data`` as the output ``name``."""
        target = self.path(role, name)
        with open(target, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        return target

    def produce(self, role: str, name: str, producer: Callable[[Path], object]) -> Path:
        """Let ``producer(path)`` write the output ``name`` (e.g. ``fig.savefig``)."""
        target = self.path(role, name)
        producer(target)
        if not target.is_file():
            raise OutputError(f"{name}: the writer produced no file")
        return target


class OutputDir:
    """An output folder a run writes its files into (see the module docstring).

    Args:
        path: the folder (created with its parents when missing).
        command: the command writing (recorded in the manifest).
        lock_timeout_s: longest wait for another run writing into the same folder [s].
        on_wait: called once with a message when the lock is held by another run.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        command: str = "plan",
        lock_timeout_s: float = LOCK_TIMEOUT_S,
        on_wait: Callable[[str], None] | None = None,
    ):
        self.path = Path(path)
        self.command = command
        self.lock_timeout_s = float(lock_timeout_s)
        self.on_wait = on_wait
        self.written: dict[str, Path] = {}

    # -- before the work --------------------------------------------------------------------
    def prepare(self) -> OutputDir:
        """Create the folder if needed and check that it can be written; returns ``self``.

        Raises:
            OutputError: the path is a file, or the folder cannot be created or written.
        """
        p = self.path
        try:
            st = os.stat(p)
        except FileNotFoundError:
            st = None
        except OSError as exc:
            if exc.errno == errno.ENOTDIR:
                raise OutputError(f"--out {p}: a parent is a file, not a folder") from None
            raise OutputError(f"--out {p}: cannot use this folder ({_strerror(exc)})") from None
        except ValueError:
            raise OutputError(f"--out {p!r}: not a valid path") from None
        if st is not None and not stat.S_ISDIR(st.st_mode):
            raise OutputError(f"--out {p}: is a file, not a folder; give a folder (it is created if missing)")
        if st is None:
            try:
                p.mkdir(parents=True, exist_ok=True)
            except FileExistsError:
                raise OutputError(f"--out {p}: a parent is a file, not a folder") from None
            except OSError as exc:
                raise OutputError(f"--out {p}: cannot create the folder ({_strerror(exc)})") from None
        fd = self._open_lock()
        os.close(fd)
        return self

    def _open_lock(self) -> int:
        lock = self.path / LOCK_NAME
        flags = os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | getattr(os, "O_NOFOLLOW", 0)
        try:
            return os.open(lock, flags, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise OutputError(f"--out {self.path}: {LOCK_NAME} is a symlink; remove it") from None
            raise OutputError(f"--out {self.path}: cannot write into this folder ({_strerror(exc)})") from None

    # -- the writing -------------------------------------------------------------------------
    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        fd = self._open_lock()
        try:
            deadline = time.monotonic() + self.lock_timeout_s
            told = False
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() >= deadline:
                        raise OutputError(
                            f"--out {self.path}: another srl-plan run is still writing into this folder after"
                            f" {self.lock_timeout_s:g} s (lock {LOCK_NAME}); wait for it or choose another --out"
                        ) from None
                    if not told and self.on_wait is not None:
                        self.on_wait(f"waiting for another srl-plan run writing into {self.path}")
                        told = True
                    time.sleep(_POLL_S)
            yield
        finally:
            os.close(fd)  # releases the lock

    @contextlib.contextmanager
    def writing(self) -> Iterator[Staging]:
        """Stage the run's files, then move them into place and remove stale outputs (under the lock).

        Yields:
            a :class:`Staging`; write every output through it. On an exception nothing is
            moved into place and the staged files are removed.
        """
        with self._locked():
            try:
                staging_dir = Path(tempfile.mkdtemp(prefix=".srl-plan-staging-", dir=self.path))
            except OSError as exc:
                raise OutputError(f"--out {self.path}: cannot write into this folder ({_strerror(exc)})") from None
            staging = Staging(staging_dir)
            try:
                yield staging
                self._commit(staging)
            except OSError as exc:
                raise OutputError(f"--out {self.path}: cannot write ({_strerror(exc)})") from None
            finally:
                shutil.rmtree(staging_dir, ignore_errors=True)
        self.written = {role: self.path / name for role, name in staging.names.items()}

    def _commit(self, staging: Staging) -> None:
        names = list(staging.names.values())
        for name in names:
            target = self.path / name
            with contextlib.suppress(FileNotFoundError):
                if stat.S_ISDIR(os.lstat(target).st_mode):
                    raise OutputError(f"--out {self.path}: {name} is a folder; remove it or choose another --out")
            os.replace(staging.folder / name, target)  # replaces a symlink itself, never its target
        previous = self._previous_manifest()
        for name in sorted((set(previous) | set(KNOWN_OUTPUTS)) - set(names)):
            # A known output name goes; another name only while it holds what the run that listed it wrote
            # (its SHA-256 in the manifest): a user's file of that name, or one a forged manifest lists, stays.
            if name in KNOWN_OUTPUTS or (
                previous.get(name) is not None and _digest(self.path / name) == previous[name]
            ):
                self._remove_stale(name)
        manifest = {
            "command": self.command,
            "version": package_version(),
            "written_at_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "files": sorted(names),
            "sha256": {name: _digest(self.path / name) for name in sorted(names)},
        }
        write_file_atomic(self.path / MANIFEST_NAME, json.dumps(manifest, indent=2) + "\n")

    def _previous_manifest(self) -> dict[str, str | None]:
        """The files the previous run listed, each with the SHA-256 it recorded (``None``: none recorded)."""
        path = self.path / MANIFEST_NAME
        try:
            if not stat.S_ISREG(os.lstat(path).st_mode) or os.lstat(path).st_size > 1 << 20:
                return {}
            doc = json.loads(path.read_text())
        except (OSError, ValueError):
            return {}
        files = doc.get("files", []) if isinstance(doc, dict) else []
        digests = doc.get("sha256") if isinstance(doc, dict) else None
        digests = digests if isinstance(digests, dict) else {}
        return {
            f: (digests.get(f) if isinstance(digests.get(f), str) else None)
            for f in files
            if isinstance(f, str) and f == Path(f).name and not f.startswith(".")
        }

    def _remove_stale(self, name: str) -> None:
        target = self.path / name
        try:
            mode = os.lstat(target).st_mode
        except OSError:
            return
        if stat.S_ISREG(mode) or stat.S_ISLNK(mode):  # a link is removed itself, its target is kept
            os.unlink(target)
