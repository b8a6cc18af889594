"""The one file writer: whole or untouched, with the umask's mode
([contract, section 6][contract-6])."""

import errno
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


def test_a_replaced_file_keeps_its_permissions(tmp_path):
    f = tmp_path / "secret.csv"
    f.write_text("old\n")
    f.chmod(0o600)
    atomic_write(f, "new\n")
    assert f.read_text() == "new\n" and (f.stat().st_mode & 0o777) == 0o600


def test_a_symbolic_link_stays_and_its_file_is_replaced(tmp_path):
    target = tmp_path / "real" / "mission.plan"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "latest.plan"
    link.symlink_to(target)
    atomic_write(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new"
    assert sorted(p.name for p in target.parent.iterdir()) == ["mission.plan"]


def test_a_named_pipe_is_written_into_not_replaced(tmp_path):
    """A FIFO (``--out >(cmd)``, a pipe to another program) was replaced by a regular file and
    its reader got nothing."""
    import stat
    import threading

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    atomic_write(fifo, "through the pipe\n")
    reader.join(timeout=30)
    assert got == [b"through the pipe\n"] and stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["pipe"]


def test_a_device_is_written_into_not_replaced(tmp_path):
    """``--out /dev/full`` run as root replaced the device with a regular file (an audit lost the
    machine's /dev/full so). A device node of our own (the same as /dev/full: 1, 7) is written
    into: its 'disk full' is the error, and the node stays."""
    import stat

    node = tmp_path / "full"
    try:
        os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 7))
    except (PermissionError, OSError) as exc:
        pytest.skip(f"cannot make a device node here: {exc}")
    with pytest.raises(OSError) as e:
        atomic_write(node, "x" * 10)
    assert e.value.errno == 28 and stat.S_ISCHR(os.stat(node).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["full"]


def test_a_descriptor_path_writes_through_the_descriptor(tmp_path):
    """``/dev/fd/N`` (``/dev/stdout`` is ``/dev/fd/1``) names a file the process has open: it is
    written at the descriptor's offset, the file neither replaced nor cut. It was replaced (what
    the shell's ``>> log`` held was lost, and what the command printed after went to the old,
    unlinked file)."""
    log = tmp_path / "log.txt"
    log.write_text("kept\n")
    inode = log.stat().st_ino
    fd = os.open(log, os.O_WRONLY | os.O_APPEND)
    try:
        atomic_write(f"/dev/fd/{fd}", "through the descriptor\n")
        os.write(fd, b"after\n")
    finally:
        os.close(fd)
    assert log.read_text() == "kept\nthrough the descriptor\nafter\n" and log.stat().st_ino == inode


def test_stdout_as_out_keeps_what_the_shell_opened(tmp_path):
    """``cbpp solve ... --out /dev/stdout >> log``: the log keeps its lines, and gets the result
    twice (the --out copy and stdout's own), in order."""
    import subprocess
    import sys

    log = tmp_path / "log.txt"
    log.write_text("earlier line\n")
    code = ("import sys\n"
            "from cbpp_opt.cli import main\n"
            "print('printed first')\n"
            "sys.exit(main(['solve', sys.argv[1], '--method', 'shortest', '--out', '/dev/stdout']))\n")
    inst = os.path.join(os.path.dirname(__file__), "..", "data", "paper", "paper-sq-11x11.json")
    with open(log, "a") as out:
        p = subprocess.run([sys.executable, "-c", code, inst], stdout=out, stderr=subprocess.PIPE,
                           text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = log.read_text().splitlines()
    assert lines[:2] == ["earlier line", "printed first"] and len(lines) == 4
    assert lines[2] == lines[3] and lines[2].startswith('{"instance": "paper-sq-11x11"')


def test_the_out_check_knows_descriptors_streams_and_links(tmp_path):
    """``--out`` is checked before any work for what writing it means (``atomicio.target``): a
    descriptor open for reading only is refused; a link's own folder is not where its file is
    replaced, the link's end is checked."""
    from cbpp_opt.console import check_writable_file
    from cbpp_opt.errors import InputError

    r = os.open(tmp_path, os.O_RDONLY)
    try:
        with pytest.raises(InputError) as e:
            check_writable_file(f"/dev/fd/{r}")
        assert "open for reading only" in e.value.message
    finally:
        os.close(r)
    (tmp_path / "plain").write_text("x")
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "plain" / "under.json")  # its end lies under a regular file
    with pytest.raises(InputError) as e:
        check_writable_file(str(link))
    assert "is not a folder" in e.value.message and "plain" in e.value.message


def test_a_descriptor_the_program_opened_itself_is_no_output():
    """``--out /dev/fd/4`` named the command line's own signal pipe: the result went into it,
    exit 0, nothing written anywhere. Only a descriptor the program was given counts; one it
    opened itself, or one not open, is refused naming ``out``, before any work."""
    import subprocess
    import sys

    inst = os.path.join(os.path.dirname(__file__), "..", "data", "paper", "paper-sq-11x11.json")
    # (close_fds: the program is given 0-2 only; 3 and 4 are its signal pipe, 9 is not open)
    for fd, why in ((3, "was not given to the program"), (4, "was not given to the program"),
                    (9, "is not open")):
        p = subprocess.run([sys.executable, "-m", "cbpp_opt.cli", "solve", inst, "--method",
                            "shortest", "--out", f"/dev/fd/{fd}"], capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == 2 and p.stdout == "", p.stderr
        assert p.stderr.strip() == (f"cbpp: error: out: cannot write '/dev/fd/{fd}': "
                                    f"descriptor {fd} {why}")


def test_the_given_descriptors_rule_is_the_writers_too(tmp_path):
    from cbpp_opt import atomicio

    before = os.open(tmp_path / "given", os.O_WRONLY | os.O_CREAT)
    try:
        with atomicio.given_descriptors():
            mine = os.open(tmp_path / "mine", os.O_WRONLY | os.O_CREAT)
            try:
                with pytest.raises(OSError) as e:
                    atomic_write(f"/dev/fd/{mine}", "x")
                assert e.value.errno == errno.EBADF
                atomic_write(f"/dev/fd/{before}", "given\n")
            finally:
                os.close(mine)
        assert atomicio._GIVEN.get() is None  # the Python API names any open descriptor again
    finally:
        os.close(before)
    assert (tmp_path / "given").read_text() == "given\n" and (tmp_path / "mine").read_text() == ""


def test_links_in_a_loop_are_refused_and_kept(tmp_path):
    """``ln -s loop loop; --out loop``: the link was replaced by a regular file (a shell's
    redirection fails: too many levels of symbolic links). Refused, the link kept."""
    import subprocess
    import sys

    loop = tmp_path / "loop"
    loop.symlink_to("loop")
    with pytest.raises(OSError) as e:
        atomic_write(loop, "x")
    assert e.value.errno == errno.ELOOP and os.readlink(loop) == "loop"
    inst = os.path.join(os.path.dirname(__file__), "..", "data", "paper", "paper-sq-11x11.json")
    p = subprocess.run([sys.executable, "-m", "cbpp_opt.cli", "solve", inst, "--method",
                        "shortest", "--out", str(loop)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stdout == "" and "levels of symbolic links" in p.stderr
    assert p.stderr.count("\n") == 1 and os.readlink(loop) == "loop"


def test_the_given_descriptors_are_the_running_command_s_alone(tmp_path):
    """A command line running in one thread does not restrict the Python API in another (the
    rule was one module global: refused there, and never cleared when two runs overlapped)."""
    import threading

    from cbpp_opt import atomicio

    started, done, seen = threading.Event(), threading.Event(), []

    def command():
        with atomicio.given_descriptors():
            started.set()
            done.wait(30)

    t = threading.Thread(target=command)
    t.start()
    started.wait(30)
    fd = os.open(tmp_path / "api", os.O_WRONLY | os.O_CREAT)
    try:
        atomic_write(f"/dev/fd/{fd}", "api\n")  # opened after the command began: still the API's
        seen.append(atomicio._GIVEN.get())
    finally:
        os.close(fd)
        done.set()
        t.join(30)
    assert seen == [None] and (tmp_path / "api").read_text() == "api\n"
