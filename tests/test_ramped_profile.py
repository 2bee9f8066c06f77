"""The fade-in used for the static start with irregularity."""
import numpy as np

from fmu_contact.irregularity import RampedProfile, SyntheticProfile


def test_ramp_is_zero_before_start_full_after_and_slope_is_the_derivative():
    base = SyntheticProfile.fra(6, 0.0, 100.0, seed=3)
    r = RampedProfile(base, 20.0, 5.0)
    x = np.linspace(0.0, 20.0, 50)
    assert np.all(r(x) == 0.0) and np.all(r.slope(x) == 0.0)
    x = np.linspace(25.0, 100.0, 50)
    np.testing.assert_array_equal(r(x), base(x))
    x = np.linspace(19.0, 26.0, 701)
    h = 1e-6
    fd = (r(x + h) - r(x - h)) / (2 * h)
    np.testing.assert_allclose(r.slope(x), fd, rtol=0, atol=1e-6 * np.abs(fd).max() + 1e-12)


def test_values_past_the_ramp_are_the_weighted_ones_bit_for_bit():
    # the shortcut for points all past the ramp gives what the weight (exactly 1 there) gives;
    # a group straddling the ramp's end takes the weighted path for every point
    base = SyntheticProfile.fra(6, 0.0, 100.0, seed=3)
    r = RampedProfile(base, 20.0, 5.0)
    x = np.array([25.0, 25.0 + 1e-12, 30.3, 99.9])
    weighted = r._weight(r._s(x)) * base(x)
    np.testing.assert_array_equal(r(x), weighted)
    np.testing.assert_array_equal(r(x), base(x))
    mixed = np.array([24.0, 26.0])
    np.testing.assert_array_equal(r(mixed), r._weight(r._s(mixed)) * base(mixed))
    assert abs(r(mixed)[0]) < abs(base(mixed)[0])   # inside the ramp: weight < 1
