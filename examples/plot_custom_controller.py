"""
Write, register and run your own controller
===========================================

A controller is any object with ``reset()`` and ``__call__(R, omega_body)`` on batches of
vehicles. This example writes one from scratch, Lee's geometric law with gains chosen for
delay margin, registers it by name with a declared option, and runs it against the built-in
``lee`` (the default gains k_R = 2, k_Omega = 1.5) at the paper's delay D = 0.1 s, from the
paper's initial condition. See "Writing your own controller" in the documentation for the
protocol, the registry and plugins.
"""

# %%
# Choosing gains for the delay
# ----------------------------
# Per axis, the linearised Lee loop ``I s^2 + (k_Omega s + k_R) e^{-sD}`` is stable for
# delays below its margin D* (:func:`quadattitude.lee_delay_margin`). At the default gains
# the margin about x is below 0.1 s; smaller gains give a larger margin.

import matplotlib.pyplot as plt
import numpy as np

import quadattitude as qa
from quadattitude.so3 import attitude_error_vector

DELAY_S = 0.1
for k_R, k_Omega in ((qa.DEFAULT_K_R, qa.DEFAULT_K_OMEGA), (1.0, 1.0)):
    margin = qa.lee_delay_margin(k_R, k_Omega, qa.PAPER_INERTIA)
    print(f"k_R = {k_R:g}, k_Omega = {k_Omega:g}: delay margin x / y / z = "
          + " / ".join(f"{m:.3f}" for m in margin) + " s")

# %%
# The controller
# --------------
# ``__call__`` receives the measured attitudes R (B, 3, 3), body to world, and body rates
# omega_body (B, 3) in rad/s, and returns body torques (B, 3) in N m:
# ``U = -k_R e_R - k_Omega Omega + Omega x I Omega`` with ``e_R = vee(R - R^T) / 2``.
# The law has no memory, so ``reset`` has nothing to clear. ``OPTIONS`` declares the
# options: their types, valid ranges and the search ranges a tuner may use.


class GentleLee:
    """Lee's law -k_R e_R - k_Omega Omega + Omega x I Omega, with gains for a 0.1 s delay."""

    OPTIONS = [
        qa.Option("k_R", "float", 1.0, low=0.0, low_open=True, tunable=True, search=(0.05, 50.0), log=True,
                  doc="attitude gain, N m"),
        qa.Option("k_Omega", "float", 1.0, low=0.0, low_open=True, tunable=True, search=(0.05, 20.0), log=True,
                  doc="rate gain, N m s/rad"),
    ]

    def __init__(self, k_R: float = 1.0, k_Omega: float = 1.0) -> None:
        self.k_R = k_R
        self.k_Omega = k_Omega
        self.inertia = np.asarray(qa.PAPER_INERTIA, dtype=float)

    def reset(self, torque_history=None) -> None:
        pass

    def __call__(self, R, omega_body):
        R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
        w = np.asarray(omega_body, dtype=float).reshape(-1, 3)
        gyroscopic = np.cross(w, self.inertia * w)
        return -self.k_R * attitude_error_vector(R) - self.k_Omega * w + gyroscopic


qa.register("gentle-lee", GentleLee)
spec = qa.controller_spec("gentle-lee")
print(spec.summary)
for option in spec.options:
    print("  option", option.describe())

# %%
# Against ``lee`` at D = 0.1 s
# ----------------------------
# Both by name, from the paper's initial condition (90 degrees about y,
# Omega(0) = (0.2, 0.1, 0.5) rad/s), in the paper's scenario. The built-in ``lee`` with the
# same gains must give the same trajectory: a check that the law is written right.

trajectories = {
    "lee (k_R = 2, k_Omega = 1.5)": qa.simulate("lee", delay=DELAY_S),
    "gentle-lee (k_R = 1, k_Omega = 1)": qa.simulate("gentle-lee", delay=DELAY_S),
}
same = qa.simulate("lee", delay=DELAY_S, k_R=1.0, k_Omega=1.0)
gentle = trajectories["gentle-lee (k_R = 1, k_Omega = 1)"]
print(f"gentle-lee vs lee at the same gains: max |R difference| = {np.max(np.abs(gentle.R - same.R)):.1e}")

for label, traj in trajectories.items():
    m = traj.metrics()
    if m.diverged:
        outcome = f"diverged at t = {m.end_time:.3f} s ({m.reason})"
    elif m.converged:
        outcome = f"settled at {m.settling_time:.3f} s"
    else:
        outcome = "did not settle"
    print(f"{label}: final attitude error {m.final_angle_deg:.4f} deg, final rate {m.final_rate:.2e} rad/s; {outcome}")

# %%
# The attitude error
# ------------------
# theta = arccos((tr R - 1) / 2). ``lee`` at the default gains is past its margin and
# its episode stops when ``|Omega|`` passes the plant's divergence bound (100 rad/s); the gentler
# gains settle inside the paper's band (``theta < 1 deg``, ``|Omega| < 0.01 rad/s``, dotted).

fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
for label, traj in trajectories.items():
    ax.plot(traj.t, traj.attitude_error_deg, label=label)
ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
ax.set_xlabel("t (s)")
ax.set_ylabel("attitude error theta (deg)")
ax.set_title(f"A registered controller against lee, D = {DELAY_S:g} s")
ax.legend()
plt.show()
