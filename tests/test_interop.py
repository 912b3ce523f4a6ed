"""Interop: models out as scipy.signal / python-control systems, systems in wherever ffid takes
a transfer function, pandas Series and DataFrames as signals, and results that plot themselves.

python-control and pandas are optional: their tests are skipped without them.
"""

import numpy as np
import pytest
import scipy.signal as ss
from matplotlib.figure import Figure

from ffid import closed_loop, fit_fir, simulate, stable_inverse, zpetc
from ffid.feedforward.inversion import relative_degree
from ffid.interop import as_discrete_tf, fir_to_dlti
from ffid.kernels import TC
from ffid.util.validation import ValidationError
from tests.common import U, Y

# a stable, non-minimum-phase T (a zero at z = 1.5) and its parts
T_NUM = np.array([0.2, -0.3])
T_DEN = np.array([1.0, -0.9, 0.2])
P = (np.array([0.1, 0.05]), np.array([1.0, -1.6, 0.64]))
C = (np.array([2.0, -1.5]), np.array([1.0, -0.5]))


@pytest.fixture(scope="module")
def model():
    return fit_fir(U, Y, n_ac=3, n_c=6, kernel=TC(), noise_variance=0.01)


# --------------------------------------------------------------- models out


def test_to_dlti_is_the_causal_shift_of_F_with_its_delay(model):
    system, delay = model.to_dlti(dt=0.01)
    assert isinstance(system, ss.dlti) and system.dt == 0.01 and delay == model.n_ac == 3
    # impulse response of z^-n_ac F(z): theta on lags -3..6, shifted to samples 0..9
    _, (h,) = ss.dimpulse(system, n=model.coef.size + 4)
    np.testing.assert_allclose(h[:, 0], np.r_[model.coef, np.zeros(4)], atol=1e-14)
    # frequency response: e^{-i w n_ac} F(e^{iw}) against ffid's own
    w = np.linspace(0.01, 3.1, 25)
    _, resp = system.freqresp(w)
    np.testing.assert_allclose(resp, np.exp(-1j * w * delay) * model.frequency_response(w), rtol=1e-12, atol=1e-14)
    # filtering a signal: out(t) = (F u)(t - n_ac), ffid's feedforward on its extended axis from -n_ac
    _, out = ss.dlsim(system, U)[:2]
    ff = model.feedforward(U)
    assert ff.t[0] == -delay
    np.testing.assert_allclose(out[:, 0], ff.values[: U.size], atol=1e-12)


def test_to_dlti_refuses_a_non_causal_model_without_shift_and_takes_a_causal_one(model):
    with pytest.raises(ValidationError, match="shift must be True for a non-causal model: F.z. has 3 preview"):
        model.to_dlti(shift=False)
    causal = fit_fir(U, Y, n_ac=0, n_c=4)
    system, delay = causal.to_dlti(shift=False)
    assert delay == 0 and system.dt is True
    np.testing.assert_allclose(ss.dimpulse(system, n=5)[1][0][:, 0], causal.coef, atol=1e-14)


def test_to_dlti_keeps_the_delay_when_the_first_taps_are_negligible():
    """scipy drops leading numerator coefficients below 1e-14 (and would warn): the system is the same."""
    coef = np.array([1e-20, 0.0, 1.0, 0.5])
    system, delay = fir_to_dlti(coef, np.arange(-2, 2))
    assert delay == 2
    np.testing.assert_allclose(ss.dimpulse(system, n=4)[1][0][:, 0], [0.0, 0.0, 1.0, 0.5], atol=1e-14)


def test_stable_inverse_exports_too():
    inv = stable_inverse(T_NUM, T_DEN, n_ac=80, n_c=80)
    system, delay = inv.to_dlti()
    w = np.array([0.1, 1.0, 2.0])
    _, resp = system.freqresp(w)
    t = np.polyval(T_NUM, np.exp(1j * w)) / np.polyval(T_DEN, np.exp(1j * w))
    np.testing.assert_allclose(resp * np.exp(1j * w * delay) * t, 1.0, atol=1e-9)  # T^-1 T = 1


def test_to_control_is_the_same_system(model):
    control = pytest.importorskip("control")
    system, delay = model.to_control(dt=0.01)
    assert isinstance(system, control.TransferFunction) and system.dt == 0.01 and delay == 3
    w = np.linspace(0.05, 3.0, 9)
    np.testing.assert_allclose(system(np.exp(1j * w)), np.exp(-1j * w * delay) * model.frequency_response(w),
                               rtol=1e-10)


# --------------------------------------------------------------- systems in


def test_scipy_systems_give_the_pair_they_hold():
    tf = ss.dlti(T_NUM, T_DEN, dt=0.01)
    for system in (tf, tf.to_zpk(), tf.to_ss()):
        num, den = as_discrete_tf(system, name="T", dt=0.01)
        np.testing.assert_allclose(np.polyval(num, 1.3) / np.polyval(den, 1.3),
                                   np.polyval(T_NUM, 1.3) / np.polyval(T_DEN, 1.3), rtol=1e-12)


@pytest.mark.parametrize("system, message", [
    (ss.lti([1.0], [1.0, 2.0]), "T must be a discrete-time system; got a continuous-time scipy.signal"),
    (ss.dlti(T_NUM, T_DEN, dt=0.02), r"T must have the sampling time dt = 0.01 s; got a system with dt = 0.02 s"),
    (ss.dlti([[1.0], [2.0]], [1.0, 0.5], dt=0.01), "T must be single-input single-output"),
    ("1/(z-0.5)", "T must be a .num, den. pair, a scipy.signal dlti"),
    ((1.0, 2.0, 3.0), r"T must be a \(num, den\) pair of coefficient arrays; got a tuple of length 3"),
])
def test_systems_that_cannot_be_used_are_refused_by_name(system, message):
    with pytest.raises(ValidationError, match=message):
        as_discrete_tf(system, name="T", dt=0.01)


def test_closed_loop_and_inversion_accept_scipy_systems():
    ref = closed_loop(P, C)
    loop = closed_loop(ss.dlti(*P, dt=0.001), ss.dlti(*C, dt=0.001).to_ss(), dt=0.001)
    np.testing.assert_allclose(loop.T[0], ref.T[0], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(loop.T[1], ref.T[1], rtol=1e-10)
    with pytest.raises(ValidationError, match="plant must have the sampling time dt = 0.002 s"):
        closed_loop(ss.dlti(*P, dt=0.001), C, dt=0.002)
    with pytest.raises(ValidationError, match="T must be a discrete-time system"):
        closed_loop(T=ss.lti([1.0], [1.0, 1.0]))
    t = ss.dlti(T_NUM, T_DEN, dt=0.01)
    np.testing.assert_array_equal(stable_inverse(t, n_ac=10, n_c=10).coef,
                                  stable_inverse(T_NUM, T_DEN, n_ac=10, n_c=10).coef)
    np.testing.assert_allclose(zpetc(t, n_ac=10, n_c=10, dt=0.01).coef, zpetc(T_NUM, T_DEN, n_ac=10, n_c=10).coef,
                               rtol=1e-12, atol=1e-15)
    assert relative_degree(t) == relative_degree(T_NUM, T_DEN) == 1
    with pytest.raises(ValidationError, match="den must be given with a numerator array"):
        stable_inverse([1.0, -2.0])
    # the simulation with a system is the simulation with its pair
    r = np.sin(np.arange(50) / 5.0)
    np.testing.assert_allclose(simulate(loop, r).y, simulate(ref, r).y, rtol=1e-9, atol=1e-12)


def test_python_control_systems_are_accepted_and_continuous_ones_refused():
    control = pytest.importorskip("control")
    plant, controller = control.tf(*P, 0.001), control.ss(control.tf(*C, 0.001))
    loop = closed_loop(plant, controller, dt=0.001)
    ref = closed_loop(P, C)
    np.testing.assert_allclose(np.polyval(loop.T[0], 0.7) / np.polyval(loop.T[1], 0.7),
                               np.polyval(ref.T[0], 0.7) / np.polyval(ref.T[1], 0.7), rtol=1e-9)
    with pytest.raises(ValidationError, match=r"plant must be a discrete-time system; got a python-control "
                                              r"TransferFunction with dt=0 \(continuous time"):
        closed_loop(control.tf([1.0], [1.0, 1.0]), C)
    with pytest.raises(ValidationError, match="controller must have the sampling time dt = 0.001 s"):
        closed_loop(plant, control.tf(*C, 0.01), dt=0.001)
    np.testing.assert_allclose(stable_inverse(control.tf(T_NUM, T_DEN, True), n_ac=5, n_c=5).coef,
                               stable_inverse(T_NUM, T_DEN, n_ac=5, n_c=5).coef, rtol=1e-12)


# --------------------------------------------------------------- pandas signals


def test_series_and_one_column_frames_are_signals():
    pd = pytest.importorskip("pandas")
    df = pd.DataFrame({"y_meas": U, "r": Y}, index=pd.RangeIndex(100, 100 + U.size))
    ref = fit_fir(U, Y, n_ac=2, n_c=3)
    np.testing.assert_array_equal(fit_fir(df["y_meas"], df["r"], n_ac=2, n_c=3).coef, ref.coef)
    np.testing.assert_array_equal(fit_fir(df[["y_meas"]], df[["r"]], n_ac=2, n_c=3).coef, ref.coef)
    # a frame of several columns is several channels (docs/mimo.md)
    two = fit_fir(df, df["r"], n_ac=2, n_c=3)
    assert two.coef.shape == (1, 2, 6)
    np.testing.assert_allclose(two.predict(df), two.predict(df.to_numpy()), rtol=0, atol=0)
    bad = df["r"].copy()
    bad.iloc[5] = np.nan
    with pytest.raises(ValidationError, match=r"y \(column 'r'\) must be finite; got nan at index 5 \(index label 105\)"):
        fit_fir(df["y_meas"], bad, n_ac=2, n_c=3)
    missing = pd.Series([1, 2, None, 4] * 30, dtype="Int64", name="counts")
    with pytest.raises(ValidationError, match=r"u \(column 'counts'\) must be finite; got nan at index 2"):
        fit_fir(missing, Y, n_ac=1, n_c=1)
    with pytest.raises(TypeError, match=r"u \(column 'when'\) must contain real numbers; got dates"):
        fit_fir(pd.Series(pd.date_range("2026-01-01", periods=U.size), name="when"), Y, n_ac=1, n_c=1)


def test_the_cli_file_reader_reads_what_pandas_reads(tmp_path):
    pd = pytest.importorskip("pandas")
    from ffid.io.datafiles import read_columns

    path = tmp_path / "machine.csv"
    rng = np.random.default_rng(11)
    frame = pd.DataFrame({"time": 0.05 * np.arange(40), "y_meas": rng.standard_normal(40),
                          "r": rng.standard_normal(40)})
    frame.to_csv(path, index=False, float_format="%.17g")
    ours = read_columns(path, ["y_meas", "r"])
    theirs = pd.read_csv(path)
    np.testing.assert_array_equal(ours[0], theirs["y_meas"].to_numpy())
    np.testing.assert_array_equal(ours[1], theirs["r"].to_numpy())
    np.testing.assert_array_equal(ours[0], frame["y_meas"].to_numpy())  # and round-trips exactly


# --------------------------------------------------------------- results plot themselves


def test_results_plot_themselves(model):
    fig = model.plot(dt=0.01, title="tc")
    assert isinstance(fig, Figure) and len(fig.axes) == 3 and fig.get_suptitle() == "tc"
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_ydata(), model.coef)
    assert fig.axes[1].get_ylabel() == "magnitude [dB]" and fig.axes[2].get_xlabel() == "frequency [Hz]"
    ls = fit_fir(U, Y, n_ac=2, n_c=3).plot()  # least squares: no band, lags and rad/sample
    assert ls.axes[2].get_xlabel() == "frequency [rad/sample]"

    from ffid import compare

    table = compare({"tc": model}, U, Y)
    assert np.array_equal(table.plot(dt=0.01).axes[0].lines[0].get_ydata(), Y)
    ra = model.residual_analysis(U, Y, max_lag=8)
    fig = ra.plot(title="resid")
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_ydata(), ra.autocorrelation)

    loop = closed_loop(P, C)
    run = simulate(loop, np.r_[np.zeros(5), np.ones(30)], feedforward=model.feedforward(np.r_[np.zeros(5), np.ones(30)]))
    fig = run.plot(dt=0.001)
    ax_y, ax_e = fig.axes
    np.testing.assert_array_equal(ax_e.lines[0].get_ydata(), run.e)
    np.testing.assert_allclose(ax_e.lines[0].get_xdata(), run.t * 0.001)
    assert ax_y.get_ylabel() and ax_e.get_ylabel() == "tracking error e"
