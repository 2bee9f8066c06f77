"""A linear vehicle model M q'' + C q' + K q = f_g - B P (plain numpy, no FMI).

Conventions: SI units; displacements positive DOWNWARD; ``P`` [N] are the wheel-rail contact
forces, compressive >= 0 and acting UPWARD on the wheels, so they enter with a minus sign.
Each wheel ``j`` is one degree of freedom ``wheel_dofs[j]`` (its vertical displacement) and
``B`` is the 0/1 matrix that puts ``P_j`` on that DOF. The vehicle is free-floating: without
the contact forces ``K`` is singular (rigid-body modes); the track and the contact supply the
support.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def add_spring(k_mat: np.ndarray, c_mat: np.ndarray, d: np.ndarray, k: float, c: float) -> None:
    """Add a spring k [N/m] and a damper c [N s/m] whose compression is e = d . q [m].

    The element force (k e + c e') acts with coefficients -d on the generalised forces, so it
    contributes k d d^T to the stiffness matrix and c d d^T to the damping matrix.
    """
    dd = np.outer(d, d)
    k_mat += k * dd
    c_mat += c * dd


@dataclass(frozen=True)
class StaticState:
    """Static equilibrium: displacements ``q`` [m or rad] and wheel loads ``forces`` [N]."""

    q: np.ndarray
    forces: np.ndarray


class LinearVehicle:
    """Matrices of a linear vehicle and the operations every vehicle FMU needs.

    mass, damping, stiffness: (n_dof, n_dof) arrays [kg or kg m^2, N s/m, N/m (rotations: N m
    s/rad, N m/rad)]; gravity_load: (n_dof,) gravity generalised forces [N]; wheel_dofs: index
    of the DOF of each wheel, front to rear; wheel_offsets: a_j, distance of wheel j behind the
    front wheel [m] (a_1 = 0, increasing); dof_names: one label per DOF.
    """

    def __init__(
        self,
        mass: np.ndarray,
        damping: np.ndarray,
        stiffness: np.ndarray,
        gravity_load: np.ndarray,
        wheel_dofs: tuple[int, ...],
        wheel_offsets: np.ndarray,
        dof_names: tuple[str, ...],
    ) -> None:
        self.mass = np.array(mass, dtype=float)
        self.damping = np.array(damping, dtype=float)
        self.stiffness = np.array(stiffness, dtype=float)
        self.gravity_load = np.array(gravity_load, dtype=float)
        self.wheel_dofs = tuple(int(i) for i in wheel_dofs)
        self.wheel_index = np.array(self.wheel_dofs, dtype=np.intp)  # the same, as an index array
        self.wheel_offsets = np.array(wheel_offsets, dtype=float)
        self.dof_names = tuple(dof_names)
        n = self.n_dof
        #: the wheels' displacements then velocities in a state x = [q, q'] (an index array)
        self.wheel_state_index = np.concatenate([self.wheel_index, n + self.wheel_index])
        for name, arr in (("mass", self.mass), ("damping", self.damping), ("stiffness", self.stiffness)):
            if arr.shape != (n, n):
                raise ValueError(f"{name} matrix has shape {arr.shape}, expected ({n}, {n})")
        if self.gravity_load.shape != (n,) or len(self.dof_names) != n:
            raise ValueError("gravity_load and dof_names need one entry per DOF")
        if len(set(self.wheel_dofs)) != len(self.wheel_dofs) or self.wheel_offsets.shape != (self.n_wheels,):
            raise ValueError("wheel_dofs must be distinct and wheel_offsets must have one entry per wheel")
        self.input_matrix = np.zeros((n, self.n_wheels))
        self.input_matrix[list(self.wheel_dofs), np.arange(self.n_wheels)] = 1.0
        self.mass_inverse = np.linalg.inv(self.mass)
        self._free = np.array([i for i in range(n) if i not in self.wheel_dofs], dtype=int)

    @property
    def n_dof(self) -> int:
        return self.mass.shape[0]

    @property
    def n_wheels(self) -> int:
        return len(self.wheel_dofs)

    def generalised_load(self, wheel_forces: np.ndarray) -> np.ndarray:
        """f = f_g - B P [N]: gravity plus the contact forces P [N] (upward on the wheels)."""
        return self.gravity_load - self.input_matrix @ np.asarray(wheel_forces, dtype=float)

    def accelerations(self, q: np.ndarray, v: np.ndarray, wheel_forces: np.ndarray) -> np.ndarray:
        """q'' = M^-1 (f_g - B P - C q' - K q) [m/s^2 or rad/s^2]."""
        return self.mass_inverse @ (self.generalised_load(wheel_forces) - self.damping @ v - self.stiffness @ q)

    def static_state(self, wheel_displacements: np.ndarray) -> StaticState:
        """Static equilibrium under gravity with the wheels held at ``wheel_displacements`` [m].

        Solves K_ff q_f = f_g,f - K_fw w for the non-wheel DOFs, then the wheel loads from the
        wheel rows: P = f_g,w - K_wf q_f - K_ww w [N] (the load each wheel must receive).
        """
        w = np.asarray(wheel_displacements, dtype=float)
        if w.shape != (self.n_wheels,):
            raise ValueError(f"wheel_displacements must have shape ({self.n_wheels},), got {w.shape}")
        wd, fr = list(self.wheel_dofs), self._free
        k = self.stiffness
        q = np.zeros(self.n_dof)
        q[wd] = w
        if fr.size:
            q[fr] = np.linalg.solve(k[np.ix_(fr, fr)], self.gravity_load[fr] - k[np.ix_(fr, wd)] @ w)
            # rounding noise of the solve (e.g. 1e-20 rad of pitch on a symmetric vehicle) -> 0
            q[np.abs(q) < 1e-14 * np.max(np.abs(q))] = 0.0
        forces = self.gravity_load[wd] - k[wd, :] @ q
        return StaticState(q=q, forces=forces)

    def wheel_positions(self, x0: float, speed: float, elapsed: float) -> np.ndarray:
        """x_j = x0 - a_j + speed * elapsed [m] (elapsed = t - t_start [s])."""
        return x0 - self.wheel_offsets + speed * elapsed
