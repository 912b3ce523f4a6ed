"""The command line's outputs (issue 18, items 1, 4 and 8).

* ``--out`` to a device or a FIFO writes it directly (never renames over it);
  ``/dev/full`` is exit status 2 and one line;
* SIGTERM and SIGHUP during a write leave no temporary file, and the target is
  either as it was or complete (through the console script, in a subprocess);
* an output that cannot be written is refused before the work starts, with a
  line naming the option, the output and the reason.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import ffid
from ffid import ValidationError, fit_fir
from ffid.io.modelfile import load_model, save_model
from tests.common import U, Y

FIT = ["--u", "u", "--y", "y", "--n-ac", "1", "--n-c", "3"]
SRC = str(Path(ffid.__file__).resolve().parents[1])  # the ffid under test, for the subprocesses


def _main(args):
    from ffid.cli import main

    try:
        return main(args)
    except SystemExit as exc:  # argparse errors exit from parse_args
        return exc.code


def _listing(d):
    return sorted(p.name for p in Path(d).iterdir())


def _one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("ffid: error: "), captured.err
    assert captured.out == ""
    return lines[0]


def _temporaries(folder) -> list[str]:
    return [n for n in os.listdir(folder) if n.endswith(".tmp")]


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A folder with a data file d.csv, a model m.json, a reference ref.csv and a plain file f.txt."""
    lines = ["u,y"] + [f"{a!r},{b!r}" for a, b in zip(U.tolist(), Y.tolist())]
    (tmp_path / "d.csv").write_text("\n".join(lines) + "\n")
    save_model(fit_fir(U, Y, n_ac=1, n_c=3), tmp_path / "m.json")
    (tmp_path / "ref.csv").write_text("r\n" + "".join(f"{v!r}\n" for v in U[:50].tolist()))
    (tmp_path / "f.txt").write_text("a file")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _no_work(monkeypatch) -> list:
    """Make the fit and the case studies' runs fail with a mark if they are reached; returns the calls."""
    import ffid.cases.case1
    import ffid.cases.case2
    import ffid.estimation

    calls: list = []

    def started(*args, **kwargs):
        calls.append(args)
        raise ValidationError("the work started")

    monkeypatch.setattr(ffid.estimation, "fit_fir", started)
    monkeypatch.setattr(ffid.cases.case1, "run_case1", started)
    monkeypatch.setattr(ffid.cases.case2, "run_case2", started)
    return calls


# ---------------------------------------------------------- item 1: special files


def test_fit_out_dev_full_is_exit_2_with_one_line(work, capsys):
    assert _main(["fit", "d.csv", *FIT, "--out", "/dev/full", "-q"]) == 2
    assert _one_error_line(capsys) == "ffid: error: cannot write /dev/full: No space left on device"
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


LINKED = ("fig.png", "ff.csv", "ff.npz", "r.html")


@pytest.mark.parametrize("command", [
    ["fit", "d.csv", *FIT, "--out", "/dev/null"],
    ["fit", "d.csv", *FIT, "--out", "/dev/null", "--plot", "fig.png"],
    ["apply", "m.json", "ref.csv", "--out", "ff.csv"],
    ["apply", "m.json", "ref.csv", "--out", "ff.npz"],
    ["report", "d.csv", *FIT, "--out", "r.html"],
], ids=["fit", "fit-plot", "apply-csv", "apply-npz", "report"])
def test_outputs_to_dev_null_are_discarded_and_it_stays_a_device(work, capsys, command):
    # The commands that check the suffix write to /dev/null through a symbolic link named
    # for it: the link is followed, and /dev/null is written directly.
    for name in LINKED:
        os.symlink("/dev/null", name)
    before = os.stat("/dev/null")
    status = _main([*command, "-q"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert captured.err == ""
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and (after.st_ino, after.st_rdev) == (before.st_ino, before.st_rdev)
    assert all(os.readlink(name) == "/dev/null" for name in LINKED)
    assert _temporaries(work) == []
    assert not [n for n in os.listdir("/dev") if n.startswith(".null.")]


def test_fit_out_a_fifo_feeds_its_reader(work, capsys):
    os.mkfifo("model.fifo")
    received: list[bytes] = []

    def reader():
        with open("model.fifo", "rb") as fh:
            received.append(fh.read())

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    assert _main(["fit", "d.csv", *FIT, "--out", "model.fifo", "-q"]) == 0
    thread.join(timeout=60)
    assert not thread.is_alive()
    doc = json.loads(received[0])
    assert doc["format"] == "ffid-model" and len(doc["coef"]) == 5
    assert stat.S_ISFIFO(os.lstat("model.fifo").st_mode)
    assert json.loads(capsys.readouterr().out)["model"] == "model.fifo"


def test_fit_out_a_symbolic_link_replaces_its_target_and_keeps_the_link(work, capsys):
    Path("models").mkdir()
    Path("models/current.json").write_text("old")
    os.symlink(os.path.join("models", "current.json"), "model.json")
    assert _main(["fit", "d.csv", *FIT, "--out", "model.json", "-q"]) == 0
    assert os.readlink("model.json") == os.path.join("models", "current.json")
    assert load_model("models/current.json").result.coef.shape == (5,)
    assert _listing("models") == ["current.json"]


@pytest.mark.parametrize("command, kind", [
    (["fit", "d.csv", *FIT, "--out", "SOCK"], "it is a socket"),
    (["apply", "m.json", "ref.csv", "--out", "SOCK.csv"], "it is a socket"),
    (["fit", "d.csv", *FIT, "--out", "dir.json"], "is a directory"),
])
def test_sockets_and_directories_are_refused_before_the_fit(work, capsys, monkeypatch, command, kind):
    calls = _no_work(monkeypatch)
    Path("dir.json").mkdir()
    socks = [socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) for _ in range(2)]
    try:
        socks[0].bind("SOCK")
        socks[1].bind("SOCK.csv")
        assert _main([*command, "-q"]) == 2
    finally:
        for s in socks:
            s.close()
    line = _one_error_line(capsys)
    assert line.startswith("ffid: error: --out: ") and kind in line, line
    assert calls == []


# ------------------------------------------------ item 8: outputs checked first


def _refuse_writing_in(monkeypatch, folder: Path, *, at_check: bool = True) -> None:
    """Simulate a folder that this process may not write in (root may write anywhere).

    Creating a file there fails (os.open); with `at_check`, os.access says so too.
    """
    real_access, real_open = os.access, os.open

    def access(path, mode, *args, **kwargs):
        if Path(os.path.abspath(path)) == folder and mode & os.W_OK:
            return False
        return real_access(path, mode, *args, **kwargs)

    def open_(path, flags, *args, **kwargs):
        if Path(os.path.abspath(path)).parent == folder and flags & os.O_CREAT:
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, flags, *args, **kwargs)

    if at_check:
        monkeypatch.setattr(os, "access", access)
    monkeypatch.setattr(os, "open", open_)


REFUSED = [
    (["fit", "d.csv", *FIT, "--out", "f.txt/m.json"], "--out: cannot write f.txt/m.json: f.txt is not a directory"),
    (["fit", "d.csv", *FIT, "--plot", "f.txt/a/fig.png"], "--plot: cannot write f.txt/a/fig.png: f.txt is not a directory"),
    (["report", "d.csv", *FIT, "--out", "f.txt/r.html"], "--out: cannot write f.txt/r.html: f.txt is not a directory"),
    (["apply", "m.json", "ref.csv", "--out", "f.txt/ff.csv"], "--out: cannot write f.txt/ff.csv: f.txt is not a directory"),
    (["show", "m.json", "--plot", "f.txt/fig.svg"], "--plot: cannot write f.txt/fig.svg: f.txt is not a directory"),
    (["reproduce", "case1", "--runs", "1", "--quick", "--out", "f.txt"],
     "--out: 'f.txt' is not a folder; reproduce writes 6 files in it"),
    (["reproduce", "case2", "--out", "f.txt"], "--out: 'f.txt' is not a folder; reproduce writes 5 files in it"),
    (["reproduce", "case1", "--runs", "1", "--quick", "--out", "f.txt/results"],
     "--out: cannot write f.txt/results/fig4_impulse.png: f.txt is not a directory"),
    (["reproduce", "case1", "--runs", "1", "--quick", "--out", "busy"], "--out: output 'busy/results.json' is a directory"),
    (["reproduce", "case2", "--out", "busy"], "--out: output 'busy/results.json' is a directory"),
    (["reproduce", "case1", "--runs", "1", "--quick", "--out", "busy2"], "--out: output 'busy2/report.html' is a directory"),
    # a folder this process may not write in (simulated: see _refuse_writing_in)
    (["fit", "d.csv", *FIT, "--out", "ro/m.json"], "--out: cannot write ro/m.json: permission denied in ro"),
    (["fit", "d.csv", *FIT, "--plot", "ro/sub/fig.png"], "--plot: cannot write ro/sub/fig.png: permission denied in ro"),
    (["report", "d.csv", *FIT, "--out", "ro/r.html"], "--out: cannot write ro/r.html: permission denied in ro"),
    (["apply", "m.json", "ref.csv", "--out", "ro/ff.npz"], "--out: cannot write ro/ff.npz: permission denied in ro"),
    (["show", "m.json", "--plot", "ro/fig.pdf"], "--plot: cannot write ro/fig.pdf: permission denied in ro"),
    (["reproduce", "case1", "--runs", "1", "--quick", "--out", "ro"],
     "--out: cannot write ro/fig4_impulse.png: permission denied in ro"),
    (["reproduce", "case2", "--out", "ro/case2"], "--out: cannot write ro/case2/fig6_tracking.png: permission denied in ro"),
]


def _ids(table):
    return [f"{c[0]}{' ' + c[1] if c[0] == 'reproduce' else ''} {c[-2]} {c[-1]}" for c, _ in table]


@pytest.mark.parametrize("command, message", REFUSED, ids=_ids(REFUSED))
def test_unusable_outputs_are_refused_before_the_work_starts(work, capsys, monkeypatch, command, message):
    calls = _no_work(monkeypatch)
    Path("busy/results.json").mkdir(parents=True)
    Path("busy2/report.html").mkdir(parents=True)
    Path("ro").mkdir()
    _refuse_writing_in(monkeypatch, work / "ro")
    before = {p: p.stat().st_mtime_ns for p in work.rglob("*")}
    assert _main([*command, "-q"]) == 2
    assert _one_error_line(capsys) == f"ffid: error: {message}"
    assert calls == []
    assert {p: p.stat().st_mtime_ns for p in work.rglob("*")} == before  # nothing written, nothing created


@pytest.mark.parametrize("command", [
    ["fit", "d.csv", *FIT, "--out", "ok/m.json", "--plot", "ok/fig.png"],
    ["report", "d.csv", *FIT, "--out", "ok/r.html"],
    ["reproduce", "case1", "--runs", "1", "--quick", "--out", "ok"],
    ["reproduce", "case2", "--out", "ok"],
], ids=["fit", "report", "reproduce case1", "reproduce case2"])
def test_usable_outputs_let_the_work_start(work, capsys, monkeypatch, command):
    # The control of the tests here: with a usable output the (patched) work is reached.
    calls = _no_work(monkeypatch)
    assert _main([*command, "-q"]) == 2
    assert _one_error_line(capsys).endswith("the work started")
    assert len(calls) == 1




def test_a_read_only_folder_for_real(work, capsys, monkeypatch):
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        pytest.skip("root writes in read-only folders (simulated in test_unusable_outputs_are_refused_before_the_work_starts)")
    calls = _no_work(monkeypatch)
    Path("ro").mkdir()
    Path("ro").chmod(0o555)
    try:
        assert _main(["reproduce", "case1", "--runs", "1", "--quick", "--out", "ro", "-q"]) == 2
        assert _one_error_line(capsys) == "ffid: error: --out: cannot write ro/fig4_impulse.png: permission denied in ro"
        assert calls == []
    finally:
        Path("ro").chmod(0o755)


def test_a_write_refused_after_the_checks_still_says_why_in_one_line(work, capsys, monkeypatch):
    # The folder stops being writable after the checks (simulated at os.open only).
    _refuse_writing_in(monkeypatch, work, at_check=False)
    assert _main(["fit", "d.csv", *FIT, "--out", "m2.json", "-q"]) == 2
    assert _one_error_line(capsys) == "ffid: error: cannot write m2.json: permission denied in ."
    assert _temporaries(work) == [] and not Path("m2.json").exists()


# --------------------------------------------------- item 4: SIGTERM and SIGHUP


def _big_apply(folder: Path) -> list[str]:
    """An `ffid apply` command line whose output (ff.npz, ~48 MB) takes a while to write."""
    save_model(fit_fir(U, Y, n_ac=1, n_c=3), folder / "m.json")
    np.savez(folder / "ref.npz", r=np.random.default_rng(18).standard_normal(3_000_000))
    return [sys.executable, "-m", "ffid", "apply", "m.json", "ref.npz", "--out", "ff.npz", "-q"]


def _default_signals() -> None:
    """In the child: SIGTERM and SIGHUP at their default disposition, as in a terminal. A test
    run under nohup (or anything that ignores SIGHUP) passes the ignored SIGHUP on to its
    children, and ffid keeps an ignored signal ignored, by design."""
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([SRC, *filter(None, [env.get("PYTHONPATH")])])
    return env


OLD = b"an older ff.npz"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_signal_during_the_write_removes_the_temporary_and_keeps_the_old_file(tmp_path, signum):
    # The signal is sent as soon as the temporary file appears: in the middle of the write.
    command = _big_apply(tmp_path)
    for _attempt in range(3):
        (tmp_path / "ff.npz").write_bytes(OLD)
        proc = subprocess.Popen(command, cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                preexec_fn=_default_signals)
        deadline = time.monotonic() + 300
        sent = False
        try:
            while proc.poll() is None and time.monotonic() < deadline:
                if _temporaries(tmp_path):
                    proc.send_signal(signum)
                    sent = True
                    break
                time.sleep(0.0005)
            out, err = proc.communicate(timeout=300)
        finally:
            proc.kill()
        if sent:
            break
    assert sent, "the write never took long enough to be seen"
    assert proc.returncode == 128 + signum, err
    assert err.decode().splitlines() == [f"ffid: terminated by {signal.Signals(signum).name}"]
    assert out == b""
    assert _temporaries(tmp_path) == []
    assert (tmp_path / "ff.npz").read_bytes() == OLD


def test_signals_at_several_moments_leave_the_target_absent_or_complete(tmp_path):
    # Whatever the moment (start-up, reading, computing, writing, done), no temporary is
    # left and ff.npz is absent or complete.
    command = _big_apply(tmp_path)
    moments = [(signal.SIGTERM, 0.5), (signal.SIGHUP, 1.0), (signal.SIGTERM, 1.5), (signal.SIGHUP, 2.0),
               (signal.SIGTERM, 3.0), (signal.SIGTERM, 4.5)]

    def run(i):
        signum, delay = moments[i]
        d = tmp_path / f"run{i}"
        d.mkdir()
        for name in ("m.json", "ref.npz"):
            os.link(tmp_path / name, d / name)
        proc = subprocess.Popen(command, cwd=d, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                preexec_fn=_default_signals)
        try:
            try:
                proc.wait(timeout=delay)
            except subprocess.TimeoutExpired:
                proc.send_signal(signum)
            _, err = proc.communicate(timeout=300)
        finally:
            proc.kill()
        return d, signum, proc.returncode, err.decode()

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(run, range(len(moments))))
    for d, signum, status, err in results:
        assert status in (0, 128 + signum, -signum), (status, err)  # -signum: before ffid.cli.main started
        if status == 128 + signum:
            assert err.splitlines() == [f"ffid: terminated by {signal.Signals(signum).name}"]
        assert _temporaries(d) == [], (status, err)
        if (d / "ff.npz").exists():
            with np.load(d / "ff.npz") as f:
                assert f["ff"].shape == (3_000_000 + 4,)
        else:
            assert status != 0


class _Unhandled(Exception):
    pass


@pytest.fixture
def fallback_handlers():
    """Handlers that fail the test (instead of killing pytest) if main did not install its own."""

    def unhandled(signum, frame):
        raise _Unhandled(f"{signal.Signals(signum).name} reached the test's handler")

    old = {s: signal.signal(s, unhandled) for s in (signal.SIGTERM, signal.SIGHUP)}
    yield
    for s, handler in old.items():
        signal.signal(s, handler)


def test_sigterm_in_process_is_exit_143_with_one_line(work, capsys, monkeypatch, fallback_handlers):
    # The handler raises in the main thread wherever the command is; here, inside the fit.
    import ffid.estimation

    real = ffid.estimation.fit_fir

    def fit_then_signal(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30)  # the handler interrupts this
        return real(*args, **kwargs)

    monkeypatch.setattr(ffid.estimation, "fit_fir", fit_then_signal)
    assert _main(["fit", "d.csv", *FIT, "--out", "m2.json", "-q"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err.splitlines() == ["ffid: terminated by SIGTERM"]
    assert not Path("m2.json").exists()


def test_sighup_during_a_write_in_process_removes_the_temporary(work, capsys, monkeypatch, fallback_handlers):
    # Deterministic: the signal arrives while the temporary file is being flushed.
    real_fsync = os.fsync

    def fsync_then_signal(fd):
        assert _temporaries(work), "the temporary file should exist while it is flushed"
        os.kill(os.getpid(), signal.SIGHUP)
        time.sleep(30)  # the handler interrupts this
        real_fsync(fd)

    Path("m2.json").write_text("old")
    monkeypatch.setattr(os, "fsync", fsync_then_signal)
    assert _main(["fit", "d.csv", *FIT, "--out", "m2.json", "-q"]) == 128 + signal.SIGHUP
    assert capsys.readouterr().err.splitlines() == ["ffid: terminated by SIGHUP"]
    assert Path("m2.json").read_text() == "old"
    assert _temporaries(work) == []


def test_main_restores_the_signal_handlers(work, capsys):
    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)}
    assert _main(["show", "m.json", "-q"]) == 0
    assert {s: signal.getsignal(s) for s in before} == before


def test_an_ignored_sighup_stays_ignored(work, capsys, monkeypatch):
    # Under nohup SIGHUP is ignored: main must not make it stop the command.
    import ffid.report

    seen = []
    real = ffid.report.model_summary

    def summary(*args, **kwargs):  # runs inside main, with main's handlers installed
        seen.append((signal.getsignal(signal.SIGHUP), signal.getsignal(signal.SIGTERM)))
        return real(*args, **kwargs)

    monkeypatch.setattr(ffid.report, "model_summary", summary)
    old = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        assert _main(["show", "m.json", "-q"]) == 0
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, old)
    assert len(seen) == 1
    assert seen[0][0] is signal.SIG_IGN
    assert seen[0][1] not in (signal.SIG_DFL, signal.SIG_IGN, None)  # SIGTERM is handled
