"""The run loop of :meth:`Simulation.run`: stop rules, a step cap, progress, checkpoints, Ctrl-C.

Progress is reported as the percentage of the way to the nearest stop rule: steps against a
step limit, axial strain against ``max_strain``, and, once the peak has passed
``min_peak_stress``, the post-peak stress drop against ``post_peak_drop``. Every run is capped:
with platens the cap is twice the steps that the platens need to reach ``max_strain`` (or a
10 % axial strain when no ``max_strain`` is set); a run that reaches it stops with
``stop_reason = "step_cap"``.
"""

from __future__ import annotations

import math
import signal
import threading
import time as _time
from pathlib import Path

import numpy as np

from aekit.errors import ParameterError
from dem._kernels import integrate as K
from dem._kernels.record import RPEAK, RSTRAIN, RSTRESS

__all__ = ["run_loop", "stop_rule", "step_cap", "progress_fraction", "kernels_cold",
           "COMPILE_SECONDS"]

#: first-use compile time of the step kernel measured on the project's 2-core machine, loaded
#: (docs/performance.md, "DEM speed that holds everywhere"); shown when the cache is cold
COMPILE_SECONDS = 45

#: axial strain that bounds the step cap of a run without ``max_strain``
CAP_STRAIN = 0.1


def step_cap(sim) -> int | None:
    """Largest number of steps a run of this scene may take (None without platens)."""
    ld = sim.scene.loading
    if not ld.platens:
        return None
    strain = ld.max_strain if ld.max_strain is not None else CAP_STRAIN
    h0 = float(sim.state.walls.wst[K.WH0])
    return int(math.ceil(2.0 * strain * h0 / (2.0 * ld.velocity * sim.dt))) + 1000


def stop_rule(sim, max_steps: int | None) -> tuple[np.ndarray, bool]:
    """The kernel's stop array ``[last step, max strain, post-peak drop, min peak]``.

    Returns it and whether its step limit is the cap (rather than the user's limit).
    """
    ld = sim.scene.loading
    limit = max_steps if max_steps is not None else ld.max_steps
    stop = np.array([
        -1.0 if limit is None else float(sim.step + int(limit)),
        -1.0 if ld.max_strain is None or not ld.platens else float(ld.max_strain),
        -1.0 if ld.post_peak_drop is None or not ld.platens else float(ld.post_peak_drop),
        float(ld.min_peak_stress)])
    if stop[0] < 0 and stop[1] < 0 and stop[2] < 0:
        raise ParameterError("loading", "no stop rule",
                             "give max_steps, max_strain or post_peak_drop")
    cap = step_cap(sim)
    capped = False
    if cap is not None and (stop[0] < 0 or stop[0] > cap):
        stop[0] = float(cap)
        capped = True
    return stop, capped


def progress_fraction(sim, stop: np.ndarray, s0: int) -> float:
    """How far the run is towards its nearest stop rule, 0..1."""
    rs = sim.state.clock.rs
    f = 0.0
    if stop[0] >= 0 and stop[0] > s0:
        f = max(f, (sim.step - s0) / (stop[0] - s0))
    if stop[1] > 0:
        f = max(f, rs[RSTRAIN] / stop[1])
    if stop[2] > 0 and rs[RPEAK] >= stop[3] and rs[RPEAK] > 0:
        f = max(f, (1.0 - rs[RSTRESS] / rs[RPEAK]) / stop[2])
    return float(min(max(f, 0.0), 1.0))


def _reason(sim, stop: np.ndarray, capped: bool) -> str:
    if stop[0] >= 0 and sim.step >= stop[0]:
        return "step_cap" if capped else "max_steps"
    if stop[1] >= 0 and sim.state.clock.rs[RSTRAIN] >= stop[1]:
        return "max_strain"
    return "post_peak_drop"


def kernels_cold() -> bool:
    """Whether the first kernel call of this process will compile the step kernel.

    False once it is compiled or loaded in this process, or when numba's on-disk cache holds an
    entry for the current source (numba drops the entries of a changed source file).
    """
    if K.thread_main.signatures:
        return False
    try:
        return len(K.thread_main._cache._cache_file._load_index()) == 0
    except AttributeError:  # numba internals moved: no compiled kernel yet, so assume cold
        return True


class _Bar:
    """tqdm bar in percent of the stop rule; says when numba compiles the kernel."""

    def __init__(self, on: bool):
        self.bar = None
        if on:
            from tqdm.auto import tqdm
            desc = (f"compiling the DEM kernels (first use, about {COMPILE_SECONDS} s)"
                    if kernels_cold() else "dem")
            self.bar = tqdm(total=100.0, unit="%", dynamic_ncols=True, desc=desc,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}"
                                       "{postfix}]")
            self.bar.refresh()

    def update(self, sim, frac: float) -> None:
        if self.bar is None:
            return
        b = self.bar
        if b.desc != "dem":
            b.set_description_str("dem", refresh=False)
        b.n = round(100.0 * frac, 2)
        b.set_postfix(step=sim.step, strain=f"{100 * sim.state.clock.rs[RSTRAIN]:.3f}%",
                      stress=f"{sim.state.clock.rs[RSTRESS] / 1e6:.1f}MPa",
                      cracks=sim.n_cracks, refresh=False)
        b.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _todo(sim, chunk: int) -> int:
    todo = chunk
    for r in sim.recorders:
        if r.every:
            todo = min(todo, r.every - sim.step % r.every)
    return todo


def run_loop(sim, *, max_steps: int | None, progress: bool, checkpoint: str | Path | None,
             every_s: float | None, every_steps: int | None, chunk: int,
             on_checkpoint=None):
    """Body of :meth:`Simulation.run` (see there); ``on_checkpoint(path)`` after each save."""
    stop, capped = stop_rule(sim, max_steps)
    if every_steps is not None and int(every_steps) < 1:
        raise ParameterError("checkpoint_every_steps", every_steps, "must be >= 1")
    if every_s is not None and not (every_s > 0):
        raise ParameterError("checkpoint_every", every_s, "must be > 0 seconds")
    interrupted = {"flag": False}
    old_handler = None
    if threading.current_thread() is threading.main_thread():
        def _handler(signum, frame):
            interrupted["flag"] = True
        old_handler = signal.signal(signal.SIGINT, _handler)

    def _save():
        sim.save(checkpoint)
        if on_checkpoint is not None:
            on_checkpoint(Path(checkpoint))

    bar = _Bar(progress)
    for r in sim.recorders:
        r.begin_run(sim)
    s0 = sim.step
    t0 = _time.perf_counter()
    t_ck, s_ck = t0, sim.step
    try:
        while True:
            code = sim._chunk(_todo(sim, chunk), stop)
            for r in sim.recorders:
                if r.every and sim.step % r.every == 0:
                    r.sample(sim)
            bar.update(sim, 1.0 if code == K.RET_STOP else progress_fraction(sim, stop, s0))
            if code == K.RET_STOP or interrupted["flag"]:
                break
            now = _time.perf_counter()
            if checkpoint is not None and (
                    (every_s is not None and now - t_ck > every_s)
                    or (every_steps is not None and sim.step - s_ck >= every_steps)):
                sim.wall_seconds += now - t0
                t0 = now
                _save()
                t_ck, s_ck = _time.perf_counter(), sim.step
    finally:
        sim.wall_seconds += _time.perf_counter() - t0
        bar.close()
        if old_handler is not None:
            signal.signal(signal.SIGINT, old_handler)
    if interrupted["flag"]:
        path = Path(checkpoint) if checkpoint is not None else Path("dem-checkpoint.npz")
        if checkpoint is not None:
            _save()
        else:
            sim.save(path)
        raise KeyboardInterrupt(f"DEM run interrupted at step {sim.step}; "
                                f"checkpoint written to {path}")
    sim.stop_reason = _reason(sim, stop, capped)
    if checkpoint is not None:
        _save()
    return sim.result()
