"""Reduced-order nonlinear plant: NREL 5 MW on the OC4-DeepCwind semi-submersible.

States (SI, radians): platform surge x, heave z, pitch theta about the SWL origin and their
rates; rotor speed Omega (one-mass drivetrain, LSS); blade pitch beta and its rate
(second-order actuator). Inputs held over a plant step: pitch command beta_c [rad] and
generator torque T_g [N m, HSS]; time series: hub wind u(t) and wave loads (waves.py).

Equations (fowt_model.md section 11, all numbers from sections 1-8):
- Rigid body about the SWL origin, q = (x, z, theta):
  (M_RB + A) q'' = F_aero + F_wave - B_lin q' - D(q') - (C_hs + K_m) q + M g z_G sin(theta) e_5,
  M_RB = [[M, 0, M z_G], [0, M, -M x_G], [M z_G, -M x_G, I_yy]] with the whole-system M =
  1.40721e7 kg, z_G = -9.89 m, x_G = -0.006 m, I_yy = 1.2686e10 kg m^2 (section 8, C; R14 total
  platform mass incl. ballast). Added mass A11, A33, A55, A15 (section 6, WAMIT via DM): the
  infinite-frequency set by default (it reproduces the OpenFAST linearisation periods 106.9 /
  17.28 / 25.45 s, section 8); the zero-frequency set is selectable (113.1 / 17.29 / 25.42 s).
- Hydrostatics C33 = 3.836e6 N/m, C55 = -3.776e8 N m/rad (R14) plus the weight term
  M g z_G sin(theta) (about +1.365e9 N m/rad linearised, section 6); mooring as the linear
  matrix K11 7.084e4, K33 1.914e4, K55 8.724e7, K15 -1.072e5 (section 7, C). The static balance
  F_0 is zero at rest (buoyancy - weight - mooring preload, section 7).
- Quadratic drag b11 3.95e5, b33 3.88e6, b55 3.70e10 (R14 Table 4-6) on the *body* velocity,
  plus a small linear damping standing in for radiation (damping ratios 0.9/1.1/1.1 %, section 6).
- Aerodynamics from the Cp/Ct table (rotor.py, clamped, no extrapolation):
  v_hub = x' + h theta' cos(theta), u_rel = u - v_hub, lambda = Omega R / u_rel,
  F_T = 0.5 rho A u_rel |u_rel| Ct, P_a = 0.5 rho A u_rel^3 Cp, Q_a = P_a / Omega;
  thrust along the pitched shaft: F_x = F_T cos(theta), F_z = -F_T sin(theta), M_y = F_T h.
  The 5 deg tilt, gyroscopic terms and tower flexibility are left out (section 11).
- Drivetrain: J Omega' = Q_a - N T_g, J = 43,702,538 kg m^2, N = 97 (section 2).
- Actuator: beta'' = w0^2 (beta_c - beta) - 2 xi w0 beta', w0 = 2 pi rad/s, xi = 0.7, with
  |beta'| <= 8 deg/s and beta in [0, 90 deg] (section 3, SL; limits from RT DISCON).
  ``pitch_actuator = "direct"`` is a host without actuator dynamics (as OpenFAST's ElastoDyn
  with ServoDyn's BPCutoff off): at the start of every plant step the blade pitch jumps to the
  command (clamped to [0, 90 deg] only, no rate limit: the controller must keep it) and is
  held over the step; the logged pitch rate is that step's jump divided by h.

Switchable flexibility (docs/plant.md; all off by default, each a PlantParams field):
- ``drivetrain='two-mass'``: rotor (LSS, J_r = 38,677,041 kg m^2) and generator (534.116 kg m^2
  on the HSS, 97^2 times that on the LSS) joined by the shaft spring K = 867,637,000 N m/rad and
  damper D = 6,215,000 N m s/rad: J_r Omega' = Q_a - K phi - D (Omega - Omega_g),
  J_g Omega_g' = K phi + D (Omega - Omega_g) - N T_g, phi' = Omega - Omega_g. The generator
  speed N Omega_g is what the turbine measures; 'rigid' keeps the one-mass J_lss (Omega_g =
  Omega).
- ``tower_fa=True``: the tower's first fore-aft mode (tower.py), one more coordinate t (tower-top
  deflection) with its modal mass, stiffness, 1 % damping and its inertia couplings with surge
  and pitch in the mass matrix; the thrust drives it (times the hub factor), the hub's velocity
  gains hub_factor t', and gravity couples it with the platform pitch (g m_x t cos(theta) on
  the pitch moment, g m_x sin(theta) on the mode).
- ``platform='fixed'``: surge, heave and pitch locked (the land-based NREL 5 MW; with the tower
  mode the land tower of tower.py is used).
- ``rotor_effective_wind=True``: the turbulent hub wind is replaced by the rotor-effective wind
  (rotor_wind.py; applied to the input series, no cost in the stepper).

Integration: classic fixed-step RK4 with the inputs' half-step samples precomputed (the
time series are sampled at h/2). The right-hand side is plain Python floats (faster than NumPy
for nine states); the table lookup is inlined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sim_python.rotor import RotorTable, load_rotor_table, rated_pitch_deg
from sim_python.tower import LAND, OC4, TowerMode, tower_mode

G = 9.80665
RPM = 60.0 / (2.0 * math.pi)  # rad/s -> rpm
DEG = 180.0 / math.pi


@dataclass(frozen=True)
class PlantParams:
    """Plant constants (units in each line; sources in the module docstring)."""

    mass: float = 1.40721e7
    """whole-system mass M [kg] (section 8)"""
    z_g: float = -9.89
    """system centre of mass height [m] (section 8)"""
    x_g: float = -0.006
    """system centre of mass x [m] (section 8)"""
    i_yy: float = 1.2686e10
    """pitch inertia about the SWL origin [kg m^2] (section 8)"""
    added_mass: str = "infinite"
    """added-mass set: 'infinite' or 'zero' frequency (section 6)"""
    c33: float = 3.836e6
    """hydrostatic heave stiffness [N/m] (R14)"""
    c55: float = -3.776e8
    """hydrostatic pitch stiffness, weight excluded [N m/rad] (R14)"""
    k11: float = 7.084e4
    """mooring surge stiffness [N/m] (section 7)"""
    k33: float = 1.914e4
    """mooring heave stiffness [N/m]"""
    k55: float = 8.724e7
    """mooring pitch stiffness [N m/rad]"""
    k15: float = -1.072e5
    """mooring surge-pitch coupling [N/rad] = [N m/m]"""
    b11: float = 3.95e5
    """quadratic surge drag [N/(m/s)^2] (R14 Table 4-6)"""
    b33: float = 3.88e6
    """quadratic heave drag [N/(m/s)^2]"""
    b55: float = 3.70e10
    """quadratic pitch drag [N m/(rad/s)^2]"""
    zeta_lin: tuple[float, float, float] = (0.009, 0.011, 0.011)
    """linear (radiation-like) damping ratios surge/heave/pitch [-] (section 6)"""
    hub_height: float = 90.0
    """hub height above SWL [m]"""
    radius: float = 63.0
    """rotor radius [m]"""
    rho_air: float = 1.225
    """air density [kg/m^3]"""
    j_lss: float = 43_702_538.0
    """drivetrain inertia on the LSS [kg m^2]"""
    gear_ratio: float = 97.0
    """gearbox ratio [-]"""
    gen_eff: float = 0.944
    """generator efficiency [-]"""
    act_w0: float = 2.0 * math.pi
    """actuator natural frequency [rad/s]"""
    act_xi: float = 0.7
    """actuator damping ratio [-]"""
    pitch_min: float = 0.0
    """pitch lower limit [rad]"""
    pitch_max: float = math.pi / 2.0
    """pitch upper limit [rad]"""
    pitch_rate_max: float = math.radians(8.0)
    """pitch rate limit [rad/s]"""
    pitch_actuator: str = "second_order"
    """'second_order' (the actuator above) or 'direct' (pitch = command, no dynamics)"""
    aero: bool = True
    """include aerodynamic loads (False: parked rotor, for free-decay tests)"""
    drivetrain: str = "rigid"
    """'rigid' (one mass, j_lss) or 'two-mass' (j_rotor, j_gen_hss, k_shaft, d_shaft)"""
    j_rotor: float = 38_677_040.613
    """rotor inertia about the LSS [kg m^2] (r-test .ED.sum, blades and hub)"""
    j_gen_hss: float = 534.116
    """generator inertia about the HSS [kg m^2] (ElastoDyn GenIner)"""
    k_shaft: float = 867_637_000.0
    """drive-shaft torsional spring, LSS [N m/rad] (ElastoDyn DTTorSpr; J09 Table 5-1)"""
    d_shaft: float = 6_215_000.0
    """drive-shaft torsional damper, LSS [N m s/rad] (ElastoDyn DTTorDmp; J09 Table 5-1)"""
    tower_fa: bool = False
    """include the tower's first fore-aft mode (tower.py)"""
    platform: str = "floating"
    """'floating' (OC4 semi: surge, heave, pitch) or 'fixed' (land-based, platform locked)"""
    rotor_effective_wind: bool = False
    """drive turbulent scenarios with the rotor-effective wind instead of the hub point"""
    aero_pitch_gain: float = 1.0
    """mis-modelling study: scale k on the rotor's aerodynamic pitch sensitivity (the input
    gain of the speed loop): the Cp/Ct tables are read at beta_ref + k (beta - beta_ref), so
    the trim at beta_ref is unchanged and d(torque)/d(beta) there is k times the table's [-]"""
    aero_pitch_ref: float = 0.0
    """beta_ref of ``aero_pitch_gain`` [deg]; a Case with aero_pitch_gain != 1 replaces 0 by the
    trim pitch at its initial wind (:func:`with_aero_pitch_ref`)"""
    gen_torque_offset: float = 0.0
    """mis-modelling study: a constant added to the generator torque the controller or the
    torque law commands [N m, HSS] (the runner applies, logs and measures the sum)"""

    def __post_init__(self) -> None:
        if self.drivetrain not in ("rigid", "two-mass"):
            raise ValueError(f"drivetrain must be 'rigid' or 'two-mass', not {self.drivetrain!r}")
        if self.platform not in ("floating", "fixed"):
            raise ValueError(f"platform must be 'floating' or 'fixed', not {self.platform!r}")
        if self.added_mass not in ("infinite", "zero"):
            raise ValueError(f"added_mass must be 'infinite' or 'zero', not {self.added_mass!r}")
        for name in ("j_lss", "j_rotor", "j_gen_hss", "k_shaft", "gear_ratio"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, not {getattr(self, name)!r}")
        if not self.d_shaft >= 0.0:
            raise ValueError(f"d_shaft must be >= 0, not {self.d_shaft!r}")
        if not self.aero_pitch_gain > 0.0:
            raise ValueError(f"aero_pitch_gain must be > 0, not {self.aero_pitch_gain!r}")

    def aero_pitch_deg(self, beta_deg: float) -> float:
        """The pitch [deg] at which the tables are read (``aero_pitch_gain``); the identity,
        bit for bit, when the gain is 1."""
        k = self.aero_pitch_gain
        return beta_deg * k + self.aero_pitch_ref * (1.0 - k)

    @property
    def floating(self) -> bool:
        """platform DOFs free"""
        return self.platform == "floating"

    def tower(self) -> TowerMode:
        """The tower's first fore-aft mode for this platform (land or OC4 tower)."""
        return tower_mode(OC4 if self.floating else LAND)

    def added(self) -> tuple[float, float, float, float]:
        """(A11, A33, A55, A15) [kg, kg, kg m^2, kg m] of the selected set (section 6)."""
        if self.added_mass == "infinite":
            return 6.487e6, 1.4699e7, 7.211e9, -8.511e7
        if self.added_mass == "zero":
            return 8.740e6, 1.4987e7, 7.627e9, -1.0758e8
        raise ValueError(f"added_mass must be 'infinite' or 'zero', not {self.added_mass!r}")

    def mass_matrix(self) -> np.ndarray:
        """(M_RB + A) for q = (x, z, theta)."""
        a11, a33, a55, a15 = self.added()
        m = self.mass
        return np.array([
            [m + a11, 0.0, m * self.z_g + a15],
            [0.0, m + a33, -m * self.x_g],
            [m * self.z_g + a15, -m * self.x_g, self.i_yy + a55],
        ])

    def stiffness_matrix(self) -> np.ndarray:
        """Linearised restoring matrix incl. the weight term -M g z_G and the mooring."""
        k55 = self.c55 + self.k55 - self.mass * G * self.z_g
        return np.array([
            [self.k11, 0.0, self.k15],
            [0.0, self.c33 + self.k33, 0.0],
            [self.k15, 0.0, k55],
        ])


def with_aero_pitch_ref(p: PlantParams, wind: float) -> PlantParams:
    """``p`` with ``aero_pitch_ref`` = the trim pitch at ``wind`` [deg] when ``aero_pitch_gain``
    != 1 and no reference was given (0), so that the scaled sensitivity leaves that trim as it
    is; ``p`` itself otherwise."""
    if p.aero_pitch_gain == 1.0 or p.aero_pitch_ref != 0.0:
        return p
    nominal = Plant(replace(p, aero_pitch_gain=1.0))
    return replace(p, aero_pitch_ref=math.degrees(nominal.trim(wind).pitch))


def structural_matrices(p: PlantParams) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(M, K, dof names) of the free structural DOFs, linearised about the undisplaced state.

    Floating: (surge, heave, pitch) plus 'tower' when ``tower_fa``; fixed: only 'tower' (or
    nothing). M includes the tower mode's inertia couplings, K its gravity coupling -g m_x
    with pitch (the stepper's terms, linearised).
    """
    names: list[str] = []
    if p.floating:
        names = ["surge", "heave", "pitch"]
    if p.tower_fa:
        names.append("tower")
    n = len(names)
    m = np.zeros((n, n))
    k = np.zeros((n, n))
    if p.floating:
        m[:3, :3] = p.mass_matrix()
        k[:3, :3] = p.stiffness_matrix()
    if p.tower_fa:
        tw = p.tower()
        i = n - 1
        m[i, i] = tw.modal_mass
        k[i, i] = tw.modal_stiffness
        if p.floating:
            m[0, i] = m[i, 0] = tw.m_x
            m[2, i] = m[i, 2] = tw.m_theta
            k[2, i] = k[i, 2] = -G * tw.m_x
    return m, k, names


def natural_periods(p: PlantParams) -> tuple[float, float, float]:
    """Undamped rigid-body periods [s] (surge-like, heave, pitch-like) from M^-1 K."""
    ev = np.linalg.eigvals(np.linalg.solve(p.mass_matrix(), p.stiffness_matrix()))
    periods = sorted((2.0 * math.pi / math.sqrt(v.real) for v in ev), reverse=True)
    return periods[0], periods[2], periods[1]


@dataclass
class PlantState:
    """Plant state (SI, radians)."""

    x: float = 0.0
    z: float = 0.0
    theta: float = 0.0
    xd: float = 0.0
    zd: float = 0.0
    thetad: float = 0.0
    omega: float = 12.1 / RPM
    beta: float = 0.0
    betad: float = 0.0
    omega_gen: float = math.nan
    """generator speed on the LSS [rad/s] (two-mass drivetrain; NaN: equal to omega)"""
    twist: float = 0.0
    """drive-shaft twist [rad] (two-mass drivetrain)"""
    tower: float = 0.0
    """tower-top fore-aft deflection [m] (tower mode)"""
    towerd: float = 0.0
    """its rate [m/s]"""

    def __post_init__(self) -> None:
        if math.isnan(self.omega_gen):
            self.omega_gen = self.omega

    def as_list(self) -> list[float]:
        """The stepper's state list: indices 0-8 as before, 9 omega_gen, 10 twist,
        11 tower, 12 towerd."""
        return [self.x, self.z, self.theta, self.xd, self.zd, self.thetad, self.omega,
                self.beta, self.betad, self.omega_gen, self.twist, self.tower, self.towerd]

    @classmethod
    def from_list(cls, s: list[float]) -> "PlantState":
        return cls(*[float(v) for v in s])


@dataclass(frozen=True)
class Trim:
    """Steady operating point at a constant wind."""

    wind: float
    omega: float
    pitch: float
    thrust: float
    power: float
    gen_torque: float
    state: PlantState = field(compare=False)


class Plant:
    """The FOWT plant with a fast RK4 step.

    ``wind``, ``fx``, ``fz``, ``my`` are input series sampled every h/2 (h = plant step),
    covering at least the simulated time; index 2k is t = k h.
    """

    def __init__(self, params: PlantParams | None = None, table: RotorTable | None = None):
        self.p = params or PlantParams()
        self.table = table or load_rotor_table()
        p = self.p
        # M^-1 on (surge, heave, pitch, tower), rows and columns of locked DOFs zero, so that
        # their accelerations vanish and their forces reach nothing.
        m, _, names = structural_matrices(p)
        index = {"surge": 0, "heave": 1, "pitch": 2, "tower": 3}
        minv4 = np.zeros((4, 4))
        if names:
            inv = np.linalg.inv(m)
            for i, a in enumerate(names):
                for j, b in enumerate(names):
                    minv4[index[a], index[b]] = inv[i, j]
        self._minv = [float(v) for v in minv4.ravel()]
        k = p.stiffness_matrix()
        mdiag = np.diag(p.mass_matrix())
        kd = np.diag(k)
        self._blin = [2.0 * zt * math.sqrt(kk * mm)
                      for zt, kk, mm in zip(p.zeta_lin, kd, mdiag)]

    # -- steady state ---------------------------------------------------------------------
    def aero(self, u_rel: float, omega: float, beta: float) -> tuple[float, float]:
        """(thrust [N], aerodynamic power [W]) from the table at relative wind ``u_rel``."""
        p = self.p
        u = max(u_rel, 0.1)
        tsr = omega * p.radius / u
        bdeg = p.aero_pitch_deg(beta * DEG)
        q = 0.5 * p.rho_air * math.pi * p.radius ** 2
        return (q * u * u * self.table.ct_at(tsr, bdeg),
                q * u ** 3 * self.table.cp_at(tsr, bdeg))

    def static_deflection(self, thrust: float) -> tuple[float, float, float, float]:
        """Static (surge, heave, pitch, tower-top deflection) [m, m, rad, m] under a steady
        thrust (Newton on the stepper's nonlinear restoring terms; locked DOFs stay 0)."""
        p = self.p
        if not p.tower_fa:
            if not p.floating:
                return 0.0, 0.0, 0.0, 0.0
            x, z, th = self._static_rigid(thrust)
            return x, z, th, 0.0
        tw = p.tower()
        chi, ktt, gmx = tw.hub_factor, tw.modal_stiffness, G * tw.m_x
        if not p.floating:
            return 0.0, 0.0, 0.0, thrust * chi / ktt
        k33c, k55h, mgz = p.c33 + p.k33, p.c55 + p.k55, p.mass * G * p.z_g
        x = z = th = t = 0.0
        for _ in range(40):
            c, sn = math.cos(th), math.sin(th)
            r = np.array([
                thrust * c - p.k11 * x - p.k15 * th,
                -thrust * sn - k33c * z,
                thrust * p.hub_height - k55h * th + mgz * sn - p.k15 * x + gmx * t * c,
                thrust * chi - ktt * t + gmx * sn,
            ])
            jac = np.array([
                [-p.k11, 0.0, -thrust * sn - p.k15, 0.0],
                [0.0, -k33c, -thrust * c, 0.0],
                [-p.k15, 0.0, -k55h + mgz * c - gmx * t * sn, gmx * c],
                [0.0, 0.0, gmx * c, -ktt],
            ])
            dx = np.linalg.solve(jac, -r)
            x, z, th, t = x + dx[0], z + dx[1], th + dx[2], t + dx[3]
            if abs(dx).max() < 1e-13:
                break
        return float(x), float(z), float(th), float(t)

    def static_offsets(self, thrust: float) -> tuple[float, float, float]:
        """Static (surge, heave, pitch) [m, m, rad] under a steady thrust (Newton, nonlinear)."""
        return self.static_deflection(thrust)[:3]

    def _static_rigid(self, thrust: float) -> tuple[float, float, float]:
        p = self.p
        x = z = th = 0.0
        for _ in range(30):
            rx = thrust * math.cos(th) - p.k11 * x - p.k15 * th
            rz = -thrust * math.sin(th) - (p.c33 + p.k33) * z
            rt = (thrust * p.hub_height - (p.c55 + p.k55) * th
                  + p.mass * G * p.z_g * math.sin(th) - p.k15 * x)
            jac = np.array([
                [-p.k11, 0.0, -thrust * math.sin(th) - p.k15],
                [0.0, -(p.c33 + p.k33), -thrust * math.cos(th)],
                [-p.k15, 0.0, -(p.c55 + p.k55) + p.mass * G * p.z_g * math.cos(th)],
            ])
            dx = np.linalg.solve(jac, -np.array([rx, rz, rt]))
            x, z, th = x + dx[0], z + dx[1], th + dx[2]
            if abs(dx).max() < 1e-12:
                break
        return float(x), float(z), float(th)

    def trim(self, wind: float, omega_rated: float = 12.1 / RPM,
             gen_torque_rated: float = 43_093.55) -> Trim:
        """Above-rated operating point: rated speed and torque, pitch from the table, static
        platform offsets and tower deflection, shaft twist carrying the aerodynamic torque."""
        p = self.p
        power = p.gear_ratio * gen_torque_rated * omega_rated
        beta_table = rated_pitch_deg(self.table, wind, omega_rated, power, p.radius, p.rho_air)
        beta = math.radians(p.aero_pitch_ref + (beta_table - p.aero_pitch_ref) / p.aero_pitch_gain)
        thrust, pa = self.aero(wind, omega_rated, beta)
        x, z, th, t = self.static_deflection(thrust)
        twist = pa / omega_rated / p.k_shaft if p.drivetrain == "two-mass" else 0.0
        st = PlantState(x=x, z=z, theta=th, omega=omega_rated, beta=beta, twist=twist, tower=t)
        return Trim(wind, omega_rated, beta, thrust, pa, gen_torque_rated, st)

    # -- dynamics -------------------------------------------------------------------------
    def make_stepper(self, h: float, wind: list[float], fx: list[float], fz: list[float],
                     my: list[float]):
        """Return ``step(s, k, beta_c, tg) -> None``: one RK4 step of length h in place.

        ``s`` is the 13-element state list (PlantState.as_list); ``k`` the step index
        (t = k h); inputs are read at half-step indices 2k, 2k+1, 2k+2.
        """
        p = self.p
        (m00, m01, m02, m03, m10, m11, m12, m13,
         m20, m21, m22, m23, m30, m31, m32, m33) = self._minv
        c1, c3, c5 = self._blin
        k11, k15, k33c, k55h = p.k11, p.k15, p.c33 + p.k33, p.c55 + p.k55
        mgz = p.mass * G * p.z_g
        b11, b33, b55 = p.b11, p.b33, p.b55
        hub = p.hub_height
        rad = p.radius
        qa = 0.5 * p.rho_air * math.pi * rad * rad
        inv_j = 1.0 / p.j_lss
        ngear = p.gear_ratio
        two_mass = p.drivetrain == "two-mass"
        inv_jr = 1.0 / p.j_rotor
        inv_jg = 1.0 / (p.j_gen_hss * ngear * ngear)
        ksh, dsh = p.k_shaft, p.d_shaft
        if p.tower_fa:
            tw = p.tower()
            chi, ktt, ctt = tw.hub_factor, tw.modal_stiffness, tw.modal_damping
            gmx = G * tw.m_x if p.floating else 0.0
        else:
            chi = ktt = ctt = gmx = 0.0
        w02 = p.act_w0 ** 2
        c2w = 2.0 * p.act_xi * p.act_w0
        bmin, bmax, rmax = p.pitch_min, p.pitch_max, p.pitch_rate_max
        if p.pitch_actuator not in ("second_order", "direct"):
            raise ValueError("pitch_actuator must be 'second_order' or 'direct', "
                             f"not {p.pitch_actuator!r}")
        direct = p.pitch_actuator == "direct"
        t0, dtsr, p0, dp, nt, npch = self.table.grid
        cpf, ctf = self.table.flat_tables()
        nt1 = nt - 1.0
        np1 = npch - 1.0
        nt2 = nt - 2
        np2 = npch - 2
        inv_dtsr = 1.0 / dtsr
        inv_dp = 1.0 / dp
        deg = DEG * p.aero_pitch_gain  # the tables at beta_ref + k (beta - beta_ref) (k = 1: beta)
        deg0 = p.aero_pitch_ref * (1.0 - p.aero_pitch_gain)
        aero_on = p.aero
        cos = math.cos
        floor = math.floor
        sin = math.sin
        h2 = 0.5 * h
        h6 = h / 6.0

        def rhs(x, z, th, xd, zd, thd, om, b, bd, og, ph, tq, tqd, u, fwx, fwz, mwy, bc, tg):
            cth = cos(th)
            sth = sin(th)  # once: the heave force, the weight and the tower's gravity term use it
            if aero_on:
                ur = u - xd - hub * thd * cth - chi * tqd
                if ur < 0.1:
                    ur = 0.1
                omc = om if om > 1e-3 else 1e-3
                ft = (omc * rad / ur - t0) * inv_dtsr
                fp = (b * deg + deg0 - p0) * inv_dp
                ft = 0.0 if ft < 0.0 else (nt1 if ft > nt1 else ft)
                fp = 0.0 if fp < 0.0 else (np1 if fp > np1 else fp)
                i = floor(ft)  # ft, fp >= 0 (or NaN, which both reject): int() truncates the same, slower
                if i > nt2:
                    i = nt2
                j = floor(fp)
                if j > np2:
                    j = np2
                a = ft - i
                bb = fp - j
                kk = i * npch + j
                k2 = kk + npch
                a1 = 1.0 - a
                b1 = 1.0 - bb
                cp = (a1 * (b1 * cpf[kk] + bb * cpf[kk + 1])
                      + a * (b1 * cpf[k2] + bb * cpf[k2 + 1]))
                ct = (a1 * (b1 * ctf[kk] + bb * ctf[kk + 1])
                      + a * (b1 * ctf[k2] + bb * ctf[k2 + 1]))
                qu2 = qa * ur * ur
                thrust = qu2 * ct
                qaero = qu2 * ur * cp / omc
            else:
                thrust = 0.0
                qaero = 0.0
            fxx = (thrust * cth - k11 * x - k15 * th - (b11 * abs(xd) + c1) * xd + fwx)
            fzz = (-thrust * sth - k33c * z - (b33 * abs(zd) + c3) * zd + fwz)
            myy = (thrust * hub - k55h * th + mgz * sth - k15 * x
                   - (b55 * abs(thd) + c5) * thd + mwy) + gmx * tq * cth
            fqq = thrust * chi - ktt * tq - ctt * tqd + gmx * sth
            xdd = m00 * fxx + m01 * fzz + m02 * myy + m03 * fqq
            zdd = m10 * fxx + m11 * fzz + m12 * myy + m13 * fqq
            thdd = m20 * fxx + m21 * fzz + m22 * myy + m23 * fqq
            tqdd = m30 * fxx + m31 * fzz + m32 * myy + m33 * fqq
            if two_mass:
                tsh = ksh * ph + dsh * (om - og)
                omd = (qaero - tsh) * inv_jr
                ogd = (tsh - ngear * tg) * inv_jg
                phd = om - og
            else:
                omd = (qaero - ngear * tg) * inv_j
                ogd = omd
                phd = 0.0
            bdd = w02 * (bc - b) - c2w * bd
            # Limits: no acceleration beyond the rate limit, no rate beyond the stops.
            if (bd >= rmax and bdd > 0.0) or (bd <= -rmax and bdd < 0.0):
                bdd = 0.0
            if (b >= bmax and bd > 0.0) or (b <= bmin and bd < 0.0):
                bdv = 0.0
                if (b >= bmax and bdd > 0.0) or (b <= bmin and bdd < 0.0):
                    bdd = 0.0
            else:
                bdv = bd
            return xd, zd, thd, xdd, zdd, thdd, omd, bdv, bdd, ogd, phd, tqd, tqdd

        def step(s: list[float], k: int, bc: float, tg: float) -> None:
            i0 = 2 * k
            if direct:
                bn = bmin if bc < bmin else (bmax if bc > bmax else bc)
                s[8] = 0.0
                direct_rate = (bn - s[7]) / h
                s[7] = bn
            x, z, th, xd, zd, thd, om, b, bd, og, ph, tq, tqd = s
            u0, u1, u2 = wind[i0], wind[i0 + 1], wind[i0 + 2]
            a0, a1_, a2 = fx[i0], fx[i0 + 1], fx[i0 + 2]
            z0, z1, z2 = fz[i0], fz[i0 + 1], fz[i0 + 2]
            y0, y1, y2 = my[i0], my[i0 + 1], my[i0 + 2]
            (k1_0, k1_1, k1_2, k1_3, k1_4, k1_5, k1_6, k1_7, k1_8, k1_9, k1_10, k1_11, k1_12) = rhs(
                x, z, th, xd, zd, thd, om, b, bd, og, ph, tq, tqd, u0, a0, z0, y0, bc, tg)
            (k2_0, k2_1, k2_2, k2_3, k2_4, k2_5, k2_6, k2_7, k2_8, k2_9, k2_10, k2_11, k2_12) = rhs(
                x + h2 * k1_0, z + h2 * k1_1, th + h2 * k1_2, xd + h2 * k1_3, zd + h2 * k1_4,
                thd + h2 * k1_5, om + h2 * k1_6, b + h2 * k1_7, bd + h2 * k1_8, og + h2 * k1_9,
                ph + h2 * k1_10, tq + h2 * k1_11, tqd + h2 * k1_12, u1, a1_, z1, y1, bc, tg)
            (k3_0, k3_1, k3_2, k3_3, k3_4, k3_5, k3_6, k3_7, k3_8, k3_9, k3_10, k3_11, k3_12) = rhs(
                x + h2 * k2_0, z + h2 * k2_1, th + h2 * k2_2, xd + h2 * k2_3, zd + h2 * k2_4,
                thd + h2 * k2_5, om + h2 * k2_6, b + h2 * k2_7, bd + h2 * k2_8, og + h2 * k2_9,
                ph + h2 * k2_10, tq + h2 * k2_11, tqd + h2 * k2_12, u1, a1_, z1, y1, bc, tg)
            (k4_0, k4_1, k4_2, k4_3, k4_4, k4_5, k4_6, k4_7, k4_8, k4_9, k4_10, k4_11, k4_12) = rhs(
                x + h * k3_0, z + h * k3_1, th + h * k3_2, xd + h * k3_3, zd + h * k3_4,
                thd + h * k3_5, om + h * k3_6, b + h * k3_7, bd + h * k3_8, og + h * k3_9,
                ph + h * k3_10, tq + h * k3_11, tqd + h * k3_12, u2, a2, z2, y2, bc, tg)
            s[0] = x + h6 * (k1_0 + 2.0 * (k2_0 + k3_0) + k4_0)
            s[1] = z + h6 * (k1_1 + 2.0 * (k2_1 + k3_1) + k4_1)
            s[2] = th + h6 * (k1_2 + 2.0 * (k2_2 + k3_2) + k4_2)
            s[3] = xd + h6 * (k1_3 + 2.0 * (k2_3 + k3_3) + k4_3)
            s[4] = zd + h6 * (k1_4 + 2.0 * (k2_4 + k3_4) + k4_4)
            s[5] = thd + h6 * (k1_5 + 2.0 * (k2_5 + k3_5) + k4_5)
            s[6] = om + h6 * (k1_6 + 2.0 * (k2_6 + k3_6) + k4_6)
            s[9] = og + h6 * (k1_9 + 2.0 * (k2_9 + k3_9) + k4_9)
            s[10] = ph + h6 * (k1_10 + 2.0 * (k2_10 + k3_10) + k4_10)
            s[11] = tq + h6 * (k1_11 + 2.0 * (k2_11 + k3_11) + k4_11)
            s[12] = tqd + h6 * (k1_12 + 2.0 * (k2_12 + k3_12) + k4_12)
            if direct:
                s[8] = direct_rate
                return
            bn = b + h6 * (k1_7 + 2.0 * (k2_7 + k3_7) + k4_7)
            bdn = bd + h6 * (k1_8 + 2.0 * (k2_8 + k3_8) + k4_8)
            # Hard stops after the step (RK4 can overshoot a limit by O(h^2)).
            if bdn > rmax:
                bdn = rmax
            elif bdn < -rmax:
                bdn = -rmax
            if bn > bmax:
                bn = bmax
                if bdn > 0.0:
                    bdn = 0.0
            elif bn < bmin:
                bn = bmin
                if bdn < 0.0:
                    bdn = 0.0
            s[7] = bn
            s[8] = bdn

        return step

    def loads(self, s: list[float], u: float) -> tuple[float, float, float]:
        """(thrust [N], aerodynamic power [W], aerodynamic torque [N m]) at state ``s``."""
        x, z, th, xd, zd, thd, om, b, bd = s[:9]
        ur = u - xd - self.p.hub_height * thd * math.cos(th)
        if self.p.tower_fa and len(s) > 12:
            ur -= self.p.tower().hub_factor * s[12]
        thrust, pa = self.aero(ur, max(om, 1e-3), b)
        return thrust, pa, pa / max(om, 1e-3)

    def load_series(self, wind: np.ndarray, surge_rate: np.ndarray, pitch: np.ndarray,
                    pitch_rate: np.ndarray, tower_rate: np.ndarray, omega: np.ndarray,
                    beta: np.ndarray, twist: np.ndarray, gen_omega: np.ndarray) -> dict[str, np.ndarray]:
        """The loads the stepper computes, at logged states (arrays, SI, radians): the rotor
        thrust [N] as the right-hand side has it (relative wind, clamps and table as there), and
        with the two-mass drivetrain the low-speed shaft torque K phi + D (Omega - Omega_g) [N m]
        (the rigid drivetrain has no shaft coordinate, so no shaft torque)."""
        p = self.p
        out: dict[str, np.ndarray] = {}
        if p.aero:
            ur = wind - surge_rate - p.hub_height * pitch_rate * np.cos(pitch)
            if p.tower_fa:
                ur = ur - self.p.tower().hub_factor * tower_rate
            ur = np.maximum(ur, 0.1)
            tsr = np.maximum(omega, 1e-3) * p.radius / ur
            ct = self.table.ct_series(tsr, beta * DEG * p.aero_pitch_gain + p.aero_pitch_ref * (1.0 - p.aero_pitch_gain))
            out["rotor_thrust_n"] = 0.5 * p.rho_air * math.pi * p.radius ** 2 * ur * ur * ct
        else:
            out["rotor_thrust_n"] = np.zeros_like(wind)
        if p.drivetrain == "two-mass":
            out["shaft_torque_nm"] = p.k_shaft * twist + p.d_shaft * (omega - gen_omega)
        return out
