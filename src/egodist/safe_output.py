"""Writing outputs safely. The rules every egodist output follows:

- A file is written whole or not at all: a temporary file beside the target, then a rename.
- egodist never writes through a symbolic link, never replaces a folder, a device, a FIFO or a socket,
  and never writes over one of its own inputs (same inode, however the path is spelt). Text streams
  (JSON Lines, CSV) may go to ``-`` (stdout), a FIFO or a character device such as /dev/null: they are
  then streamed there as they are, never replaced.
- Temporary files carry the writer's process id (``.NAME.PID-XXXX.tmp``); one left by a process
  that no longer runs (kill -9, power loss) is removed by the next write to the same target, one of a
  live process is left alone.
- Every failure is an ``OutputError`` that names the file and says what went wrong (disk full, no
  permission, a folder in the way...).
"""

from __future__ import annotations

import contextlib
import csv
import errno as _errno
import io
import os
import re
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

from egodist.errors import OutputError

STDOUT = "-"


def current_umask() -> int:
    """The process umask, read without changing it (Linux), else by the set-and-restore idiom."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode open() would give a new file now (mkstemp gives 0600)."""
    return 0o666 & ~current_umask()


def describe_os_error(path: str | os.PathLike, exc: OSError) -> str:
    """'PATH: reason' for an OSError met while writing PATH."""
    reasons = {
        _errno.ENOSPC: "disk full (no space left on device)",
        _errno.EDQUOT: "disk quota exceeded",
        _errno.EFBIG: "file too large for this file system or process limit",
        _errno.EACCES: "permission denied",
        _errno.EPERM: "operation not permitted (immutable or protected?)",
        _errno.EROFS: "read-only file system",
        _errno.EISDIR: "is a folder",
        _errno.ENOTDIR: "a part of the path is not a folder",
        _errno.ENAMETOOLONG: "file name too long",
        _errno.ELOOP: "too many symbolic links",
    }
    return f"{path}: cannot write: {reasons.get(exc.errno or 0, exc.strerror or str(exc))}"


def output_error(path: str | os.PathLike, exc: OSError) -> OutputError:
    return OutputError(describe_os_error(path, exc), exc.errno)


def _kind(mode: int) -> str | None:
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return None


def is_stream_target(path: str | os.PathLike) -> bool:
    """True for ``-``, an existing FIFO or an existing character device (not through a link)."""
    if str(path) == STDOUT:
        return True
    try:
        mode = os.lstat(path).st_mode
    except OSError:
        return False
    return stat.S_ISFIFO(mode) or stat.S_ISCHR(mode)


def _identity(path: str | os.PathLike) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def check_output(path: str | os.PathLike, what: str, *, inputs: Iterable[str | os.PathLike] = (),
                 stream_ok: bool = False) -> None:
    """OutputError unless ``path`` is safe to write as ``what`` (e.g. "--out"): absent, or a regular
    file that is none of ``inputs``; with ``stream_ok`` also ``-``, a FIFO or a character device."""
    text = str(path)
    if text == STDOUT:
        if stream_ok:
            return
        raise OutputError(f"{what} -: this output cannot go to stdout; give a file name")
    if not text:
        raise OutputError(f"{what}: empty file name")
    p = Path(path)
    st = _existing(p, what)
    if st is None:
        return
    kind = _kind(st.st_mode)
    if kind == "a symbolic link":
        raise OutputError(f"{what} {p}: is a symbolic link; egodist never writes through links "
                          f"(name the file itself, or remove the link)")
    if kind is not None and not (stream_ok and kind in ("a FIFO", "a character device")):
        raise OutputError(f"{what} {p}: is {kind}, not a file egodist may write" +
                          ("; give a file name inside it" if kind == "a folder" else ""))
    if kind is None:
        me = (st.st_dev, st.st_ino)
        for inp in inputs:
            if _identity(inp) == me:
                same = "" if os.path.abspath(inp) == os.path.abspath(p) else f" (the same file as {inp})"
                raise OutputError(f"{what} {p} is one of the inputs{same}: refusing to overwrite it")


def check_output_dir(path: str | os.PathLike, what: str) -> None:
    """OutputError unless ``path`` is a folder egodist may write into (absent, or a real folder)."""
    p = Path(path)
    st = _existing(p, what)
    if st is None:
        return
    if not stat.S_ISDIR(st.st_mode):
        kind = _kind(st.st_mode) or "a file"
        raise OutputError(f"{what} {p}: is {kind}, not a folder")
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {p}: cannot write into this folder (permission denied)")


def _existing(p: Path, what: str) -> os.stat_result | None:
    """lstat of an output path, or None (after checking its folder can be written) when it is new."""
    try:
        return os.lstat(p)
    except FileNotFoundError:
        _check_parent(p, what)
        return None
    except OSError as exc:
        raise OutputError(f"{what} {p}: {describe_os_error(p, exc).split(': ', 1)[1]}", exc.errno) from None


def _check_parent(p: Path, what: str) -> None:
    """The nearest existing ancestor must be a folder we can write into."""
    parent = p.parent if str(p.parent) else Path(".")
    while True:
        try:
            st = os.stat(parent)
            break
        except FileNotFoundError:
            if parent == parent.parent:
                return
            parent = parent.parent
        except OSError as exc:
            raise OutputError(f"{what} {p}: {describe_os_error(parent, exc)}", exc.errno) from None
    if not stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{what} {p}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {p}: cannot write into {parent} (permission denied)")


def make_parent(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(path, exc) from None
    if not path.parent.is_dir():
        raise OutputError(f"{path}: {path.parent} is not a folder")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's live process
    return True


_TEMP_TAIL = re.compile(r"^(\d+)-[A-Za-z0-9_]+\.tmp(\.[A-Za-z0-9]+)?$")


def temp_prefix(target: Path) -> str:
    return f".{target.name}.{os.getpid()}-"


def clean_stale_temps(target: Path) -> list[Path]:
    """Remove temporary files that a dead egodist process left beside ``target``; returns them."""
    removed: list[Path] = []
    head = f".{target.name}."
    try:
        entries = list(os.scandir(target.parent if str(target.parent) else "."))
    except OSError:
        return removed
    for e in entries:
        m = _TEMP_TAIL.match(e.name[len(head):]) if e.name.startswith(head) else None
        if m is None or _pid_alive(int(m.group(1))):
            continue
        with contextlib.suppress(OSError):
            if e.is_file(follow_symlinks=False):
                os.unlink(e.path)
                removed.append(Path(e.path))
    return removed


def new_temp(target: Path, suffix: str = ".tmp") -> str:
    """A new temporary file beside ``target`` with the usual permissions; returns its path."""
    make_parent(target)
    clean_stale_temps(target)
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(target), suffix=suffix, dir=target.parent)
    except OSError as exc:
        raise output_error(target, exc) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.chmod(tmp, file_mode())
    return tmp


def publish(tmp: str, target: Path, what: str = "output") -> None:
    """Rename ``tmp`` over ``target``, refusing if a non-regular file appeared there meanwhile."""
    try:
        st = os.lstat(target)
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"{what} {target}: became {_kind(st.st_mode)} while egodist was writing; "
                              f"not replaced (the result is in {tmp})")
    except FileNotFoundError:
        pass
    try:
        os.replace(tmp, target)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise output_error(target, exc) from None


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file next to ``path``; on success it replaces ``path`` atomically.

    On any exception the temporary file is removed and ``path`` is left as it was. An OSError while
    writing becomes an OutputError naming ``path``. ``path`` must be safe (``check_output``)."""
    target = Path(path)
    check_output(target, "output")
    tmp = new_temp(target)
    try:
        try:
            with open(tmp, mode, **kwargs) as fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise output_error(target, exc) from None
        publish(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def csv_line(cells: Iterable) -> str:
    """One CSV row as a line for ``LineFile`` (a quoted cell may hold newlines; the row is one line)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


class LineFile:
    """Whole lines appended to a regular file, a stream or stdout, each flushed to the OS at once.

    A line is never left torn by a failed write: the file is cut back to the last whole line and an
    OutputError raised. ``fsync`` on close (not for streams, where it means nothing)."""

    def __init__(self, path: str | os.PathLike | None, *, append: bool = False, truncate: bool = True):
        self.path = None if path is None or str(path) == STDOUT else Path(path)
        self.stream = self.path is None or is_stream_target(self.path)
        self.lines = 0
        self._fd: int | None = None
        if self.path is None:  # written through sys.stdout, so redirections of it are honoured
            return
        if not self.stream:
            make_parent(self.path)
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        if self.stream:
            flags = os.O_WRONLY | getattr(os, "O_CLOEXEC", 0)
        elif append:
            flags |= os.O_APPEND
        elif truncate:
            flags |= os.O_TRUNC
        try:
            self._fd = os.open(self.path, flags, 0o666)
        except OSError as exc:
            raise output_error(self.path, exc) from None
        if append and not self.stream:
            cut_torn_line(self._fd)

    @property
    def name(self) -> str:
        return "stdout" if self.path is None else str(self.path)

    def write_line(self, line: str) -> None:
        self.write_lines([line])

    def write_lines(self, lines: Iterable[str], *, fsync: bool = False) -> None:
        """Append ``lines`` in one write (then ``fsync`` them, on a regular file): on any failure the
        file is cut back to where it ended before, so it never ends inside this block."""
        items = [line.rstrip("\n") + "\n" for line in lines]
        block, count = "".join(items), len(items)
        if not items:
            return
        if self.path is None:
            try:
                sys.stdout.write(block)
                sys.stdout.flush()
            except BrokenPipeError:
                # the reader went away (| head): point fd 1 at /dev/null so the exit flush is quiet
                with contextlib.suppress(OSError, ValueError):
                    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
                raise
            self.lines += count
            return
        assert self._fd is not None, "write after close"
        start = None if self.stream else os.lseek(self._fd, 0, os.SEEK_END)
        view = memoryview(block.encode("utf-8"))
        try:
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
            if fsync and not self.stream:
                os.fsync(self._fd)
        except BrokenPipeError:
            raise OutputError(f"{self.path}: the reader closed the stream; stopping", _errno.EPIPE) from None
        except OSError as exc:
            if start is not None:
                with contextlib.suppress(OSError):
                    os.ftruncate(self._fd, start)  # the file ends where it ended before this block
            raise output_error(self.name, exc) from None
        self.lines += count

    @property
    def size(self) -> int:
        """Bytes in the file now (0 for stdout and streams)."""
        if self._fd is None or self.stream:
            return 0
        return os.fstat(self._fd).st_size

    def close(self) -> None:
        if self._fd is None or self.path is None:
            self._fd = None
            return
        fd, self._fd = self._fd, None
        try:
            if not self.stream:
                os.fsync(fd)
        except OSError as exc:
            raise output_error(self.path, exc) from None
        finally:
            os.close(fd)


def cut_torn_line(fd: int) -> int:
    """Cut an unfinished last line (left by a killed writer) off the file open as ``fd``; returns the
    bytes removed. Reads backwards from the end, so a long log costs one block."""
    size = os.fstat(fd).st_size
    if size == 0:
        return 0
    pos = size
    block = 65536
    while pos > 0:
        start = max(0, pos - block)
        chunk = os.pread(fd, pos - start, start)
        if pos == size and chunk.endswith(b"\n"):
            return 0
        nl = chunk.rfind(b"\n")
        if nl >= 0:
            keep = start + nl + 1
            os.ftruncate(fd, keep)
            return size - keep
        pos = start
    os.ftruncate(fd, 0)
    return size
