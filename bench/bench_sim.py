"""Simulation speed: simulated seconds per wall second per scenario, and per-step cost of the
control computation (observer + controller + admittance). Run: `make bench` or
`python bench/bench_sim.py [--duration S] [--repeat N]`. Writes bench/results/bench_sim.json
and the table in docs/simulation.md; asserts nothing."""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from exo_teleop.core.admittance import Admittance
from exo_teleop.core.controllers import make_controller
from exo_teleop.core.observer import MomentumObserver
from exo_teleop.core.plant import Plant
from exo_teleop.core.sim import SimConfig, run_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchlib  # noqa: E402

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


def table(record: dict) -> str:
    """The docs' tables of a result (bench/results/bench_sim.json)."""
    lines = [f"**Scenario speed** (dt = 1 ms, {record['duration_s']:g} s simulated per run, "
             f"best of {record['repeat']}; {benchlib.provenance(record)})", '',
             '| scenario | sim s / wall s | wall s |', '|---|---|---|']
    lines += [f"| {r['scenario']} | {r['speed']:.1f} | {r['wall_s']:.2f} |"
              for r in record['scenarios']]
    lines += ['', '**Per-cycle cost [us]** (observer + admittance + controller; the model '
              'update apart)', '', '| part | median | p99 |', '|---|---|---|']
    lines += [f"| {r['part']} | {r['median_us']:.1f} | {r['p99_us']:.1f} |"
              for r in record['costs']]
    return '\n'.join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--repeat', type=int, default=2)
    args = parser.parse_args()
    scenarios = [{'scenario': label, 'speed': speed, 'wall_s': wall}
                 for label, speed, wall in scenario_speed(args.duration, args.repeat)]
    costs = [(f'control, {mode}', control_step_cost(mode)) for mode in ('pd', 'pd_mo', 'rbf')]
    costs.append(('ModelState.update (M, g, C, J)', model_update_cost()))
    benchlib.write('bench_sim', {
        'duration_s': args.duration, 'repeat': args.repeat, 'scenarios': scenarios,
        'costs': [{'part': part, 'median_us': float(np.median(c)),
                   'p99_us': float(np.percentile(c, 99))} for part, c in costs]})
    print(table(benchlib.read('bench_sim')))
    benchlib.update_docs('bench_sim', table)


if __name__ == '__main__':
    main()
