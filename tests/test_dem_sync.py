"""The step kernel's one parallel region: atomics, the block hand-out, waits, late threads.

The kernel's threads run many steps in one call and hand out work blocks with atomic counters (dem/_kernels/sync.py, ``_claim`` in dem/_kernels/integrate.py). The checks
here are against plain counting: every block of every step is handed out exactly once, however
many threads there are and even when the threading layer runs the region's iterations one
after another (a thread that arrives late must find its work done and not wait for ever).
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from aekit._numba import njit, pnjit, prange, set_threads
from dem._kernels import integrate as K
from dem._kernels.sync import atomic_add, atomic_cas, atomic_load, atomic_store, wait_at_least


@njit
def _serial_atomics(a):
    out = np.empty(6, np.int64)
    out[0] = atomic_add(a, 0, 5)        # old value
    out[1] = atomic_load(a, 0)
    out[2] = atomic_cas(a, 0, 4, 9)     # wrong expectation: no change
    out[3] = atomic_cas(a, 0, 12, 9)    # right one
    atomic_store(a, 1, -3)
    out[4] = atomic_load(a, 1)
    out[5] = a[0]
    return out


def test_atomics_against_plain_semantics():
    a = np.array([7, 0], np.int64)
    assert list(_serial_atomics(a)) == [7, 12, 0, 1, -3, 9]
    assert list(a) == [9, -3]


@pnjit
def _hand_out(nthr, nsteps, nb, sync, owner):
    """What the step kernel's threads do, with the work replaced by counting: every thread
    claims blocks of each step (front or back), counts each claim in owner[step, block],
    waits for the step's blocks to be done, and one thread closes the step."""
    for t in prange(nthr):
        back = (t % 2) == 1
        s = 0
        while s < nsteps:
            while True:
                b = K._claim(sync, K._SA, s, nb, back)
                if b < 0:
                    break
                atomic_add(owner[s], b, 1)
                atomic_add(sync, K._DA, 1)
            wait_at_least(sync, K._DA, (s + 1) * nb, 10)
            if atomic_cas(sync, K._SC, s, s + 1):
                atomic_store(sync, K._DC, s + 1)
            else:
                wait_at_least(sync, K._DC, s + 1, 10)
            s += 1


@pytest.mark.parametrize("nthr", [1, 2, 3, 8])
@pytest.mark.parametrize("nb", [1, 2, 7, 64])
def test_every_block_of_every_step_is_handed_out_once(nthr, nb):
    """Also with more of the region's iterations than numba threads (3, 8 on a 2-core machine):
    the surplus ones run after the others and must find the work done."""
    nsteps = 300
    owner = np.zeros((nsteps, nb), np.int64)
    sync = K.new_sync()
    old = numba.get_num_threads()
    set_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    try:
        _hand_out(nthr, nsteps, nb, sync, owner)
    finally:
        set_threads(old)
    assert (owner == 1).all()
    assert sync[K._DA] == nsteps * nb and sync[K._DC] == nsteps


def test_claim_word_rejects_a_late_thread():
    """A word tagged with a later step means the caller's step is over: no block for it; a word
    tagged with an earlier step starts the caller's step from block 0."""
    sync = K.new_sync()
    assert K._claim(sync, K._SA, 0, 5, False) == 0
    assert K._claim(sync, K._SA, 0, 5, True) == 4
    assert K._claim(sync, K._SA, 3, 5, False) == 0    # step 3 starts afresh
    assert K._claim(sync, K._SA, 2, 5, False) == -1   # a thread still at step 2 is late
    for want in (1, 2, 3, 4):
        assert K._claim(sync, K._SA, 3, 5, False) == want
    assert K._claim(sync, K._SA, 3, 5, True) == -1    # all five taken


def test_late_threads_catch_up_and_the_run_is_bit_identical():
    """Each kernel call's thread_main run for threads 0-4 one after another on one thread (as
    if the helpers all started after thread 0 had finished): the late ones must find the work
    done and return, and the run equals the one-thread run bit for bit."""
    from dem.engine import Simulation
    from dem.presets import longmaxi_shale

    sc = longmaxi_shale(n_particles=1200, sensors=True, mtm=True)
    sc.material.pb_ten = 8e6
    sc.material.pb_coh = 8e6
    sc.joints[0].ten = 3e6
    runs = []
    for late in (0, 4):
        sim = Simulation(sc, threads=1)
        real = K.run_chunk

        def serial(*args, _late=late):
            args = args[:14]  # the step's arguments, without the thread count
            if args[0] <= 0:
                return K.RET_CHUNK, 0
            sync = K.new_sync()
            rest = (args[0], args[1], args[2], args[3], sync) + tuple(args[4:])
            for t in range(1 + _late):
                K.thread_main(t, *rest)
            return int(sync[K._CODE]), int(sync[K._NDONE])

        K.run_chunk = serial
        try:
            sim.run(max_steps=4000, progress=False)
        finally:
            K.run_chunk = real
        runs.append(sim)
    a, b = runs
    assert a.n_cracks > 3
    assert np.array_equal(a.state.particles.ps, b.state.particles.ps)
    assert np.array_equal(a.state.contacts.cs, b.state.contacts.cs)
    assert a.n_cracks == b.n_cracks and a.step == b.step
    ra, rb = a.result(), b.result()
    assert ra.cracks.equals(rb.cracks) and ra.events.equals(rb.events)
    for ta, tb in zip(ra.sensors, rb.sensors):
        assert np.array_equal(ta.data, tb.data)


def test_threads_beyond_the_cores_are_capped_and_identical():
    """``threads=8`` on a machine with fewer cores runs on the cores there are, same result."""
    from dem.engine import Simulation
    from dem.presets import longmaxi_shale

    sc = longmaxi_shale(n_particles=1200)
    a = Simulation(sc, threads=1)
    b = Simulation(sc, threads=8)
    a.advance(300)
    b.advance(300)
    assert np.array_equal(a.state.particles.ps, b.state.particles.ps)


def test_a_forked_child_gets_a_new_pool():
    """A child forked after a run has the parent's pool object but not its threads: it must
    make its own (else a 2-thread call would wait for ever on a helper that never runs)."""
    import multiprocessing as mp

    from dem.engine import Simulation
    from dem.presets import longmaxi_shale

    if numba.config.NUMBA_NUM_THREADS < 2 or "fork" not in mp.get_all_start_methods():
        pytest.skip("needs two cores and fork")
    sc = longmaxi_shale(n_particles=1200)
    Simulation(sc, threads=2).advance(20)   # the parent's pool exists now
    assert K._POOL is not None
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_child_run, args=(sc, q))
    p.start()
    p.join(120)
    assert not p.is_alive(), "the forked child hung"
    ref = Simulation(sc, threads=1)
    ref.advance(50)
    ps, helpers_alive = q.get(timeout=5)
    assert np.array_equal(ps, ref.state.particles.ps)
    assert helpers_alive >= 1  # the child's 2-thread run had a live helper thread


def _child_run(sc, q):
    from dem.engine import Simulation
    sim = Simulation(sc, threads=2)
    sim.advance(50)
    alive = sum(t.is_alive() for t in K._POOL._threads)
    q.put((sim.state.particles.ps.copy(), alive))
