"""
Reproduce the paper's Fig. 1
============================

*Attitude Stabilization of Quadrotor with Input Time Delay* shows (section 5, Figs. 1-3)
that its predictor feedback brings the quadrotor from a 90 degree tilt to
``(R, Omega) = (I, 0)`` within 5 s when the torques arrive D = 0.1 s late, while Lee's
geometric controller, which ignores the delay, fails. This example runs both episodes on
the MuJoCo plant with :func:`quadattitude.simulate`, draws the attitude error of Fig. 1,
prints the settling times at the paper's four delays, and draws Figs. 1-3 with
:func:`quadattitude.plots.plot_paper_figures`, as ``quadattitude reproduce`` does.
"""

# %%
# Two episodes at D = 0.1 s
# -------------------------
# :func:`quadattitude.simulate` defaults to the paper's scenario: its initial condition
# (R(0) = 90 degrees about the body y axis, Omega(0) = (0.2, 0.1, 0.5) rad/s), its inertia
# diag(0.082, 0.0845, 0.1377) kg m^2 and a 10 s horizon. Both controllers use the default
# gains k_R = 2, k_Omega = 1.5; the predictor compensates the true delay (D_hat = D).

import matplotlib.pyplot as plt

import quadattitude as qa
from quadattitude.plots import plot_paper_figures
from quadattitude.so3 import psi

DELAY_S = 0.1
trajectories = {name: qa.simulate(name, delay=DELAY_S) for name in ("lee", "predictor")}

for name, traj in trajectories.items():
    m = traj.metrics()
    if m.converged:
        print(f"{name:9s}: converged, settles at {m.settling_time:.3f} s (theta < 1 deg, |Omega| < 0.01 rad/s)")
    else:
        print(f"{name:9s}: diverged at t = {m.end_time:.3f} s ({m.reason})")

# %%
# Fig. 1: attitude error
# ----------------------
# The attitude error angle theta = arccos((tr R - 1) / 2) and the configuration error
# Psi = tr(I - R) / 2 of the paper's section 2.2. Lee's episode stops when ``|Omega|``
# passes the plant's divergence bound of 100 rad/s.

fig, (ax_theta, ax_psi) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, constrained_layout=True)
for name, traj in trajectories.items():
    ax_theta.plot(traj.t, traj.attitude_error_deg, label=name)
    ax_psi.plot(traj.t, psi(traj.R), label=name)
ax_theta.axhline(1.0, color="0.5", lw=0.8, ls=":")
ax_theta.set_ylabel("attitude error theta (deg)")
ax_psi.set_ylabel("Psi = tr(I - R) / 2")
ax_psi.set_xlabel("t (s)")
ax_theta.legend()
fig.suptitle(f"Fig. 1: attitude, D = {DELAY_S:g} s")
plt.show()

# %%
# The paper's claims at four delays
# ---------------------------------
# The paper reports the same stabilisation at D = 0.05, 0.2 and 0.3 s. Lee converges only
# inside its linearised delay margin (:func:`quadattitude.lee_delay_margin`: 0.0817 s
# about x at these gains).

print("D (s)   lee           predictor")
for delay in (0.05, 0.1, 0.2, 0.3):
    cells = []
    for name in ("lee", "predictor"):
        traj = trajectories[name] if delay == DELAY_S else qa.simulate(name, delay=delay)
        m = traj.metrics()
        cells.append(f"{m.settling_time:.3f} s" if m.converged else "diverged")
    print(f"{delay:<7g} {cells[0]:<13s} {cells[1]}")
print(f"Lee's delay margin about x, y, z: {', '.join(f'{d:.4f}' for d in qa.lee_delay_margin(2.0, 1.5))} s")

# %%
# Figs. 1-3 as ``quadattitude reproduce`` draws them
# --------------------------------------------------
# :func:`~quadattitude.plots.plot_paper_figures` returns the three figures (attitude,
# angular velocity, control input). Their rate and torque axes follow the bounded
# curves; Lee's curves leave them, marked by a triangle and a note with the time and
# the largest magnitude.

figures = plot_paper_figures(trajectories, delay=DELAY_S)
plt.show()
