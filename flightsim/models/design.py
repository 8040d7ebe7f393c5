"""The design sheet of the UAV airframes, and the JSBSim models written from it.

Each airframe's figures are given here with their source: the Aerosonde's are Beard &
McLain's (appendix E, as the authors revised them); the trainer's and the sprinter's are
design choices of their class (span, mass, power: stated as such), turned into
aerodynamic coefficients with textbook formulas, each named where it is used. One form of
model for all three: Beard & McLain's (ch. 4) linear coefficients, a lift curve blended to
a flat plate past the stall, a parabolic drag polar; the propeller is their fitted one.

`python -m flightsim.models.design` writes flightsim/models/aircraft/<name>/ (the model,
Engines/<name>_motor.xml, Engines/<name>_prop.xml); tests/test_airframes_uav.py checks the
files are what this sheet writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import escape

from flightsim.models import AIRCRAFT_DIR

G = 9.80665
RHO_SL = 1.225  # ISA sea level, kg/m^3

BM = "Beard & McLain, Small Unmanned Aircraft (Princeton UP 2012), appendix E, Aerosonde"
BM_REV = (
    "the authors' revised Aerosonde parameters (byu-magicc/mavsim_public, "
    "mavsim_python/parameters/aerosonde_parameters.py)"
)
BM_MODEL = (
    "Beard & McLain ch. 4: lift blended to a flat plate past stall, drag CDp + CL^2/(pi e AR)"
)
BM_PROP = "Beard & McLain's propulsion supplement (McLain): CT(J), CQ(J) fits, 20 in propeller"
RAYMER = "Raymer, Aircraft Design: A Conceptual Approach (AIAA), ch. 12"
RAYMER_GEAR = (
    "Raymer, landing-gear component drag: D/q per frontal area, wheel 0.25, round strut 0.30"
)
RAYMER_INERTIA = (
    "Raymer ch. 16 (after Roskam): radii of gyration, single-engine prop 0.25/0.38/0.39"
)
NELSON = "Nelson, Flight Stability and Automatic Control (McGraw-Hill 1998), ch. 2, 3, 5"
DESIGN = "design choice for this class (not a published aircraft)"

# Beard & McLain's propeller fits (their supplement): CT = T / (rho n^2 D^4), CQ = Q /
# (rho n^2 D^5), against the advance ratio J = V / (n D).
PROP_CT = (0.09357, -0.06044, -0.1079)
PROP_CQ = (0.005230, 0.004970, -0.01664)


def helmbold(aspect: float) -> float:
    """Lift-curve slope of a straight wing, per radian (Raymer ch. 12, Helmbold/DATCOM)."""
    return 2 * math.pi * aspect / (2 + math.sqrt(aspect**2 + 4))


def oswald(aspect: float) -> float:
    """Oswald factor of a straight wing (Raymer ch. 12: 1.78 (1 - 0.045 A^0.68) - 0.64)."""
    return 1.78 * (1 - 0.045 * aspect**0.68) - 0.64


@dataclass(frozen=True, kw_only=True)
class Tail:
    """Rectangular tail surfaces, for the tail's derivatives (Nelson)."""

    h_area_m2: float
    h_arm_m: float  # CG to the horizontal tail's quarter chord
    h_aspect: float
    v_area_m2: float
    v_arm_m: float
    v_aspect: float
    v_height_m: float  # the fin's centre of pressure above the CG


@dataclass(frozen=True, kw_only=True)
class Gear:
    """A fixed tricycle gear: where it is, and what it drags (RAYMER_GEAR)."""

    height_m: float  # CG above the ground, on its wheels
    nose_ahead_m: float  # nose wheel ahead of the CG
    main_behind_m: float  # main wheels behind the CG
    track_m: float
    wheel_d_m: float
    wheel_w_m: float
    strut_len_m: float
    strut_d_m: float

    def drag_area_m2(self) -> float:
        """D/q of three wheels and three round struts (RAYMER_GEAR)."""
        return 3 * (
            0.25 * self.wheel_d_m * self.wheel_w_m + 0.30 * self.strut_len_m * self.strut_d_m
        )


@dataclass(frozen=True, kw_only=True)
class Design:
    name: str
    title: str
    span_m: float
    chord_m: float
    length_m: float
    mass_kg: float
    power_w: float  # the motor's shaft power at full throttle (JSBSim's electric engine)
    prop_d_m: float
    cl_max: (
        float  # where the linear lift curve is blended to the flat plate (the blend peaks lower)
    )
    cd_p: float  # parasitic drag
    gear: Gear
    oswald_e: float | None = None  # None: Raymer's straight-wing estimate
    # Either the published coefficients (the Aerosonde) or the tail they are derived from.
    coefficients: dict[str, float] = field(default_factory=dict)
    inertia_kg_m2: tuple[float, float, float, float] | None = None  # Ixx, Iyy, Izz, Ixz
    tail: Tail | None = None
    cl0: float = 0.0
    static_margin: float = 0.12
    rig_speed_m_s: float = 20.0  # the cruise the derived moments are rigged for
    dihedral_deg: float = 3.0
    aileron_span: tuple[float, float] = (0.55, 0.95)  # fractions of the semispan
    elevator_rad: float = 0.35  # travel each way
    sources: dict[str, str] = field(default_factory=dict)

    @property
    def area_m2(self) -> float:
        return self.span_m * self.chord_m

    @property
    def aspect(self) -> float:
        return self.span_m**2 / self.area_m2

    def inertia(self) -> tuple[float, float, float, float]:
        """Ixx, Iyy, Izz, Ixz: published, or from Raymer's radii of gyration."""
        if self.inertia_kg_m2 is not None:
            return self.inertia_kg_m2
        m, b, length = self.mass_kg, self.span_m, self.length_m
        return (
            m * (b * 0.25 / 2) ** 2,
            m * (length * 0.38 / 2) ** 2,
            m * ((b + length) / 2 * 0.39 / 2) ** 2,
            0.0,
        )

    def aero(self) -> dict[str, float]:
        """The model's coefficients: the published ones, else derived (`derived`)."""
        return self.coefficients or derived(self)

    def cruise_cl(self) -> float:
        """The lift coefficient at the rigging speed, sea level."""
        return self.mass_kg * G / (0.5 * RHO_SL * self.rig_speed_m_s**2 * self.area_m2)


def derived(d: Design) -> dict[str, float]:
    """Coefficients from the geometry (Nelson's tail and strip-theory estimates, Raymer's
    lift slope): a rectangular wing, a conventional tail, elevator, aileron and rudder
    effectiveness tau 0.5 (a 30 % chord flap, Nelson fig. 2.21)."""
    assert d.tail is not None
    t, s, b, c = d.tail, d.area_m2, d.span_m, d.chord_m
    a_w, a_h, a_v = helmbold(d.aspect), helmbold(t.h_aspect), helmbold(t.v_aspect)
    tau = 0.5
    v_h = t.h_area_m2 * t.h_arm_m / (s * c)
    v_v = t.v_area_m2 * t.v_arm_m / (s * b)
    downwash = 2 * a_w / (math.pi * d.aspect)
    cl_alpha = a_w + a_h * t.h_area_m2 / s * (1 - downwash)
    cm_alpha = -cl_alpha * d.static_margin
    cl_design = d.cruise_cl()
    alpha_design = (cl_design - d.cl0) / cl_alpha
    y1, y2 = (f * b / 2 for f in d.aileron_span)
    cl_da = a_w * tau * c * (y2**2 - y1**2) / (s * b)
    gamma = math.radians(d.dihedral_deg)
    return {
        "C_L_0": d.cl0,
        "C_L_alpha": cl_alpha,
        "C_L_q": 2 * a_h * v_h,
        "C_L_delta_e": a_h * tau * t.h_area_m2 / s,
        "C_D_delta_e": 0.0,
        "C_m_0": -cm_alpha * alpha_design,  # elevator neutral at the rigging speed
        "C_m_alpha": cm_alpha,
        "C_m_q": -2 * a_h * v_h * t.h_arm_m / c,
        "C_m_delta_e": -a_h * tau * v_h,
        "C_Y_beta": -a_v * t.v_area_m2 / s,
        "C_Y_p": 0.0,
        "C_Y_r": 0.0,
        "C_Y_delta_a": 0.0,
        "C_Y_delta_r": a_v * tau * t.v_area_m2 / s,
        "C_ell_beta": -a_w * gamma / 4 - a_v * t.v_area_m2 / s * t.v_height_m / b,
        "C_ell_p": -a_w / 6,
        "C_ell_r": cl_design / 4,
        "C_ell_delta_a": cl_da,
        "C_ell_delta_r": a_v * tau * t.v_area_m2 / s * t.v_height_m / b,
        "C_n_beta": a_v * v_v,
        "C_n_p": -cl_design / 8,
        "C_n_r": -2 * a_v * v_v * t.v_arm_m / b,
        "C_n_delta_a": 2 * -0.15 * cl_design * cl_da,
        "C_n_delta_r": -a_v * tau * v_v,
    }


def motor_power_w(
    *, speed_m_s: float, volts: float, kv_rpm_v: float, ohms: float, i0: float, prop_d_m: float
) -> float:
    """The shaft power Beard & McLain's motor gives its propeller at full voltage (their
    supplement's model: torque KQ (i - i0), i = (V - KV w) / R; the propeller's torque
    rho n^2 D^5 CQ(J)), at `speed_m_s` and sea level: the balance, bisected on w."""
    kq = 60.0 / (2 * math.pi * kv_rpm_v)

    def excess(w: float) -> float:
        n = w / (2 * math.pi)
        j = speed_m_s / (n * prop_d_m)
        cq = PROP_CQ[0] + PROP_CQ[1] * j + PROP_CQ[2] * j**2
        motor = kq * ((volts - kq * w) / ohms - i0)
        return motor - RHO_SL * n**2 * prop_d_m**5 * cq

    low, high = 100.0, volts / kq
    for _ in range(60):
        mid = (low + high) / 2
        low, high = (mid, high) if excess(mid) > 0 else (low, mid)
    return kq * ((volts - kq * low) / ohms - i0) * low


# Beard & McLain's motor (their supplement): 12 cells of 3.7 V, KV 145 rpm/V, R 0.042
# ohm, i0 1.5 A, at the Aerosonde's 25 m/s cruise.
AEROSONDE_POWER_W = round(
    motor_power_w(speed_m_s=25.0, volts=12 * 3.7, kv_rpm_v=145.0, ohms=0.042, i0=1.5,
                  prop_d_m=20 * 0.0254),
    -1,
)  # fmt: skip

AEROSONDE = Design(
    name="aerosonde",
    title="Aerosonde-class UAV, 2.9 m span, 11 kg, electric: Beard & McLain's appendix E",
    span_m=2.8956,
    chord_m=0.18994,
    length_m=1.7,
    mass_kg=11.0,
    power_w=AEROSONDE_POWER_W,
    prop_d_m=20 * 0.0254,
    cl_max=1.4,
    cd_p=0.043,
    oswald_e=0.9,
    rig_speed_m_s=25.0,
    elevator_rad=0.52,
    inertia_kg_m2=(0.8244, 1.135, 1.759, 0.1204),
    coefficients={
        "C_L_0": 0.23,
        "C_L_alpha": 5.61,
        "C_L_q": 7.95,
        "C_L_delta_e": 0.13,
        "C_D_delta_e": 0.0135,
        "C_m_0": 0.0135,
        "C_m_alpha": -2.74,
        "C_m_q": -38.21,
        "C_m_delta_e": -0.99,
        "C_Y_beta": -0.98,
        "C_Y_p": 0.0,
        "C_Y_r": 0.0,
        "C_Y_delta_a": 0.075,
        "C_Y_delta_r": 0.19,
        "C_ell_beta": -0.13,
        "C_ell_p": -0.51,
        "C_ell_r": 0.25,
        "C_ell_delta_a": 0.17,
        "C_ell_delta_r": 0.0024,
        "C_n_beta": 0.073,
        "C_n_p": 0.069,
        "C_n_r": -0.095,
        "C_n_delta_a": -0.011,
        "C_n_delta_r": -0.069,
    },
    gear=Gear(
        height_m=0.22,
        nose_ahead_m=0.45,
        main_behind_m=0.05,
        track_m=0.5,
        wheel_d_m=0.10,
        wheel_w_m=0.035,
        strut_len_m=0.20,
        strut_d_m=0.008,
    ),
    sources={
        "span, chord, area, mass, inertia, coefficients, CDp, e 0.9": f"{BM}; {BM_REV}",
        "length 1.7 m (places the tail's ground contact only)": DESIGN,
        "CL max 1.4": "a clean wing's stall (Raymer ch. 12); Beard & McLain's alpha0 0.47 "
        "rad blends only at CL 2.9, which no wing of this class reaches",
        "motor power": f"{BM_PROP}: the motor's full-throttle balance at 25 m/s",
        "propeller": BM_PROP,
        "gear": f"{DESIGN}: a tricycle gear for a runway take-off; its drag {RAYMER_GEAR}",
        "elevator travel 30 deg": "Beard and McLain's Cm_alpha -2.74 (a static margin of half "
        "the chord) asks -0.35 rad of elevator in a 45 deg turn at 25 m/s at 2000 m",
    },
)

TRAINER = Design(
    name="trainer",
    title="2 m-span electric trainer, 3.5 kg, high wing, tricycle gear (about 20 m/s)",
    span_m=2.0,
    chord_m=0.30,
    length_m=1.45,
    mass_kg=3.5,
    power_w=900.0,
    prop_d_m=14 * 0.0254,
    cl_max=1.3,
    cd_p=0.043,
    cl0=0.36,
    static_margin=0.12,
    dihedral_deg=3.0,
    tail=Tail(
        h_area_m2=0.12,
        h_arm_m=0.85,
        h_aspect=4.0,
        v_area_m2=0.09,
        v_arm_m=0.85,
        v_aspect=1.6,
        v_height_m=0.12,
    ),
    gear=Gear(
        height_m=0.18,
        nose_ahead_m=0.35,
        main_behind_m=0.05,
        track_m=0.4,
        wheel_d_m=0.075,
        wheel_w_m=0.025,
        strut_len_m=0.15,
        strut_d_m=0.004,
    ),
    sources={
        "span, chord, length, mass, power, propeller, tail, gear, rigging at 20 m/s": DESIGN,
        "CL0 0.36": "a Clark-Y-like section's zero-lift angle (about -3.5 deg) with 1 deg of "
        "incidence, times the lift slope",
        "CL max 1.3": "a clean wing's stall (Raymer ch. 12)",
        "CDp 0.043": f"the Aerosonde's ({BM_REV}), a small airframe of the same build",
        "lift slope, Oswald e": RAYMER,
        "stability and control derivatives": NELSON,
        "inertia": RAYMER_INERTIA,
        "propeller": f"{BM_PROP}, the same non-dimensional curves at 14 in",
        "gear drag": RAYMER_GEAR,
    },
)

SPRINTER = Design(
    name="sprinter",
    title="Fast electric UAV, 2.6 m span, 16 kg, 4.5 kW (35 to 45 m/s)",
    span_m=2.6,
    chord_m=0.26,
    length_m=1.9,
    mass_kg=16.0,
    power_w=4500.0,
    prop_d_m=18 * 0.0254,
    cl_max=1.35,
    cd_p=0.043,
    cl0=0.20,
    static_margin=0.10,
    rig_speed_m_s=40.0,
    dihedral_deg=2.0,
    tail=Tail(
        h_area_m2=0.12,
        h_arm_m=1.0,
        h_aspect=4.5,
        v_area_m2=0.10,
        v_arm_m=1.0,
        v_aspect=1.6,
        v_height_m=0.15,
    ),
    gear=Gear(
        height_m=0.25,
        nose_ahead_m=0.5,
        main_behind_m=0.06,
        track_m=0.6,
        wheel_d_m=0.10,
        wheel_w_m=0.035,
        strut_len_m=0.22,
        strut_d_m=0.010,
    ),
    sources={
        "span, chord, length, mass, power, propeller, tail, gear, rigging at 40 m/s": DESIGN,
        "CL0 0.20": "a low-camber section (zero-lift angle about -2 deg) at 0 deg incidence, "
        "times the lift slope",
        "CL max 1.35": "a clean wing's stall (Raymer ch. 12)",
        "CDp 0.043": f"the Aerosonde's ({BM_REV}), a small airframe of the same build",
        "lift slope, Oswald e": RAYMER,
        "stability and control derivatives": NELSON,
        "inertia": RAYMER_INERTIA,
        "propeller": f"{BM_PROP}, the same non-dimensional curves at 18 in",
        "gear drag": RAYMER_GEAR,
    },
)

# Slow to fast: the order `aircraft: auto` tries them in (flightsim.airframes).
DESIGNS: tuple[Design, ...] = (TRAINER, AEROSONDE, SPRINTER)


# -- the JSBSim files ---------------------------------------------------------------------

ALPHA_TABLE_RAD = tuple(round(-0.40 + 0.01 * i, 2) for i in range(101))  # -0.40 .. 0.60
J_TABLE = tuple(round(0.05 * i, 2) for i in range(25))  # 0 .. 1.2
# The surfaces' travel each way: elevator and ailerons 20 deg, the rudder 30 deg (a small
# airframe's usual throws; with 20 deg of rudder JSBSim's turn trim ran out of rudder at
# 45 deg of bank below 20 m/s on the trainer).
SURFACE_RAD = 0.35
RUDDER_RAD = 0.52


def lift(d: Design, alpha: float) -> float:
    """Beard & McLain's lift: the linear curve blended to a flat plate (2 sin^2 a cos a)
    around alpha0, with the blend's sharpness M = 50 (theirs); alpha0 where the linear
    curve reaches the design's CL max."""
    a = d.aero()
    alpha0 = (d.cl_max - a["C_L_0"]) / a["C_L_alpha"]
    m = 50.0
    minus, plus = math.exp(-m * (alpha - alpha0)), math.exp(m * (alpha + alpha0))
    sigma = (1 + minus + plus) / ((1 + minus) * (1 + plus))
    plate = 2 * math.copysign(1.0, alpha) * math.sin(alpha) ** 2 * math.cos(alpha)
    return (1 - sigma) * (a["C_L_0"] + a["C_L_alpha"] * alpha) + sigma * plate


def stall_alpha_rad(d: Design) -> float:
    """The angle of attack of the blended lift curve's peak (the stall), to 0.001 rad."""
    alphas = [i / 1000 for i in range(0, 600)]
    return max(alphas, key=lambda x: lift(d, x))


def drag(d: Design, alpha: float) -> float:
    """Beard & McLain's polar, CDp + (CL0 + CLa a)^2 / (pi e AR), plus the gear's D/q."""
    a = d.aero()
    e = d.oswald_e or oswald(d.aspect)
    linear = a["C_L_0"] + a["C_L_alpha"] * alpha
    return d.cd_p + d.gear.drag_area_m2() / d.area_m2 + linear**2 / (math.pi * e * d.aspect)


def _table(var: str, rows: list[tuple[float, float]]) -> str:
    body = "\n".join(f"            {x:8.3f} {y:10.5f}" for x, y in rows)
    return (
        f"        <table>\n          <independentVar>{var}</independentVar>\n"
        f"          <tableData>\n{body}\n          </tableData>\n        </table>"
    )


def _term(name: str, value: float, *props: str) -> str:
    inner = "".join(f"<property>{p}</property>" for p in props)
    return (
        f'      <function name="aero/{name}"><product>{inner}<value>{value:.5g}</value>'
        "</product></function>"
    )


QS = ("aero/qbar-psf", "metrics/Sw-sqft")
QSB = (*QS, "metrics/bw-ft")
QSC = (*QS, "metrics/cbarw-ft")
P, Q, R = "velocities/p-aero-rad_sec", "velocities/q-aero-rad_sec", "velocities/r-aero-rad_sec"
BETA, ALPHA = "aero/beta-rad", "aero/alpha-rad"
DE, DA, DR = "fcs/elevator-pos-rad", "fcs/aileron-pos-rad", "fcs/rudder-pos-rad"
BI2V, CI2V = "aero/bi2vel", "aero/ci2vel"


def _aero_xml(d: Design) -> str:
    a = d.aero()
    lift_rows = [(x, lift(d, x)) for x in ALPHA_TABLE_RAD]
    drag_rows = [(x, drag(d, x)) for x in ALPHA_TABLE_RAD]
    axes = {
        "DRAG": [
            '      <function name="aero/CD_alpha"><product>'
            + "".join(f"<property>{p}</property>" for p in QS)
            + "\n"
            + _table(ALPHA, drag_rows)
            + "\n      </product></function>",
            '      <function name="aero/CD_de"><product>'
            + "".join(f"<property>{p}</property>" for p in QS)
            + f"<abs><property>{DE}</property></abs><value>{a['C_D_delta_e']:.5g}</value>"
            "</product></function>",
        ],
        "SIDE": [
            _term("CY_beta", a["C_Y_beta"], *QS, BETA),
            _term("CY_p", a["C_Y_p"], *QS, BI2V, P),
            _term("CY_r", a["C_Y_r"], *QS, BI2V, R),
            _term("CY_da", a["C_Y_delta_a"], *QS, DA),
            _term("CY_dr", a["C_Y_delta_r"], *QS, DR),
        ],
        "LIFT": [
            '      <function name="aero/CL_alpha"><product>'
            + "".join(f"<property>{p}</property>" for p in QS)
            + "\n"
            + _table(ALPHA, lift_rows)
            + "\n      </product></function>",
            _term("CL_q", a["C_L_q"], *QS, CI2V, Q),
            _term("CL_de", a["C_L_delta_e"], *QS, DE),
        ],
        "ROLL": [
            _term("Cl_beta", a["C_ell_beta"], *QSB, BETA),
            _term("Cl_p", a["C_ell_p"], *QSB, BI2V, P),
            _term("Cl_r", a["C_ell_r"], *QSB, BI2V, R),
            _term("Cl_da", a["C_ell_delta_a"], *QSB, DA),
            _term("Cl_dr", a["C_ell_delta_r"], *QSB, DR),
        ],
        "PITCH": [
            _term("Cm_0", a["C_m_0"], *QSC),
            _term("Cm_alpha", a["C_m_alpha"], *QSC, ALPHA),
            _term("Cm_q", a["C_m_q"], *QSC, CI2V, Q),
            _term("Cm_de", a["C_m_delta_e"], *QSC, DE),
        ],
        "YAW": [
            _term("Cn_beta", a["C_n_beta"], *QSB, BETA),
            _term("Cn_p", a["C_n_p"], *QSB, BI2V, P),
            _term("Cn_r", a["C_n_r"], *QSB, BI2V, R),
            _term("Cn_da", a["C_n_delta_a"], *QSB, DA),
            _term("Cn_dr", a["C_n_delta_r"], *QSB, DR),
        ],
    }
    listing = "\n".join(f"    {k}: {v:.5g}" for k, v in a.items())
    peak = stall_alpha_rad(d)
    out = [
        "  <aerodynamics>",
        "    <!-- The angles of attack JSBSim's trim searches: up to the blended lift's peak,",
        "         so a bracket's top end lifts more than the wing stalled beyond it. -->",
        '    <alphalimits unit="RAD">',
        f"      <min>{-0.2:.4f}</min>",
        f"      <max>{peak:.4f}</max>",
        "    </alphalimits>",
        "    <!-- Coefficients (body moments about the CG, Beard & McLain's signs: +elevator",
        "         trailing edge down, +aileron rolls right, +rudder yaws left):",
        listing,
        "    -->",
    ]
    for axis, functions in axes.items():
        out += [f'    <axis name="{axis}">', *functions, "    </axis>"]
    return "\n".join([*out, "  </aerodynamics>"])


def _loc(name: str | None, x: float, y: float, z: float, indent: str = "    ") -> str:
    label = f' name="{name}"' if name else ""
    return (
        f'{indent}<location{label} unit="M"><x>{x:.4f}</x><y>{y:.4f}</y><z>{z:.4f}</z></location>'
    )


def _contact(kind: str, name: str, x: float, y: float, z: float, load_kg: float,
             steer_deg: float) -> str:  # fmt: skip
    """A gear contact sprung to sink 1.5 cm under `load_kg`, damped at 0.7 of critical."""
    spring = load_kg * G / 0.015
    damping = 2 * 0.7 * math.sqrt(spring * load_kg)
    return "\n".join(
        [
            f'    <contact type="{kind}" name="{name}">',
            _loc(None, x, y, z, "      "),
            "      <static_friction>0.8</static_friction>",
            "      <dynamic_friction>0.5</dynamic_friction>",
            "      <rolling_friction>0.03</rolling_friction>",
            f'      <spring_coeff unit="N/M">{spring:.1f}</spring_coeff>',
            f'      <damping_coeff unit="N/M/SEC">{damping:.1f}</damping_coeff>',
            f'      <max_steer unit="DEG">{steer_deg:g}</max_steer>',
            "      <brake_group>NONE</brake_group>",
            "      <retractable>0</retractable>",
            "    </contact>",
        ]
    )


def _gear_xml(d: Design, cg_x: float) -> str:
    g = d.gear
    nose_share = g.main_behind_m / (g.main_behind_m + g.nose_ahead_m)
    mains = (1 - nose_share) / 2 * d.mass_kg
    tail_x = cg_x + 0.9 * (d.length_m - cg_x)
    return "\n".join(
        [
            "  <ground_reactions>",
            "    <!-- A fixed tricycle gear: the main wheels just behind the CG, so the",
            "         elevator lifts the nose at the rotation speed; the tail and the",
            "         wing tips are structure that touches the ground only in a mishap. -->",
            _contact("BOGEY", "NOSE", cg_x - g.nose_ahead_m, 0, -g.height_m,
                     nose_share * d.mass_kg, 20),
            _contact("BOGEY", "LEFT_MAIN", cg_x + g.main_behind_m, -g.track_m / 2,
                     -g.height_m, mains, 0),
            _contact("BOGEY", "RIGHT_MAIN", cg_x + g.main_behind_m, g.track_m / 2,
                     -g.height_m, mains, 0),
            _contact("STRUCTURE", "TAIL", tail_x, 0, 0.0, d.mass_kg, 0),
            _contact("STRUCTURE", "LEFT_TIP", cg_x, -d.span_m / 2, 0.05, d.mass_kg, 0),
            _contact("STRUCTURE", "RIGHT_TIP", cg_x, d.span_m / 2, 0.05, d.mass_kg, 0),
            "  </ground_reactions>",
        ]
    )  # fmt: skip


def _channel(name: str, cmd: str, trim: str, out: str, travel: float = SURFACE_RAD) -> str:
    return f"""    <channel name="{name}">
      <summer name="fcs/{name.lower()}-sum">
        <input>{cmd}</input>
        <input>{trim}</input>
        <clipto><min>-1</min><max>1</max></clipto>
      </summer>
      <aerosurface_scale name="fcs/{name.lower()}-scale">
        <input>fcs/{name.lower()}-sum</input>
        <range><min>-{travel}</min><max>{travel}</max></range>
        <output>{out}</output>
      </aerosurface_scale>
    </channel>"""


def _fcs_xml(elevator: float) -> str:
    return "\n".join(
        [
            '  <flight_control name="FCS">',
            "    <!-- Each surface moves its command (plus trim) times its travel. -->",
            _channel("Pitch", "fcs/elevator-cmd-norm", "fcs/pitch-trim-cmd-norm", DE, elevator),
            _channel("Roll", "fcs/aileron-cmd-norm", "fcs/roll-trim-cmd-norm", DA),
            _channel("Yaw", "fcs/rudder-cmd-norm", "fcs/yaw-trim-cmd-norm", DR, RUDDER_RAD),
            "  </flight_control>",
        ]
    )


def model_xml(d: Design) -> str:
    """The aircraft file: metrics, mass, gear, motor and propeller, controls, aero."""
    cg_x = 0.35 * d.length_m  # structural frame: x aft from the nose, z up, metres
    ixx, iyy, izz, ixz = d.inertia()
    sources = "\n".join(f"    {escape(k)}: {escape(v)}." for k, v in d.sources.items())
    pusher = d.name == "aerosonde"
    prop_x = d.length_m if pusher else 0.0
    e = d.oswald_e or oswald(d.aspect)
    return f"""<?xml version="1.0"?>
<!-- Written by flightsim/models/design.py (python -m flightsim.models.design): edit the
     design sheet there, not this file. -->
<fdm_config name="{d.name}" version="2.0" release="BETA">
  <fileheader>
    <author>uavplan</author>
    <description>{escape(d.title)}</description>
    <note>
    Sources of the figures:
{sources}
    Wing: span {d.span_m:g} m, chord {d.chord_m:g} m, area {d.area_m2:.4g} m^2, aspect
    ratio {d.aspect:.3g}, Oswald e {e:.3g}; mass {d.mass_kg:g} kg; the linear lift
    curve blended at CL {d.cl_max:g}, the blend peaking at CL {lift(d, stall_alpha_rad(d)):.3f}
    (alpha {stall_alpha_rad(d):.3f} rad);
    CDp {d.cd_p:g}, the gear's D/q {d.gear.drag_area_m2():.4f} m^2; motor {d.power_w:g} W
    at full throttle; propeller {d.prop_d_m:.3f} m.
    </note>
  </fileheader>

  <metrics>
    <wingarea unit="M2">{d.area_m2:.5f}</wingarea>
    <wingspan unit="M">{d.span_m:.5f}</wingspan>
    <chord unit="M">{d.chord_m:.5f}</chord>
{_loc("AERORP", cg_x, 0, 0)}
{_loc("EYEPOINT", cg_x, 0, 0.05)}
{_loc("VRP", cg_x, 0, 0)}
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2">{ixx:.5f}</ixx>
    <iyy unit="KG*M2">{iyy:.5f}</iyy>
    <izz unit="KG*M2">{izz:.5f}</izz>
    <ixz unit="KG*M2">{ixz:.5f}</ixz>
    <emptywt unit="KG">{d.mass_kg:g}</emptywt>
{_loc("CG", cg_x, 0, 0)}
  </mass_balance>

{_gear_xml(d, cg_x)}

  <propulsion>
    <!-- JSBSim's electric engine: shaft power = throttle x its power; at idle the
         propeller windmills. {"A pusher, as the Aerosonde's." if pusher else "A tractor."} -->
    <engine file="{d.name}_motor">
      <thruster file="{d.name}_prop">
{_loc(None, prop_x, 0, 0, "        ")}
        <orient unit="DEG"><roll>0</roll><pitch>0</pitch><yaw>0</yaw></orient>
        <!-- sense 0: no reaction torque or gyroscopic moment. The inertia above is a
             trim device (prop_inertia_kg_m2), 15 times a real propeller's; its gyroscopic
             moment in a turn would be an artefact. -->
        <sense>0</sense>
      </thruster>
    </engine>
  </propulsion>

{_fcs_xml(d.elevator_rad)}

{_aero_xml(d)}
</fdm_config>
"""


def motor_xml(d: Design) -> str:
    return f"""<?xml version="1.0"?>
<!-- Written by flightsim/models/design.py. The {d.name}'s motor: {d.sources.get("motor power", "power " + DESIGN)}. -->
<electric_engine name="{d.name}_motor">
  <power unit="WATTS">{d.power_w:.1f}</power>
</electric_engine>
"""  # noqa: E501


def prop_xml(d: Design) -> str:
    """Beard & McLain's fitted propeller at this diameter: C_THRUST = CT(J), C_POWER =
    2 pi CQ(J) (JSBSim's power coefficient, P / (rho n^3 D^5))."""
    ct = [(j, PROP_CT[0] + PROP_CT[1] * j + PROP_CT[2] * j**2) for j in J_TABLE]
    cp = [(j, 2 * math.pi * (PROP_CQ[0] + PROP_CQ[1] * j + PROP_CQ[2] * j**2)) for j in J_TABLE]
    ixx = prop_inertia_kg_m2(d)

    def rows(table: list[tuple[float, float]]) -> str:
        return "\n".join(f"      {j:6.2f} {v:10.5f}" for j, v in table)

    return f"""<?xml version="1.0"?>
<!-- Written by flightsim/models/design.py. {BM_PROP}: CT = {PROP_CT[0]} + ({PROP_CT[1]}) J
     + ({PROP_CT[2]}) J^2, CQ = {PROP_CQ[0]} + {PROP_CQ[1]} J + ({PROP_CQ[2]}) J^2; its
     inertia a 1.5 s spool-up, so that JSBSim's trim converges (design.py). -->
<propeller name="{d.name}_prop">
  <ixx unit="KG*M2">{ixx:.6f}</ixx>
  <diameter unit="M">{d.prop_d_m:.4f}</diameter>
  <numblades>2</numblades>
  <constspeed>0</constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
{rows(ct)}
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
{rows(cp)}
    </tableData>
  </table>
</propeller>
"""


def full_throttle_rps(d: Design, speed_m_s: float) -> float:
    """The propeller's speed (rev/s) where it absorbs the motor's full power at
    `speed_m_s`, sea level: P = 2 pi CQ(J) rho n^3 D^5, bisected on n."""

    def absorbed(n: float) -> float:
        j = speed_m_s / (n * d.prop_d_m)
        cq = PROP_CQ[0] + PROP_CQ[1] * j + PROP_CQ[2] * j**2
        return 2 * math.pi * cq * RHO_SL * n**3 * d.prop_d_m**5

    low, high = speed_m_s / (0.7 * d.prop_d_m), 1000.0
    for _ in range(60):
        mid = (low + high) / 2
        low, high = (mid, high) if absorbed(mid) < d.power_w else (low, mid)
    return low


def prop_inertia_kg_m2(d: Design) -> float:
    """The rotating inertia (propeller and rotor): a spool-up time constant I w / (2 Q) of
    1.5 s at full throttle and cruise. JSBSim's trim marches the propeller to its steady
    state in 0.5 s steps (FGPropulsion::GetSteadyState); a real small propeller's 0.1 s
    makes that march diverge, and the trim fails."""
    omega = 2 * math.pi * full_throttle_rps(d, d.rig_speed_m_s)
    return 2 * 1.5 * d.power_w / omega**2


def files(d: Design) -> dict[Path, str]:
    """The airframe's files, by path under AIRCRAFT_DIR."""
    base = Path(d.name)
    return {
        base / f"{d.name}.xml": model_xml(d),
        base / "Engines" / f"{d.name}_motor.xml": motor_xml(d),
        base / "Engines" / f"{d.name}_prop.xml": prop_xml(d),
    }


def main() -> None:
    for design in DESIGNS:
        for relative, text in files(design).items():
            path = AIRCRAFT_DIR / relative
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(path)


if __name__ == "__main__":
    main()
