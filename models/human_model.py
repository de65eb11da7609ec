"""The reduced occupant as a linear second-order system and its state-space form.

Coordinates q: the 15 interface coordinates (x, z, pitch of cushion, backrest, headrest, feet,
hands, in that order; perturbations about the static equilibrium) followed by the
Craig–Bampton fixed-interface modal coordinates. Matrices are for the whole body (the half
model doubled).

The states are taken relative to the floor's rigid motion: q = q_rel + Q u_floor, where Q maps
the floor (x, z, pitch at the seat mount) to the rigid motion of every interface (the
Craig–Bampton constraint modes carry rigid motion exactly, so K Q = 0). Then

    M q_rel'' + C q_rel' + K_tot q_rel = Bf f - M Q a_floor

and the floor enters the dynamics only through its acceleration. This matters because the
supports are stiff: with absolute states, a floor position held over a communication step would
put a force error k v h / 2 into every support spring.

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


@dataclass
class SupportParameters:
    """Run-time parameters of the occupant FMU (all tunable).

    Pedal and wheel values are assumptions (no source in the thesis): shoe/heel-pad and grip
    stiffnesses of the order found in hand-arm and foot impedance studies; docs/human_body.md.
    """
    damping_ratio: float = 0.2          # modal damping of the body's elastic modes (-)
    stiffness_damping: float = 0.0      # stiffness-proportional tissue damping beta (s): C += beta K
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


def iso5982_rig(damping_ratio: float, stiffness_damping: float = 0.0) -> SupportParameters:
    """The rigid-seat condition: cushion tied stiffly (first rig mode >> 20 Hz) to the floor."""
    return SupportParameters(damping_ratio=damping_ratio, stiffness_damping=stiffness_damping,
                             rig_stiffness=2.0e8, rig_damping=2.0e4,
                             rig_rotational_stiffness=2.0e7, rig_rotational_damping=2.0e3)


@dataclass
class HumanModel:
    """Reduced whole-body model (SI units)."""
    M: np.ndarray                       # (n, n) mass
    K: np.ndarray                       # (n, n) stiffness of the body alone
    C1: np.ndarray                      # (n, n) modal damping matrix for damping ratio 1
    interface_points: dict[str, np.ndarray]   # reference points (global, m); the supports
                                              # (pedal, wheel, rig) attach at feet, hands, cushion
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
        names += ["floor_x", "floor_z", "floor_pitch", "floor_vx", "floor_vz", "floor_vpitch",
                  "floor_ax", "floor_az", "floor_apitch"]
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
            ("pedal", self.interface_index("feet"), self.interface_points["feet"],
             p.pedal_stiffness, p.pedal_damping, 0.0, 0.0),
            ("wheel", self.interface_index("hands"), self.interface_points["hands"],
             p.wheel_stiffness, p.wheel_damping, 0.0, 0.0),
            ("rig", self.interface_index("cushion"), self.interface_points["cushion"],
             p.rig_stiffness, p.rig_damping, p.rig_rotational_stiffness, p.rig_rotational_damping),
        ]

    @staticmethod
    def floor_kinematics(point: np.ndarray) -> np.ndarray:
        """(3, 3) map from floor (x, z, pitch) at the mount (origin) to (x, z, pitch) at point."""
        return np.array([[1.0, 0.0, point[2]], [0.0, 1.0, -point[0]], [0.0, 0.0, 1.0]])

    def rigid_floor_map(self) -> np.ndarray:
        """Q (n, 3): the coordinates of the whole body moving rigidly with the floor."""
        Q = np.zeros((self.n, 3))
        for name in INTERFACES:
            i0 = self.interface_index(name)
            Q[i0:i0 + 3] = self.floor_kinematics(self.interface_points[name])
        return Q

    def second_order(self, p: SupportParameters):
        """M q_rel'' + C q_rel' + K q_rel = Bf f + Ba a_floor (relative coordinates), with f the
        9 contact forces and a_floor the floor (x, z, pitch) accelerations at the mount."""
        K = self.K.copy()
        C = p.damping_ratio * self.C1 + p.stiffness_damping * self.K
        for _, i0, _, k, c, kr, cr in self._supports(p):
            for a, (ka, ca) in enumerate(((k, c), (k, c), (kr, cr))):
                K[i0 + a, i0 + a] += ka
                C[i0 + a, i0 + a] += ca
        Bf = np.zeros((self.n, 9))
        for j, c in enumerate(CONTACTS):
            Bf[self.interface_index(c):self.interface_index(c) + 3, 3 * j:3 * j + 3] = np.eye(3)
        Ba = -self.M @ self.rigid_floor_map()
        return self.M, C, K, Bf, Ba

    def state_space(self, p: SupportParameters | None = None):
        """A, B, C, D of x = [q_rel, q_rel'], inputs `input_names()`, outputs `output_names()`."""
        p = p or SupportParameters()
        M, C, K, Bf, Ba = self.second_order(p)
        n, nu = self.n, len(self.input_names())
        F, POS, VEL, ACC = slice(0, 9), slice(9, 12), slice(12, 15), slice(15, 18)
        Minv = np.linalg.inv(M)
        Bu = np.zeros((n, nu))
        Bu[:, F], Bu[:, ACC] = Bf, Ba
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
        B = np.vstack([np.zeros((n, nu)), Minv @ Bu])
        Q = self.rigid_floor_map()
        rows_C, rows_D = [], []

        def out(cq=None, cv=None, d=None):
            rows_C.append(np.concatenate([np.zeros(n) if cq is None else cq,
                                          np.zeros(n) if cv is None else cv]))
            rows_D.append(np.zeros(nu) if d is None else d)

        def floor_part(sl, row):
            d = np.zeros(nu)
            d[sl] = row
            return d

        e = np.eye(n)
        for c in CONTACTS:                      # absolute motion = relative + rigid floor
            i0 = self.interface_index(c)
            for a in range(3):
                out(cq=e[i0 + a], d=floor_part(POS, Q[i0 + a]))
            for a in range(3):
                out(cv=e[i0 + a], d=floor_part(VEL, Q[i0 + a]))
        # load of the occupant on each support (positive = pushing it): k q_rel + c q_rel'
        loads = {}
        for name, i0, point, k, c, kr, cr in self._supports(p):
            rows = [(ka * e[i0 + a], ca * e[i0 + a])
                    for a, (ka, ca) in enumerate(((k, c), (k, c), (kr, cr)))]
            loads[name] = (rows, point)
        for name in ("pedal", "wheel"):
            for a in (0, 1):
                out(*loads[name][0][a])
        for cq, cv in loads["rig"][0]:          # the rig's force ON the occupant
            out(-cq, -cv)
        # total load on the floor at the mount (origin): forces and M_y = r_z F_x - r_x F_z + M
        for comp in range(3):
            acc_q, acc_v = np.zeros(n), np.zeros(n)
            for rows, point in loads.values():
                weights = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (point[2], -point[0], 1.0))[comp]
                for a, wgt in enumerate(weights):
                    acc_q = acc_q + wgt * rows[a][0]
                    acc_v = acc_v + wgt * rows[a][1]
            out(acc_q, acc_v)
        # sensors: absolute acceleration = S (q_rel'' + Q a_floor) = S M^-1 (Bf f - C v - K q)
        for s in SENSORS:
            for S in self.sensor_rows[s]:
                out(cq=-S @ Minv @ K, cv=-S @ Minv @ C, d=np.concatenate(
                    [S @ Minv @ Bf, np.zeros(nu - 9)]))
            for S in self.sensor_rows[s]:
                out(cq=S, d=floor_part(POS, S @ Q))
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

    def apparent_mass(self, freqs_hz, damping_ratio: float | None = None,
                      stiffness_damping: float | None = None) -> np.ndarray:
        """Complex vertical apparent mass (kg) on the ISO 5982 rigid seat: rig force / floor acc."""
        zeta = self.meta.get("damping_ratio", 0.2) if damping_ratio is None else damping_ratio
        beta = self.meta.get("stiffness_damping", 0.0) if stiffness_damping is None else stiffness_damping
        H = self.frequency_response(freqs_hz, iso5982_rig(zeta, beta))
        return H[self.output_names().index("rig_Fz"), self.input_names().index("floor_az")]

    def static_seat_share(self, damping_ratio: float = 0.2) -> float:
        """Share of the body weight the rigid seat carries under gravity (rig condition)."""
        p = iso5982_rig(damping_ratio)
        _, _, K, _, _ = self.second_order(p)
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
        sensor_rows=sensor_rows,
        gravity_load=2.0 * (cb.T.T @ fe.gravity_load(g)),
        mode_freqs=cb.mode_freqs,
        meta={"fe_mass": fe_mass, "weight": fe_mass * g, "n_fe_dof": fe.n_dof,
              "n_residual_vectors": cb.n_residual,
              "n_elements": fe.n_elements, "f_cut": f_cut},
    )
    return model, cb.T


def _unit_z(fe) -> np.ndarray:
    """Free-DOF vector of a unit rigid translation in z."""
    full = np.zeros(fe.free.size)
    full[2::3] = 1.0
    return full[fe.free]
