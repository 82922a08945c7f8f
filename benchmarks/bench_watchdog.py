"""What the cmd_vel watchdog t_w costs and what it buys: reach per period, and the overshoot
of a robot whose controller dies, on the simulator's own base model.

Not a test (the property tests are in tests/test_drive.py). Run from the repository root:

    source scripts/env.sh && python benchmarks/bench_watchdog.py [--deaths 51]

The base is `lf_sim.kinematics.step` (the simulator's Kobuki model: limiter at a_max, exact
arcs) driven by `lf_nav.drive` exactly as in a lockstep run: the command computed from the state
at each exchange t_k is held for the exchange interval (10 Hz) while physics ticks at 50 Hz
(lag `drive.lockstep_lag`). For each T, ||u|| and t_w it prints

- reach: the distance covered in one period from rest, as a fraction of ||u||, for the plan
  that ignores t_w (the old one) and the one that knows it, and the bound 1 - exp(-T / t_w)
  that no plan keeping v t_w <= remaining at every instant can beat;
- overshoot: the controller is killed at ``--deaths`` instants spread over the period (it
  sends nothing from then on); the base keeps its last command until it has had none for t_w
  (the simulator's cmd_vel_timeout rule), then brakes. The worst distance past the end of the
  segment [mm], for the plan that ignores t_w and for the one that knows it.
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

from lf_nav import drive
from lf_sim.kinematics import KobukiLimits, UnicycleState, step

EXCHANGE, PHYSICS = 0.1, 0.02


def run(length: float, T: float, plan_tw: float, base_tw: float, death: float) -> tuple:
    """One period from rest along +x; returns (reach at T [m], max along-track [m])."""
    limits = drive.DriveLimits(watchdog=plan_tw)
    kin = KobukiLimits()
    state = UnicycleState.at_rest(np.zeros((1, 3)))
    tracker = drive.start(drive.plan_segment(np.zeros(2), 0.0, np.array([length, 0.0]), T),
                          limits)
    sub = int(round(EXCHANGE / PHYSICS))
    lag = drive.lockstep_lag(EXCHANGE, PHYSICS)
    cmd, last_cmd_t = (0.0, 0.0), -math.inf
    reach, along, k = None, 0.0, 0
    t_stop = T + base_tw + 5.0              # the plan never commands past T
    while k * PHYSICS < t_stop:
        t = k * PHYSICS
        if k % sub == 0 and t < death - 1e-12 and t < T - 1e-12:
            tracker, c = drive.step(tracker, state.positions[0], float(state.yaw[0]),
                                    float(state.v[0]), float(state.w[0]), t, EXCHANGE, limits,
                                    lag=lag)
            cmd, last_cmd_t = (c.v, c.w), t
        if abs(t - T) < 1e-9:
            reach = float(state.x[0])
        held = cmd if t - last_cmd_t <= base_tw + 1e-12 else (0.0, 0.0)
        state = step(state, np.array([held[0]]), np.array([held[1]]), PHYSICS, kin)
        along = max(along, float(state.x[0]))
        k += 1
    return reach, along


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--deaths", type=int, default=51, help="death instants per case (>= 2)")
    args = ap.parse_args()
    if args.deaths < 2:
        ap.error("--deaths must be >= 2")
    print(f"load average {os.getloadavg()[0]:.2f}; lockstep exchange {EXCHANGE:g} s, physics "
          f"{PHYSICS:g} s; {args.deaths} death instants per case")
    print("| T [s] | \\|\\|u\\|\\| [mm] | t_w [s] | reach / \\|\\|u\\|\\|, plan t_w = 0 | "
          "reach / \\|\\|u\\|\\|, plan knows t_w | bound 1 - e^(-T/t_w) | worst overshoot, "
          "plan t_w = 0 [mm] | worst overshoot, plan knows t_w [mm] |")
    print("|---|---|---|---|---|---|---|---|")
    for T in (0.5, 1.0):
        for length in (0.01, 0.04):
            for tw in (0.1, 0.3, 0.6):
                old_reach, _ = run(length, T, 0.0, tw, math.inf)
                reach, _ = run(length, T, tw, tw, math.inf)
                deaths = np.linspace(0.0, T, args.deaths)
                old = max(run(length, T, 0.0, tw, d)[1] for d in deaths) - length
                good = max(run(length, T, tw, tw, d)[1] for d in deaths) - length
                bound = 1.0 - math.exp(-T / tw)
                print(f"| {T:g} | {length * 1e3:g} | {tw:g} | {old_reach / length:.3f} | "
                      f"{reach / length:.3f} | {bound:.3f} | {max(old, 0.0) * 1e3:.2f} | "
                      f"{max(good, 0.0) * 1e3:.2f} |", flush=True)


if __name__ == "__main__":
    main()
