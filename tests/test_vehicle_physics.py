"""Vehicle physics (no FMI): static equilibrium, free vibration, integrator order and stability.

Reference values are computed here from the parameters and closed forms (free-body
estimates, characteristic polynomials, scipy's expm / solve_ivp), never from the code under
test.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from fmu_vehicle.aln668 import WHEEL_Z, Aln668Parameters, build_aln668
from fmu_vehicle.integrator import TrapezoidalIntegrator, substep_count
from fmu_vehicle.sprung import SprungParameters, build_sprung

G = 9.81
# one-rail (half) values of the ALn 668 assumption set (docs/parameters.md)
M_BODY, J_BODY, M_BOGIE, J_BOGIE, M_WHEEL = 13_000.0, 0.6e6, 1_250.0, 900.0, 750.0
K1, C1, K2, C2 = 1.2e6, 10e3, 0.4e6, 20e3
L_HALF, L_WHEEL = 15.94 / 2, 2.45 / 2


def sprung_params(n: int = 1, ms: float = 3875.0, mu: float = 750.0, k: float = 1.7e5, c: float = 2e3,
                  spacing: float = 2.45) -> SprungParameters:
    return SprungParameters((mu,) * n, (ms,) * n, (k,) * n, (c,) * n, tuple(spacing * j for j in range(n)))


def zero_crossing_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """Frequency [Hz] from the linearly interpolated zero crossings of y(t) (any number of periods)."""
    s = np.signbit(y)
    idx = np.nonzero(s[1:] != s[:-1])[0]
    tc = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    return (len(tc) - 1) / (2.0 * (tc[-1] - tc[0]))


def simulate(integ: TrapezoidalIntegrator, x0: np.ndarray, f: np.ndarray, h: float, n_steps: int) -> np.ndarray:
    out = np.empty((n_steps + 1, x0.size))
    out[0] = x = x0
    for k in range(n_steps):
        x = integ.step(x, h, f)
        out[k + 1] = x
    return out


# ----------------------------------------------------------------------------- static
@pytest.mark.parametrize("payload", [0.0, 5_100.0])
def test_aln668_static_forces_carry_half_the_weight(payload):
    model = build_aln668(Aln668Parameters(payload=payload))
    forces = model.static_state(np.zeros(4)).forces
    half_weight = 0.5 * (37_000.0 + payload) * G
    assert forces.sum() == pytest.approx(half_weight, rel=1e-12)
    # symmetric vehicle: each wheel carries (m_c / 4 + m_b / 2 + m_w) g
    per_wheel = (0.5 * (26_000.0 + payload) / 4 + M_BOGIE / 2 + M_WHEEL) * G
    np.testing.assert_allclose(forces, per_wheel, rtol=1e-12)
    if payload == 0.0:
        assert per_wheel == pytest.approx(37_000 * G / 8, rel=1e-12)  # 45.4 kN


def test_aln668_static_state_with_uneven_wheels_is_statically_determinate():
    """Body on two bogies on two wheelsets each: the loads do not depend on the wheel heights."""
    model = build_aln668(Aln668Parameters())
    w = np.array([1e-3, 0.4e-3, -0.2e-3, 0.7e-3])
    st = model.static_state(w)
    np.testing.assert_allclose(st.forces, model.static_state(np.zeros(4)).forces, rtol=1e-10)
    np.testing.assert_array_equal(st.q[list(WHEEL_Z)], w)
    # bogie pitch follows its wheels: phi = (z_lead - z_trail) / wheelbase (nose-down positive)
    assert st.q[3] == pytest.approx((w[0] - w[1]) / 2.45, rel=1e-9)
    # secondary deflection = (m_c g / 2) / k2; primary = wheel load minus wheelset weight over k1
    z_b1 = (w[0] + w[1]) / 2 + (M_BODY / 2 + M_BOGIE) * G / (2 * K1)
    assert st.q[2] == pytest.approx(z_b1, rel=1e-9)
    z_b2 = (w[2] + w[3]) / 2 + (M_BODY / 2 + M_BOGIE) * G / (2 * K1)
    z_c = (z_b1 + z_b2) / 2 + M_BODY / 2 * G / K2
    assert st.q[0] == pytest.approx(z_c, rel=1e-9)
    assert st.q[1] == pytest.approx((z_b1 - z_b2) / 15.94, rel=1e-9)


def test_wheel_offsets_follow_the_published_geometry():
    model = build_aln668(Aln668Parameters())
    np.testing.assert_allclose(model.wheel_offsets, [0.0, 2.45, 15.94, 18.39], rtol=1e-14)
    np.testing.assert_allclose(model.wheel_positions(100.0, 25.0, 2.0), [150.0, 147.55, 134.06, 131.61], rtol=1e-14)


@pytest.mark.parametrize("vehicle", ["aln668", "sprung"])
def test_static_start_stays_at_rest(vehicle):
    model = build_aln668(Aln668Parameters(payload=5_100.0)) if vehicle == "aln668" else build_sprung(sprung_params(3))
    w = np.linspace(1e-3, 2e-3, model.n_wheels)
    st = model.static_state(w)
    integ = TrapezoidalIntegrator(model.mass, model.damping, model.stiffness)
    n = model.n_dof
    x = np.concatenate([st.q, np.zeros(n)])
    f = model.generalised_load(st.forces)
    worst = 0.0
    for _ in range(5_000):
        x = integ.step(x, 1e-3, f)
        worst = max(worst, np.max(np.abs(model.accelerations(x[:n], x[n:], st.forces))))
    assert worst < 1e-9 * G
    np.testing.assert_allclose(x[:n], st.q, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- free vibration
def _fixed_wheel_system(model):
    fr = [i for i in range(model.n_dof) if i not in WHEEL_Z]
    ix = np.ix_(fr, fr)
    return model.mass[ix], model.damping[ix], model.stiffness[ix]


def _two_dof_lowest(m1, m2, k11, k12, k22):
    """Lowest natural frequency [Hz] of M = diag(m1, m2), K = [[k11, k12], [k12, k22]]."""
    a, b, c = m1 * m2, -(k11 * m2 + k22 * m1), k11 * k22 - k12**2
    lam = (-b - math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return math.sqrt(lam) / (2 * math.pi)


@pytest.mark.parametrize("mode", ["bounce", "pitch"])
def test_aln668_body_frequencies_on_rigid_track(mode):
    """Undamped body bounce / pitch with the wheelsets held (rigid track), measured from zero crossings.

    Estimate: per body end the secondary k2 in series with the two primaries 2 k1,
    k_end = k2 2k1 / (k2 + 2k1); bounce f = sqrt(2 k_end / m_c) / 2pi, pitch
    f = sqrt(2 k_end L^2 / J_c) / 2pi. It neglects the bogie mass (1250 kg per end against
    6500 kg of body per end, moving ~15 % of the body amplitude): that lowers the frequency by
    ~0.2-0.3 %, so 1 % tolerance. The exact symmetric (bounce) or antisymmetric (pitch) 2-DOF
    reduction body + bogie pair must match to 0.05 % (trapezoidal period error (w h)^2 / 12).
    """
    model = build_aln668(Aln668Parameters(primary_damping=0.0, secondary_damping=0.0, gravity=0.0))
    m, c, k = _fixed_wheel_system(model)
    integ = TrapezoidalIntegrator(m, c, k)
    load = np.zeros(6)
    load[0 if mode == "bounce" else 1] = 1e4  # body force / moment: starts mostly in the body mode
    x0 = np.concatenate([np.linalg.solve(k, load), np.zeros(6)])
    h, n_steps = 1e-3, 30_000
    traj = simulate(integ, x0, np.zeros(6), h, n_steps)
    y = traj[:, 0] if mode == "bounce" else traj[:, 1]
    measured = zero_crossing_frequency(h * np.arange(n_steps + 1), y)

    k_end = K2 * 2 * K1 / (K2 + 2 * K1)
    if mode == "bounce":
        estimate = math.sqrt(2 * k_end / M_BODY) / (2 * math.pi)
        # coordinates (z_c, z_b) with z_b1 = z_b2: PE = k2 (z_c - z_b)^2 + 2 k1 z_b^2
        exact = _two_dof_lowest(M_BODY, 2 * M_BOGIE, 2 * K2, -2 * K2, 2 * K2 + 4 * K1)
    else:
        estimate = math.sqrt(2 * k_end * L_HALF**2 / J_BODY) / (2 * math.pi)
        # coordinates (phi_c, y) with z_b1 = -z_b2 = y: PE = k2 (L phi - y)^2 + 2 k1 y^2
        exact = _two_dof_lowest(J_BODY, 2 * M_BOGIE, 2 * K2 * L_HALF**2, -2 * K2 * L_HALF, 2 * K2 + 4 * K1)
    assert measured == pytest.approx(estimate, rel=0.01)
    assert measured == pytest.approx(exact, rel=5e-4)
    expected = {"bounce": 1.156, "pitch": 1.356}[mode]  # the estimates, README
    assert estimate == pytest.approx(expected, abs=1e-3)


def test_aln668_damped_body_modes_match_measured_decay():
    """With damping: damped frequency and decay of the bounce response equal the lowest
    eigenvalue pair of the (wheels-held) system within 1 %."""
    model = build_aln668(Aln668Parameters(gravity=0.0))
    m, c, k = _fixed_wheel_system(model)
    integ = TrapezoidalIntegrator(m, c, k)
    load = np.zeros(6)
    load[0] = 1e4
    x0 = np.concatenate([np.linalg.solve(k, load), np.zeros(6)])
    h, n_steps = 1e-3, 4_000
    y = simulate(integ, x0, np.zeros(6), h, n_steps)[:, 0]
    t = h * np.arange(n_steps + 1)
    peaks = [i for i in range(1, n_steps) if abs(y[i]) >= abs(y[i - 1]) and abs(y[i]) >= abs(y[i + 1])]
    # successive extrema alternate in sign, half a damped period apart
    t_pk, y_pk = t[peaks[:4]], np.abs(y[peaks[:4]])
    f_d = 1.0 / (2.0 * np.mean(np.diff(t_pk)))
    delta = np.mean(np.log(y_pk[:-1] / y_pk[1:]))  # per half period
    zeta = delta / math.sqrt(math.pi**2 + delta**2)
    a = np.block([[np.zeros((6, 6)), np.eye(6)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    lam = np.linalg.eigvals(a)
    low = min((x for x in lam if x.imag > 0), key=abs)
    assert f_d == pytest.approx(low.imag / (2 * math.pi), rel=0.01)
    assert zeta == pytest.approx(-low.real / abs(low), rel=0.03)


def _quarter_car_roots(ms, mu, k, c, kt):
    """Roots of det(lam^2 M + lam C + K) for the sprung mass on k, c over m_u on a ground spring kt."""
    return np.roots([ms * mu, c * (ms + mu), ms * (k + kt) + mu * k, c * kt, k * kt])


@pytest.mark.parametrize("kt", [0.0, 1.3e9, 5e6])
def test_sprung_eigenvalues_match_the_characteristic_polynomial(kt):
    ms, mu, k, c = 3875.0, 750.0, 1.7e5, 4e3
    model = build_sprung(sprung_params(2, ms, mu, k, c))
    kk = model.stiffness + kt * model.input_matrix @ model.input_matrix.T  # wheels on a ground spring kt
    n = model.n_dof
    a = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-model.mass_inverse @ kk, -model.mass_inverse @ model.damping]])
    lam = list(np.linalg.eigvals(a))
    ref = _quarter_car_roots(ms, mu, k, c, kt)
    ref = np.concatenate([ref, ref])  # two identical independent wheels
    scale = np.max(np.abs(ref))
    for r in ref:  # match each root to the nearest remaining eigenvalue
        i = int(np.argmin([abs(x - r) for x in lam]))
        assert abs(lam.pop(i) - r) < 1e-6 * scale, (r, lam)
    lam = np.linalg.eigvals(a)
    if kt == 0.0:  # free-floating: rigid mode (0, 0) and the relative mode in closed form
        mu_red = ms * mu / (ms + mu)
        wn, zeta = math.sqrt(k / mu_red), c / (2 * math.sqrt(k * mu_red))
        osc = [x for x in lam if x.imag > 1e-6]
        for x in osc:
            assert abs(x) == pytest.approx(wn, rel=1e-9)
            assert -x.real / abs(x) == pytest.approx(zeta, rel=1e-9)


def test_sprung_free_decay_measured_vs_closed_form():
    """Force step on a free-floating sprung mass: relative motion rings at w_d = w_n sqrt(1 - zeta^2)
    with w_n^2 = k (m_s + m_u) / (m_s m_u) and zeta = c / (2 sqrt(k mu)); the centre of mass
    accelerates at -dP / (m_s + m_u) exactly."""
    ms, mu, k, c = 3875.0, 750.0, 1.7e5, 500.0
    model = build_sprung(sprung_params(1, ms, mu, k, c))
    st = model.static_state(np.zeros(1))
    integ = TrapezoidalIntegrator(model.mass, model.damping, model.stiffness)
    dp = 1e4
    f = model.generalised_load(st.forces + dp)
    h, n_steps = 5e-4, 20_000
    traj = simulate(integ, np.concatenate([st.q, np.zeros(2)]), f, h, n_steps)
    t = h * np.arange(n_steps + 1)
    mu_red = ms * mu / (ms + mu)
    e_final = st.q[0] - st.q[1] + dp * ms / (ms + mu) / k  # k e = m_s (g - a_cm), a_cm = -dp / (m_s + m_u)
    rel = traj[:, 0] - traj[:, 1] - e_final
    wn, zeta = math.sqrt(k / mu_red), c / (2 * math.sqrt(k * mu_red))
    assert zero_crossing_frequency(t, rel) == pytest.approx(wn * math.sqrt(1 - zeta**2) / (2 * math.pi), rel=1e-4)
    z_cm = (ms * traj[:, 0] + mu * traj[:, 1]) / (ms + mu)
    z_cm0 = (ms * st.q[0] + mu * st.q[1]) / (ms + mu)
    np.testing.assert_allclose(z_cm - z_cm0, -0.5 * dp / (ms + mu) * t**2, rtol=1e-9, atol=1e-12)
    # the maxima decay like exp(-zeta wn t): slope of log(peak) against time
    pk = [i for i in range(1, n_steps) if rel[i] > 0 and rel[i] >= rel[i - 1] and rel[i] >= rel[i + 1]]
    slope = np.polyfit(t[pk], np.log(rel[pk]), 1)[0]
    assert -slope == pytest.approx(zeta * wn, rel=0.01)


# ----------------------------------------------------------------------------- integrator
def _exact_constant_force(model, x0, f, t):
    """x(t) for x' = A x + G f, f constant: expm of the augmented matrix [[A, G f], [0, 0]]."""
    n = model.n_dof
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(model.mass, model.stiffness),
                                                  -np.linalg.solve(model.mass, model.damping)]])
    b = np.concatenate([np.zeros(n), np.linalg.solve(model.mass, f)])
    aug = np.zeros((2 * n + 1, 2 * n + 1))
    aug[: 2 * n, : 2 * n], aug[: 2 * n, -1] = a, b
    return (expm(aug * t) @ np.concatenate([x0, [1.0]]))[: 2 * n]


def _ratios(errors):
    return [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]


def test_second_order_convergence_constant_force():
    """Error at T = 0.4 s vs the exact (expm) solution: ratio ~ 4 per halving of h."""
    model = build_aln668(Aln668Parameters())
    st = model.static_state(np.zeros(4))
    x0 = np.concatenate([st.q, np.zeros(10)])
    x0[6 + 10] = 0.05  # front wheelset moving down at 5 cm/s: excites every mode
    f = model.generalised_load(st.forces * np.array([1.2, 0.9, 1.0, 1.1]))
    t_end = 0.4
    ref = _exact_constant_force(model, x0, f, t_end)
    integ = TrapezoidalIntegrator(model.mass, model.damping, model.stiffness)
    errors = []
    for n in (100, 200, 400, 800):
        x = simulate(integ, x0, f, t_end / n, n)[-1]
        errors.append(np.max(np.abs(x[:10] - ref[:10])))
    ratios = _ratios(errors)
    assert all(3.8 < r < 4.2 for r in ratios), ratios


def test_second_order_convergence_with_internal_substeps():
    """One communication step of 0.05 s split into N substeps (as the FMU does with
    max_internal_step): error vs exact ~ N^-2."""
    model = build_sprung(sprung_params(1, c=2e3))
    st = model.static_state(np.zeros(1))
    x0 = np.concatenate([st.q, np.zeros(2)])
    f = model.generalised_load(st.forces + 5e3)
    h = 0.05
    ref = _exact_constant_force(model, x0, f, h)
    integ = TrapezoidalIntegrator(model.mass, model.damping, model.stiffness)
    errors = []
    for n_sub in (4, 8, 16, 32):
        assert substep_count(h, h / n_sub) == n_sub
        errors.append(np.max(np.abs(integ.step(x0, h, f, n_sub=n_sub)[:2] - ref[:2])))
    ratios = _ratios(errors)
    assert all(3.8 < r < 4.2 for r in ratios), ratios
    # composed propagator = the same number of explicit substeps
    x = x0
    for _ in range(32):
        x = integ.step(x, h / 32, f)
    np.testing.assert_allclose(integ.step(x0, h, f, n_sub=32), x, rtol=1e-12, atol=1e-15)


def test_second_order_convergence_smooth_force():
    """First-order-hold force f(t) = F sin(w t) on the wheel: ratio ~ 4 vs solve_ivp (DOP853)."""
    model = build_sprung(sprung_params(1, c=2e3))
    kk = model.stiffness + 1e7 * model.input_matrix @ model.input_matrix.T  # wheel on a 10 MN/m spring
    integ = TrapezoidalIntegrator(model.mass, model.damping, kk)
    w = 30.0

    def force(t):
        return np.array([0.0, -1e4 * math.sin(w * t)])

    def rhs(t, y):
        return np.concatenate([y[2:], np.linalg.solve(model.mass, force(t) - model.damping @ y[2:] - kk @ y[:2])])

    t_end = 1.0
    ref = solve_ivp(rhs, (0.0, t_end), np.zeros(4), method="DOP853", rtol=1e-12, atol=1e-15).y[:, -1]
    errors = []
    for n in (400, 800, 1600):
        h, x = t_end / n, np.zeros(4)
        for i in range(n):
            x = integ.step(x, h, force(i * h), force((i + 1) * h))
        errors.append(np.max(np.abs(x[:2] - ref[:2])))
    ratios = _ratios(errors)
    assert all(3.8 < r < 4.2 for r in ratios), ratios


def test_unconditionally_stable():
    """Spectral radius of the one-step map <= 1 for any step (A-stability), undamped and damped."""
    for damping in (0.0, 1.0):
        p = Aln668Parameters(primary_damping=20e3 * damping, secondary_damping=40e3 * damping)
        model = build_aln668(p)
        kk = model.stiffness + 1.3e9 * model.input_matrix @ model.input_matrix.T  # stiff contact
        integ = TrapezoidalIntegrator(model.mass, model.damping, kk)
        for h in np.logspace(-6, 2, 17):
            phi, _ = integ.substep_matrices(h)
            assert np.max(np.abs(np.linalg.eigvals(phi))) <= 1.0 + 1e-9


def test_substep_count():
    assert substep_count(1e-3, 1e-3) == 1
    assert substep_count(1e-4, 1e-3) == 1
    assert substep_count(2.5e-3, 1e-3) == 3
    assert substep_count(3 * 0.1, 0.1) == 3  # 0.30000000000000004 / 0.1 must not give 4
    with pytest.raises(ValueError):
        substep_count(0.0, 1e-3)


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("field, value", [("body_mass", 0.0), ("bogie_inertia", -1.0), ("primary_stiffness", 0.0),
                                          ("secondary_damping", -1.0), ("payload", -5.0), ("body_mass", math.nan)])
def test_aln668_rejects_bad_parameters(field, value):
    with pytest.raises(ValueError, match=field):
        build_aln668(Aln668Parameters(**{field: value}))


def test_aln668_rejects_overlapping_bogies():
    with pytest.raises(ValueError, match="bogie_wheelbase"):
        build_aln668(Aln668Parameters(bogie_wheelbase=16.0))


def test_sprung_rejects_bad_parameters():
    with pytest.raises(ValueError, match=r"offsets\[3\]"):
        build_sprung(SprungParameters((750.0,) * 3, (3875.0,) * 3, (1e5,) * 3, (1e3,) * 3, (0.0, 2.0, 2.0)))
    with pytest.raises(ValueError, match=r"stiffness\[2\]"):
        build_sprung(SprungParameters((750.0,) * 2, (3875.0,) * 2, (1e5, 0.0), (1e3,) * 2, (0.0, 2.0)))
    with pytest.raises(ValueError, match="one per wheel"):
        build_sprung(SprungParameters((750.0,) * 2, (3875.0,) * 2, (1e5,) * 2, (1e3,) * 2, (0.0,)))
