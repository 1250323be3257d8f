"""The table a law is found in: each component's phasor in every run, with its
standard error, beside each run's operating variables.

Every run is decomposed on one set of kinematic lines (the lines the gap
diagnosis uses: the cause signatures plus every library line any run holds,
:func:`orbitsr.diagnose.decompose.terms_for`), so a component weak in one run
reads near zero there rather than missing, and every phasor has a standard
error that holds under coloured residuals (HAC). Runs share the contract's
phase origin (the carrier angle is 0 at the first sample), so the phasors of
different runs are comparable and a law can be sought for the complex phasor
as well as for the amplitude.
"""

from __future__ import annotations

import difflib
import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from orbitsr.diagnose.decompose import Decomposition, decompose, line_key, terms_for
from orbitsr.exceptions import LawError
from orbitsr.kinematics import Kinematics
from orbitsr.run import Run, require_carrier_frame, require_same_stage

__all__ = ["VARIABLES", "ComponentData", "LawTable", "law_table"]

# Operating variables a run can give, and where each comes from.
VARIABLES = {
    "non_torque_load_kN": "the root attribute non_torque_load_kN",
    "torque_kNm": "the mean of /loads/torque, kN·m",
    "speed_rpm": "the mean main-shaft speed, rpm",
    "bending_1p_kNm": "the mean space-fixed main-shaft moment (/loads/bending_*), kN·m",
}
MIN_RUNS = 3
MIN_WINDOW_SAMPLES = 100
PRESENT_Z = 5.0  # a component is tabulated where it stands this many SE clear in some run
PRESENT_M = 5e-8
# the smaller whirl of a line gets a law of its own when it stands clear of the noise
# and its amplitude is not one constant over the runs: χ² of the constant this improbable
OTHER_WHIRL_P = 1e-3
VARYING = 1e-9  # relative spread below which a variable is constant (round-off)
VARY_Z = 5.0  # a variable varies when runs differ by this many SEs of their means …
BATCHES = 16  # … (SE of a run's mean from this many batch means, robust to colour)
# … and by more than the variable's own scatter within a run (a run's torque noise)
FOLLOWS = 0.98  # |correlation| above which a variable adds nothing to one chosen before
MAX_MAGNITUDE = 1e6  # |variable| in kN, kN·m or rpm beyond which no gearbox runs
SE_FLOOR_M = 1e-12  # a phasor SE below a picometre is no probe's (a run without noise)


@dataclass(frozen=True)
class ComponentData:
    """One component across the runs.

    Attributes
    ----------
    component : str
        The line (``main_shaft_2p``) for its larger whirl on average; the line and
        the whirl (``main_shaft_2p_backward``) for the smaller one, tabulated
        where it stands clear of the noise and varies over the runs.
    frequency_hz : float
        At the first run's speed.
    order : float
        Carrier orders.
    whirl : str
        ``forward`` or ``backward``: the whirl whose law is sought.
    phasor : complex ndarray (R,)
        That whirl's phasor in each run, m.
    var : ndarray (R,)
        Its per-axis variance, m².
    other_amplitude_m : ndarray (R,)
        The other whirl's amplitude.
    line : str
        The line, whichever whirl (``main_shaft_2p``).
    """

    component: str
    frequency_hz: float
    order: float
    whirl: str
    phasor: np.ndarray
    var: np.ndarray
    other_amplitude_m: np.ndarray
    line: str

    @property
    def amplitude_m(self) -> np.ndarray:
        return np.abs(self.phasor)

    @property
    def amplitude_se_m(self) -> np.ndarray:
        # |P| of a phasor with per-axis variance v has variance v to first order
        return np.sqrt(self.var)


@dataclass(frozen=True)
class LawTable:
    """Components and operating variables of a set of runs."""

    runs: list[str]
    variables: dict[str, np.ndarray]
    components: list[ComponentData]
    notes: list[str]

    @property
    def n_runs(self) -> int:
        return len(self.runs)

    def matrix(self) -> np.ndarray:
        """(R, V) values of the variables, in ``variables`` order."""
        return np.column_stack([self.variables[v] for v in self.variables])

    def component(self, name: str) -> ComponentData:
        return self.of_line(name)[0]

    def of_line(self, name: str) -> list[ComponentData]:
        """The components ``name`` stands for: one (``main_shaft_2p_backward``) or a
        line's every tabulated whirl, the larger first (``main_shaft_2p``)."""
        exact = [c for c in self.components if c.component == name]
        if exact:
            return exact + [c for c in self.components if c.line == name and c.component != name]
        names = [c.component for c in self.components]
        near = difflib.get_close_matches(name, names, n=1)
        hint = f" Did you mean {near[0]!r}?" if near else ""
        raise LawError(f"no component {name!r} in the table (it holds {', '.join(names)}).{hint}")


def _whirl_varies(amp: np.ndarray, var: np.ndarray) -> bool:
    """Whether amplitudes with per-run variances ``var`` are not one constant (χ² test)."""
    from scipy import stats

    w = 1.0 / var
    mean = float(np.sum(w * amp) / np.sum(w))
    chi2 = float(np.sum(w * (amp - mean) ** 2))
    return bool(stats.chi2.sf(chi2, amp.size - 1) < OTHER_WHIRL_P)


def _operating(decomposition: Decomposition) -> dict[str, float | None]:
    op = decomposition.op
    return {
        "non_torque_load_kN": op.non_torque_load_kN,
        "torque_kNm": op.torque_kNm,
        "speed_rpm": op.speed_rpm,
        "bending_1p_kNm": op.bending_1p_kNm,
    }


def _scatter(run: Run, name: str) -> tuple[float, float]:
    """(std, SE of the mean) of a variable within ``run``: 0 for an attribute or a
    constant channel. The SE is from batch means (it holds under coloured noise
    slower than a sample, not slower than a batch: the std covers that)."""
    series: np.ndarray | None = None
    if name == "torque_kNm" and "/loads/torque" in run:
        series = np.asarray(run["/loads/torque"], float) / 1e3
    elif name == "speed_rpm" and "/speed/main_shaft" in run:
        series = np.asarray(run["/speed/main_shaft"], float) * 60 / (2 * math.pi)
    elif name == "bending_1p_kNm" and "/loads/bending_y" in run and "/loads/bending_z" in run:
        angle = Kinematics.from_run(run).carrier_angle
        m = run["/loads/bending_z"] + 1j * run["/loads/bending_y"]
        if run.bending_frame == "fixed":
            m = m * np.exp(-1j * angle)
        series = m * np.exp(1j * angle) / 1e3  # space-fixed: a constant when steady
    if series is None or series.ndim == 0:
        return 0.0, 0.0
    series = series[np.isfinite(series)]
    if series.size < 2 * BATCHES:
        return 0.0, 0.0
    std = float(np.sqrt(np.mean(np.abs(series - series.mean()) ** 2)))
    means = np.array([b.mean() for b in np.array_split(series, BATCHES)])
    se = float(np.sqrt(np.mean(np.abs(means - means.mean()) ** 2) * BATCHES / (BATCHES - 1)))
    return std, se / math.sqrt(BATCHES)


def _varies(arr: np.ndarray, scatter: list[tuple[float, float]]) -> tuple[bool, str]:
    """Whether the runs' values differ by more than their own uncertainty: by
    :data:`VARY_Z` SEs of the means, and by more than the typical within-run
    scatter; the reason, when they do not."""
    spread = float(np.ptp(arr))
    if spread <= VARYING * max(float(np.max(np.abs(arr))), 1e-12):
        return False, f"is {arr[0]:.4g} in every run"
    se = max(s for _, s in scatter) if scatter else 0.0
    std = float(np.median([d for d, _ in scatter])) if scatter else 0.0
    if spread <= VARY_Z * math.sqrt(2) * se:
        return False, (
            f"spans {spread:.3g} across the runs, within {VARY_Z:g} SEs of their means "
            f"(SE {se:.3g})"
        )
    if spread <= std:
        return False, (
            f"spans {spread:.3g} across the runs, less than its scatter within a run "
            f"(std {std:.3g})"
        )
    return True, ""


def _check_magnitude(name: str, column: Sequence[float | None], runs: Sequence[str]) -> None:
    """Refuse a value no gearbox runs at (a unit slip, a corrupt attribute): the law
    search evaluates squares and exponentials of the variables in their own units."""
    for run, v in zip(runs, column, strict=True):
        if v is not None and math.isfinite(v) and abs(v) > MAX_MAGNITUDE:
            raise LawError(
                f"{run}: {name} ({VARIABLES[name]}) is {v:.4g}; expected a magnitude of at "
                f"most {MAX_MAGNITUDE:.0e} (kN, kN·m or rpm): check the run's units, or leave "
                "it out of --vars"
            )


def _choose_variables(
    values: dict[str, list[float | None]],
    wanted: Sequence[str] | None,
    notes: list[str],
    runs: Sequence[str],
    scatter: dict[str, list[tuple[float, float]]] | None = None,
) -> dict[str, np.ndarray]:
    scatter = scatter or {}
    if wanted is not None:
        if not wanted:
            raise LawError(
                "--vars names no operating variable: expected one or more of "
                f"{', '.join(VARIABLES)}, comma-separated; leave --vars out to use every one "
                "that varies"
            )
        chosen: dict[str, np.ndarray] = {}
        for name in wanted:
            if name not in VARIABLES:
                near = difflib.get_close_matches(name, list(VARIABLES), n=1)
                hint = f" Did you mean {near[0]!r}?" if near else ""
                raise LawError(
                    f"unknown operating variable {name!r}: expected one of "
                    f"{', '.join(VARIABLES)}.{hint}"
                )
            if name in chosen:
                continue
            column = values[name]
            missing = [i for i, v in enumerate(column) if v is None or not math.isfinite(v)]
            if missing:
                raise LawError(
                    f"variable {name!r} ({VARIABLES[name]}) is missing in {len(missing)} of "
                    f"{len(column)} runs (first: {runs[missing[0]]}): give it in every run "
                    "or leave it out of --vars"
                )
            _check_magnitude(name, column, runs)
            arr = np.array(column, float)
            if np.ptp(arr) <= VARYING * max(float(np.max(np.abs(arr))), 1e-12):
                raise LawError(
                    f"variable {name!r} ({VARIABLES[name]}) is {arr[0]:.4g} in every run: "
                    "a law cannot depend on it; give runs at different values of it, or "
                    "leave it out of --vars"
                )
            ok, why = _varies(arr, scatter.get(name, []))
            if not ok:
                raise LawError(
                    f"variable {name!r} ({VARIABLES[name]}) is {np.median(arr):.4g} in every "
                    f"run, within its own scatter (it {why}): a law in it would fit noise; "
                    "give runs at different values of it, or leave it out of --vars"
                )
            chosen[name] = arr
        return chosen
    chosen = {}
    partial: list[str] = []
    for name, column in values.items():
        given = [v is not None and math.isfinite(v) for v in column]
        if not all(given):
            if any(given):
                partial.append(f"{name}: {sum(given)} of {len(column)} runs")
            continue
        _check_magnitude(name, column, runs)
        arr = np.array(column, float)
        ok, why = _varies(arr, scatter.get(name, []))
        if not ok:
            notes.append(f"{name} {why}: not a variable of the laws")
            continue
        # a variable that follows one already chosen (the rotor moment follows the
        # non-torque load) adds a dimension to search but nothing a law could tell apart
        follows = [
            (other, r)
            for other, x in chosen.items()
            if abs(r := float(np.corrcoef(x, arr)[0, 1])) > FOLLOWS
        ]
        if follows:
            other, r = follows[0]
            notes.append(
                f"{name} follows {other} across the runs (r = {r:.4f}): left out; name it in "
                "--vars to use it instead"
            )
            continue
        chosen[name] = arr
    notes.extend(f"{p} give it, not every run: left out of the laws" for p in partial)
    if not chosen:
        also = f"; given in only some runs: {', '.join(partial)}" if partial else ""
        raise LawError(
            "no operating variable varies across the runs beyond its own scatter (load, "
            f"torque, speed and moment are the same in all{also}: {'; '.join(notes)}): the "
            "runs share one operating point; laws need runs at different operating points, "
            "each giving the variable"
        )
    return chosen


def windows(run: Run, window_s: float) -> list[tuple[Run, float]]:
    """``run`` cut into windows of ``window_s`` (the last, if shorter than half a
    window, joins the one before), each with the carrier angle at its start.

    A window's kinematic angles restart at 0, so a shaft-fixed phasor of order
    q reads P·e^{±iqθ₀} there; :func:`law_table` turns it back by θ₀.
    """
    n = run.n_samples
    size = max(1, round(window_s * run.sample_rate_hz))
    if size >= n:
        return [(run, 0.0)]
    starts = list(range(0, n, size))
    if n - starts[-1] < size / 2 and len(starts) > 1:
        starts.pop()
    angle = Kinematics.from_run(run).carrier_angle
    out = []
    for i, a in enumerate(starts):
        b = starts[i + 1] if i + 1 < len(starts) else n
        data = {k: (v if v.ndim == 0 else v[a:b]) for k, v in run.data.items()}
        t0, t1 = a / run.sample_rate_hz, b / run.sample_rate_hz
        out.append(
            (run.with_data(data=data, name=f"{run.name} [{t0:g}-{t1:g} s]"), float(angle[a]))
        )
    return out


def _refuse_repeats(runs: Sequence[Run]) -> None:
    """One run given twice would count one operating point twice (and make its
    scatter look like agreement); a constant /sun channel has no orbit, and its
    zero standard error would pin every law to it."""
    keys: list[str] = []
    for run in runs:
        digest = hashlib.blake2b(digest_size=16)
        for key in ("/sun/y", "/sun/z"):
            channel = run.data.get(key)
            if channel is None:
                continue
            digest.update(np.ascontiguousarray(channel).tobytes())
            valid = np.asarray(channel, float)
            valid = valid[np.isfinite(valid)]
            if valid.size and np.all(valid == valid[0]):
                raise LawError(
                    f"{run.name}: {key} is {valid[0]:g} m at every sample; expected a measured "
                    "orbit (a probe that moves, with noise): check the channel (orbitsr "
                    "inspect) or leave the run out"
                )
        keys.append(digest.hexdigest())
    if len(runs) > 1 and len(set(keys)) == 1:
        raise LawError(
            f"no operating variable varies across the runs: {runs[0].name} is given "
            f"{len(runs)} times (or copies of it); laws need runs at different operating "
            "points: give each run once, three or more"
        )
    seen: dict[str, str] = {}
    for run, key in zip(runs, keys, strict=True):
        if key in seen:
            what = (
                f"{run.name} is given twice"
                if run.name == seen[key]
                else f"{run.name} holds the same /sun samples as {seen[key]} (a copy of it?)"
            )
            raise LawError(
                f"{what}; expected each run once, one operating point each: leave the repeat out"
            )
        seen[key] = run.name


def law_table(
    runs: Sequence[Run], variables: Sequence[str] | None = None, window_s: float | None = None
) -> LawTable:
    """Decompose every run (or window) on shared lines and tabulate the components.

    Parameters
    ----------
    runs : sequence of Run
        Of one gearbox, sampled alike: at least three runs, or windows.
    variables : sequence of str, optional
        Operating variables to use (keys of :data:`VARIABLES`); default: each
        that every run gives and that varies across them.
    window_s : float, optional
        Cut every run into windows of this many seconds, each a row of the
        table with its own operating point (mean torque and speed over the
        window): laws within one long run whose load varies.
    """
    runs = list(runs)
    for run in runs:
        require_carrier_frame(run, LawError, "laws")
    _refuse_repeats(runs)
    origins = [0.0] * len(runs)
    if window_s is not None:
        if not (math.isfinite(window_s) and window_s > 0):
            raise LawError(f"window_s must be a positive number of seconds, got {window_s}")
        for r in runs:
            if window_s * r.sample_rate_hz < MIN_WINDOW_SAMPLES:
                raise LawError(
                    f"--window {window_s:g} s holds {window_s * r.sample_rate_hz:.3g} samples "
                    f"of {r.name} ({r.sample_rate_hz:g} Hz); each window needs at least "
                    f"{MIN_WINDOW_SAMPLES}: give --window "
                    f"{MIN_WINDOW_SAMPLES / r.sample_rate_hz:g} or more"
                )
        cut = [w for r in runs for w in windows(r, window_s)]
        runs, origins = [w[0] for w in cut], [w[1] for w in cut]
    if len(runs) < MIN_RUNS:
        raise LawError(
            f"laws need at least {MIN_RUNS} runs at different operating points; got "
            f"{len(runs)}{' windows' if window_s else ''}: give more run files "
            "(or a shorter --window)"
        )
    first = runs[0]
    for run in runs[1:]:
        # runs sampled differently are decomposed each on its own: only the stage must match
        require_same_stage(
            first, run, LawError, "the first run", "laws need one gearbox", sample_rate=False
        )
    notes: list[str] = []
    terms = terms_for(runs)
    decs = [decompose(r, terms) for r in runs]
    raw: dict[str, list[float | None]] = {v: [] for v in VARIABLES}
    for dec in decs:
        for k, v in _operating(dec).items():
            raw[k].append(v)
    scatter = {v: [_scatter(r, v) for r in runs] for v in VARIABLES}
    chosen = _choose_variables(raw, variables, notes, [r.name for r in runs], scatter)
    kin = Kinematics.from_run(first)
    # back to each run's own phase origin: a window starting at carrier angle θ₀
    # holds a shaft-fixed phasor of order q as P·e^{±iqθ₀}
    q = np.array([term.order for term in terms])[None, :, None]
    d = np.array([1.0, -1.0])[None, None, :]
    turn = np.exp(-1j * d * q * np.array(origins)[:, None, None])
    phasors = np.stack([dec.phasor for dec in decs]) * turn  # (R, K, 2)
    var = np.stack([d.var for d in decs])
    for i, run in enumerate(runs):
        if not (np.isfinite(phasors[i]).all() and np.isfinite(var[i]).all()):
            raise LawError(
                f"{run.name}: its decomposition gives phasors or standard errors that are not "
                "finite numbers; expected a run whose /sun/y and /sun/z hold a measured orbit: "
                "check those channels (orbitsr inspect) or leave the run out"
            )
    # a run without noise (all zeros, a noiseless simulation) has SE 0: weight it as a
    # picometre's SE, not infinitely
    var = np.maximum(var, SE_FLOOR_M**2)
    comps = []
    for j, term in enumerate(terms):
        amp = np.abs(phasors[:, j, :])
        z = amp / np.sqrt(var[:, j, :])
        if not ((z >= PRESENT_Z) & (amp >= PRESENT_M)).any():
            continue
        dom = int(np.argmax(amp.mean(axis=0)))
        key = line_key(term)
        whirls = [dom]
        other = 1 - dom
        if ((z[:, other] >= PRESENT_Z) & (amp[:, other] >= PRESENT_M)).any() and _whirl_varies(
            amp[:, other], var[:, j, other]
        ):
            whirls.append(other)
        for w in whirls:
            comps.append(
                ComponentData(
                    component=key if w == dom else f"{key}_{('forward', 'backward')[w]}",
                    frequency_hz=float(term.frequency_hz(kin)),
                    order=float(term.order),
                    whirl=("forward", "backward")[w],
                    phasor=phasors[:, j, w].copy(),
                    var=var[:, j, w].copy(),
                    other_amplitude_m=amp[:, 1 - w].copy(),
                    line=key,
                )
            )
    if not comps:
        notes.append("no component stands clear of the noise in any run")
    return LawTable([r.name for r in runs], chosen, comps, notes)
