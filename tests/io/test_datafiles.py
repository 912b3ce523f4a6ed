"""Reading signals from CSV, NPZ and MAT files (ffid.datafiles)."""

import numpy as np
import pytest
import scipy.io

from ffid import ValidationError
from ffid.io.datafiles import DataFileError, list_columns, read_column, read_columns, write_csv


@pytest.fixture
def signals():
    rng = np.random.default_rng(7)
    return rng.standard_normal(50), rng.standard_normal(50)


def _csv(path, header, rows, delimiter=","):
    lines = [delimiter.join(header)] + [delimiter.join(r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_csv_by_name_and_by_index_is_exact(tmp_path, signals):
    u, y = signals
    path = _csv(tmp_path / "d.csv", ["time", "u", "y"],
                [[repr(0.1 * i), repr(float(a)), repr(float(b))] for i, (a, b) in enumerate(zip(u, y))])
    got_u, got_y = read_columns(path, ["u", "y"])
    assert np.array_equal(got_u, u) and np.array_equal(got_y, y)  # repr floats read back exactly
    by_index = read_columns(path, ["1", 2])
    assert np.array_equal(by_index[0], u) and np.array_equal(by_index[1], y)
    assert list_columns(path) == ["time", "u", "y"]


@pytest.mark.parametrize("delimiter", [";", "\t"])
def test_csv_separator_comments_bom_and_spaces(tmp_path, delimiter):
    text = "# logger v2\n"
    text += delimiter.join(["a", " b "]) + "\n" + f"1.5{delimiter} 2\n# pause\n\n3{delimiter}-4e-3\n"
    path = tmp_path / "d.csv"
    path.write_text(text)
    assert read_column(path, "b").tolist() == [2.0, -4e-3]


def test_csv_with_excel_bom(tmp_path):
    path = tmp_path / "d.csv"
    path.write_bytes("\ufeffu,y\n1,2\n3,4\n".encode("utf-8"))
    assert read_column(path, "u").tolist() == [1.0, 3.0]


def test_csv_without_header_by_index_only(tmp_path):
    path = _csv(tmp_path / "d.csv", ["1", "2"], [["3", "4"]])
    assert read_column(path, 1).tolist() == [2.0, 4.0]
    with pytest.raises(DataFileError, match="no header row, so columns are chosen by 0-based index"):
        read_column(path, "u")


def test_npz_and_mat_vectors(tmp_path, signals):
    u, y = signals
    np.savez(tmp_path / "d.npz", u=u, y=y)
    assert all(np.array_equal(a, b) for a, b in zip(read_columns(tmp_path / "d.npz", ["u", "y"]), (u, y)))
    assert np.array_equal(read_column(tmp_path / "d.npz", 1), y)  # position in the archive
    scipy.io.savemat(tmp_path / "d.mat", {"u": u[:, None], "y": y[None, :], "k": np.arange(3, dtype=np.int32)})
    got_u, got_y, got_k = read_columns(tmp_path / "d.mat", ["u", "y", "k"])  # column, row, int vectors
    assert np.array_equal(got_u, u) and np.array_equal(got_y, y) and got_k.tolist() == [0.0, 1.0, 2.0]


def test_read_column_without_name_needs_a_single_column(tmp_path, signals):
    np.savez(tmp_path / "one.npz", r=signals[0])
    assert np.array_equal(read_column(tmp_path / "one.npz"), signals[0])
    np.savez(tmp_path / "two.npz", r=signals[0], s=signals[1])
    with pytest.raises(DataFileError, match="has 2 columns"):
        read_column(tmp_path / "two.npz")


def test_write_csv_round_trip_and_refuses_input(tmp_path, signals):
    u, _ = signals
    out = write_csv(tmp_path / "o.csv", {"t": np.arange(u.size) - 3, "ff": u})
    assert out.read_text().splitlines()[:2] == ["t,ff", f"-3,{float(u[0])!r}"]
    assert np.array_equal(read_column(out, "ff"), u)
    with pytest.raises(ValidationError, match="is also an input file"):
        write_csv(out, {"x": u}, inputs=[out])
    assert not list(tmp_path.glob(".*.tmp"))


def _make(tmp_path, name, content):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif isinstance(content, str):
        path.write_text(content)
    else:
        content(path)
    return path


BAD = [
    ("missing.csv", None, ["u"], r"'.*missing\.csv': no such file"),
    ("d.xlsx", "u\n1\n", ["u"], r"unknown file extension '\.xlsx'; expected one of \.csv, \.tsv, \.dat, \.txt, \.npz, \.mat"),
    ("d.csv", "", ["u"], "is empty"),
    ("d.csv", "u,y\n", ["u"], "has a header but no data rows"),
    ("d.csv", "u,y\n1,2\n", ["v"], r"no column 'v'; columns are 'u', 'y'"),
    ("d.csv", "u,y\n1,2\n", ["5"], r"column index 5 is out of range; the file has 2 columns"),
    ("d.csv", "u,y\n1,2\n3,abc\n", ["y"], r"line 3, column 'y': 'abc', which is not a number"),
    ("d.csv", "u,y\n1,\n", ["y"], r"line 2, column 'y': an empty cell"),
    ("d.csv", "u,y\n1,nan\n", ["y"], r"line 2, column 'y': must be finite; got 'nan'"),
    ("d.csv", "u,y\n1,2\n3\n", ["u"], r"line 3 has 1 cells; the header has 2"),
    ("d.csv", "u,u\n1,2\n", ["u"], r"column name 'u' is ambiguous"),
    ("d.csv", b"u,y\n\xff\xfe,1\n", ["u"], "is not a UTF-8 text file"),
    ("d.npz", b"not a zip", ["u"], r"is not a readable \.npz archive"),
    ("d.npz", lambda p: np.savez(p, u=np.ones((3, 2))), ["u"], r"array 'u' must be 1-D; got shape 3x2"),
    ("d.npz", lambda p: np.savez(p, u=np.array([1.0, np.inf])), ["u"], r"array 'u' must be finite; got inf at sample 1"),
    ("d.npz", lambda p: np.savez(p, u=np.array([1j])), ["u"], "must be real-valued"),
    ("d.npz", lambda p: np.savez(p, u=np.array(["a"])), ["u"], "must hold real numbers"),
    ("d.mat", lambda p: scipy.io.savemat(p, {"u": np.ones(3)}), ["r"], r"no variable 'r'; variables are 'u'"),
    ("d.mat", lambda p: scipy.io.savemat(p, {"u": np.ones((3, 3))}), ["u"], r"must be a vector \(1xN or Nx1\); got shape 3x3"),
    ("d.mat", b"MATLAB 7.3 MAT-file".ljust(116) + b"\0" * 8 + b"\x00\x02IM" + b"\0" * 512, ["u"],
     r"is a MATLAB v7\.3 \(HDF5\) file, which scipy\.io cannot read"),
    ("d.mat", b"garbage", ["u"], "is not a readable MATLAB .mat file"),
]


@pytest.mark.parametrize("name, content, columns, pattern", BAD, ids=[f"{b[0]}:{b[3][:30]}" for b in BAD])
def test_bad_data_files_name_the_problem(tmp_path, name, content, columns, pattern):
    path = tmp_path / name if content is None else _make(tmp_path, name, content)
    with pytest.raises(DataFileError, match=pattern) as info:
        read_columns(path, columns)
    assert name.split(".")[0] in str(info.value)  # the file is named
    assert "\n" not in str(info.value)


def test_directory_is_not_a_data_file(tmp_path):
    (tmp_path / "d.csv").mkdir()
    with pytest.raises(DataFileError, match="is a directory"):
        read_columns(tmp_path / "d.csv", ["u"])
