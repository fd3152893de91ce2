"""All-or-nothing file writes: a set of files replaced together, or not at all.

``Transaction(journal_dir)`` collects the new contents of any number of files
(``stage(path, data)``), then ``commit()``:

1. the journal ``<journal_dir>/.ssmm-transaction.json`` lists the entries, state
   ``"prepared"``, and is fsync'ed;
2. every new file is written and fsync'ed beside its target (``.<name>.txn-<id>.new``),
   and every existing target is hard-linked (or copied) to ``.<name>.txn-<id>.old``;
3. each new file is renamed over its target (``os.replace``, atomic per file);
4. the journal's state becomes ``"committed"``; backups and the journal are removed.

An exception at any point before 4 (a failed write, a full disk, SIGINT/SIGTERM
raised as an exception) rolls every target back to its old content with signals
blocked, and re-raises with ``exc.ssmm_note`` set ("rolled back N file(s)").  A
process killed outright leaves the journal behind: ``recover(journal_dir)`` (called
by every later writer and loader of that folder) rolls a ``prepared`` journal back
and finishes a ``committed`` one.  ``fcntl.flock`` on the folder serialises
transactions and recoveries on it.

Used by ``ssmm regenerate`` and ``identify --apply`` (ssmm/io.py ``regenerate``), and for
every output folder; ``write_folder`` commits what a function writes into a folder (a
report) the same way.

``HOOK`` (tests): called as ``HOOK("rename", k)`` before the k-th rename (0-based)
and ``HOOK("write", k)`` before the k-th staged write; ``ROLLBACK`` False skips the
in-process rollback (simulates a hard kill, leaving the journal for ``recover``).
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
import signal
import sys
import tempfile
import uuid
from pathlib import Path

from .errors import UsageError

JOURNAL = ".ssmm-transaction.json"
HOOK = None
ROLLBACK = True


INPUTS: dict[tuple[int, int], str] = {}     # (device, inode) -> what: files this command reads


def protect(path: Path, what: str) -> None:
    """Refuse from now on every write over ``path`` (the same file by any name: a hard or a
    symbolic link too): it is an input of the running command (ssmm/cli.py)."""
    with contextlib.suppress(OSError):
        st = os.stat(path)
        INPUTS[(st.st_dev, st.st_ino)] = what


def check_not_input(path: Path) -> None:
    """OutputOverInput when ``path`` is a protected input (nothing is written then)."""
    if not INPUTS:
        return
    try:
        st = os.stat(path)
    except OSError:
        return
    what = INPUTS.get((st.st_dev, st.st_ino))
    if what is not None:
        raise OutputOverInput(f"{path}: is the {what} this command reads; not overwritten (choose another output)")


class OutputOverInput(UsageError):
    """A write that would replace an input of the command: one line, exit 2."""


@contextlib.contextmanager
def named(path: Path):
    """An OSError without a file name (a full disk during write or fsync) gets ``path``'s:
    every message names the file it was about."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None:
            raise type(exc)(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write a file by a temporary file beside it and a rename (readers see old or new)."""
    path = Path(path)
    check_not_input(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = data if isinstance(data, bytes) else data.encode("utf-8")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with named(path), os.fdopen(fd, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def signals_blocked():
    """SIGINT/SIGTERM held back (delivered on exit) in the main thread."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    except (ValueError, OSError, AttributeError):   # pragma: no cover - not the main thread / platform
        old = None
    try:
        yield
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def folder_lock(folder: Path):
    """An exclusive lock on folder (created if needed) for the duration: flock on the
    folder itself, so no lock file is left in it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def _fsync_dir(folder: Path):
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _unlink(p):
    with contextlib.suppress(FileNotFoundError):
        os.unlink(p)


class Transaction:
    def __init__(self, journal_dir: Path):
        self.journal_dir = Path(journal_dir)
        self.files: dict[Path, bytes] = {}

    def stage(self, path: Path, data: str | bytes):
        check_not_input(Path(path))
        self.files[Path(path)] = data if isinstance(data, bytes) else data.encode("utf-8")

    def commit(self) -> list[Path]:
        """Replace every staged file whose content differs; returns the paths replaced."""
        with folder_lock(self.journal_dir):
            recover(self.journal_dir, locked=True)
            return self._commit()

    def _commit(self) -> list[Path]:
        tid = uuid.uuid4().hex[:12]
        entries = []
        for path, data in sorted(self.files.items()):
            if path.is_dir():
                raise IsADirectoryError(errno.EISDIR, "is a folder, expected a file", str(path))
            if path.is_file() and path.read_bytes() == data:
                continue
            entries.append({"target": str(path), "new": str(path.with_name(f".{path.name}.txn-{tid}.new")),
                            "old": str(path.with_name(f".{path.name}.txn-{tid}.old")),
                            "existed": path.exists()})
        if not entries:
            return []
        journal = self.journal_dir / JOURNAL
        state = {"id": tid, "state": "prepared", "entries": entries}
        try:
            write_atomic(journal, json.dumps(state, indent=1))   # first: a kill while staging is cleaned up
            for k, e in enumerate(entries):
                if HOOK:
                    HOOK("write", k)
                target = Path(e["target"])
                target.parent.mkdir(parents=True, exist_ok=True)
                with named(target), open(e["new"], "wb") as fh:
                    fh.write(self.files[target])
                    fh.flush()
                    os.fsync(fh.fileno())
                os.chmod(e["new"], 0o644)
                if e["existed"]:
                    try:
                        os.link(target, e["old"])
                    except OSError:
                        shutil.copy2(target, e["old"] + ".tmp")
                        os.replace(e["old"] + ".tmp", e["old"])
            for d in {Path(e["target"]).parent for e in entries}:
                _fsync_dir(d)
            for k, e in enumerate(entries):
                if HOOK:
                    HOOK("rename", k)
                os.replace(e["new"], e["target"])
            state["state"] = "committed"
            write_atomic(journal, json.dumps(state, indent=1))
        except BaseException as exc:
            if ROLLBACK:
                with signals_blocked():
                    n = _rollback(entries)
                    _unlink(journal)
                with contextlib.suppress(Exception):
                    exc.ssmm_note = f"rolled back {n} file(s); nothing changed"
            raise
        if HOOK:
            HOOK("finish", 0)
        with signals_blocked():
            _finish(entries)
            _unlink(journal)
        return [Path(e["target"]) for e in entries]


def write_folder(folder: Path, render) -> list[Path]:
    """The files ``render(tmp)`` writes, committed into ``folder`` as one transaction:
    rendered in a hidden folder beside it (removed in any case), then all or nothing.  A
    folder that did not exist before is not left behind (empty) by a failure."""
    folder = Path(folder)
    existed = folder.exists()
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.tmp-", dir=folder.parent))
    try:
        try:
            render(tmp)
        except OSError as exc:            # named by its final path, not the hidden folder's
            name = str(exc.filename or "")
            if name.startswith(str(tmp)):
                raise type(exc)(exc.errno, exc.strerror or str(exc), str(folder) + name[len(str(tmp)):]) from exc
            raise
        tx = Transaction(folder)
        for f in sorted(tmp.rglob("*")):
            if f.is_file():
                tx.stage(folder / f.relative_to(tmp), f.read_bytes())
        return tx.commit()
    except BaseException:
        if not existed:
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _rollback(entries) -> int:
    n = 0
    for e in entries:
        target, new, old = Path(e["target"]), Path(e["new"]), Path(e["old"])
        if e["existed"]:
            if old.exists():
                if target.exists() and os.path.samefile(old, target):
                    os.unlink(old)          # not renamed yet (rename(2) of two links is a no-op)
                else:
                    os.replace(old, target)
                    n += 1
        elif not new.exists() and target.exists() and not target.is_dir():
            os.unlink(target)                 # created by the rename: remove it again
            n += 1
        _unlink(new)
        _unlink(str(old) + ".tmp")
    return n


def _finish(entries):
    for e in entries:
        _unlink(e["old"])
        _unlink(e["new"])
        _unlink(e["old"] + ".tmp")


def pending(journal_dir: Path) -> bool:
    return (Path(journal_dir) / JOURNAL).is_file()


def recover(journal_dir: Path, locked: bool = False) -> str | None:
    """Complete or roll back a transaction a killed process left in journal_dir.
    Returns a one-line note of what was done, or None when nothing was pending."""
    journal = Path(journal_dir) / JOURNAL
    if not journal.is_file():
        return None
    if not locked:
        with folder_lock(journal_dir):
            return recover(journal_dir, locked=True)
    try:
        state = json.loads(journal.read_text(encoding="utf-8"))
        entries = state["entries"]
    except (OSError, ValueError, KeyError, TypeError):
        _unlink(journal)                  # written atomically, so unreadable means not ours
        return None
    with signals_blocked():
        if state.get("state") == "committed":
            _finish(entries)
            note = f"{journal_dir}: finished an interrupted write of {len(entries)} file(s)"
        else:
            n = _rollback(entries)
            note = f"{journal_dir}: rolled back an interrupted write ({n} file(s) restored)"
        _unlink(journal)
    print(f"ssmm: note: {note}", file=sys.stderr)
    return note
