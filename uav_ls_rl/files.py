# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""User files in and out: the one reader of user files, output checks, atomic output.

Results are written to a temporary name, then renamed into place; every user file is read
by :func:`read_user_file` (YAML by :func:`load_user_yaml`) within :mod:`uav_ls_rl.limits`.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator

from uav_ls_rl.errors import UserError


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it over ``path``.

    On any exception the temporary file is removed, so a reader never sees half a file.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name[:100]}.",
                                   suffix=".tmp" + target.suffix[:20], dir=target.parent)
    except OSError as exc:
        raise UserError(f"{shown_path(path)}: cannot write ({_reason(exc)})") from None
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield tmp_path
        if tmp_path.exists():   # mkstemp makes it 0600; give it the usual permissions
            os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp_path)`` and move the result to ``path`` atomically."""
    with atomic_path(path) as tmp:
        write(tmp)


def read_user_file(path: str | os.PathLike, what: str, max_bytes: int | None = None) -> bytes:
    """The bytes of a user file: the one reader of scenario, parameter and weights files.

    Only a regular file is read (a FIFO, a device or a folder is refused at once, without
    blocking), no larger than ``max_bytes`` (default :data:`limits.MAX_FILE_BYTES`), checked
    before reading. Any failure is a one-line :class:`UserError` naming the file.
    """
    from uav_ls_rl import limits
    cap = limits.MAX_FILE_BYTES if max_bytes is None else max_bytes
    label = shown_path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise UserError(f"{label}: no such {what}") from None
    except OSError as exc:
        raise UserError(f"{label}: cannot read {what} ({_reason(exc)})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise UserError(f"{label}: not a regular file, cannot be a {what}")
        if info.st_size > cap:
            raise UserError(f"{label}: {what} of {info.st_size:,} bytes is above the limit "
                            f"of {cap:,} bytes")
        chunks, size = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, cap + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > cap:
                raise UserError(f"{label}: {what} is above the limit of {cap:,} bytes")
        return b"".join(chunks)
    except OSError as exc:
        raise UserError(f"{label}: cannot read {what} ({_reason(exc)})") from None
    finally:
        os.close(fd)


def load_user_yaml(path: str | os.PathLike, what: str) -> Any:
    """Parse a user YAML file with ``yaml.safe_load`` within the limits of :mod:`limits`.

    Nesting deeper than ``MAX_YAML_DEPTH`` and documents that describe more than
    ``MAX_YAML_NODES`` nodes once aliases are expanded (a "billion laughs") are refused
    from the event stream, before any node is built.
    """
    label = shown_path(path)
    try:
        text = read_user_file(path, what).decode("utf-8")
    except UnicodeDecodeError:
        raise UserError(f"{label}: {what} is not UTF-8 text") from None
    return parse_user_yaml(text, label)


def parse_user_yaml(text: str, label: str) -> Any:
    """``yaml.safe_load`` of user text (a file, a ``--set`` value) within the YAML limits."""
    import yaml

    try:
        _check_yaml_events(yaml.parse(text, Loader=yaml.SafeLoader), label)
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise UserError(f"{label}: not valid YAML{where}") from None
    except ValueError:   # an integer of more digits than Python converts
        raise UserError(f"{label}: holds a number too long to read") from None


def _check_yaml_events(events, label: str) -> None:
    """Bound nesting depth and alias-expanded size over a stream of YAML parse events."""
    import yaml

    from uav_ls_rl import limits
    sizes: dict[str, int] = {}       # anchor -> expanded node count
    stack: list[list] = []           # open collections: [expanded count, anchor]
    total = 0

    def add(count: int) -> None:
        nonlocal total
        total += count
        if stack:
            stack[-1][0] += count
        if total > limits.MAX_YAML_NODES:
            raise UserError(f"{label}: more than {limits.MAX_YAML_NODES:,} YAML nodes "
                            f"(aliases counted expanded)")

    for event in events:
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if len(stack) >= limits.MAX_YAML_DEPTH:
                raise UserError(f"{label}: YAML nested deeper than {limits.MAX_YAML_DEPTH} "
                                f"levels")
            add(1)
            stack.append([1, event.anchor])
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            count, anchor = stack.pop()
            if stack:   # the parent already counted this collection's own node
                stack[-1][0] += count - 1
            if anchor is not None:
                sizes[anchor] = count
        elif isinstance(event, yaml.ScalarEvent):
            add(1)
            if event.anchor is not None:
                sizes[event.anchor] = 1
        elif isinstance(event, yaml.AliasEvent):
            add(sizes.get(event.anchor, 1))


def check_writable(path: str | os.PathLike, what: str, folder: bool = False) -> None:
    """Refuse, before any work, an output ``path`` that cannot be written.

    The path must not be a folder, a FIFO or a device (or, with ``folder``, must be a
    folder if it exists); its nearest existing ancestor must be a folder in which a file
    can be created (tried for real, so that permissions, read-only mounts and quotas all
    count).
    """
    label = shown_path(path)
    target = Path(path)
    try:
        if target.exists():
            if folder and not target.is_dir():
                raise UserError(f"{label}: {what} exists and is not a folder")
            if not folder and target.is_dir():
                raise UserError(f"{label}: {what} is a folder, not a file")
            if not folder and not target.is_file():
                raise UserError(f"{label}: {what} exists and is not a regular file (a FIFO "
                                f"or a device)")
        probe = target if folder and target.is_dir() else target.parent
        while not probe.exists():
            probe = probe.parent
        if not probe.is_dir():
            raise UserError(f"{label}: cannot write {what}: {shown_path(probe)} is not a folder")
        with tempfile.TemporaryFile(dir=probe):
            pass
        if len(os.fsencode(target.name)) > os.pathconf(probe, "PC_NAME_MAX") - 16:
            raise UserError(f"{label}: cannot write {what}: file name too long")
    except OSError as exc:
        raise UserError(f"{label}: cannot write {what} ({_reason(exc)})") from None


def shown_path(path: str | os.PathLike) -> str:
    """A path for an error message, cut to a readable length."""
    text = os.fsdecode(path)
    return text if len(text) <= 160 else text[:80] + "..." + text[-60:]


def _reason(exc: OSError) -> str:
    return exc.strerror or exc.__class__.__name__


def load_torch_file(path: str | os.PathLike, what: str, max_bytes: int) -> Any:
    """``torch.load(weights_only=True)`` of a user file read by :func:`read_user_file`."""
    import io

    import torch

    data = read_user_file(path, what, max_bytes)
    try:
        return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any failure to unpickle is a corrupt file
        raise UserError(f"{shown_path(path)}: not a readable {what} (corrupt or not written "
                        f"by torch.save: {exc.__class__.__name__})") from None


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike, what: str) -> Iterator[None]:
    """Hold ``folder/.lock`` exclusively (``flock``) or raise a UserError naming its holder.

    The kernel releases the lock when its process dies, so a lock left by a killed run is
    taken over by the next one; the file holds the holder's PID for the message and is
    removed on release (with the folders the lock made, those that stayed empty).
    """
    import fcntl

    lock_path = Path(folder) / ".lock"
    created = [p for p in (Path(folder), *Path(folder).parents) if not p.exists()]
    while True:
        try:
            Path(folder).mkdir(parents=True, exist_ok=True)
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            raise UserError(f"{shown_path(folder)}: cannot lock {what} ({_reason(exc)})") \
                from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise UserError(f"{shown_path(folder)}: {what} is in use by another run (PID "
                            f"{holder[:12]}); wait for it to end or choose another "
                            f"folder") from None
        try:   # the holder before us may have removed the file we locked: lock the new one
            same = os.path.samestat(os.fstat(fd), os.stat(lock_path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        with contextlib.suppress(OSError):
            lock_path.unlink()
        os.close(fd)
        for made in created:   # folders made only for the lock go when nothing was written
            with contextlib.suppress(OSError):
                made.rmdir()
