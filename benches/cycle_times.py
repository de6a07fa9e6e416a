"""Per-cycle compute time over whole closed-loop runs, tails included.

Each machine's tuned run file (docs/robustness/MACHINE.toml: controller with
adaptation, truth plant and rig noise) on the machine's two study scenarios
(``rackfeeder.tuning.machine_scenarios``) against a plant with m_K x 1.5 and
E x 0.95 (so that estimates are applied), one run per scenario and noise
seed; the times are ``rf.simulate``'s own (estimator + controller per
cycle, timed in Rust). Prints p50 / p99 / p99.9 / max over all cycles and
the number of model updates.

    python benches/cycle_times.py [--seeds 0 1 2 3 4]

A shared machine's load shows in the tails: compare builds as ratios in one
session, alternating.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import rackfeeder as rf
from rackfeeder.runconfig import load_run
from rackfeeder.tuning import machine_scenarios
from rackfeeder.tuning.cli import MACHINES

TUNED = Path(__file__).resolve().parent.parent / "docs" / "robustness"


def cycle_times(machine: str, seeds: list[int]) -> tuple[np.ndarray, int]:
    """All cycles' compute times [s] of the machine's runs and the number
    of model updates (m_K or E changed) in them."""
    run = load_run(TUNED / f"{machine}.toml")
    p: rf.Params = run["params"]
    plant = p.replace(m_K=1.5 * p.m_K, E=0.95 * p.E)
    out, updates = [], 0
    for traj in machine_scenarios(p, MACHINES[machine][1]()).values():
        for seed in seeds:
            res = rf.simulate(
                traj,
                p,
                plant_params=plant,
                controller=run["controller"],
                plant=run["plant"],
                seed=seed,
            )
            out.append(np.asarray(res.estimator_time) + np.asarray(res.controller_time))
            model = np.column_stack([res.m_K_model, res.E_model])
            updates += int(np.any(np.diff(model, axis=0) != 0, axis=1).sum())
    return np.concatenate(out), updates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    args = ap.parse_args()
    print("| machine | cycles | model updates | p50 [us] | p99 [us] | p99.9 [us] | max [us] |")
    print("|---|---|---|---|---|---|---|")
    for machine in ["lab_rig", "industrial_mast"]:
        t, updates = cycle_times(machine, args.seeds)
        p50, p99, p999 = np.percentile(t * 1e6, [50, 99, 99.9])
        print(
            f"| {machine} | {t.size} | {updates} | {p50:.2f} | {p99:.2f} | {p999:.2f} "
            f"| {t.max() * 1e6:.1f} |"
        )


if __name__ == "__main__":
    main()
