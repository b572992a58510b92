r"""Unicycle robots and the leader-follower wedge (Brenner, Dierks & Jagannathan, ADPRL 2011;
seed-spec S0-10, kinematics RECONSTRUCTED, UNVERIFIED).

Kinematics of a robot with pose q = (x, y, theta) and input u = (v, w) (m/s, rad/s):

    xdot = v cos theta,  ydot = v sin theta,  thetadot = w.

Discretizations with sampling time T (s):

* :class:`Unicycle`, forward Euler: q_{k+1} = q_k + T [v cos th, v sin th, w] (control affine,
  f(q) = q, g(q) = T [[cos th, 0], [sin th, 0], [0, 1]]);
* :func:`exact_step`: the closed-form arc for inputs held constant over T (zero-order hold), so
  circles and straight lines are exact;
* :class:`LookAheadUnicycle`: the same robot described by its look-ahead point
  p = (x, y) + d (cos th, sin th), d > 0 ahead of the wheel axis, and its heading. In CT
  pdot = G(th) u with G(th) = [[cos th, -d sin th], [sin th, d cos th]], det G = d, so p has a
  square invertible input matrix; Euler in (p, th) gives the control-affine map

      p_{k+1} = p_k + T G(th_k) u_k,   th_{k+1} = th_k + T w_k,

  and for the tracked output y = p the DT error dynamics of the S0-07 tracker,
  e_{k+1} = f_e + g(x_k) u_e with e = p - p_d, f_e = p_k - p_{d,k} (f = identity) and the
  time-varying g(x_k) = T G(th_k) (:meth:`LookAheadUnicycle.output_g`). With
  ``inputs="world"`` the input is the look-ahead point's world velocity nu = pdot and the robot
  applies (v, w) = G(th)^{-1} nu (the input transformation B^{-1}(k) of S0-10); then
  g(x_k) = T I for the output and p_{k+1} = p_k + T nu_k, th_{k+1} = th_k + T [G^{-1} nu]_2.

Wedge (S0-10, DECODED: L_ijd = 0.8 m, Psi_ijd = 2 pi / 3; the +- assignment to the two followers
is a reconstruction): follower j's desired pose relative to leader i is

    x_jd = x_i + L cos(Psi + th_i),  y_jd = y_i + L sin(Psi + th_i),  th_jd = th_i,

and its error in its own frame is e_j = Rot(th_j)^T (q_jd - q_j) (positions), with the heading
error th_jd - th_j wrapped to (-pi, pi].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import check_last_axis, check_option, check_positive
from adpkit.systems.base import DiscreteTimeSystem

#: decoded wedge parameters of S0-10
WEDGE_SEPARATION = 0.8
WEDGE_BEARINGS = (2 * np.pi / 3, -2 * np.pi / 3)


def _pose(name: str, q: ArrayLike) -> FloatArray:
    q = np.asarray(q, dtype=float)
    check_last_axis(name, q, 3)
    return q


def wrap_angle(a: ArrayLike) -> FloatArray:
    """Angle wrapped to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def rotation(theta: ArrayLike) -> FloatArray:
    """Rot(theta) = [[cos, -sin], [sin, cos]], shape (..., 2, 2)."""
    th = np.asarray(theta, dtype=float)
    c, s = np.cos(th), np.sin(th)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def exact_step(q: ArrayLike, u: ArrayLike, T: float) -> FloatArray:
    """Pose after T s with (v, w) held constant: an arc of radius v / w (a line when w = 0).

    x+ = x + v T sinc-form, written as x + (v / w)(sin(th + wT) - sin th) and
    y+ = y - (v / w)(cos(th + wT) - cos th), with the w -> 0 limit taken stably.
    """
    q = _pose("q", q)
    u = np.asarray(u, dtype=float)
    check_last_axis("u", u, 2)
    T = check_positive("T", T)
    th, v, w = q[..., 2], u[..., 0], u[..., 1]
    h = 0.5 * w * T
    s = np.sinc(h / np.pi)  # sin(h) / h, = 1 at h = 0
    chord = v * T * s  # straight distance travelled
    mid = th + h  # chord direction
    return np.stack([q[..., 0] + chord * np.cos(mid), q[..., 1] + chord * np.sin(mid),
                     th + w * T], -1)


@dataclass(frozen=True)
class Unicycle(DiscreteTimeSystem):
    """Euler-discretized unicycle, state q = (x, y, theta), input (v, w), sampling time T (s)."""

    T: float = 0.1
    n_states: int = 3
    n_inputs: int = 2

    def __post_init__(self) -> None:
        check_positive("T", self.T)

    def f(self, x: FloatArray) -> FloatArray:
        return np.array(x, dtype=float)

    def g(self, x: FloatArray) -> FloatArray:
        x = _pose("x", x)
        th = x[..., 2]
        c, s, z, o = np.cos(th), np.sin(th), np.zeros_like(th), np.ones_like(th)
        return self.T * np.stack([np.stack([c, z], -1), np.stack([s, z], -1),
                                  np.stack([z, o], -1)], -2)

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.eye(3), x.shape[:-1] + (3, 3)).copy()


@dataclass(frozen=True)
class LookAheadUnicycle(DiscreteTimeSystem):
    """Unicycle described by its look-ahead point: state s = (p_x, p_y, theta), input (v, w).

    Parameters
    ----------
    T : sampling time (s), default 0.1 (not in the source)
    d : look-ahead distance (m) ahead of the wheel axis, default 0.1 (not in the source)
    inputs : ``"body"`` u = (v, w), or ``"world"`` u = nu = pdot, (v, w) = G^{-1}(th) nu
    """

    T: float = 0.1
    d: float = 0.1
    inputs: Literal["body", "world"] = "body"
    n_states: int = 3
    n_inputs: int = 2

    def __post_init__(self) -> None:
        check_positive("T", self.T)
        check_positive("d", self.d)
        check_option("inputs", self.inputs, ("body", "world"))

    def G(self, theta: ArrayLike) -> FloatArray:
        """pdot = G(theta) u, G = [[cos, -d sin], [sin, d cos]], shape (..., 2, 2)."""
        th = np.asarray(theta, dtype=float)
        c, s = np.cos(th), np.sin(th)
        return np.stack([np.stack([c, -self.d * s], -1), np.stack([s, self.d * c], -1)], -2)

    def f(self, x: FloatArray) -> FloatArray:
        return np.array(x, dtype=float)

    def g(self, x: FloatArray) -> FloatArray:
        x = _pose("x", x)
        th = x[..., 2]
        if self.inputs == "world":  # [I; row 2 of G^{-1}] = [I; (-sin, cos) / d]
            top = np.broadcast_to(np.eye(2), th.shape + (2, 2))
            last = (np.stack([-np.sin(th), np.cos(th)], -1) / self.d)[..., None, :]
        else:
            top = self.G(th)
            last = np.stack([np.zeros_like(th), np.ones_like(th)], -1)[..., None, :]
        return self.T * np.concatenate([top, last], axis=-2)

    def body_velocity(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """(v, w) that input u applies at state x, shape (..., 2)."""
        x, u = _pose("x", x), np.asarray(u, dtype=float)
        check_last_axis("u", u, 2)
        if self.inputs == "body":
            return u.copy()
        return np.linalg.solve(self.G(x[..., 2]), u[..., None])[..., 0]

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.eye(3), x.shape[:-1] + (3, 3)).copy()

    def output(self, x: ArrayLike) -> FloatArray:
        """Tracked output y = p, shape (..., 2)."""
        return _pose("x", x)[..., :2].copy()

    def output_g(self, x: ArrayLike) -> FloatArray:
        """Input matrix of the output map, y_{k+1} = y_k + g u_k: T G(th) (body) or T I
        (world), shape (..., 2, 2)."""
        th = _pose("x", x)[..., 2]
        if self.inputs == "world":
            return self.T * np.broadcast_to(np.eye(2), th.shape + (2, 2)).copy()
        return self.T * self.G(th)

    def from_pose(self, q: ArrayLike) -> FloatArray:
        """Robot centre pose (x, y, th) -> (p, th)."""
        q = _pose("q", q)
        th = q[..., 2]
        return np.stack([q[..., 0] + self.d * np.cos(th), q[..., 1] + self.d * np.sin(th), th],
                        -1)

    def to_pose(self, x: ArrayLike) -> FloatArray:
        """(p, th) -> robot centre pose (x, y, th)."""
        x = _pose("x", x)
        th = x[..., 2]
        return np.stack([x[..., 0] - self.d * np.cos(th), x[..., 1] - self.d * np.sin(th), th],
                        -1)


def wedge_desired_pose(leader: ArrayLike, separation: float = WEDGE_SEPARATION,
                       bearing: float = WEDGE_BEARINGS[0]) -> FloatArray:
    """Follower's desired pose q_jd (..., 3) from the leader pose (..., 3) (S0-10)."""
    q = _pose("leader", leader)
    separation = check_positive("separation", separation)
    th = q[..., 2]
    return np.stack([q[..., 0] + separation * np.cos(bearing + th),
                     q[..., 1] + separation * np.sin(bearing + th), th], -1)


def follower_frame_error(desired: ArrayLike, actual: ArrayLike) -> FloatArray:
    """e_j = [Rot(th_j)^T (q_jd - q_j)[:2], wrap(th_jd - th_j)], shape (..., 3)."""
    qd, q = _pose("desired", desired), _pose("actual", actual)
    dp = qd[..., :2] - q[..., :2]
    e12 = np.einsum("...ji,...j->...i", rotation(q[..., 2]), dp)  # Rot^T dp
    return np.concatenate([e12, wrap_angle(qd[..., 2] - q[..., 2])[..., None]], -1)


def reference_circle(n_steps: int, T: float, center: tuple[float, float] = (0.5, 0.9),
                     radius: float = 0.5, speed: float = 0.05) -> FloatArray:
    """Poses (n_steps + 1, 3) of a unicycle on a counter-clockwise circle, exact at t = kT,
    starting at the bottom of the circle heading +x (v = speed, w = speed / radius)."""
    T = check_positive("T", T)
    radius = check_positive("radius", radius)
    w = speed / radius
    th = w * T * np.arange(int(n_steps) + 1)
    return np.stack([center[0] + radius * np.sin(th), center[1] - radius * np.cos(th), th], -1)
