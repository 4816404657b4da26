"""Topology and linear assembly of the 44-DOF model (MODEL.md sections 1-3).

Everything here is a pure function of ModelParams returning numpy arrays:
DOF and mesh names, the mass vector, the 10x44 mesh matrix G (delta = G q - e),
support and shaft stiffness, the mean stiffness K, the rigid-rotation vector phi,
the torque input maps and the mesh phase angles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import ModelParams

N_DOF = 44
N_MESH = 10
GEAR_NAMES = ("left_input", "right_input", "left_idler", "right_idler", "tail",
              "upper_face_gear", "lower_face_gear")
PINIONS = (0, 1, 2, 3, 4)          # gear indices 0..4 are gears 1..5
UPPER, LOWER = 5, 6                 # gear indices of the face gears (gears 6, 7)
SHAFT_NAMES = ("left_input_shaft", "right_input_shaft")
_AXES = ("x", "y", "z", "theta_x", "theta_y", "theta_z")
DOF_NAMES = tuple(f"{g}.{a}" for g in GEAR_NAMES for a in _AXES) + \
    ("left_input_shaft.theta", "right_input_shaft.theta")
MESH_IDS = (61, 62, 63, 64, 65, 71, 72, 73, 74, 75)
MESH_NAMES = ("left_input_upper", "right_input_upper", "left_idler_upper",
              "right_idler_upper", "tail_upper", "left_input_lower",
              "right_input_lower", "left_idler_lower", "right_idler_lower",
              "tail_lower")
LSC_NAMES = ("face_gears_left", "face_gears_right", "input_gears", "idlers")
SHAFT_DOF = (42, 43)


def dof(gear: int, axis: str) -> int:
    """Index of DOF `axis` (x, y, z, theta_x, theta_y, theta_z) of gear index 0..6."""
    return 6 * gear + _AXES.index(axis)


def mesh_pinion(i: int) -> int:
    """Pinion gear index (0..4) of mesh i (0..9)."""
    return i % 5


def mesh_face_gear(i: int) -> int:
    """Face gear index (UPPER or LOWER) of mesh i (0..9)."""
    return UPPER if i < 5 else LOWER


TRANSLATION_DOFS = tuple(dof(g, a) for g in range(7) for a in ("x", "y", "z"))
TORSION_DOFS = tuple(dof(g, "theta_z") for g in range(7)) + SHAFT_DOF
TILT_DOFS = tuple(dof(g, a) for g in range(7) for a in ("theta_x", "theta_y"))


def mass_vector(p: ModelParams) -> np.ndarray:
    """Diagonal of M, (44,), kg or kg m^2."""
    ine = p.inertia
    m = np.empty(N_DOF)
    for g in range(7):
        pin = g < 5
        mass = ine.pinion_mass_kg if pin else ine.face_gear_mass_kg
        tilt = ine.pinion_tilt_kg_m2 if pin else ine.face_gear_tilt_kg_m2
        polar = ine.pinion_polar_kg_m2 if pin else ine.face_gear_polar_kg_m2
        m[6 * g:6 * g + 6] = (mass, mass, mass, tilt, tilt, polar)
    m[SHAFT_DOF[0]] = m[SHAFT_DOF[1]] = ine.input_shaft_polar_kg_m2
    return m


def support_stiffness(p: ModelParams) -> np.ndarray:
    """Diagonal bearing stiffness per DOF, (44,), N/m (zero on rotations)."""
    s = p.support
    k = np.zeros(N_DOF)
    for g in range(7):
        pin = g < 5
        kxy = s.pinion_xy_N_m if pin else s.face_gear_xy_N_m
        kz = s.pinion_z_N_m if pin else s.face_gear_z_N_m
        k[6 * g:6 * g + 3] = (kxy, kxy, kz)
    return k


def shaft_stiffness_matrix(p: ModelParams) -> np.ndarray:
    """K_shaft (44x44): k_t (theta_np - theta_nz)^2 / 2 for both input shafts."""
    K = np.zeros((N_DOF, N_DOF))
    kt = p.shaft.torsional_stiffness_Nm_rad
    for n, sd in enumerate(SHAFT_DOF):
        pd = dof(n, "theta_z")
        K[sd, sd] += kt
        K[pd, pd] += kt
        K[sd, pd] -= kt
        K[pd, sd] -= kt
    return K


def mesh_matrix(p: ModelParams) -> np.ndarray:
    """G (10x44): mesh deformation delta = G q - e(t), m, MESH_NAMES row order.

    Rows follow Eqs. (8)/(9) with the frames of Eqs. (6)/(7); `opposed` flips the
    translation terms of the lower-face-gear rows (MODEL.md section 3).
    """
    g = p.geometry
    ca, sa = math.cos(g.alpha_rad), math.sin(g.alpha_rad)
    rp, Rg = g.pinion_arm_m, g.face_gear_arm_m
    G = np.zeros((N_MESH, N_DOF))
    for j in range(5):
        gam = math.radians(g.distribution_angle_deg[j])
        cg, sg = math.cos(gam), math.sin(gam)
        # upper face gear, mesh 6j
        r = G[j]
        r[dof(j, "x")] = ca
        r[dof(j, "y")] = sa
        r[dof(UPPER, "x")] = -ca * cg
        r[dof(UPPER, "y")] = ca * sg
        r[dof(UPPER, "z")] = sa
        r[dof(j, "theta_z")] = rp
        r[dof(UPPER, "theta_z")] = -Rg
        # lower face gear, mesh 7j
        r = G[5 + j]
        s = -1.0 if g.variant == "opposed" else 1.0
        r[dof(j, "x")] = s * ca
        r[dof(j, "y")] = s * sa
        r[dof(LOWER, "x")] = -s * ca * cg
        r[dof(LOWER, "y")] = -s * ca * sg
        r[dof(LOWER, "z")] = -s * sa
        r[dof(j, "theta_z")] = rp
        r[dof(LOWER, "theta_z")] = -Rg
    return G


def rigid_mode(p: ModelParams) -> np.ndarray:
    """phi (44,): the rigid rotation at the tooth ratio, pinion angle = 1 rad."""
    g = p.geometry
    phi = np.zeros(N_DOF)
    for j in PINIONS:
        phi[dof(j, "theta_z")] = 1.0
    ratio = g.pinion_arm_m / g.face_gear_arm_m
    phi[dof(UPPER, "theta_z")] = ratio
    phi[dof(LOWER, "theta_z")] = ratio
    phi[list(SHAFT_DOF)] = 1.0
    return phi


def torque_map(p: ModelParams) -> np.ndarray:
    """B (44x4): generalized force Q = B @ [T_left, T_right, T_upper, T_tail].

    Input torques drive the input shafts; load torques oppose the rotation of the
    upper face gear and the tail gear.
    """
    B = np.zeros((N_DOF, 4))
    B[SHAFT_DOF[0], 0] = 1.0
    B[SHAFT_DOF[1], 1] = 1.0
    B[dof(UPPER, "theta_z"), 2] = -1.0
    B[dof(4, "theta_z"), 3] = -1.0
    return B


def mesh_phases(p: ModelParams) -> np.ndarray:
    """Phase offset of each mesh's excitation (10,), rad of mesh phase, in [0, 2 pi).

    Eq. (2): pair phase angle Zg * gamma_j for the upper face gear; the lower face
    gear adds half a mesh period when Zp is odd (Sect. 4.3).
    """
    g = p.geometry
    ph = np.empty(N_MESH)
    for j in range(5):
        base = g.face_gear_teeth * math.radians(g.distribution_angle_deg[j])
        ph[j] = base
        ph[5 + j] = base + (math.pi if g.pinion_teeth % 2 else 0.0)
    return np.mod(ph, 2 * math.pi)


def mean_stiffness_matrix(p: ModelParams, closed: np.ndarray | None = None) -> np.ndarray:
    """K = K_support + G^T diag(k0) G + K_shaft (44x44), N/m etc.

    closed: optional bool (10,) mask of meshes in contact (default: all).
    """
    G = mesh_matrix(p)
    k = np.full(N_MESH, p.mesh.mean_stiffness_N_m)
    if closed is not None:
        k = k * np.asarray(closed, float)
    return np.diag(support_stiffness(p)) + G.T @ (k[:, None] * G) + shaft_stiffness_matrix(p)


@dataclass(frozen=True)
class Assembly:
    """All linear data of the model, computed once per ModelParams."""
    m: np.ndarray          # (44,) mass diagonal
    k_support: np.ndarray  # (44,)
    K_shaft: np.ndarray    # (44,44)
    G: np.ndarray          # (10,44)
    phi: np.ndarray        # (44,) rigid mode
    B: np.ndarray          # (44,4) torque map
    phase: np.ndarray      # (10,) excitation phase offsets, rad
    k0: float              # mean mesh stiffness, N/m
    c: float               # mesh damping, N s/m
    b: float               # backlash half-value, m
    rp: float
    Rg: float
    zp: int
    zg: int

    @property
    def K(self) -> np.ndarray:
        return np.diag(self.k_support) + self.G.T @ (self.k0 * self.G) + self.K_shaft

    @property
    def rigid_inertia(self) -> float:
        """phi^T M phi: inertia of the rigid rotation referred to a pinion, kg m^2."""
        return float(self.phi @ (self.m * self.phi))


def assemble(p: ModelParams) -> Assembly:
    g = p.geometry
    return Assembly(m=mass_vector(p), k_support=support_stiffness(p),
                    K_shaft=shaft_stiffness_matrix(p), G=mesh_matrix(p),
                    phi=rigid_mode(p), B=torque_map(p), phase=mesh_phases(p),
                    k0=p.mesh.mean_stiffness_N_m, c=p.mesh_damping_N_s_m,
                    b=p.mesh.backlash_half_m, rp=g.pinion_arm_m, Rg=g.face_gear_arm_m,
                    zp=g.pinion_teeth, zg=g.face_gear_teeth)
