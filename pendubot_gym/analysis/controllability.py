"""Controllability of the Pendubot linearised along its equilibrium manifold.

Spong & Block (1995, sec. 4.1): the linearisation loses controllability at
q1 = 0, +-pi (link 1 horizontal), and the controllability matrix becomes
increasingly ill-conditioned as the arm approaches those poses.

Friction at the unactuated elbow takes controllability away at the top as well:
:func:`uncontrollable_elbow_damping` gives the viscous elbow damping at which the
top's unstable mode cannot be moved by the shoulder torque.
"""

from __future__ import annotations

import numpy as np

from pendubot_gym.models import pendubot as pb

__all__ = ["controllability_matrix", "controllability_profile", "uncontrollable_elbow_damping"]


def controllability_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Kalman's matrix [B, AB, A^2 B, A^3 B], shape (n, n m)."""
    blocks, M = [], np.asarray(B, dtype=np.float64)
    for _ in range(A.shape[0]):
        blocks.append(M)
        M = A @ M
    return np.hstack(blocks)


def controllability_profile(params: pb.PendubotParams, q1) -> dict[str, np.ndarray]:
    """Along the manifold at link-1 angles ``q1`` (K,) (rad), for the linearisation
    (our state order):

    * ``condition_number``: of the controllability matrix (infinite where it is
      rank deficient). It depends on the units of the state, so its size says
      less than its blow-up;
    * ``smallest_singular_value`` of that matrix;
    * ``pbh_distance``: min over the eigenvalues lambda of A of the smallest
      singular value of [A - lambda I, B] (the Popov-Belevitch-Hautus test; zero
      exactly where a mode is uncontrollable), a measure of how far the
      linearisation is from losing controllability.
    """
    q1 = np.atleast_1d(np.asarray(q1, dtype=np.float64))
    cond, smin, pbh = (np.empty_like(q1) for _ in range(3))
    for i, q in enumerate(q1):
        x_eq, u_eq = pb.equilibrium(params, q)
        A, B = pb.linearize(params, x_eq, u_eq)
        s = np.linalg.svd(controllability_matrix(A, B), compute_uv=False)
        smin[i] = s[-1]
        cond[i] = s[0] / s[-1] if s[-1] > 1e-12 * s[0] else np.inf
        n = A.shape[0]
        pbh[i] = min(
            np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)[-1]
            for lam in np.linalg.eigvals(A)
        )
    return {
        "q1": q1,
        "condition_number": cond,
        "smallest_singular_value": smin,
        "pbh_distance": pbh,
    }


def uncontrollable_elbow_damping(params: pb.PendubotParams) -> tuple[float, float]:
    """``(b2, lam)``: the viscous elbow damping b2 (torque unit s/rad) at which the
    top's linearisation loses controllability, and the unstable mode ``lam`` (1/s)
    it loses.

    Linearised at the top, ``D ddq + diag(b1, b2) dq + K q = e1 u``. A mode
    ``lam`` is uncontrollable when some left null vector ``y`` of
    ``P(lam) = D lam^2 + diag(b) lam + K`` is orthogonal to the input, ``y = e2``:
    when the second row of ``P(lam)`` vanishes. At the top ``D21 = theta2 +
    theta3``, ``D22 = theta2`` and ``K21 = K22 = -g theta5``, so
    ``lam^2 = g theta5 / (theta2 + theta3)`` and ``b2 = theta3 lam``, whatever b1.
    (The Block & Spong arm: b2 = 0.0988 V s/rad, lam = 4.82 1/s.)
    """
    lam = float(np.sqrt(params.g * params.theta5 / (params.theta2 + params.theta3)))
    return float(params.theta3 * lam), lam
