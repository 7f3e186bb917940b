"""How much memory a run needs, how much this process may have, and notices of large runs.

A layer is one float64 field on the grid's nodes (8 bytes a node). A run holds about
:data:`RUN_LAYERS` layers at once (the state, the tentative step, the model's work arrays, the
expressions' temporaries, the frame being written), plus two layers per saved frame when its
frames are kept in memory until the end (a netCDF result, or none). Measured peaks, with
``/usr/bin/time -f %M grainflow run ... -o OUT`` less the 228 MB of a 51-node run: 13.3 layers
(``discrete``, 1-D, 10^7 nodes, 2 frames, ``.nc``), 15.3 (``hk``, same), 14.6 (``hk``, ``.zarr``),
17.3 (``discrete``, 2-D, 2001^2 nodes, 2 frames, ``.nc``), 15.5 (same, ``.zarr``).

The memory this process may still use is the smallest of what the machine has free
(``MemAvailable``), what is left under an address-space or data limit (``ulimit -v``,
``ulimit -d``) and what is left under the container's memory limit (cgroup ``memory.max``).
A grid whose run cannot fit is refused before anything is allocated, in one line such as
``n = 10**9 needs 7.5 GiB per layer, 119 GiB for a run; this machine has 23 GiB``.

Commands print notices (the size of a large grid, the estimated time of a long run) through
:func:`notify`, which does nothing unless a listener is installed (:func:`listen`).
"""

from __future__ import annotations

import math
import os
import resource
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = [
    "FRAME_LAYERS",
    "LARGE_NODES",
    "RUN_LAYERS",
    "Memory",
    "available",
    "check_run",
    "count_text",
    "listen",
    "notify",
    "size_text",
]

#: Layers a run holds at once, besides the frames it keeps (see the module notes).
RUN_LAYERS = 16
#: Layers per frame kept in memory (``u`` and ``v``).
FRAME_LAYERS = 2
#: A grid of at least this many nodes is announced before it is set up.
LARGE_NODES = 10**7

_listeners: list[Callable[[str], None]] = []


def notify(message: str) -> None:
    """Pass a one-line notice to the installed listeners (none: nothing happens)."""
    for listener in list(_listeners):
        listener(message)


@contextmanager
def listen(listener: Callable[[str], None]) -> Iterator[None]:
    """Send the notices of a block to ``listener`` (the command line prints them)."""
    _listeners.append(listener)
    try:
        yield
    finally:
        _listeners.remove(listener)


def size_text(nbytes: float) -> str:
    """``"7.5 GiB"``, ``"763 MiB"``, ``"12 kiB"``: bytes for people."""
    for unit, scale in (("EiB", 2**60), ("PiB", 2**50), ("TiB", 2**40), ("GiB", 2**30),
                        ("MiB", 2**20), ("kiB", 2**10)):
        if nbytes >= scale:
            value = nbytes / scale
            text = f"{value:.2g}" if value < 10 else f"{value:.0f}" if value < 1000 \
                else f"{value:.3g}"
            return f"{text} {unit}"
    return f"{int(nbytes)} bytes"


def count_text(n: int) -> str:
    """An integer as written in a scenario: ``10**9`` for a large power of ten, else digits."""
    if n >= 10**6:
        k = round(math.log10(n))
        if 10**k == n:
            return f"10**{k}"
    return str(n)


class Memory:
    """What this process may still allocate, and what limits it.

    Attributes
    ----------
    free
        Bytes that can still be allocated.
    text
        The limit in words, e.g. ``"this machine has 23 GiB (21 GiB free)"``.
    """

    def __init__(self, free: int, text: str) -> None:
        self.free = free
        self.text = text


def _meminfo() -> dict[str, int]:
    out: dict[str, int] = {}
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            key, _, rest = line.partition(":")
            parts = rest.split()
            if parts and parts[0].isdigit():
                out[key] = int(parts[0]) * 1024
    except OSError:
        pass
    return out


def _status(key: str) -> int:
    """A size from ``/proc/self/status`` (``VmSize``, ``VmData``), in bytes; 0 if unknown."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


def _cgroup_left() -> int | None:
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit == "max":
            return None
        used = int(Path("/sys/fs/cgroup/memory.current").read_text().strip())
        return max(0, int(limit) - used)
    except (OSError, ValueError):
        return None


def available() -> Memory:
    """The memory this process may still allocate (see the module notes)."""
    info = _meminfo()
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = info.get("MemTotal", 0)
    free = info.get("MemAvailable", total)
    best = Memory(free, f"this machine has {size_text(total)} ({size_text(free)} free)")
    for name, kind, used in (("ulimit -v", resource.RLIMIT_AS, _status("VmSize")),
                             ("ulimit -d", resource.RLIMIT_DATA, _status("VmData"))):
        try:
            soft, _hard = resource.getrlimit(kind)
        except (ValueError, OSError):
            continue
        if soft != resource.RLIM_INFINITY:
            left = max(0, soft - used)
            if left < best.free:
                best = Memory(left, f"this process may allocate {size_text(left)} more "
                                    f"({name} {soft // 1024})")
    group = _cgroup_left()
    if group is not None and group < best.free:
        best = Memory(group, f"the container's memory limit leaves {size_text(group)}")
    return best


def check_run(nodes: int, what: str, frames_in_memory: int = 0,
              memory: Memory | None = None) -> int:
    """Refuse a run whose layers cannot fit in memory; return the bytes it needs.

    Parameters
    ----------
    nodes
        Nodes of the grid.
    what
        The grid as the scenario gives it, for the message (``"[grid] n = 10**9"``).
    frames_in_memory
        Saved frames the run keeps in memory until it ends (0 for a Zarr store).
    memory
        What may be allocated (default: :func:`available`).

    Raises
    ------
    ScenarioError
        One line with the size of a layer, the need of the run and the machine's memory.
    """
    from grainflow.errors import ScenarioError

    layer = 8 * nodes
    layers = RUN_LAYERS + FRAME_LAYERS * frames_in_memory
    need = layer * layers
    memory = memory or available()
    if need > memory.free:
        frames = (f", {frames_in_memory} saved frames kept in memory until the end (a .zarr "
                  "output streams them)") if frames_in_memory else ""
        raise ScenarioError(
            f"{what} needs {size_text(layer)} per layer, {size_text(need)} for a run "
            f"({layers} layers{frames}); {memory.text}"
        )
    return need
