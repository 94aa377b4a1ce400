"""One run at a time per cache key: :class:`KeyLock` (an OS lock on a lock file that is
never written through a link, removed by its exclusive holder on release).

The exclusive lock is the ``filelock`` library's descriptor lock (``flock`` on POSIX,
``LockFileEx`` on Windows) taken on the descriptor this module opened itself with
O_NOFOLLOW, so the link checks and the holder's record stay ours. ``filelock`` has no shared
descriptor lock (its ReadWriteLock is an SQLite database, which would lose both): the
shared lock is ``flock(LOCK_SH)`` where the OS has it and, where it has not (Windows), the
exclusive lock, so that runs reading the same key there take turns instead of overlapping."""
from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
from pathlib import Path

import filelock

from pipeline.cache.files import open_new_or_plain, read_marker, safe_dir

def _flock_shared():
    """A non-blocking shared lock of a descriptor (True when taken), or None where the OS
    has no ``flock`` (the shared lock is then the exclusive one; see the module doc)."""
    try:
        import fcntl
    except ImportError:
        return None

    def take(fd) -> bool:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True

    return take


_SHARED = _flock_shared()


# --- one run at a time per key ------------------------------------------------------
class KeyLock:
    """An exclusive (or shared) lock on one cache key between processes (the ``filelock``
    library's OS lock on ``ROOT/locks/<key>.lock``), held while a run computes that key's stage and writes its
    sweep file or entry. The holder writes who it is (pid, host, stage, scene, start time)
    into the lock file, so a run that has to wait can say which run holds the key. The
    kernel drops the lock when its holder exits or is killed: a crashed run never leaves a
    stale lock behind.

    The lock file is created with O_CREAT | O_EXCL | O_NOFOLLOW (or opened with O_NOFOLLOW
    and checked to be a plain file): a link planted at its name is refused, never written
    through. An exclusive holder removes the file when it releases the lock; whoever then
    gets the lock on the removed file sees that the name now means another file (or none)
    and tries again, so removing never lets two holders in.

    ``acquire(wait=True, on_wait=callback, timeout=None)``: with wait, block until the
    lock is free, calling ``on_wait(holder)`` once (holder: the dict the holder wrote, or
    {} if unreadable) before blocking; timeout (s) raises :class:`KeyBusy` after that long.
    With wait=False a held key raises :class:`KeyBusy` at once. ``shared=True``: a shared
    lock (many holders; an exclusive one waits for all) that records no holder."""

    def __init__(self, path: Path, info: dict, shared: bool = False):
        self.path = Path(path)
        self.info = dict(info)
        self.shared = bool(shared)
        self._fd = None

    def holder(self) -> dict:
        return read_marker(self.path)

    def _open_locked(self):
        """(fd, True) with the lock taken on the file the name still means, (fd, False)
        when the lock is held by another."""
        while True:
            shared = self.shared and _SHARED is not None
            fd = open_new_or_plain(self.path, os.O_RDONLY if shared else os.O_RDWR)
            try:
                got = _SHARED(fd) if shared else filelock.lock_descriptor(fd, blocking=False)
            except BaseException:
                os.close(fd)
                raise
            if not got:
                return fd, False
            if self._same_file(fd):
                return fd, True
            os.close(fd)               # removed or replaced meanwhile: take the new one

    def _same_file(self, fd) -> bool:
        try:
            a, b = os.fstat(fd), os.lstat(self.path)
        except FileNotFoundError:
            return False
        return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)

    def acquire(self, wait: bool = True, on_wait=None, timeout: float | None = None) -> "KeyLock":
        import socket
        import time

        safe_dir(self.path.parent)
        fd, got = self._open_locked()
        if not got:
            holder = self.holder()
            os.close(fd)
            if not wait:
                raise KeyBusy(self.path, holder) from None
            if on_wait is not None:
                on_wait(holder)
            t0 = time.monotonic()
            while True:
                fd, got = self._open_locked()
                if got:
                    break
                os.close(fd)
                if timeout is not None and time.monotonic() - t0 > timeout:
                    raise KeyBusy(self.path, holder) from None
                time.sleep(0.05)
        self._fd = fd
        if not self.shared:
            info = dict(self.info, pid=os.getpid(), host=socket.gethostname(),
                        since_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)          # (os.pwrite is POSIX only)
            os.write(fd, json.dumps(info).encode())
        return self

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                if not self.shared and self._same_file(fd):
                    with contextlib.suppress(OSError):
                        os.unlink(self.path)      # while still held: see the class doc
            finally:
                with contextlib.suppress(OSError):  # closing the descriptor drops it anyway
                    filelock.unlock_descriptor(fd)
                os.close(fd)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self):
        return self if self._fd is not None else self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False


class KeyBusy(RuntimeError):
    """Another run holds a cache key (the message says which run and since when)."""

    def __init__(self, path, holder: dict):
        self.holder = holder
        super().__init__(f"{path}: another run holds this cache key: {describe_holder(holder)}")


def describe_holder(holder: dict) -> str:
    """One line naming the run that holds a key (from the lock file's record)."""
    if not holder:
        return "a run that has not said who it is"
    return (f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, computing stage "
            f"{holder.get('stage', '?')!s} of scene {holder.get('scene', '?')!s} since {holder.get('since_utc', '?')}")


__all__ = ["KeyLock", "KeyBusy", "describe_holder"]
