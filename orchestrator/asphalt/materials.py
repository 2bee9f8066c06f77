"""Viscoelastic model of asphalt (bituminous) sub-ballast mixtures.

Pure numpy/scipy. Formulas, units and the reasons for every default are in
``docs/materials.md``; this module is the implementation of that page.

Model
-----
* Sigmoidal master curve (Pellinen, Witczak & Bonaquist 2002; MEPDG), written in
  reduced *frequency*::

      log10 |E*|_MPa = delta + alpha / (1 + exp(beta + gamma * log10 f_r)),   f_r = f * a_T

  ``|E*|`` is in MPa inside the formula (so ``delta`` and ``alpha`` are in log10 MPa, as in
  the pavement literature); the public API returns Pa: ``|E*|_Pa = 1e6 * 10**(...)``.
  Sign convention: ``alpha > 0`` and ``gamma < 0``, so the modulus *increases* with
  frequency, from ``10**delta`` MPa (f_r -> 0) to ``10**(delta+alpha)`` MPa (f_r -> inf).
  (MEPDG writes the same curve in reduced *time*, log t_r = -log f_r, where gamma > 0.)
* Time-temperature shift a_T, selectable: WLF
  ``log10 a_T = -C1 (T - T_ref) / (C2 + T - T_ref)`` or Arrhenius
  ``log10 a_T = E_a / (ln(10) R) * (1/T - 1/T_ref)`` (T in kelvin; ln 10 = 2.3026).
* Damping: phase angle as a Gaussian bell in log10 reduced frequency::

      phi(f_r) = phi_max * exp(-(log10 f_r - x_p)**2 / (2 w**2))     [rad]

  loss factor ``eta = tan(phi)``, damping ratio ``xi = eta / 2``. The approximate
  Kramers-Kronig estimate ``phi ~ (pi/2) d log|E*| / d log f`` is provided as a
  consistency check (:meth:`AsphaltMaterial.phase_angle_from_slope`).

Presets ``HMA_RFI`` and ``DAR1_5`` use the paper's Table 1 volumetrics; their curve and
damping parameters are **assumptions** (the paper's Figure 4 values are not available).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Union

import numpy as np

__all__ = [
    "MPA",
    "R_GAS",
    "T_MIN_C",
    "T_MAX_C",
    "MasterCurve",
    "WLFShift",
    "ArrheniusShift",
    "PhaseAngleBell",
    "AsphaltMaterial",
    "HMA_RFI",
    "DAR1_5",
    "preset_names",
    "get_preset",
    "FourPointBendingData",
    "read_4pb_csv",
    "MasterCurveFit",
    "fit_master_curve",
    "plot_fit",
]

MPA = 1.0e6
"""Pa per MPa."""
R_GAS = 8.314462618
"""Molar gas constant [J/(mol K)]."""
KELVIN = 273.15
"""0 degC in kelvin."""
T_MIN_C = -10.0
"""Default lowest accepted temperature [degC] (AASHTO TP 62 |E*| test range -10...54.4 degC)."""
T_MAX_C = 55.0
"""Default highest accepted temperature [degC]."""

ArrayLike = Union[float, np.ndarray]


def _as_out(x: np.ndarray) -> ArrayLike:
    """Return a Python float for 0-d results, else the array."""
    return float(x) if np.ndim(x) == 0 else x


def _finite_array(name: str, value: ArrayLike) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


# --------------------------------------------------------------------------- master curve


@dataclass(frozen=True)
class MasterCurve:
    """Sigmoidal master curve ``log10|E*|_MPa = delta + alpha/(1+exp(beta+gamma*log10 f_r))``.

    delta [log10 MPa], alpha [log10 MPa] > 0, beta [-], gamma [-] < 0 (modulus rises with f_r).
    """

    delta: float
    alpha: float
    beta: float
    gamma: float

    def __post_init__(self) -> None:
        for name in ("delta", "alpha", "beta", "gamma"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"master curve {name} must be finite, got {getattr(self, name)!r}")
        if self.alpha <= 0.0:
            raise ValueError(f"master curve alpha must be > 0 [log10 MPa], got {self.alpha!r}")
        if self.gamma >= 0.0:
            raise ValueError(
                f"master curve gamma must be < 0 (convention: modulus increases with "
                f"reduced frequency), got {self.gamma!r}"
            )

    def log10_modulus_mpa(self, log10_fr: ArrayLike) -> ArrayLike:
        """log10 of |E*| in MPa at log10 reduced frequency [log10 Hz]."""
        x = np.asarray(log10_fr, dtype=float)
        u = self.beta + self.gamma * x
        return _as_out(self.delta + self.alpha * _logistic_neg(u))

    def slope(self, log10_fr: ArrayLike) -> ArrayLike:
        """d log10|E*| / d log10 f_r [-] (dimensionless; equal to d ln|E*| / d ln f)."""
        x = np.asarray(log10_fr, dtype=float)
        u = self.beta + self.gamma * x
        s = _logistic_neg(u)
        return _as_out(-self.alpha * self.gamma * s * (1.0 - s))


def _logistic_neg(u: np.ndarray) -> np.ndarray:
    """1/(1+exp(u)), overflow-safe."""
    return 0.5 * (1.0 - np.tanh(0.5 * np.asarray(u, dtype=float)))


# --------------------------------------------------------------------------- shift factors


@dataclass(frozen=True)
class WLFShift:
    """WLF shift ``log10 a_T = -C1 (T - T_ref) / (C2 + T - T_ref)``.

    c1 [-] > 0, c2 [K] > 0, t_ref_c [degC]. Valid for T - T_ref > -C2.
    """

    c1: float
    c2: float
    t_ref_c: float = 20.0
    kind: Literal["wlf"] = field(default="wlf", init=False)

    def __post_init__(self) -> None:
        _check_positive("WLF c1 [-]", self.c1)
        _check_positive("WLF c2 [K]", self.c2)
        if not math.isfinite(self.t_ref_c):
            raise ValueError(f"WLF t_ref_c must be finite, got {self.t_ref_c!r}")

    def log10_shift(self, temperature_c: ArrayLike) -> ArrayLike:
        """log10 a_T [-] at temperature [degC]."""
        dt = np.asarray(temperature_c, dtype=float) - self.t_ref_c
        den = self.c2 + dt
        if np.any(den <= 0.0):
            raise ValueError(
                f"temperature_c must be > T_ref - C2 = {self.t_ref_c - self.c2:.2f} degC for the "
                f"WLF shift, got {temperature_c!r}"
            )
        return _as_out(-self.c1 * dt / den)


@dataclass(frozen=True)
class ArrheniusShift:
    """Arrhenius shift ``log10 a_T = E_a/(ln(10) R) (1/T - 1/T_ref)``, T in kelvin.

    activation_energy [J/mol] > 0, t_ref_c [degC].
    """

    activation_energy: float
    t_ref_c: float = 20.0
    kind: Literal["arrhenius"] = field(default="arrhenius", init=False)

    def __post_init__(self) -> None:
        _check_positive("Arrhenius activation_energy [J/mol]", self.activation_energy)
        if not math.isfinite(self.t_ref_c):
            raise ValueError(f"Arrhenius t_ref_c must be finite, got {self.t_ref_c!r}")

    def log10_shift(self, temperature_c: ArrayLike) -> ArrayLike:
        """log10 a_T [-] at temperature [degC]."""
        t_k = np.asarray(temperature_c, dtype=float) + KELVIN
        t_ref_k = self.t_ref_c + KELVIN
        return _as_out(self.activation_energy / (math.log(10.0) * R_GAS) * (1.0 / t_k - 1.0 / t_ref_k))


Shift = Union[WLFShift, ArrheniusShift]


# --------------------------------------------------------------------------- damping


@dataclass(frozen=True)
class PhaseAngleBell:
    """Phase angle ``phi = phi_max exp(-(log10 f_r - log10_fr_peak)^2 / (2 width^2))``.

    phi_max [rad] in (0, pi/2), log10_fr_peak [log10 Hz], width [decades] > 0.
    """

    phi_max: float
    log10_fr_peak: float
    width: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.phi_max) and 0.0 < self.phi_max < 0.5 * math.pi):
            raise ValueError(f"phase-angle phi_max must be in (0, pi/2) rad, got {self.phi_max!r}")
        if not math.isfinite(self.log10_fr_peak):
            raise ValueError(f"phase-angle log10_fr_peak must be finite, got {self.log10_fr_peak!r}")
        _check_positive("phase-angle width [decades]", self.width)

    def phase_angle(self, log10_fr: ArrayLike) -> ArrayLike:
        """Phase angle [rad] at log10 reduced frequency."""
        x = np.asarray(log10_fr, dtype=float)
        return _as_out(self.phi_max * np.exp(-0.5 * ((x - self.log10_fr_peak) / self.width) ** 2))


# --------------------------------------------------------------------------- material


@dataclass(frozen=True)
class AsphaltMaterial:
    """An asphalt mixture: volumetrics, master curve, shift and damping model.

    density [kg/m^3]; binder_pct, rubber_pct, air_voids_pct [% by mass / % / % by volume];
    t_min_c, t_max_c [degC]: accepted temperature range (outside it: ValueError).
    """

    name: str
    density: float
    binder_pct: float
    rubber_pct: float
    air_voids_pct: float
    master_curve: MasterCurve
    shift: Shift
    damping: PhaseAngleBell
    t_min_c: float = T_MIN_C
    t_max_c: float = T_MAX_C
    notes: str = ""

    def __post_init__(self) -> None:
        _check_positive("density [kg/m^3]", self.density)
        for name in ("binder_pct", "rubber_pct", "air_voids_pct"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v < 100.0):
                raise ValueError(f"{name} must be in [0, 100) %, got {v!r}")
        if not (self.t_min_c < self.t_max_c):
            raise ValueError(f"t_min_c must be < t_max_c, got {self.t_min_c!r}, {self.t_max_c!r}")

    # -- input checks
    def _temperature(self, temperature_c: ArrayLike) -> np.ndarray:
        t = _finite_array("temperature_c", temperature_c)
        if np.any(t < self.t_min_c) or np.any(t > self.t_max_c):
            raise ValueError(
                f"temperature_c must be within [{self.t_min_c:g}, {self.t_max_c:g}] degC for "
                f"material {self.name!r}, got {temperature_c!r}"
            )
        return t

    @staticmethod
    def _frequency(f_hz: ArrayLike) -> np.ndarray:
        f = _finite_array("f_hz", f_hz)
        if np.any(f <= 0.0):
            raise ValueError(f"f_hz must be > 0 Hz, got {f_hz!r}")
        return f

    # -- model
    def log10_shift(self, temperature_c: ArrayLike) -> ArrayLike:
        """log10 a_T [-] (0 at the reference temperature)."""
        return self.shift.log10_shift(self._temperature(temperature_c))

    def log10_reduced_frequency(self, temperature_c: ArrayLike, f_hz: ArrayLike) -> ArrayLike:
        """log10 f_r = log10 f + log10 a_T [log10 Hz]."""
        t = self._temperature(temperature_c)
        f = self._frequency(f_hz)
        return _as_out(np.log10(f) + np.asarray(self.shift.log10_shift(t)))

    def modulus(self, temperature_c: ArrayLike, f_hz: ArrayLike) -> ArrayLike:
        """Dynamic modulus |E*| [Pa] at temperature [degC] and frequency [Hz]."""
        x = self.log10_reduced_frequency(temperature_c, f_hz)
        return _as_out(MPA * 10.0 ** np.asarray(self.master_curve.log10_modulus_mpa(x)))

    def phase_angle(self, temperature_c: ArrayLike, f_hz: ArrayLike) -> ArrayLike:
        """Phase angle phi [rad] (bell model)."""
        return self.damping.phase_angle(self.log10_reduced_frequency(temperature_c, f_hz))

    def loss_factor(self, temperature_c: ArrayLike, f_hz: ArrayLike) -> ArrayLike:
        """Loss factor eta = tan(phi) [-]."""
        return _as_out(np.tan(np.asarray(self.phase_angle(temperature_c, f_hz))))

    def damping_ratio(self, temperature_c: ArrayLike, f_hz: ArrayLike) -> ArrayLike:
        """Damping ratio xi = tan(phi)/2 [-] (equivalent viscous, at resonance)."""
        return _as_out(0.5 * np.asarray(self.loss_factor(temperature_c, f_hz)))

    def phase_angle_from_slope(self, temperature_c: ArrayLike, f_hz: ArrayLike) -> ArrayLike:
        """Approximate Kramers-Kronig phase angle (pi/2) d log|E*|/d log f [rad] (check only)."""
        x = self.log10_reduced_frequency(temperature_c, f_hz)
        return _as_out(0.5 * math.pi * np.asarray(self.master_curve.slope(x)))


# --------------------------------------------------------------------------- presets
# ASSUMPTIONS: the paper's Figure 4 gives no numbers. The curve, shift and damping
# parameters below were chosen so that HMA-RFI sits inside the textbook ranges for a
# dense HMA (the ranges are themselves an assumption) and DAR1.5 is softer and more damped, as
# the paper and the literature describe dry-process rubberised mixes. Volumetrics: the paper's Table 1.

HMA_RFI = AsphaltMaterial(
    name="HMA-RFI",
    density=2534.0,
    binder_pct=4.5,
    rubber_pct=0.0,
    air_voids_pct=4.4,
    master_curve=MasterCurve(delta=1.0, alpha=3.45, beta=-1.0, gamma=-0.48),
    shift=ArrheniusShift(activation_energy=200.0e3, t_ref_c=20.0),
    damping=PhaseAngleBell(phi_max=math.radians(38.0), log10_fr_peak=-2.0, width=3.2),
    notes=(
        "Volumetrics: the paper's Table 1. Master curve, shift and damping: ASSUMPTION (plausible dense "
        "HMA: |E*|(10 degC, 10 Hz) ~ 11.7 GPa, (20 degC, 10 Hz) ~ 6.5 GPa, (25 degC, 10 Hz) ~ 4.4 GPa)."
    ),
)
"""Traditional RFI sub-ballast mix (the paper's Table 1). Curve parameters: **assumption**."""

DAR1_5 = AsphaltMaterial(
    name="DAR1.5",
    density=2375.0,
    binder_pct=5.5,
    rubber_pct=1.5,
    air_voids_pct=6.6,
    master_curve=MasterCurve(delta=1.0, alpha=3.25, beta=-0.85, gamma=-0.55),
    shift=ArrheniusShift(activation_energy=200.0e3, t_ref_c=20.0),
    damping=PhaseAngleBell(phi_max=math.radians(41.0), log10_fr_peak=-1.6, width=3.0),
    notes=(
        "Volumetrics: the paper's Table 1. Master curve, shift and damping: ASSUMPTION (dry-process "
        "asphalt rubber: 33-41 % softer and 2-5 deg more phase angle than HMA-RFI at 10-25 degC, 0.1-20 Hz)."
    ),
)
"""Dry asphalt rubber, 1.5 % crumb rubber (the paper's Table 1). Curve parameters: **assumption**."""


def preset_names() -> tuple[str, ...]:
    """Names of the built-in materials."""
    return (HMA_RFI.name, DAR1_5.name)


def get_preset(name: str) -> AsphaltMaterial:
    """Built-in material by name (case-insensitive; '-', '_', '.' ignored)."""

    def key(s: str) -> str:
        return "".join(ch for ch in s.lower() if ch.isalnum())

    for mat in (HMA_RFI, DAR1_5):
        if key(mat.name) == key(name):
            return mat
    raise ValueError(f"material must be one of {', '.join(preset_names())}; got {name!r}")


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class FourPointBendingData:
    """Four-point-bending results, one entry per (temperature, frequency) test.

    temperature_c [degC], frequency_hz [Hz], modulus_mpa [MPa]; exactly one of
    phase_angle_deg [deg] or damping_ratio [-] (the other is None).
    """

    temperature_c: np.ndarray
    frequency_hz: np.ndarray
    modulus_mpa: np.ndarray
    phase_angle_deg: np.ndarray | None = None
    damping_ratio: np.ndarray | None = None
    source: str = "<data>"

    def __post_init__(self) -> None:
        arrays = {
            "temperature_c": self.temperature_c,
            "frequency_hz": self.frequency_hz,
            "modulus_mpa": self.modulus_mpa,
        }
        if (self.phase_angle_deg is None) == (self.damping_ratio is None):
            raise ValueError(f"{self.source}: give exactly one of phase_angle_deg or damping_ratio")
        if self.phase_angle_deg is not None:
            arrays["phase_angle_deg"] = self.phase_angle_deg
        else:
            arrays["damping_ratio"] = self.damping_ratio
        n = None
        for name, arr in arrays.items():
            a = np.asarray(arr, dtype=float)
            if a.ndim != 1:
                raise ValueError(f"{self.source}: {name} must be one-dimensional")
            if n is None:
                n = a.size
            elif a.size != n:
                raise ValueError(f"{self.source}: all columns must have the same length ({name})")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{self.source}: {name} contains NaN or infinite values")
            object.__setattr__(self, name, a)
        if n is None or n == 0:
            raise ValueError(f"{self.source}: no data rows")
        if np.any(self.frequency_hz <= 0.0):
            raise ValueError(f"{self.source}: frequency_hz must be > 0 Hz")
        if np.any(self.modulus_mpa <= 0.0):
            raise ValueError(f"{self.source}: modulus_mpa must be > 0 MPa")
        if self.phase_angle_deg is not None and np.any(
            (self.phase_angle_deg <= 0.0) | (self.phase_angle_deg >= 90.0)
        ):
            raise ValueError(f"{self.source}: phase_angle_deg must be in (0, 90) deg")
        if self.damping_ratio is not None and np.any(self.damping_ratio <= 0.0):
            raise ValueError(f"{self.source}: damping_ratio must be > 0")

    @property
    def damping_quantity(self) -> Literal["phase_angle_deg", "damping_ratio"]:
        """Which damping column the data carry."""
        return "phase_angle_deg" if self.phase_angle_deg is not None else "damping_ratio"

    @property
    def phase_angle_rad(self) -> np.ndarray:
        """Phase angle [rad], from the phase column or as arctan(2 xi)."""
        if self.phase_angle_deg is not None:
            return np.radians(self.phase_angle_deg)
        return np.arctan(2.0 * self.damping_ratio)

    def __len__(self) -> int:
        return int(self.modulus_mpa.size)


_REQUIRED = ("temperature_c", "frequency_hz", "modulus_mpa")
_DAMPING_COLUMNS = ("phase_angle_deg", "damping_ratio")


def read_4pb_csv(path: str | Path) -> FourPointBendingData:
    """Read four-point-bending results from CSV.

    Header (case-insensitive): temperature_c, frequency_hz, modulus_mpa and one of
    phase_angle_deg or damping_ratio. Lines starting with '#' are comments. Raises
    ValueError naming the file, the row (1-based line number) and the problem.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{p}: cannot read file ({exc})") from exc
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())]
    lines = [(i, ln) for i, ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"{p}: no header row (expected columns {', '.join(_REQUIRED)}, "
                         f"and phase_angle_deg or damping_ratio)")
    rows = list(csv.reader([ln for _, ln in lines]))
    header = [h.strip().lower() for h in rows[0]]
    header_line = lines[0][0]
    for col in _REQUIRED:
        if col not in header:
            raise ValueError(f"{p}, row {header_line}: missing column {col!r} (header: {header})")
    damping_cols = [c for c in _DAMPING_COLUMNS if c in header]
    if len(damping_cols) != 1:
        raise ValueError(
            f"{p}, row {header_line}: need exactly one damping column, phase_angle_deg or "
            f"damping_ratio (header: {header})"
        )
    cols = list(_REQUIRED) + damping_cols
    idx = {c: header.index(c) for c in cols}
    values: dict[str, list[float]] = {c: [] for c in cols}
    for (line_no, _), row in zip(lines[1:], rows[1:]):
        if len(row) < len(header):
            raise ValueError(f"{p}, row {line_no}: expected {len(header)} fields, got {len(row)}")
        for c in cols:
            raw = row[idx[c]].strip()
            try:
                v = float(raw)
            except ValueError:
                raise ValueError(f"{p}, row {line_no}: {c} is not a number ({raw!r})") from None
            if not math.isfinite(v):
                raise ValueError(f"{p}, row {line_no}: {c} is NaN or infinite ({raw!r})")
            if c in ("frequency_hz", "modulus_mpa", "damping_ratio") and v <= 0.0:
                raise ValueError(f"{p}, row {line_no}: {c} must be > 0, got {v:g}")
            if c == "phase_angle_deg" and not 0.0 < v < 90.0:
                raise ValueError(f"{p}, row {line_no}: phase_angle_deg must be in (0, 90), got {v:g}")
            values[c].append(v)
    if not values["modulus_mpa"]:
        raise ValueError(f"{p}: no data rows after the header")
    kw = {c: np.asarray(v) for c, v in values.items()}
    return FourPointBendingData(source=str(p), **kw)


# --------------------------------------------------------------------------- fitting


def _std_errors(jac: np.ndarray, resid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cov = s^2 (J^T J)^-1 with s^2 = SSR/(n-p); pseudo-inverse for rank deficiency."""
    n, p = jac.shape
    dof = max(n - p, 1)
    s2 = float(resid @ resid) / dof
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    tol = np.finfo(float).eps * max(jac.shape) * (sv[0] if sv.size else 0.0)
    keep = sv > tol
    inv_s2 = np.where(keep, 1.0 / np.where(keep, sv, 1.0) ** 2, 0.0)
    cov = (vt.T * inv_s2) @ vt * s2
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    if not np.all(keep):
        se = se.copy()
        se[np.abs(vt[~keep]).max(axis=0) > 1e-6] = np.inf
    return se, cov


@dataclass(frozen=True)
class MasterCurveFit:
    """Result of :func:`fit_master_curve`.

    Parameters are in the units of the model classes (Arrhenius E_a in J/mol, WLF C2 in K,
    phase parameters in rad / log10 Hz / decades). ``std_errors`` are linearised,
    cov = s^2 (J^T J)^-1 of the joint weighted fit; ``covariance`` is in the order of
    ``params``. rms_log10_modulus [-] and rms_damping [rad or -] are unweighted.
    """

    master_curve: MasterCurve
    shift: Shift
    damping: PhaseAngleBell
    params: dict[str, float]
    std_errors: dict[str, float]
    rms_log10_modulus: float
    rms_damping: float
    damping_quantity: str
    n_points: int
    covariance: np.ndarray

    def to_material(
        self,
        name: str,
        density: float,
        binder_pct: float,
        rubber_pct: float = 0.0,
        air_voids_pct: float = 0.0,
        t_min_c: float = T_MIN_C,
        t_max_c: float = T_MAX_C,
    ) -> AsphaltMaterial:
        """Build an :class:`AsphaltMaterial` from the fitted curves (density in kg/m^3)."""
        return AsphaltMaterial(
            name=name,
            density=density,
            binder_pct=binder_pct,
            rubber_pct=rubber_pct,
            air_voids_pct=air_voids_pct,
            master_curve=self.master_curve,
            shift=self.shift,
            damping=self.damping,
            t_min_c=t_min_c,
            t_max_c=t_max_c,
            notes=f"fitted to {self.n_points} four-point-bending points",
        )

    def summary(self) -> str:
        """Human-readable table of parameters with standard errors."""
        fmt = {
            "delta": ("log10 MPa", 1.0),
            "alpha": ("log10 MPa", 1.0),
            "beta": ("-", 1.0),
            "gamma": ("-", 1.0),
            "activation_energy": ("kJ/mol", 1e-3),
            "c1": ("-", 1.0),
            "c2": ("K", 1.0),
            "phi_max": ("deg", 180.0 / math.pi),
            "log10_fr_peak": ("log10 Hz", 1.0),
            "width": ("decades", 1.0),
        }
        lines = [f"master curve fit ({self.n_points} points, T_ref = {self.shift.t_ref_c:g} degC, "
                 f"shift: {self.shift.kind})"]
        for k, v in self.params.items():
            unit, scale = fmt[k]
            se = self.std_errors[k]
            lines.append(f"  {k:<18s} = {v * scale:12.5g} +/- {se * scale:<10.3g} [{unit}]")
        dq = "phase angle [deg]" if self.damping_quantity == "phase_angle_deg" else "damping ratio [-]"
        rms_d = self.rms_damping * (180.0 / math.pi if self.damping_quantity == "phase_angle_deg" else 1.0)
        lines.append(f"  rms residual: log10|E*| {self.rms_log10_modulus:.4f} "
                     f"(~{(10 ** self.rms_log10_modulus - 1) * 100:.1f} %), {dq} {rms_d:.4g}")
        return "\n".join(lines)


def fit_master_curve(
    data: FourPointBendingData | str | Path,
    shift: Literal["arrhenius", "wlf"] = "arrhenius",
    t_ref_c: float = 20.0,
) -> MasterCurveFit:
    """Fit master curve, shift and phase-angle bell to four-point-bending data.

    ``data``: a :class:`FourPointBendingData` or a CSV path (see :func:`read_4pb_csv`).
    Stage 1: least squares on r_E = log10 E_model - log10 E_data over (delta, alpha, beta,
    gamma, shift parameters). Stage 2, shift fixed: least squares on the damping column as
    measured (phase angle [rad], or damping ratio [-]). Stage 3: joint refit of all parameters
    with residuals weighted by 1/s from stages 1-2 (one shift for |E*| and phi: thermo-
    rheologically simple material); the standard errors come from this joint Jacobian,
    cov = s^2 (J^T J)^-1. All stages: scipy.optimize.least_squares (bounded 'trf').
    """
    from scipy.optimize import least_squares  # only the fit needs it

    if not isinstance(data, FourPointBendingData):
        data = read_4pb_csv(data)
    if shift not in ("arrhenius", "wlf"):
        raise ValueError(f"shift must be 'arrhenius' or 'wlf', got {shift!r}")
    if not math.isfinite(t_ref_c):
        raise ValueError(f"t_ref_c must be finite, got {t_ref_c!r}")
    t = data.temperature_c
    logf = np.log10(data.frequency_hz)
    y = np.log10(data.modulus_mpa)
    n = len(data)
    n_temps = np.unique(t).size
    n_shift = 1 if shift == "arrhenius" else 2
    n_mod = 4 + n_shift
    if n_temps < 2:
        raise ValueError(f"{data.source}: need tests at >= 2 temperatures to fit a shift, got {n_temps}")
    if n <= n_mod + 3:
        raise ValueError(f"{data.source}: need more than {n_mod + 3} points, got {n}")

    def make_shift(q: np.ndarray) -> Shift:
        if shift == "arrhenius":
            return ArrheniusShift(activation_energy=float(q[0]) * 1e3, t_ref_c=t_ref_c)
        return WLFShift(c1=float(q[0]), c2=float(q[1]), t_ref_c=t_ref_c)

    def xr_of(q: np.ndarray) -> np.ndarray:
        return logf + np.asarray(make_shift(q).log10_shift(t))

    def resid_mod(p: np.ndarray) -> np.ndarray:
        d, a, b, g = p[:4]
        return d + a * _logistic_neg(b + g * xr_of(p[4:n_mod])) - y

    phi_data = data.phase_angle_rad
    use_phase = data.damping_quantity == "phase_angle_deg"
    target = phi_data if use_phase else data.damping_ratio

    def resid_damp(q: np.ndarray, xr: np.ndarray) -> np.ndarray:
        phi = q[0] * np.exp(-0.5 * ((xr - q[1]) / q[2]) ** 2)
        return (phi if use_phase else 0.5 * np.tan(phi)) - target

    opts = dict(x_scale="jac", method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=20000)

    # stage 1 -- initial guess: asphalt-like asymptotes, then beta/gamma by linearisation
    dt_min = float(np.min(t) - t_ref_c)
    ymin, ymax = float(y.min()), float(y.max())
    d0 = min(1.0, ymin - 0.5)
    a0 = max(4.45 - d0, ymax - d0 + 0.3)
    q0 = np.array([200.0]) if shift == "arrhenius" else np.array([15.0, 130.0])
    if shift == "wlf" and q0[1] + dt_min <= 5.0:
        q0[1] = 55.0 - dt_min
    z = np.log(np.clip(a0 / (y - d0) - 1.0, 1e-6, None))
    g0, b0 = np.polyfit(xr_of(q0), z, 1)
    if not g0 < -0.05:
        g0, b0 = -0.5, -1.0
    lo_m = [-3.0, 0.05, -20.0, -5.0]
    hi_m = [4.0, 8.0, 20.0, -1e-3]
    if shift == "arrhenius":
        lo_m += [5.0]  # kJ/mol
        hi_m += [1000.0]
    else:
        lo_m += [1e-3, max(1e-3, -dt_min + 1.0)]
        hi_m += [200.0, 2000.0]
    p0 = np.clip(np.concatenate([[d0, a0, b0, g0], q0]), np.array(lo_m) + 1e-9, np.array(hi_m) - 1e-9)
    sol_m = least_squares(resid_mod, p0, bounds=(lo_m, hi_m), **opts)

    # stage 2 -- initial guess: ln(phi) quadratic in x is exact for a Gaussian bell
    xr1 = xr_of(sol_m.x[4:])
    c2_, c1_, c0_ = np.polyfit(xr1, np.log(phi_data), 2)
    if c2_ < -1e-6:
        w0 = math.sqrt(-1.0 / (2.0 * c2_))
        xp0 = -c1_ / (2.0 * c2_)
        ph0 = math.exp(c0_ - c1_ ** 2 / (4.0 * c2_))
    else:
        w0, xp0, ph0 = 3.0, float(xr1.min()) - 2.0, float(phi_data.max()) * 1.2
    lo_d = [1e-3, -30.0, 0.05]
    hi_d = [0.5 * math.pi - 1e-3, 30.0, 30.0]
    q0d = np.clip([ph0, xp0, w0], np.array(lo_d) + 1e-9, np.array(hi_d) - 1e-9)
    sol_d = least_squares(lambda q: resid_damp(q, xr1), q0d, bounds=(lo_d, hi_d), **opts)

    # stage 3 -- joint weighted refit (common shift)
    s_m = max(math.sqrt(float(sol_m.fun @ sol_m.fun) / max(n - n_mod, 1)), 1e-12)
    s_d = max(math.sqrt(float(sol_d.fun @ sol_d.fun) / max(n - 3, 1)), 1e-12)

    def resid_joint(p: np.ndarray) -> np.ndarray:
        return np.concatenate([resid_mod(p[:n_mod]) / s_m, resid_damp(p[n_mod:], xr_of(p[4:n_mod])) / s_d])

    pj0 = np.clip(np.concatenate([sol_m.x, sol_d.x]), np.array(lo_m + lo_d) + 1e-12,
                  np.array(hi_m + hi_d) - 1e-12)
    sol = least_squares(resid_joint, pj0, bounds=(lo_m + lo_d, hi_m + hi_d), **opts)
    se, cov = _std_errors(sol.jac, sol.fun)

    names = ["delta", "alpha", "beta", "gamma"]
    names += ["activation_energy"] if shift == "arrhenius" else ["c1", "c2"]
    names += ["phi_max", "log10_fr_peak", "width"]
    scale = np.ones(len(names))
    if shift == "arrhenius":
        scale[4] = 1e3  # kJ/mol -> J/mol
    vals = sol.x * scale
    se = se * scale
    cov = cov * np.outer(scale, scale)
    r_m = resid_mod(sol.x[:n_mod])
    r_d = resid_damp(sol.x[n_mod:], xr_of(sol.x[4:n_mod]))
    return MasterCurveFit(
        master_curve=MasterCurve(*map(float, sol.x[:4])),
        shift=make_shift(sol.x[4:n_mod]),
        damping=PhaseAngleBell(*map(float, sol.x[n_mod:])),
        params={k: float(v) for k, v in zip(names, vals)},
        std_errors={k: float(v) for k, v in zip(names, se)},
        rms_log10_modulus=float(np.sqrt(np.mean(r_m ** 2))),
        rms_damping=float(np.sqrt(np.mean(r_d ** 2))),
        damping_quantity=data.damping_quantity,
        n_points=n,
        covariance=cov,
    )


def plot_fit(result: MasterCurveFit, data: FourPointBendingData, path: str | Path) -> Path:
    """Save a PNG: measured points vs fitted isotherms (modulus, damping) and the master curve."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(13.5, 4.2), layout="constrained")
    FigureCanvasAgg(fig)  # Agg canvas on this figure only; no global backend switch, no pyplot
    ax_e, ax_d, ax_m = fig.subplots(1, 3)
    temps = np.unique(data.temperature_c)
    fgrid = np.logspace(np.log10(data.frequency_hz.min()) - 0.3, np.log10(data.frequency_hz.max()) + 0.3, 120)
    use_phase = result.damping_quantity == "phase_angle_deg"
    cmap = matplotlib.colormaps["viridis"]
    for i, temp in enumerate(temps):
        col = cmap(i / max(len(temps) - 1, 1))
        sel = data.temperature_c == temp
        xg = np.log10(fgrid) + result.shift.log10_shift(temp)
        e_fit = 10.0 ** np.asarray(result.master_curve.log10_modulus_mpa(xg))
        phi_fit = np.asarray(result.damping.phase_angle(xg))
        ax_e.loglog(data.frequency_hz[sel], data.modulus_mpa[sel], "o", color=col, label=f"{temp:g} °C")
        ax_e.loglog(fgrid, e_fit, "-", color=col)
        if use_phase:
            ax_d.semilogx(data.frequency_hz[sel], data.phase_angle_deg[sel], "o", color=col)
            ax_d.semilogx(fgrid, np.degrees(phi_fit), "-", color=col)
        else:
            ax_d.semilogx(data.frequency_hz[sel], data.damping_ratio[sel], "o", color=col)
            ax_d.semilogx(fgrid, 0.5 * np.tan(phi_fit), "-", color=col)
        xr = np.log10(data.frequency_hz[sel]) + result.shift.log10_shift(temp)
        ax_m.semilogy(xr, data.modulus_mpa[sel], "o", color=col)
    t_all = data.temperature_c
    xr_all = np.log10(data.frequency_hz) + np.asarray(result.shift.log10_shift(t_all))
    xm = np.linspace(xr_all.min() - 2.0, xr_all.max() + 2.0, 200)
    ax_m.semilogy(xm, 10.0 ** np.asarray(result.master_curve.log10_modulus_mpa(xm)), "k-", label="master curve")
    ax_e.set(xlabel="frequency [Hz]", ylabel="|E*| [MPa]", title="dynamic modulus: data (o) vs fit (—)")
    ax_d.set(xlabel="frequency [Hz]", ylabel="phase angle [deg]" if use_phase else "damping ratio [-]",
             title="damping: data (o) vs fit (—)")
    ax_m.set(xlabel=f"log10 reduced frequency [log10 Hz], T_ref = {result.shift.t_ref_c:g} °C",
             ylabel="|E*| [MPa]", title=f"master curve ({result.shift.kind} shift)")
    ax_e.legend(fontsize="small")
    ax_m.legend(fontsize="small")
    for ax in (ax_e, ax_d, ax_m):
        ax.grid(True, which="both", alpha=0.3)
    fig.savefig(out, dpi=110)
    return out

