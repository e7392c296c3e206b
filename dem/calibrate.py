"""Calibration: the micro-property factors that give a scene target UCS and Young's modulus.

The bonded-particle model has a known scaling structure. Its contact laws are linear in the
relative displacement (linear springs, parallel bonds, smooth joints) and its limits are
linear in forces (bond strengths, Coulomb friction), so in the quasi-static limit

* multiplying every modulus (``emod``, ``pb_emod``, joint ``kn``, ``ks``) by ``a`` at fixed
  stiffness ratios multiplies the macroscopic E by ``a`` and leaves the strength unchanged;
* multiplying every strength (``pb_ten``, ``pb_coh``, joint ``ten``, ``coh``) by ``b`` at fixed
  ratios multiplies the UCS by ``b`` and leaves E unchanged.

A real run is not quasi-static (fixed platen speed, inertia, local damping, the fit window of
:func:`dem.properties.young_modulus`), so the structure holds only approximately: at 500 discs
doubling the moduli raises E by 1.83, not 2 (docs/dem.md, "Calibration"). :func:`calibrate`
therefore uses the structure as its first guess and its first Jacobian, and then solves the
residual with a quasi-Newton (Broyden) iteration on the logarithms of the two factors, the
Jacobian updated from the runs themselves:

``x = (ln a, ln b)``, ``y(x) = (ln E, ln UCS)``, ``J0 = I`` (the scaling structure),
``x_{k+1} = x_k + J_k^{-1} (y* - y(x_k))``, Broyden's rank-one update of ``J`` after each
run, kept within :data:`JAC_BOUNDS`.

Every trial is one deterministic run of the same specimen (same packing seed), so a
calibration is reproducible bit for bit. Trials run serially through :func:`run_trials`, the
one function a parallel sweep can replace.

Examples
--------
>>> from dem.presets import longmaxi_shale
>>> sc = scale_scene(longmaxi_shale(n_particles=500), moduli=1.2, strengths=1.29)
>>> round(sc.material.emod / 1e9, 2), round(sc.material.pb_ten / 1e6, 1)
(26.4, 219.3)
>>> round(sc.joints[0].kn / sc.joints[0].ks, 4), round(sc.material.kratio, 2)
(2.7027, 1.5)
"""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from aekit.errors import ParameterError, SimulationError
from aekit.utils import atomic_write
from dem.properties import young_modulus
from dem.scene import Scene

__all__ = ["calibrate", "scale_scene", "run_trials", "measure", "Calibration", "TARGETS"]

#: what :func:`calibrate` can match, each with its unit
TARGETS = {"ucs": "Pa", "young": "Pa"}

#: bounds of the Broyden Jacobian d(ln E, ln UCS)/d(ln moduli, ln strengths): diagonal in
#: [0.5, 1.5] around the scaling structure's 1, cross terms in [-0.5, 0.5]
JAC_BOUNDS = (np.array([[0.5, -0.5], [-0.5, 0.5]]), np.array([[1.5, 0.5], [0.5, 1.5]]))


def scale_scene(scene: Scene, moduli: float = 1.0, strengths: float = 1.0) -> Scene:
    """A copy of ``scene``: every modulus times ``moduli``, every strength times ``strengths``.

    Moduli: the linear and parallel-bond effective moduli and the smooth joints' normal and
    shear stiffness (the stiffness ratios stay). Strengths: bond tensile strength and cohesion,
    joint tensile strength and cohesion (friction angles and coefficients stay, so the strength
    envelopes keep their shape).

    Examples
    --------
    >>> from dem.presets import longmaxi_shale
    >>> sc = longmaxi_shale(n_particles=500)
    >>> s2 = scale_scene(sc, moduli=2.0, strengths=0.5)
    >>> s2.material.pb_emod / sc.material.pb_emod, s2.joints[0].coh / sc.joints[0].coh
    (2.0, 0.5)
    >>> sc.material.pb_emod == 22e9   # the original is not changed
    True
    """
    for name, v in (("moduli", moduli), ("strengths", strengths)):
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(name, v, "a scale factor must be a positive finite number")
    sc = copy.deepcopy(scene)
    m = sc.material
    m.emod *= moduli
    m.pb_emod *= moduli
    m.pb_ten *= strengths
    m.pb_coh *= strengths
    for j in sc.joints:
        j.kn *= moduli
        j.ks *= moduli
        j.ten *= strengths
        j.coh *= strengths
    return sc


def measure(result) -> dict[str, float]:
    """The calibration quantities of a run: ``ucs`` (peak stress, Pa), ``young`` (E, Pa).

    E is :func:`dem.properties.young_modulus` (tangent over 40-60 % of the peak, pre-peak), the
    definition of the run folder's summary.
    """
    return {"ucs": float(result.peak_stress), "young": float(young_modulus(result.history)),
            "steps": int(result.steps), "cracks": int(len(result.cracks)),
            "stop_reason": str(result.stop_reason)}


def run_trials(scenes: Sequence[Scene], threads: int | None = None,
               progress: bool = False) -> list[dict]:
    """Run each scene to its stop rule and :func:`measure` it (serially, in order).

    The one place where trials are executed: a parallel sweep can replace it (same arguments,
    same list of dicts, each with ``wall_s`` added).
    """
    from dem.stepper import Simulation

    out = []
    for sc in scenes:
        t0 = time.perf_counter()
        sim = Simulation(sc, threads=threads)
        res = sim.run(progress=progress)
        row = measure(res)
        row["wall_s"] = time.perf_counter() - t0
        out.append(row)
    return out


@dataclass
class Calibration:
    """What :func:`calibrate` found.

    Attributes
    ----------
    scene : Scene
        The calibrated scene (the input scaled by ``factors``).
    factors : dict
        ``{"moduli": a, "strengths": b}`` relative to the input scene.
    targets : dict
        The targets (Pa).
    trials : DataFrame
        One row per run: ``run, moduli, strengths, ucs, young`` (Pa), ``err_ucs, err_young``
        (relative, signed), ``steps, cracks, stop_reason, wall_s``.
    converged : bool
        Both relative errors of the best trial within ``tol``.
    jacobian : ndarray
        The last Broyden estimate of ``d(ln E, ln UCS) / d(ln a, ln b)`` (the identity is the
        exact scaling structure).
    tol : float
    """

    scene: Scene
    factors: dict
    targets: dict
    trials: pd.DataFrame
    converged: bool
    jacobian: np.ndarray
    tol: float
    info: dict = field(default_factory=dict)

    @property
    def best(self) -> pd.Series:
        """The trial with the smallest largest relative error."""
        err = self.trials[["err_ucs", "err_young"]].abs().max(axis=1)
        return self.trials.loc[err.idxmin()]

    def write(self, folder: str | Path) -> list[Path]:
        """Write ``trials.csv``, ``trials.parquet``, ``calibration.json`` (factors, targets,
        Jacobian, the calibrated scene) and ``convergence.png`` into ``folder`` (atomically)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = []
        with atomic_write(folder / "trials.csv") as tmp:
            self.trials.to_csv(tmp, index=False)
        paths.append(folder / "trials.csv")
        with atomic_write(folder / "trials.parquet") as tmp:
            self.trials.to_parquet(tmp, index=False)
        paths.append(folder / "trials.parquet")
        doc = {"factors": self.factors, "targets_Pa": self.targets, "tol": self.tol,
               "converged": self.converged, "runs": int(len(self.trials)),
               "jacobian_dlnE_dlnUCS_by_dln_moduli_strengths": self.jacobian.tolist(),
               "scene": self.scene.to_dict(), **self.info}
        with atomic_write(folder / "calibration.json") as tmp:
            tmp.write_text(json.dumps(doc, indent=1))
        paths.append(folder / "calibration.json")
        paths.append(plot_convergence(self.trials, folder / "convergence.png", self.tol))
        return paths


def plot_convergence(trials: pd.DataFrame, path: str | Path, tol: float = 0.02) -> Path:
    """Relative errors (%) and factors against the run number, as PNG (atomically)."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9.0, 3.6), dpi=120)
    run = trials["run"].to_numpy()
    for col, lab in (("err_ucs", "UCS"), ("err_young", "E")):
        ax.semilogy(run, np.maximum(np.abs(trials[col].to_numpy()) * 100, 1e-3), "o-", label=lab)
    ax.axhline(tol * 100, color="k", ls="--", lw=0.8, label=f"tolerance {tol * 100:g} %")
    ax.set_xlabel("run")
    ax.set_ylabel("|relative error| (%)")
    ax.legend()
    bx.plot(run, trials["moduli"], "s-", label="moduli factor")
    bx.plot(run, trials["strengths"], "^-", label="strengths factor")
    bx.set_xlabel("run")
    bx.set_ylabel("factor on the input scene")
    bx.legend()
    fig.tight_layout()
    with atomic_write(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def _as_scene(preset_or_scene, n_particles: int | None, seed: int | None) -> Scene:
    if isinstance(preset_or_scene, Scene):
        sc = copy.deepcopy(preset_or_scene)
        if n_particles is not None or seed is not None:
            raise ParameterError("n_particles/seed", (n_particles, seed),
                                 "only with a preset name; set them in the scene instead")
        return sc
    if preset_or_scene in ("longmaxi-shale", "longmaxi_shale"):
        from dem.presets import longmaxi_shale
        kw = {} if n_particles is None else {"n_particles": int(n_particles)}
        return longmaxi_shale(seed=1 if seed is None else int(seed), **kw)
    raise ParameterError("preset_or_scene", preset_or_scene,
                         "expected a dem.Scene or the preset name 'longmaxi-shale'")


def calibrate(preset_or_scene: Scene | str, targets: dict[str, float], *,
              n_particles: int | None = None, seed: int | None = None,
              start: tuple[float, float] = (1.0, 1.0), tol: float = 0.02,
              max_runs: int = 8, max_step: float = 3.0, threads: int | None = None,
              progress: bool = False, folder: str | Path | None = None,
              runner: Callable[..., list[dict]] | None = None) -> Calibration:
    """Find the moduli and strength factors that give ``targets`` (UCS and E).

    Parameters
    ----------
    preset_or_scene : Scene or str
        The scene to calibrate, or a preset name (``"longmaxi-shale"``).
    targets : dict
        ``{"ucs": Pa, "young": Pa}`` (both required).
    n_particles, seed : int, optional
        With a preset name: the specimen size and packing seed.
    start : (float, float)
        The first trial's moduli and strengths factors (default: the input scene itself).
    tol : float
        Relative tolerance on both targets (0.02 = 2 %).
    max_runs : int
        At most this many runs.
    max_step : float
        Largest change of a factor in one iteration (a ratio, > 1).
    threads : int, optional
        numba threads per run.
    progress : bool
        A tqdm bar per run.
    folder : path, optional
        Write the trials table, ``calibration.json`` and ``convergence.png`` here.
    runner : callable, optional
        Replaces :func:`run_trials` (e.g. a parallel sweep).

    Returns
    -------
    Calibration
        Not converged (``converged=False``) when ``max_runs`` ran out; the best trial's factors
        are returned either way.

    Examples
    --------
    A 150-disc specimen at a fast platen speed (seconds; the tests calibrate 500 discs):

    >>> from dem.presets import longmaxi_shale
    >>> sc = longmaxi_shale(n_particles=150)
    >>> sc.loading.velocity = 1.0
    >>> cal = calibrate(sc, {"ucs": 120e6, "young": 20e9}, max_runs=6)
    >>> cal.converged, len(cal.trials) <= 6
    (True, True)
    >>> b = cal.best
    >>> bool(abs(b.ucs / 120e6 - 1) < 0.02 and abs(b.young / 20e9 - 1) < 0.02)
    True
    """
    missing = [k for k in TARGETS if k not in targets]
    unknown = [k for k in targets if k not in TARGETS]
    if missing or unknown:
        raise ParameterError("targets", sorted(targets),
                             f"need exactly {sorted(TARGETS)} (missing {missing}, unknown "
                             f"{unknown})")
    tgt = {k: float(targets[k]) for k in TARGETS}
    for k, v in tgt.items():
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(f"targets.{k}", v, "must be a positive finite number (Pa)")
    if not 0 < tol < 1:
        raise ParameterError("tol", tol, "must be in (0, 1)")
    if int(max_runs) < 1:
        raise ParameterError("max_runs", max_runs, "must be >= 1")
    if not max_step > 1:
        raise ParameterError("max_step", max_step, "must be > 1")
    base = _as_scene(preset_or_scene, n_particles, seed)
    base.validate()
    runner = runner or run_trials
    ystar = np.log([tgt["young"], tgt["ucs"]])
    jac = np.eye(2)          # the scaling structure: E ~ moduli, UCS ~ strengths
    if len(start) != 2 or not all(math.isfinite(v) and v > 0 for v in start):
        raise ParameterError("start", start, "expected two positive factors (moduli, strengths)")
    x = np.log(np.asarray(start, dtype=float))   # ln(moduli factor), ln(strengths factor)
    rows: list[dict] = []
    prev: tuple[np.ndarray, np.ndarray] | None = None
    lim = math.log(max_step)
    for k in range(int(max_runs)):
        a, b = float(np.exp(x[0])), float(np.exp(x[1]))
        r = runner([scale_scene(base, a, b)], threads=threads, progress=progress)[0]
        if not (r["ucs"] > 0 and r["young"] > 0):
            raise SimulationError(f"calibration run {k} (moduli x{a:.4g}, strengths x{b:.4g}) "
                                  f"gave UCS {r['ucs']:.4g} Pa, E {r['young']:.4g} Pa")
        r.update(run=k, moduli=a, strengths=b, err_ucs=r["ucs"] / tgt["ucs"] - 1.0,
                 err_young=r["young"] / tgt["young"] - 1.0)
        rows.append(r)
        if folder is not None:   # each trial on disk as it finishes (a long calibration)
            Path(folder).mkdir(parents=True, exist_ok=True)
            with atomic_write(Path(folder) / "trials.csv") as tmp:
                pd.DataFrame(rows).to_csv(tmp, index=False)
        if max(abs(r["err_ucs"]), abs(r["err_young"])) <= tol:
            break
        y = np.log([r["young"], r["ucs"]])
        if prev is not None:
            dx, dy = x - prev[0], y - prev[1]
            if float(dx @ dx) > 0:
                jac = jac + np.outer(dy - jac @ dx, dx) / float(dx @ dx)
            # a small specimen's UCS is not smooth in the strengths (one bond more or less on
            # the failure path moves it by 10 %): keep the Jacobian near the scaling structure
            jac = np.clip(jac, JAC_BOUNDS[0], JAC_BOUNDS[1])
            if not np.all(np.isfinite(jac)) or abs(np.linalg.det(jac)) < 0.05:
                jac = np.eye(2)   # a degenerate update: fall back on the scaling structure
        prev = (x.copy(), y)
        step = np.linalg.solve(jac, ystar - y)
        x = x + np.clip(step, -lim, lim)
    cols = ["run", "moduli", "strengths", "ucs", "young", "err_ucs", "err_young", "steps",
            "cracks", "stop_reason", "wall_s"]
    trials = pd.DataFrame(rows)[cols]
    err = trials[["err_ucs", "err_young"]].abs().max(axis=1)
    best = trials.loc[err.idxmin()]
    fac = {"moduli": float(best.moduli), "strengths": float(best.strengths)}
    cal = Calibration(scene=scale_scene(base, fac["moduli"], fac["strengths"]), factors=fac,
                      targets=tgt, trials=trials, converged=bool(err.min() <= tol),
                      jacobian=jac, tol=float(tol),
                      info={"n_particles": int(base.specimen.n_particles),
                            "seed": int(base.specimen.seed),
                            "wall_s_total": float(trials["wall_s"].sum())})
    if folder is not None:
        cal.write(folder)
    return cal
