"""Atomic writes: write beside the target, fsync it, rename, fsync the folder, so no reader
ever sees a torn file, even after a power cut; `BackgroundWrites` does them on a thread."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path

from slamcore.errors import SlamError


def _check_writable(directory: Path) -> None:
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SlamError(f"cannot create output folder {directory}: {exc.strerror}") from exc
    if not os.access(directory, os.W_OK):
        raise SlamError(f"output folder {directory} is not writable")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def fsync_path(path: Path) -> None:
    """Flush a file's (or a folder's entries') data to disk; the handle is always closed."""
    flags = os.O_RDONLY | (os.O_DIRECTORY if path.is_dir() else 0)
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot fsync a folder; the rename is still atomic
        if not path.is_dir():
            raise
    finally:
        os.close(fd)


def atomic_write(path: Path, writer: Callable[[Path], object]) -> Path:
    """Call `writer(tmp_path)` then rename the temporary file onto `path`.

    The file gets the usual permissions (0666 less the umask), not mkstemp's 0600."""
    path = Path(path)
    _check_writable(path.parent)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_umask())
    try:
        writer(tmp_path)
        fsync_path(tmp_path)
        os.replace(tmp_path, path)
        fsync_path(path.parent)
    except OSError as exc:
        tmp_path.unlink(missing_ok=True)
        raise SlamError(f"could not write {path}: {exc.strerror or exc}") from exc
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda p: p.write_text(text))


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    return atomic_write(path, lambda p: p.write_bytes(data))


@contextmanager
def atomic_directory(path: Path, overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary folder beside `path`; on success it replaces `path`, on error it is
    removed, so a half-written folder is never left behind."""
    path = Path(path)
    _check_writable(path.parent)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        yield tmp
        if path.exists():
            if not overwrite:
                raise SlamError(f"output folder {path} already exists")
            old = path.with_name(f".{path.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
        fsync_path(path.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


class BackgroundWrites:
    """`atomic_write_bytes` on one worker thread, in the order asked: the caller hands over
    bytes it has already serialised (so what lands is what it held then) and goes on while
    the file system writes, fsyncs and renames. A failed write is raised by the next `write`
    or by `flush`; leaving the `with` block waits for every write (and raises a failure
    unless another exception is already leaving)."""

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="slam-writes")
        self._pending: deque[Future[Path]] = deque()

    def write(self, path: Path, data: bytes) -> Path:
        """Queue `data` for `path` (returned at once; on disk after the writes before it)."""
        self._raise_failed(block=False)
        self._pending.append(self._pool.submit(atomic_write_bytes, Path(path), data))
        return Path(path)

    def flush(self) -> None:
        """Wait until every queued write is on disk; raise the first that failed."""
        self._raise_failed(block=True)

    def _raise_failed(self, block: bool) -> None:
        while self._pending and (block or self._pending[0].done()):
            self._pending.popleft().result()

    def __enter__(self) -> BackgroundWrites:
        return self

    def __exit__(self, kind: type[BaseException] | None, *_: object) -> None:
        try:
            if kind is None:
                self.flush()
            else:  # keep the exception that is leaving; the writes still finish first
                wait(self._pending)
        finally:
            self._pool.shutdown(wait=True)
