"""Tests of fmu_contact.contact against closed forms and check values of Sun & Dhanasekar's 2002 formula."""

import math

import numpy as np
import pytest

from fmu_contact.contact import ContactMonitor, HertzContact, hertz_coefficient

# check values computed from Sun & Dhanasekar 2002 (G = 3.86 R^-0.115 1e-8), quoted with their rounding
R_WHEEL = 0.46  # m (920 mm ALn 668 wheel)
W_STATIC = 45.4e3  # N, static wheel load (37 000 kg x 9.81 / 8, ALn 668 empty)


def half_unit(value, digits):
    """Rounding tolerance of a value quoted with `digits` significant figures."""
    return 0.5 * 10 ** (math.floor(math.log10(abs(value))) - digits + 1)


def test_coefficient_reference_values():
    c_h = hertz_coefficient(R_WHEEL)
    g = c_h ** (-2.0 / 3.0)
    assert g == pytest.approx(4.22e-8, abs=half_unit(4.22e-8, 3))
    assert c_h == pytest.approx(1.15e11, abs=half_unit(1.15e11, 3))


def test_coefficient_unit_radius_is_the_bare_constant():
    # R = 1 m: R^-0.115 = 1, so G = 3.86e-8 exactly
    assert hertz_coefficient(1.0) == pytest.approx(3.86e-8 ** -1.5, rel=1e-14)
    # radius scaling: C_H ∝ R^(0.115 * 1.5)
    assert hertz_coefficient(0.5) / hertz_coefficient(0.25) == pytest.approx(2 ** 0.1725, rel=1e-12)


def test_static_compression_and_linear_stiffness_reference():
    contact = HertzContact.from_wheel_radius(R_WHEEL)
    delta = contact.compression(W_STATIC)
    assert delta == pytest.approx(5.4e-5, abs=half_unit(5.4e-5, 2))
    k_lin = contact.linearised_stiffness(W_STATIC)
    assert k_lin == pytest.approx(1.3e9, abs=half_unit(1.3e9, 2))
    # static start on a rigid, smooth rail: the compression carries exactly the wheel load
    assert contact.force(delta, 0.0, 0.0) == pytest.approx(W_STATIC, rel=1e-12)


def test_force_closed_form_and_separation():
    c_h = 1.0e11
    contact = HertzContact(c_h)
    z_w = np.array([1.0e-4, 5.0e-5, 0.0, -2.0e-5, 3.0e-5])
    z_r = np.array([2.0e-5, 1.0e-5, 0.0, 0.0, 1.0e-5])
    z_0 = np.array([0.0, 4.0e-5, 0.0, 0.0, 2.0e-5])  # last two wheels: delta = 0 and < 0
    p = contact.force(z_w, z_r, z_0)
    expected = [c_h * 8.0e-5 ** 1.5, 0.0, 0.0, 0.0, 0.0]
    assert p == pytest.approx(expected, rel=1e-12, abs=0.0)
    assert np.all(p >= 0.0)
    assert contact.in_contact(z_w, z_r, z_0).tolist() == [True, False, False, False, False]


def test_sign_convention_rail_lower_means_less_force():
    contact = HertzContact.from_wheel_radius(R_WHEEL)
    base = contact.force(6.0e-5, 0.0, 0.0)
    assert contact.force(6.0e-5, 0.0, 1.0e-5) < base  # z_0 > 0: rail top lower, wheel unloads
    assert contact.force(6.0e-5, 1.0e-5, 0.0) < base  # rail deflects downward
    assert contact.force(7.0e-5, 0.0, 0.0) > base  # wheel moves downward


def test_force_out_argument_and_broadcast():
    contact = HertzContact(1.0e11)
    out = np.empty(4)
    z_w = np.full(4, 1.0e-4)
    res = contact.force(z_w, np.zeros(4), 2.0e-5, out=out)
    assert res is out
    assert out == pytest.approx(np.full(4, 1.0e11 * 8.0e-5 ** 1.5), rel=1e-12)
    assert np.shape(contact.force(1.0e-4, 0.0, 0.0)) == ()


def test_compression_inverts_force():
    contact = HertzContact.from_wheel_radius(R_WHEEL)
    p = np.array([0.0, 1.0, 1.0e3, 45.4e3, 3.0e5])
    assert contact.force(contact.compression(p), 0.0, 0.0) == pytest.approx(p, rel=1e-12, abs=1e-9)
    delta = np.array([1.0e-7, 1.0e-5, 2.0e-4])
    assert contact.compression(contact.force(delta, 0.0, 0.0)) == pytest.approx(delta, rel=1e-12)


def test_tangent_stiffness_vs_finite_difference():
    contact = HertzContact.from_wheel_radius(R_WHEEL)
    delta = np.array([1.0e-6, 1.0e-5, 5.4e-5, 2.0e-4])
    h = 1.0e-10
    fd = (contact.force(delta + h, 0.0, 0.0) - contact.force(delta - h, 0.0, 0.0)) / (2 * h)
    assert contact.stiffness(delta, 0.0, 0.0) == pytest.approx(fd, rel=1e-6)
    # zero in separation and at first touch
    assert contact.stiffness(np.array([-1.0e-5, 0.0]), 0.0, 0.0).tolist() == [0.0, 0.0]


@pytest.mark.parametrize("radius", [0.0, -0.46, float("nan"), float("inf"), "abc", None, True])
def test_invalid_wheel_radius(radius):
    with pytest.raises(ValueError, match=r"wheel_radius.*> 0"):
        hertz_coefficient(radius)


def test_invalid_coefficient_and_force():
    with pytest.raises(ValueError, match="c_h"):
        HertzContact(-1.0)
    contact = HertzContact(1.0e11)
    with pytest.raises(ValueError, match=">= 0"):
        contact.compression(-1.0)
    with pytest.raises(ValueError, match=">= 0"):
        contact.compression([1.0, float("nan")])


def test_contact_monitor_counts_events_and_time():
    mon = ContactMonitor(3)
    dt = 1.0e-4
    # wheel 0: contact, lost 2 steps, back, lost 1 step -> 2 events, 3 dt lost, longest 2 dt
    # wheel 1: always in contact; wheel 2: lost from step 2 to the end -> 1 event, 4 dt
    states = [
        [True, True, True],
        [False, True, False],
        [False, True, False],
        [True, True, False],
        [False, True, False],
    ]
    for s in states:
        mon.update(np.array(s), dt)
    assert mon.events.tolist() == [2, 0, 1]
    assert mon.time_lost == pytest.approx([3 * dt, 0.0, 4 * dt], rel=1e-12)
    assert mon.longest_loss == pytest.approx([2 * dt, 0.0, 4 * dt], rel=1e-12)
    assert mon.in_contact.tolist() == [False, True, False]
    mon.reset()
    assert mon.events.tolist() == [0, 0, 0] and mon.time_lost.tolist() == [0.0, 0.0, 0.0]


def test_contact_monitor_initial_state_and_validation():
    mon = ContactMonitor(2, initially_in_contact=False)
    mon.update([False, True], 0.5)
    assert mon.events.tolist() == [0, 0]  # starting out of contact is not a loss event
    assert mon.time_lost.tolist() == [0.5, 0.0]
    with pytest.raises(ValueError, match="shape"):
        mon.update([True, True, True], 0.1)
    with pytest.raises(ValueError, match="dt"):
        mon.update([True, True], -1.0)
    with pytest.raises(ValueError, match="n_wheels"):
        ContactMonitor(0)


def test_force_and_stiffness_are_the_force_and_its_derivative():
    import numpy as np

    from fmu_contact.contact import HertzContact

    c = HertzContact(8.7e10)
    d = np.array([-1e-5, 0.0, 3e-5, 1.2e-4])
    F, k = c.force_and_stiffness(d)
    assert np.array_equal(F, c.force_from_penetration(d)) or np.allclose(F, c.force_from_penetration(d), rtol=1e-15)
    h = 1e-9
    fd = (c.force_from_penetration(d + h) - c.force_from_penetration(d - h)) / (2 * h)
    assert np.allclose(k[2:], fd[2:], rtol=1e-6) and np.all(k[:2] == 0.0)
