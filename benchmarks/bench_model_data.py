"""Threads on one closed-chain model: ``python benchmarks/bench_model_data.py [--states N]``.

One :class:`~ppm_pin.models.closed_chain.ClosedChainModel` (the five-bar of
:mod:`ppm_pin.description.examples`) shared by threads, each with its own data
(``docs/architecture.md``, *Model and data*). Checks before it times: every thread's results
are the bits of the same calls made serially with a fresh data. Then, side by side in one run:

- two threads each evaluating a batch of N states (the core releases the GIL for batches of at
  least ``GIL_RELEASE_WORK`` state evaluations) against one thread evaluating both batches;
- one-state calls and a batch of two (both keep the GIL) and a batch of N (releases it), alone
  and beside a thread running pure Python: what releasing the GIL for small calls would cost.
"""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np

from ppm_pin.description import examples
from ppm_pin.models import ClosedChainModel, _chain


def _batch(model: ClosedChainModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 2.0 * np.pi, model.nv)
    x0 = model.reference_coordinates()
    t = np.linspace(0.0, 2.0 * np.pi, n)
    x = x0 + 0.1 * np.sin(t[:, None] + phase)
    return np.ascontiguousarray(x), np.ascontiguousarray(rng.uniform(-0.5, 0.5, (n, model.nv)))


def _rate(fn, seconds: float) -> float:
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n / (time.perf_counter() - t0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=20000, help="states per batch (default 20000)")
    parser.add_argument("--rounds", type=int, default=7, help="timed rounds (median reported)")
    args = parser.parse_args(argv)
    model = ClosedChainModel.from_description(examples.five_bar())
    batches = [_batch(model, args.states, seed) for seed in (1, 2)]

    # check: each thread's results are the serial bits of the same calls with a fresh data
    want = [model.dynamics(x, u, data=model.create_data()) for x, u in batches]
    got: list = [None, None]

    def thread(i: int) -> None:
        got[i] = model.dynamics(*batches[i], data=model.create_data())

    workers = [threading.Thread(target=thread, args=(i,)) for i in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    for g, w in zip(got, want):
        for a, b in zip(g, w):
            np.testing.assert_array_equal(a, b)
    print(f"check: two threads give the serial bits ({args.states} states each): ok")

    def one_thread() -> None:
        data = model.create_data()
        for x, u in batches:
            model.dynamics(x, u, data=data)

    def two_threads() -> None:
        ts = [
            threading.Thread(target=lambda b=b: model.dynamics(*b, data=model.create_data())) for b in batches
        ]
        for t in ts:
            t.start()
        for t in ts:
            t.join()

    one, two = [], []
    for r in range(args.rounds):
        for fn, acc in (
            ((one_thread, one), (two_threads, two)) if r % 2 == 0 else ((two_threads, two), (one_thread, one))
        ):
            t0 = time.perf_counter()
            fn()
            acc.append(time.perf_counter() - t0)
    m1, m2 = float(np.median(one)), float(np.median(two))
    print(
        f"2 batches of {args.states} states: one thread {m1 * 1e3:.1f} ms, two threads {m2 * 1e3:.1f} ms "
        f"(speed-up {m1 / m2:.2f}x; GIL released from {_chain.GIL_RELEASE_WORK} state evaluations)"
    )

    x1, u1 = (np.ascontiguousarray(a[0]) for a in batches[0])
    x2, u2 = (np.ascontiguousarray(a[:2]) for a in batches[0])
    xb, ub = (np.ascontiguousarray(a[: 2 * _chain.GIL_RELEASE_WORK]) for a in batches[0])
    calls = {
        "one state (keeps the GIL)": lambda: model.dynamics(x1, u1),
        "batch of 2 (keeps the GIL)": lambda: model.dynamics(x2, u2),
        f"batch of {len(xb)} (releases it)": lambda: model.dynamics(xb, ub),
    }
    alone = {k: _rate(f, 0.5) for k, f in calls.items()}
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            sum(range(100))

    spinner = threading.Thread(target=spin)
    spinner.start()
    try:
        beside = {k: _rate(f, 0.5) for k, f in calls.items()}
    finally:
        stop.set()
        spinner.join()
    for k in calls:
        print(
            f"{k:32s} alone {alone[k]:10.0f} calls/s, beside a pure-Python thread {beside[k]:10.0f} calls/s"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
