"""What an output may be (ffid.io.atomic): only regular files are replaced.

Character devices and FIFOs are written directly, symbolic links are followed,
directories, block devices and sockets are refused, and a write that the system
refuses says why in words (issue 18, items 1 and 8).
"""

from __future__ import annotations

import errno
import os
import socket
import stat
import threading
from pathlib import Path

import pytest

from ffid import ValidationError
from ffid.io.atomic import OutputError, atomic_write_bytes, atomic_write_json, atomic_write_text, check_output_path

DATA = b"0123456789" * 1000


def _listing(d):
    return sorted(p.name for p in Path(d).iterdir())


def _is_char_device(path) -> bool:
    return stat.S_ISCHR(os.stat(path).st_mode)


# ------------------------------------------------------------ devices


def test_dev_null_is_written_directly_and_stays_a_device():
    before = os.stat("/dev/null")
    assert stat.S_ISCHR(before.st_mode)
    assert check_output_path("/dev/null") == Path("/dev/null")
    assert atomic_write_bytes("/dev/null", DATA) == Path("/dev/null")
    atomic_write_json("/dev/null", {"a": 1})
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev and after.st_ino == before.st_ino
    assert not [n for n in os.listdir("/dev") if n.startswith(".null.")]  # no temporary beside it


def test_dev_full_gives_an_output_error_naming_it_and_stays_a_device():
    with pytest.raises(OutputError) as info:
        atomic_write_text("/dev/full", "some text\n")
    assert str(info.value) == "cannot write /dev/full: No space left on device"
    assert info.value.errno == errno.ENOSPC
    assert isinstance(info.value, OSError)
    assert _is_char_device("/dev/full")
    assert not [n for n in os.listdir("/dev") if n.startswith(".full.")]


def test_a_character_device_node_made_here_is_written_directly(tmp_path):
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        pytest.skip("os.mknod of a character device needs root")
    node = tmp_path / "null"
    try:
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))  # the null device's numbers
    except PermissionError:
        pytest.skip("this container does not allow mknod")
    atomic_write_bytes(node, DATA)
    assert _is_char_device(node)
    assert os.stat(node).st_rdev == os.makedev(1, 3)
    assert _listing(tmp_path) == ["null"]


# --------------------------------------------------------------- FIFOs


def test_a_fifo_feeds_its_reader_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received: list[bytes] = []

    def reader():
        with open(fifo, "rb") as fh:  # blocks until the writer opens the FIFO
            received.append(fh.read())

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    atomic_write_bytes(fifo, DATA)
    thread.join(timeout=60)
    assert not thread.is_alive()
    assert received == [DATA]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert _listing(tmp_path) == ["pipe"]  # no temporary file, nothing renamed over it


# ------------------------------------------------------ symbolic links


def test_a_symbolic_link_is_followed_and_stays_a_link(tmp_path):
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "model.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(Path("real") / "model.json")
    atomic_write_text(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(Path("real") / "model.json")
    assert target.read_text() == "new"
    assert _listing(tmp_path) == ["link.json", "real"]
    assert _listing(tmp_path / "real") == ["model.json"]  # the temporary went beside the target


def test_a_dangling_symbolic_link_creates_the_file_it_points_to(tmp_path):
    link = tmp_path / "link.json"
    link.symlink_to("made.json")
    atomic_write_text(link, "content")
    assert link.is_symlink()
    assert (tmp_path / "made.json").read_text() == "content"
    assert _listing(tmp_path) == ["link.json", "made.json"]


def test_a_link_to_an_input_is_refused(tmp_path):
    data = tmp_path / "in.csv"
    data.write_text("a\n1\n")
    (tmp_path / "alias.csv").symlink_to("in.csv")
    with pytest.raises(ValidationError, match="is also an input file"):
        atomic_write_text(tmp_path / "alias.csv", "x", inputs=[data])
    assert data.read_text() == "a\n1\n"


# ------------------------------------------------------------- refused


def test_a_directory_is_refused_naming_it(tmp_path):
    d = tmp_path / "out"
    d.mkdir()
    (d / "keep.txt").write_text("keep")
    for call in (lambda: atomic_write_bytes(d, DATA), lambda: check_output_path(d)):
        with pytest.raises(ValidationError, match=r"^cannot write .*out: it is a directory; outputs are regular files"):
            call()
    assert d.is_dir() and _listing(d) == ["keep.txt"]
    assert _listing(tmp_path) == ["out"]


def test_a_link_to_a_directory_is_refused(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "l").symlink_to("d")
    with pytest.raises(ValidationError, match="it is a directory"):
        atomic_write_bytes(tmp_path / "l", DATA)
    assert (tmp_path / "l").is_symlink() and (tmp_path / "d").is_dir()


def test_a_socket_is_refused_naming_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a short relative name: socket paths are limited to ~100 bytes
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.bind("s.sock")
        for call in (lambda: atomic_write_bytes("s.sock", DATA), lambda: check_output_path("s.sock")):
            with pytest.raises(ValidationError, match=r"^cannot write s\.sock: it is a socket"):
                call()
        assert stat.S_ISSOCK(os.lstat("s.sock").st_mode)
    finally:
        sock.close()
    assert _listing(tmp_path) == ["s.sock"]


def test_a_block_device_is_refused_naming_it(tmp_path, monkeypatch):
    # A block device is simulated (os.stat reports one for a regular file): a test that
    # writes to a real disk when it fails is not one to run.
    target = tmp_path / "disk"
    target.write_bytes(b"sectors")
    real_stat = os.stat

    def fake_stat(path, *args, **kwargs):
        result = real_stat(path, *args, **kwargs)
        if Path(path) == target:
            fields = list(result[:10])
            fields[0] = stat.S_IFBLK | 0o660
            return os.stat_result(fields)
        return result

    monkeypatch.setattr(os, "stat", fake_stat)
    for call in (lambda: atomic_write_bytes(target, DATA), lambda: check_output_path(target)):
        with pytest.raises(ValidationError, match=r"^cannot write .*disk: it is a block device"):
            call()
    monkeypatch.undo()
    assert target.read_bytes() == b"sectors"
    assert _listing(tmp_path) == ["disk"]


# ------------------------------------------------------------ messages


@pytest.mark.parametrize("below", ["m.json", "sub/m.json", "sub/deeper/m.json"])
def test_a_parent_that_is_a_file_is_named(tmp_path, monkeypatch, below):
    (tmp_path / "f.txt").write_text("a file")
    monkeypatch.chdir(tmp_path)
    out = f"f.txt/{below}"
    for call in (lambda: atomic_write_bytes(out, DATA), lambda: check_output_path(out)):
        with pytest.raises(OutputError) as info:
            call()
        assert str(info.value) == f"cannot write {out}: f.txt is not a directory"
        assert info.value.errno == errno.ENOTDIR
    assert _listing(tmp_path) == ["f.txt"]


def test_permission_denied_names_the_folder(tmp_path, monkeypatch):
    # Root may write anywhere: the refusal of the system is simulated at os.open and os.access.
    ro = tmp_path / "ro"
    ro.mkdir()
    real_open, real_access = os.open, os.access

    def refusing_open(path, flags, *args, **kwargs):
        if Path(os.path.abspath(path)).parent == ro and flags & os.O_CREAT:
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, flags, *args, **kwargs)

    def refusing_access(path, mode, *args, **kwargs):
        return False if Path(os.path.abspath(path)) == ro and mode & os.W_OK else real_access(path, mode, *args, **kwargs)

    monkeypatch.setattr(os, "open", refusing_open)
    monkeypatch.setattr(os, "access", refusing_access)
    monkeypatch.chdir(tmp_path)
    for call in (lambda: atomic_write_bytes("ro/m.json", DATA), lambda: check_output_path("ro/m.json")):
        with pytest.raises(OutputError) as info:
            call()
        assert str(info.value) == "cannot write ro/m.json: permission denied in ro"
        assert info.value.errno == errno.EACCES
    monkeypatch.undo()
    assert _listing(ro) == []


def test_permission_denied_in_a_read_only_folder_for_real(tmp_path, monkeypatch):
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        pytest.skip("root writes in read-only folders (simulated in test_permission_denied_names_the_folder)")
    ro = tmp_path / "ro"
    ro.mkdir()
    monkeypatch.chdir(tmp_path)
    ro.chmod(0o555)
    try:
        for out in ("ro/m.json", "ro/new/m.json"):
            for call in (lambda: atomic_write_bytes(out, DATA), lambda: check_output_path(out)):
                with pytest.raises(OutputError, match=rf"^cannot write {out}: permission denied in ro$"):
                    call()
        assert _listing(ro) == []
    finally:
        ro.chmod(0o755)


def test_a_missing_folder_is_created_and_checked_beforehand(tmp_path):
    out = tmp_path / "a" / "b" / "m.json"
    assert check_output_path(out) == out  # nothing created by the check
    assert _listing(tmp_path) == []
    atomic_write_bytes(out, DATA)
    assert out.read_bytes() == DATA
    assert _listing(out.parent) == ["m.json"]


def test_a_new_file_gets_the_permissions_of_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        atomic_write_bytes(tmp_path / "m.json", DATA)
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "m.json").st_mode) == 0o640


def test_an_output_error_pickles():
    import pickle

    exc = OutputError("out/m.json", "permission denied in out", errno.EACCES)
    again = pickle.loads(pickle.dumps(exc))
    assert str(again) == str(exc) == "cannot write out/m.json: permission denied in out"
    assert again.errno == errno.EACCES and again.filename == "out/m.json"
