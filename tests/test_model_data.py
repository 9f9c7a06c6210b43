"""Model and data separate, as in Pinocchio: one immutable ClosedChainModel shared by threads, each
evaluation's state in a ClosedChainData (``model.create_data()``, or the thread's own by default).

The rule on history (``ppm_pin.models.closed_chain``, *History*): a warm-started data's results
depend on its own previous calls only (the same calls in the same order give the same bits, in
any thread, beside any other thread); a history-free data (``create_data(warm_start=False)``) gives
a fresh data's first-call bits whatever came before; the two differ by what the assembly
tolerance leaves (checked here against the documented bound).
"""

from __future__ import annotations

import copy
import pickle
import sys
import threading

import numpy as np
import pytest

from ppm_pin import ReferenceModel
from ppm_pin.description import examples
from ppm_pin.errors import ArgumentTypeError, ImmutableModelError, ModelEvaluationError
from ppm_pin.models import ClosedChainModel, _chain
from ppm_pin.models.closed_chain import ASSEMBLY_TOLERANCE, SINGULARITY_TOLERANCE, ClosedChainData

SEED = 20260522
N_STATES = 60
BIG_BATCH = 3 * _chain.GIL_RELEASE_WORK  # a batch that releases the GIL: threads overlap in the core
HISTORY_Q_ATOL = ASSEMBLY_TOLERANCE / SINGULARITY_TOLERANCE
"""Largest change of the assembled coordinates (scaled) two histories may give: the closure
residual every start ends below, over the smallest singular value a state may have."""
HISTORY_RTOL = 1e-9
"""M_u, C_u and accelerations of two histories, relative to their largest entry (measured: 2e-12)."""

_MODELS: dict[str, ClosedChainModel] = {}


def _model(name: str) -> ClosedChainModel:
    if name not in _MODELS:
        _MODELS[name] = (
            ReferenceModel()
            if name == "ppm"
            else ClosedChainModel.from_description(examples.EXAMPLES[name]())
        )
    return _MODELS[name]


def _path(model: ClosedChainModel, seed: int, n: int = N_STATES) -> list[tuple[np.ndarray, ...]]:
    """States along a closed periodic path near the reference (the warm start acts), with rates and forces."""
    rng = np.random.default_rng(seed)
    if isinstance(model, ReferenceModel):
        p = model.params
        x = rng.uniform(p.actuator_lower, p.actuator_upper, (n, 2))
    else:
        phase = rng.uniform(0.0, 2.0 * np.pi, model.nv)
        x0 = model.reference_coordinates()
        x = np.array(
            [model.integrate(x0, 0.1 * np.sin(t + phase), 1.0) for t in np.linspace(0, 2 * np.pi, n)]
        )
    u = rng.uniform(-0.5, 0.5, (n, model.nv))
    F = rng.uniform(-1.0, 1.0, (n, model.nv))
    return [tuple(np.ascontiguousarray(a) for a in s) for s in zip(x, u, F)]


def _sequence(model: ClosedChainModel, states, data=None) -> list[np.ndarray]:
    """Every evaluation method on each state in turn (with ``data=``, or the thread's own), flattened."""
    out: list[np.ndarray] = []
    kw = {} if data is None else {"data": data}
    for x, u, F in states:
        out.append(model.assemble(x, **kw))
        out.extend(model.dynamics(x, u, **kw))
        out.append(model.forward_dynamics(x, u, F, **kw))
        out.append(model.inverse_dynamics(x, u, F, **kw))
        out.extend(model.forward_dynamics_derivatives(x, u, F, **kw))
        out.append(model.velocity_map(x, **kw))
        out.append(model.kinetic_energy(x, u, **kw))
    return out


def _assert_bits(got: list[np.ndarray], want: list[np.ndarray], what: str) -> None:
    assert len(got) == len(want), what
    for i, (g, w) in enumerate(zip(got, want)):
        np.testing.assert_array_equal(g, w, err_msg=f"{what}: result {i}")


def _in_threads(fn, n_threads: int) -> list:
    """``fn(i)`` in ``n_threads`` threads started together; their results (re-raising a failure)."""
    barrier = threading.Barrier(n_threads)
    results: list = [None] * n_threads
    errors: list = []

    def work(i: int) -> None:
        try:
            barrier.wait()
            results[i] = fn(i)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return results


@pytest.fixture
def switching():
    """Threads switched every microsecond (the default 5 ms would let each run its calls alone)."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    yield
    sys.setswitchinterval(interval)


@pytest.mark.parametrize("name", ["ppm", "five_bar", "floating_leg", "ball_rod"])
def test_threads_hammering_one_model_get_each_sequence_s_serial_bits(name, switching):
    """Four threads, each with its own states, on one model and their default data: each thread's
    results are the bits of its states evaluated serially with a fresh data of its own."""
    model = _model(name)
    paths = [_path(model, SEED + i) * 3 for i in range(4)]
    want = [_sequence(model, p, model.create_data()) for p in paths]
    got = _in_threads(lambda i: _sequence(model, paths[i]), 4)
    for i in range(4):
        _assert_bits(got[i], want[i], f"{name}, thread {i}")


@pytest.mark.parametrize("name", ["five_bar", "four_bar_weld"])
def test_threads_with_their_own_data_and_big_batches_overlap_in_the_core(name, switching):
    """Batches big enough to release the GIL, from four threads at once (each with its own
    ``create_data()``): the serial bits, batches and single states interleaved."""
    model = _model(name)
    paths = [_path(model, SEED + 10 + i, n=BIG_BATCH) for i in range(4)]
    batches = [tuple(np.ascontiguousarray(np.array(a)) for a in zip(*p)) for p in paths]

    def run(i: int, data) -> list[np.ndarray]:
        x, u, F = batches[i]
        out = [*model.dynamics(x, u, data=data), model.forward_dynamics(x, u, F, data=data)]
        return out + _sequence(model, paths[i][:10], data)

    want = [run(i, model.create_data()) for i in range(4)]
    got = _in_threads(lambda i: run(i, model.create_data()), 4)
    for i in range(4):
        _assert_bits(got[i], want[i], f"{name}, thread {i}")


def test_two_datas_of_one_model_do_not_see_each_other():
    """Calls on two datas interleaved give each data's sequence alone, bit for bit."""
    model = _model("five_bar")
    a, b = _path(model, SEED + 20), _path(model, SEED + 21)
    want_a, want_b = _sequence(model, a, model.create_data()), _sequence(model, b, model.create_data())
    da, db = model.create_data(), model.create_data()
    got_a: list[np.ndarray] = []
    got_b: list[np.ndarray] = []
    for sa, sb in zip(a, b):
        got_a += _sequence(model, [sa], da)
        got_b += _sequence(model, [sb], db)
        model.dynamics(*sb[:2])  # and the thread's default data between them
    _assert_bits(got_a, want_a, "data a")
    _assert_bits(got_b, want_b, "data b")


def test_a_fresh_data_gives_a_reproducible_sequence_and_reset_makes_it_fresh():
    model = _model("five_bar")
    states = _path(model, SEED + 30)
    first = _sequence(model, states, model.create_data())
    _assert_bits(_sequence(model, states, model.create_data()), first, "a second fresh data")
    data = model.create_data()
    _sequence(model, states[::-1], data)  # another history
    data.reset_warm_start()
    _assert_bits(_sequence(model, states, data), first, "after reset_warm_start")
    model.reset_warm_start(data=data)  # the model's spelling, on a given data
    _assert_bits(_sequence(model, states, data), first, "after model.reset_warm_start(data=...)")


@pytest.mark.parametrize("name", ["five_bar", "four_bar_point", "floating_leg"])
def test_a_history_free_data_gives_a_fresh_data_s_first_call_in_any_order(name):
    """``create_data(warm_start=False)``: every state's bits are those of a fresh data's first call,
    in forward or reverse order, one by one or as one batch."""
    model = _model(name)
    states = _path(model, SEED + 40)
    cold = model.create_data(warm_start=False)
    assert cold.warm_start is False and model.create_data().warm_start is True
    forward = [_sequence(model, [s], cold) for s in states]
    backward = [_sequence(model, [s], cold) for s in states[::-1]][::-1]
    first = [_sequence(model, [s], model.create_data()) for s in states]
    for i in range(len(states)):
        _assert_bits(forward[i], first[i], f"state {i}, forward order")
        _assert_bits(backward[i], first[i], f"state {i}, reverse order")
    x, u = (np.ascontiguousarray(np.array(a)) for a in list(zip(*states))[:2])
    M, C = model.dynamics(x, u, data=cold)
    for i in range(len(states)):
        np.testing.assert_array_equal(M[i], first[i][1])
        np.testing.assert_array_equal(C[i], first[i][2])


@pytest.mark.parametrize("name", ["five_bar", "four_bar_point", "four_bar_axis", "ball_rod", "floating_leg"])
def test_the_history_of_a_warm_data_moves_only_the_last_digits(name):
    """A warm sequence along a path against the history-free bits of each state: the assembled
    coordinates within the documented bound, the dynamics within HISTORY_RTOL of their size."""
    model = _model(name)
    states = _path(model, SEED + 50)
    warm, cold = model.create_data(), model.create_data(warm_start=False)
    q_atol = HISTORY_Q_ATOL * max(1.0, model.length_scale)  # a length's bound is the length scale's
    for x, u, F in states:
        qw, qc = model.assemble(x, data=warm), model.assemble(x, data=cold)
        np.testing.assert_allclose(qw, qc, rtol=0, atol=q_atol)
        for w, c in zip(
            (*model.dynamics(x, u, data=warm), model.forward_dynamics(x, u, F, data=warm)),
            (*model.dynamics(x, u, data=cold), model.forward_dynamics(x, u, F, data=cold)),
        ):
            np.testing.assert_allclose(w, c, rtol=0, atol=HISTORY_RTOL * max(np.abs(c).max(), 1e-300))


def test_the_lazy_mobility_analysis_runs_once_for_threads_that_start_together(monkeypatch):
    """A model built directly (its analysis and evaluators built on first use): four threads
    calling it at once get one analysis, one set of coordinates and the same bits."""
    from ppm_pin.models import mobility

    desc = examples.floating_leg()
    loaded = ClosedChainModel.from_description(desc)
    runs = []
    original = mobility.MobilityAnalysis.run

    def counted(self, q):
        runs.append(threading.get_ident())
        return original(self, q)

    monkeypatch.setattr(mobility.MobilityAnalysis, "run", counted)
    model = ClosedChainModel(
        desc.model,
        desc.closures,
        loaded.actuated_joints,
        q_reference=loaded.q_reference,
        couplings=desc.couplings,
        joint_dynamics=desc.joint_dynamics,
    )
    states = _path(loaded, SEED + 60, n=5)
    got = _in_threads(lambda i: (model.nv, model.independent_joints, _sequence(model, states)), 4)
    assert len(runs) == 1
    assert {g[0] for g in got} == {loaded.nv}
    assert {g[1] for g in got} == {loaded.independent_joints}
    for g in got[1:]:
        _assert_bits(g[2], got[0][2], "threads of a lazily analysed model")


def test_each_thread_has_its_own_pinocchio_data():
    model = _model("five_bar")
    mine = model.data
    assert model.data is mine
    theirs = _in_threads(lambda i: model.data, 2)
    assert theirs[0] is not mine and theirs[1] is not mine and theirs[0] is not theirs[1]


def test_a_data_entered_by_a_second_thread_is_refused_by_name():
    """Passing one data to two threads is the caller's error: a thread entering it while another
    computes a GIL-releasing batch gets ModelEvaluationError naming the rule, never a wrong result."""
    model = _model("five_bar")
    path = _path(model, SEED + 70, n=8 * _chain.GIL_RELEASE_WORK)
    x, u = (np.ascontiguousarray(np.array(a)) for a in list(zip(*path))[:2])
    shared = model.create_data()
    want = model.dynamics(x, u, data=model.create_data())
    entering = threading.Event()
    out: dict = {}

    def batch() -> None:
        entering.set()
        out["result"] = model.dynamics(x, u, data=shared)

    worker = threading.Thread(target=batch)
    worker.start()
    entering.wait()
    refusals = []
    while worker.is_alive():
        try:
            model.dynamics(x[0], u[0], data=shared)
        except ModelEvaluationError as exc:
            refusals.append(str(exc))
    worker.join()
    assert refusals, "the second thread was never refused (the batch did not release the GIL?)"
    assert "in use by another thread" in refusals[0] and "create_data()" in refusals[0]
    np.testing.assert_allclose(out["result"][0], want[0], rtol=HISTORY_RTOL)
    np.testing.assert_allclose(out["result"][1], want[1], rtol=0, atol=HISTORY_RTOL * np.abs(want[1]).max())


def test_a_data_of_another_model_or_another_object_is_refused():
    model, other = _model("five_bar"), _model("four_bar_point")
    x, u = model.reference_coordinates(), np.zeros(model.nv)
    for bad, match in (
        (other.create_data(), "belongs to another model"),
        ("data", "must be a ClosedChainData"),
    ):
        for call in (
            lambda d: model.dynamics(x, u, data=d),
            lambda d: model.dynamics(np.asarray(x, dtype=np.float32), u, data=d),  # the checked route
            lambda d: model.assemble(x, data=d),
            lambda d: model.frame_position(model.assemble(x), model.model.frames[-1].name, data=d),
            lambda d: model.reset_warm_start(data=d),
        ):
            with pytest.raises(ArgumentTypeError, match=match):
                call(bad)
    copied = copy.copy(model)  # a copy is another model: its data too
    with pytest.raises(ArgumentTypeError, match="belongs to another model"):
        copied.dynamics(x, u, data=model.create_data())


def test_what_changes_the_computation_is_refused_or_returns_a_new_model():
    ref = ReferenceModel()
    x, u, F = np.array([0.0795, 0.1395]), np.array([0.1, -0.2]), np.array([1.0, 2.0])
    before = ref.forward_dynamics(x, u, F)
    with pytest.raises(ImmutableModelError, match="with_q_reference"):
        ref.q_reference = ref.q_reference
    with pytest.raises(ImmutableModelError, match="check_range=False"):
        ref.check_range = False
    with pytest.raises(ArgumentTypeError, match="check_range must be True or False"):
        ref.check_range = "no"  # a bad value is named first
    assert ref.check_range is True
    data = ref.create_data()
    with pytest.raises(ImmutableModelError):
        data.model = ReferenceModel()  # type: ignore[misc]
    chain = _model("five_bar")
    closed = chain.with_closed_reference()
    assert closed is not chain
    np.testing.assert_array_equal(closed.q_reference, chain.q_reference)  # already closed: the same
    moved = chain.with_q_reference(chain.assemble(chain.reference_coordinates() + 0.05))
    assert not np.array_equal(moved.q_reference, chain.q_reference)
    xs = chain.reference_coordinates()
    np.testing.assert_allclose(moved.dynamics(xs, u)[0], chain.dynamics(xs, u)[0], rtol=1e-12)
    np.testing.assert_array_equal(ref.forward_dynamics(x, u, F), before)


@pytest.mark.parametrize("name", ["ppm", "five_bar", "floating_leg"])
def test_a_model_pickles_and_copies_after_use_and_computes_the_same_bits(name):
    """Before this change a used model did not pickle (its compiled core did not); now the caches
    stay behind and are rebuilt, so a copy or an unpickled model gives the same bits."""
    model = _model(name)
    states = _path(model, SEED + 80, n=10)
    want = _sequence(model, states, model.create_data())
    for other in (pickle.loads(pickle.dumps(model)), copy.copy(model), copy.deepcopy(model)):
        assert other is not model
        _assert_bits(_sequence(other, states, other.create_data()), want, f"{name} copy")
        _assert_bits(_sequence(other, states), want, f"{name} copy, default data")


def test_a_copied_or_unpickled_data_is_a_fresh_one():
    model = _model("five_bar")
    states = _path(model, SEED + 90, n=10)
    data = model.create_data(warm_start=False)
    _sequence(model, states, data)
    fresh = copy.copy(data)
    assert fresh is not data and fresh.model is model and fresh.warm_start is False
    _assert_bits(_sequence(model, states, fresh), _sequence(model, states, data), "copied data")
    restored = pickle.loads(pickle.dumps(data))
    assert isinstance(restored, ClosedChainData) and restored.warm_start is False
    _assert_bits(
        _sequence(restored.model, states, restored), _sequence(model, states, data), "unpickled data"
    )
