"""Reduction error: the Craig–Bampton model against the full FE model it came from.

Both are driven the same way (floor acceleration, in floor-relative coordinates, half body)
with the same supports and the same damping. The full model has no modal basis to define
modal damping on, so the comparison uses structural damping K (1 + i eta) with eta = 2 zeta,
which projects exactly onto any basis and equals modal damping zeta at each resonance.
Outputs compared: the 15 interface coordinates and the x/z displacements of the 7 sensors.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .body_fe import INTERFACES, SENSORS, rigid_floor_field


def _support_diag(supports: dict[str, tuple[float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Half-body support stiffness on the interface coordinates (x, z, pitch each)."""
    k = np.zeros(3 * len(INTERFACES))
    for name, (kx, kz, kr) in supports.items():
        i0 = 3 * INTERFACES.index(name)
        k[i0:i0 + 3] = np.array([kx, kz, kr]) / 2.0     # each half carries half
    return k


def output_rows(fe) -> sp.csr_matrix:
    """Rows selecting the compared outputs from the FE DOFs."""
    rows = [fe.G_interface]
    for s in SENSORS:
        pr = fe.point_rows(fe.sensor_nodes[s])
        rows.append(pr[[0, 2]])
    return sp.vstack(rows).tocsr()


def compare(fe, K, T, freqs_hz, eta: float, supports: dict, axis: int = 1) -> dict:
    """Responses per unit floor acceleration along `axis` (0 x, 1 z, 2 pitch)."""
    n = fe.n_dof
    k_sup = _support_diag(supports)
    G = fe.G_interface
    K_sup_fe = (G.T @ sp.diags(k_sup) @ G).tocsr()
    R = rigid_floor_field(fe)[:, axis]
    f_fe = -(fe.M @ R)
    Y = output_rows(fe)
    nt = fe.G_tie.shape[0]
    # reduced (half model) with the same supports: interface coordinates are T's first 15
    Mr, Kr = T.T @ (fe.M @ T), T.T @ (K @ T)
    Kr_sup = np.zeros_like(Kr)
    Kr_sup[:15, :15] = np.diag(k_sup)
    fr = T.T @ f_fe
    Yr = Y @ T
    full, red = [], []
    for f in freqs_hz:
        w2 = (2 * np.pi * f) ** 2
        D = (1 + 1j * eta) * K + K_sup_fe - w2 * fe.M
        A = sp.bmat([[D, fe.G_tie.T], [fe.G_tie, None]], format="csc")
        rhs = np.concatenate([f_fe, np.zeros(nt)]).astype(complex)
        u = spla.splu(A).solve(rhs)[:n]
        full.append(Y @ u)
        qr = np.linalg.solve((1 + 1j * eta) * Kr + Kr_sup - w2 * Mr, fr)
        red.append(Yr @ qr)
    full, red = np.array(full).T, np.array(red).T                 # (n_out, n_f)
    scale = np.abs(full).max(axis=1, keepdims=True)
    significant = scale[:, 0] > 1e-6 * scale.max()
    err = np.abs(red - full) / np.maximum(scale, 1e-300)
    names = [f"{i}_{a}" for i in INTERFACES for a in ("x", "z", "pitch")]
    names += [f"{s}_{a}" for s in SENSORS for a in ("x", "z")]
    per_output = {nm: float(err[j].max()) for j, nm in enumerate(names) if significant[j]}
    return {"freqs_hz": list(map(float, freqs_hz)), "max_error": float(err[significant].max()),
            "per_output": per_output, "full": full, "reduced": red, "names": names}
