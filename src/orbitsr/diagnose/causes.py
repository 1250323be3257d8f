"""Candidate causes of a sim-to-real gap: hypotheses with few physical parameters.

A cause corrects the simulated phasors of every pair the way its physics
would. Four kinds (``docs/gap.md`` has the table):

- ``angle_offset``: the model's shaft angle or start time is offset (each line
  turned by order × Δθ, or by 2πfΔt), its signals delayed by a common phase,
  and a common gain;
- ``parameter_error``: an effect the simulation has is mis-sized: its lines
  scaled by a gain (optionally a complex one, size and angle);
- ``missing_effect``: an unmodelled effect, with its physical
  parameterisation and its scaling with the operating point (a phasor fixed
  in the carrier frame, a weight fixed in the housing, a compliance on the
  main-shaft moments, a phasor proportional to the non-torque load or torque);
- ``spurious_in_simulation``: lines the model has and the measurement lacks
  (an under-damped model's even harmonics: ``insufficient_damping``).

Every cause is linear in its parameters given the angle offset's (if any), so
a combination is one weighted least-squares problem
(:mod:`orbitsr.diagnose.search`). A cause builds, for each pair, one column
per real parameter: the change of that pair's simulated phasors (K lines × 2
whirls) and load-share quantities per unit of the parameter.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from orbitsr.diagnose.decompose import Pair

__all__ = ["KINDS", "Cause", "Column", "Context", "candidate_causes"]

KINDS = ("angle_offset", "parameter_error", "missing_effect", "spurious_in_simulation")
FWD, BWD = 0, 1


@dataclass
class Column:
    """The change per unit of one real parameter, in one pair."""

    orbit: np.ndarray  # complex (K, 2)
    load: dict[str, complex] = field(default_factory=dict)


@dataclass
class Context:
    """What the training pairs say, shared by every cause's columns.

    ``measured_present`` / ``simulated_present``: (K, 2) booleans, True where
    any training pair has the line clearly present; ``excess``: lines the
    simulation has well above the measurement (no missing effect acts there);
    ``spurious``: lines the simulation has and the measurement lacks;
    ``torque_ref_kNm``: the first training pair's torque (torque-scaled causes);
    ``load_keys``: load-share quantities every training pair holds.
    """

    measured_present: np.ndarray
    simulated_present: np.ndarray
    excess: np.ndarray
    spurious: np.ndarray
    torque_ref_kNm: float | None
    load_keys: list[str]


# A column builder gets the pair and the simulated phasors after any angle
# offset (U), and returns the columns of its real parameters.
Builder = Callable[[Pair, np.ndarray, Context], list[Column]]


@dataclass
class Cause:
    """One hypothesis (a cause in one parameterisation).

    ``scaling`` says how it carries over to another operating point
    (``constant``, ``non_torque_load``, ``torque``, ``loads``: the runs'
    measured moments, ``simulation``: in proportion to the model's lines).
    """

    effect: str
    kind: str
    variant: str
    description: str
    n_params: int
    param_names: list[str]
    components: list[str]
    scaling: str
    build: Builder
    # nonlinear parameters (angle offset): names, bounds, and U(pair, x)
    nonlinear: list[str] = field(default_factory=list)
    transform: Callable[[Pair, np.ndarray], np.ndarray] | None = None
    gain_column: bool = False
    uses_simulation: bool = False  # its columns follow the (turned) simulated lines
    free_phasor: bool = False  # a free shaft-fixed phasor per line (no fixed direction)

    @property
    def key(self) -> str:
        return f"{self.effect}:{self.variant}"


def _mask(pair: Pair, pick: Callable[[tuple[tuple[str, int], ...]], bool]) -> np.ndarray:
    """(K,) booleans: lines whose term parts satisfy ``pick``."""
    return np.array([pick(t.parts) for t in pair.terms])


def _is(source: str, harmonics: tuple[int, ...]) -> Callable[[tuple], bool]:
    return lambda parts: len(parts) == 1 and parts[0][0] == source and parts[0][1] in harmonics


def _mesh(parts: tuple) -> bool:
    return bool(parts) and parts[0] == ("mesh", 1)


def _complex_columns(base: np.ndarray, load: dict[str, complex] | None = None) -> list[Column]:
    """Two real parameters (real and imaginary part) of a complex coefficient."""
    load = load or {}
    return [
        Column(base, dict(load)),
        Column(1j * base, {k: 1j * v for k, v in load.items()}),
    ]


def _phasor_cause(
    effect: str,
    description: str,
    pick: Callable[[tuple], bool],
    whirls: tuple[int, ...],
    variant: str,
    scaling: str = "constant",
) -> Callable[[list[Pair], Context], Cause | None]:
    """A missing effect fixed to the shaft: a free phasor per line and whirl it covers.

    Only lines the measurement holds (present in a training pair) and the
    model does not hold in excess get a phasor: an added effect adds physics,
    it never cancels a line the model has and the measurement lacks.
    """

    def make(pairs: list[Pair], ctx: Context) -> Cause | None:
        lines = _mask(pairs[0], pick)
        cells = [
            (k, d)
            for k in np.flatnonzero(lines)
            for d in whirls
            if ctx.measured_present[k, d] and not ctx.excess[k, d]
        ]
        if not cells:
            return None
        if scaling == "torque" and ctx.torque_ref_kNm is None:
            return None

        def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
            scale = 1.0
            if scaling == "torque":
                t = pair.measured.op.torque_kNm
                scale = (t or 0.0) / (c.torque_ref_kNm or 1.0)
            cols = []
            rot = pair.rotation
            for k, d in cells:
                base = np.zeros_like(u)
                base[k, d] = rot[k, d] * scale
                cols += _complex_columns(base)
            return cols

        keys = sorted({pairs[0].keys[k] for k, _ in cells})
        names = [
            f"{pairs[0].keys[k]}_{'forward' if d == FWD else 'backward'}_m{part}"
            for k, d in cells
            for part in ("_re", "_im")
        ]
        return Cause(
            effect=effect,
            kind="missing_effect",
            variant=variant,
            description=description,
            n_params=2 * len(cells),
            param_names=names,
            components=keys,
            scaling=scaling,
            build=build,
            free_phasor=True,
        )

    return make


def _one_p(pairs: list[Pair]) -> int | None:
    hit = np.flatnonzero(_mask(pairs[0], _is("carrier", (1,))))
    return int(hit[0]) if hit.size else None


def _gravity(pairs: list[Pair], ctx: Context) -> Cause | None:
    """The sun's weight: fixed in the housing, down (−Z) at θ_C = 0, backward 1p."""
    k = _one_p(pairs)
    if k is None or not ctx.measured_present[k, BWD]:
        return None

    def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
        base = np.zeros_like(u)
        base[k, BWD] = -pair.rotation[k, BWD]
        return [Column(base)]

    return Cause(
        "gravity",
        "missing_effect",
        "housing-fixed weight",
        "weight of the sun on its meshes: fixed in the housing, a backward 1p pointing down",
        1,
        ["sun_sag_m"],
        [pairs[0].keys[k]],
        "constant",
        build,
    )


def _load_variable(pair: Pair, name: str) -> float | None:
    op = pair.measured.op
    return {"non_torque_load": op.non_torque_load_kN, "torque": op.torque_kNm}[name]


def _loads_differ_at_1p(pairs: list[Pair]) -> bool:
    """Whether a training pair's model lacks part of the measured 1p moment (5 SE, 5 %)."""
    k = _one_p(pairs)
    for p in pairs:
        m, s = p.measured.moment, p.simulated.moment
        if p.role != "train" or k is None or m is None or s is None:
            continue
        d = abs(m[k, BWD] - s[k, BWD])
        var = p.measured.moment_var
        se = 0.0 if var is None else float(np.sqrt(var[k, BWD]))
        if d > 5 * se and d > 0.05 * abs(m[k, BWD]):
            return True
    return False


def _per_load(pairs: list[Pair], ctx: Context, intercept: bool) -> Cause | None:
    """Main-shaft and carrier deflection: a backward 1p ∝ the non-torque load.

    Without moment data, with an optional constant (the rotor weight's share);
    with moment data only where the model's loads match the measured 1p moment
    (a model driven by the measured loads): where they do not, the missing moment
    itself (``main_shaft_bending``) is the cause to weigh.
    """
    k = _one_p(pairs)
    moments = all(p.measured.moment is not None or p.simulated.moment is not None for p in pairs)
    if moments and (intercept or _loads_differ_at_1p(pairs)):
        return None
    train = [p for p in pairs if p.role == "train"]
    loads = [_load_variable(p, "non_torque_load") for p in pairs]
    if k is None or any(x is None for x in loads) or not ctx.measured_present[k, BWD]:
        return None
    distinct = {round(_load_variable(p, "non_torque_load") or 0.0, 6) for p in train}
    if intercept and len(distinct) < 2:
        return None
    if not intercept and not any(
        abs(_load_variable(p, "non_torque_load") or 0.0) > 0 for p in train
    ):
        return None

    def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
        base = np.zeros_like(u)
        base[k, BWD] = pair.rotation[k, BWD] * (_load_variable(pair, "non_torque_load") or 0.0)
        cols = _complex_columns(base)
        if intercept:
            const = np.zeros_like(u)
            const[k, BWD] = pair.rotation[k, BWD]
            cols += _complex_columns(const)
        return cols

    names = ["compliance_m_per_kN_re", "compliance_m_per_kN_im"]
    if intercept:
        names += ["offset_m_re", "offset_m_im"]
    return Cause(
        "structural_flexibility",
        "missing_effect",
        "1p proportional to the non-torque load" + (" plus a constant" if intercept else ""),
        "main-shaft and carrier deflection: a backward 1p in proportion to the non-torque load",
        len(names),
        names,
        [pairs[0].keys[k]],
        "non_torque_load",
        build,
    )


def _moment_cause(
    effect: str,
    description: str,
    which: str,
    orders: Callable[[float], bool],
    variant: str,
    qualify: bool = True,
) -> Callable[[list[Pair], Context], Cause | None]:
    """A compliance c (complex) on main-shaft moment phasors.

    ``which``: ``simulated`` (a rigid model ignores its own moments: the
    moments it has), ``difference`` (a moment the model's loads lack:
    measured − simulated moments), applied on lines of the selected orders
    where the measurement holds the line.
    """

    def moments(pair: Pair) -> np.ndarray | None:
        m, s = pair.moments
        if which == "simulated":
            return s if s is not None else m
        if m is None or s is None:
            return None
        return m - s

    def make(pairs: list[Pair], ctx: Context) -> Cause | None:
        if any(moments(p) is None for p in pairs):
            return None
        if not qualify and _loads_differ_at_1p(pairs):
            return None  # the model lacks part of the moment: main_shaft_bending weighs that
        sel = (
            np.array([orders(t.order) for t in pairs[0].terms])[:, None]
            & ctx.measured_present
            & ~ctx.excess
        )
        train = [p for p in pairs if p.role == "train"]
        strength = np.sum([np.abs(m) for p in train if (m := moments(p)) is not None], axis=0)
        if not (sel & (strength > 0)).any() or float(np.max(strength * sel)) <= 0:
            return None
        keep = sel & (strength > 1e-3 * float(np.max(strength * sel)))
        if not keep.any():
            return None
        if which == "simulated" and qualify:
            # a rigid model lacks what its own strong moments would do: some strongly
            # driven line the measurement holds must be missing from the model
            strong = keep & (strength > 0.1 * float(np.max(strength * keep)))
            if not (strong & ~ctx.simulated_present).any():
                return None

        def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
            mom = moments(pair)
            assert mom is not None  # checked in make()
            return _complex_columns(np.where(keep, mom, 0.0))

        comps = sorted({pairs[0].keys[k] for k in np.flatnonzero(keep.any(axis=1))})
        return Cause(
            effect,
            "missing_effect",
            variant,
            description,
            2,
            ["compliance_m_per_Nm_re", "compliance_m_per_Nm_im"],
            comps,
            "loads",
            build,
        )

    return make


def _shaft_even(q: float) -> bool:
    return abs(q - round(q)) < 1e-9 and round(q) >= 2 and round(q) % 2 == 0


def _gain_cause(
    effect: str, pick: Callable[[tuple], bool], complex_gain: bool
) -> Callable[[list[Pair], Context], Cause | None]:
    """``parameter_error``: the model's own lines of an effect scaled (by 1 + ε)."""

    def make(pairs: list[Pair], ctx: Context) -> Cause | None:
        lines = _mask(pairs[0], pick)[:, None] & ctx.simulated_present & ~ctx.excess
        if not lines.any():
            return None

        def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
            base = np.where(lines, u, 0.0)
            return _complex_columns(base) if complex_gain else [Column(base)]

        comps = sorted({pairs[0].keys[k] for k in np.flatnonzero(lines.any(axis=1))})
        return Cause(
            effect,
            "parameter_error",
            "size and angle" if complex_gain else "size",
            f"{effect} is in the model but mis-sized"
            + (" and turned" if complex_gain else "")
            + ": its lines scaled",
            2 if complex_gain else 1,
            ["gain_minus_1_re", "gain_minus_1_im"] if complex_gain else ["gain_minus_1"],
            comps,
            "simulation",
            build,
            uses_simulation=True,
        )

    return make


def _spurious(pairs: list[Pair], ctx: Context) -> Cause | None:
    """Lines the model has and the measurement lacks: attenuated."""
    cells = ctx.spurious
    if not cells.any():
        return None
    orders = [pairs[0].terms[k].order for k in np.flatnonzero(cells.any(axis=1))]
    shaft = all(abs(q - round(q)) < 1e-9 and round(q) >= 3 for q in orders)
    effect = "insufficient_damping" if shaft else "spurious_lines"

    def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
        return [Column(-np.where(cells, u, 0.0))]

    comps = sorted({pairs[0].keys[k] for k in np.flatnonzero(cells.any(axis=1))})
    return Cause(
        effect,
        "spurious_in_simulation",
        "attenuate",
        "the model shows lines the measurement lacks"
        + (": its shaft harmonics are under-damped" if shaft else ""),
        1,
        ["attenuation"],
        comps,
        "simulation",
        build,
        uses_simulation=True,
    )


def _angle_offset(variant: str) -> Callable[[list[Pair], Context], Cause | None]:
    """The model's shaft angle (or start time) offset, a common signal phase, a common gain."""
    spec = {
        "shaft angle": (["shaft_angle_rad"], False),
        "shaft angle and gain": (["shaft_angle_rad"], True),
        "signal phase and gain": (["signal_phase_rad"], True),
        "shaft angle, signal phase and gain": (["shaft_angle_rad", "signal_phase_rad"], True),
        "start time": (["start_time_s"], False),
        "probe angle and gain": (["probe_angle_rad"], True),
    }[variant]
    names, gain = spec

    def transform(pair: Pair, x: np.ndarray) -> np.ndarray:
        d = np.array([1.0, -1.0])[None, :]
        phase = np.zeros((len(pair.terms), 1))
        turn = 0.0  # a probe pair mounted at another angle turns the whole orbit
        for name, v in zip(names, x, strict=True):
            if name == "shaft_angle_rad":
                phase = phase + pair.orders[:, None] * v
            elif name == "signal_phase_rad":
                phase = phase + v
            elif name == "probe_angle_rad":
                turn = v
            else:
                phase = phase + 2 * math.pi * pair.frequency_hz[:, None] * v
        return pair.simulated.phasor * np.exp(1j * d * phase) * np.exp(1j * turn)

    def make(pairs: list[Pair], ctx: Context) -> Cause | None:
        def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
            return []

        return Cause(
            "angle_offset",
            "angle_offset",
            variant,
            "the model's shaft angle or start time is offset"
            + (", with a common gain" if gain else ""),
            len(names) + int(gain),
            [*names, *(["gain"] if gain else [])],
            ["all"],
            "simulation",
            build,
            nonlinear=list(names),
            transform=transform,
            gain_column=gain,
        )

    return make


def _load_offset(effect: str, prefix: str, description: str) -> Callable[..., Cause | None]:
    """Constant offsets of load-share quantities (a planet's Kγ shifts its rows' Kγ too)."""

    def make(pairs: list[Pair], ctx: Context) -> Cause | None:
        keys = [k for k in ctx.load_keys if k.startswith(prefix) and k.count(":") <= 1]
        if not keys:
            return None

        def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
            zero = np.zeros_like(u)
            return [
                Column(zero, {m: 1.0 + 0j for m in c.load_keys if m == k or m.startswith(k + ":")})
                for k in keys
            ]

        return Cause(
            effect,
            "missing_effect",
            "load-share offset",
            description,
            len(keys),
            [f"{k}_offset" for k in keys],
            keys,
            "constant",
            build,
        )

    return make


_MISSING_EFFECTS: list[Callable[[list[Pair], Context], Cause | None]] = [
    _phasor_cause(
        "carrier_runout",
        "carrier axis eccentric to the ring: a phasor fixed in the carrier frame (backward 1p)",
        _is("carrier", (1,)),
        (BWD,),
        "carrier-fixed backward 1p",
    ),
    _phasor_cause(
        "carrier_runout",
        "carrier runout with a forward part (ring radial compliance)",
        _is("carrier", (1,)),
        (FWD, BWD),
        "carrier-fixed 1p, both whirls",
    ),
    _gravity,
    lambda p, c: _per_load(p, c, intercept=False),
    lambda p, c: _per_load(p, c, intercept=True),
    _moment_cause(
        "structural_flexibility",
        "main-shaft and carrier deflection: the model's own moments turned into sun motion",
        "simulated",
        lambda q: q > 0,
        "compliance on the model's moments",
    ),
    _moment_cause(
        "structural_flexibility",
        "main-shaft and carrier deflection under the rotor moment: a compliance on the 1p moment",
        "simulated",
        lambda q: abs(q - 1) < 1e-9,
        "compliance on the model's 1p moment",
        qualify=False,
    ),
    _moment_cause(
        "main_shaft_bending",
        "the rotor moment (weight and non-torque load) the model's loads lack, at 1p",
        "difference",
        lambda q: abs(q - 1) < 1e-9,
        "compliance on the missing 1p moment",
    ),
    _moment_cause(
        "gear_coupling_misalignment",
        "the gear coupling's moment the model's loads lack (2p and even harmonics)",
        "difference",
        _shaft_even,
        "compliance on the missing coupling moment",
    ),
    _phasor_cause(
        "gear_coupling_misalignment",
        "gear coupling's residual moment: a shaft-fixed 2p",
        _is("carrier", (2,)),
        (FWD,),
        "shaft-fixed forward 2p",
    ),
    _phasor_cause(
        "gear_coupling_misalignment",
        "gear coupling's residual moment: shaft-fixed 2p and even harmonics",
        _is("carrier", (2, 4, 6)),
        (FWD, BWD),
        "shaft-fixed 2p, 4p, 6p",
    ),
    _phasor_cause(
        "gear_coupling_misalignment",
        "gear coupling's residual moment, in proportion to torque",
        _is("carrier", (2,)),
        (FWD,),
        "forward 2p in proportion to torque",
        scaling="torque",
    ),
    _phasor_cause(
        "sun_spline_coupling",
        "the sun spline's reaction: a line at twice the sun speed",
        _is("sun", (2,)),
        (FWD,),
        "forward 2x sun",
    ),
    _phasor_cause(
        "sun_spline_coupling",
        "the sun spline's reaction, both whirls",
        _is("sun", (2,)),
        (FWD, BWD),
        "2x sun, both whirls",
    ),
    _phasor_cause(
        "sun_spline_coupling",
        "the sun spline's reaction in proportion to torque",
        _is("sun", (2,)),
        (FWD,),
        "forward 2x sun in proportion to torque",
        scaling="torque",
    ),
    _phasor_cause(
        "planet_runout",
        "planet gear runout: lines at the planet spin, both whirls",
        _is("planet_rel_carrier", (1,)),
        (FWD, BWD),
        "planet-fixed phasors",
    ),
    _phasor_cause(
        "mesh_variation",
        "tooth-mesh transmission-error differences: the mesh line",
        lambda parts: parts == (("mesh", 1),),
        (FWD, BWD),
        "mesh line",
    ),
    _phasor_cause(
        "mesh_variation",
        "tooth-mesh variation: the mesh line and its sidebands",
        _mesh,
        (FWD, BWD),
        "mesh line and sidebands",
    ),
    _load_offset(
        "planet_position_error",
        "kgamma:",
        "planet pinhole position error: a planet carries a constant excess of load",
    ),
    _load_offset(
        "row_load_asymmetry",
        "row_ratio",
        "upwind and downwind bearing rows share the load unequally",
    ),
]

_NUISANCE: list[Callable[[list[Pair], Context], Cause | None]] = [
    _angle_offset("shaft angle"),
    _angle_offset("shaft angle and gain"),
    _angle_offset("signal phase and gain"),
    _angle_offset("shaft angle, signal phase and gain"),
    _angle_offset("start time"),
    _angle_offset("probe angle and gain"),
    _gain_cause("carrier_runout", _is("carrier", (1,)), False),
    _gain_cause("carrier_runout", _is("carrier", (1,)), True),
    _gain_cause("gear_coupling_misalignment", _is("carrier", (2, 4, 6)), False),
    _gain_cause("planet_runout", _is("planet_rel_carrier", (1,)), False),
    _gain_cause("sun_spline_coupling", _is("sun", (2,)), False),
    _gain_cause("mesh_variation", _mesh, False),
    _spurious,
]


def candidate_causes(pairs: list[Pair], ctx: Context) -> tuple[list[Cause], list[Cause]]:
    """(missing effects, nuisance causes) that apply to these pairs."""
    missing = [c for make in _MISSING_EFFECTS if (c := make(pairs, ctx)) is not None]
    nuisance = [c for make in _NUISANCE if (c := make(pairs, ctx)) is not None]
    return missing, nuisance
