"""Whitespace-separated .dat/.txt files without header (DaISy) and .tsv files (ffid.io.datafiles)."""

import numpy as np
import pytest

from ffid.io.datafiles import DataFileError, list_columns, read_column, read_columns


def _daisy_like(path, data):
    """Rows as DaISy writes them: '%15.7e' fields, each followed by a tab."""
    path.write_text("".join("".join(f"{v:15.7e}\t" for v in row) + "\n" for row in data))
    return path


@pytest.mark.parametrize("ext", [".dat", ".txt"])
def test_daisy_columns_by_one_based_name(tmp_path, ext):
    rng = np.random.default_rng(0)
    data = rng.standard_normal((12, 4)) * [1e-2, 1.0, 3e3, 1e-5]
    path = _daisy_like(tmp_path / f"cd{ext}", data)
    assert list_columns(path) == ["col1", "col2", "col3", "col4"]
    u, y = read_columns(path, ["col3", "col1"])
    expected = np.array([[float(f"{v:15.7e}") for v in row] for row in data])  # the text's values
    np.testing.assert_array_equal(u, expected[:, 2])
    np.testing.assert_array_equal(y, expected[:, 0])
    np.testing.assert_array_equal(read_column(path, " COL2 "), expected[:, 1])


def test_daisy_spaces_tabs_comments_and_forms_of_numbers(tmp_path):
    path = tmp_path / "d.dat"
    path.write_text("% exported by a logger\n# second comment\n  1  -2.5e+00\t3\n\n.5 \t 4.E-1   -7\n1e3 +2 0.\n")
    assert read_columns(path, ["col1", "col2", "col3"]) == [
        pytest.approx([1.0, 0.5, 1000.0]), pytest.approx([-2.5, 0.4, 2.0]), pytest.approx([3.0, -7.0, 0.0])]


def test_single_column_file_needs_no_column(tmp_path):
    path = tmp_path / "r.txt"
    path.write_text("1\n2\n3\n")
    assert read_column(path).tolist() == [1.0, 2.0, 3.0]


BAD = [
    ("", ["col1"], r"is empty \(no rows of numbers\)"),
    ("% only a comment\n\n", ["col1"], r"is empty"),
    ("1 2 3\n4 5\n", ["col1"], r"line 2 has 2 values; line 1 \(the first row\) has 3"),
    ("# c\n1 2\n3 4 5\n", ["col1"], r"line 3 has 3 values; line 2 \(the first row\) has 2"),
    ("u y\n1 2\n", ["col1"], r"line 1, col1: 'u', which is not a number \(.dat/.txt files have no header; "
                             r"use .csv or .tsv for named columns\)"),
    ("1 2\n3 x\n", ["col2"], r"line 2, col2: 'x', which is not a number$"),
    ("1 2\n3 1,5\n", ["col2"], r"line 2, col2: '1,5', which is not a number"),
    ("1 2\n3 nan\n", ["col1"], r"line 2, col2: must be finite; got 'nan'"),
    ("1 2\n3 4\n", ["3"], r"columns of a .dat/.txt file \(no header\) are named col1..col2 \(1-based\); got '3'; "
                          r"the file has 2 columns"),
    ("1 2\n3 4\n", [1], r"are named col1..col2 \(1-based\); got 1 \(write col1 for column 1\)"),
    ("1 2\n3 4\n", ["col3"], r"named col1..col2 \(1-based\); got 'col3'; the file has 2 columns"),
    ("1 2\n3 4\n", ["u"], r"named col1..col2 \(1-based\); got 'u'$"),
]


@pytest.mark.parametrize("content, columns, pattern", BAD, ids=[b[2][:40] for b in BAD])
def test_bad_daisy_files_name_the_file_and_line(tmp_path, content, columns, pattern):
    path = tmp_path / "bad.dat"
    path.write_text(content)
    with pytest.raises(DataFileError, match=pattern) as info:
        read_columns(path, columns)
    assert str(info.value).startswith(f"{str(path)!r}: ")


def test_daisy_not_utf8_is_named(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_bytes(b"1 2\n\xff\xfe 3\n")
    with pytest.raises(DataFileError, match="is not a UTF-8 text file"):
        read_column(path, "col1")


def test_tsv_with_header_is_tab_separated_even_with_commas_in_names(tmp_path):
    path = tmp_path / "d.tsv"
    path.write_text("time [s]\tu, measured\ty\n0\t1.5\t-2\n0.1\t2.5e-1\t3\n")
    assert list_columns(path) == ["time [s]", "u, measured", "y"]
    u, y = read_columns(path, ["u, measured", 2])
    assert u.tolist() == [1.5, 0.25] and y.tolist() == [-2.0, 3.0]
    bad = tmp_path / "r.tsv"
    bad.write_text("u\ty\n1\t2\n3\n")
    with pytest.raises(DataFileError, match=r"'.*r\.tsv': line 3 has 1 cells; the header has 2"):
        read_column(bad, "u")


def test_daisy_file_of_the_cd_player_format(tmp_path):
    """A few rows in the layout of DaISy's CD-player arm set (2048 x 4: inputs col1-2, outputs col3-4),
    written here (the real file is not copied into the tests)."""
    rows = [[5.31e-02, -3.13e-02, 4.95e-02, 3.42e-02], [5.26e-02, -3.28e-02, 5.25e-02, 3.42e-02],
            [5.04e-02, -4.82e-02, 4.85e-02, 5.67e-02]]
    path = tmp_path / "CD_player_arm.dat"
    path.write_text("".join("".join(f"   {v:.7e}\t" for v in row) + "\n" for row in rows))
    u1, y1 = read_columns(path, ["col1", "col3"])
    assert u1.tolist() == [5.31e-02, 5.26e-02, 5.04e-02] and y1.tolist() == [4.95e-02, 5.25e-02, 4.85e-02]
