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

The missing effects are defined here; the other three kinds are in
:mod:`orbitsr.diagnose.nuisance`, and what a cause is (its columns, the
training context) in :mod:`orbitsr.diagnose.cause`. Every cause is linear in
its parameters given the angle offset's (if any), so a combination is one
weighted least-squares problem (:mod:`orbitsr.diagnose.search`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from orbitsr.diagnose.cause import (
    BWD,
    FWD,
    KINDS,
    SMALL_SHARE,
    Cause,
    Column,
    Context,
    complex_columns,
    is_line,
    mask,
    mesh,
)
from orbitsr.diagnose.decompose import Pair
from orbitsr.diagnose.nuisance import angle_offset, gain_cause, spurious

__all__ = ["KINDS", "Cause", "Column", "Context", "candidate_causes"]

# the sun following the rotor moment at 1p, in proportion to the non-torque load or to
# the model's own 1p moment: alternative forms of one response (M = M_w + L·F), which
# together are near-collinear on one line
ROTOR_MOMENT_1P = "rotor_moment_1p"


def _phasor_cause(
    effect: str,
    description: str,
    pick: Callable[[tuple], bool],
    whirls: tuple[int, ...],
    variant: str,
    scaling: str = "constant",
    unless: Callable[[list[Pair]], bool] | None = None,
) -> Callable[[list[Pair], Context], Cause | None]:
    """A missing effect fixed to the shaft: a free phasor per line and whirl it covers.

    Only lines the measurement holds (present in a training pair) and the
    model does not hold in excess get a phasor: an added effect adds physics,
    it never cancels a line the model has and the measurement lacks. None
    where ``unless(pairs)``: the data show the model has the effect.
    """

    def make(pairs: list[Pair], ctx: Context) -> Cause | None:
        if unless is not None and unless(pairs):
            return None
        lines = mask(pairs[0], pick)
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
                cols += complex_columns(base)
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
    hit = np.flatnonzero(mask(pairs[0], is_line("carrier", (1,))))
    return int(hit[0]) if hit.size else None


def _gravity(whirl: int) -> Callable[[list[Pair], Context], Cause | None]:
    """The sun's weight: fixed in the housing, down (−Z) at θ_C = 0, a 1p of ``whirl``.

    Which whirl a housing-fixed vector takes in the carrier frame is the sense
    of the carrier's rotation from Z to Y, which the run-file contract leaves
    open: orbitsr's simulator turns +θ from Z to Y (backward), the paper's
    Eqs. 1–2 and other tools from Y to Z (forward). Both are candidates; the
    data choose.
    """

    def make(pairs: list[Pair], ctx: Context) -> Cause | None:
        k = _one_p(pairs)
        if k is None or not ctx.measured_present[k, whirl]:
            return None

        def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
            base = np.zeros_like(u)
            base[k, whirl] = -pair.rotation[k, whirl]
            return [Column(base)]

        return Cause(
            "gravity",
            "missing_effect",
            "housing-fixed weight" + ("" if whirl == BWD else " (forward whirl)"),
            "weight of the sun on its meshes: fixed in the housing, a 1p pointing down "
            f"({'backward' if whirl == BWD else 'forward'}: the carrier turning "
            f"{'Z to Y' if whirl == BWD else 'Y to Z'})",
            1,
            ["sun_sag_m"],
            [pairs[0].keys[k]],
            "constant",
            build,
        )

    return make


def _load_variable(pair: Pair, name: str) -> float | None:
    op = pair.measured.op
    return {"non_torque_load": op.non_torque_load_kN, "torque": op.torque_kNm}[name]


def _loads_differ_at_1p(pairs: list[Pair]) -> bool:
    """Whether a training pair's model lacks part of the measured 1p moment (5 SE, 5 %)."""
    k = _one_p(pairs)
    for p in pairs:
        m, s = p.measured.moment, p.simulated.moment
        if p.role == "heldout" or k is None or m is None or s is None:
            continue
        for w in (FWD, BWD):  # a housing-fixed moment's whirl is the rotation's sense
            d = abs(m[k, w] - s[k, w])
            var = p.measured.moment_var
            se = 0.0 if var is None else float(np.sqrt(var[k, w]))
            if d > 5 * se and d > 0.05 * abs(m[k, w]):
                return True
    return False


def _per_load(pairs: list[Pair], ctx: Context, intercept: bool, whirl: int = BWD) -> Cause | None:
    """Main-shaft and carrier deflection: a housing-fixed 1p ∝ the non-torque load.

    Without moment data, with an optional constant (the rotor weight's share);
    with moment data only where the model's loads match the measured 1p moment
    (a model driven by the measured loads): where they do not, the missing moment
    itself (``main_shaft_bending``) is the cause to weigh.
    """
    k = _one_p(pairs)
    moments = all(p.measured.moment is not None or p.simulated.moment is not None for p in pairs)
    if moments and (intercept or _loads_differ_at_1p(pairs)):
        return None
    train = [p for p in pairs if p.role != "heldout"]
    loads = [_load_variable(p, "non_torque_load") for p in pairs]
    if k is None or any(x is None for x in loads) or not ctx.measured_present[k, whirl]:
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
        base[k, whirl] = pair.rotation[k, whirl] * (_load_variable(pair, "non_torque_load") or 0.0)
        cols = complex_columns(base)
        if intercept:
            const = np.zeros_like(u)
            const[k, whirl] = pair.rotation[k, whirl]
            cols += complex_columns(const)
        return cols

    names = ["compliance_m_per_kN_re", "compliance_m_per_kN_im"]
    if intercept:
        names += ["offset_m_re", "offset_m_im"]
    return Cause(
        "structural_flexibility",
        "missing_effect",
        "1p proportional to the non-torque load"
        + (" plus a constant" if intercept else "")
        + ("" if whirl == BWD else " (forward whirl)"),
        "main-shaft and carrier deflection: a housing-fixed 1p in proportion to the non-torque"
        " load",
        len(names),
        names,
        [pairs[0].keys[k]],
        "non_torque_load",
        build,
        group=ROTOR_MOMENT_1P,
    )


def _moment_cause(
    effect: str,
    description: str,
    which: str,
    orders: Callable[[float], bool],
    variant: str,
    qualify: bool = True,
    clearance: bool = False,
) -> Callable[[list[Pair], Context], Cause | None]:
    """A compliance c (complex) on main-shaft moment phasors.

    ``which``: ``simulated`` (a rigid model ignores its own moments: the
    moments it has), ``difference`` (a moment the model's loads lack:
    measured − simulated moments), applied on lines of the selected orders
    where the measurement holds the line. ``clearance`` adds a displacement of
    fixed (complex) size along each line's moment direction, M / |M| over both
    whirls: a bearing clearance that the moment closes before the shaft bends.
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
        train = [p for p in pairs if p.role != "heldout"]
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
            cols = complex_columns(np.where(keep, mom, 0.0))
            if clearance:
                size = np.sqrt(np.sum(np.abs(mom) ** 2, axis=1, keepdims=True))
                unit = np.divide(mom, size, out=np.zeros_like(mom), where=size > 0)
                cols += complex_columns(np.where(keep, unit, 0.0))
            return cols

        comps = sorted({pairs[0].keys[k] for k in np.flatnonzero(keep.any(axis=1))})
        resizes = False
        if which == "difference":
            # a moment the model's loads lack: where the model carries that moment's
            # lines at half the measured size or more (in either whirl: the split is
            # the effect's form), the difference resizes the model's own
            lines = keep.any(axis=1)
            power = np.zeros(2)  # (measured, simulated) Σ |moment|² on those lines
            for p in train:
                for k, mom in enumerate(p.moments):
                    if mom is not None:  # both are (make() returned early otherwise)
                        power[k] += float(np.sum(np.abs(mom[lines]) ** 2))
            resizes = bool(power[1] >= SMALL_SHARE * power[0])
        names = ["compliance_m_per_Nm_re", "compliance_m_per_Nm_im"]
        if clearance:
            names += ["clearance_m_re", "clearance_m_im"]
        return Cause(
            effect,
            "missing_effect",
            variant,
            description,
            len(names),
            names,
            comps,
            "loads",
            build,
            resizes_model=resizes,
            loads_decide=which == "difference",
            group=ROTOR_MOMENT_1P if which == "simulated" and not qualify else "",
        )

    return make


def _shaft_even(q: float) -> bool:
    return abs(q - round(q)) < 1e-9 and round(q) >= 2 and round(q) % 2 == 0


def _loads_carry_even_moment(pairs: list[Pair]) -> bool:
    """Whether the gauges hold an even-order moment (2p, 4p, 6p; 5 SE) and the model's
    loads carry it at half its amplitude or more, at every training pair.

    The coupling's reaction is a moment on the main shaft, which its gauges see: a
    model that carries the measured even-order moment has the coupling, and a
    free 2p phasor on top is no missing coupling (forcegen's carrier ovalisation,
    a 2p fixed in phase, was recommended as one). Gauges that hold no even-order
    moment say nothing: the phasor forms stay.
    """
    train = [p for p in pairs if p.role != "heldout"]
    even = np.array([_shaft_even(t.order) for t in pairs[0].terms])
    if not train or not even.any():
        return False
    for p in train:
        m, s, var = p.measured.moment, p.simulated.moment, p.measured.moment_var
        if m is None or s is None or var is None:
            return False
        mm, ss = m[even], s[even]
        seen = np.abs(mm) > 5 * np.sqrt(var[even])
        if not seen.any():
            return False
        # amplitude over both whirls: the split between them is the coupling's form
        if float(np.sum(np.abs(ss) ** 2)) < SMALL_SHARE * float(np.sum(np.abs(mm[seen]) ** 2)):
            return False
    return True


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
        is_line("carrier", (1,)),
        (BWD,),
        "carrier-fixed backward 1p",
    ),
    _phasor_cause(
        "carrier_runout",
        "carrier runout with a forward part (ring radial compliance)",
        is_line("carrier", (1,)),
        (FWD, BWD),
        "carrier-fixed 1p, both whirls",
    ),
    _phasor_cause(
        "carrier_runout",
        "carrier runout, the carrier turning the other way (Y to Z): a forward 1p",
        is_line("carrier", (1,)),
        (FWD,),
        "carrier-fixed forward 1p",
    ),
    _gravity(BWD),
    _gravity(FWD),
    *(
        (lambda p, c, i=intercept, w=whirl: _per_load(p, c, intercept=i, whirl=w))
        for intercept in (False, True)
        for whirl in (BWD, FWD)
    ),
    _moment_cause(
        "structural_flexibility",
        "main-shaft and carrier deflection: the model's own moments turned into sun motion",
        "simulated",
        lambda q: q > 0,
        "compliance on the model's moments",
    ),
    # the rotor moment that the model's loads carry but its sun does not follow: the
    # catalogue's "rotor moment turned into sun motion"; a model that ignores all its
    # moments lacks structural flexibility (above)
    *(
        _moment_cause(
            "main_shaft_bending",
            "the rotor moment (weight and non-torque load) the model carries, not turned"
            " into sun motion: "
            + ("a fixed displacement along it (main-bearing clearance) and " if gap else "")
            + "a compliance on its 1p moment",
            "simulated",
            lambda q: abs(q - 1) < 1e-9,
            ("clearance and " if gap else "") + "compliance on the model's 1p moment",
            qualify=False,
            clearance=gap,
        )
        for gap in (False, True)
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
        is_line("carrier", (2,)),
        (FWD,),
        "shaft-fixed forward 2p",
        unless=_loads_carry_even_moment,
    ),
    _phasor_cause(
        "gear_coupling_misalignment",
        "gear coupling's residual moment: shaft-fixed 2p and even harmonics",
        is_line("carrier", (2, 4, 6)),
        (FWD, BWD),
        "shaft-fixed 2p, 4p, 6p",
        unless=_loads_carry_even_moment,
    ),
    _phasor_cause(
        "gear_coupling_misalignment",
        "gear coupling's residual moment, in proportion to torque",
        is_line("carrier", (2,)),
        (FWD,),
        "forward 2p in proportion to torque",
        scaling="torque",
        unless=_loads_carry_even_moment,
    ),
    _phasor_cause(
        "sun_spline_coupling",
        "the sun spline's reaction: a line at twice the sun speed",
        is_line("sun", (2,)),
        (FWD,),
        "forward 2x sun",
    ),
    _phasor_cause(
        "sun_spline_coupling",
        "the sun spline's reaction, both whirls",
        is_line("sun", (2,)),
        (FWD, BWD),
        "2x sun, both whirls",
    ),
    _phasor_cause(
        "sun_spline_coupling",
        "the sun spline's reaction in proportion to torque",
        is_line("sun", (2,)),
        (FWD,),
        "forward 2x sun in proportion to torque",
        scaling="torque",
    ),
    _phasor_cause(
        "planet_runout",
        "planet gear runout: lines at the planet spin, both whirls",
        is_line("planet_rel_carrier", (1,)),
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
        mesh,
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
    angle_offset("shaft angle"),
    angle_offset("shaft angle and gain"),
    angle_offset("signal phase and gain"),
    angle_offset("shaft angle, signal phase and gain"),
    angle_offset("start time"),
    angle_offset("probe angle and gain"),
    gain_cause("carrier_runout", is_line("carrier", (1,)), False),
    gain_cause("carrier_runout", is_line("carrier", (1,)), True),
    # a model-form error changes a line's size and its angle: both gains compete
    *(
        gain_cause(effect, pick, turned)
        for effect, pick in (
            ("gear_coupling_misalignment", is_line("carrier", (2, 4, 6))),
            ("planet_runout", is_line("planet_rel_carrier", (1,))),
            ("sun_spline_coupling", is_line("sun", (2,))),
            ("mesh_variation", mesh),
        )
        for turned in (False, True)
    ),
    spurious,
]


def candidate_causes(pairs: list[Pair], ctx: Context) -> tuple[list[Cause], list[Cause]]:
    """(missing effects, nuisance causes) that apply to these pairs."""
    missing = [c for make in _MISSING_EFFECTS if (c := make(pairs, ctx)) is not None]
    nuisance = [c for make in _NUISANCE if (c := make(pairs, ctx)) is not None]
    return missing, nuisance
