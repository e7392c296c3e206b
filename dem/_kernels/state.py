"""The state of a run as a few named groups of arrays, the form the step kernel takes them in.

Typed namedtuples (numba lowers them to plain structs of array pointers, so a field read costs
what a local array read costs, and the kernel signature is one argument per group instead of
one per array). Each group is built and owned on the Python side by :mod:`dem.state` (the
mechanical state) or by one recorder (:mod:`dem.recorders`, the buffers); the kernel reads the
fields it needs into locals once per call. Groups are immutable tuples of mutable arrays: the
kernel writes into the arrays, and Python replaces a group (``_replace``) when it reallocates
arrays (a neighbour-list rebuild, a grown buffer).
"""

from __future__ import annotations

from collections import namedtuple

#: ``ps`` (n, 6): x, y, vx, vy, spin, angle; ``pc`` (n, 5): radius, mass, inertia, 1/mass,
#: 1/inertia; ``xref`` (n, 2): positions at the last neighbour-list build (the skin test);
#: ``order`` (n,) int64: the user's index of each particle (the run keeps its particles in a
#: spatial order, :func:`dem.state.spatial_order`; outputs are mapped back through ``order``)
Particles = namedtuple("Particles", ["ps", "pc", "xref", "order"])

#: one row per candidate pair k = (pi[k], pj[k]), i < j, sorted by ``keys = i * n + j``; ``cs``
#: the spring state (see contacts.py), ``broke`` the
#: failure mode of a bond that broke in this step; ``cptr``/``cidx`` the particle -> pair map
#: (entries ``2 k + side``, :func:`dem._kernels.grid.particle_csr`); ``pk`` (m, NPK) the
#: per-pair constants of the contact laws (contacts.py); ``gbuf`` (n S, 3) each particle's
#: force contributions (x, y, moment) in ``S`` fixed slots, in its ``cidx`` order (unused
#: slots stay 0.0), and ``gslot`` (m, 2) uint32 the slots of pair k's contributions to i
#: and to j: the last step's forces are kept there only (:func:`dem.state.pair_forces`
#: reads them back per pair). ``pk``, ``gslot`` and ``gbuf`` are derived whenever the pair list is built
#: (:func:`dem.state.refresh_topology`).
Contacts = namedtuple("Contacts", ["keys", "pi", "pj", "kind", "jset", "bonded", "cs", "broke",
                                   "cptr", "cidx", "pk", "gslot", "gbuf"])

#: ``wst`` (8,): platen state (WYB... in integrate.py); ``wflag``/``wlist``: particles near a
#: platen; ``wf`` (n, 2): their platen forces (bottom, top)
Walls = namedtuple("Walls", ["wst", "wflag", "wlist", "wf"])

#: the fixed partition of pairs (``pblk``) and particles (``qblk``) into parallel work blocks,
#: with one result slot per block (``bbrk`` breaks, ``qmax`` largest move, ``qbad`` blow-up)
Blocks = namedtuple("Blocks", ["pblk", "bbrk", "qblk", "qmax", "qbad"])

#: contact-law parameters: ``mat`` (NMAT,) linear + parallel bond, ``jp`` (n_sets, NJP) joints
Laws = namedtuple("Laws", ["mat", "jp"])

#: run counters: ``rs`` floats (RTIME...), ``ris`` ints (ISTEP...) in integrate.py
Clock = namedtuple("Clock", ["rs", "ris"])

# ---- recorder buffers (one group per recorder that the kernel writes into) ----
#: stress-strain history rows (NHIST columns), one every ``every`` steps (0: none)
HistoryBuf = namedtuple("HistoryBuf", ["hist", "every"])
#: one row (NCRACK columns) per bond break
CrackBuf = namedtuple("CrackBuf", ["cracks"])
#: PVBM sensors: sensor s averages particles ``spart[sptr[s]:sptr[s+1]]`` with weights ``sw``
#: along ``sdir[s]``; samples into ``sbuf`` (n_sensors, k) and ``sstrain`` every ``every`` steps
SensorBuf = namedtuple("SensorBuf", ["sptr", "spart", "sw", "sdir", "sbuf", "sstrain", "every"])
#: MTM events: ``en_*`` the contact entries of the events' source particles, ``ev_*`` per event
MtmBuf = namedtuple("MtmBuf", ["on", "en_ev", "en_k", "en_side", "en_f0", "n_en", "ev_on",
                               "ev_last", "ev_td", "ev_c", "ev_M", "ev_peak", "ev_Mpeak",
                               "ev_speak", "ev_epspeak", "n_ev"])
