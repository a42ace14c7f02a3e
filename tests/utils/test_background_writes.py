"""BackgroundWrites: ordered atomic writes on a worker thread; failures reach the caller."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
import torch

import slamcore.utils.atomic as atomic
from slamcore.checkpoint import tensor_bytes
from slamcore.errors import SlamError
from slamcore.utils.atomic import BackgroundWrites


def test_writes_land_in_the_order_asked(tmp_path: Path) -> None:
    target = tmp_path / "state.bin"
    with BackgroundWrites() as writes:
        for i in range(50):
            assert writes.write(target, str(i).encode()) == target
            writes.write(tmp_path / f"{i:02d}.txt", str(i).encode())
    assert target.read_text() == "49"
    assert [p.read_text() for p in sorted(tmp_path.glob("??.txt"))] == [str(i) for i in range(50)]
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_the_caller_goes_on_while_a_write_is_on_the_disk(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    release, started = threading.Event(), threading.Event()
    real = atomic.atomic_write_bytes

    def slow(path: Path, data: bytes) -> Path:  # a write that waits for the caller
        started.set()
        assert release.wait(timeout=10), "the caller was held until the write finished"
        return real(path, data)

    monkeypatch.setattr(atomic, "atomic_write_bytes", slow)
    with BackgroundWrites() as writes:
        writes.write(tmp_path / "a", b"1")
        assert started.wait(timeout=10)
        assert not (tmp_path / "a").exists()  # the write is under way, the caller is here
        release.set()
    assert (tmp_path / "a").read_bytes() == b"1"  # leaving the block waited for it


@pytest.mark.slow
def test_a_failed_write_is_raised_by_flush_and_by_the_next_write(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    bad = tmp_path / "file" / "state.pt"  # its folder is a file: cannot be written
    writes = BackgroundWrites()
    writes.write(bad, b"1")
    with pytest.raises(SlamError, match="file"):
        writes.flush()
    writes.write(bad, b"2")
    with pytest.raises(SlamError):
        with writes:
            pass
    with BackgroundWrites() as later:  # the next write after a failure raises it
        later.write(bad, b"3")
        with pytest.raises(SlamError):
            for _ in range(1000):
                later.write(tmp_path / "ok", b"4")
        later.flush()


def test_an_exception_leaving_the_block_waits_for_the_writes_and_is_kept(tmp_path: Path) -> None:
    with pytest.raises(KeyError, match="mine"):
        with BackgroundWrites() as writes:
            for i in range(20):
                writes.write(tmp_path / f"{i}", b"x" * 100_000)
            raise KeyError("mine")
    assert all((tmp_path / f"{i}").stat().st_size == 100_000 for i in range(20))


def test_tensor_bytes_is_a_snapshot(tmp_path: Path) -> None:
    t = torch.arange(4.0)
    data = tensor_bytes({"t": t})
    t.add_(10)  # the optimiser goes on after the checkpoint was taken
    (tmp_path / "s.pt").write_bytes(data)
    assert torch.equal(torch.load(tmp_path / "s.pt", weights_only=True)["t"], torch.arange(4.0))
