"""Input/output records, validated once at the public entry point (ffid.regression.records)."""

import collections
import re
import sys
import warnings

import numpy as np
import pytest

import ffid
import ffid.util.validation
from ffid import LagWindow, RegressionData, ValidationError
from ffid.estimation.frf import frf_estimate
from ffid.estimation.tuning import BoundaryWarning
from ffid.regression import Records
from ffid.regression.gram import regression_statistics


@pytest.mark.parametrize(
    "u, y, match",
    [
        (np.ones(10), np.ones(9), "equal lengths"),
        ([np.ones(10), np.ones(8)], [np.ones(10)], "same number of records"),
        (np.ones((10, 2)), np.ones(10), "u must be 1-D"),
        (np.r_[np.ones(9), np.nan], np.ones(10), "u must be finite"),
        (np.ones(10), np.r_[np.ones(9), np.inf], "y must be finite"),
        (np.ones(10) + 1j, np.ones(10), "u must be real-valued"),
    ],
)
def test_regression_data_bad_input(u, y, match):
    with pytest.raises(ValidationError, match=match):
        RegressionData.from_signals(u, y, LagWindow(1, 1))


def test_valid_edges_need_long_enough_record():
    with pytest.raises(ValidationError, match="at least 8 samples for edges='valid'"):
        RegressionData.from_signals(np.ones(7), np.ones(7), LagWindow(3, 4), edges="valid")


# ------------------------------------------------------------------ Records


def _signals(seed=0, n=40):
    rng = np.random.default_rng(seed)
    return rng.standard_normal(n), rng.standard_normal(n)


def test_one_record_and_several():
    u, y = _signals()
    one = Records.from_signals(u, y)
    assert one.n_records == 1 and one.shortest == 40
    assert one.u[0] is u and one.y[0] is y  # float64 1-D arrays are not copied
    several = Records.from_signals([u, u[:25]], (y, y[:25]))
    assert several.n_records == 2 and several.shortest == 25
    assert [(a.size, b.size) for a, b in several] == [(40, 40), (25, 25)]
    ints = Records.from_signals([1, 2, 3], [4, 5, 6])  # a list of numbers is one record
    assert ints.n_records == 1 and ints.u[0].dtype == np.float64
    np.testing.assert_array_equal(ints.y[0], [4.0, 5.0, 6.0])


@pytest.mark.parametrize("u, y, exc, message", [
    ([np.ones(10), np.ones(8)], [np.ones(10)], ValidationError,
     "u and y must hold the same number of records; got 2 and 1"),
    (np.ones(10), [np.ones(10), np.ones(10)], ValidationError,
     "u and y must hold the same number of records; got 1 and 2"),
    (np.ones(10), np.ones(9), ValidationError, "u and y must have equal lengths; got 10 and 9"),
    ([np.ones(10), np.ones(8)], [np.ones(10), np.ones(7)], ValidationError,
     "u[1] and y[1] must have equal lengths; got 8 and 7"),
    ([np.ones(5), np.r_[1.0, np.nan]], [np.ones(5), np.ones(2)], ValidationError,
     "u[1] must be finite; got nan at index 1"),
    ([np.ones(5), np.ones((2, 2))], [np.ones(5), np.ones(2)], ValidationError,
     "u[1] must be 1-D; got an array of shape (2, 2)"),
    (np.ones(3), np.zeros(0), ValidationError, "y must have at least 1 samples; got 0"),
    ("abc", np.ones(3), TypeError, "u must be a 1-D array of real numbers; got str"),
], ids=["more u", "more y", "lengths", "lengths of record 1", "nan in record 1", "2-D record 1", "empty y",
        "text"])
def test_records_refuse_with_the_record_named(u, y, exc, message):
    with pytest.raises(exc, match="^" + re.escape(message) + "$"):
        Records.from_signals(u, y)


@pytest.mark.parametrize("lengths, edges, message", [
    ([7], "valid", "u must have at least 8 samples for edges='valid' with n_ac=3, n_c=4; got 7"),
    ([20, 7], "valid", "u[1] must have at least 8 samples for edges='valid' with n_ac=3, n_c=4; got 7"),
])
def test_records_too_short_for_the_window(lengths, edges, message):
    records = Records.from_signals([np.ones(n) for n in lengths], [np.ones(n) for n in lengths]) \
        if len(lengths) > 1 else Records.from_signals(np.ones(lengths[0]), np.ones(lengths[0]))
    with pytest.raises(ValidationError, match="^" + re.escape(message) + "$"):
        records.check_window(LagWindow(3, 4), edges)
    records.check_window(LagWindow(3, 4), "zero")  # one sample gives one row with zero edges
    records.check_window(LagWindow(1, 2), edges)  # 4 samples suffice


# ------------------------------------------------- every public entry point validates once


@pytest.fixture
def signal_checks(monkeypatch):
    """Counts of ``as_signal`` calls by the name of the signal, in every ffid module that has it."""
    calls = collections.Counter()
    real = ffid.util.validation.as_signal

    def counting(x, name, **kwargs):
        calls[name] += 1
        return real(x, name, **kwargs)

    for name, module in list(sys.modules.items()):
        if (name == "ffid" or name.startswith("ffid.")) and getattr(module, "as_signal", None) is real:
            monkeypatch.setattr(module, "as_signal", counting)
    return calls


def _records_checked(calls):
    """The checks of the input and output records: ``u``, ``y``, ``u[i]``, ``y[i]``."""
    return {k: v for k, v in calls.items() if re.fullmatch(r"[uy](\[\d+\])?", k)}


ENTRY_POINTS = {
    "fit_fir qr": lambda u, y: ffid.fit_fir(u, y, n_ac=3, n_c=3, compression="qr"),
    "fit_fir gram": lambda u, y: ffid.fit_fir(u, y, n_ac=3, n_c=3, kernel=ffid.TC(), compression="gram"),
    "fit_fir obf-auto frf": lambda u, y: ffid.fit_fir(u, y, n_ac=3, n_c=3, kernel="obf-auto", pole_route="frf"),
    "KernelFIR": lambda u, y: ffid.KernelFIR(n_ac=3, n_c=3, kernel=ffid.TC(), tune="ml").fit(u, y),
    "RegressionData.from_signals": lambda u, y: RegressionData.from_signals(u, y, LagWindow(3, 3)),
    "regression_statistics": lambda u, y: regression_statistics(u, y, LagWindow(3, 3)),
    "frf_estimate": lambda u, y: frf_estimate(u, y),
}


@pytest.mark.parametrize("several", [False, True], ids=["one record", "two records"])
@pytest.mark.parametrize("call", list(ENTRY_POINTS.values()), ids=list(ENTRY_POINTS))
def test_each_signal_is_validated_exactly_once(signal_checks, call, several):
    rng = np.random.default_rng(21)
    u = rng.standard_normal(300)
    y = np.convolve(u, [0.3, 1.0, 0.5, 0.2])[1:301] + 0.05 * rng.standard_normal(300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        if several:
            call([u[:160], u[160:]], [y[:160], y[160:]])
        else:
            call(u, y)
    want = {"u[0]": 1, "u[1]": 1, "y[0]": 1, "y[1]": 1} if several else {"u": 1, "y": 1}
    assert _records_checked(signal_checks) == want
