"""One writer per output: a lock file beside it, naming the run that holds it.

A run that writes ``pile.zarr`` (or ``pile.nc``, or a sweep's ``sweep.nc``) first takes the lock
``pile.zarr.lock``: an exclusive ``flock`` on that file, which holds the process id, the host and
the start time of the holder. A second run finds the lock taken and refuses in one line naming
the holder. The kernel releases a ``flock`` when its process ends, however it ends, so the lock
file a killed run left behind is recognised as stale (nobody holds the lock) and taken over.
Where the file system cannot lock files, the recorded process id is checked instead (a lock of
a process that no longer runs on this host is stale). The holder removes the file when it is
done.
"""

from __future__ import annotations

import errno
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from grainflow.errors import ScenarioError

__all__ = ["check_free", "hold", "lock_path"]

_NO_LOCKS = {errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS}


def lock_path(out: str | Path) -> Path:
    """The lock file of the output ``out``: ``out`` with ``.lock`` added to its name."""
    out = Path(out)
    return out.with_name(out.name + ".lock")


def _holder_text() -> str:
    stamp = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    return f"pid {os.getpid()} on {socket.gethostname()}, started {stamp}"


def _read(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return os.read(fd, 4096).decode("utf-8", "replace").strip()
    except OSError:
        return ""


def _alive_elsewhere(text: str) -> bool:
    """Whether the holder a lock file names may still run (used where ``flock`` is missing)."""
    parts = text.split()
    if len(parts) < 4 or parts[0] != "pid" or not parts[1].isdigit():
        return False
    pid, host = int(parts[1]), parts[3].rstrip(",")
    if host != socket.gethostname():
        return True  # another machine's process cannot be checked: assume it runs
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _busy(out: Path, holder: str) -> ScenarioError:
    who = holder or "a run that did not say who it is"
    return ScenarioError(
        f"{out} is being written by another run ({who}; lock {lock_path(out).name}); wait for "
        "it to end or stop it"
    )


def check_free(out: str | Path) -> None:
    """Refuse, in one line, an output that a live run holds; change nothing on disk."""
    import fcntl

    out = Path(out)
    path = lock_path(out)
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return  # no lock file (or none we can read): :func:`hold` decides
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise _busy(out, _read(fd)) from None
        except OSError:
            return
        fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextmanager
def hold(out: str | Path) -> Iterator[str]:
    """Hold the lock of ``out`` for a block; yield the stale holder taken over (``""``: none).

    Raises
    ------
    ScenarioError
        If another live run holds the lock (one line naming it), or the lock file cannot be
        made.
    """
    import fcntl

    out = Path(out)
    path = lock_path(out)
    fd = -1
    held = False  # a signal may come at any point: the lock file is removed if it is ours
    try:
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise ScenarioError(f"{out}: cannot make the lock file {path.name} "
                                    f"({exc.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise _busy(out, _read(fd)) from None
            except OSError as exc:
                if exc.errno not in _NO_LOCKS:
                    raise ScenarioError(f"{out}: cannot lock {path.name} "
                                        f"({exc.strerror})") from None
                holder = _read(fd)  # no locks here: the holder's process id decides
                if _alive_elsewhere(holder):
                    raise _busy(out, holder) from None
            held = True
            if _same(fd, path):  # not removed (and made again) by its last holder meanwhile
                break
            held = False
            os.close(fd)
            fd = -1
        stale = _read(fd)
        try:
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, (_holder_text() + "\n").encode())
        except OSError as exc:
            raise ScenarioError(f"{out}: cannot write the lock file {path.name} "
                                f"({exc.strerror})") from None
        yield stale
    finally:
        if held and _same(fd, path):
            try:
                path.unlink()
            except OSError:
                pass
        if fd >= 0:
            os.close(fd)


def _same(fd: int, path: Path) -> bool:
    """Whether the open file ``fd`` is the file at ``path``."""
    try:
        return os.path.samestat(os.fstat(fd), os.stat(path))
    except OSError:
        return False
