"""Two-DoF (shoulder, elbow flexion/extension) arms in the parasagittal plane.

* The **human arm** is ``example_robot_data``'s scaled 43-dof human (Dumas 2007 segment
  ratios) reduced with ``pinocchio.buildReducedModel`` to ``right_shoulder_Z`` and
  ``right_elbow_Z`` (reference facts §3). A hand-held load is a point mass at the grip.
* The **ABLE arm** is built as a pinocchio model from ``configs/robot/able.yaml``
  (facts §5), its joints aligned with the human's.

Both are planar 2R chains about parallel axes, so their rigid-body dynamics are linear in
eight base parameters (:class:`TwoLinkParams`)::

    M11 = a1 + 2 a3 cos q2 + 2 a4 sin q2     M12 = a2 + a3 cos q2 + a4 sin q2     M22 = a2
    g1  = g1s sin q1 + g1c cos q1 + g2s sin(q1+q2) + g2c cos(q1+q2)
    g2  = g2s sin(q1+q2) + g2c cos(q1+q2)
    c1  = h (2 dq1 dq2 + dq2^2),  c2 = -h dq1^2,  h = -a3 sin q2 + a4 cos q2

The parameters are *identified from pinocchio* (``crba`` and gravity at random postures,
least squares) and the fit is checked to round-off, so the human, exo and load simply add
up and the 1 kHz loop evaluates closed forms instead of calling pinocchio. Tests check the
closed forms against pinocchio's ``crba``/``nle``/``rnea`` and against the analytic
two-link gravity formula.

Angles: q1 = 0 with the upper arm hanging down, positive = flexion (raising the arm
forward); q2 = 0 with the elbow straight, positive = flexion. Torques positive = flexion.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass, fields
from importlib.metadata import version
from pathlib import Path

import numpy as np

from emgdz._core.cache import cache_dir
from emgdz._core.io import atomic_write_bytes

log = logging.getLogger("emgdz")

GRAVITY = 9.81


@dataclass(frozen=True)
class TwoLinkParams:
    """Base parameters of a planar 2R chain (kg·m² for a*, N·m for g*)."""

    a1: float = 0.0
    a2: float = 0.0
    a3: float = 0.0
    a4: float = 0.0
    g1s: float = 0.0
    g1c: float = 0.0
    g2s: float = 0.0
    g2c: float = 0.0

    def __add__(self, other: TwoLinkParams) -> TwoLinkParams:
        return TwoLinkParams(*(getattr(self, f.name) + getattr(other, f.name)
                               for f in fields(self)))

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(getattr(self, f.name) for f in fields(self))

    # --- vectorised closed forms (arrays of shape (n, 2)) --------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) of shape (n, 2, 2) for q of shape (n, 2).

        Parameters
        ----------
        q : array of shape (n, 2) or (2,)
            Joint angles (rad).

        Returns
        -------
        ndarray of shape (n, 2, 2)
            Mass matrix (kg·m²).
        """
        q = np.atleast_2d(q)
        c, s = np.cos(q[:, 1]), np.sin(q[:, 1])
        m12 = self.a2 + self.a3 * c + self.a4 * s
        out = np.empty((q.shape[0], 2, 2))
        out[:, 0, 0] = self.a1 + 2 * (self.a3 * c + self.a4 * s)
        out[:, 0, 1] = out[:, 1, 0] = m12
        out[:, 1, 1] = self.a2
        return out

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) of shape (n, 2): the torque needed to hold the posture.

        Parameters
        ----------
        q : array of shape (n, 2) or (2,)
            Joint angles (rad).

        Returns
        -------
        ndarray of shape (n, 2)
            Gravity torque per joint (N·m).
        """
        q = np.atleast_2d(q)
        q12 = q[:, 0] + q[:, 1]
        g2 = self.g2s * np.sin(q12) + self.g2c * np.cos(q12)
        g1 = self.g1s * np.sin(q[:, 0]) + self.g1c * np.cos(q[:, 0]) + g2
        return np.column_stack([g1, g2])

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) dq of shape (n, 2).

        Parameters
        ----------
        q : array of shape (n, 2) or (2,)
            Joint angles (rad).
        dq : array of shape (n, 2) or (2,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray of shape (n, 2)
            Coriolis and centrifugal torque per joint (N·m).
        """
        q, dq = np.atleast_2d(q), np.atleast_2d(dq)
        h = -self.a3 * np.sin(q[:, 1]) + self.a4 * np.cos(q[:, 1])
        return np.column_stack([h * (2 * dq[:, 0] * dq[:, 1] + dq[:, 1] ** 2),
                                -h * dq[:, 0] ** 2])

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """M q̈ + C q̇ + g, of shape (n, 2) (N·m).

        Parameters
        ----------
        q : array of shape (n, 2) or (2,)
            Joint angles (rad).
        dq : array of shape (n, 2) or (2,)
            Joint velocities (rad/s).
        ddq : array of shape (n, 2) or (2,)
            Joint accelerations (rad/s²).

        Returns
        -------
        ndarray of shape (n, 2)
            Joint torque per joint (N·m).
        """
        M = self.mass_matrix(q)
        return (np.einsum("nij,nj->ni", M, np.atleast_2d(ddq)) + self.coriolis(q, dq)
                + self.gravity(q))

    def energy(self, q, dq) -> np.ndarray:
        """Kinetic + potential energy (J), potential zero with both links hanging down.

        Parameters
        ----------
        q : array of shape (n, 2) or (2,)
            Joint angles (rad).
        dq : array of shape (n, 2) or (2,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray of shape (n,)
            Total energy (J).
        """
        q, dq = np.atleast_2d(q), np.atleast_2d(dq)
        M = self.mass_matrix(q)
        kin = 0.5 * np.einsum("ni,nij,nj->n", dq, M, dq)
        q12 = q[:, 0] + q[:, 1]
        # V with dV/dq = g: integrate the gravity terms.
        pot = (-self.g1s * np.cos(q[:, 0]) + self.g1c * np.sin(q[:, 0])
               - self.g2s * np.cos(q12) + self.g2c * np.sin(q12))
        return kin + pot + self.g1s + self.g2s


def point_mass_params(mass: float, l1: float, d2: float, phi2: float = 0.0) -> TwoLinkParams:
    """Base parameters of a point mass on link 2 at distance ``d2`` from the elbow, link 1 of
    length ``l1`` (both along the links' hanging-down axis; ``phi2`` rotates the point).

    Parameters
    ----------
    mass : float
        The point mass (kg).
    l1 : float
        Length of link 1, shoulder to elbow (m).
    d2 : float
        Distance of the point from the elbow (m).
    phi2 : float
        Angle of the point from link 2's hanging-down axis (rad); 0 puts it on the axis.

    Returns
    -------
    TwoLinkParams
    """
    c, s = math.cos(phi2), math.sin(phi2)
    return TwoLinkParams(
        a1=mass * (l1 ** 2 + d2 ** 2), a2=mass * d2 ** 2, a3=mass * l1 * d2 * c,
        a4=-mass * l1 * d2 * s, g1s=mass * GRAVITY * l1, g1c=0.0,
        g2s=mass * GRAVITY * d2 * c, g2c=mass * GRAVITY * d2 * s,
    )


def identify_two_link(model, n_postures: int = 24, seed: int = 0, tol: float = 1e-9):
    """Identify :class:`TwoLinkParams` of a 2-dof pinocchio model from ``crba`` and gravity.

    Raises ``ValueError`` if the model is not a planar 2R chain (fit residual above ``tol``).

    Parameters
    ----------
    model : pinocchio.Model
        A model with 2 dof (``nq == nv == 2``).
    n_postures : int
        Number of random postures (uniform in [-π, π) per joint) the least squares fit uses.
    seed : int
        Seed of the postures' random generator.
    tol : float
        Largest accepted fit residual (kg·m² for the mass matrix, N·m for gravity).

    Returns
    -------
    TwoLinkParams

    Raises
    ------
    ValueError
        If the model does not have 2 dof, or the fit residual exceeds ``tol``.
    """
    import pinocchio as pin  # lazy: pinocchio (importing this module does not load it)

    if model.nq != 2 or model.nv != 2:
        raise ValueError(f"model must have 2 dof, has nq={model.nq}, nv={model.nv}")
    data = model.createData()
    rng = np.random.default_rng(seed)
    qs = rng.uniform(-math.pi, math.pi, size=(n_postures, 2))
    Ms = [pin.crba(model, data, q) for q in qs]
    gs = [pin.computeGeneralizedGravity(model, data, q).copy() for q in qs]
    params, err = fit_two_link(qs, [np.triu(M) + np.triu(M, 1).T for M in Ms], gs)
    if err > tol:
        raise ValueError(f"model is not a planar 2R chain: closed-form fit residual {err:.3g}")
    return params


def fit_two_link(qs, Ms, gs) -> tuple[TwoLinkParams, float]:
    """Least-squares :class:`TwoLinkParams` of mass matrices and gravity torques measured
    at postures ``qs``, and the largest residual of the fit.

    Parameters
    ----------
    qs : array of shape (n, 2)
        Postures (rad).
    Ms : sequence of arrays of shape (2, 2)
        The mass matrix at each posture (kg·m²).
    gs : sequence of arrays of shape (2,)
        The gravity torque at each posture (N·m).

    Returns
    -------
    params : TwoLinkParams
    residual : float
        Largest absolute residual (kg·m² or N·m).
    """
    rows_m, rhs_m, rows_g, rhs_g = [], [], [], []
    for q, M, g in zip(qs, Ms, gs, strict=True):
        c, s = math.cos(q[1]), math.sin(q[1])
        rows_m += [[1, 0, 2 * c, 2 * s], [0, 1, c, s], [0, 1, 0, 0]]
        rhs_m += [M[0, 0], M[0, 1], M[1, 1]]
        q12 = q[0] + q[1]
        rows_g += [[math.sin(q[0]), math.cos(q[0]), math.sin(q12), math.cos(q12)],
                   [0, 0, math.sin(q12), math.cos(q12)]]
        rhs_g += [g[0], g[1]]
    am, res_m, *_ = np.linalg.lstsq(np.array(rows_m), np.array(rhs_m), rcond=None)
    ag, res_g, *_ = np.linalg.lstsq(np.array(rows_g), np.array(rhs_g), rcond=None)
    err = max(np.abs(np.array(rows_m) @ am - rhs_m).max(), np.abs(np.array(rows_g) @ ag
                                                                   - rhs_g).max())
    return TwoLinkParams(*am, *ag), float(err)


@dataclass(frozen=True)
class PlanarGeometry:
    """Forward/inverse kinematics of the wrist in the sagittal plane.

    ``x`` forward, ``z`` up, origin at the shoulder; lengths in m, offsets in rad.
    """

    l1: float
    l2: float
    phi1: float = 0.0
    phi2: float = 0.0

    def wrist(self, q: np.ndarray) -> np.ndarray:
        """Wrist position of shape (n, 2) (x, z) for q of shape (n, 2).

        Parameters
        ----------
        q : array of shape (n, 2) or (2,)
            Joint angles (rad).

        Returns
        -------
        ndarray of shape (n, 2)
            Wrist position (x, z) (m), relative to the shoulder.
        """
        q = np.atleast_2d(q)
        a1 = q[:, 0] + self.phi1
        a2 = q[:, 0] + q[:, 1] + self.phi2
        return np.column_stack([self.l1 * np.sin(a1) + self.l2 * np.sin(a2),
                                -self.l1 * np.cos(a1) - self.l2 * np.cos(a2)])

    def inverse(self, p: np.ndarray) -> np.ndarray:
        """Joint angles (elbow-flexed branch, q2 >= 0) reaching wrist positions p (n, 2).

        Raises ``ValueError`` naming the first unreachable point.

        Parameters
        ----------
        p : array of shape (n, 2) or (2,)
            Wrist positions (x, z) (m), relative to the shoulder.

        Returns
        -------
        ndarray of shape (n, 2)
            Joint angles (rad).

        Raises
        ------
        ValueError
            If a point is out of the arm's reach.
        """
        p = np.atleast_2d(p)
        r2 = (p ** 2).sum(axis=1)
        c2 = (r2 - self.l1 ** 2 - self.l2 ** 2) / (2 * self.l1 * self.l2)
        if np.any(np.abs(c2) > 1 + 1e-12):
            i = int(np.flatnonzero(np.abs(c2) > 1)[0])
            raise ValueError(f"wrist point {p[i].tolist()} is out of reach (arm lengths "
                             f"{self.l1:.3f} + {self.l2:.3f} m)")
        c2 = np.clip(c2, -1, 1)
        # q2 here is the geometric elbow angle; undo the offsets below.
        g2 = np.arccos(c2)
        k1 = self.l1 + self.l2 * np.cos(g2)
        k2 = self.l2 * np.sin(g2)
        # direction of the wrist measured from hanging-down, positive forward
        theta = np.arctan2(p[:, 0], -p[:, 1])
        g1 = theta - np.arctan2(k2, k1)
        q1 = g1 - self.phi1
        q2 = g2 + self.phi1 - self.phi2
        return np.column_stack([q1, q2])


def _human_cache_file(height: float, weight: float) -> Path:
    """Where the full human model of a body is kept, by the versions that build it."""
    tag = "-".join(f"{d}{version(d)}" for d in ("example-robot-data", "pin"))
    return cache_dir() / "human-models" / tag / f"h{height:.4f}-w{weight:.3f}.bin"


@functools.lru_cache(maxsize=64)
def _human_full(height: float, weight: float):
    """The full pinocchio human of example-robot-data's ``HumanLoader`` for a body.

    Building it parses and scales the URDF (0.5 s per body on this project's machine,
    once per simulated subject in every process that simulates one); the model is kept in
    pinocchio's own binary archive (``Model.saveToBinary``: 40 kB, under 1 ms to load; no
    pickle, so a cache file can only hold a model) in the user cache
    (:func:`emgdz._core.cache.cache_dir`), keyed by the body and the versions of
    example-robot-data and pinocchio. An unreadable or unwritable cache file only costs
    the build: the loaded model is checked to have the loader's joints
    (tests/sim/test_human_cache.py compares it with a fresh build).
    """
    # lazy: pinocchio (importing this module does not load it)
    import pinocchio as pin

    path = _human_cache_file(height, weight)
    if path.is_file():
        model = pin.Model()
        try:
            model.loadFromBinary(str(path))
            if SHOULDER_JOINT in model.names and ELBOW_JOINT in model.names:
                return model
            log.debug("human model cache %s holds no human arm: rebuilt", path)
        except RuntimeError as exc:     # pinocchio: "input stream error" and the like
            log.debug("human model cache %s unreadable (%s): rebuilt", path, exc)
    # lazy: example_robot_data (importing this module does not load it)
    from example_robot_data.robots_loader import HumanLoader

    model = HumanLoader(height=height, weight=weight).robot.model
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        buf = pin.serialization.StreamBuffer()
        model.saveToBinary(buf)
        atomic_write_bytes(path, bytes(buf.tobytes()))
    except OSError as exc:
        log.debug("human model cache %s not written (%s)", path, exc)
    return model


SHOULDER_JOINT = "right_shoulder_Z"
ELBOW_JOINT = "right_elbow_Z"
WRIST_FRAME = "right_wrist_Z"


def human_arm_model(height: float = 1.72, weight: float = 70.0):
    """The reduced 2-dof pinocchio human arm (``right_shoulder_Z``, ``right_elbow_Z``).

    Parameters
    ----------
    height : float
        Body height (m), 1.2 to 2.2.
    weight : float
        Body mass (kg), 30 to 150.
    """
    import pinocchio as pin  # lazy: pinocchio (importing this module does not load it)

    if not 1.2 <= float(height) <= 2.2:
        raise ValueError(f"height ({height}) must be between 1.2 and 2.2 m")
    if not 30 <= float(weight) <= 150:
        raise ValueError(f"weight ({weight}) must be between 30 and 150 kg")
    full = _human_full(round(float(height), 4), round(float(weight), 3))
    lock = [i for i in range(1, full.njoints) if full.names[i] not in (SHOULDER_JOINT,
                                                                         ELBOW_JOINT)]
    return pin.buildReducedModel(full, lock, pin.neutral(full))


def model_geometry(model) -> PlanarGeometry:
    """Planar wrist geometry of the reduced human model, read off pinocchio FK.

    Parameters
    ----------
    model : pinocchio.Model
        The reduced 2-dof human arm (:func:`human_arm_model`), with a ``right_wrist_Z``
        frame.

    Returns
    -------
    PlanarGeometry
        Link lengths (m) in the plane normal to the shoulder axis, zero offsets.
    """
    import pinocchio as pin  # lazy: pinocchio (importing this module does not load it)

    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(2))
    axis = data.oMi[1].rotation[:, 2]
    fid = model.getFrameId(WRIST_FRAME)
    sh, el, wr = data.oMi[1].translation, data.oMi[2].translation, data.oMf[fid].translation
    l1 = float(np.linalg.norm(el - sh - axis * np.dot(el - sh, axis)))
    l2 = float(np.linalg.norm(wr - el - axis * np.dot(wr - el, axis)))
    return PlanarGeometry(l1, l2)


def add_point_mass(model, mass: float, distance: float):
    """A copy of a 2-dof arm model with a point mass on the forearm (joint 2), ``distance``
    metres beyond the elbow along the forearm (pinocchio inertia appended to the body).

    Parameters
    ----------
    model : pinocchio.Model
        A 2-dof arm with a ``right_wrist_Z`` frame (:func:`human_arm_model`); not modified.
    mass : float
        The point mass (kg).
    distance : float
        Its distance from the elbow towards the wrist (m).

    Returns
    -------
    pinocchio.Model
    """
    import pinocchio as pin  # lazy: pinocchio (importing this module does not load it)

    m = model.copy()
    data = m.createData()
    pin.framesForwardKinematics(m, data, np.zeros(2))
    fid = m.getFrameId(WRIST_FRAME)
    local = m.frames[fid].placement.translation
    direction = local / np.linalg.norm(local)
    m.appendBodyToJoint(2, pin.Inertia(float(mass), direction * float(distance),
                                       np.zeros((3, 3))), pin.SE3.Identity())
    return m


def human_segments(height: float, weight: float) -> dict[str, float]:
    """Winter segment lengths (m) from height: arm 0.186 H, forearm 0.146 H, hand 0.108 H.

    Parameters
    ----------
    height : float
        Body height H (m).
    weight : float
        Body mass (kg); not used (the lengths depend on height only).

    Returns
    -------
    dict of str to float
        ``arm``, ``forearm`` and ``hand`` lengths (m).
    """
    return {"arm": 0.186 * height, "forearm": 0.146 * height, "hand": 0.108 * height}


def able_model(cfg) -> object:
    """Build the ABLE arm as a pinocchio model: two revolute joints about z (aligned with the
    human's, arm hanging along -y of the joint frame), links from ``cfg`` (:class:`AbleConfig`).

    Parameters
    ----------
    cfg : AbleConfig
        Link masses (kg), centre-of-mass distances and lengths (m), inertias (kg·m²) and
        joint limits ``q_min``, ``q_max`` (rad).

    Returns
    -------
    pinocchio.Model
    """
    import pinocchio as pin  # lazy: pinocchio (importing this module does not load it)

    model = pin.Model()
    model.gravity.linear = np.array([0.0, -GRAVITY, 0.0])
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "able_shoulder")
    model.appendBodyToJoint(j1, pin.Inertia(cfg.upper_mass, np.array([0, -cfg.upper_com, 0]),
                                            np.diag([cfg.upper_inertia] * 3)),
                            pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRZ(),
                        pin.SE3(np.eye(3), np.array([0, -cfg.upper_length, 0])), "able_elbow")
    model.appendBodyToJoint(j2, pin.Inertia(cfg.fore_mass, np.array([0, -cfg.fore_com, 0]),
                                            np.diag([cfg.fore_inertia] * 3)),
                            pin.SE3.Identity())
    model.lowerPositionLimit = np.array(cfg.q_min, dtype=float)
    model.upperPositionLimit = np.array(cfg.q_max, dtype=float)
    return model
