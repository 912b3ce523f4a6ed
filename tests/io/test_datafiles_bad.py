"""Data files that used to give a silent wrong answer or an internal error (issue 18, items 5, 6, 8)."""

import numpy as np
import pytest
import scipy.io
import scipy.sparse

from ffid.io.datafiles import DataFileError, read_column, read_columns

RNG = np.random.default_rng(18)
U = RNG.standard_normal(40)


def _csv(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("cell", ["1_000", "0x10", "1e", "--1", "1.2.3", "e5", "1 000", "١٢"])
def test_csv_cells_that_are_not_csv_numbers_are_refused(tmp_path, cell):
    path = _csv(tmp_path / "d.csv", f"u\n1.0\n{cell}\n2.0\n")
    with pytest.raises(DataFileError, match=rf"line 3, column 'u': '{cell}', which is not a number"):
        read_column(path, "u")


@pytest.mark.parametrize("cell, value", [("1", 1.0), ("-2", -2.0), ("+3", 3.0), (".5", 0.5), ("5.", 5.0),
                                         ("1.25e-3", 1.25e-3), ("-4E+2", -400.0), ("007", 7.0)])
def test_csv_numbers_of_the_documented_forms_are_read(tmp_path, cell, value):
    path = _csv(tmp_path / "d.csv", f"u\n0\n{cell}\n")
    assert read_column(path, "u")[1] == value


@pytest.mark.parametrize("word", ["nan", "NaN", "inf", "-Infinity"])
def test_csv_nan_and_inf_words_are_refused_as_not_finite(tmp_path, word):
    path = _csv(tmp_path / "d.csv", f"u\n0\n{word}\n")
    with pytest.raises(DataFileError, match=rf"line 3, column 'u': must be finite; got '{word}'"):
        read_column(path, "u")


def test_a_first_row_with_an_underscore_number_is_a_header(tmp_path):
    # "1_000" is not a number, so the first row names the columns (it was read as data before)
    path = _csv(tmp_path / "d.csv", "1_000,2\n3,4\n5,6\n")
    assert np.array_equal(read_column(path, "1_000"), [3.0, 5.0])


def test_a_npy_file_named_npz_is_refused(tmp_path):
    np.save(tmp_path / "u.npy", U)
    (tmp_path / "u.npy").rename(tmp_path / "u.npz")
    with pytest.raises(DataFileError, match=r"'.*u.npz': is not an .npz archive \(it holds a single .npy array\)"):
        read_column(tmp_path / "u.npz", "u")


def test_a_truncated_mat_file_says_so(tmp_path):
    scipy.io.savemat(tmp_path / "full.mat", {"u": U[:, None], "y": U[:, None]})
    data = (tmp_path / "full.mat").read_bytes()
    (tmp_path / "t.mat").write_bytes(data[: len(data) // 2])
    with pytest.raises(DataFileError, match=r"'.*t.mat': is not a valid MAT file \(truncated or corrupt\)$"):
        read_columns(tmp_path / "t.mat", ["u", "y"])


def test_a_sparse_mat_variable_is_named_as_sparse(tmp_path):
    scipy.io.savemat(tmp_path / "s.mat", {"u": scipy.sparse.csc_matrix(U[:, None]), "y": U[:, None]})
    with pytest.raises(DataFileError, match=r"variable 'u' is a sparse matrix; save it full$"):
        read_columns(tmp_path / "s.mat", ["u", "y"])


def test_boolean_arrays_are_refused(tmp_path):
    np.savez(tmp_path / "b.npz", u=U > 0, y=U)
    with pytest.raises(DataFileError, match=r"array 'u' must hold real numbers; got booleans \(dtype bool\)"):
        read_columns(tmp_path / "b.npz", ["u", "y"])
    scipy.io.savemat(tmp_path / "b.mat", {"u": (U > 0)[:, None]})
    loaded = scipy.io.loadmat(tmp_path / "b.mat")["u"]
    if loaded.dtype == bool:  # MATLAB logical as scipy reads it
        with pytest.raises(DataFileError, match=r"got booleans"):
            read_column(tmp_path / "b.mat", "u")


def test_timedelta_arrays_are_refused(tmp_path):
    np.savez(tmp_path / "t.npz", u=np.arange(40).astype("timedelta64[ms]"))
    with pytest.raises(DataFileError, match=r"array 'u' must hold real numbers; got dtype timedelta64\[ms\]"):
        read_column(tmp_path / "t.npz", "u")
