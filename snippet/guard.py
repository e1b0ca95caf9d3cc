"""The one guarded way in and out: every file the project reads or writes passes through here.

Reading, :func:`read_bytes`, :func:`read_text` and :func:`loads_json` take regular files only (a symlink to
``/dev/zero``, a FIFO or a device is refused before it is opened), at most a stated size, and JSON no deeper than
:data:`MAX_DEPTH`, with no integer longer than :data:`MAX_INT_DIGITS` digits and no NaN or infinity. Each refusal
is one error naming the file and the place in it.

Writing, :func:`check_output_file` and :func:`check_output_folder` run before any work: the place must be a folder
this process can write in, every name must fit the file system, and an existing target must be a regular file (a
device node, even ``/dev/null`` as root, is never replaced) or, for a folder, one this project wrote itself, as its
manifest (:data:`MANIFEST`, the files it wrote with their hashes) says. :func:`write_folder` writes a folder whole
or not at all and leaves its manifest in it; :func:`write_file` writes a file the same way. A full disk or a name
too long ends in one error, the old output untouched.
"""

from __future__ import annotations

import errno
import hashlib
import json
import math
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path

from snippet.errors import DataError, UserError

MAX_DEPTH = 64  # levels of JSON nesting; the project's deepest file (a dataset line) has 8
MAX_INT_DIGITS = 40  # digits of a JSON integer; a 64-bit seed has 20
MAX_BYTES = 64 * 1024 * 1024  # a snippet, keyframe, scene or spec file; the largest shipped one is under 1 MB
MAX_DATA_BYTES = 2 * 1024 * 1024 * 1024  # a dataset, an annotation file, a checkpoint, a trials pickle
MANIFEST = ".snippet-output.json"  # in every folder the project writes: what it wrote, so --force replaces only that
MANIFEST_FORMAT = "activity-snippets/output"


# -- reading ------------------------------------------------------------------------------------------------------


def regular_file(path: str | os.PathLike, error: type[DataError] = DataError, *, limit: int = MAX_BYTES,
                 folder: str | None = None) -> int:
    """The size of ``path``, which must be a regular file (after symlinks) of at most ``limit`` bytes.

    ``folder`` replaces the message for a folder. Nothing is opened: a FIFO or a device is refused before a read
    could block or never end.

    >>> import os, tempfile
    >>> regular_file(os.devnull)
    Traceback (most recent call last):
    ...
    snippet.errors.DataError: /dev/null: cannot read: not a regular file (a character device); only files are read
    """
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except OSError as problem:
        raise error(f"{path}: cannot read: {problem.strerror or problem}") from None
    if stat.S_ISDIR(info.st_mode):
        raise error(f"{path}: {folder or 'cannot read: it is a folder, not a file'}")
    if not stat.S_ISREG(info.st_mode):
        raise error(f"{path}: cannot read: not a regular file ({_kind(info.st_mode)}); only files are read")
    if info.st_size > limit:
        raise error(f"{path}: {info.st_size:,} bytes is more than the {limit:,} bytes this file may hold")
    return info.st_size


def read_bytes(path: str | os.PathLike, error: type[DataError] = DataError, *, limit: int = MAX_BYTES,
               folder: str | None = None) -> bytes:
    """A regular file's bytes (:func:`regular_file`), read to at most ``limit`` bytes even if it grows."""
    regular_file(path, error, limit=limit, folder=folder)
    try:
        with open(path, "rb") as handle:
            data = handle.read(limit + 1)
    except OSError as problem:
        raise error(f"{path}: cannot read: {problem.strerror or problem}") from None
    if len(data) > limit:
        raise error(f"{path}: more than the {limit:,} bytes this file may hold")
    return data


def read_text(path: str | os.PathLike, error: type[DataError] = DataError, *, limit: int = MAX_BYTES,
              folder: str | None = None, binary: str | None = None) -> str:
    """A regular UTF-8 file's text (:func:`read_bytes`); ``binary`` replaces the message for a file that is
    not UTF-8."""
    data = read_bytes(path, error, limit=limit, folder=folder)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as problem:
        line, column = _line_column(data[:problem.start].decode("utf-8", "replace"), len(data[:problem.start]))
        raise error(f"{path}:{line}:{column}: {binary or 'cannot read: not UTF-8 text'}") from None


class _Refused(ValueError):
    """A JSON token the reader refuses (raised from json's hooks, placed afterwards)."""

    def __init__(self, token: str, message: str):
        super().__init__(message)
        self.token = token


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise _Refused(text, f"an integer of {len(text.lstrip('-'))} digits (at most {MAX_INT_DIGITS})")
    return int(text)


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(text, f"the number {text[:24]}{'...' if len(text) > 24 else ''} is too large to be finite")
    return value


def _parse_constant(name: str):
    raise _Refused(name, f"{name} is not a number (JSON allows finite numbers only)")


def loads_json(text: str, name: str, error: type[DataError] = DataError, *, max_depth: int = MAX_DEPTH,
               first_line: int = 1):
    """JSON text's data: valid JSON no deeper than ``max_depth``, finite numbers, integers of at most
    :data:`MAX_INT_DIGITS` digits; any other text is one ``error`` naming ``name`` with the line and column
    (``first_line``: the file's line number of the text's first line, for one line of JSON Lines).

    >>> loads_json('{"a": [1, 2.5]}', "x.json")
    {'a': [1, 2.5]}
    >>> loads_json('{"a": NaN}', "x.json")
    Traceback (most recent call last):
    ...
    snippet.errors.DataError: x.json:1:7: NaN is not a number (JSON allows finite numbers only)
    >>> loads_json("[" * 100 + "]" * 100, "x.json")
    Traceback (most recent call last):
    ...
    snippet.errors.DataError: x.json:1:65: nested more deeply than 64 levels
    """
    def at(line: int, column: int) -> str:
        return f"{name}:{line + first_line - 1}:{column}"

    try:
        data = json.loads(text, parse_int=_parse_int, parse_float=_parse_float, parse_constant=_parse_constant)
    except _Refused as refused:
        raise error(f"{at(*_place_of(text, refused.token))}: {refused}") from None
    except json.JSONDecodeError as problem:
        raise error(f"{at(problem.lineno, problem.colno)}: not valid JSON: {problem.msg}") from None
    except RecursionError:
        raise error(f"{at(*_too_deep(text, max_depth))}: nested more deeply than {max_depth} levels") from None
    if _depth(data) > max_depth:
        raise error(f"{at(*_too_deep(text, max_depth))}: nested more deeply than {max_depth} levels")
    return data


def read_json(path: str | os.PathLike, error: type[DataError] = DataError, *, limit: int = MAX_BYTES, **hints):
    """A regular JSON file's data (:func:`read_text`, :func:`loads_json`)."""
    return loads_json(read_text(path, error, limit=limit, **hints), str(path), error)


def _depth(data) -> int:
    """How deeply ``data`` nests lists and objects (0 for a scalar), without recursion."""
    deepest = 0
    stack = [(data, 1)] if isinstance(data, dict | list) else []
    while stack:
        value, depth = stack.pop()
        deepest = max(deepest, depth)
        for item in (value.values() if isinstance(value, dict) else value):
            if isinstance(item, dict | list):
                stack.append((item, depth + 1))
    return deepest


_TOKENS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]', re.DOTALL)


def _too_deep(text: str, max_depth: int) -> tuple[int, int]:
    """Line and column of the first bracket that opens level ``max_depth + 1``."""
    depth = 0
    for match in _TOKENS.finditer(text):
        token = match.group()
        if token in "[{":
            depth += 1
            if depth > max_depth:
                return _line_column(text, match.start())
        elif token in "]}":
            depth -= 1
    return 1, 1


def _place_of(text: str, token: str) -> tuple[int, int]:
    """Line and column of ``token`` outside strings (its first appearance as a whole token)."""
    pattern = re.compile(r'"(?:[^"\\]|\\.)*"|(?<![\w.+-])' + re.escape(token) + r'(?![\w.])', re.DOTALL)
    for match in pattern.finditer(text):
        if not match.group().startswith('"'):
            return _line_column(text, match.start())
    return 1, 1


def _line_column(text: str, index: int) -> tuple[int, int]:
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1


def finite(value, where: str, error: type[DataError] = DataError, *, bound: float = 1e6) -> float:
    """``value`` as a float, which must be a finite number within ``±bound`` (a pose, a size, a rate).

    >>> finite(2, "$.x")
    2.0
    >>> finite(1e308, "$.x")
    Traceback (most recent call last):
    ...
    snippet.errors.DataError: $.x: 1e+308 is outside -1e+06 to 1e+06
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise error(f"{where}: expected a number, got {json.dumps(value)[:40]}")
    if isinstance(value, float) and math.isnan(value):
        raise error(f"{where}: NaN is not a number")
    if not -bound <= value <= bound:
        raise error(f"{where}: {float(value):g} is outside {-bound:g} to {bound:g}")
    return float(value)


# -- writing ------------------------------------------------------------------------------------------------------


class FolderExists(UserError):
    """The output folder exists and was not to be replaced (the caller says how to replace it)."""


def check_output_file(path: str | os.PathLike, error: type[UserError] = DataError) -> Path:
    """Before any work: ``path`` can be written as a new file or replaces a regular file.

    Refused: a folder, a device node, a FIFO or a socket (after symlinks), a name longer than the file system
    allows, and a place this process cannot create files in.

    >>> check_output_file("/dev/null")
    Traceback (most recent call last):
    ...
    snippet.errors.DataError: /dev/null: is a character device, not a file; refusing to replace it
    """
    path = Path(path)
    _check_names(path, error)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        info = None
    except NotADirectoryError:
        raise error(f"{path}: cannot write: {_nearest_existing(path)} is not a folder") from None
    except OSError as problem:
        raise error(f"{path}: cannot write: {problem.strerror or problem}") from None
    if info is not None and stat.S_ISDIR(info.st_mode):
        raise error(f"{path}: is a folder; give a file name to write")
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise error(f"{path}: is {_kind(info.st_mode)}, not a file; refusing to replace it")
    _check_writable(path, error)
    return path


def check_output_folder(out: str | os.PathLike, force: bool, error: type[UserError] = UserError) -> Path:
    """Before any work: ``out`` can be written as a new folder, or replaced (``force``) because this project
    wrote it and nothing else is in it.

    Raises :class:`FolderExists` for an existing folder without ``force``, ``error`` for the rest.
    """
    out = Path(out)
    _check_names(out, error)
    if os.path.lexists(out) and not out.is_dir():
        raise error(f"{out}: exists and is not a folder")
    if out.is_dir() and out.is_symlink():
        raise error(f"{out}: is a symbolic link to a folder; give the folder itself or a new name")
    if out.is_dir():
        if not force:
            raise FolderExists(f"{out}: the output folder exists")
        _check_ours(out, error)
    _check_writable(out, error)
    return out


def _check_ours(out: Path, error: type[UserError]) -> None:
    """``out`` holds only files this project wrote there, unchanged, as its manifest lists them."""
    manifest = out / MANIFEST
    if not manifest.is_file():
        raise error(f"{out}: not a folder snippet wrote (it has no {MANIFEST}), so it is not replaced; give a "
                    "new output folder, or move this one away")
    try:
        data = loads_json(read_text(manifest, error, limit=1 << 20), str(manifest), error)
        files = data["files"]
        if data.get("format") != MANIFEST_FORMAT or not isinstance(files, dict):
            raise TypeError
    except (KeyError, TypeError):
        raise error(f"{manifest}: not a manifest snippet wrote, so {out} is not replaced") from None
    for entry in sorted(os.listdir(out)):
        if entry == MANIFEST:
            continue
        path = out / entry
        if entry not in files or path.is_symlink() or not path.is_file():
            raise error(f"{out}: holds {entry!r}, which snippet did not write there, so the folder is not "
                        "replaced; move it away first, or give a new output folder")
        if _sha256(path, error) != files[entry]:
            raise error(f"{out}: {entry!r} changed since snippet wrote it, so the folder is not replaced; move it "
                        "away first, or give a new output folder")


def manifest_bytes(files: Mapping[str, bytes]) -> bytes:
    """The manifest of a folder holding ``files``: their names and SHA-256 hashes."""
    data = {"format": MANIFEST_FORMAT, "version": 1,
            "files": {name: hashlib.sha256(files[name]).hexdigest() for name in sorted(files)}}
    return (json.dumps(data, indent=2) + "\n").encode("utf-8")


def write_folder(files: Mapping[str, bytes], out: str | os.PathLike, *, force: bool = False,
                 error: type[UserError] = UserError) -> Path:
    """Write ``files`` and their manifest as the folder ``out``, complete or not at all: into a temporary
    folder beside it, renamed into place when complete. An existing ``out`` is replaced only with ``force``, and
    only if :func:`check_output_folder` finds that this project wrote it."""
    out = Path(out)
    for name in files:
        if name == MANIFEST or "/" in name or name in ("", ".", ".."):
            raise ValueError(f"not a file name for an output folder: {name!r}")
    check_output_folder(out, force, error)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise error(f"{out}: no such folder {parent}")
    prefix = f".{out.name[:48]}."
    try:
        staging = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    except OSError as problem:
        raise error(f"{out}: cannot write here: {problem.strerror or problem}") from None
    try:
        os.chmod(staging, 0o755)  # mkdtemp's 0700 is for secrets, not pictures
        for name, data in files.items():
            (staging / name).write_bytes(data)
        (staging / MANIFEST).write_bytes(manifest_bytes(files))
        if out.exists():
            retired = Path(tempfile.mkdtemp(prefix=prefix + "old.", dir=parent))
            os.rename(out, retired / "old")
            os.rename(staging, out)
            shutil.rmtree(retired, ignore_errors=True)
        else:
            os.rename(staging, out)
    except OSError as problem:
        shutil.rmtree(staging, ignore_errors=True)
        raise error(f"{out}: cannot write: {problem.strerror or problem}; nothing was changed") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return out


def write_file(path: str | os.PathLike, data: bytes, error: type[UserError] = DataError) -> None:
    """Write a file so that readers (and an interrupted run) see all of it or none of it; a full disk or a
    name too long is one ``error`` and leaves the old file as it was."""
    path = check_output_file(path, error)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:48]}.", suffix=".tmp", dir=path.parent)
    except OSError as problem:
        raise error(f"{path}: cannot write: {problem.strerror or problem}") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        # mkstemp makes the file private (0600): give it the mode an ordinary open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as problem:
        Path(tmp).unlink(missing_ok=True)
        raise error(f"{path}: cannot write: {problem.strerror or problem}; the old file (if any) is as it was") \
            from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _check_names(path: Path, error: type[UserError]) -> None:
    """Every name in ``path`` fits the file system (checked where the path first does not exist)."""
    where = _nearest_existing(path)
    try:
        longest = os.pathconf(where, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255
    # the temporary names beside it add a few characters; a name this long is a mistake anyway
    longest = max(16, longest - 16)
    for part in path.parts:
        size = len(os.fsencode(part))
        if size > longest:
            raise error(f"{path}: the name {part[:24]}... is {size} bytes long; at most {longest} fit here")
    if len(os.fsencode(str(path.absolute()))) > 4000:
        raise error(f"{path}: the path is too long")


def _check_writable(path: Path, error: type[UserError]) -> None:
    """The nearest existing folder above ``path`` is a folder this process can create files in (tried)."""
    parent = _nearest_existing(path.parent if str(path.parent) else Path("."))
    if not parent.is_dir():
        raise error(f"{path}: cannot write: {parent} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".snippet-probe.", dir=parent)
    except OSError as problem:
        reason = "it is read-only" if problem.errno in (errno.EROFS, errno.EACCES, errno.EPERM) else \
            (problem.strerror or str(problem))
        raise error(f"{path}: cannot write in {parent}: {reason}") from None
    os.close(fd)
    os.unlink(probe)


def _nearest_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if os.path.lexists(candidate) or candidate == Path(candidate.anchor or "."):
            return candidate
    return Path(".")


def _sha256(path: Path, error: type[UserError]) -> str:
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    except OSError as problem:
        raise error(f"{path}: cannot read: {problem.strerror or problem}") from None
    return digest.hexdigest()


def _kind(mode: int) -> str:
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"
