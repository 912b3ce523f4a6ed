"""kernel="auto": the prior chosen by cross-validated prediction error (ffid.estimation.selection)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import ffid
from ffid.estimation import BoundaryWarning
from ffid.estimation.selection import CANDIDATES, KernelSelection, select_kernel
from ffid.kernels import Ridge
from ffid.regression import LagWindow, RegressionData, regressor
from ffid.regression.folds import Folds
from ffid.util.validation import ValidationError

# The chosen candidate's warnings are issued again (a tuning on a bound is common for DC's corr);
# test_the_chosen_candidates_warnings_are_issued checks that, the others need not see them.
pytestmark = pytest.mark.filterwarnings("ignore::ffid.estimation.tuning.BoundaryWarning")

CD_PLAYER = Path(__file__).resolve().parents[1] / "data" / "cd_player_arm.dat"
#: Candidates without the OBF pole search (which takes seconds): for the fast tests.
QUICK = ("ls", "ridge-ml", "ridge-gcv", "tc-ml", "tc-gcv", "dc-ml", "dc-gcv")


def _record(seed=3, n=300):
    """A record of a non-causal FIR system with decaying taps on both sides, and white noise."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    lags = np.arange(-6, 11)
    taps = np.where(lags <= 0, 0.8 * 0.6 ** (-lags), 0.9 * 0.7 ** lags * np.cos(0.5 * lags))
    y = regressor(u, LagWindow(6, 10)) @ taps + 0.3 * rng.standard_normal(n)
    return u, y


def _blocks(n_rows, n_folds):
    """The blocked split's row ranges (contiguous, nearly equal; docs of ffid.regression.folds)."""
    cuts = np.linspace(0, n_rows, n_folds + 1).round().astype(int)
    return [np.arange(cuts[k], cuts[k + 1]) for k in range(n_folds)]


def _select(u, y, window, **kw):
    data = RegressionData.from_signals(u, y, window)
    folds = Folds.from_signals(u, y, window, n_folds=kw.pop("n_folds", 5))
    return select_kernel(data, folds, **kw), data


def test_cv_score_of_least_squares_and_ridge_matches_the_formed_regressor():
    u, y = _record()
    window = LagWindow(4, 8)
    out, _ = _select(u, y, window, candidates=("ls", "ridge-ml"))
    phi = regressor(u, window)
    n = y.size
    for c in out.selection.candidates:
        sse = 0.0
        for rows in _blocks(n, 5):
            train = np.setdiff1d(np.arange(n), rows)
            a, b = phi[train], y[train]
            if c.name == "ls":
                theta = np.linalg.lstsq(a, b, rcond=None)[0]
            else:  # ReLS with D = scale I at the all-rows hyperparameters ("once")
                lam = c.noise_variance / c.kernel.scale
                theta = np.linalg.solve(a.T @ a + lam * np.eye(window.n_theta), a.T @ b)
            sse += float(np.sum((y[rows] - phi[rows] @ theta) ** 2))
        assert c.cv_mse == pytest.approx(sse / n, rel=1e-9)
        assert c.cv_fit == pytest.approx(100 * (1 - math.sqrt(sse / float(y @ y))), rel=1e-9)


def test_per_fold_ridge_tuned_with_its_noise_variance_matches_bayesian_ridge():
    """Ridge with scale and noise variance tuned by marginal likelihood on each training fold is
    scikit-learn's BayesianRidge (no intercept) on those rows."""
    from sklearn.linear_model import BayesianRidge

    u, y = _record(seed=11)
    window = LagWindow(3, 6)
    out, _ = _select(u, y, window, candidates=("ridge-ml",), cv_tuning="per-fold", noise_variance="tune")
    phi = regressor(u, window)
    n = y.size
    sse = 0.0
    for rows in _blocks(n, 5):
        train = np.setdiff1d(np.arange(n), rows)
        br = BayesianRidge(fit_intercept=False, tol=1e-12, max_iter=10000).fit(phi[train], y[train])
        sse += float(np.sum((y[rows] - phi[rows] @ br.coef_) ** 2))
    assert out.selection["ridge-ml"].cv_mse == pytest.approx(sse / n, rel=1e-4)


def test_the_smallest_cv_error_wins_and_the_result_is_its_all_rows_fit():
    u, y = _record()
    window = LagWindow(6, 10)
    res = ffid.fit_fir(u, y, n_ac=6, n_c=10, kernel="auto", candidates=QUICK, rng=0)
    sel = res.selection
    assert isinstance(sel, KernelSelection)
    assert sel.names == QUICK
    assert sum(c.chosen for c in sel.candidates) == 1
    assert sel.chosen.cv_mse == min(c.cv_mse for c in sel.candidates)
    direct = ffid.fit_fir(u, y, n_ac=6, n_c=10, kernel=sel.chosen.kernel, noise_variance=sel.chosen.noise_variance)
    np.testing.assert_allclose(res.coef, direct.coef, rtol=1e-10, atol=1e-12)
    assert res.kernel == sel.chosen.kernel
    assert res.tuning is not None and res.tuning.criterion == sel.chosen.criterion


@pytest.mark.filterwarnings("error::ffid.estimation.tuning.BoundaryWarning")
def test_the_chosen_candidates_warnings_are_issued_and_all_are_recorded():
    """dc-ml starts from the tc-ml optimum (as DC with corr = sqrt(decay)), which it fits first
    when tc-ml is not a candidate: its row records the warnings of both tunings."""
    u, y = _record()
    with pytest.warns(BoundaryWarning) as caught:
        tc = ffid.fit_fir(u, y, n_ac=6, n_c=10, kernel=ffid.TwoSided(causal=ffid.TC(), anticausal=ffid.TC()), tune="ml")
        start = ffid.TwoSided(**{side: ffid.DC(scale=k.scale, decay=k.decay, corr=np.sqrt(k.decay))
                                 for side, k in (("causal", tc.kernel.causal), ("anticausal", tc.kernel.anticausal))})
        direct = ffid.fit_fir(u, y, n_ac=6, n_c=10, kernel=start, tune="ml")
    with pytest.warns(BoundaryWarning) as again:
        res = ffid.fit_fir(u, y, n_ac=6, n_c=10, kernel="auto", candidates=("dc-ml",))
    expected = tuple(dict.fromkeys(f"BoundaryWarning: {w.message}" for w in caught))
    assert tuple(dict.fromkeys(f"BoundaryWarning: {w.message}" for w in again)) == expected
    assert res.selection["dc-ml"].notes == expected
    np.testing.assert_allclose(res.coef, direct.coef, rtol=1e-8, atol=1e-12)


def test_a_dc_kernel_with_corr_sqrt_decay_is_the_tc_kernel():
    from ffid.estimation.selection import _dc_from_tc  # noqa: PLC2701 -- the mapping the warm start relies on
    tc = ffid.TwoSided(causal=ffid.TC(scale=2.0, decay=0.8), anticausal=ffid.TC(scale=0.5, decay=0.6))
    window = LagWindow(7, 9)
    np.testing.assert_allclose(_dc_from_tc(tc).matrix(window), tc.matrix(window), rtol=1e-12, atol=1e-15)


def test_a_gcv_candidate_starts_from_the_ml_optimum_whatever_the_list():
    u, y = _record()
    alone = ffid.fit_fir(u, y, n_ac=6, n_c=10, kernel="auto", candidates=("tc-gcv",))
    both = ffid.fit_fir(u, y, n_ac=6, n_c=10, kernel="auto", candidates=("tc-ml", "tc-gcv"))
    assert alone.selection["tc-gcv"].kernel == both.selection["tc-gcv"].kernel
    assert alone.selection["tc-gcv"].cv_mse == both.selection["tc-gcv"].cv_mse


def test_least_squares_can_win():
    u, y = _record()
    res = ffid.fit_fir(u, y, n_ac=2, n_c=2, kernel="auto", candidates=("ls",))
    np.testing.assert_allclose(res.coef, ffid.fit_fir(u, y, n_ac=2, n_c=2).coef, rtol=1e-12)
    assert res.kernel is None and res.selection.chosen.name == "ls"


def test_per_fold_tuning_differs_from_once_but_keeps_the_all_rows_fit():
    u, y = _record()
    window = LagWindow(6, 10)
    once, _ = _select(u, y, window, candidates=("tc-ml",))
    per, _ = _select(u, y, window, candidates=("tc-ml",), cv_tuning="per-fold")
    assert once.kernel == per.kernel
    assert once.selection["tc-ml"].cv_mse != per.selection["tc-ml"].cv_mse
    assert per.selection.cv_tuning == "per-fold"


def test_failed_candidates_are_recorded_not_fatal():
    u, y = _record()
    out, _ = _select(u, y, LagWindow(6, 10), candidates=("ridge-gcv", "ridge-ml"), noise_variance="tune")
    failed = out.selection["ridge-gcv"]
    assert failed.failed and "GCV" in failed.error and failed.cv_mse is None and not failed.chosen
    assert out.selection.chosen.name == "ridge-ml"
    assert "failed: " in str(out.selection)


def test_all_candidates_failing_is_an_error_that_names_them():
    u, y = _record()
    with pytest.raises(ValidationError, match="every candidate failed.*ridge-gcv"):
        _select(u, y, LagWindow(6, 10), candidates=("ridge-gcv",), noise_variance="tune")


def test_seeded_selection_is_deterministic():
    u, y = _record()
    kw = dict(n_ac=6, n_c=10, kernel="auto", candidates=("tc-ml", "dc-gcv"), n_restarts=1, rng=5)
    a, b = ffid.fit_fir(u, y, **kw), ffid.fit_fir(u, y, **kw)
    np.testing.assert_array_equal(a.coef, b.coef)
    for ca, cb in zip(a.selection.candidates, b.selection.candidates):
        assert (ca.kernel, ca.cv_mse, ca.criterion_value) == (cb.kernel, cb.cv_mse, cb.criterion_value)


def test_a_candidate_does_not_depend_on_the_others_listed():
    u, y = _record()
    kw = dict(n_ac=6, n_c=10, kernel="auto", n_restarts=1, rng=5)
    alone = ffid.fit_fir(u, y, candidates=("dc-ml",), **kw).selection["dc-ml"]
    among = ffid.fit_fir(u, y, candidates=("ls", "tc-ml", "dc-ml"), **kw).selection["dc-ml"]
    assert (alone.kernel, alone.cv_mse) == (among.kernel, among.cv_mse)


def test_table_text_and_json():
    u, y = _record()
    res = ffid.fit_fir(u, y, n_ac=6, n_c=10, kernel="auto", candidates="ls, ridge-ml,tc-gcv")
    text = str(res.selection)
    for name in ("ls", "ridge-ml", "tc-gcv", "CV MSE", "CV fit %"):
        assert name in text
    assert sum(line.startswith("*") for line in text.splitlines()) == 1
    d = json.loads(json.dumps(res.to_dict()))["selection"]
    assert d["chosen"] == res.selection.chosen.name
    assert [c["name"] for c in d["candidates"]] == ["ls", "ridge-ml", "tc-gcv"]
    assert d["n_folds"] == 5 and d["split"] == "blocked" and d["cv_tuning"] == "once"
    assert all(0 <= c["cv_seconds"] <= c["seconds"] for c in d["candidates"])


def test_several_records_leave_one_out_by_default():
    u, y = _record(seed=1)
    u2, y2 = _record(seed=2)
    res = ffid.fit_fir([u, u2], [y, y2], n_ac=6, n_c=10, kernel="auto", candidates=("ls", "tc-ml"))
    assert res.selection.split == "records" and res.selection.n_folds == 2
    res = ffid.fit_fir([u, u2], [y, y2], n_ac=6, n_c=10, kernel="auto", candidates=("ls",), cv_folds=3)
    assert res.selection.split == "blocked" and res.selection.n_folds == 3


def test_kernel_fir_takes_the_options():
    u, y = _record()
    est = ffid.KernelFIR(n_ac=6, n_c=10, kernel="auto", candidates=("ls", "ridge-ml"), cv_folds=4).fit(u, y)
    assert est.result_.selection.n_folds == 4
    assert est.get_params()["candidates"] == ("ls", "ridge-ml")


@pytest.mark.parametrize("kwargs, exc, pattern", [
    (dict(candidates=("tc",)), ValidationError, "candidates must be names from"),
    (dict(candidates=()), ValidationError, "at least one"),
    (dict(candidates=("ls", "ls")), ValidationError, "must not repeat.*'ls'"),
    (dict(candidates=3), TypeError, "candidates must be a sequence"),
    (dict(cv_folds=1), ValidationError, "cv_folds must be an integer >= 2"),
    (dict(tune="ml"), ValidationError, "tunes each candidate by its own criterion"),
    (dict(kernel=None, cv_folds=3), ValidationError, "cv_folds and cv_split apply to tune='cv' or kernel='auto'"),
    (dict(kernel=Ridge(), candidates=("ls",)), ValidationError, "candidates applies to kernel='auto'"),
    (dict(kernel="Auto"), ValidationError, "kernel must be .*'auto'"),
])
def test_bad_options(kwargs, exc, pattern):
    u, y = _record()
    kw = dict(n_ac=2, n_c=2, kernel="auto")
    kw.update(kwargs)
    with pytest.raises(exc, match=pattern):
        ffid.fit_fir(u, y, **kw)


def test_estimate_needs_folds_of_the_same_window():
    u, y = _record()
    data = RegressionData.from_signals(u, y, LagWindow(2, 2))
    with pytest.raises(ValidationError, match="needs folds"):
        ffid.estimate(data, kernel="auto")
    with pytest.raises(ValidationError, match="folds applies to tune='cv' or kernel='auto'"):
        ffid.estimate(data, kernel=Ridge(), folds=Folds.from_signals(u, y, LagWindow(2, 2)))
    with pytest.raises(ValidationError, match="folds must be of the data's window"):
        ffid.estimate(data, kernel="auto", folds=Folds.from_signals(u, y, LagWindow(2, 3)))
    with pytest.raises(ValidationError, match="cv_tuning must be"):
        select_kernel(data, Folds.from_signals(u, y, LagWindow(2, 2)), cv_tuning="twice")
    with pytest.raises(TypeError, match="folds must be"):
        select_kernel(data, data)


def test_every_candidate_name_is_known():
    assert set(CANDIDATES) >= {"ls", "ridge-ml", "ridge-gcv", "tc-ml", "tc-gcv", "dc-ml", "dc-gcv", "obf-auto",
                               "obf+ridge-ml", "obf+tc-ml"}


# ---------------------------------------------------------------- real data: the CD-player arm


def _cd_player():
    """Inverse-model channel pair: u = column 3 (first output, measured), y = column 1 (first input)."""
    d = np.loadtxt(CD_PLAYER)
    return d[:, 2], d[:, 0]


def _validation_fit(u_val, y_val, window, coef):
    e = y_val - regressor(u_val, window) @ coef
    d = y_val - y_val.mean()
    return 100 * (1 - math.sqrt(float(e @ e) / float(d @ d)))


def _bayesian_ridge_fit(u_est, y_est, u_val, y_val, window):
    from sklearn.linear_model import BayesianRidge

    br = BayesianRidge(fit_intercept=False).fit(regressor(u_est, window), y_est)
    return _validation_fit(u_val, y_val, window, br.coef_)


def test_cd_player_file_is_the_daisy_set():
    d = np.loadtxt(CD_PLAYER)
    assert d.shape == (2048, 4) and np.all(np.isfinite(d))


def _check_cd_player(n_ac, n_c, candidates):
    u, y = _cd_player()
    half = u.size // 2
    window = LagWindow(n_ac, n_c)
    for est, val in ((slice(0, half), slice(half, None)), (slice(half, None), slice(0, half))):
        res = ffid.fit_fir(u[est], y[est], n_ac=n_ac, n_c=n_c, kernel="auto", candidates=candidates, rng=0)
        auto = _validation_fit(u[val], y[val], window, res.coef)
        ridge = _bayesian_ridge_fit(u[est], y[est], u[val], y[val], window)
        assert auto >= ridge - 0.3, (auto, ridge, str(res.selection))


def test_cd_player_arm_validates_as_well_as_bayesian_ridge_without_the_pole_search():
    _check_cd_player(20, 40, QUICK)


@pytest.mark.slow
@pytest.mark.parametrize("n_ac, n_c", [(20, 40), (100, 100)])
def test_cd_player_arm_validates_as_well_as_bayesian_ridge(n_ac, n_c):
    _check_cd_player(n_ac, n_c, CANDIDATES)


# ---------------------------------------------------- simulated systems: held-out data of the same system


def _check_against_the_best_single_kernel(u_est, y_est, u_val, y_val, n_ac, n_c):
    """kernel="auto" validates at least as well as the best single candidate, less one fit-% point."""
    window = LagWindow(n_ac, n_c)
    res = ffid.fit_fir(u_est, y_est, n_ac=n_ac, n_c=n_c, kernel="auto", rng=0)
    data = RegressionData.from_signals(u_est, y_est, window)
    singles = {}
    for c in res.selection.candidates:
        if c.failed:
            continue
        coef = (ffid.estimate(data).coef if c.kernel is None
                else ffid.estimate(data, kernel=c.kernel, noise_variance=c.noise_variance).coef)
        singles[c.name] = _validation_fit(u_val, y_val, window, coef)
    auto = _validation_fit(u_val, y_val, window, res.coef)
    assert auto >= max(singles.values()) - 1.0, (auto, singles)


@pytest.mark.slow
def test_case1_auto_is_within_a_point_of_the_best_single_kernel():
    from ffid.cases.case1 import Case1Setup, simulate_case1
    from ffid.systems import two_sided_impulse_response
    from ffid.cases.case1 import case1_inverse_system

    setup = Case1Setup()
    num, den = case1_inverse_system(dt=setup.dt)
    h = two_sided_impulse_response(num, den, n_ac=setup.sim_half_length, n_c=setup.sim_half_length)
    y_e, r_e = simulate_case1(np.random.default_rng([0, 0]), setup, h)
    y_v, r_v = simulate_case1(np.random.default_rng([0, 1]), setup, h)
    _check_against_the_best_single_kernel(y_e, r_e, y_v, r_v, setup.n_ac, setup.n_c)


@pytest.mark.slow
def test_printer_auto_is_within_a_point_of_the_best_single_kernel():
    from ffid.cases.case2 import Case2Setup
    from ffid.cases.printer import printer_loop
    from ffid.feedforward import closed_loop_experiment

    setup = Case2Setup()
    loop = printer_loop(setup.printer)
    exps = [closed_loop_experiment(loop, task.reference(setup.dt), noise="reference",
                                   noise_variance=setup.noise_variance, rng=np.random.default_rng([0, i]))
            for i, task in enumerate(setup.tasks)]
    _check_against_the_best_single_kernel(exps[0].y, exps[0].r_measured, exps[1].y, exps[1].r_measured,
                                          setup.n_ac, setup.n_c)
