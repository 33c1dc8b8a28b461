"""`exo-teleop sim SCENARIO`: the paper's simulation study (Figs. 4, 5, 7, 9)."""

import json
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from ..core.controllers import MODES
from ..core.sim import SCENARIOS, SimConfig, override, run_scenario


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help='run a scenario of the simulation study')
    p.add_argument('scenario', choices=SCENARIOS)
    p.add_argument('--controller', choices=MODES, help='controller (where it applies)')
    p.add_argument('--duration', type=float, help='simulated time [s] (default 20)')
    p.add_argument('--seed', type=int, help='seed of the RBF centres and weights (default 0)')
    p.add_argument('--config', help='YAML file of SimConfig overrides (see config/sim.yaml)')
    p.add_argument('--wire', action='store_true',
                   help='model the bus as the node graph meets it: one cycle from a state to '
                        'its torque, MIT 16/12-bit quantization (core/wire.py)')
    p.add_argument('--json', action='store_true', help='only the result JSON on stdout')
    p.add_argument('--plot', metavar='DIR', help='write PNG figures to DIR')
    p.add_argument('--save', metavar='FILE', help='write the time series (.npz or .csv)')
    p.set_defaults(run=run)


def load_config(args) -> SimConfig:
    """SimConfig from defaults, --config file, then --duration/--seed."""
    cfg = SimConfig()
    if args.config:
        changes = yaml.safe_load(Path(args.config).read_text()) or {}
        if not isinstance(changes, dict):
            raise ValueError(f'--config {args.config}: expected a mapping of SimConfig keys')
        cfg = override(cfg, changes)
    if args.duration is not None:
        cfg = override(cfg, {'duration_s': args.duration})
    if args.seed is not None:
        cfg = override(cfg, {'seed': args.seed})
    if getattr(args, 'wire', False):
        cfg = override(cfg, {'wire': {'enabled': True}})
    return cfg


class Progress:
    """tqdm bar on a terminal (stderr) for runs that take over a second; silent otherwise."""

    def __init__(self, enabled: bool, total_steps: int):
        self.enabled = enabled and sys.stderr.isatty()
        self.total = total_steps
        self.bar = None
        self.done = 0
        self.start = time.monotonic()

    def __call__(self, k: int, n: int) -> None:
        if not self.enabled:
            return
        if self.bar is None and time.monotonic() - self.start > 1.0:
            from tqdm import tqdm
            self.bar = tqdm(total=self.total, unit='step', unit_scale=True, file=sys.stderr,
                            initial=self.done, leave=False)
        self.done += 1000 if k else 0
        if self.bar is not None and k:
            self.bar.update(1000)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def save_series(path: Path, runs: dict) -> None:
    """All runs' arrays in one .npz (keys `<run>/<field>`) or a wide .csv."""
    arrays = {}
    for label, run in runs.items():
        for field, value in vars(run).items():
            arrays[f'{label}/{field}'] = value
    if path.suffix == '.npz':
        np.savez_compressed(path, **arrays)
        return
    if path.suffix != '.csv':
        raise ValueError(f'--save {path}: use a .npz or .csv file name')
    columns, names = [], []
    for key, value in arrays.items():
        value = value.reshape(len(value), -1)
        columns.append(value)
        names += [key] if value.shape[1] == 1 else [f'{key}[{i}]' for i in range(value.shape[1])]
    np.savetxt(path, np.hstack(columns), delimiter=',', header=','.join(names), comments='')


def run(args) -> int:
    """Run the scenario, print metrics, optionally plot and save."""
    cfg = load_config(args)
    n_runs = 4 if args.scenario == 'transparency-compare' else 1
    progress = Progress(True, n_runs * int(round(cfg.duration_s / cfg.dt_s)))
    t0 = time.perf_counter()
    try:
        result, runs = run_scenario(args.scenario, cfg, args.controller, on_progress=progress)
    finally:
        progress.close()
    wall = time.perf_counter() - t0
    if args.save:
        save_series(Path(args.save), runs)
    if args.plot:
        from . import plots
        written = plots.plot_scenario(result, runs, cfg, Path(args.plot))
        if not args.json:
            print('figures: ' + ', '.join(str(p) for p in written))
    if args.json:
        print(json.dumps(result))
    else:
        print(f'{args.scenario} ({result["controller"]}), {cfg.duration_s:g} s simulated in '
              f'{wall:.2f} s wall ({n_runs * cfg.duration_s / wall:.1f}x real time)')
        print(json.dumps(result['metrics'], indent=2))
    return 0
