"""ALn 668 railcar: 10-DOF 2D half-vehicle on one rail (plain numpy, no FMI).

DOFs (all downward positive; pitch positive NOSE-DOWN, i.e. the front end moves down):
    0 z_c  body bounce [m]           1 phi_c body pitch [rad]
    2 z_b1 front bogie bounce [m]    3 phi_b1 front bogie pitch [rad]
    4 z_b2 rear bogie bounce [m]     5 phi_b2 rear bogie pitch [rad]
    6..9 z_w1..z_w4 wheelset bounce [m], wheel 1 at the front.

A point at a distance s AHEAD of a body's centre moves down by z + s phi. Bogie pivots at
s = +L, -L (L = pivot distance / 2); wheelsets at s = +l, -l from their bogie centre
(l = wheelbase / 2). Equations (one rail: every mass, inertia, stiffness and damping is half
of the full-vehicle value), see README.md for the free-body diagrams.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .linear import LinearVehicle, add_spring

DOF_NAMES = ("body.z", "body.pitch", "bogie1.z", "bogie1.pitch", "bogie2.z", "bogie2.pitch",
             "wheel1.z", "wheel2.z", "wheel3.z", "wheel4.z")
BODY_Z, BODY_PITCH = 0, 1
BOGIE_Z = (2, 4)
BOGIE_PITCH = (3, 5)
WHEEL_Z = (6, 7, 8, 9)
#: share of the full vehicle carried by the modelled rail [-]
RAIL_SHARE = 0.5


@dataclass(frozen=True)
class Aln668Parameters:
    """Full-vehicle (both rails) parameters; defaults and sources: docs/parameters.md.

    Published (Italian Wikipedia, after Garzaro & Nascimbene): bogie_pivot_distance, bogie_wheelbase, wheel_diameter, empty mass 37 t.
    Assumption: the split of the mass, the inertias and the suspension.
    """

    body_mass: float = 26_000.0  #: car body [kg] (assumption)
    body_inertia: float = 1.2e6  #: car body pitch inertia [kg m^2] (assumption)
    bogie_mass: float = 2_500.0  #: one bogie frame [kg] (assumption)
    bogie_inertia: float = 1_800.0  #: one bogie pitch inertia [kg m^2] (assumption)
    wheelset_mass: float = 1_500.0  #: one wheelset [kg] (assumption)
    payload: float = 0.0  #: added to the body [kg] (68 seated passengers ~ 5100 kg)
    primary_stiffness: float = 2.4e6  #: per wheelset [N/m] (assumption)
    primary_damping: float = 20e3  #: per wheelset [N s/m] (assumption)
    secondary_stiffness: float = 0.8e6  #: per bogie [N/m] (assumption)
    secondary_damping: float = 40e3  #: per bogie [N s/m] (assumption)
    bogie_pivot_distance: float = 15.94  #: [m] (published)
    bogie_wheelbase: float = 2.45  #: [m] (published)
    gravity: float = 9.81  #: [m/s^2]

    def check(self) -> None:
        """Raise ValueError naming the first invalid parameter, its value and the accepted range."""
        for name, value in asdict(self).items():
            if not math.isfinite(value):
                raise ValueError(f"{name} = {value!r} is not finite")
        for name in ("body_mass", "body_inertia", "bogie_mass", "bogie_inertia", "wheelset_mass",
                     "primary_stiffness", "secondary_stiffness", "bogie_pivot_distance", "bogie_wheelbase"):
            value = getattr(self, name)
            if value <= 0:
                raise ValueError(f"{name} = {value!r} is outside the accepted range (0, inf)")
        for name in ("payload", "primary_damping", "secondary_damping", "gravity"):
            value = getattr(self, name)
            if value < 0:
                raise ValueError(f"{name} = {value!r} is outside the accepted range [0, inf)")
        if self.bogie_wheelbase >= self.bogie_pivot_distance:
            raise ValueError(
                f"bogie_wheelbase = {self.bogie_wheelbase!r} m must be < bogie_pivot_distance = "
                f"{self.bogie_pivot_distance!r} m (wheels 1..4 must be in order from the front)"
            )

    @property
    def half_pivot(self) -> float:
        """L: longitudinal distance body centre -> bogie pivot [m]."""
        return 0.5 * self.bogie_pivot_distance

    @property
    def half_wheelbase(self) -> float:
        """l: longitudinal distance bogie centre -> wheelset [m]."""
        return 0.5 * self.bogie_wheelbase

    def wheel_offsets(self) -> np.ndarray:
        """a_j: distance of wheel j behind wheel 1 [m] = (0, 2l, 2L, 2L + 2l)."""
        w, p = self.bogie_wheelbase, self.bogie_pivot_distance
        return np.array([0.0, w, p, p + w])


def build_aln668(params: Aln668Parameters) -> LinearVehicle:
    """Assemble the one-rail 10-DOF model M q'' + C q' + K q = f_g - B P."""
    params.check()
    s = RAIL_SHARE
    m_c = s * (params.body_mass + params.payload)
    j_c = s * params.body_inertia
    m_b, j_b, m_w = s * params.bogie_mass, s * params.bogie_inertia, s * params.wheelset_mass
    k1, c1 = s * params.primary_stiffness, s * params.primary_damping
    k2, c2 = s * params.secondary_stiffness, s * params.secondary_damping
    big_l, small_l = params.half_pivot, params.half_wheelbase

    n = 10
    mass = np.diag([m_c, j_c, m_b, j_b, m_b, j_b, m_w, m_w, m_w, m_w])
    k_mat, c_mat = np.zeros((n, n)), np.zeros((n, n))
    for i, arm in enumerate((big_l, -big_l)):  # secondary: body point over pivot i minus bogie i
        d = np.zeros(n)
        d[BODY_Z], d[BODY_PITCH], d[BOGIE_Z[i]] = 1.0, arm, -1.0
        add_spring(k_mat, c_mat, d, k2, c2)
    for j, wheel in enumerate(WHEEL_Z):  # primary: bogie point over wheelset j minus wheelset j
        i = j // 2
        d = np.zeros(n)
        d[BOGIE_Z[i]], d[BOGIE_PITCH[i]], d[wheel] = 1.0, (small_l if j % 2 == 0 else -small_l), -1.0
        add_spring(k_mat, c_mat, d, k1, c1)
    gravity = params.gravity * np.diag(mass).copy()
    gravity[[BODY_PITCH, *BOGIE_PITCH]] = 0.0  # centres of mass at the rotation centres
    return LinearVehicle(mass, c_mat, k_mat, gravity, WHEEL_Z, params.wheel_offsets(), DOF_NAMES)


def body_point_acceleration(acc: np.ndarray, arm: float) -> float:
    """Vertical acceleration [m/s^2] of the body point ``arm`` [m] ahead of its centre."""
    return float(acc[BODY_Z] + arm * acc[BODY_PITCH])
