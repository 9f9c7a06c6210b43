"""Cost of the closed-loop simulation of the paper's move: Pinocchio plant vs batched closed-form plant.

Checks first (a batch of runs on the derived closed-form plant against the
same runs, one by one, on the Pinocchio plant: 1e-9 m), then times in one
run, side by side:

- one run of the paper's protocol on the Pinocchio plant (RK4 at 20 kHz,
  the eq. (18) controller at 2 kHz with the derived model);
- ``n`` runs batched on the derived closed-form plant (``record="state"``).

Target: 1e4 Monte-Carlo runs of the paper's move in < 60 s.
Usage::

    python benchmarks/bench_closed_loop.py [--n 10000] [--horizon-ms 200]
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np

import ppm_pin
from ppm_pin.control import Plant, simulate
from ppm_pin.paper.control import paper_move
from ppm_pin.paper.control.rig import PAPER_ENCODER, paper_controller
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.paper.validation import validate
from ppm_pin.validation import approve

CHECK_ATOL = 1e-9
"""Largest difference [m] allowed between the closed-form and the Pinocchio plant."""
TARGET_S_PER_1E4 = 60.0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="batched runs (default 1e4)")
    parser.add_argument("--horizon-ms", type=float, default=200.0, help="simulated time [ms] (default 200)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)

    params = ppm_pin.Parameters.paper()
    derived = derived_model(params)
    approval = approve(derived, validate(derived, params, n_states=256))
    ref = ppm_pin.ReferenceModel(params)
    tr = paper_move(params)
    horizon = args.horizon_ms * 1e-3
    rng = np.random.default_rng(0)

    # check before timing: batch on the closed form == single runs on Pinocchio
    offsets = rng.normal(0.0, 3e-6, size=(3, 2))
    batch = simulate(
        tr,
        paper_controller(approval),
        Plant(derived),
        horizon=min(horizon, 0.03),
        n_runs=3,
        q0=tr.q0 + offsets,
        encoder=PAPER_ENCODER,
    )
    for i in range(3):
        single = simulate(
            tr,
            paper_controller(approval),
            Plant(ref),
            horizon=min(horizon, 0.03),
            q0=tr.q0 + offsets[i],
            encoder=PAPER_ENCODER,
        )
        diff = float(np.max(np.abs(batch.q[i] - single.q[0])))
        if diff > CHECK_ATOL:
            print(f"CHECK FAILED: run {i} differs by {diff:.3e} m (> {CHECK_ATOL:g} m)")
            return 1
    print(f"check passed: batched closed-form runs match the Pinocchio runs to {CHECK_ATOL:g} m")

    t0 = time.perf_counter()
    simulate(tr, paper_controller(approval), Plant(ref), horizon=horizon, encoder=PAPER_ENCODER)
    t_pin = time.perf_counter() - t0

    q0 = tr.q0 + rng.normal(0.0, 2e-6, size=(args.n, 2))
    t0 = time.perf_counter()
    simulate(
        tr,
        paper_controller(approval),
        Plant(derived),
        horizon=horizon,
        n_runs=args.n,
        q0=q0,
        record="state",
        encoder=PAPER_ENCODER,
    )
    t_batch = time.perf_counter() - t0

    per_1e4 = t_batch / args.n * 1e4
    print("| plant | runs | wall time [s] | per run [ms] |")
    print("| --- | --- | --- | --- |")
    print(f"| Pinocchio closed chain | 1 | {t_pin:.2f} | {1e3 * t_pin:.1f} |")
    print(f"| derived closed form, batched | {args.n} | {t_batch:.2f} | {1e3 * t_batch / args.n:.3f} |")
    print(
        f"speed-up per run: {t_pin / (t_batch / args.n):.0f}x; 1e4 runs would take {per_1e4:.1f} s "
        f"(target < {TARGET_S_PER_1E4:g} s: {'met' if per_1e4 < TARGET_S_PER_1E4 else 'NOT met'})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
