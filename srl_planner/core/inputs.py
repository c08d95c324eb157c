"""Reading input files safely: regular files only, a size cap, TOML with a nesting bound.

Every input file the command line reads (task files, parameter files, golden
values) goes through :func:`read_regular_file`: the path is ``os.stat``-ed first
and only a regular file is opened (a FIFO, a device such as ``/dev/zero``, a
socket or a folder is refused at once, never read); the file is opened with
``O_NONBLOCK`` (so a FIFO swapped in after the check cannot block) and at most
``cap + 1`` bytes are read, so a file that grows while it is read is refused too.

:func:`parse_toml_bytes` turns the bytes into a dict: a UTF-8 byte-order mark is
stripped, other encodings (UTF-16/32 marks, NUL bytes, Latin-1) are named, and
tables or arrays nested deeper than :data:`MAX_NESTING` are refused before
``tomllib`` sees them (its recursive parser would otherwise end in a
``RecursionError``).

Errors are raised as ``error_cls(message, file=..., key=None)``, the signature
of :class:`~srl_planner.core.errors.TaskError` and :class:`~srl_planner.core.errors.ParameterError`.
"""

from __future__ import annotations

import codecs
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from .errors import SrlError

__all__ = [
    "MAX_INPUT_BYTES",
    "MAX_NESTING",
    "read_regular_file",
    "decode_text",
    "check_nesting",
    "parse_toml_bytes",
    "load_toml_file",
    "shorten",
]

MAX_INPUT_BYTES = 1 << 20  # [byte] 1 MiB: the largest task or parameter file read (the library's are < 2 kB)
MAX_NESTING = 8  # deepest nesting of [ and { accepted (the schemas need 2: [[phase]] and limits = [...])

_BOMS = (
    (codecs.BOM_UTF32_LE, "UTF-32"),  # before UTF-16 LE: its mark starts with FF FE
    (codecs.BOM_UTF32_BE, "UTF-32"),
    (codecs.BOM_UTF16_LE, "UTF-16"),
    (codecs.BOM_UTF16_BE, "UTF-16"),
)


def printable(text: str) -> str:
    """``text`` with control characters (newlines, tabs, terminal escapes) shown escaped: it prints as one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def shorten(text: str, limit: int = 60) -> str:
    """``text`` on one line (:func:`printable`) and at most ``limit`` characters."""
    clean = printable(text)
    return clean if len(clean) <= limit else clean[: limit - 1] + "…"


def _error(error_cls: type, message: str, file: str | None) -> Exception:
    """``error_cls(message, file=file)``, or ``error_cls("file: message")`` for classes without ``file``."""
    try:
        return error_cls(message, file=file)
    except TypeError:
        return error_cls(f"{file}: {message}" if file else message)


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_regular_file(
    path: str | Path, *, what: str = "task file", cap_bytes: int = MAX_INPUT_BYTES, error_cls: type = SrlError
) -> bytes:
    """The bytes of the regular file ``path`` (at most ``cap_bytes``), or ``error_cls`` naming the file.

    Args:
        path: the file (a symlink to a regular file is read; a symlink loop is refused).
        what: what the file is, for the messages ("task file", "parameter file").
        cap_bytes: the largest size accepted [byte].
        error_cls: the exception raised, called as ``error_cls(message, file=str(path))``.
    """
    file = str(path)

    def fail(message: str) -> Exception:
        return _error(error_cls, message, file)

    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise fail("file not found") from None
    except OSError as exc:  # ELOOP, EACCES on a parent, ENAMETOOLONG, ...
        raise fail(f"cannot read ({exc.strerror or exc})") from None
    except ValueError:  # a NUL byte in the path
        raise fail("is not a valid path (it contains a NUL byte)") from None
    if stat.S_ISDIR(st.st_mode):
        raise fail(f"is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise fail(f"is {_kind(st.st_mode)}, not a {what}; only regular files are read")
    if st.st_size > cap_bytes:
        raise fail(f"is {st.st_size} bytes; a {what} may be at most {cap_bytes} bytes")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise fail(f"cannot read ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)  # the file opened may differ from the one checked (replaced in between)
        if not stat.S_ISREG(st.st_mode):
            raise fail(f"is {_kind(st.st_mode)}, not a {what}; only regular files are read")
        chunks: list[bytes] = []
        size = 0
        while size <= cap_bytes:
            chunk = os.read(fd, min(1 << 16, cap_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise fail(f"cannot read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if size > cap_bytes:
        raise fail(f"is more than {cap_bytes} bytes; a {what} may be at most {cap_bytes} bytes")
    return b"".join(chunks)


def decode_text(raw: bytes, *, file: str | None, what: str = "task file", error_cls: type = SrlError) -> str:
    """UTF-8 text of ``raw``; a UTF-8 byte-order mark is dropped, any other encoding is named."""

    def fail(message: str) -> Exception:
        return _error(error_cls, message, file)

    for bom, name in _BOMS:
        if raw.startswith(bom):
            raise fail(f"is {name} text (byte-order mark {bom.hex(' ').upper()}); save the {what} as UTF-8")
    if raw.startswith(codecs.BOM_UTF8):
        raw = raw[len(codecs.BOM_UTF8) :]
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise fail(f"not UTF-8 TOML text: a NUL byte at offset {nul} (a binary file?); save the {what} as UTF-8")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        byte = raw[exc.start]
        hint = " (Latin-1 or Windows-1252?)" if byte >= 0xA0 else ""
        raise fail(f"not UTF-8 text: byte {exc.start} is 0x{byte:02X}{hint}; save the {what} as UTF-8 (TOML)") from None


def check_nesting(text: str, limit: int = MAX_NESTING) -> int | None:
    """Offset of the first ``[`` or ``{`` nested deeper than ``limit`` outside strings and comments, else None.

    A linear scan of TOML's lexical structure (comments, basic and literal strings,
    one-line and multi-line): brackets inside strings do not count. Table headers
    count as their brackets (``[[phase]]`` is depth 2).
    """
    depth = 0
    i = 0
    n = len(text)
    while i < n:
        c = text[i]
        if c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j + 1
            continue
        if c == '"' or c == "'":
            triple = text.startswith(c * 3, i)
            quote = c * 3 if triple else c
            j = i + len(quote)
            while j < n:
                if c == '"' and text[j] == "\\":
                    j += 2
                    continue
                if text.startswith(quote, j):
                    j += len(quote)
                    while triple and j < n and text[j] == c:  # up to two quotes may end the content
                        j += 1
                    break
                if not triple and text[j] == "\n":
                    break
                j += 1
            i = j
            continue
        if c in "[{":
            depth += 1
            if depth > limit:
                return i
        elif c in "]}":
            depth = max(0, depth - 1)
        i += 1
    return None


def parse_toml_bytes(
    raw: bytes, *, file: str | None, what: str = "task file", error_cls: type = SrlError
) -> dict[str, Any]:
    """The TOML document in ``raw`` as a dict, or one ``error_cls`` line naming ``file``."""

    def fail(message: str) -> Exception:
        return _error(error_cls, message, file)

    text = decode_text(raw, file=file, what=what, error_cls=error_cls)
    deep = check_nesting(text)
    if deep is not None:
        line = text.count("\n", 0, deep) + 1
        raise fail(f"arrays or tables nested deeper than {MAX_NESTING} levels (line {line}); a {what} needs 2")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise fail(f"not valid TOML: {shorten(str(exc).splitlines()[0], 160)}") from None
    except RecursionError:  # a nesting the scan above did not see
        raise fail(f"arrays or tables nested too deeply; a {what} needs 2 levels") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise fail(f"not valid TOML: {shorten(str(exc).splitlines()[0], 160)}") from None


def load_toml_file(
    path: str | Path, *, what: str = "task file", cap_bytes: int = MAX_INPUT_BYTES, error_cls: type = SrlError
) -> dict[str, Any]:
    """:func:`read_regular_file` then :func:`parse_toml_bytes`."""
    raw = read_regular_file(path, what=what, cap_bytes=cap_bytes, error_cls=error_cls)
    return parse_toml_bytes(raw, file=str(path), what=what, error_cls=error_cls)
