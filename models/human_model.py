"""The reduced occupant as a linear second-order system and its state-space form.

Coordinates q: the 15 interface coordinates (x, z, pitch of cushion, backrest, headrest, feet,
hands, in that order; absolute, perturbations about the static equilibrium) followed by the
Craig–Bampton fixed-interface modal coordinates. Matrices are for the whole body (the half
model doubled).

Inside the FMU the feet and hands are supported on the floor (pedals, steering wheel) by
spring-dampers in x and z (rotation free: the ankle and the grip rotate, thesis Appendix B),
and an optional 'rig' ties the cushion interface to the floor (the ISO 5982 rigid seat), so the
FMU alone reproduces the apparent-mass test. This module is the Python twin of
fmus/human_body/model.c: the FMU must agree with `state_space` (tests check it).
"""
from __future__ import annotations

from dataclasses import dataclass, field, asdict

import numpy as np

from .body_fe import INTERFACES, SENSORS

CONTACTS = ("cushion", "backrest", "headrest")   # force inputs from the seat
AXES = ("x", "z", "pitch")


@dataclass
class SupportParameters:
    """Run-time parameters of the occupant FMU (all tunable).

    Pedal and wheel values are assumptions (no source in the thesis): shoe/heel-pad and grip
    stiffnesses of the order found in hand-arm and foot impedance studies; docs/human_body.md.
    """
    damping_ratio: float = 0.2          # modal damping of the body's elastic modes (-)
    pedal_stiffness: float = 2.0e5      # both feet on the pedals, x and z (N/m)
    pedal_damping: float = 400.0        # (N s/m)
    wheel_stiffness: float = 2.0e4      # both hands on the wheel rim, x and z (N/m)
    wheel_damping: float = 100.0        # (N s/m)
    rig_stiffness: float = 0.0          # cushion interface to the floor, x and z (N/m); 0 = off
    rig_damping: float = 0.0            # (N s/m)
    rig_rotational_stiffness: float = 0.0  # (N m/rad)
    rig_rotational_damping: float = 0.0    # (N m s/rad)

    def as_dict(self):
        return asdict(self)


def iso5982_rig(damping_ratio: float) -> SupportParameters:
    """The rigid-seat condition: cushion tied stiffly (first rig mode >> 20 Hz) to the floor."""
    return SupportParameters(damping_ratio=damping_ratio, rig_stiffness=2.0e8, rig_damping=2.0e4,
                             rig_rotational_stiffness=2.0e7, rig_rotational_damping=2.0e3)


@dataclass
class HumanModel:
    """Reduced whole-body model (SI units)."""
    M: np.ndarray                       # (n, n) mass
    K: np.ndarray                       # (n, n) stiffness of the body alone
    C1: np.ndarray                      # (n, n) modal damping matrix for damping ratio 1
    interface_points: dict[str, np.ndarray]   # reference points (global, m)
    support_points: dict[str, np.ndarray]     # 'pedal', 'wheel', 'rig' attachment points
    sensor_rows: dict[str, np.ndarray]        # name -> (2, n): x and z displacement rows
    gravity_load: np.ndarray                  # generalised gravity load (N)
    mode_freqs: np.ndarray                    # fixed-interface mode frequencies (Hz)
    meta: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.M.shape[0]

    def interface_index(self, name: str) -> int:
        """Index of the x coordinate of an interface (z is +1, pitch +2)."""
        return 3 * INTERFACES.index(name)

    @property
    def mass(self) -> float:
        return float(self.meta.get("fe_mass", np.nan))

    # --- names of the FMU ports (the interface contract of DESIGN.md) -----------------------
    @staticmethod
    def input_names() -> list[str]:
        names = [f"{c}_{f}" for c in CONTACTS for f in ("Fx", "Fz", "My")]
        names += ["floor_x", "floor_z", "floor_pitch", "floor_vx", "floor_vz", "floor_vpitch"]
        return names

    @staticmethod
    def output_names() -> list[str]:
        names = []
        for c in CONTACTS:
            names += [f"{c}_{a}" for a in ("x", "z", "pitch", "vx", "vz", "vpitch")]
        names += ["pedal_Fx", "pedal_Fz", "wheel_Fx", "wheel_Fz", "rig_Fx", "rig_Fz", "rig_My",
                  "floor_Fx", "floor_Fz", "floor_My"]
        for s in SENSORS:
            names += [f"{s}_ax", f"{s}_az", f"{s}_x", f"{s}_z"]
        return names

    # --- assembly -----------------------------------------------------------------------------
    def _supports(self, p: SupportParameters):
        """(name, coordinate indices, point, k, c, k_rot, c_rot) of every floor support."""
        return [
            ("pedal", self.interface_index("feet"), self.support_points["pedal"],
             p.pedal_stiffness, p.pedal_damping, 0.0, 0.0),
            ("wheel", self.interface_index("hands"), self.support_points["wheel"],
             p.wheel_stiffness, p.wheel_damping, 0.0, 0.0),
            ("rig", self.interface_index("cushion"), self.support_points["rig"],
             p.rig_stiffness, p.rig_damping, p.rig_rotational_stiffness, p.rig_rotational_damping),
        ]

    @staticmethod
    def floor_kinematics(point: np.ndarray) -> np.ndarray:
        """(3, 3) map from floor (x, z, pitch) at the mount (origin) to (x, z, pitch) at point."""
        return np.array([[1.0, 0.0, point[2]], [0.0, 1.0, -point[0]], [0.0, 0.0, 1.0]])

    def second_order(self, p: SupportParameters):
        """M q'' + C q' + K q = Bf f + Bp u_p + Bv u_v, with f the 9 contact forces and u_p, u_v
        the floor (x, z, pitch) positions and velocities at the mount."""
        n = self.n
        K = self.K.copy()
        C = p.damping_ratio * self.C1
        Bp = np.zeros((n, 3))
        Bv = np.zeros((n, 3))
        for _, i0, point, k, c, kr, cr in self._supports(p):
            L = self.floor_kinematics(point)
            kd = np.array([k, k, kr])
            cd = np.array([c, c, cr])
            for a in range(3):
                K[i0 + a, i0 + a] += kd[a]
                C[i0 + a, i0 + a] += cd[a]
                Bp[i0 + a] += kd[a] * L[a]
                Bv[i0 + a] += cd[a] * L[a]
        Bf = np.zeros((n, 9))
        for j, c in enumerate(CONTACTS):
            Bf[self.interface_index(c):self.interface_index(c) + 3, 3 * j:3 * j + 3] = np.eye(3)
        return self.M, C, K, Bf, Bp, Bv

    def state_space(self, p: SupportParameters | None = None):
        """A, B, C, D of x = [q, q'], inputs `input_names()`, outputs `output_names()`."""
        p = p or SupportParameters()
        M, C, K, Bf, Bp, Bv = self.second_order(p)
        n = self.n
        Minv = np.linalg.inv(M)
        Bu = np.hstack([Bf, Bp, Bv])                                # (n, 15)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
        B = np.vstack([np.zeros((n, Bu.shape[1])), Minv @ Bu])
        # acceleration of the generalised coordinates: qdd = Aq q + Av v + Bq u
        Aq, Av, Bq = -Minv @ K, -Minv @ C, Minv @ Bu
        rows_C, rows_D = [], []

        def out(cq=None, cv=None, d=None):
            rows_C.append(np.concatenate([np.zeros(n) if cq is None else cq,
                                          np.zeros(n) if cv is None else cv]))
            rows_D.append(np.zeros(Bu.shape[1]) if d is None else d)

        e = np.eye(n)
        for c in CONTACTS:
            i0 = self.interface_index(c)
            for a in range(3):
                out(cq=e[i0 + a])
            for a in range(3):
                out(cv=e[i0 + a])
        # load of the occupant on each support (positive = pushing it): k (q - q_floor) + c (..)
        loads = {}
        for name, i0, point, k, c, kr, cr in self._supports(p):
            L = self.floor_kinematics(point)
            kd, cd = np.array([k, k, kr]), np.array([c, c, cr])
            rows = []
            for a in range(3):
                d = np.zeros(Bu.shape[1])
                d[9:12] = -kd[a] * L[a]
                d[12:15] = -cd[a] * L[a]
                rows.append((kd[a] * e[i0 + a], cd[a] * e[i0 + a], d))
            loads[name] = (rows, point)
        for name in ("pedal", "wheel"):
            for a in (0, 1):
                out(*loads[name][0][a])
        # the rig's force ON the occupant (what a seat force plate measures)
        for cq, cv, d in loads["rig"][0]:
            out(-cq, -cv, -d)
        # total load on the floor at the mount (origin): forces and M_y = r_z F_x - r_x F_z + M
        for comp in range(3):
            acc = [np.zeros(n), np.zeros(n), np.zeros(Bu.shape[1])]
            for rows, point in loads.values():
                weights = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (point[2], -point[0], 1.0))[comp]
                for a, wgt in enumerate(weights):
                    for j in range(3):
                        acc[j] = acc[j] + wgt * rows[a][j]
            out(*acc)
        for s in SENSORS:
            Sx, Sz = self.sensor_rows[s]
            out(cq=Sx @ Aq, cv=Sx @ Av, d=Sx @ Bq)
            out(cq=Sz @ Aq, cv=Sz @ Av, d=Sz @ Bq)
            out(cq=Sx)
            out(cq=Sz)
        return A, B, np.array(rows_C), np.array(rows_D)

    def control_ss(self, p: SupportParameters | None = None):
        """python-control StateSpace with named inputs and outputs."""
        import control

        A, B, C, D = self.state_space(p)
        return control.ss(A, B, C, D, inputs=self.input_names(), outputs=self.output_names(),
                          name="human_body")

    def frequency_response(self, freqs_hz, p: SupportParameters | None = None):
        """Complex responses (n_out, n_in, n_f) of the state-space model."""
        A, B, C, D = self.state_space(p)
        out = []
        I = np.eye(A.shape[0])
        for f in np.atleast_1d(freqs_hz):
            s = 2j * np.pi * f
            out.append(C @ np.linalg.solve(s * I - A, B) + D)
        return np.moveaxis(np.array(out), 0, -1)

    def apparent_mass(self, freqs_hz, damping_ratio: float | None = None) -> np.ndarray:
        """Complex vertical apparent mass (kg) on the ISO 5982 rigid seat: rig force / floor acc."""
        zeta = self.meta.get("damping_ratio", 0.2) if damping_ratio is None else damping_ratio
        H = self.frequency_response(freqs_hz, iso5982_rig(zeta))
        i_out = self.output_names().index("rig_Fz")
        i_z, i_vz = self.input_names().index("floor_z"), self.input_names().index("floor_vz")
        w = 2 * np.pi * np.atleast_1d(freqs_hz)
        force_per_z = H[i_out, i_z] + 1j * w * H[i_out, i_vz]
        return force_per_z / (-(w**2))

    def static_seat_share(self, damping_ratio: float = 0.2) -> float:
        """Share of the body weight the rigid seat carries under gravity (rig condition)."""
        p = iso5982_rig(damping_ratio)
        _, _, K, _, _, _ = self.second_order(p)
        q = np.linalg.solve(K, self.gravity_load)
        seat_force_z = -p.rig_stiffness * q[self.interface_index("cushion") + 1]
        return float(seat_force_z / self.meta["weight"])


def reduce_body(fe, material, f_cut: float = 50.0, g: float = 9.81) -> HumanModel:
    """Craig–Bampton reduction of the half-body FE model to the whole-body HumanModel."""
    return reduce_body_with_basis(fe, material, f_cut, g)[0]


def reduce_body_with_basis(fe, material, f_cut: float = 50.0, g: float = 9.81):
    """As `reduce_body`, also returning the Craig–Bampton basis T of the half model."""
    from .reduction import craig_bampton, modal_damping_matrix

    K = fe.stiffness(material)
    cb = craig_bampton(K, fe.M, fe.G_tie, fe.G_interface, f_cut)
    M2, K2 = 2.0 * cb.M, 2.0 * cb.K              # whole body = both symmetric halves
    sensor_rows = {}
    for s, node in fe.sensor_nodes.items():
        sensor_rows[s] = np.vstack([cb.T[fe.dof(node, 0)], cb.T[fe.dof(node, 2)]])
    fe_mass = 2.0 * float(np.ones(fe.n_dof) @ (fe.M @ _unit_z(fe)))
    model = HumanModel(
        M=M2, K=K2, C1=modal_damping_matrix(M2, K2, 1.0),
        interface_points=dict(fe.interface_points),
        support_points={"pedal": fe.interface_points["feet"], "wheel": fe.interface_points["hands"],
                        "rig": fe.interface_points["cushion"]},
        sensor_rows=sensor_rows,
        gravity_load=2.0 * (cb.T.T @ fe.gravity_load(g)),
        mode_freqs=cb.mode_freqs,
        meta={"fe_mass": fe_mass, "weight": fe_mass * g, "n_fe_dof": fe.n_dof,
              "n_elements": fe.n_elements, "f_cut": f_cut},
    )
    return model, cb.T


def _unit_z(fe) -> np.ndarray:
    """Free-DOF vector of a unit rigid translation in z."""
    full = np.zeros(fe.free.size)
    full[2::3] = 1.0
    return full[fe.free]
