"""Output folders written as transactions: the old folder stays whole until the new one is complete.

A command that writes a folder (``build --out``, ``config --out``, ``sweep --out``) writes every
file into a *staging* folder beside the target, checks it, and only then swaps it in:

1. recover: finish or undo any earlier transaction on the same target that was killed;
2. stage: the command writes into ``PARENT/.NAME.vinedesign-staging`` (same filesystem, so the
   swap is a rename); any error removes the staging folder and leaves the target untouched;
3. carry: entries of the target that this command does not own (a ``cal.json`` or a
   ``controller/`` folder a user keeps beside a build) are moved into the staging folder, after
   their names are written to a journal ``PARENT/.NAME.vinedesign-journal.json``;
4. swap: one atomic ``renameat2(RENAME_EXCHANGE)`` where the kernel and filesystem offer it,
   otherwise the rename dance ``target -> .NAME.vinedesign-backup``, ``staging -> target``;
5. clean: the old folder and the journal are deleted.

A kill at any moment leaves either the old folder whole, the new folder whole, or (between the
two renames of the dance) the old folder whole under the backup name; the next transaction on
that target (or :func:`recover`) puts it back, returns carried entries and deletes the leftovers.
Which entries a command *owns* (replaces or removes) is: every name it writes into the staging
folder, plus the names ``old_owned(target)`` lists from the previous output (a build's manifest
lists its files, so a part that no longer exists does not leave a stale STL). An owned name that
is a folder in the target where the command writes a file (or the reverse) is refused rather
than deleted: a path in the way is an error, not something to clear.

Transactions on folders of the same parent are serialised with ``flock`` on the parent folder.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import os
import shutil
import stat
import time
from pathlib import Path
from typing import Callable, Iterable, Iterator

from vinedesign.errors import InputError
from vinedesign.limits import check_path_length

STAGING_SUFFIX = ".vinedesign-staging"
BACKUP_SUFFIX = ".vinedesign-backup"
JOURNAL_SUFFIX = ".vinedesign-journal.json"
#: How long a transaction waits for another one on the same parent folder before giving up (s).
LOCK_WAIT_S = 600.0

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _step(name: str) -> None:
    """A named point of the commit; tests replace this to simulate a kill between steps."""


def _paths(target: Path) -> tuple[Path, Path, Path]:
    parent, name = target.parent, target.name
    return (parent / f".{name}{STAGING_SUFFIX}", parent / f".{name}{BACKUP_SUFFIX}",
            parent / f".{name}{JOURNAL_SUFFIX}")


def _exists(p: Path) -> bool:
    return os.path.lexists(p)


def _remove(p: Path) -> None:
    """Delete a file, link or folder tree if it is there."""
    if not _exists(p):
        return
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    else:
        p.unlink()


def _fsync_dir(p: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(p, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_tree(root: Path) -> None:
    """Flush every file and folder under ``root`` to disk (so a power cut after the swap finds them)."""
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            p = os.path.join(dirpath, f)
            if os.path.islink(p):
                continue
            fd = os.open(p, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        _fsync_dir(Path(dirpath))


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically with ``renameat2(RENAME_EXCHANGE)``; False where that is not offered."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(a), None, str(b))


def _read_journal(journal: Path) -> list[str]:
    try:
        names = json.loads(journal.read_text(encoding="utf-8"))["carried"]
        return [n for n in names if isinstance(n, str) and "/" not in n and n not in ("", ".", "..")]
    except (OSError, ValueError, KeyError, TypeError):
        return []


def recover(target: str | Path) -> None:
    """Finish or undo a transaction on ``target`` that was killed, and delete its leftovers.

    The rules cover every point a kill can hit: a missing target with a backup gets the backup
    back (the old folder); carried entries still in the staging folder go back to the target;
    then the staging folder, the backup and the journal are deleted.
    """
    target = _resolve(target)
    staging, backup, journal = _paths(target)
    carried = _read_journal(journal)
    if not _exists(target) and _exists(backup):
        os.rename(backup, target)
    if _exists(staging):
        if _exists(target):
            for n in carried:
                if _exists(staging / n) and not _exists(target / n):
                    os.rename(staging / n, target / n)
        _remove(staging)
    _remove(backup)
    _remove(journal)
    _remove(journal.with_name(journal.name + ".tmp"))
    _fsync_dir(target.parent)


def _resolve(target: str | Path) -> Path:
    p = Path(os.path.abspath(os.fspath(target)))
    if p.is_symlink():
        p = p.resolve()
    return p


def _kind(p: Path) -> str:
    st = os.lstat(p)
    return "folder" if stat.S_ISDIR(st.st_mode) else "file"


def check_target(target: str | Path, what: str = "--out") -> Path:
    """The absolute target folder, or :class:`InputError` if it cannot be one (a file, the working folder)."""
    raw = os.fspath(target)
    if not raw.strip():
        raise InputError(f"{what} {raw!r}: empty path; valid: the path of an output folder")
    if "\x00" in raw:
        raise InputError(f"{what} {raw!r}: a path cannot contain a NUL character; valid: the path of an output folder")
    check_path_length(what, raw)  # before any stat: a name over 255 bytes is ENAMETOOLONG
    p = _resolve(raw)
    if p.parent == p:
        raise InputError(f"{what} {raw}: the root folder cannot be an output folder; valid: a folder of its own")
    cwd = Path(os.path.abspath(os.getcwd()))
    if p == cwd or p in cwd.parents:
        raise InputError(f"{what} {raw}: the output folder is replaced as a whole when the command finishes, so it "
                         "cannot be the current folder or one that holds it; valid: a folder of its own, e.g. out")
    if _exists(p) and not p.is_dir():
        raise InputError(f"{what} {raw}: is a file, not a folder; valid: a folder (it is created if missing)")
    return p


@contextlib.contextmanager
def _locked(parent: Path, what: str, raw: str) -> Iterator[None]:
    try:
        fd = os.open(parent, os.O_RDONLY | os.O_DIRECTORY)
    except OSError as exc:
        raise InputError(f"{what} {raw}: cannot open the folder {parent} ({exc.strerror}); "
                         "valid: an output folder in a readable, writable folder") from None
    try:
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise InputError(f"{what} {raw}: another vinedesign command has been writing into {parent} "
                                     f"for over {LOCK_WAIT_S:g} s; valid: wait for it, or another folder") from None
                time.sleep(0.05)
        yield
    finally:
        os.close(fd)


def _refuse(what: str, raw: str, exc: OSError, step: str) -> InputError:
    reason = exc.strerror or str(exc)
    where = f" ({exc.filename})" if exc.filename else ""
    return InputError(f"{what} {raw}: cannot {step}: {reason}{where}; nothing was changed; "
                      "valid: a writable folder with room for the output")


@contextlib.contextmanager
def transaction(target: str | Path, what: str = "--out",
                old_owned: Callable[[Path], Iterable[str]] | None = None) -> Iterator[Path]:
    """Yield an empty staging folder; when the block ends without an error, swap it in as ``target``.

    ``what`` names the option in messages. ``old_owned(target)`` lists the names of the old
    output that this command replaces even when it does not write them again. On an error in the
    block, or in the swap, the staging folder is deleted, the target is left as it was, and an
    ``OSError`` becomes an :class:`InputError` (exit 2) naming the path and the reason.
    """
    raw = os.fspath(target)
    target = check_target(target, what)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _refuse(what, raw, exc, "create the folder that holds it") from None
    staging, backup, journal = _paths(target)
    with _locked(target.parent, what, raw):
        try:
            recover(target)
        except OSError as exc:
            raise _refuse(what, raw, exc, "clean up an earlier interrupted write") from None
        try:
            os.mkdir(staging)
        except OSError as exc:
            raise _refuse(what, raw, exc, "create a staging folder beside it") from None
        if _exists(target) and os.stat(target).st_dev != os.stat(staging).st_dev:
            _remove(staging)
            raise InputError(f"{what} {raw}: is a mount point, so it cannot be swapped for a new folder; "
                             "valid: a folder inside it")
        try:
            yield staging
            _commit(target, staging, backup, journal, old_owned, what, raw)
        except OSError as exc:
            _undo(target)
            raise _refuse(what, raw, exc, "write the output") from None
        except BaseException:
            _undo(target)
            raise


def _undo(target: Path) -> None:
    with contextlib.suppress(OSError):
        recover(target)


def _commit(target: Path, staging: Path, backup: Path, journal: Path,
            old_owned: Callable[[Path], Iterable[str]] | None, what: str, raw: str) -> None:
    new = set(os.listdir(staging))
    carried: list[str] = []
    if _exists(target):
        owned = set(new)
        if old_owned is not None:
            owned |= {n for n in old_owned(target) if isinstance(n, str) and "/" not in n}
        for n in sorted(os.listdir(target)):
            if n in new and _kind(target / n) != _kind(staging / n):
                raise InputError(f"{what} {raw}: {target / n} is a {_kind(target / n)} where the output writes a "
                                 f"{_kind(staging / n)}; nothing was changed; valid: move it out of the way")
            if n not in owned:
                carried.append(n)
    _step("staged")
    _fsync_tree(staging)
    _step("synced")
    if carried:
        tmp = journal.with_name(journal.name + ".tmp")
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump({"target": str(target), "carried": carried}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, journal)
        _fsync_dir(target.parent)
        _step("journal")
        for n in carried:
            os.rename(target / n, staging / n)
            _step("carried")
    if not _exists(target):
        os.rename(staging, target)
        _step("swapped")
    elif _exchange(staging, target):
        _step("swapped")
        _fsync_dir(target.parent)
        _remove(staging)
    else:
        os.rename(target, backup)
        _step("backed-up")
        os.rename(staging, target)
        _step("swapped")
        _fsync_dir(target.parent)
        _remove(backup)
    _step("cleaned")
    _remove(journal)
    _fsync_dir(target.parent)


def write_file_atomic(path: str | Path, data: bytes, what: str) -> Path:
    """Write one file through a temporary name beside it and a rename; :class:`InputError` if it cannot be.

    ``what`` names the option in messages (e.g. ``--out``). A folder in the way is refused.
    """
    raw = os.fspath(path)
    if not raw.strip() or "\x00" in raw:
        raise InputError(f"{what} {raw!r}: not a usable file path; valid: the path of a file to write")
    check_path_length(what, raw)
    p = Path(os.path.abspath(raw))
    if p.is_dir():
        raise InputError(f"{what} {raw}: is a folder; valid: the path of a file to write")
    tmp = p.with_name(f".{p.name}.vinedesign-tmp")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise _refuse(what, raw, exc, "write the file") from None
    return p
