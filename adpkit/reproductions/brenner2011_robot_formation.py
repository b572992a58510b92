"""Robot wedge formation, optimal online tracker vs a non-optimal NN controller (Brenner, Dierks &
Jagannathan, ADPRL 2011; seed-spec S0-10, Figs. 24-25 analogues and the B5 cost table).

A leader tracks a reference circle; two followers hold the wedge slots L = 0.8 m, Psi = +-2 pi/3
behind it. Each robot's look-ahead point is driven either by the S0-07 online tracker
(:func:`~adpkit.applications.formation.formation_tracker`) or by u_NN = B^{-1}(K e - W^T sigma)
(:class:`~adpkit.applications.formation.NNFormationController`). J_total = sum_k J_ce(e(k)) with
J_ce(e) = e^T Q e and e the follower-frame error of the look-ahead point. B5 is the ORDERING
optimal < NN for the leader and for a follower; the hardware numbers are not reproducible, so the
simulated ratios are reported beside the hardware ratios 126.04/192.71 and 829.18/2635.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit.applications.formation import (
    NNFormationController,
    NNFormationOptions,
    formation_tracker,
)
from adpkit.applications.unicycle import (
    LookAheadUnicycle,
    follower_frame_error,
    reference_circle,
    wedge_desired_pose,
)
from adpkit.bases.neural import SigmoidLayerBasis
from adpkit.learners.online_tracker import OnlineTrackerOptions
from adpkit.oracles.riccati import dare
from adpkit.reproductions.base import Check, Experiment, Result, register

HARDWARE = {"leader": (126.04, 192.71), "follower": (829.18, 2635.0)}


@dataclass(frozen=True)
class Config:
    """L = 0.8 m, Psi = +-2 pi/3 (sign assignment reconstructed), k = 1.3 / 1.4 (sign and g^-1
    reconstructed) and the S0-07 tracker gains are the spec's; the sampling time, look-ahead
    distance, reference circle, initial offsets, noise, Q/R, and every NN-controller parameter
    (K, alpha, Gamma, units, input scale) are UNKNOWN (defaults not in the source).

    tracker: the S0-07 tracker's options (its K0 is replaced by -k / T, see
    ``formation_tracker``), the library defaults but the probing noise 1e-6 m^2 (``--set
    tracker.alpha_d=...``); nn: the NN controller's, with the same probing noise (``--set
    nn.alpha=...``)."""

    n_steps: int = 2000
    T: float = 0.1
    d: float = 0.15
    separation: float = 0.8
    bearing: float = 2 * np.pi / 3
    k_leader: float = 1.3
    k_follower: float = 1.4
    tracker: OnlineTrackerOptions = OnlineTrackerOptions(noise_variance=1e-6)
    Q: float = 1.0
    R: float = 1.0
    circle_center: tuple[float, float] = (0.5, 0.9)
    circle_radius: float = 0.5
    speed: float = 0.05
    leader_offset: tuple[float, float, float] = (0.03, -0.03, 0.0)
    follower_offset: tuple[float, float, float] = (-0.15, 0.1, 0.2)
    nn: NNFormationOptions = NNFormationOptions(noise_variance=1e-6)
    nn_hidden: int = 10
    nn_input_scale: float = 1.0


def _cost(robot: LookAheadUnicycle, states: np.ndarray, p_d: np.ndarray, Q: float) -> float:
    """sum_k J_ce(e(k)), e = Rot(th)^T (p_d - p) (follower frame, look-ahead point)."""
    desired = np.concatenate([p_d, states[:, 2:3]], axis=1)
    e = follower_frame_error(desired, states)[:, :2]
    return float(Q * np.sum(e**2))


def run(config: Config, rng: np.random.Generator) -> Result:
    robot = LookAheadUnicycle(T=config.T, d=config.d, inputs="world")
    topts, nopts = config.tracker, config.nn
    seeds = rng.integers(2**32, size=6)
    ref = reference_circle(config.n_steps, config.T, config.circle_center, config.circle_radius,
                           config.speed)

    def both(name: str, p_d: np.ndarray, x0: np.ndarray, k0: float, s: int) -> dict:
        opt = formation_tracker(robot, p_d, k0, topts, Q=config.Q, R=config.R).run(
            x0, p_d, np.random.default_rng(seeds[s]))
        sigma = SigmoidLayerBasis.random(4, config.nn_hidden, np.random.default_rng(seeds[s + 1]),
                                         scale=config.nn_input_scale, bias_unit=True)
        nn = NNFormationController(robot, sigma, nopts).run(x0, p_d,
                                                            np.random.default_rng(seeds[s]))
        return {"opt": opt, "nn": nn, "p_d": p_d,
                "J_opt": _cost(robot, opt.states, p_d, config.Q),
                "J_nn": _cost(robot, nn.states, p_d, config.Q)}

    leader = both("leader", robot.from_pose(ref)[:, :2],
                  robot.from_pose(ref[0] + np.asarray(config.leader_offset)), config.k_leader, 0)
    # both follower controllers get the same desired slots: those of the optimally controlled
    # leader, so a follower's cost compares its own controllers only
    lead_pose = robot.to_pose(leader["opt"].states)
    followers = {}
    for i, bearing in enumerate((config.bearing, -config.bearing)):
        q_d = wedge_desired_pose(lead_pose, config.separation, bearing)
        followers[f"F{i + 1}"] = both(
            f"F{i + 1}", robot.from_pose(q_d)[:, :2],
            robot.from_pose(q_d[0] + np.asarray(config.follower_offset)), config.k_follower,
            2 * (i + 1))
    # LQ oracle of the feedback problem: e+ = e + T nu, r = Q|e|^2 + R T^2 |nu|^2
    P = dare(np.eye(2), config.T * np.eye(2), config.Q * np.eye(2),
             config.R * config.T**2 * np.eye(2)).P
    w_star = np.array([P[0, 0], 2 * P[0, 1], P[1, 1]])
    metrics: dict[str, float] = {}
    arrays: dict[str, np.ndarray] = {"ref": ref}
    for name, r in (("leader", leader), *followers.items()):
        metrics[f"J_opt_{name}"] = r["J_opt"]
        metrics[f"J_nn_{name}"] = r["J_nn"]
        metrics[f"ratio_{name}"] = r["J_opt"] / r["J_nn"]
        tail = slice(-max(config.n_steps // 4, 1), None)
        metrics[f"rms_tail_opt_{name}"] = float(np.sqrt(np.mean(r["opt"].errors[tail] ** 2)))
        metrics[f"rms_tail_nn_{name}"] = float(np.sqrt(np.mean(r["nn"].errors[tail] ** 2)))
        metrics[f"critic_error_vs_dare_{name}"] = float(
            np.max(np.abs(r["opt"].W_ec_hist[-1] - w_star)))
        for key in ("theta", "W_ec", "W_ea"):
            h = getattr(r["opt"], f"{key}_hist")
            arrays[f"norm_{key}_{name}"] = np.linalg.norm(h.reshape(len(h), -1), axis=1)
        arrays[f"norm_Wnn_{name}"] = np.linalg.norm(
            r["nn"].W_hist.reshape(len(r["nn"].W_hist), -1), axis=1)
        metrics[f"max_weight_norm_{name}"] = float(max(
            arrays[f"norm_{k}_{name}"].max() for k in ("theta", "W_ec", "W_ea", "Wnn")))
        arrays[f"pose_opt_{name}"] = robot.to_pose(r["opt"].states)
        arrays[f"pose_nn_{name}"] = robot.to_pose(r["nn"].states)
    arrays["critic_dare"] = w_star
    for name in ("F1", "F2"):
        sep = np.linalg.norm(arrays[f"pose_opt_{name}"][:, :2] - lead_pose[:, :2], axis=1)
        metrics[f"separation_error_tail_{name}"] = float(
            np.mean(np.abs(sep[-max(config.n_steps // 4, 1):] - config.separation)))
    metrics["hardware_ratio_leader"] = HARDWARE["leader"][0] / HARDWARE["leader"][1]
    metrics["hardware_ratio_follower"] = HARDWARE["follower"][0] / HARDWARE["follower"][1]
    return Result(metrics=metrics, arrays=arrays, notes=[
        "dynamics and controller are RECONSTRUCTED, UNVERIFIED (S0-10): unicycle look-ahead "
        "point p = centre + d (cos th, sin th) with world-velocity input nu = pdot, "
        "(v, w) = G(th)^-1 nu; Euler in (p, th) with T = 0.1 s, d = 0.15 m (not in the source)",
        "u_e0 = -k g^-1 e with k = 1.3 (leader) / 1.4 (followers): the slide lost the sign and "
        "whether g or g^-1 appears; this reading contracts the error by |1 - k|",
        "critic quadratic (3 terms) and actor linear (2 terms) instead of 10 sigmoids: errors "
        "are centimetres, where sigmoid critics diverged in trials; critic_error_vs_dare_* "
        "compares the learned critic with the DARE of the LQ feedback problem (reported only)",
        "NN controller u_NN = B^-1(K e - W^T sigma(V^T z)), z = [e, p_d], update "
        "W+ = W + alpha sigma e(k+1)^T - Gamma ||e(k+1)|| W: signs UNVERIFIED, chosen as "
        "gradient descent with e = p - p_d; K = 0.3, alpha = 0.05, Gamma = 0.01, 10 tanh units "
        "with input weights U[-1, 1] are not in the source",
        "the NN must learn f_e' = p_k - p_d,k+1 including its identity part, which u_e0 of the "
        "optimal loop assumes known: the ordering partly reflects that prior knowledge",
        "followers of both controllers track the slots of the optimally controlled leader; "
        "reference circle, offsets and probing noise (variance 1e-6 m^2) are not in the source",
        "hardware cost numbers are not reproducible: ratio_* is reported next to "
        "hardware_ratio_* (0.654, 0.315)",
    ])


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot

    plt = pyplot()
    a = result.arrays
    figs = {}
    fig, ax = plt.subplots(figsize=(5.5, 5))  # Fig. 24 analogue
    ax.plot(a["ref"][:, 0], a["ref"][:, 1], "k--", lw=0.8, label="reference")
    for name, c in (("leader", "C0"), ("F1", "C1"), ("F2", "C2")):
        ax.plot(a[f"pose_opt_{name}"][:, 0], a[f"pose_opt_{name}"][:, 1], c, lw=1,
                label=f"{name} (optimal)")
        ax.plot(a[f"pose_nn_{name}"][:, 0], a[f"pose_nn_{name}"][:, 1], c, lw=0.6, ls=":",
                label=f"{name} (NN)")
    ax.set(xlabel="X (m)", ylabel="Y (m)", title="Wedge formation paths", aspect="equal")
    ax.legend(fontsize=7)
    figs["xy_paths"] = fig
    fig, axes = plt.subplots(2, 1, figsize=(6, 5), sharex=True)  # Fig. 25 analogue
    for ax, name in zip(axes, ("leader", "F1"), strict=True):
        for key, lab in (("W_ea", "feedback"), ("W_ec", "cost"), ("theta", "feedforward"),
                         ("Wnn", "NN controller")):
            ax.plot(a[f"norm_{key}_{name}"], label=lab)
        ax.set(ylabel="weight norm", title=name, yscale="log")
        ax.legend(fontsize=7)
    axes[-1].set(xlabel="k")
    figs["weights"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    out = []
    for name in ("leader", "F1", "F2"):
        hw = HARDWARE["leader" if name == "leader" else "follower"]
        out.append(Check(f"ratio_{name}", 1.0, 0.0, "le",
                         source=f"B5 ordering optimal < NN (qualitative; hardware ratio "
                                f"{hw[0] / hw[1]:.3f})"))
    return out


EXPERIMENT = register(Experiment(
    name="brenner2011_robot_formation",
    description="Wedge formation of unicycles: online optimal tracker vs NN controller costs (B5)",
    config_type=Config, run=run, plot=plot, checks=checks, quick={"n_steps": 600}))
