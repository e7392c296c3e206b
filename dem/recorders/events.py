"""MTM event recorder: cracks clustered into events with Hazzard-Young moment tensors.

Attached when ``scene.record.mtm`` is set. After every kernel call the new cracks are clustered
(:class:`dem.mtm.CrackClusterer`, the one clustering implementation); an event's source
particles register their contacts (``en_*`` entries, with the force at the start) and the
kernel (:func:`dem._kernels.record.mtm_accumulate`) sums ``M_ij`` every step and keeps the tensor
of maximum ``M0``. Events whose duration has passed are closed into rows of the catalogue
(:func:`dem.mtm.build_catalogue`, ``RunResult.events``, ``mtm_events.parquet``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from dem._kernels import grid
from dem._kernels.state import MtmBuf
from dem.recorders.base import Recorder

__all__ = ["MtmEvents", "idle_buffer"]

_EN = ("en_ev", "en_k", "en_key", "en_side", "en_f0", "en_p")
_EV = ("ev_on", "ev_last", "ev_td", "ev_c", "ev_M", "ev_peak", "ev_Mpeak", "ev_speak",
       "ev_epspeak")


def _entries(cap: int) -> dict[str, np.ndarray]:
    return {"en_ev": np.zeros(cap, np.int32), "en_k": np.zeros(cap, np.int64),
            "en_key": np.zeros(cap, np.int64), "en_side": np.zeros(cap, np.int8),
            "en_f0": np.zeros((cap, 2)), "en_p": np.zeros(cap, np.int64)}


def _events(cap: int) -> dict[str, np.ndarray]:
    return {"ev_on": np.zeros(cap, np.int8), "ev_last": np.zeros(cap, np.int64),
            "ev_td": np.zeros(cap), "ev_c": np.zeros((cap, 2)), "ev_M": np.zeros((cap, 3)),
            "ev_peak": np.full(cap, -1.0), "ev_Mpeak": np.zeros((cap, 3)),
            "ev_speak": np.zeros(cap, np.int64), "ev_epspeak": np.zeros(cap)}


def _buffer(a: dict, on: bool, n_en: int, n_ev: int) -> MtmBuf:
    return MtmBuf(on, a["en_ev"], a["en_k"], a["en_side"], a["en_f0"], n_en, a["ev_on"],
                  a["ev_last"], a["ev_td"], a["ev_c"], a["ev_M"], a["ev_peak"], a["ev_Mpeak"],
                  a["ev_speak"], a["ev_epspeak"], n_ev)


_IDLE = {**_entries(1), **_events(1)}


def idle_buffer() -> MtmBuf:
    """The kernel's MTM buffer of a scene without MTM (switched off)."""
    return _buffer(_IDLE, False, 0, 0)


class MtmEvents(Recorder):
    """Moment-tensor events of ``scene.record`` (rule, V_s)."""

    name = "mtm"
    slot = "mtm"

    def __init__(self, record):
        self.rule = record.mtm_rule
        self.vs_given = record.vs
        self.a: dict[str, np.ndarray] = {**_entries(64), **_events(1)}
        self.n_en = 0
        self.n_ev = 0
        self.vs = None
        self.vs_method = ""
        self.done: list[tuple] = []
        self.closed: set[int] = set()
        self.n_clustered = 0
        self.crack_td = np.zeros(1)

    def __getattr__(self, name):  # the arrays read as attributes (sim.ev_M, ...)
        a = self.__dict__.get("a")
        if a is not None and name in a:
            return a[name]
        raise AttributeError(name)

    # ---------------------------------------------------------------- set-up
    def _clusterer(self, sim):
        from dem import mtm
        dist = (2.0 * float(sim.state.particles.pc[:, 0].mean()) if self.rule == "distance"
                else None)
        self.clusterer = mtm.CrackClusterer(self.rule, dist)
        # each event's source particles, with the step at which each registered its contacts
        self.pstep: dict[int, dict[int, int]] = {}
        self.sums: dict[int, list[float]] = {}
        self.members: dict[int, list[int]] = {}

    def start(self, sim) -> None:
        cap = max(1, sim.crack_rows.shape[0])
        self.a.update(_events(cap))
        self.crack_td = np.zeros(sim.crack_rows.shape[0])
        if self.vs_given is not None:
            self.vs, self.vs_method = float(self.vs_given), "given (scene.record.vs)"
        self._clusterer(sim)

    def _measure_vs(self, sim) -> None:
        """V_s of the specimen as it stands at its first bond break (docs/theory_mtm.md).

        The static probe :func:`dem.properties.specimen_moduli` on the loaded packing at the
        step of the first crack, the first moment an event duration is needed; a scene whose
        packing carries no load from top to bottom (a test chain) falls back to the lattice
        estimate :func:`dem.properties.estimate_vs`.
        """
        from aekit.errors import ParameterError
        from dem.properties import estimate_vs, specimen_moduli
        try:
            mod = specimen_moduli(sim)
            self.vs = float(mod.vs)
            self.vs_method = (f"static probe of the specimen at step {sim.step} (first crack): "
                              f"E {mod.young:.6g} Pa, nu {mod.poisson:.4f}, "
                              f"rho {mod.density:.6g} kg/m^3")
        except ParameterError:
            st = sim.state
            self.vs = estimate_vs(sim.scene, coordination=2.0 * st.n_bonds0 / st.n,
                                  solid_fraction=sim.solid_fraction())
            self.vs_method = "hexagonal-lattice estimate (the probe found no load path)"

    def buffer(self, sim, nsteps: int) -> MtmBuf:
        return _buffer(self.a, True, self.n_en, self.n_ev)

    # ---------------------------------------------------------------- bookkeeping
    def _grow_entries(self, need: int) -> None:
        cap = self.a["en_ev"].shape[0]
        if need <= cap:
            return
        new = max(need, 2 * cap)
        for name in _EN:
            a = self.a[name]
            b = np.zeros((new,) + a.shape[1:], a.dtype)
            b[: self.n_en] = a[: self.n_en]
            self.a[name] = b

    def _register(self, sim, e: int, p: int) -> None:
        con = sim.state.contacts
        a0, a1 = int(con.cptr[p]), int(con.cptr[p + 1])
        self._grow_entries(self.n_en + (a1 - a0))
        a = self.a
        q = self.n_en
        for s in range(a0, a1):
            code = int(con.cidx[s])
            k, side = code >> 1, code & 1
            sgn = -1.0 if side else 1.0  # force exerted BY the source particle
            a["en_ev"][q] = e
            a["en_k"][q] = k
            a["en_key"][q] = con.keys[k]
            a["en_side"][q] = side
            a["en_f0"][q, 0] = sgn * con.gbuf[con.gslot[k, 1], 0]  # j's slot: the force on j
            a["en_f0"][q, 1] = sgn * con.gbuf[con.gslot[k, 1], 1]
            a["en_p"][q] = p
            q += 1
        self.n_en = q

    def _merge(self, e: int, o: int, register: bool) -> None:
        # a particle that is a source of both events (possible under the distance rule) keeps
        # one registration, the earlier one (its force closest to the state before either
        # event); the other's entries stay with the closed event o, which the kernel skips
        pe, po = self.pstep[e], self.pstep.pop(o)
        both = pe.keys() & po.keys()
        drop_e = [p for p in both if po[p] < pe[p]]
        for p, s in po.items():
            if p not in pe or s < pe[p]:
                pe[p] = s
        if register:
            a = self.a
            n = self.n_en
            ev, ep = a["en_ev"][:n], a["en_p"][:n]
            moved = (ev == o) & ~np.isin(ep, np.fromiter(set(both) - set(drop_e), np.int64))
            dead = (ev == e) & np.isin(ep, np.asarray(drop_e, np.int64))
            ev[moved] = e
            ev[dead] = o
        self.members[e].extend(self.members.pop(o))
        so = self.sums.pop(o)
        se = self.sums[e]
        se[0] += so[0]
        se[1] += so[1]
        se[2] += so[2]
        if register:
            a = self.a
            a["ev_on"][o] = 0
            if a["ev_peak"][o] > a["ev_peak"][e]:
                for name in ("ev_peak", "ev_Mpeak", "ev_speak", "ev_epspeak"):
                    a[name][e] = a[name][o]
        self.closed.add(o)

    def _cluster(self, sim, c: int, register: bool) -> None:
        row = sim.crack_rows[c]
        step, i, j = int(row[0]), int(row[6]), int(row[7])
        if register:
            if self.vs is None:
                self._measure_vs(sim)
            pc = sim.state.particles.pc
            self.crack_td[c] = 2.0 * max(pc[i, 0], pc[j, 0]) / (0.5 * self.vs) / sim.dt
        td = float(self.crack_td[c])
        res = self.clusterer.add(step, i, j, row[3], row[4], td)
        e = res.event
        if res.new:
            self.pstep[e] = {}
            self.sums[e] = [0.0, 0.0, 0]
            self.members[e] = []
        for o in res.merged:
            self._merge(e, o, register)
        se = self.sums[e]
        se[0] += row[3]
        se[1] += row[4]
        se[2] += 1
        self.members[e].append(c)
        newp = [p for p in (i, j) if p not in self.pstep[e]]
        for p in newp:
            self.pstep[e][p] = step
        if register:
            a = self.a
            self.n_ev = max(self.n_ev, e + 1)
            a["ev_on"][e] = 1
            a["ev_last"][e] = step
            a["ev_td"][e] = td
            a["ev_c"][e, 0] = se[0] / se[2]
            a["ev_c"][e, 1] = se[1] / se[2]
            if res.new:
                a["ev_peak"][e] = -1.0
                a["ev_speak"][e] = step
            for p in newp:
                self._register(sim, e, p)
        self.n_clustered = c + 1

    def new_cracks(self, sim, first: int, last: int) -> None:
        for c in range(first, last):
            self._cluster(sim, c, register=True)

    def after_kernel(self, sim) -> None:
        for ce in self.clusterer.expire(sim.step):
            self._finalize(sim, ce)
        if self.n_en > 256:
            a = self.a
            keep = a["ev_on"][a["en_ev"][: self.n_en]] != 0
            if keep.sum() < 0.5 * self.n_en:
                q = int(keep.sum())
                for name in _EN:
                    a[name][:q] = a[name][: self.n_en][keep]
                self.n_en = q

    def rebuilt(self, sim, old_keys: np.ndarray) -> None:
        if self.n_en:
            self.a["en_k"][: self.n_en] = grid.remap_keys(sim.state.contacts.keys,
                                                          self.a["en_key"][: self.n_en])

    def _row(self, sim, e: int, cr: np.ndarray) -> tuple:
        a, rows = self.a, sim.crack_rows
        if a["ev_peak"][e] >= 0:
            st, eps, M = int(a["ev_speak"][e]), float(a["ev_epspeak"][e]), a["ev_Mpeak"][e].copy()
        else:
            st, eps, M = int(rows[cr[0], 0]), float(rows[cr[0], 2]), np.zeros(3)
        return (st * sim.dt, st, eps, float(rows[cr, 3].mean()), float(rows[cr, 4].mean()),
                M[0], M[1], M[2], int(cr.size), e)

    def _finalize(self, sim, ce) -> None:
        e = int(ce.event)
        self.pstep.pop(e, None)
        self.sums.pop(e, None)
        self.members.pop(e, None)
        self.a["ev_on"][e] = 0
        if e in self.closed:
            return
        self.closed.add(e)
        self.done.append(self._row(sim, e, np.asarray(ce.cracks, dtype=np.int64)))

    # ---------------------------------------------------------------- result
    def catalogue(self, sim, rows: list[tuple]) -> pd.DataFrame:
        from dem import mtm
        rows = sorted(rows, key=lambda r: (r[1], r[9]))
        a = np.array([r[:9] for r in rows], dtype=np.float64).reshape(-1, 9)
        tens = np.zeros((a.shape[0], 2, 2))
        tens[:, 0, 0], tens[:, 0, 1], tens[:, 1, 0], tens[:, 1, 1] = (a[:, 5], a[:, 6], a[:, 6],
                                                                      a[:, 7])
        settings = {"rule": self.rule, "v_s": self.vs, "v_s_method": self.vs_method,
                    "dt": sim.dt,
                    "thickness": sim.scene.specimen.thickness,
                    "moment_tensor": "Hazzard-Young: sum over contacts of the source particles "
                                     "of (F - F_start) x (contact - event centre), symmetrised"}
        return mtm.build_catalogue(a[:, 0], a[:, 1].astype(np.int64), a[:, 2], a[:, 3], a[:, 4],
                                   tens, a[:, 8].astype(np.int64), settings=settings)

    def result(self, sim) -> dict:
        # close what has expired; events still open are reported as they stand (on a copy of
        # the list, so that the run can continue)
        for ce in self.clusterer.expire(sim.step):
            self._finalize(sim, ce)
        extra = []
        for e, members in sorted(self.members.items()):
            if e in self.closed or not members:
                continue
            extra.append(self._row(sim, e, np.asarray(members, dtype=np.int64)))
        return {"events": self.catalogue(sim, list(self.done) + extra)}

    def write(self, result, folder: Path) -> list[str]:
        result.events.write(folder / "mtm_events.parquet")
        return ["mtm_events.parquet"]

    # ---------------------------------------------------------------- checkpoint
    def state(self, sim):
        meta = {"n_ev": self.n_ev, "n_en": self.n_en, "vs": self.vs,
                "vs_method": self.vs_method,
                "events_done": [list(map(float, r)) for r in self.done],
                "closed": sorted(int(v) for v in self.closed), "n_clustered": self.n_clustered}
        return {**self.a, "crack_td": self.crack_td}, meta

    def restore(self, sim, arrays, meta) -> None:
        self.a = {k: np.array(arrays[k]) for k in _EN + _EV if k in arrays}
        if "en_p" not in self.a:  # a checkpoint written before en_p: the source particle
            con = sim.state.contacts  # of each entry from its contact and side
            k = self.a["en_k"]
            side = self.a["en_side"]
            ok = k >= 0
            p = np.zeros(k.shape[0], np.int64)
            p[ok] = np.where(side[ok] == 1, con.pj[k[ok]], con.pi[k[ok]])
            self.a["en_p"] = p
        self.vs_method = meta.get("vs_method", "")
        self.crack_td = np.array(arrays["crack_td"])
        self.n_ev, self.n_en, self.vs = meta["n_ev"], meta["n_en"], meta["vs"]
        self.done = [tuple(r[:1]) + (int(r[1]),) + tuple(r[2:8]) + (int(r[8]), int(r[9]))
                     for r in meta["events_done"]]
        # replay the clustering (without touching the arrays) to rebuild the clusterer
        self._clusterer(sim)
        closed = set(meta["closed"])
        self.closed = set(closed)
        for c in range(meta["n_clustered"]):
            self._cluster(sim, c, register=False)
        self.closed = closed
        for ce in self.clusterer.expire(sim.step):
            self.pstep.pop(int(ce.event), None)
            self.sums.pop(int(ce.event), None)
            self.members.pop(int(ce.event), None)
