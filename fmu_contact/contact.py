"""Hertzian wheel-rail contact, vectorised over wheels (pure numpy).

Sign convention (whole project): vertical displacements are positive **downward**, SI units.
For wheel ``j`` the contact compression is

    delta_j = z_w,j - z_r(x_j) - z_0(x_j)            [m]

with ``z_w`` the wheel displacement, ``z_r`` the rail displacement under the wheel and ``z_0``
the track irregularity (positive = rail top lower than nominal). The normal force is
compressive and non-negative (the paper's eq. 14, with loss of contact):

    P_j = C_H * max(0, delta_j)^(3/2)                 [N]

and ``C_H = G^(-3/2)`` with ``G = 3.86e-8 * R^(-0.115)`` m/N^(2/3) (Sun & Dhanasekar 2002),
``R`` the wheel rolling radius in metres. See ``docs/contact_and_irregularity.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SUN_DHANASEKAR_G0",
    "SUN_DHANASEKAR_EXPONENT",
    "hertz_coefficient",
    "HertzContact",
    "ContactMonitor",
]

#: Sun & Dhanasekar (2002) contact constant: G = G0 * R**EXPONENT [m/N^(2/3)], R in m.
SUN_DHANASEKAR_G0 = 3.86e-8
#: Exponent of the wheel radius in the Sun & Dhanasekar (2002) contact constant.
SUN_DHANASEKAR_EXPONENT = -0.115


def _finite_positive(value: object, name: str, unit: str) -> float:
    """Return ``value`` as a float, or raise ValueError if it is not finite and > 0."""
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a finite number > 0 {unit} (accepted range: 0 < {name} < inf); "
            f"got {value!r}"
        ) from None
    if isinstance(value, bool) or not math.isfinite(out) or out <= 0.0:
        raise ValueError(
            f"{name} must be a finite number > 0 {unit} (accepted range: 0 < {name} < inf); "
            f"got {value!r}"
        )
    return out


def hertz_coefficient(wheel_radius: float) -> float:
    """Hertz contact coefficient C_H [N/m^1.5] for a wheel of rolling radius ``wheel_radius`` [m].

    C_H = G^(-3/2), G = 3.86e-8 * R^(-0.115) m/N^(2/3) (Sun & Dhanasekar 2002, new wheel
    profile). For R = 0.46 m: G = 4.22e-8 m/N^(2/3), C_H = 1.153e11 N/m^1.5.

    Raises ValueError unless 0 < wheel_radius < inf.
    """
    radius = _finite_positive(wheel_radius, "wheel_radius", "m")
    g = SUN_DHANASEKAR_G0 * radius**SUN_DHANASEKAR_EXPONENT
    return g ** (-1.5)


def _empty_like_broadcast(*arrays: np.ndarray) -> np.ndarray:
    if len(arrays) == 1:   # (np.broadcast_shapes costs microseconds)
        return np.empty(np.shape(arrays[0]), dtype=float)
    return np.empty(np.broadcast_shapes(*(np.shape(a) for a in arrays)), dtype=float)


@dataclass(frozen=True)
class HertzContact:
    """Non-linear Hertz spring P = C_H * max(0, delta)^(3/2), delta = z_w - z_r - z_0.

    ``c_h`` [N/m^1.5] is the Hertz coefficient (see :func:`hertz_coefficient`). All methods
    accept scalars or numpy arrays (one entry per wheel) and broadcast; ``out=`` lets a time
    loop reuse a preallocated float array (it must have the broadcast shape).
    """

    c_h: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "c_h", _finite_positive(self.c_h, "c_h", "N/m^1.5"))

    @classmethod
    def from_wheel_radius(cls, wheel_radius: float) -> "HertzContact":
        """Contact with C_H from Sun & Dhanasekar (2002) for wheel radius [m]."""
        return cls(hertz_coefficient(wheel_radius))

    def penetration(self, z_wheel, z_rail, z_irr, out: np.ndarray | None = None) -> np.ndarray:
        """Signed compression delta = z_w - z_r - z_0 [m] (> 0: in contact)."""
        if out is None:
            out = _empty_like_broadcast(z_wheel, z_rail, z_irr)
        np.subtract(z_wheel, z_rail, out=out)
        np.subtract(out, z_irr, out=out)
        return out

    def in_contact(self, z_wheel, z_rail, z_irr) -> np.ndarray:
        """Boolean array, True where delta > 0 (delta == 0 counts as separation)."""
        return self.penetration(z_wheel, z_rail, z_irr) > 0.0

    def force_from_penetration(self, delta, out: np.ndarray | None = None) -> np.ndarray:
        """P = C_H * max(0, delta)^(3/2) [N] for a given signed compression ``delta`` [m]."""
        if out is None:
            out = _empty_like_broadcast(delta)
        np.maximum(delta, 0.0, out=out)
        np.power(out, 1.5, out=out)
        np.multiply(out, self.c_h, out=out)
        return out

    def force(self, z_wheel, z_rail, z_irr, out: np.ndarray | None = None) -> np.ndarray:
        """Contact forces P_j [N] (compressive, >= 0; 0 in separation)."""
        delta = self.penetration(z_wheel, z_rail, z_irr, out=out)
        return self.force_from_penetration(delta, out=delta)

    def stiffness_from_penetration(self, delta, out: np.ndarray | None = None) -> np.ndarray:
        """Tangent stiffness dP/d(delta) = 1.5 C_H max(0, delta)^(1/2) [N/m]."""
        if out is None:
            out = _empty_like_broadcast(delta)
        np.maximum(delta, 0.0, out=out)
        np.sqrt(out, out=out)
        np.multiply(out, 1.5 * self.c_h, out=out)
        return out

    def force_and_stiffness(self, delta) -> tuple[np.ndarray, np.ndarray]:
        """(P [N], dP/d(delta) [N/m]) at the compression ``delta`` [m]: the two above with
        one square root (a Newton iteration needs both)."""
        d = np.maximum(delta, 0.0)
        root = np.sqrt(d)
        return self.c_h * d * root, (1.5 * self.c_h) * root

    def stiffness(self, z_wheel, z_rail, z_irr, out: np.ndarray | None = None) -> np.ndarray:
        """Tangent stiffness dP/d(delta) [N/m] at the current state (0 in separation).

        dP/dz_w = +k, dP/dz_r = dP/dz_0 = -k; for Newton-type coupling iterations.
        """
        delta = self.penetration(z_wheel, z_rail, z_irr, out=out)
        return self.stiffness_from_penetration(delta, out=delta)

    def compression(self, force) -> np.ndarray:
        """Compression delta = (P / C_H)^(2/3) [m] carrying force P [N] (inverse of force()).

        Used for a static start: delta_static at the static wheel load. Raises ValueError for
        negative or non-finite P (a Hertz contact cannot carry tension).
        """
        p = np.asarray(force, dtype=float)
        if not np.all(np.isfinite(p)) or np.any(p < 0.0):
            raise ValueError(f"force must be finite and >= 0 N (contact is compressive); got {force!r}")
        return (p / self.c_h) ** (2.0 / 3.0)

    def linearised_stiffness(self, force) -> np.ndarray:
        """Linearised (tangent) contact stiffness at the compression carrying force P [N]:
        k = 1.5 C_H^(2/3) P^(1/3) [N/m] (e.g. 1.27e9 N/m at 45.4 kN, R = 0.46 m)."""
        return self.stiffness_from_penetration(self.compression(force))


class ContactMonitor:
    """Counts loss-of-contact events and accumulates time in separation, per wheel.

    Call :meth:`update` once per time step with the boolean contact state of each wheel over
    that step (e.g. ``P > 0`` at the end of the step) and the step length ``dt`` [s]. An event
    is a transition contact -> separation. Wheels start in contact (static start) unless
    ``initially_in_contact`` says otherwise.

    Attributes (numpy arrays of length ``n_wheels``, returned as copies):
    ``events`` [-], ``time_lost`` [s] total time in separation, ``longest_loss`` [s] longest
    single separation interval; ``in_contact`` the last state.
    """

    def __init__(self, n_wheels: int, initially_in_contact: bool | np.ndarray = True) -> None:
        if isinstance(n_wheels, bool) or not isinstance(n_wheels, (int, np.integer)) or n_wheels < 1:
            raise ValueError(f"n_wheels must be an integer >= 1; got {n_wheels!r}")
        self._n = int(n_wheels)
        self._init = np.broadcast_to(np.asarray(initially_in_contact, dtype=bool), (self._n,)).copy()
        self.reset()

    def reset(self) -> None:
        """Clear counters and return to the initial contact state."""
        self._state = self._init.copy()
        self._events = np.zeros(self._n, dtype=np.int64)
        self._time_lost = np.zeros(self._n)
        self._current_loss = np.zeros(self._n)
        self._longest = np.zeros(self._n)

    @property
    def n_wheels(self) -> int:
        return self._n

    def update(self, in_contact, dt: float) -> None:
        """Record one step of length ``dt`` [s] with per-wheel contact state ``in_contact``."""
        state = np.asarray(in_contact, dtype=bool)
        if state.shape != (self._n,):
            raise ValueError(f"in_contact must have shape ({self._n},); got {state.shape}")
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be finite and >= 0 s; got {dt!r}")
        if state.all() and self._state.all():  # in contact before and now: nothing changes
            return
        lost = ~state
        self._events += self._state & lost
        self._time_lost[lost] += dt
        self._current_loss[lost] += dt
        self._current_loss[state] = 0.0
        np.maximum(self._longest, self._current_loss, out=self._longest)
        self._state = state.copy()

    @property
    def events(self) -> np.ndarray:
        return self._events.copy()

    @property
    def time_lost(self) -> np.ndarray:
        return self._time_lost.copy()

    @property
    def longest_loss(self) -> np.ndarray:
        return self._longest.copy()

    @property
    def in_contact(self) -> np.ndarray:
        return self._state.copy()
