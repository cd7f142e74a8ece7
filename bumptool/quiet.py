"""C libraries' own stderr lines (libpng's ``libpng error: ...``) become part of our one error line.

libpng prints its own line on stderr even when OIIO handles the error, and
OIIO reports the same text through ``geterror()``. :func:`c_messages` points
file descriptor 2 at a pipe around the C calls; a reader thread keeps the lines
that come from a C library (:data:`LIBRARY_LINE`) for the caller and passes
every other line (ours, Python's, other threads') on to the real stderr, in
order. Safe with threads (batch ``-j``): captures nest and share one pipe; the
real stderr is restored when the last one ends.

Cost: a few system calls and one thread hand-off per capture (tens of
microseconds), so it wraps whole file reads and writes, not pixel loops.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import re
import sys
import threading
from collections.abc import Iterator

LIBRARY_LINE = re.compile(
    rb"^\s*(libpng (error|warning)|libtiff|TIFF\w*:|OpenEXR|OpenImageIO|OIIO|libjpeg|Corrupt JPEG"
    rb"|Premature end of JPEG)",
    re.IGNORECASE)
"""Lines from C libraries that are kept off stderr (they reach the user inside our error line)."""

_SYNC = b"\x00bumptool-sync-"


class _Capture:
    def __init__(self) -> None:
        self.lock = threading.Lock()  # enter / exit
        self.lists_lock = threading.Lock()  # active lists, saved fd (reader side)
        self.depth = 0
        self.saved: int | None = None  # dup of the real stderr while a capture is active
        self.read_fd: int | None = None
        self.write_fd: int | None = None
        self.active: list[list[str]] = []
        self.events: dict[int, threading.Event] = {}
        self.ids = itertools.count()
        self.thread: threading.Thread | None = None

    def _start(self) -> None:
        if self.thread is not None:
            return
        r, w = os.pipe()
        self.read_fd, self.write_fd = r, w
        self.thread = threading.Thread(target=self._reader, name="bumptool-stderr", daemon=True)
        self.thread.start()

    def _forward(self, line: bytes) -> None:
        with self.lists_lock:
            if LIBRARY_LINE.match(line):
                text = line.decode("utf-8", "replace").rstrip()
                for lst in self.active:
                    lst.append(text)
                if self.active:
                    return
            target = self.saved if self.saved is not None else 2
            with contextlib.suppress(OSError):
                os.write(target, line)

    def _reader(self) -> None:
        buf = b""
        while True:
            try:
                chunk = os.read(self.read_fd, 65536)
            except OSError:
                return
            if not chunk:
                return
            buf += chunk
            while True:
                i = buf.find(_SYNC)
                j = buf.find(b"\n")
                if i >= 0 and (j < 0 or i < j):
                    end = buf.find(b"\x00", i + len(_SYNC))
                    if end < 0:
                        break
                    if i > 0:
                        self._forward(buf[:i])
                    key = int(buf[i + len(_SYNC):end])
                    buf = buf[end + 1:]
                    event = self.events.pop(key, None)
                    if event is not None:
                        event.set()
                    continue
                if j < 0:
                    break
                self._forward(buf[:j + 1])
                buf = buf[j + 1:]

    def _sync(self) -> None:
        key = next(self.ids)
        event = threading.Event()
        self.events[key] = event
        os.write(self.write_fd, _SYNC + str(key).encode() + b"\x00")
        event.wait(5.0)

    def enter(self, lst: list[str]) -> bool:
        with self.lock:
            try:
                sys.stderr.flush()
            except (AttributeError, OSError, ValueError):
                pass
            if self.depth == 0:
                try:
                    self._start()
                    saved = os.dup(2)
                except OSError:
                    return False
                with self.lists_lock:
                    self.saved = saved
                os.dup2(self.write_fd, 2)
            self.depth += 1
            with self.lists_lock:
                self.active.append(lst)
            return True

    def exit(self, lst: list[str]) -> None:
        with self.lock:
            try:
                sys.stderr.flush()
            except (AttributeError, OSError, ValueError):
                pass
            self.depth -= 1
            if self.depth == 0:
                os.dup2(self.saved, 2)
            self._sync()  # every line written before this point has been sorted
            with self.lists_lock:
                self.active.remove(lst)
                if self.depth == 0:
                    os.close(self.saved)
                    self.saved = None

    def reset_after_fork(self) -> None:
        self.__init__()


_capture = _Capture()
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_capture.reset_after_fork)


@contextlib.contextmanager
def c_messages() -> Iterator[list[str]]:
    """Capture C libraries' stderr lines while the block runs; yields the list they are added to.

    Other lines written meanwhile still reach stderr. The list may also hold
    lines from other threads' C calls made at the same time.
    """
    lines: list[str] = []
    entered = _capture.enter(lines)
    try:
        yield lines
    finally:
        if entered:
            _capture.exit(lines)


def library_detail(lines: list[str]) -> str:
    """The captured lines as one short clause, prefixes such as ``libpng error:`` removed."""
    out = []
    for line in lines:
        text = re.sub(r"^\s*libpng (error|warning):\s*", "", line)
        if text and text not in out:
            out.append(text)
    return "; ".join(out)
