"""An ideal plant for the control tests: the model's own dynamics with locked joints held
exactly (no MuJoCo, no brakes that slip, no encoders).

The free joints f (active and unlocked) obey M_ff qdd_f = tau_f - b_f with the locked
joints' accelerations zero; the brakes supply whatever torque holds the locked joints,
tau_l = M_lf qdd_f + b_l (the eliminated third line of (3.4)). Integrated by classical
RK4 with the torque held over each step (a digital controller's zero-order hold).
"""

from __future__ import annotations

import numpy as np


def free_accelerations(arm, q, qd, tau, free):
    """qdd with the joints not in ``free`` locked (qdd = 0 there)."""
    M = arm.inertia(q)
    b = arm.bias(q, qd)
    f = np.asarray(sorted(free), dtype=int)
    qdd = np.zeros(arm.n)
    qdd[f] = np.linalg.solve(M[np.ix_(f, f)], tau[f] - b[f])
    return qdd


def brake_torques(arm, q, qd, tau, free):
    """tau with the brake torques that hold the locked joints filled in."""
    qdd = free_accelerations(arm, q, qd, tau, free)
    M = arm.inertia(q)
    b = arm.bias(q, qd)
    out = np.array(tau, dtype=float)
    locked = [i for i in range(arm.n) if i not in set(free)]
    out[locked] = M[locked] @ qdd + b[locked]
    return out


def rk4_step(arm, q, qd, tau, free, dt):
    n = arm.n

    def f(x):
        return np.concatenate([x[n:], free_accelerations(arm, x[:n], x[n:], tau, free)])

    x = np.concatenate([q, qd])
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:n].copy(), x[n:].copy()


def free_joints(motion):
    return tuple(sorted(set(motion.roles.active) | set(motion.unlocked)))


def simulate(arm, controller, trajectory, q0, duration, dt=1e-3, qd0=None, on_step=None):
    """Run ``controller`` against the ideal plant ``arm`` for ``duration`` s at step dt.

    ``trajectory`` is a Trajectory of the controlled joints or a function
    ``(t, motion) -> Reference`` (for runs whose controlled joints change).

    The free joints follow the controller's current motion (re-read every step, so a
    ``controller.switch`` made by ``on_step(t, q, qd, out)`` takes effect at the next
    step; ``on_step`` may return (q, qd) to replace the state, e.g. to lock a joint, or
    "stop"). Returns (t, q, qd, tau) arrays, one row per step.
    """
    q = np.array(q0, dtype=float)
    qd = np.zeros(arm.n) if qd0 is None else np.array(qd0, dtype=float)
    steps = int(round(duration / dt))
    T, Q, QD, TAU = [], [], [], []
    t = 0.0
    for k in range(steps):
        t = k * dt
        ref = trajectory.sample(t) if hasattr(trajectory, "sample") \
            else trajectory(t, controller.motion)
        out = controller.compute(t, q, qd, ref)
        T.append(t)
        Q.append(q)
        QD.append(qd)
        TAU.append(out.tau)
        q, qd = rk4_step(arm, q, qd, out.tau, free_joints(controller.motion), dt)
        if on_step is not None:
            res = on_step(t + dt, q, qd, out)
            if isinstance(res, str) and res == "stop":
                break
            if res is not None:
                q, qd = res
    return np.array(T), np.array(Q), np.array(QD), np.array(TAU)
