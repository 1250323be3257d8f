"""Measured and simulated runs decomposed into the same lines, with honest uncertainty.

Every run of a diagnosis is fitted on one set of kinematic terms (the lines
any run's discovery finds, plus the signature lines of every candidate cause),
so a line absent from one run reads near zero there rather than missing. Each
line has a forward and a backward whirl phasor and, from the run's own
residual, a standard error that holds under coloured residuals
(:func:`orbitsr.search.linear.hac_covariance`). The main-shaft moments
(``/loads/bending_*``) are decomposed on the same terms, in the rotating shaft
frame, for the causes that act through them; the planet load share is
summarised with batch-means standard errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from orbitsr.discovery import orbit_data
from orbitsr.exceptions import GapError
from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term, display_name
from orbitsr.library.kinematic import KinematicLibrary, make_term
from orbitsr.loadshare import load_share
from orbitsr.run import Run, require_carrier_frame, require_same_stage
from orbitsr.search.linear import Data, fit, hac_covariance

__all__ = [
    "SIGNATURE_LINES",
    "Decomposition",
    "OperatingPoint",
    "Pair",
    "check_pair",
    "decompose_pair",
    "line_key",
    "operating_point",
    "overlap",
    "split_in_time",
    "terms_for",
]

SPEED_TOLERANCE = 0.01
BLOCKS = 32
# Lines every diagnosis fits whether or not discovery reports them: the
# signatures of the candidate causes (source, harmonic).
SIGNATURE_LINES = (
    ("carrier", 1),
    ("carrier", 2),
    ("carrier", 3),
    ("carrier", 4),
    ("carrier", 5),
    ("carrier", 6),
    ("carrier", 8),
    ("planet_rel_carrier", 1),
    ("sun", 2),
    ("mesh", 1),
)
RESOLUTION_CYCLES = 1.5


@dataclass(frozen=True)
class OperatingPoint:
    """Where a run was taken: speed, torque, non-torque load, rotor moment."""

    speed_rpm: float
    non_torque_load_kN: float | None
    torque_kNm: float | None
    bending_1p_kNm: float | None

    def to_dict(self) -> dict[str, float | None]:
        return {
            "speed_rpm": self.speed_rpm,
            "non_torque_load_kN": self.non_torque_load_kN,
            "torque_kNm": self.torque_kNm,
            "bending_1p_kNm": self.bending_1p_kNm,
        }


def line_key(term: Term) -> str:
    """A unique, readable label: the component, or for sidebands the side and order
    (``mesh_sideband_plus_1p``, ``sun_2p_sideband_minus_1p``), as discovery names them."""
    return display_name(term)


def _bending(run: Run, kin: Kinematics) -> np.ndarray | None:
    """Main-shaft moment in the rotating shaft frame (complex z + i y), N·m, or None."""
    if "/loads/bending_y" not in run or "/loads/bending_z" not in run:
        return None
    m = run["/loads/bending_z"] + 1j * run["/loads/bending_y"]
    if run.bending_frame == "fixed":
        # a housing-fixed moment seen from the turning shaft turns backwards
        m = m * np.exp(-1j * kin.carrier_angle)
    return m


def operating_point(run: Run, kin: Kinematics | None = None) -> OperatingPoint:
    """The run's operating point from its speed, ``/loads`` and root attributes."""
    kin = Kinematics.from_run(run) if kin is None else kin
    torque = None
    if "/loads/torque" in run and np.isfinite(run["/loads/torque"]).any():
        torque = float(np.nanmean(run["/loads/torque"])) / 1e3
    moment = _bending(run, kin)
    bending = None
    if moment is not None:
        ok = np.isfinite(moment)
        if ok.sum() > 16:
            demod = moment[ok] * np.exp(1j * kin.carrier_angle[ok])
            bending = float(abs(demod.mean())) / 1e3  # backward 1p: a space-fixed moment
    return OperatingPoint(kin.carrier_rpm, run.non_torque_load_kN, torque, bending)


def check_pair(measured: Run, simulated: Run) -> None:
    """Refuse runs of different gearboxes, sample rates or speeds (beyond 1 %), and
    housing-fixed probes."""
    for run in (measured, simulated):
        require_carrier_frame(run, GapError, "the gap diagnosis")
    require_same_stage(
        measured, simulated, GapError, "the measurement", "simulate the measured gearbox"
    )
    rm = Kinematics.from_run(measured).carrier_rpm
    rs = Kinematics.from_run(simulated).carrier_rpm
    if abs(rs - rm) > SPEED_TOLERANCE * abs(rm):
        raise GapError(
            f"{simulated.name} runs at {rs:.4g} rpm, {measured.name} at {rm:.4g} rpm: "
            f"a gap diagnosis needs the same operating point (within {SPEED_TOLERANCE:.0%})"
        )


def _truncate(run: Run, n: int) -> Run:
    data = {p: (a if a.ndim == 0 else a[:n]) for p, a in run.data.items()}
    return run.with_data(data=data)


def overlap(measured: Run, simulated: Run, notes: list[str]) -> tuple[Run, Run]:
    """Both runs cut to their common length (saying so)."""
    n = min(measured.n_samples, simulated.n_samples)
    if measured.n_samples != simulated.n_samples:
        notes.append(
            f"{measured.name} and {simulated.name} differ in length ({measured.n_samples} and "
            f"{simulated.n_samples} samples): the first {n} of each are compared"
        )
    return _truncate(measured, n), _truncate(simulated, n)


def split_in_time(run: Run, fraction: float = 0.6) -> tuple[Run, Run, float]:
    """The first ``fraction`` of a run, the rest (re-timed from 0), and the carrier
    angle at the split (the rest's phase origin)."""
    k = int(run.n_samples * fraction)
    origin = float(Kinematics.from_run(run).carrier_angle[k])
    first = {p: (a if a.ndim == 0 else a[:k]) for p, a in run.data.items()}
    rest = {p: (a if a.ndim == 0 else a[k:]) for p, a in run.data.items()}
    name = run.name
    return (
        run.with_data(data=first, name=f"{name} [first {fraction:.0%}]"),
        run.with_data(data=rest, name=f"{name} [last {1 - fraction:.0%}]"),
        origin,
    )


def terms_for(runs: list[Run]) -> list[Term]:
    """Kinematic terms for every run: the signatures, plus library lines any run holds.

    One least-squares pass of the kinematic library per run screens it (a line
    is held where it stands 5 standard errors and 0.05 µm clear of zero). A
    term is kept if it is below every run's Nyquist frequency and resolvable
    from the terms kept before it (1.5 beats of their difference in the
    shortest run).
    """
    kins = [Kinematics.from_run(r) for r in runs]
    duration = min(r.duration_s for r in runs)
    fc = min(abs(k.carrier_hz) for k in kins)

    def usable(terms: list[Term]) -> list[Term]:
        kept: list[Term] = []
        for term in terms:
            if any(term.order * abs(k.carrier_hz) >= k.sample_rate_hz / 2 for k in kins):
                continue
            if term.order * fc * duration < RESOLUTION_CYCLES:
                continue
            if any(abs(term.order - u.order) * fc * duration < RESOLUTION_CYCLES for u in kept):
                continue
            kept.append(term)
        return kept

    signature = usable([make_term(kins[0], s, h) for s, h in SIGNATURE_LINES])
    library = usable([*signature, *KinematicLibrary().terms(kins[0])])
    held = set()
    for run, kin in zip(runs, kins, strict=True):
        ph, var, _ = _fit(orbit_data(run, kin), library)
        se = np.sqrt(var)
        hit = ((np.abs(ph) > 5 * se) & (np.abs(ph) > 5e-8)).any(axis=1)
        held |= {j for j in np.flatnonzero(hit)}
    extra = [t for j, t in enumerate(library) if j in held and t not in signature]
    return sorted([*signature, *extra], key=lambda t: t.order)


@dataclass
class Decomposition:
    """One run on the shared terms.

    Attributes
    ----------
    phasor : complex array (K, 2)
        Forward ([:, 0]) and backward ([:, 1]) phasor of every line, m, at the
        run's phase origin.
    var : array (K, 2)
        Per-axis variance of each phasor (HAC), m².
    moment, moment_var : arrays (K, 2) or None
        The same for the main-shaft moment (rotating frame), N·m.
    load : dict of str to (complex value, per-axis variance)
        Load-share quantities: ``kgamma:<planet>``, ``kgamma:<planet>:<row>``,
        ``cycle:<planet>`` (1p cycle of the planet's Kγ), ``row_ratio``.
    noise_m : float
        Broadband residual σ per channel, m.
    """

    name: str
    op: OperatingPoint
    phasor: np.ndarray
    var: np.ndarray
    moment: np.ndarray | None
    moment_var: np.ndarray | None
    load: dict[str, tuple[complex, float]]
    noise_m: float
    n_samples: int


def _fit(data: Data, terms: list[Term]) -> tuple[np.ndarray, np.ndarray, float]:
    model = fit(data, terms)
    cov, pseudo = hac_covariance(data, model, BLOCKS)
    k = len(terms)
    ph = np.array([model.phasor(j) for j in range(k)], complex).reshape(k, 2)
    var = np.real(np.diag(cov))[1:].reshape(k, 2) / 2
    del pseudo  # the per-axis average is what the χ² and z-scores use
    dof = max(data.n - model.coef.size, 1)
    return ph, var, math.sqrt(model.rss / dof / 2)


def _batch(x: np.ndarray) -> tuple[complex, float]:
    """Mean of a series and the per-axis variance of that mean (batch means)."""
    x = x[np.isfinite(x)]
    if x.size < 2 * BLOCKS:
        return complex(np.mean(x)) if x.size else 0j, float("inf")
    means = np.array([b.mean() for b in np.array_split(x, BLOCKS)])
    return complex(x.mean()), float(np.mean(np.abs(means - means.mean()) ** 2) / (BLOCKS - 1))


def _load(run: Run, kin: Kinematics) -> dict[str, tuple[complex, float]]:
    if "/planet_bearing/tangential" not in run:
        return {}
    ls = load_share(run)
    out: dict[str, tuple[complex, float]] = {}
    rotor = np.exp(-1j * kin.carrier_angle)
    for i, p in enumerate(ls.planets):
        k = ls.planet[:, i]
        out[f"kgamma:{p}"] = _batch(k)
        c, v = _batch(2.0 * (k - np.nanmean(k)) * rotor)
        out[f"cycle:{p}"] = (c, v)
        for j, r in enumerate(ls.rows):
            out[f"kgamma:{p}:{r}"] = _batch(ls.bearing[:, i, j])
    ratio = ls.upwind_over_downwind
    if ratio is not None:
        g = run["/planet_bearing/tangential"].sum(axis=(1, 3))
        up, down = g[:, 0], g[:, 1]
        ok = np.isfinite(up) & np.isfinite(down) & (down != 0)
        _, v = _batch(up[ok] / down[ok])
        out["row_ratio"] = (complex(ratio), v)
    return out


def decompose(run: Run, terms: list[Term]) -> Decomposition:
    """``run`` on ``terms``: phasors with HAC errors, moments and load share."""
    kin = Kinematics.from_run(run)
    ph, var, noise = _fit(orbit_data(run, kin), terms)
    moment = moment_var = None
    m = _bending(run, kin)
    if m is not None:
        ok = np.isfinite(m)
        if ok.sum() > 16 * (1 + 2 * len(terms)):
            data = Data(w=m[ok], theta_c=kin.carrier_angle[ok], t=run.time[ok])
            moment, moment_var, _ = _fit(data, terms)
    return Decomposition(
        name=run.name,
        op=operating_point(run, kin),
        phasor=ph,
        var=var,
        moment=moment,
        moment_var=moment_var,
        load=_load(run, kin),
        noise_m=noise,
        n_samples=run.n_samples,
    )


@dataclass
class Pair:
    """A measured and a simulated run of one operating point, on the shared terms.

    ``origin`` is the carrier angle at the pair's first sample relative to
    the training pair's (0 for separate runs, which start at the same shaft
    position as the contract's phase origin says; the angle at the split for
    the held-out part of a run split in time): a phasor fixed to the shaft
    reads P·e^{i d q origin} in this pair (d = +1 forward, −1 backward).
    """

    label: str
    role: str  # "train" or "heldout", or "point" (a campaign's: each fits and judges in turn)
    terms: list[Term]
    keys: list[str]
    frequency_hz: np.ndarray  # (K,)
    measured: Decomposition
    simulated: Decomposition
    origin: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def orders(self) -> np.ndarray:
        return np.array([t.order for t in self.terms])

    @property
    def difference(self) -> np.ndarray:
        return self.measured.phasor - self.simulated.phasor

    @property
    def difference_var(self) -> np.ndarray:
        return self.measured.var + self.simulated.var

    @property
    def rotation(self) -> np.ndarray:
        """e^{i d q origin} per line and whirl: a shaft-fixed phasor in this pair."""
        q = self.orders[:, None]
        d = np.array([1.0, -1.0])[None, :]
        return np.exp(1j * d * q * self.origin)

    @property
    def moments(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(measured, simulated) moment phasors; a run without loads gives None."""
        return self.measured.moment, self.simulated.moment


def decompose_pair(
    measured: Run, simulated: Run, terms: list[Term], label: str, role: str, origin: float = 0.0
) -> Pair:
    """Both runs of a pair on ``terms``."""
    kin = Kinematics.from_run(measured)
    return Pair(
        label=label,
        role=role,
        terms=terms,
        keys=[line_key(t) for t in terms],
        frequency_hz=np.array([t.frequency_hz(kin) for t in terms]),
        measured=decompose(measured, terms),
        simulated=decompose(simulated, terms),
        origin=origin,
    )
