"""The one file writer: whole or untouched, with the umask's mode
([contract, section 6][contract-6])."""

import gzip
import os

import pytest

from cbpp_opt.atomicio import atomic_write


def test_text_bytes_and_a_writing_function(tmp_path):
    assert atomic_write(tmp_path / "sub" / "t.txt", "né\n") == tmp_path / "sub" / "t.txt"
    assert (tmp_path / "sub" / "t.txt").read_bytes() == "né\n".encode("utf-8")
    atomic_write(tmp_path / "b.bin", b"\x00\xff")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\xff"

    def write(fh):
        with gzip.GzipFile(fileobj=fh, mode="wb", mtime=0) as gz:
            gz.write(b"line\n")

    atomic_write(str(tmp_path / "h.gz"), write)
    assert gzip.decompress((tmp_path / "h.gz").read_bytes()) == b"line\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.bin", "h.gz", "sub"]


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failure_mid_write_keeps_the_old_file_and_removes_the_temp(tmp_path, error):
    old = tmp_path / "r.csv"
    old.write_text("old\n")

    def half(fh):
        fh.write(b"half of the new")
        raise error

    for path in (old, tmp_path / "new.csv"):
        with pytest.raises(type(error)):
            atomic_write(path, half)
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"] and old.read_text() == "old\n"


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077, 0o002])
def test_the_mode_is_what_the_umask_gives(tmp_path, mask):
    saved = os.umask(mask)
    try:
        atomic_write(tmp_path / "f", "x")
        atomic_write(tmp_path / "f", "y")  # a rewrite gets the umask's mode again
    finally:
        os.umask(saved)
    assert (tmp_path / "f").stat().st_mode & 0o777 == 0o666 & ~mask
