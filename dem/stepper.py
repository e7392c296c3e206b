"""The simulation object: a scene's state, its recorders and the step loop.

Data flow: :class:`~dem.scene.Scene` -> specimen (:func:`dem.packing.generate_specimen`) ->
state (:func:`dem.state.build_state`) -> this stepper (kernel calls of
:func:`dem._kernels.integrate.run_chunk`, neighbour-list rebuilds, threads, Ctrl-C) ->
recorders (:mod:`dem.recorders`) -> :class:`~dem.result.RunResult` / run folder
(:mod:`dem.runfolder`). Checkpoints: :mod:`dem.checkpoint`.

Examples
--------
Two discs approach, collide and separate (undamped: the speed comes back):

>>> import numpy as np
>>> from dem.packing import ParticleSet
>>> from dem.scene import Scene, Material, Loading, TimeStep
>>> p = ParticleSet([0.0, 0.000561], [0.0, 0.0], [2.8e-4, 2.8e-4], np.zeros((0, 2)))
>>> sc = Scene(material=Material(damping=0.0), loading=Loading(platens=False),
...            timestep=TimeStep(dt=2e-9))
>>> sim = Simulation(sc, particles=p)
>>> sim.velocities[:, 0] = [1.0, -1.0]
>>> sim.advance(1000)
>>> np.round(sim.velocities[:, 0], 4)
array([-1.,  1.])
"""

from __future__ import annotations

import math
import os
import time as _time
from pathlib import Path

import numpy as np

from aekit._numba import max_threads
from aekit.errors import ParameterError, SimulationError
from dem import recorders as _recorders
from dem import state as _state
from dem._kernels import integrate as K
from dem._kernels.record import INCRACK, IBADP, IBADSTEP, ISTEP
from dem.packing import ParticleSet, generate_specimen
from dem.result import RunResult
from dem.scene import Scene

__all__ = ["Simulation", "AutoThreads"]

# old attribute names of the state arrays (tests and scripts read sim.ps, sim.pf, ...)
_GROUP_OF = {"ps": "particles", "pc": "particles", "xref": "particles",
             **{f: "contacts" for f in ("keys", "pi", "pj", "kind", "jset", "bonded", "cs",
                                        "broke", "cptr", "cidx", "pk", "gslot",
                                        "gbuf")},
             **{f: "walls" for f in ("wst", "wflag", "wlist", "wf")},
             **{f: "blocks" for f in ("pblk", "bbrk", "qblk", "qmax", "qbad")},
             "mat": "laws", "jp": "laws", "rs": "clock", "ris": "clock"}


class AutoThreads:
    """The ``threads="auto"`` rule: run each kernel call on whichever of 1 and ``nmax`` threads
    was faster per step when last timed.

    * Start: one thread if the machine is busy (1-minute load average ``>= cores - 0.5``),
      else ``nmax``; the other count is timed on the next call.
    * Every call's wall time per step updates the figure of the count it ran on (calls of fewer
      than ``min_steps`` steps, cut short by a rebuild, are not timed).
    * The slower count is timed again (a probe, one call) once the run has spent ``probe_gap``
      times that probe's last duration, and at least ``min_gap_s`` seconds, on the faster one;
      so a load that comes or goes is followed within seconds while a probe on a busy machine
      costs at most a few per cent of the run.
    * Kernel calls are capped at ``call_steps`` steps (a probe at ``probe_steps``) so the choice
      can follow the load; where a call ends changes no result.

    Results are bit-identical for every thread count (tests/test_dem_run.py), so switching
    during a run changes nothing but the speed. Measured in docs/performance.md ("DEM speed
    that holds everywhere").

    Examples
    --------
    >>> a = AutoThreads(2, busy=False, clock=iter([0.0, 1.0, 99.0]).__next__)
    >>> a.choose()                       # idle machine: all threads first
    2
    >>> a.record(2, 2.0, 500); a.choose()     # then the other count is timed once
    1
    >>> a.record(1, 1.0, 500); a.choose(), a.choose()   # one thread was faster: keep it
    (1, 1)
    >>> a.choose()                      # much later: probe two threads again
    2
    """

    min_steps = 50
    probe_gap = 20.0
    min_gap_s = 2.0
    call_steps = 200
    probe_steps = 100

    def __init__(self, nmax: int, busy: bool | None = None, clock=_time.perf_counter):
        self.cands = (1,) if nmax <= 1 else (1, int(nmax))
        if busy is None:
            cores = os.cpu_count() or 1
            busy = os.getloadavg()[0] >= cores - 0.5 if hasattr(os, "getloadavg") else False
        self.cost: dict[int, float] = {}
        self.probe_s: dict[int, float] = {}
        self.first = 1 if busy else self.cands[-1]
        self.clock = clock
        self.t_probe: float | None = None
        self._probing: int | None = None

    @property
    def probing(self) -> bool:
        """Whether the count last chosen is a probe of the slower one."""
        return self._probing is not None

    def steps_cap(self) -> int:
        """Most steps for the call whose count :meth:`choose` just gave."""
        return self.probe_steps if self.probing else self.call_steps

    def choose(self) -> int:
        """Thread count for the next kernel call."""
        if len(self.cands) == 1:
            return 1
        if not self.cost:
            return self.first
        missing = [c for c in self.cands if c not in self.cost]
        if missing:
            self._probing = missing[0]
            return missing[0]
        best = min(self.cands, key=lambda c: self.cost[c])
        other = self.cands[0] if best != self.cands[0] else self.cands[1]
        now = self.clock()
        if self.t_probe is None:
            self.t_probe = now
        gap = max(self.min_gap_s, self.probe_gap * self.probe_s.get(other, 0.0))
        if now - self.t_probe > gap:
            self._probing = other
            self.t_probe = now
            return other
        self._probing = None
        return best

    def record(self, threads: int, seconds: float, steps: int) -> None:
        """Time of a kernel call of ``steps`` steps on ``threads`` threads."""
        if steps < self.min_steps or threads not in self.cands:
            return
        self.cost[threads] = seconds / steps
        if self._probing == threads:
            self.probe_s[threads] = seconds
            self._probing = None


class Simulation:
    """A 2D bonded-particle DEM run of a :class:`~dem.scene.Scene`.

    Parameters
    ----------
    scene : Scene
        What to simulate.
    particles : ParticleSet, optional
        Explicit discs and bonds (default: :func:`dem.packing.generate_specimen`).
    skin : float, optional
        Verlet skin (m); default ``0.1 * r_min``.
    threads : int, "auto" or None
        Threads for this run (capped at the core count). ``"auto"`` (or None, the default) picks
        the faster of one thread and all threads by timing the run's own kernel calls
        (:class:`AutoThreads`), so that a busy machine falls back to one thread; results do
        not depend on the choice
        (every thread count gives bit-identical results).

    Attributes
    ----------
    state : dem.state.State
        The mechanical state (named array groups).
    recorders : list of dem.recorders.Recorder
        What this run records (only what the scene asked for).
    """

    #: scenes with fewer particles than this run the kernel on one numba thread (below it a
    #: step has too few work blocks to share; docs/performance.md, "One parallel region")
    parallel_min_particles = 1000
    #: specimens with at least this many particles are kept in :func:`dem.state.spatial_order`
    #: (smaller ones fit in cache in any order and keep the user's numbering in the state)
    sort_min_particles = 2000

    def __init__(self, scene: Scene, particles: ParticleSet | None = None,
                 skin: float | None = None, threads: int | None = None, _restore: bool = False):
        scene.validate()
        self.scene = scene
        if threads == "auto":
            threads = None
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)
                                    or threads < 1):
            raise ParameterError("threads", threads, 'must be a positive integer or "auto"')
        self.threads = threads
        self.auto_threads = AutoThreads(max_threads()) if threads is None else None
        self.stop_reason = ""
        self.wall_seconds = 0.0
        self.run_id: str | None = None  # set by a run folder (dem.manifest)
        self.recorders = _recorders.attach(scene)
        self._by_name = {r.name: r for r in self.recorders}
        self._by_slot = {r.slot: r for r in self.recorders if r.slot}
        if _restore:
            return
        if particles is None:
            particles = generate_specimen(scene.specimen)
        self.particles_info = dict(particles.info)
        self.state = _state.build_state(scene, particles, skin,
                                        reorder=particles.n >= self.sort_min_particles)
        self.dt_crit = _state.critical_timestep(self.state, scene)
        ts = scene.timestep
        if ts.dt is None:
            self.dt = ts.safety * self.dt_crit
        else:
            self.dt = float(ts.dt)
            if ts.check and self.dt > self.dt_crit:
                raise ParameterError("timestep.dt", self.dt,
                                     f"above the stability limit {self.dt_crit:.4g} s estimated "
                                     "from the stiffest particle (use safety <= 1, a smaller dt "
                                     "or check=False at your own risk)")
        for r in self.recorders:
            r.start(self)

    # ------------------------------------------------------------------ state views
    def __getattr__(self, name: str):
        # only reached when normal lookup fails: the state arrays under their old names
        group = _GROUP_OF.get(name)
        if group is not None and "state" in self.__dict__:
            return getattr(getattr(self.__dict__["state"], group), name)
        recs = self.__dict__.get("_by_name", {})
        if name in ("sptr", "spart", "sw", "sdir") and "sensors" in recs:
            return getattr(recs["sensors"], name)
        if name.startswith(("ev_", "en_")) and "mtm" in recs:
            return getattr(recs["mtm"], name)
        raise AttributeError(f"'Simulation' object has no attribute '{name}'")

    def recorder(self, name: str):
        """The attached recorder ``name`` (KeyError if the scene did not ask for it)."""
        return self._by_name[name]

    @property
    def skin(self) -> float:
        """Verlet skin (m)."""
        return self.state.skin

    @property
    def n_bonds0(self) -> int:
        """Intact bonds at the start of the run."""
        return self.state.n_bonds0

    @property
    def crack_rows(self) -> np.ndarray:
        """The crack record (one row per bond of the specimen, the first ``n_cracks`` used)."""
        return self._by_name["cracks"].cracks

    cracks = crack_rows

    @property
    def mtm_on(self) -> bool:
        """Whether MTM events are recorded."""
        return "mtm" in self._by_name

    @property
    def vs(self) -> float | None:
        """Shear-wave speed (m/s) used for the MTM event durations (None without MTM)."""
        return self._by_name["mtm"].vs if self.mtm_on else None

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.state.n

    @property
    def order(self) -> np.ndarray:
        """The input (user's) index of each of the run's particles, (n,) int64.

        The state (and the views :attr:`positions`, :attr:`velocities`, :attr:`spins`) holds
        the particles in the run's order; ``order[p]`` is the input index of particle ``p``
        (the identity unless the specimen was reordered, see :attr:`sort_min_particles`).
        :meth:`result`, the run folder and :meth:`contact_forces` report particles in the
        input order.
        """
        return self.state.particles.order

    def _reordered(self) -> bool:
        o = self.state.particles.order
        return bool(o.size) and not bool((o == np.arange(o.size)).all())

    def to_input_order(self, a: np.ndarray, axis: int = 0) -> np.ndarray:
        """A per-particle array of the run (particles along ``axis``) in the input order."""
        a = np.asarray(a)
        out = np.empty_like(a)
        idx = [slice(None)] * a.ndim
        idx[axis] = self.state.particles.order
        out[tuple(idx)] = a
        return out

    def _result_to_input_order(self, fields: dict) -> None:
        o = self.state.particles.order
        cr = fields.get("cracks")
        if cr is not None and len(cr):
            cr["i"] = o[cr["i"].to_numpy()]
            cr["j"] = o[cr["j"].to_numpy()]
        st = fields.get("sensors")
        if st is not None:
            for tr in st:
                parts = tr.stats.get("particles") if hasattr(tr.stats, "get") else None
                if parts is not None:
                    tr.stats["particles"] = [int(o[v]) for v in parts]
        sn = fields.get("snapshots")
        if sn is not None and "state" in sn:
            sn["state"] = self.to_input_order(np.asarray(sn["state"]), axis=1)

    @property
    def pf(self) -> np.ndarray:
        """The last step's pair forces (m, 4), a copy (:func:`dem.state.pair_forces`): force on
        j (x, y), moment on i, moment on j, for the pairs ``state.contacts.pi/pj``."""
        return _state.pair_forces(self.state.contacts)

    @property
    def positions(self) -> np.ndarray:
        """Centres (n, 2), a view (m), in the run's order (:attr:`order`)."""
        return self.state.particles.ps[:, 0:2]

    @property
    def velocities(self) -> np.ndarray:
        """Velocities (n, 2) at the half step, a view (m/s)."""
        return self.state.particles.ps[:, 2:4]

    @property
    def spins(self) -> np.ndarray:
        """Angular velocities (n,), a view (rad/s)."""
        return self.state.particles.ps[:, 4]

    @property
    def step(self) -> int:
        """Number of steps done."""
        return int(self.state.clock.ris[ISTEP])

    @property
    def n_cracks(self) -> int:
        """Bond breaks so far."""
        return int(self.state.clock.ris[INCRACK])

    @property
    def n_intact_bonds(self) -> int:
        """Intact parallel bonds and bonded joints."""
        return int((self.state.contacts.bonded != 0).sum())

    def solid_fraction(self) -> float:
        """Disc area over specimen area."""
        sp = self.scene.specimen
        return float(math.pi * (self.state.particles.pc[:, 0] ** 2).sum()
                     / (sp.width * sp.height))

    def critical_timestep(self) -> float:
        """Stability estimate (s), no safety factor (:func:`dem.state.critical_timestep`)."""
        return _state.critical_timestep(self.state, self.scene)

    def contact_forces(self) -> np.ndarray:
        """Net contact force (x, y) and moment on every particle from the last step (n, 3),
        rows in the input order (:attr:`order`)."""
        from dem.measure import contact_forces
        return self.to_input_order(contact_forces(self.state))

    def energy(self) -> dict[str, float]:
        """Kinetic and elastic energy (J per metre of thickness) at the last force evaluation.

        See :func:`dem.measure.energy`. Call after at least one step of an undamped run.
        """
        from dem.measure import energy
        return energy(self.state, self.scene, self.dt)

    # ------------------------------------------------------------------ stepping
    def _threads_now(self) -> int:
        if self.n < self.parallel_min_particles:
            return 1  # small scenes: too few work blocks per step to share
        if self.auto_threads is not None:
            return self.auto_threads.choose()
        return min(int(self.threads), max_threads())

    def _kernel(self, nsteps: int, stop: np.ndarray, bufs: dict,
                use: int | None = None) -> tuple[int, int]:
        if use is None:
            use = self._threads_now()
        st = self.state
        t0 = _time.perf_counter()
        out = K.run_chunk(nsteps, self.dt, st.skin, stop, st.particles, st.contacts, st.walls,
                          st.blocks, st.laws, st.clock, bufs["history"], bufs["cracks"],
                          bufs["sensors"], bufs["mtm"], use)
        if self.auto_threads is not None and self.n >= self.parallel_min_particles:
            self.auto_threads.record(use, _time.perf_counter() - t0, out[1])
        return out

    def _blowup(self) -> SimulationError:
        ris, ps = self.state.clock.ris, self.state.particles.ps
        p, s = int(ris[IBADP]), int(ris[IBADSTEP])
        v = float(np.hypot(ps[p, 2], ps[p, 3]))
        return SimulationError(
            f"numerical blow-up at step {s}: particle {p} at ({ps[p, 0]:.4g}, "
            f"{ps[p, 1]:.4g}) m has |v| = {v:.4g} m/s, spin {ps[p, 4]:.4g} rad/s "
            f"(non-finite, or moving more than a quarter radius in one step); time step "
            f"{self.dt:.4g} s vs stability estimate {self.dt_crit:.4g} s")

    def _rebuild(self) -> None:
        old_keys = _state.rebuild(self.state)
        for r in self.recorders:
            r.rebuilt(self, old_keys)

    def _chunk(self, nsteps: int, stop: np.ndarray) -> int:
        """Run up to nsteps steps, handling rebuilds and cracks; return the kernel code."""
        done = 0
        code = K.RET_CHUNK
        kernel_recs = [r for r in self.recorders if r.slot]
        while done < nsteps:
            todo = nsteps - done
            use = self._threads_now()
            if self.auto_threads is not None and self.n >= self.parallel_min_particles:
                todo = min(todo, self.auto_threads.steps_cap())
            bufs = {"sensors": None, "mtm": None}
            for r in kernel_recs:
                bufs[r.slot] = r.buffer(self, todo)
            if bufs["sensors"] is None:
                bufs["sensors"] = _recorders.sensors.idle_buffer()
            if bufs["mtm"] is None:
                bufs["mtm"] = _recorders.events.idle_buffer()
            n_before = self.n_cracks
            code, did = self._kernel(todo, stop, bufs, use)
            done += did
            for r in kernel_recs:
                r.collect(self, bufs[r.slot])
            if code == K.RET_BLOWUP:
                raise self._blowup()
            if self.n_cracks > n_before:
                for r in self.recorders:
                    r.new_cracks(self, n_before, self.n_cracks)
            for r in self.recorders:
                r.after_kernel(self)
            if code == K.RET_REBUILD:
                self._rebuild()
            elif code == K.RET_STOP:
                return code
        return code

    def advance(self, nsteps: int) -> None:
        """Run ``nsteps`` steps, ignoring the scene's stop rules (for tests and scripts)."""
        stop = np.array([-1.0, -1.0, -1.0, 0.0])
        self._chunk(int(nsteps), stop)

    # ------------------------------------------------------------------ run
    def run(self, max_steps: int | None = None, progress: bool = True,
            checkpoint: str | Path | None = None, checkpoint_every: float | None = 300.0,
            chunk: int = 500, *, checkpoint_every_steps: int | None = None) -> RunResult:
        """Run until a stop rule of the scene fires (or ``max_steps`` more steps).

        Parameters
        ----------
        max_steps : int, optional
            Stop after this many further steps (overrides ``scene.loading.max_steps``).
        progress : bool
            tqdm progress bar: percent of the way to the stop rule, with strain, stress and
            crack count.
        checkpoint : path, optional
            Checkpoint file, written every ``checkpoint_every`` seconds and/or every
            ``checkpoint_every_steps`` steps (whichever comes first), at the end, and when the
            run is interrupted (Ctrl-C: the checkpoint is written, then KeyboardInterrupt is
            raised again).
        checkpoint_every : float or None
            Wall-clock cadence in s (None: none).
        chunk : int
            Steps per kernel call between progress updates.
        checkpoint_every_steps : int, optional
            Step cadence.

        Returns
        -------
        RunResult
        """
        from dem.runloop import run_loop
        return run_loop(self, max_steps=max_steps, progress=progress, checkpoint=checkpoint,
                        every_s=checkpoint_every, every_steps=checkpoint_every_steps,
                        chunk=chunk)

    def result(self) -> RunResult:
        """Collect the records so far into a :class:`RunResult` (open MTM events are closed)."""
        fields = {"sensors": None, "sensor_strain": None, "events": None, "snapshots": None}
        records = {}
        for r in self.recorders:
            for k, v in r.result(self).items():
                if k in fields or k in ("history", "cracks"):
                    fields[k] = v
                else:
                    records[k] = v
        if self._reordered():
            self._result_to_input_order(fields)
        info = {"n_particles": self.n, "n_bonds": self.n_bonds0, "dt": self.dt,
                "dt_crit": self.dt_crit, "skin": self.skin, "particles": self.particles_info,
                "vs": self.vs}
        return RunResult(fields["history"], fields["cracks"], fields["sensors"],
                         fields["sensor_strain"], fields["events"], self.dt, self.step,
                         self.stop_reason, self.wall_seconds, info, fields["snapshots"], records)

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path) -> Path:
        """Write a checkpoint (:func:`dem.checkpoint.save`; no pickle). Returns the path.

        Resuming with :meth:`load` continues bit-identically.
        """
        from dem.checkpoint import save
        return save(self, path)

    @classmethod
    def load(cls, path: str | Path, threads: int | str | None = None) -> Simulation:
        """Resume from a checkpoint written by :meth:`save` (:func:`dem.checkpoint.load`).

        Raises
        ------
        FormatError
            If the file is not a readable checkpoint of this version.
        """
        from dem.checkpoint import load
        return load(path, threads=threads, cls=cls)
