"""Tests of fmu_contact.irregularity against closed forms, check values computed from Hamid et al.'s PSD
and statistical laws of the spectral representation."""

import math

import numpy as np
import pytest
from scipy import integrate, signal, stats

from fmu_contact.irregularity import (
    MeasuredProfile,
    NoIrregularity,
    SyntheticProfile,
    fra_psd,
    fra_rms,
    fra_variance,
)

# Hamid et al. 1983 (FRA): constants typed here independently of the code
K = 0.25
OMEGA_C = 0.8245  # rad/m
A_V_CM2 = {1: 1.2107, 2: 1.0181, 3: 0.6816, 4: 0.5376, 5: 0.2095, 6: 0.0339}  # cm^2 rad/m


def psd_si(omega, track_class):
    """FRA PSD in m^2/(rad/m): cm^2 -> m^2 is a factor 1e-4."""
    w = np.asarray(omega, dtype=float)
    return K * A_V_CM2[track_class] * 1e-4 * OMEGA_C**2 / (w**2 * (w**2 + OMEGA_C**2))


def band_variance_quad(track_class, lam_min, lam_max):
    val, _ = integrate.quad(
        psd_si, 2 * math.pi / lam_max, 2 * math.pi / lam_min, args=(track_class,), limit=200
    )
    return val


# ---------------------------------------------------------------------------- FRA spectrum


def test_fra_psd_in_si():
    w = np.array([0.05, 0.2, OMEGA_C, 3.0, 10.0])
    for tc in range(1, 7):
        assert fra_psd(w, tc) == pytest.approx(psd_si(w, tc), rel=1e-13)
    # high-frequency asymptote S ~ k A_v Omega_c^2 / Omega^4
    assert fra_psd(1e3, 4) == pytest.approx(K * 0.5376e-4 * OMEGA_C**2 / 1e12, rel=1e-6)


@pytest.mark.parametrize("tc", range(1, 7))
@pytest.mark.parametrize("band", [(1.0, 50.0), (1.524, 304.8), (0.5, 120.0)])
def test_fra_variance_closed_form_vs_quadrature(tc, band):
    assert fra_variance(tc, *band) == pytest.approx(band_variance_quad(tc, *band), rel=1e-9)


@pytest.mark.parametrize(
    "tc, lam_min, lam_max, rms_ref",
    [(6, 1.0, 50.0, 2.30e-3), (6, 1.524, 304.8, 6.29e-3), (1, 1.0, 50.0, 13.7e-3), (1, 1.524, 304.8, 37.6e-3)],
)
def test_fra_rms_reference_check_values(tc, lam_min, lam_max, rms_ref):
    assert fra_rms(tc, lam_min, lam_max) == pytest.approx(rms_ref, rel=0.01)
    assert math.sqrt(band_variance_quad(tc, lam_min, lam_max)) == pytest.approx(rms_ref, rel=0.01)


@pytest.mark.parametrize("tc", [0, 7, 2.0, True, "3", None])
def test_fra_rejects_bad_class(tc):
    with pytest.raises(ValueError, match="track_class"):
        fra_psd(1.0, tc)
    with pytest.raises(ValueError, match="track_class"):
        fra_variance(tc)


def test_fra_rejects_bad_band_and_omega():
    with pytest.raises(ValueError, match="omega"):
        fra_psd([1.0, 0.0], 3)
    with pytest.raises(ValueError, match="lambda_max must be > lambda_min"):
        fra_variance(3, 50.0, 1.0)
    with pytest.raises(ValueError, match="lambda_min"):
        fra_variance(3, -1.0, 50.0)


# ----------------------------------------------------------------------- synthesis, eq. 15-16


def test_harmonics_follow_corrected_eq16():
    lam_min, lam_max, n = 2.0, 40.0, 100
    p = SyntheticProfile.fra(3, 0.0, 10.0, seed=5, lambda_min=lam_min, lambda_max=lam_max, n_harmonics=n)
    w_inf, w_sup = 2 * math.pi / lam_max, 2 * math.pi / lam_min
    d_omega = (w_sup - w_inf) / n  # NOT (w_sup - w_inf) / 2 as printed in the paper
    k = np.arange(1, n + 1)
    assert p.omega == pytest.approx(w_inf + (k - 0.5) * d_omega, rel=1e-13)
    assert p.delta_omega == pytest.approx(d_omega, rel=1e-10)
    assert p.amplitude == pytest.approx(np.sqrt(2 * psd_si(p.omega, 3) * d_omega), rel=1e-13)
    assert p.variance_in_band() == pytest.approx(band_variance_quad(3, lam_min, lam_max), rel=1e-9)
    assert p.harmonic_variance() == pytest.approx(0.5 * np.sum(p.amplitude**2), rel=1e-13)


def test_phases_uniform_on_0_2pi():
    p = SyntheticProfile.fra(4, 0.0, 1.0, seed=11, realization=2, n_harmonics=4000)
    assert np.all(p.phase >= 0.0) and np.all(p.phase < 2 * math.pi)
    assert stats.kstest(p.phase / (2 * math.pi), "uniform").pvalue > 1e-3


def test_reproducible_and_independent_realisations():
    kw = dict(track_class=5, x_min=0.0, x_max=150.0, n_harmonics=500)
    a = SyntheticProfile.fra(seed=3, realization=1, **kw)
    b = SyntheticProfile.fra(seed=3, realization=1, **kw)
    x = np.linspace(0.0, 150.0, 17)
    np.testing.assert_array_equal(a.grid_z, b.grid_z)
    np.testing.assert_array_equal(a(x), b(x))
    others = [
        SyntheticProfile.fra(seed=3, realization=2, **kw),
        SyntheticProfile.fra(seed=4, realization=1, **kw),
        SyntheticProfile.fra(seed=1, realization=3, **kw),
    ]
    n = a.phase.size
    for o in others:
        assert not np.allclose(o.grid_z, a.grid_z)
        # independent uniform phases: sample correlation ~ N(0, 1/n); allow 4.5 sigma
        assert abs(np.corrcoef(a.phase, o.phase)[0, 1]) < 4.5 / math.sqrt(n)


@pytest.fixture(scope="module")
def quasi_period_samples():
    """Four realisations (class 6, default band and N) over one quasi-period 2 pi / dOmega.

    dx = 0.25 m < lambda_min / 2 is enough for these statistics (grid values are exact sums).
    """
    lam_min, lam_max, n = 1.0, 50.0, 2000
    d_omega = (2 * math.pi / lam_min - 2 * math.pi / lam_max) / n
    length = 2 * math.pi / d_omega
    return [
        SyntheticProfile.fra(6, 0.0, length, seed=2024, realization=r, dx=0.25) for r in range(4)
    ]


def test_spatial_variance_equals_band_integral(quasi_period_samples):
    # Over one quasi-period the cross terms of the random-phase sum average out, so the spatial
    # variance of ANY realisation equals sum a_k^2/2 ≈ ∫S dOmega (ergodicity in the mean square).
    target = band_variance_quad(6, 1.0, 50.0)
    for p in quasi_period_samples:
        z = p.grid_z
        assert np.mean(z**2) == pytest.approx(target, rel=0.03)
        assert p.rms() ** 2 == pytest.approx(target, rel=0.03)
        assert abs(np.mean(z)) < 0.05 * math.sqrt(target)


def test_welch_psd_matches_fra(quasi_period_samples):
    # S_f [m^2/(cycle/m)] at f [cycle/m] -> S_Omega = S_f / (2 pi) at Omega = 2 pi f.
    estimates = []
    for p in quasi_period_samples:
        f, s_f = signal.welch(p.grid_z, fs=1.0 / p.dx, window="hann", nperseg=1024, detrend=False)
        estimates.append(s_f / (2 * math.pi))
    omega = 2 * math.pi * f
    s_hat = np.mean(estimates, axis=0)
    ratio = s_hat / psd_si(np.where(omega > 0, omega, 1.0), 6)
    # octave bands inside the synthesis band (0.126 .. 6.28 rad/m), away from both edges.
    # Scatter of the 4-realisation mean measured over 10 seeds: <= 2.1 % per octave.
    for lo in (0.3, 0.6, 1.2, 2.4):
        m = (omega >= lo) & (omega < 2 * lo)
        assert np.mean(ratio[m]) == pytest.approx(1.0, abs=0.10), lo
    m = (omega >= 0.3) & (omega < 4.8)
    assert np.mean(ratio[m]) == pytest.approx(1.0, abs=0.04)
    # nothing above the band: beyond 1.5 Omega_sup (and below Nyquist 4 pi) only window leakage
    high = omega > 1.5 * 2 * math.pi
    assert np.count_nonzero(high) > 50
    assert np.all(s_hat[high] < 1e-3 * psd_si(2 * math.pi, 6))


def test_ensemble_variance_at_fixed_points():
    # E[z(x)^2] = sum a_k^2 / 2 ≈ ∫S over realisations; two points 1000 m apart are
    # practically uncorrelated, so 2 x 10000 samples: relative std of the estimate ≈ 1 %.
    r_count = 10_000
    z = np.array(
        [
            SyntheticProfile.fra(6, 0.0, 1000.0, seed=99, realization=r, dx=1000.0).grid_z
            for r in range(r_count)
        ]
    )
    target = band_variance_quad(6, 1.0, 50.0)
    assert np.mean(z**2) == pytest.approx(target, rel=0.03)
    assert abs(np.mean(z)) < 4.0 * math.sqrt(target / z.size)


# ------------------------------------------------------------------------ grid interpolation


def direct_sum(p, x):
    arg = np.multiply.outer(x, p.omega) + p.phase
    return np.sin(arg) @ p.amplitude, np.cos(arg) @ (p.amplitude * p.omega)


def test_default_grid_spacing_and_coverage():
    p = SyntheticProfile.fra(2, -12.5, 187.5, seed=1)
    assert p.dx <= 1.0 / 20 + 1e-15
    assert p.grid_x[0] == -12.5 and p.grid_x[-1] == 187.5
    assert np.allclose(np.diff(p.grid_x), p.dx, rtol=1e-9, atol=0)


@pytest.mark.parametrize("interpolation", ["cubic", "linear"])
def test_grid_interpolation_matches_direct_sum(interpolation):
    p = SyntheticProfile.fra(1, 0.0, 60.0, seed=8, realization=4, interpolation=interpolation)
    x = np.random.default_rng(0).uniform(0.0, 60.0, 3000)
    z_ref, dz_ref = direct_sum(p, x)
    assert p.evaluate_direct(x) == pytest.approx(z_ref, rel=1e-10, abs=1e-15)
    err = p(x) - z_ref
    h, a, w = p.dx, p.amplitude, p.omega
    if interpolation == "cubic":
        # cubic Hermite: |e| <= h^4/384 max|z''''|, |e'| <= sqrt(3)/216 h^3 max|z''''|
        # (Birkhoff & Priver 1967), and max|z''''| <= sum a_k Omega_k^4
        assert np.max(np.abs(err)) <= h**4 / 384 * np.sum(a * w**4)
        slope_err = p.slope(x) - dz_ref
        assert np.max(np.abs(slope_err)) <= math.sqrt(3) / 216 * h**3 * np.sum(a * w**4)
    else:
        # linear: |e| <= h^2/8 max|z''|; rms error = h^2 rms(z'') sqrt(1/120) for fine grids
        assert np.max(np.abs(err)) <= h**2 / 8 * np.sum(a * w**2)
        rms_pred = h**2 * math.sqrt(0.5 * np.sum(a**2 * w**4)) / math.sqrt(120)
        assert math.sqrt(np.mean(err**2)) == pytest.approx(rms_pred, rel=0.2)
    # nodes are exact
    assert p(p.grid_x[::50]) == pytest.approx(direct_sum(p, p.grid_x[::50])[0], rel=1e-9, abs=1e-15)


def test_shape_and_range_handling():
    p = SyntheticProfile.fra(4, 10.0, 60.0, seed=0, n_harmonics=200)
    assert np.shape(p(25.0)) == ()
    assert p(np.full((2, 3), 20.0)).shape == (2, 3)
    assert p(np.array([10.0, 60.0])).shape == (2,)  # both ends included
    for bad in (9.999, 60.001, float("nan")):
        with pytest.raises(ValueError, match=r"outside .*\[10\.0, 60\.0\] m"):
            p(np.array([20.0, bad]))
    with pytest.raises(ValueError, match="outside"):
        p.slope(61.0)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(n_harmonics=0), "n_harmonics"),
        (dict(seed=-1), "seed"),
        (dict(realization=1.5), "realization"),
        (dict(lambda_min=0.0), "lambda_min"),
        (dict(x_max=0.0), "x_max"),
        (dict(dx=-0.1), "dx"),
        (dict(interpolation="quadratic"), "interpolation"),
    ],
)
def test_synthetic_validation(kwargs, word):
    args = dict(track_class=3, x_min=0.0, x_max=10.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        SyntheticProfile.fra(**args)


def test_no_irregularity():
    p = NoIrregularity()
    assert p(np.array([-1e6, 0.0, 3.5])).tolist() == [0.0, 0.0, 0.0]
    assert p.slope(np.zeros((2, 2))).shape == (2, 2)
    assert p.rms() == 0.0


# --------------------------------------------------------------------------- measured CSV


def test_measured_round_trip(tmp_path):
    x = np.linspace(0.0, 100.0, 401)
    z = 1e-3 * np.sin(2 * math.pi * x / 13.0) + 2e-4
    path = tmp_path / "profile.csv"
    np.savetxt(path, np.column_stack([x, z]), delimiter=",", header="x_m,z_m", comments="", fmt="%.17g")
    p = MeasuredProfile.from_csv(path)
    np.testing.assert_array_equal(p.x, x)
    np.testing.assert_array_equal(p.z, z)
    assert p.x_min == 0.0 and p.x_max == 100.0
    np.testing.assert_allclose(p(x), z, rtol=0, atol=0)
    xm = 0.5 * (x[:-1] + x[1:])
    np.testing.assert_allclose(p(xm), 0.5 * (z[:-1] + z[1:]), rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(p.slope(xm), np.diff(z) / np.diff(x), rtol=1e-9)
    with pytest.raises(ValueError, match=r"\[0\.0, 100\.0\]"):
        p(100.5)


def test_measured_without_header_and_rms(tmp_path):
    path = tmp_path / "ramp.csv"
    path.write_text("0, 0\n\n# comment\n1.0, 1.0\n")
    p = MeasuredProfile.from_csv(path)
    # z = x on [0, 1]: rms = 1/sqrt(3); about the mean: 1/sqrt(12)
    assert p.rms() == pytest.approx(1 / math.sqrt(3), rel=1e-12)
    assert p.rms(remove_mean=True) == pytest.approx(1 / math.sqrt(12), rel=1e-12)


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("x,z\n0,0\n2,1\n1,2\n", r"line 4: .*strictly increasing"),
        ("x,z\n0,0\n1,1\n1,2\n", r"line 4: .*strictly increasing"),
        ("x,z\n0,0\n1,nan\n2,0\n", r"line 3: non-finite"),
        ("0,0\ninf,1\n", r"line 2: non-finite"),
        ("x,z\n0.0,0.0\n", r"at least 2 data rows; found 1"),
        ("", r"at least 2 data rows; found 0"),
        ("x,z\n0,0\n1,abc\n", r"line 3: non-numeric"),
        ("x,z\n0,0,1\n1,1,1\n", r"line 2: expected 2 .*columns"),
    ],
)
def test_measured_malformed(tmp_path, text, pattern):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=pattern) as info:
        MeasuredProfile.from_csv(path)
    assert "bad.csv" in str(info.value)


def test_measured_from_arrays_validation():
    with pytest.raises(ValueError, match="row 2: .*strictly increasing"):
        MeasuredProfile([0.0, 1.0, 0.5], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="row 1: non-finite z"):
        MeasuredProfile([0.0, 1.0], [0.0, np.nan])
    with pytest.raises(ValueError, match="same length"):
        MeasuredProfile([0.0, 1.0], [0.0])


@pytest.mark.parametrize("interpolation", ["cubic", "linear"])
def test_a_few_points_give_the_array_paths_values_bit_for_bit(interpolation):
    """Up to FEW_POINTS positions are evaluated with Python floats; the values equal the
    array path's (more points) bit for bit, the grid's last point included, and positions
    outside the range are refused the same way."""
    from fmu_contact.irregularity import FEW_POINTS

    p = SyntheticProfile.fra(4, 0.0, 104.0, seed=3, realization=1, interpolation=interpolation)
    rng = np.random.default_rng(5)
    x = np.r_[0.0, 104.0, rng.uniform(0.0, 104.0, 40)]
    many = p(x)                                   # the array path
    assert x.size > FEW_POINTS
    for k in range(0, x.size, FEW_POINTS):
        few = x[k:k + FEW_POINTS]
        assert np.array_equal(p(few), many[k:k + FEW_POINTS])
    for bad in (np.array([1.0, 104.5]), np.array([np.nan])):
        with pytest.raises(ValueError, match="outside the irregularity profile range"):
            p(bad)
