"""Atomic output: no partial file after a failed write, no input overwritten (ffid.io.atomic)."""

import os
from pathlib import Path

import pytest

from ffid import ValidationError, fit_fir
from ffid.io.modelfile import save_model
from tests.common import U, Y


def _listing(d):
    return sorted(p.name for p in Path(d).iterdir())


def test_a_failed_write_in_the_middle_removes_the_temporary(tmp_path, monkeypatch):
    from ffid.io import atomic as _io

    real_fsync = os.fsync

    def broken_fsync(fd):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, "fsync", broken_fsync)
    with pytest.raises(OSError, match="Input/output error"):
        _io.atomic_write_text(tmp_path / "out.csv", "a,b\n1,2\n")
    assert _listing(tmp_path) == []
    monkeypatch.setattr(os, "fsync", real_fsync)
    _io.atomic_write_text(tmp_path / "out.csv", "a,b\n1,2\n")
    assert _listing(tmp_path) == ["out.csv"]


def test_library_writers_refuse_to_overwrite_an_input(tmp_path):
    from ffid.io.datafiles import write_csv

    src = tmp_path / "in.csv"
    src.write_text("a\n1\n")
    with pytest.raises(ValidationError, match="is also an input file; refusing to overwrite it"):
        write_csv(src, {"a": [1.0]}, inputs=[src])
    with pytest.raises(ValidationError, match="is also an input file"):
        save_model(fit_fir(U, Y, n_ac=1, n_c=3), src, inputs=[src])
    assert src.read_text() == "a\n1\n"
