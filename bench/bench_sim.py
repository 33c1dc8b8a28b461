"""Simulation speed: simulated seconds per wall second per scenario, and per-step cost of the
control computation (observer + controller + admittance). Run: `make bench` or
`python bench/bench_sim.py [--duration S] [--repeat N]`. Prints a table; asserts nothing."""

import argparse
import time

import numpy as np

from exo_teleop.core.admittance import Admittance
from exo_teleop.core.controllers import make_controller
from exo_teleop.core.observer import MomentumObserver
from exo_teleop.core.plant import Plant
from exo_teleop.core.sim import SimConfig, run_scenario

RUNS = [('tracking', 'pd'), ('tracking', 'pd_mo'), ('tracking', 'rbf'),
        ('transparency', 'rbf'), ('estimation', None), ('transparency-compare', None)]


def scenario_speed(duration_s: float, repeat: int) -> list[tuple[str, float, float]]:
    """(label, simulated s per wall s (best of repeat), wall s)."""
    cfg = SimConfig(duration_s=duration_s)
    rows = []
    for scenario, controller in RUNS:
        n_runs = 4 if scenario == 'transparency-compare' else 1
        best = float('inf')
        for _ in range(repeat):
            t0 = time.perf_counter()
            run_scenario(scenario, cfg, controller)
            best = min(best, time.perf_counter() - t0)
        label = scenario + (f' --controller {controller}' if controller else '')
        rows.append((label, n_runs * duration_s / best, best))
    return rows


def control_step_cost(mode: str, steps: int = 20000) -> np.ndarray:
    """Per-cycle cost [us] of observer + admittance + controller on live plant data."""
    plant = Plant()
    observer, admittance = MomentumObserver(), Admittance()
    controller = make_controller(mode)
    admittance.reset(plant.q)
    tau = np.zeros(4)
    rng = np.random.default_rng(0)
    tau_ext = rng.normal(0.0, 0.3, (steps, 4))
    cost = np.empty(steps)
    dt = 0.001
    for k in range(steps):
        plant.sense()
        st = plant.state
        t0 = time.perf_counter_ns()
        observer.step(plant.qd, tau, st.M, st.CTqd, st.g, tau_ext[k], dt)
        q_ref, qd_ref = admittance.step(tau_ext[k], dt)
        tau = controller.step(plant.q, plant.qd, q_ref, qd_ref, st.g, observer.tau_f_hat, dt)
        cost[k] = (time.perf_counter_ns() - t0) * 1e-3
        plant.step(tau, dt)
    return cost[1000:]


def model_update_cost(steps: int = 20000) -> np.ndarray:
    """Per-call cost [us] of ModelState.update (M, g, C, J, FK at one (q, q'))."""
    state = Plant().state
    q, qd = np.array([0.1, 0.4, 0.2, 0.7]), np.array([0.1, -0.2, 0.3, 0.1])
    cost = np.empty(steps)
    for k in range(steps):
        t0 = time.perf_counter_ns()
        state.update(q, qd)
        cost[k] = (time.perf_counter_ns() - t0) * 1e-3
    return cost[1000:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--repeat', type=int, default=2)
    args = parser.parse_args()
    print(f'**Scenario speed (dt = 1 ms, {args.duration:g} s simulated per run, best of '
          f'{args.repeat})**\n')
    print('| scenario | sim s / wall s | wall s |')
    print('|---|---|---|')
    for label, speed, wall in scenario_speed(args.duration, args.repeat):
        print(f'| {label} | {speed:.1f} | {wall:.2f} |')
    print('\n**Per-cycle cost [us]** (observer + admittance + controller; model update apart)\n')
    print('| part | median | p99 |')
    print('|---|---|---|')
    for mode in ('pd', 'pd_mo', 'rbf'):
        cost = control_step_cost(mode)
        print(f'| control, {mode} | {np.median(cost):.1f} | {np.percentile(cost, 99):.1f} |')
    cost = model_update_cost()
    print(f'| ModelState.update (M, g, C, J) | {np.median(cost):.1f} | '
          f'{np.percentile(cost, 99):.1f} |')


if __name__ == '__main__':
    main()
