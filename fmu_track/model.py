"""Four-level ballasted track: plain numpy/scipy physics (no FMI import).

Degrees of freedom (all vertical, positive downward, measured from the static equilibrium
under self-weight, SI units; the absolute displacements of the paper's eq. 7-8 are u + u_g
with u_g = K^-1 f_g the static self-weight response, see TrackModel.gravity_fields), in this
order:

- ``q``  (K)   rail modal coordinates of the simply supported Euler-Bernoulli beam on [0, l],
               mass-normalised modes Y_k(x) = sqrt(2/(m_r l)) sin(k pi x / l)  [m kg^0.5];
- ``zs`` (N)   sleeper displacements [m], sleepers at x_i = (i - 1/2) d;
- ``zb`` (N)   ballast block displacements [m];
- layer 3: either ``qt`` (K~) sub-ballast modal coordinates (asphalt beam, modes
               Y~_k = sqrt(2/(m_sb l)) sin(k pi x / l)) or ``zo`` (N) lumped layer masses [m].

The equations (derived in fmu_track/README.md) are M a + C v + K u = f with M diagonal and

    K = diag(omega_r^2, 0, 0, omega_sb^2 | 0) + G^T diag(k_c) G,
    C = diag(2 xi omega_r, 0, 0, 2 xi_sb omega_sb | 0) + G^T diag(c_c) G,

where each row of the connection matrix G gives the elongation (compression positive) of one
spring-damper element: rail pads (Y(x_i) q - zs_i), ballast (zs_i - zb_i), ballast shear
(zb_i - zb_{i+1}), layer-3 link (zb_i - W_i), subgrade (W_i); W_i = Y~(x_i) qt or zo_i.
The element forces k_c G u + c_c G v are the physical forces in those elements.

Time integration: Newmark average acceleration (trapezoidal rule), unconditionally stable
for this linear system with symmetric positive semi-definite C and K, second-order accurate,
energy-conserving without damping; the iteration matrix M + h/2 C + h^2/4 K is LU-factorised
once per internal step size.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from fmu_common.memory import available_memory, format_bytes
from fmu_common.remembered import remembered
from fmu_track.alias_classes import AliasBasis, AliasStep, alias_classes
from fmu_track.constants import LAYER_KEYS, SLEEPER_SPACING

LAYER_ASPHALT = 1
LAYER_LUMPED = 2
LAYER_NAMES = {LAYER_ASPHALT: "asphalt sub-ballast beam", LAYER_LUMPED: "lumped layer"}

#: gravitational acceleration [m/s^2] of the track's self-weight (the g of the paper's eq. 7-8):
#: the same value as the vehicle FMUs' default ``gravity`` parameter (docs/parameters.md)
GRAVITY = 9.81
GRAVITY_EQUILIBRIUM = 0  # outputs measured from the static equilibrium under self-weight
GRAVITY_ABSOLUTE = 1     # outputs measured from the unloaded, weightless state (eq. 7-8)
GRAVITY_REFERENCES = {GRAVITY_EQUILIBRIUM: "equilibrium", GRAVITY_ABSOLUTE: "absolute"}


@dataclass(frozen=True)
class TrackParameters:
    """Track parameters (SI). Defaults: the paper's Table 2, UNI60 rail, d = 0.65 m; the asphalt
    sub-ballast values are placeholders (assumptions, see docs/parameters.md)."""

    n_sleepers: int = 100            # N [-], >= 3
    n_modes_rail: int = 200          # K [-], >= 1
    n_modes_subballast: int = 200    # K~ [-], >= 1 (asphalt layer only)
    d: float = SLEEPER_SPACING       # sleeper spacing [m]
    EI_r: float = 6.4155e6           # rail bending stiffness [N m^2] (E 210 GPa * I 3055 cm^4)
    m_r: float = 60.0                # rail mass per length [kg/m]
    xi_r: float = 0.02               # rail modal damping ratio [-]
    M_s: float = 260.0               # sleeper mass (one rail's share) [kg]
    K_p: float = 60.0e6              # rail pad stiffness [N/m]
    C_p: float = 77.76e3             # rail pad damping [N s/m]
    M_b: float = 270.0               # ballast block mass [kg]
    K_b: float = 158.11e6            # ballast stiffness [N/m]
    C_b: float = 41.30e3             # ballast damping [N s/m]
    K_w: float = 78.40e6             # ballast shear stiffness between adjacent blocks [N/m]
    C_w: float = 80.00e3             # ballast shear damping [N s/m]
    layer: int = LAYER_ASPHALT       # 1 = asphalt sub-ballast beam, 2 = lumped layer
    m_sb: float = 456.1              # sub-ballast mass per length [kg/m]    (assumption)
    EI_sb: float = 9.72e5            # sub-ballast bending stiffness [N m^2] (assumption)
    xi_sb: float = 0.15              # sub-ballast modal damping ratio [-]   (assumption)
    K_sb: float = 4.65e9             # ballast-to-sub-ballast stiffness [N/m]  (assumption)
    C_sb: float = 49.1e3             # ballast-to-sub-ballast damping [N s/m]  (assumption)
    M_oc: float = 2300.0             # lumped layer mass [kg]
    K_oc: float = 2066.63e6          # ballast-to-lumped-layer stiffness [N/m]
    C_oc: float = 21.83e3            # ballast-to-lumped-layer damping [N s/m]
    K_g: float = 78.40e6             # subgrade stiffness per sleeper [N/m]
    C_g: float = 80.00e3             # subgrade damping per sleeper [N s/m]
    # output reference (no effect on the dynamics): 0 = from the self-weight equilibrium,
    # 1 = absolute (sleepers, ballast blocks, lumped layer weigh M g as in eq. 7-8)
    gravity_reference: int = GRAVITY_EQUILIBRIUM
    subballast_weight: bool = False  # absolute reading: add the asphalt beam's weight m_sb g

    @property
    def length(self) -> float:
        """Track model length l = N d [m]."""
        return self.n_sleepers * self.d

    def validate(self) -> None:
        """Raise ValueError naming the first invalid parameter, its value and the range."""
        ints = {"n_sleepers": 3, "n_modes_rail": 1, "n_modes_subballast": 1}
        for name, lo in ints.items():
            v = getattr(self, name)
            if int(v) != v or v < lo:
                raise ValueError(f"{name} = {v!r} is outside the accepted range [{lo}, inf) (integer)")
        if self.gravity_reference not in GRAVITY_REFERENCES or isinstance(self.gravity_reference, bool):
            raise ValueError(f"gravity_reference = {self.gravity_reference!r} is outside the accepted range "
                             f"[0, 1] (integer: {GRAVITY_REFERENCES})")
        if self.subballast_weight not in (True, False):
            raise ValueError(f"subballast_weight = {self.subballast_weight!r} must be a boolean")
        if self.layer not in LAYER_NAMES:
            raise ValueError(f"layer = {self.layer!r} is not one of {sorted(LAYER_NAMES)} ({LAYER_NAMES})")
        positive = ["d", "EI_r", "m_r", "M_s", "K_p", "M_b", "K_b", "K_g"]
        nonneg = ["xi_r", "C_p", "C_b", "K_w", "C_w", "C_g"]
        if self.layer == LAYER_ASPHALT:
            positive += ["m_sb", "EI_sb", "K_sb"]
            nonneg += ["xi_sb", "C_sb"]
        else:
            positive += ["M_oc", "K_oc"]
            nonneg += ["C_oc"]
        for name in positive:
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} = {v!r} is outside the accepted range (0, inf)")
        for name in nonneg:
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} = {v!r} is outside the accepted range [0, inf)")
        need, have = self.memory_estimate(), available_memory()
        if have is not None and need > 0.8 * have:
            raise ValueError(
                f"n_sleepers = {self.n_sleepers}, n_modes_rail = {self.n_modes_rail}, n_modes_subballast = "
                f"{self.n_modes_subballast} need about {format_bytes(need)} of memory (mode shapes at the sleepers, "
                f"N x N bases); this machine has {format_bytes(have)} available: use fewer sleepers or modes")

    @property
    def n_unknowns(self) -> int:
        """K + 2N + (K~ or N): the order of the track's mass, damping and stiffness matrices."""
        n3 = self.n_modes_subballast if self.layer == LAYER_ASPHALT else self.n_sleepers
        return int(self.n_modes_rail + 2 * self.n_sleepers + n3)

    def memory_estimate(self) -> int:
        """Bytes the model needs at its peak [B]: the mode shapes at the sleepers (N x K and
        N x K~) and as much again for the temporaries of the alias-fold check and the
        quasi-static envelope's shifts near the ends, a few N x N matrices (the sine basis Q,
        the fold's representatives) and the envelope's FFT chunks (64 quantities x M = 40 N);
        the class blocks are small (O(N b^2)). An upper bound of the start's peak memory."""
        N, K, K3 = int(self.n_sleepers), int(self.n_modes_rail), int(self.n_modes_subballast)
        return 8 * (2 * N * (K + K3) + 6 * N * N + 64 * 40 * N * 3)

    def with_(self, **changes) -> "TrackParameters":
        return replace(self, **changes)


def param_names() -> list[str]:
    return [f.name for f in fields(TrackParameters)]


#: up to this many positions sine_modes factorises sin(k theta) (a few load points per call)
FACTORED_SINES_MAX_POINTS = 16
#: load positions this many ulp of the track length apart are the same point (TrackModel.position_tolerance)
POSITION_ULPS = 64
#: gravity outputs remembered per process (TrackModel.gravity_outputs): values only, by the
#: parameters, loads and zone they were computed for
GRAVITY_OUTPUTS_KEPT = 32
_GRAVITY_OUTPUTS: dict = {}
_FACTOR = 32


@functools.lru_cache(maxsize=8)
def _factored_exponents(n_modes: int) -> tuple[int, np.ndarray]:
    """(nq, i [q M for q < nq, then r for r < M]) of sine_modes' factorisation (M = 32)."""
    nq = (n_modes + _FACTOR) // _FACTOR
    ks = 1j * np.r_[np.arange(nq) * float(_FACTOR), np.arange(_FACTOR, dtype=float)]
    ks.setflags(write=False)
    return nq, ks


def sine_modes(x: np.ndarray, n_modes: int, mass_per_length: float, length: float) -> np.ndarray:
    """Mass-normalised simply supported modes Y_k(x), shape (len(x), n_modes) [kg^-0.5].

    For a few positions (the load points) sin(k theta), theta = pi x / l, is the imaginary
    part of exp(i q M theta) exp(i r theta) with k = q M + r, M = 32: K/M + M complex
    exponentials per point and one product per mode instead of K sines of arguments up to
    K pi (the same accuracy: both carry the rounding of k theta, ~1e-13 at K = 640)."""
    x = np.asarray(x, float)
    if x.ndim == 1 and x.size <= FACTORED_SINES_MAX_POINTS:
        th = x * (math.pi / length)
        nq, ks = _factored_exponents(n_modes)
        e = np.exp(np.multiply.outer(th, ks))          # (n, nq + M): exp(i q M th), then exp(i r th)
        hi, lo = e[:, :nq], e[:, nq:]
        z = (hi[:, :, None] * lo[:, None, :]).reshape(x.size, -1)[:, 1:n_modes + 1]
        return z.imag * math.sqrt(2.0 / (mass_per_length * length))
    k = np.arange(1, n_modes + 1)
    t = np.outer(np.asarray(x, float), k)   # in place: the same operations as
    t *= math.pi                             # norm * sin(outer(x, k) * pi / l), no temporaries
    t /= length
    np.sin(t, out=t)
    t *= math.sqrt(2.0 / (mass_per_length * length))
    return t


def modal_frequencies(n_modes: int, EI: float, m: float, length: float) -> np.ndarray:
    """omega_k = (k pi / l)^2 sqrt(EI/m) [rad/s] (the paper's eq. 3 and 13)."""
    k = np.arange(1, n_modes + 1)
    return (k * math.pi / length) ** 2 * math.sqrt(EI / m)


class SleeperModes:
    """Mode shapes sampled at the sleepers, Phi (N x K), applied as Phi = Phi0 F.

    With sleepers at x_i = (i - 1/2) d and l = N d, sin(k pi x_i / l) is periodic in k with
    period 4N, with sin((2N - j) th_i) = sin(j th_i) and sin((2N + j) th_i) = -sin(j th_i): every
    column k of Phi is +-1 times one of the columns 1..N (or zero, k = 0 mod 2N). Phi0 holds
    those N columns (N x N) and F (N x K, one +-1 per column) folds the K modal coordinates onto
    them, so Phi X and Phi' y cost N^2 + K instead of N K. Falls back to the dense Phi when the
    columns do not alias that way (checked to round-off) or K <= N."""

    def __init__(self, phi: np.ndarray):
        N, K = phi.shape
        self.dense = phi
        self.fold = None
        if K <= N:
            return
        cls, sign = alias_classes(K, N)
        rep = cls + 1                                    # 0: a zero column
        phi0 = np.ascontiguousarray(phi[:, :N])
        cols = np.flatnonzero(rep > 0)
        # the sampled sines themselves carry the rounding of their arguments (up to K pi)
        tol = 64 * np.finfo(float).eps * K * math.pi * float(np.abs(phi).max())
        zero = np.flatnonzero(rep == 0)                   # the columns outside every class
        dev = np.abs(phi[:, zero]).max() if zero.size else 0.0
        for c0 in range(0, cols.size, 1024):                # by column blocks: no N x K temporaries
            cc = cols[c0:c0 + 1024]
            blk = phi0[:, rep[cc] - 1]
            blk *= sign[cc]
            blk -= phi[:, cc]
            dev = np.maximum(dev, np.abs(blk, out=blk).max())
        if not dev <= tol:
            return
        # F X = sums of the signed rows of X per alias class (every class 1..N is present: K > N)
        order = cols[np.argsort(rep[cols], kind="stable")]
        self.phi0, self.K = phi0, K
        self._gram = None
        self.fold = (order, sign[order], np.searchsorted(rep[order], np.arange(1, N + 1)))
        self.unfold = (cols, sign[cols], rep[cols] - 1)

    def dot(self, X: np.ndarray) -> np.ndarray:
        """Phi X for X of shape (K,) or (K, m)."""
        if self.fold is None:
            return self.dense @ X
        return self.phi0 @ self.folded(X)

    def folded(self, X: np.ndarray) -> np.ndarray:
        """F X (N,) or (N, m): the signed sums of the rows of X (K,) or (K, m) per alias class
        (only with the fold)."""
        order, sg, starts = self.fold
        Xs = np.take(X, order, axis=0)
        Xs *= sg if X.ndim == 1 else sg[:, None]
        return np.add.reduceat(Xs, starts, axis=0)

    def tdot(self, y: np.ndarray) -> np.ndarray:
        """Phi' y for y of shape (N,) or (N, m)."""
        if self.fold is None:
            return self.dense.T @ y
        return self.unfolded(self.phi0.T @ y)

    def unfolded(self, z: np.ndarray) -> np.ndarray:
        """F' z (K,) or (K, m) for z (N,) or (N, m) (only with the fold)."""
        cols, sg, rep = self.unfold
        out = np.zeros((self.K,) + z.shape[1:])
        out[cols] = np.take(z, rep, axis=0) * (sg if z.ndim == 1 else sg[:, None])
        return out

    def gram(self) -> np.ndarray:
        """Phi0' Phi0 (N x N), computed once (only with the fold)."""
        if self._gram is None:
            self._gram = self.phi0.T @ self.phi0
        return self._gram

    def rows(self, idx) -> "SleeperModes":
        """The modes at the sleepers ``idx`` only (rows of Phi)."""
        out = SleeperModes.__new__(SleeperModes)
        out.dense, out.fold = np.ascontiguousarray(self.dense[idx]), self.fold
        if self.fold is not None:
            out.phi0, out.K, out.unfold = np.ascontiguousarray(self.phi0[idx]), self.K, self.unfold
        return out


class TrackState:
    """Dynamic state: displacement u, velocity v, acceleration a (all length n) [m or modal
    units, /s, /s^2]; ``hat``: the same state in alias-class coordinates (R, 3b)
    (fmu_track.alias_classes) when it was computed there, else None. A state made from its
    class coordinates (:meth:`of_hat`) computes u, v, a when first read. Assigning u, v or a
    drops ``hat``; the arrays themselves are not changed in place."""

    __slots__ = ("_uva", "hat", "_basis")

    def __init__(self, u: np.ndarray, v: np.ndarray, a: np.ndarray, hat: np.ndarray | None = None):
        self._uva, self.hat, self._basis = [u, v, a], hat, None

    @classmethod
    def of_hat(cls, Z: np.ndarray, basis) -> "TrackState":
        """The state of class coordinates Z (R, 3b) of ``basis`` (an AliasBasis)."""
        s = cls.__new__(cls)
        s._uva, s.hat, s._basis = None, Z, basis
        return s

    def _phys(self) -> list:
        if self._uva is None:
            uva = self._basis.from_hat(self.hat)
            self._uva = [uva[0], uva[1], uva[2]]
        return self._uva

    def _set(self, i: int, value: np.ndarray) -> None:
        self._phys()[i] = value
        self.hat = None

    u = property(lambda self: self._phys()[0], lambda self, x: self._set(0, x))
    v = property(lambda self: self._phys()[1], lambda self, x: self._set(1, x))
    a = property(lambda self: self._phys()[2], lambda self, x: self._set(2, x))

    def copy(self) -> "TrackState":
        if self._uva is None:
            return TrackState.of_hat(self.hat.copy(), self._basis)
        return TrackState(self.u.copy(), self.v.copy(), self.a.copy(),
                          None if self.hat is None else self.hat.copy())

    def __repr__(self) -> str:
        return f"TrackState(n={self.u.size})"


class TrackModel:
    """Assembled linear track: matrices, load projection, integrator, derived outputs."""

    def __init__(self, p: TrackParameters):
        p.validate()
        self.p = p
        N, K = p.n_sleepers, p.n_modes_rail
        self.N, self.K = N, K
        self.l = p.length
        #: load positions closer than this [m] count as the same point (64 ulp of the track
        #: length): the end of one step and the start of the next, computed by the master
        #: and by the track in different orders of operations (fmu_track.pending)
        self.position_tolerance = POSITION_ULPS * np.spacing(max(self.l, 1.0))
        self.x_sleepers = (np.arange(1, N + 1) - 0.5) * p.d
        self.phi = sine_modes(self.x_sleepers, K, p.m_r, self.l)            # N x K
        self.phi_op = SleeperModes(self.phi)
        self.omega_r = modal_frequencies(K, p.EI_r, p.m_r, self.l)
        asphalt = p.layer == LAYER_ASPHALT
        self.asphalt = asphalt
        n3 = p.n_modes_subballast if asphalt else N
        self.n3 = n3
        self.n = K + 2 * N + n3
        self.sl_r = slice(0, K)
        self.sl_s = slice(K, K + N)
        self.sl_b = slice(K + N, K + 2 * N)
        self.sl_3 = slice(K + 2 * N, self.n)

        mass = np.ones(self.n)
        mass[self.sl_s] = p.M_s
        mass[self.sl_b] = p.M_b
        dk = np.zeros(self.n)      # modal (diagonal) stiffness
        dc = np.zeros(self.n)      # modal (diagonal) damping
        dk[self.sl_r] = self.omega_r ** 2
        dc[self.sl_r] = 2 * p.xi_r * self.omega_r
        if asphalt:
            self.psi = sine_modes(self.x_sleepers, n3, p.m_sb, self.l)      # N x K~
            self.psi_op = SleeperModes(self.psi)
            self.omega_sb = modal_frequencies(n3, p.EI_sb, p.m_sb, self.l)
            dk[self.sl_3] = self.omega_sb ** 2
            dc[self.sl_3] = 2 * p.xi_sb * self.omega_sb
            k3, c3 = p.K_sb, p.C_sb
        else:
            self.psi = None
            mass[self.sl_3] = p.M_oc
            k3, c3 = p.K_oc, p.C_oc
        self.mass, self.dk, self.dc = mass, dk, dc

        kc = [p.K_p, p.K_b, p.K_w, k3, p.K_g]
        cc = [p.C_p, p.C_b, p.C_w, c3, p.C_g]
        sizes = [N, N, N - 1, N, N]
        self.k3, self.c3 = k3, c3
        self._sparse_maps: dict | None = None
        self.kc = np.concatenate([np.full(s, k) for s, k in zip(sizes, kc)])
        self.cc = np.concatenate([np.full(s, c) for s, c in zip(sizes, cc)])
        offs = np.cumsum([0] + sizes)
        self.el_pad = slice(offs[0], offs[1])
        self.el_ground = slice(offs[4], offs[5])
        self._lu_cache: dict[float, tuple] = {}
        self._cond_cache: dict[float, "_Condensed"] = {}
        self._zone_cache: dict = {}
        self._modes_cache: dict[bytes, np.ndarray] = {}
        self._static_lu = None
        self._static_solver: "_Condensed | None" = None
        self._alias_basis = None
        self._alias_cache: dict = {}
        self._gravity_fields: dict | None = None

    # ------------------------------------------------------------------ sparse maps (lazy)
    def _maps(self) -> dict:
        """The sparse maps (scipy.sparse, imported on first use: the time-stepping path does
        not need them): ``map_rail``, ``map_sleeper``, ``map_ballast``, ``map_layer3`` (N x n,
        the layer values at the sleepers) and the connection matrix ``G`` (elements x n), ``GT``."""
        if self._sparse_maps is None:
            import scipy.sparse as sp

            N, K, n3 = self.N, self.K, self.n3
            if self.asphalt:
                w_map = sp.csr_matrix(np.hstack([np.zeros((N, K + 2 * N)), self.psi]))
            else:
                w_map = sp.hstack([sp.csr_matrix((N, K + 2 * N)), sp.identity(N)]).tocsr()
            eye = sp.identity(N, format="csr")
            zero = sp.csr_matrix((N, N))
            rail_at = sp.hstack([sp.csr_matrix(self.phi), zero, zero, sp.csr_matrix((N, n3))]).tocsr()
            sleeper = sp.hstack([sp.csr_matrix((N, K)), eye, zero, sp.csr_matrix((N, n3))]).tocsr()
            ballast = sp.hstack([sp.csr_matrix((N, K)), zero, eye, sp.csr_matrix((N, n3))]).tocsr()
            diff = sp.diags([np.ones(N - 1), -np.ones(N - 1)], [0, 1], shape=(N - 1, N), format="csr")
            blocks = [rail_at - sleeper, sleeper - ballast, diff @ ballast, ballast - w_map, w_map]
            G = sp.vstack(blocks).tocsr()
            self._sparse_maps = {"map_rail": rail_at, "map_sleeper": sleeper, "map_ballast": ballast,
                                 "map_layer3": w_map, "G": G, "GT": G.T.tocsr()}
        return self._sparse_maps

    map_rail = property(lambda self: self._maps()["map_rail"])
    map_sleeper = property(lambda self: self._maps()["map_sleeper"])
    map_ballast = property(lambda self: self._maps()["map_ballast"])
    map_layer3 = property(lambda self: self._maps()["map_layer3"])
    G = property(lambda self: self._maps()["G"])
    GT = property(lambda self: self._maps()["GT"])

    # ------------------------------------------------------------------ matrices
    def stiffness_matrix(self) -> np.ndarray:
        """Dense K [N/m in physical DOFs, 1/s^2 in modal DOFs]."""
        Gd = self.G.toarray()
        return np.diag(self.dk) + Gd.T @ (self.kc[:, None] * Gd)

    def damping_matrix(self) -> np.ndarray:
        Gd = self.G.toarray()
        return np.diag(self.dc) + Gd.T @ (self.cc[:, None] * Gd)

    def apply_K(self, u: np.ndarray) -> np.ndarray:
        return self.dk * u + self.GT @ (self.kc * (self.G @ u))

    def apply_C(self, v: np.ndarray) -> np.ndarray:
        return self.dc * v + self.GT @ (self.cc * (self.G @ v))

    def internal_force(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C v + K u [N], structured (the hot path; equals apply_C(v) + apply_K(u))."""
        return self.dc * v + self.dk * u + self.generalised_element_force(u, v)

    def load_vector(self, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Generalised force of point loads P_j [N] (downward) at x_j [m]."""
        f = np.zeros(self.n)
        P = np.asarray(P, float)
        if 0.0 not in P.tolist():   # the usual case: every load carries force (no copies)
            f[self.sl_r] = P @ self._modes_cached(np.asarray(x, float))
        else:
            active = P != 0.0
            if active.any():
                f[self.sl_r] = P[active] @ self._modes_cached(np.asarray(x, float)[active])
        return f

    def _modes_cached(self, x: np.ndarray) -> np.ndarray:
        """sine_modes at the load positions x, from a small cache: the implicit coupling steps
        from the same positions again after a rollback, and a step's end positions are the next
        step's start (the values are those of sine_modes, bit for bit)."""
        key = x.tobytes()
        Y = self._modes_cache.get(key)
        if Y is None:
            if len(self._modes_cache) >= 8:
                self._modes_cache.pop(next(iter(self._modes_cache)))
            Y = self._modes_cache[key] = sine_modes(x, self.K, self.p.m_r, self.l)
        return Y

    def check_loads(self, x: np.ndarray, P: np.ndarray, names=None) -> None:
        """ValueError for a non-zero load outside [0, l] or a non-finite x or P."""
        x, P = np.asarray(x, float), np.asarray(P, float)
        # the usual case, with Python floats (a few loads): the sum is finite when every value
        # is (NaN and inf propagate; an overflow to inf only takes the slower path) and every
        # load is on the track
        xs = x.tolist()
        if xs and math.isfinite(sum(xs) + sum(P.tolist())) and min(xs) >= 0.0 and max(xs) <= self.l:
            return
        if np.isfinite(x).all() and np.isfinite(P).all() and ((P == 0.0) | ((x >= 0.0) & (x <= self.l))).all():
            return  # loads off the track that carry no force
        for j, (xj, Pj) in enumerate(zip(np.asarray(x, float).tolist(), np.asarray(P, float).tolist())):
            nx = names[j][0] if names else f"x[{j + 1}]"
            nP = names[j][1] if names else f"P[{j + 1}]"
            if not math.isfinite(xj):
                raise ValueError(f"{nx} = {xj!r} is not finite")
            if not math.isfinite(Pj):
                raise ValueError(f"{nP} = {Pj!r} is not finite")
            if Pj != 0.0 and not (0.0 <= xj <= self.l):
                raise ValueError(
                    f"{nx} = {xj!r} is outside the track [0, {self.l:g}] m while {nP} = {Pj!r} N is non-zero"
                )

    def check_finite(self, s: TrackState) -> None:
        """ValueError naming the first non-finite degree of freedom of s (a state in class
        coordinates is checked there: it is finite exactly when they are, Q being orthogonal)."""
        finite = np.isfinite(s.hat).all() if s.hat is not None else np.isfinite(s.u).all() and np.isfinite(s.a).all()
        if not finite:
            bad = np.flatnonzero(~(np.isfinite(s.u) & np.isfinite(s.a)))
            i = int(bad[0]) if bad.size else 0
            raise ValueError(f"the track state became non-finite (degree of freedom {i}): numerical blow-up")

    # ------------------------------------------------------------------ states
    def zero_state(self) -> TrackState:
        z = np.zeros(self.n)
        return TrackState(z.copy(), z.copy(), z.copy())

    def static_state(self, f: np.ndarray) -> TrackState:
        """Static equilibrium K u = f, zero velocity and acceleration (f may be (n, m): m
        right-hand sides, u then (n, m)); solved in alias-class coordinates (O(N) per
        right-hand side)."""
        f = np.asarray(f, float)
        basis = self.alias_basis()
        cols = f[:, None] if f.ndim == 1 else f
        rhs = np.stack([basis.force_hat(cols[:, j]) for j in range(cols.shape[1])], axis=2)
        u = basis.vectors_of(basis.static().solve(rhs))
        u = u[:, 0] if f.ndim == 1 else u
        z = np.zeros_like(u)
        return TrackState(u, z.copy(), z.copy())

    def static_state_condensed(self, f: np.ndarray) -> TrackState:
        """:meth:`static_state` by static condensation onto the sleepers and ballast
        (_Condensed with the stiffness alone, O(N^3) once; kept as a second method)."""
        u = self._static_solver_().solve(np.asarray(f, float))
        z = np.zeros_like(u)
        return TrackState(u, z.copy(), z.copy())

    def static_state_reference(self, f: np.ndarray) -> TrackState:
        """:meth:`static_state` by a dense LU of K (the straightforward path, kept as its oracle)."""
        import scipy.linalg as sla

        if self._static_lu is None:
            self._static_lu = sla.lu_factor(self.stiffness_matrix())
        u = sla.lu_solve(self._static_lu, f)
        z = np.zeros_like(u)
        return TrackState(u, z.copy(), z.copy())

    def acceleration(self, u: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
        return (f - self.internal_force(u, v)) / self.mass

    def _lu(self, h: float):
        import scipy.linalg as sla

        lu = self._lu_cache.get(h)
        if lu is None:
            Gd = self.G.toarray()
            S = np.diag(self.mass + 0.5 * h * self.dc + 0.25 * h * h * self.dk)
            S += Gd.T @ ((0.5 * h * self.cc + 0.25 * h * h * self.kc)[:, None] * Gd)
            lu = sla.lu_factor(S, overwrite_a=True, check_finite=False)
            if len(self._lu_cache) > 4:
                self._lu_cache.clear()
            self._lu_cache[h] = lu
        return lu

    def step_reference(self, s: TrackState, h: float, f1: np.ndarray) -> TrackState:
        """Newmark step with the plain dense LU of M + h/2 C + h^2/4 K (the straightforward
        path, kept to test the structured :meth:`step` against)."""
        up = s.u + h * s.v + 0.25 * h * h * s.a
        vp = s.v + 0.5 * h * s.a
        rhs = f1 - self.dc * vp - self.dk * up - self.GT @ (self.cc * (self.G @ vp) + self.kc * (self.G @ up))
        import scipy.linalg as sla

        a1 = sla.lu_solve(self._lu(h), rhs, check_finite=False)
        return TrackState(up + 0.25 * h * h * a1, vp + 0.5 * h * a1, a1)

    # ------------------------------------------------------------------ structured path
    def _layer3_at(self, w: np.ndarray) -> np.ndarray:
        """Layer-3 displacement(s) W_i at the sleepers; w is (n,) or (n, m)."""
        w3 = w[self.sl_3]
        return self.psi_op.dot(w3) if self.asphalt else w3

    def generalised_element_force(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """G^T (k_e G u + c_e G v) computed block by block (N x K products, no sparse G) [N]."""
        p = self.p
        uv = np.column_stack([u, v])
        rail = self.phi_op.dot(uv[self.sl_r])
        zs, zb = uv[self.sl_s], uv[self.sl_b]
        w = self._layer3_at(uv)
        F_pad = (rail - zs) @ np.array([p.K_p, p.C_p])
        F_bal = (zs - zb) @ np.array([p.K_b, p.C_b])
        F_sh = (zb[:-1] - zb[1:]) @ np.array([p.K_w, p.C_w])
        F_3 = (zb - w) @ np.array([self.k3, self.c3])
        F_g = w @ np.array([p.K_g, p.C_g])
        g = np.empty(self.n)
        g[self.sl_r] = self.phi_op.tdot(F_pad)
        g[self.sl_s] = F_bal - F_pad
        gb = F_3 - F_bal
        gb[:-1] += F_sh
        gb[1:] -= F_sh
        g[self.sl_b] = gb
        g3 = F_g - F_3
        g[self.sl_3] = self.psi_op.tdot(g3) if self.asphalt else g3
        return g

    def _condensed(self, h: float) -> "_Condensed":
        c = self._cond_cache.get(h)
        if c is None:
            if len(self._cond_cache) > 4:
                self._cond_cache.clear()
            c = self._cond_cache[h] = _Condensed(self, 1.0, 0.5 * h, 0.25 * h * h)
        return c

    def alias_basis(self):
        """The alias-class coordinates of this track (fmu_track.alias_classes.AliasBasis)."""
        if self._alias_basis is None:
            self._alias_basis = AliasBasis(self)
        return self._alias_basis

    def alias_step(self, h: float):
        """The Newmark step over h [s] in alias-class coordinates (AliasStep, cached per h)."""
        st = self._alias_cache.get(h)
        if st is None:
            if len(self._alias_cache) > 4:
                self._alias_cache.clear()
            st = self._alias_cache[h] = AliasStep(self.alias_basis(), h)
        return st

    def hat_of(self, s: TrackState) -> np.ndarray:
        """The state s in alias-class coordinates (R, 3b) (its ``hat`` when it has one)."""
        return s.hat if s.hat is not None else self.alias_basis().to_hat(s.u, s.v, s.a)

    def rail_modal(self, s: TrackState) -> tuple[np.ndarray, np.ndarray]:
        """The rail modal displacements and velocities (K,) of s (read from its class
        coordinates when it has them: no physical vectors made)."""
        if s.hat is not None:
            flat = s.hat.reshape(-1)
            idx = self.alias_basis().rail_flat3
            return flat[idx[0]], flat[idx[1]]
        return s.u[self.sl_r], s.v[self.sl_r]

    def state_of_hat(self, Z: np.ndarray) -> TrackState:
        """The TrackState of a state Z (R, 3b) in alias-class coordinates (u, v, a computed
        when first read)."""
        return TrackState.of_hat(Z, self.alias_basis())

    def restarted(self, s: TrackState, df: np.ndarray) -> TrackState:
        """s with its acceleration restarted for a load vector changed by df [N]: a + M^-1 df,
        same u and v (in class coordinates when s has them: M is the same per level there)."""
        da = df / self.mass
        if s.hat is not None:
            basis = self.alias_basis()
            Z = s.hat.copy()
            Z[:, 2 * basis.b:] += basis.force_hat(da)
            return TrackState.of_hat(Z, basis)
        return TrackState(s.u, s.v, s.a + da)

    def step(self, s: TrackState, h: float, f1: np.ndarray) -> TrackState:
        """One Newmark average-acceleration step of size h [s] with end-of-step force f1 [N].

        In alias-class coordinates (fmu_track.alias_classes): the matrices are block diagonal
        per class plus a rank-2 term, so a step is O(N) instead of the O((K + 2N + K~)^2) of a
        dense solve (and the O(N^2) of :meth:`step_condensed`); same result to round-off (tested)."""
        st = self.alias_step(h)
        Z = st.free_end(self.hat_of(s))
        st.add_end_acceleration(Z, st.solve(self.alias_basis().force_hat(f1)))
        return self.state_of_hat(Z)

    def step_condensed(self, s: TrackState, h: float, f1: np.ndarray) -> TrackState:
        """:meth:`step` by static condensation onto the sleepers and ballast blocks (see
        _Condensed): O(N^2 + N K) per step; kept as a second method to test :meth:`step` against."""
        up = s.u + h * s.v + 0.25 * h * h * s.a
        vp = s.v + 0.5 * h * s.a
        rhs = f1 - self.dc * vp - self.dk * up - self.generalised_element_force(up, vp)
        a1 = self._condensed(h).solve(rhs)
        return TrackState(up + 0.25 * h * h * a1, vp + 0.5 * h * a1, a1)

    # ------------------------------------------------------------------ outputs
    def element_forces(self, s: TrackState) -> np.ndarray:
        return self.kc * (self.G @ s.u) + self.cc * (self.G @ s.v)

    def subgrade_forces(self, s: TrackState) -> np.ndarray:
        """Force on top of the subgrade at each sleeper, K_g W + C_g W' [N]."""
        return self.p.K_g * (self.map_layer3 @ s.u) + self.p.C_g * (self.map_layer3 @ s.v)

    def pad_forces(self, s: TrackState) -> np.ndarray:
        return self.element_forces(s)[self.el_pad]

    def layer_values(self, w: np.ndarray) -> np.ndarray:
        """(4, N): rail at sleepers, sleeper, ballast, layer 3 for a DOF vector w."""
        return np.vstack([self.phi_op.dot(w[self.sl_r]), w[self.sl_s], w[self.sl_b], self._layer3_at(w)])

    def zone_values(self, s: TrackState, zone: np.ndarray):
        """Displacement (4, nz) and acceleration (4, nz) of rail, sleeper, ballast, layer 3, and
        the subgrade force (nz,) at the sleepers ``zone`` (index array) [m, m/s^2, N]."""
        if s.hat is not None:
            return self.alias_basis().zone_values(s.hat, zone)
        key = np.asarray(zone).tobytes()
        zv = self._zone_cache.get(key)
        if zv is None:
            zi = np.asarray(zone)
            zv = (zi, self.phi_op.rows(zi), self.psi_op.rows(zi) if self.asphalt else None)
            self._zone_cache = {key: zv}
        zi, phi_z, psi_z = zv
        rail = phi_z.dot(np.column_stack([s.u[self.sl_r], s.a[self.sl_r]]))
        w3 = s.u[self.sl_3], s.v[self.sl_3], s.a[self.sl_3]
        if self.asphalt:
            lay = psi_z.dot(np.column_stack(w3))
        else:
            lay = np.column_stack([w[zi] for w in w3])
        zs, zb = s.u[self.sl_s], s.u[self.sl_b]
        a_s, a_b = s.a[self.sl_s], s.a[self.sl_b]
        disp = np.vstack([rail[:, 0], zs[zi], zb[zi], lay[:, 0]])
        acc = np.vstack([rail[:, 1], a_s[zi], a_b[zi], lay[:, 2]])
        ground = self.p.K_g * lay[:, 0] + self.p.C_g * lay[:, 1]
        return disp, acc, ground

    def rail_modes_at(self, x: np.ndarray, copy: bool = True) -> np.ndarray:
        """Rail mode shapes at positions x [m], shape (len(x), K) (``copy`` False: the cached
        array itself, not to be changed)."""
        Y = self._modes_cached(np.atleast_1d(np.asarray(x, float)))
        return Y.copy() if copy else Y

    def rail_mode_slopes_at(self, x: np.ndarray) -> np.ndarray:
        """dY_k/dx at positions x [m], shape (len(x), K) [kg^-0.5 m^-1]."""
        k = np.arange(1, self.K + 1) * (math.pi / self.l)
        x = np.atleast_1d(np.asarray(x, float))
        return math.sqrt(2.0 / (self.p.m_r * self.l)) * k * np.cos(np.outer(x, k))

    def rail_at(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Rail displacement (or velocity, ...) at positions x [m] from the DOF vector w."""
        return self.rail_modes_at(x) @ w[self.sl_r]

    def energy(self, s: TrackState) -> float:
        """Mechanical energy 1/2 v'Mv + 1/2 u'Ku [J]."""
        ku = self.apply_K(s.u)
        return 0.5 * float(s.v @ (self.mass * s.v)) + 0.5 * float(s.u @ ku)

    # ------------------------------------------------------------------ self-weight
    def self_weight_load(self) -> np.ndarray:
        """Generalised self-weight force [N]: M_s g on every sleeper and M_b g on every ballast
        block (the right-hand sides of the paper's eq. 7-8) and M_oc g on every lumped layer
        mass; zero on the rail (eq. 1: weightless rail) and on the asphalt beam (eq. 9)."""
        p = self.p
        f = np.zeros(self.n)
        f[self.sl_s] = p.M_s * GRAVITY
        f[self.sl_b] = p.M_b * GRAVITY
        if not self.asphalt:
            f[self.sl_3] = p.M_oc * GRAVITY
        return f

    def beam_weight_load(self) -> np.ndarray:
        """Generalised force of the asphalt beam's own weight [N] (zero for the lumped layer):
        int_0^l m_sb g Y~_k(x) dx = m_sb g sqrt(2/(m_sb l)) l (1 - (-1)^k) / (k pi)."""
        f = np.zeros(self.n)
        if self.asphalt:
            p = self.p
            k = np.arange(1, self.n3 + 1)
            odd = (k % 2 == 1).astype(float)
            f[self.sl_3] = p.m_sb * GRAVITY * math.sqrt(2.0 / (p.m_sb * self.l)) * self.l * 2.0 * odd / (k * math.pi)
        return f

    def static_field(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Layer displacements (4, N) [m] (rail at the sleepers, sleeper, ballast, layer 3) and
        subgrade force K_g W (N,) [N] of a static displacement vector u."""
        disp = self.layer_values(u)
        return disp, self.p.K_g * disp[3]

    def gravity_fields(self) -> dict:
        """Static responses u = K^-1 f to the self-weight (``"self_weight"``: sleepers, ballast
        blocks, lumped layer) and to the asphalt beam's weight (``"beam_weight"``), each as
        ``(disp (4, N), ground (N,))`` from :meth:`static_field` (cached)."""
        g = self._gravity_fields
        if g is None:
            u = self.static_state(np.column_stack([self.self_weight_load(), self.beam_weight_load()])).u
            g = self._gravity_fields = {"self_weight": self.static_field(u[:, 0]),
                                        "beam_weight": self.static_field(u[:, 1])}
        return g

    def reference_offset(self, gravity_reference: int | None = None, subballast_weight: bool | None = None):
        """Static field (disp (4, N), ground (N,)) to add to the equilibrium-referenced outputs
        for the chosen reference (defaults: the parameters'), or None for the equilibrium."""
        ref = self.p.gravity_reference if gravity_reference is None else gravity_reference
        beam = self.p.subballast_weight if subballast_weight is None else subballast_weight
        if ref == GRAVITY_EQUILIBRIUM:
            return None
        g = self.gravity_fields()
        disp, ground = (a.copy() for a in g["self_weight"])
        if beam and self.asphalt:
            disp += g["beam_weight"][0]
            ground += g["beam_weight"][1]
        return disp, ground

    def zone_middle(self, zone) -> int:
        """The sleeper of ``zone`` (indices) nearest the middle of the zone."""
        zone = np.asarray(zone, dtype=int).ravel()
        xz = self.x_sleepers[zone]
        return int(zone[np.argmin(np.abs(xz - 0.5 * (xz[0] + xz[-1])))])

    def gravity_outputs(self, x, P, zone) -> dict:
        """The track FMU's constant gravity outputs, by FMU variable name: ``self_weight.<L>.
        displacement``, ``self_weight.subgrade_force``, ``beam_weight.*`` (same, for the
        asphalt beam's weight alone) at :meth:`zone_middle`, and ``quasi_static.<L>.
        max_displacement``, ``quasi_static.max_subgrade_force`` of the loads (x_j, P_j)
        (:meth:`quasi_static_envelope`); L in rail, sleeper, ballast, layer3 [m, N].

        Remembered per process by the parameters, loads and zone (:data:`_GRAVITY_OUTPUTS`):
        a study starts many runs of the same track under the same static loads, and the
        envelope is most of a run's start (`python bench/track_start_cost.py`)."""
        x, P = np.asarray(x, float).ravel(), np.asarray(P, float).ravel()
        zone = np.asarray(zone, dtype=int).ravel()
        key = (self.p, x.tobytes(), P.tobytes(), zone.tobytes())
        return dict(remembered(_GRAVITY_OUTPUTS, key, lambda: self._gravity_outputs(x, P, zone), GRAVITY_OUTPUTS_KEPT))

    def _gravity_outputs(self, x, P, zone) -> dict:
        mid = self.zone_middle(zone)
        out = {}
        for prefix, (disp, ground) in self.gravity_fields().items():
            for k, layer in enumerate(LAYER_KEYS):
                out[f"{prefix}.{layer}.displacement"] = float(disp[k, mid])
            out[f"{prefix}.subgrade_force"] = float(ground[mid])
        qd, qg = self.quasi_static_envelope(x, P, zone)
        for k, layer in enumerate(LAYER_KEYS):
            out[f"quasi_static.{layer}.max_displacement"] = float(qd[k])
        out["quasi_static.max_subgrade_force"] = qg
        return out

    def quasi_static_envelope(self, x, P, zone, resolution: float | None = None) -> tuple[np.ndarray, float]:
        """Quasi-static envelope of the load group (x_j, P_j) moved rigidly along the track.

        Max over the zone sleepers and over the shifts s of the static (no inertia, no damping)
        response to the loads P_j at x_j + s, from the self-weight equilibrium: per layer (rail
        at the sleeper, sleeper, ballast, layer 3) displacement (4,) [m] and subgrade force
        K_g W [N]. Loads off the track [0, l] carry nothing. The shifts are every multiple of
        ``resolution`` (default d/20) for which a load is on the track, s = 0 included.

        Influence lines (Maxwell-Betti): the zone quantity q = c' u with K u = f has
        q(s) = sum_j P_j Y(x_j + s) . w_q with w_q the rail modal part of K^-1 c
        (AliasBasis.zone_rail_influence: K^-1 in alias-class coordinates). For the shifts with every load on the track
        q(s_m) = norm Im(sum_k a_k w_qk exp(i k pi m dx / l)), a_k = sum_j P_j exp(i k pi x_j / l):
        when 2 l / dx is an integer M (the default d/20 gives 40 N) and K < M / 2, that is one
        inverse real FFT of length M per zone quantity for all those shifts (O(N^2 log N) in
        all); the few shifts with a load off the track are direct products. Otherwise, and as
        the oracle of this one, :meth:`quasi_static_envelope_reference` (one product per shift).
        """
        prep = self._quasi_static_shifts(x, P, zone, resolution)
        if prep is None:
            return np.zeros(4), 0.0
        x, P, zone, dx, m_idx = prep
        M = 2.0 * self.l / dx
        Mi = int(round(M))
        if not (abs(M - Mi) <= 1e-9 * M and Mi % 2 == 0 and self.K < Mi // 2):
            return self.quasi_static_envelope_reference(x, P, zone, resolution=dx)
        th = np.arange(1, self.K + 1) * (math.pi / self.l)
        norm = math.sqrt(2.0 / (self.p.m_r * self.l))
        a = P[:, None] * np.exp(1j * np.outer(x, th))                # n_loads x K
        pos = x[None, :] + dx * m_idx[:, None]                        # shifts x loads
        on_track = (pos >= 0.0) & (pos <= self.l)
        full = on_track.all(axis=1)
        part = np.flatnonzero(~full)
        bins = _fft_bins(m_idx[full], Mi)
        # generalised rail load at the shifts with a load off the track (direct), n_part x K,
        # with exp(i th_k m dx) = w^(k m mod M), w = exp(2 pi i / M)
        roots = np.exp((2j * math.pi / Mi) * np.arange(Mi))
        F_part = norm * _partial_loads(roots, m_idx[part], on_track[part], a)
        # the FFT's half spectrum: Im(sum_k b_k w^km) = irfft(C)_m with C_k = -i M b_k / 2
        spec = (-0.5j * Mi * norm) * a.sum(axis=0)
        fold = self.phi_op.fold is not None
        V = None
        if fold and part.size:
            # the rail part of K^-1 c is W_k = u_k Zc_c(k) per alias class (u: the class's static
            # rail response to its sleeper coupling, AliasBasis.rail_class_response), so
            # F_part W = V Zc with V (n_part x N) the sums of the columns of F_part per class
            # weighted by u
            order, sg, starts = self.phi_op.fold
            u = self.alias_basis().rail_class_response()
            V = np.add.reduceat(F_part[:, order] * u[order], starts, axis=1)
        best = []
        C = None
        for Z, W in self.alias_basis().zone_rail_influence(zone):   # chunks: W (K x m), Z (N x m)
            cur = np.full(W.shape[1], -np.inf)
            if bins:
                if C is None or C.shape[0] != W.shape[1]:
                    C = np.zeros((W.shape[1], Mi // 2 + 1), complex)
                np.multiply(W.T, spec, out=C[:, 1:self.K + 1])
                q = np.fft.irfft(C, n=Mi, axis=1)
                for b in bins:
                    np.maximum(cur, q[:, b].max(axis=1), out=cur)
            if part.size:
                np.maximum(cur, (V @ Z if fold else F_part @ W).max(axis=0), out=cur)
            best.append(cur)
        resp = np.concatenate(best).reshape(4, zone.size).max(axis=1)
        return resp, float(self.p.K_g * resp[3])

    def _static_solver_(self) -> "_Condensed":
        if self._static_solver is None:
            self._static_solver = _Condensed(self, 0.0, 0.0, 1.0)
        return self._static_solver

    def _quasi_static_shifts(self, x, P, zone, resolution):
        """(x, P of the non-zero loads, zone, dx, shift indices m: s = m dx) or None (no load
        or an empty zone); ValueError for a bad resolution."""
        x = np.asarray(x, float).ravel()
        P = np.asarray(P, float).ravel()
        on = P != 0.0
        zone = np.asarray(zone, dtype=int).ravel()
        if not np.any(on) or zone.size == 0:
            return None
        x, P = x[on], P[on]
        dx = self.p.d / 20.0 if resolution is None else float(resolution)
        if not (math.isfinite(dx) and dx > 0):
            raise ValueError(f"resolution = {resolution!r} m must be finite and > 0")
        m_idx = np.arange(math.ceil((-x.max()) / dx - 1e-9), math.floor((self.l - x.min()) / dx + 1e-9) + 1)
        return x, P, zone, dx, m_idx

    def quasi_static_envelope_reference(self, x, P, zone, resolution: float | None = None):
        """:meth:`quasi_static_envelope` by one static solve per zone quantity (4 per zone
        sleeper, :meth:`static_state`) and one product per shift (O(N^3); kept as its oracle)."""
        x = np.asarray(x, float).ravel()
        P = np.asarray(P, float).ravel()
        on = P != 0.0
        zone = np.asarray(zone, dtype=int).ravel()
        if not np.any(on) or zone.size == 0:
            return np.zeros(4), 0.0
        x, P = x[on], P[on]
        dx = self.p.d / 20.0 if resolution is None else float(resolution)
        if not (math.isfinite(dx) and dx > 0):
            raise ValueError(f"resolution = {resolution!r} m must be finite and > 0")
        s = dx * np.arange(math.ceil((-x.max()) / dx - 1e-9), math.floor((self.l - x.min()) / dx + 1e-9) + 1)
        # unit "gradients" c of the zone quantities: rail at the sleeper, sleeper, ballast, layer 3
        nz = zone.size
        c = np.zeros((self.n, 4 * nz))
        cols = np.arange(nz)
        c[self.sl_r, 0 * nz:1 * nz] = self.phi[zone].T
        c[self.sl_s.start + zone, 1 * nz + cols] = 1.0
        c[self.sl_b.start + zone, 2 * nz + cols] = 1.0
        if self.asphalt:
            c[self.sl_3, 3 * nz:4 * nz] = self.psi[zone].T
        else:
            c[self.sl_3.start + zone, 3 * nz + cols] = 1.0
        w_r = self.static_state(c).u[self.sl_r]                    # K x 4 nz
        # generalised rail load of the group at the shifts s_m = m dx, by chunks of shifts:
        # F[m] = sum_j P_j Y(x_j + s_m), Y_k(x_j + s_m) = norm Im(exp(i th_k x_j) exp(i th_k s_m))
        # with th_k = k pi / l; exp(i th_k s_m) = exp(i th_k s_m0) exp(i th_k (m - m0) dx)
        th = np.arange(1, self.K + 1) * (math.pi / self.l)
        norm = math.sqrt(2.0 / (self.p.m_r * self.l))
        a = P[:, None] * np.exp(1j * np.outer(x, th))                # n_loads x K
        a_all = a.sum(axis=0)
        chunk = 256
        base = np.exp(1j * np.outer(dx * np.arange(chunk), th))     # chunk x K
        best = np.full(4 * nz, -np.inf)
        for c0 in range(0, s.size, chunk):
            sc = s[c0:c0 + chunk]
            e = np.exp(1j * sc[0] * th) * base[:sc.size]
            pos = x[None, :] + sc[:, None]                            # shifts x loads
            on_track = (pos >= 0.0) & (pos <= self.l)
            full = on_track.all(axis=1)
            F = np.empty((sc.size, self.K))
            F[full] = (e[full] * a_all).imag
            part = np.flatnonzero(~full)
            if part.size:
                F[part] = (e[part] * (on_track[part].astype(float) @ a)).imag
            F *= norm
            np.maximum(best, (F @ w_r).max(axis=0), out=best)
        resp = best.reshape(4, nz).max(axis=1)
        return resp, float(self.p.K_g * resp[3])


def _partial_loads(roots: np.ndarray, m: np.ndarray, on: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Im(w^(k m_p) sum_j on_pj a_jk) (n_p x K) for the shift indices m (n_p,), the loads on the
    track at each (n_p x n_loads) and a (n_loads x K); roots[j] = w^j, w = exp(2 pi i / M).
    By runs of consecutive m with the same loads on: w^(k (m0 + r)) = w^(k r) w^(k m0), the
    w^(k r) table shared by the runs (real arithmetic, no n_p x K complex temporaries)."""
    M, K = roots.size, a.shape[1]
    out = np.empty((m.size, K))
    if m.size == 0:
        return out
    k = np.arange(1, K + 1)
    brk = np.flatnonzero((np.diff(m) != 1) | np.any(on[1:] != on[:-1], axis=1)) + 1
    starts, ends = np.r_[0, brk], np.r_[brk, m.size]
    tab = roots[np.mod(np.outer(np.arange(int((ends - starts).max())), k), M)]
    cos_t, sin_t = np.ascontiguousarray(tab.real), np.ascontiguousarray(tab.imag)
    for s0, s1 in zip(starts.tolist(), ends.tolist()):
        c = roots[np.mod(int(m[s0]) * k, M)] * (on[s0].astype(float) @ a)     # w^(k m0) b
        blk = out[s0:s1]
        np.multiply(cos_t[:s1 - s0], c.imag, out=blk)
        blk += sin_t[:s1 - s0] * c.real
    return out


def _fft_bins(m: np.ndarray, M: int) -> list:
    """The FFT bins m mod M of the shift indices m as slices (at most two when m is one run of
    consecutive integers shorter than M, wrapping around at M), else as one index array."""
    if m.size == 0:
        return []
    if m[-1] - m[0] + 1 == m.size and m.size <= M:
        lo, hi = int(m[0]) % M, int(m[-1]) % M
        return [slice(lo, hi + 1)] if lo <= hi else [slice(lo, M), slice(0, hi + 1)]
    return [np.mod(m, M)]


class _Condensed:
    """Solver of (c_m M + c_c C + c_k K) a = r by static condensation: the Newmark iteration
    matrix (1, h/2, h^2/4) or the stiffness alone (0, 0, 1: the static solve); r (n,) or (n, m).

    With e_x = c_c C_x + c_k K_x per element type, the blocks are
      S_rr = D_r + e_p Phi'Phi (K x K),  S_rs = -e_p Phi',  S_ss = (c_m M_s + e_p + e_b) I,
      S_sb = -e_b I,  S_bb = (c_m M_b + e_b + e_3) I + e_w L (chain Laplacian),
      S_b3 = -e_3 Psi' (or -e_3 I),  S_33 = D_3 + (e_3 + e_g) Psi'Psi (or (c_m M_oc + e_3 + e_g) I).
    Eliminating the rail and layer-3 unknowns, a_r = S_rr^-1 (r_r + e_p Phi' a_s) and
    a_3 = S_33^-1 (r_3 + e_3 Psi' a_b), leaves a dense symmetric positive definite 2N x 2N
    system in (a_s, a_b), Cholesky-factorised once per step size.
    """

    def __init__(self, m: TrackModel, c_m: float, al: float, be: float):
        p, N = m.p, m.N
        e_p = al * p.C_p + be * p.K_p
        e_b = al * p.C_b + be * p.K_b
        e_w = al * p.C_w + be * p.K_w
        e_3 = al * m.c3 + be * m.k3
        e_g = al * p.C_g + be * p.K_g
        diag = c_m * m.mass + al * m.dc + be * m.dk
        self.Sinv_r, P_r = _modal_block(m.phi_op, diag[m.sl_r], e_p)   # P_r = Phi S_rr^-1 Phi' (N x N)
        T = np.diag(np.full(N, c_m * p.M_s + e_p + e_b)) - e_p * e_p * P_r
        L = np.diag(np.r_[1.0, np.full(N - 2, 2.0), 1.0]) - np.diag(np.ones(N - 1), 1) - np.diag(np.ones(N - 1), -1)
        B = np.diag(np.full(N, c_m * p.M_b + e_b + e_3)) + e_w * L
        if m.asphalt:
            self.Sinv_3, P_3 = _modal_block(m.psi_op, diag[m.sl_3], e_3 + e_g)   # Psi S_33^-1 Psi'
            B -= e_3 * e_3 * P_3
        else:
            self.Sinv_3 = None
            self.d3 = 1.0 / (c_m * p.M_oc + e_3 + e_g)
            B -= np.diag(np.full(N, e_3 * e_3 * self.d3))
        if N >= BLOCK_INVERSE_MIN_SLEEPERS:
            self.A_inv = _spd_block_inverse(T, e_b, B)
        else:
            self.A_inv = _spd_inverse(np.block([[T, -e_b * np.eye(N)], [-e_b * np.eye(N), B]]))
        self.m, self.e_p, self.e_3 = m, e_p, e_3

    def solve(self, r: np.ndarray) -> np.ndarray:
        m, N = self.m, self.m.N
        w_r = self.Sinv_r @ r[m.sl_r]
        if m.asphalt:
            w_3 = self.Sinv_3 @ r[m.sl_3]
            top3 = m.psi_op.dot(w_3)
        else:
            w_3 = self.d3 * r[m.sl_3]
            top3 = w_3
        rhs = np.concatenate([r[m.sl_s] + self.e_p * m.phi_op.dot(w_r), r[m.sl_b] + self.e_3 * top3])
        ab = self.A_inv @ rhs
        a = np.empty((m.n,) + r.shape[1:])
        a[m.sl_s] = ab[:N]
        a[m.sl_b] = ab[N:]
        a[m.sl_r] = w_r + self.e_p * (self.Sinv_r @ m.phi_op.tdot(ab[:N]))
        if m.asphalt:
            a[m.sl_3] = w_3 + self.e_3 * (self.Sinv_3 @ m.psi_op.tdot(ab[N:]))
        else:
            a[m.sl_3] = w_3 + self.e_3 * self.d3 * ab[N:]
        return a

    def solve_rail(self, r_r: np.ndarray) -> np.ndarray:
        """:meth:`solve` for right-hand sides (n, m) that are zero outside the rail modal
        block, given by that block ``r_r`` (K, m): the point-load vectors (the terms of the
        zero blocks dropped; equal to solve to round-off)."""
        m, N = self.m, self.m.N
        if getattr(self, "_A_inv_s", None) is None:
            self._A_inv_s = np.ascontiguousarray(self.A_inv[:, :N])
        w_r = self.Sinv_r @ r_r
        ab = self._A_inv_s @ (self.e_p * m.phi_op.dot(w_r))
        a = np.empty((m.n,) + r_r.shape[1:])
        a[m.sl_s] = ab[:N]
        a[m.sl_b] = ab[N:]
        a[m.sl_r] = w_r + self.e_p * (self.Sinv_r @ m.phi_op.tdot(ab[:N]))
        if m.asphalt:
            a[m.sl_3] = self.e_3 * (self.Sinv_3 @ m.psi_op.tdot(ab[N:]))
        else:
            a[m.sl_3] = self.e_3 * self.d3 * ab[N:]
        return a


def _modal_block(op: SleeperModes, D: np.ndarray, e: float):
    """(D + e Phi'Phi)^-1 as an operator (K x K) and Phi (D + e Phi'Phi)^-1 Phi' (N x N), for
    the modes ``op`` at the sleepers and the diagonal D (K,).

    With the alias fold Phi = Phi0 F and Phi0'Phi0 = diag(d0) (the sampled sines are orthogonal
    over the sleepers: checked), Phi'Phi = F' diag(d0) F couples only the modes of one alias
    class c (a few modes), where it is d0_c s s' (s: their +-1 signs): the matrix is block
    diagonal by class, each block D_c + e d0_c s s' inverted on its own (one batched inverse),
    and F (..)^-1 F' = diag(s' B_c^-1 s), so Phi (..)^-1 Phi' = Phi0 diag(.) Phi0': O(K) and
    O(N^3) instead of O(K^3). Without the fold (or if Phi0'Phi0 is not diagonal) the dense inverse."""
    if op.fold is not None:
        g0 = op.gram()
        d0 = np.diag(g0).copy()
        if np.abs(g0 - np.diag(d0)).max() <= 1e-12 * d0.max():
            K, N = D.size, d0.size
            cols, sg, cls = op.unfold                   # non-zero columns, their signs and classes
            members = [[] for _ in range(N)]
            for k, c in zip(cols.tolist(), cls.tolist()):
                members[c].append(k)
            w = max(len(mm) for mm in members)
            idx = np.full((N, w), -1)
            for c, mm in enumerate(members):
                idx[c, :len(mm)] = mm
            real = idx >= 0
            sign_k = np.zeros(K)
            sign_k[cols] = sg
            sgn = np.where(real, sign_k[idx], 0.0)
            Dm = np.where(real, D[idx], 1.0)                # padding: identity rows
            blocks = (e * d0)[:, None, None] * sgn[:, :, None] * sgn[:, None, :]
            blocks[:, np.arange(w), np.arange(w)] += Dm
            inv = np.linalg.inv(blocks)
            g = np.einsum("ci,cij,cj->c", sgn, inv, sgn)
            tab_c = np.tile(np.arange(K)[:, None], (1, w))  # padding: own column, value 0
            tab_v = np.zeros((K, w))
            tab_v[:, 0] = 1.0 / D                           # zero columns (k = 0 mod 2N): 1/D only
            C, I = np.nonzero(real)
            rows = idx[C, I]
            tab_c[rows] = np.where(real[C], idx[C], rows[:, None])
            tab_v[rows] = np.where(real[C], inv[C, I], 0.0)
            return _RowSparse.from_tables((K, K), tab_c, tab_v), (op.phi0 * g) @ op.phi0.T
    phi = op.dense
    inv = _spd_inverse(np.diag(D) + e * (phi.T @ phi))
    return _sparsified(inv), phi @ (inv @ phi.T)


#: from this many sleepers on, the condensed 2N x 2N inverse is taken by blocks (two N x N
#: inverses and two products: about a quarter of the work); below it the direct inverse
BLOCK_INVERSE_MIN_SLEEPERS = 512


def _spd_block_inverse(T: np.ndarray, e: float, B: np.ndarray) -> np.ndarray:
    """Inverse of the symmetric positive definite [[T, -e I], [-e I, B]] by its Schur complement
    S = B - e^2 T^-1: [[T^-1 + e^2 T^-1 S^-1 T^-1, e T^-1 S^-1], [e S^-1 T^-1, S^-1]]."""
    N = T.shape[0]
    Ti = _spd_inverse(T, _tril_inverse)
    Si = _spd_inverse(B - (e * e) * Ti, _tril_inverse)
    Y = Ti @ Si
    out = np.empty((2 * N, 2 * N))
    out[:N, :N] = Ti + (e * e) * (Y @ Ti)
    out[:N, N:] = e * Y
    out[N:, :N] = out[:N, N:].T
    out[N:, N:] = Si
    return out


def _spd_inverse(S: np.ndarray, tril_inverse=np.linalg.inv) -> np.ndarray:
    """Inverse of a symmetric positive definite matrix through its Cholesky factor L
    (S^-1 = L^-T L^-1; numpy.linalg.cholesky raises LinAlgError when S is not positive definite);
    ``tril_inverse`` inverts L (default numpy's general inverse)."""
    L_inv = tril_inverse(np.linalg.cholesky(S))
    return L_inv.T @ L_inv


def _tril_inverse(L: np.ndarray, leaf: int = 256) -> np.ndarray:
    """Inverse of a lower-triangular L by halves, [[A, 0], [C, D]]^-1 = [[A^-1, 0],
    [-D^-1 C A^-1, D^-1]] (matrix products: about n^3/3 flops instead of a general inverse's 2 n^3)."""
    n = L.shape[0]
    if n <= leaf:
        return np.tril(np.linalg.inv(L))
    h = n // 2
    Ai = _tril_inverse(L[:h, :h], leaf)
    Di = _tril_inverse(L[h:, h:], leaf)
    out = np.zeros_like(L)
    out[:h, :h] = Ai
    out[h:, h:] = Di
    out[h:, :h] = -(Di @ (L[h:, :h] @ Ai))
    return out


class _RowSparse:
    """A matrix with few non-zeros per row as (row, slot) tables of columns and values (an
    ELL layout); ``M @ x`` for x (n,) or (n, m) with numpy gathers only."""

    def __init__(self, dense: np.ndarray, keep: np.ndarray):
        counts = keep.sum(axis=1)
        w = max(1, int(counts.max()))
        self.shape = dense.shape
        self.cols = np.zeros((dense.shape[0], w), dtype=np.intp)
        self.vals = np.zeros((dense.shape[0], w))
        r, c = np.nonzero(keep)
        slot = np.arange(r.size) - np.repeat(np.cumsum(counts) - counts, counts)
        self.cols[r, slot] = c
        self.vals[r, slot] = dense[r, c]

    @classmethod
    def from_tables(cls, shape, cols: np.ndarray, vals: np.ndarray) -> "_RowSparse":
        out = cls.__new__(cls)
        out.shape, out.cols, out.vals = shape, cols, vals
        return out

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        if x.ndim == 1:
            return np.einsum("ij,ij->i", self.vals, x[self.cols])
        if x.shape[1] <= 8:  # few columns: column by column is faster than the 2-D gathers
            out = np.empty((self.shape[0], x.shape[1]))
            for j in range(x.shape[1]):
                out[:, j] = np.einsum("ij,ij->i", self.vals, x[:, j][self.cols])
            return out
        out = self.vals[:, 0, None] * x[self.cols[:, 0]]  # slot by slot: no (n, w, m) temporary
        for j in range(1, self.cols.shape[1]):
            out += self.vals[:, j, None] * x[self.cols[:, j]]
        return out

    def toarray(self) -> np.ndarray:
        out = np.zeros(self.shape)
        np.add.at(out, (np.repeat(np.arange(self.shape[0]), self.cols.shape[1]), self.cols.ravel()),
                  self.vals.ravel())
        return out


def _sparsified(inv: np.ndarray):
    """The inverse of D + e Phi'Phi as a sparse matrix when it is sparse.

    With sleepers at x_i = (i - 1/2) d and l = N d, mode k and modes m = +-k (mod 2N) have
    the same values at the sleepers, so Phi'Phi (and the inverse) only couple such alias
    classes; entries outside them are round-off (< 1e-14 relative) and are dropped."""
    tol = 1e-14 * np.abs(inv).max()
    keep = np.abs(inv) > tol
    if keep.mean() > 0.25:
        return inv
    return _RowSparse(inv, keep)


@dataclass
class Envelope:
    """Running maxima over the evaluation zone: per layer (rail, sleeper, ballast, layer 3)
    max displacement [m] and max |acceleration| [m/s^2], and the max subgrade force [N]."""

    max_disp: np.ndarray = field(default_factory=lambda: np.full(4, -np.inf))
    max_acc: np.ndarray = field(default_factory=lambda: np.zeros(4))
    max_ground: float = -np.inf

    def update(self, model: TrackModel, s: TrackState, zone: np.ndarray, offset=None) -> None:
        """Update with the state s over the sleepers ``zone``; ``offset`` = (disp (4, N),
        ground (N,)) is a static field added per sleeper before the max (e.g.
        TrackModel.reference_offset: the absolute reading), accelerations unchanged."""
        disp, acc, ground = model.zone_values(s, zone)
        if offset is not None:
            disp = disp + offset[0][:, zone]
            ground = ground + offset[1][zone]
        self.update_from(disp, acc, ground)

    def update_from(self, disp: np.ndarray, acc: np.ndarray, ground: np.ndarray) -> None:
        """Update with zone values (4, nz), (4, nz), (nz,) as returned by TrackModel.zone_values."""
        np.maximum(self.max_disp, disp.max(axis=1), out=self.max_disp)
        np.maximum(self.max_acc, np.abs(acc).max(axis=1), out=self.max_acc)
        self.max_ground = max(self.max_ground, float(ground.max()))

    def copy(self) -> "Envelope":
        return Envelope(self.max_disp.copy(), self.max_acc.copy(), self.max_ground)
