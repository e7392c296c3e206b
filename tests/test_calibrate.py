"""dem.calibrate: the scaling structure, the optimiser, and a calibration with a known answer."""

import json

import numpy as np
import pytest

from aekit.errors import ParameterError
from dem.calibrate import calibrate, run_trials, scale_scene
from dem.presets import longmaxi_shale


def _power_law_runner(e0=24e9, u0=160e6, pe=(0.87, 0.05), pu=(0.01, 1.0)):
    """A synthetic 'run': E and UCS as power laws of the factors (an analytic answer)."""
    def runner(scenes, threads=None, progress=False):
        out = []
        for sc in scenes:
            a = sc.material.emod / 22e9
            b = sc.material.pb_ten / 170e6
            out.append({"ucs": u0 * a ** pu[0] * b ** pu[1], "young": e0 * a ** pe[0] * b ** pe[1],
                        "steps": 0, "cracks": 0, "stop_reason": "synthetic", "wall_s": 0.0})
        return out
    return runner


def test_optimiser_solves_an_analytic_power_law(tmp_path):
    # E = 24 GPa a^0.87 b^0.05, UCS = 160 MPa a^0.01 b: the exact factors solve
    # ln(E*/24e9) = 0.87 ln a + 0.05 ln b, ln(U*/160e6) = 0.01 ln a + ln b
    tgt = {"ucs": 173.12e6, "young": 27.59e9}
    A = np.array([[0.87, 0.05], [0.01, 1.0]])
    lna, lnb = np.linalg.solve(A, np.log([27.59e9 / 24e9, 173.12e6 / 160e6]))
    cal = calibrate(longmaxi_shale(n_particles=500), tgt, tol=1e-4, max_runs=10,
                    runner=_power_law_runner(), folder=tmp_path)
    assert cal.converged and len(cal.trials) <= 6
    assert cal.factors["moduli"] == pytest.approx(np.exp(lna), rel=2e-4)
    assert cal.factors["strengths"] == pytest.approx(np.exp(lnb), rel=2e-4)
    # Broyden's Jacobian moves from the identity towards the true exponents
    assert abs(cal.jacobian[0, 0] - 0.87) < abs(1.0 - 0.87)
    doc = json.loads((tmp_path / "calibration.json").read_text())
    assert doc["runs"] == len(cal.trials) and doc["converged"]
    assert (tmp_path / "convergence.png").read_bytes()[:4] == b"\x89PNG"
    assert len((tmp_path / "trials.csv").read_text().splitlines()) == len(cal.trials) + 1


def test_bad_targets_are_refused():
    sc = longmaxi_shale(n_particles=500)
    with pytest.raises(ParameterError, match="young"):
        calibrate(sc, {"ucs": 1e8}, runner=_power_law_runner())
    with pytest.raises(ParameterError, match="targets.ucs"):
        calibrate(sc, {"ucs": -1.0, "young": 1e10}, runner=_power_law_runner())
    with pytest.raises(ParameterError, match="moduli"):
        scale_scene(sc, moduli=0.0)
    with pytest.raises(ParameterError, match="preset"):
        calibrate("granite", {"ucs": 1e8, "young": 1e10})


@pytest.fixture(scope="module")
def small():
    sc = longmaxi_shale(n_particles=500)
    sc.loading.velocity = 0.1
    return sc


def test_scaling_structure_numerically(small):
    # strengths x2 at fixed moduli: UCS x2 (quasi-static structure), E unchanged;
    # moduli x2 at fixed strengths: E rises, but less than x2 (rate effects, see docs/dem.md)
    r0, rs, rm = run_trials([small, scale_scene(small, 1.0, 2.0), scale_scene(small, 2.0, 1.0)])
    assert rs["ucs"] / r0["ucs"] == pytest.approx(2.0, rel=0.05)
    assert rs["young"] / r0["young"] == pytest.approx(1.0, rel=0.06)
    assert rm["ucs"] / r0["ucs"] == pytest.approx(1.0, rel=0.06)
    assert 1.6 < rm["young"] / r0["young"] < 2.0


def test_calibrate_500_discs_to_a_known_answer(small):
    # the targets: an independent run of the same specimen with moduli x1.2, strengths x1.3
    t = run_trials([scale_scene(small, 1.2, 1.3)])[0]
    cal = calibrate(small, {"ucs": t["ucs"], "young": t["young"]}, tol=0.02, max_runs=6)
    assert cal.converged and len(cal.trials) <= 6
    assert cal.factors["moduli"] == pytest.approx(1.2, rel=0.05)
    assert cal.factors["strengths"] == pytest.approx(1.3, rel=0.05)
    # reproducible: the calibrated scene run again gives the best trial's numbers exactly,
    # and they are within 2 % of the independent run's
    again = run_trials([cal.scene])[0]
    assert again["ucs"] == cal.best.ucs and again["young"] == cal.best.young
    assert again["ucs"] == pytest.approx(t["ucs"], rel=0.02)
    assert again["young"] == pytest.approx(t["young"], rel=0.02)


def test_cli_calibrate_writes_the_trials_and_refuses_overwrite(tmp_path, capsys):
    from aekit.cli import main

    out = tmp_path / "cal"
    argv = ["calibrate", "--particles", "150", "--velocity", "1.0", "--ucs", "120",
            "--young", "20", "--max-runs", "6", "--quiet", "-o", str(out)]
    assert main(argv) == 0
    assert "converged in" in capsys.readouterr().out
    doc = json.loads((out / "calibration.json").read_text())
    # the calibrated scene's own run is the best trial, within 2 % of the targets
    import pandas as pd
    tr = pd.read_csv(out / "trials.csv")
    assert len(tr) == doc["runs"] <= 6
    best = tr.iloc[(tr[["err_ucs", "err_young"]].abs().max(axis=1)).idxmin()]
    assert abs(best.ucs / 120e6 - 1) <= 0.02 and abs(best.young / 20e9 - 1) <= 0.02
    assert doc["scene"]["material"]["emod"] == pytest.approx(22e9 * best.moduli)
    assert main(argv) == 2                       # the files exist: refused without --force
    assert "--force" in capsys.readouterr().err
    assert main(argv[:-2] + ["--ucs", "-5", "-o", str(tmp_path / "x")]) == 2


def test_calibrated_preset_keeps_table1_and_scales_it():
    from dem.presets import CALIBRATION
    t1, cal = longmaxi_shale(n_particles=500), longmaxi_shale(n_particles=500, calibrated=True)
    assert t1.material.pb_ten == 170e6 and t1.material.emod == 22e9   # Table 1 as printed
    a, b = CALIBRATION["moduli"], CALIBRATION["strengths"]
    assert cal.material.emod == pytest.approx(22e9 * a) and cal.joints[0].ks == 3700e9 * a
    assert cal.material.pb_coh == pytest.approx(150e6 * b) and cal.joints[0].ten == 30e6 * b
    assert cal.material.kratio == t1.material.kratio and cal.material.pb_fa == t1.material.pb_fa
    assert cal.specimen == t1.specimen and cal.name == "longmaxi-shale-calibrated"


#: the calibrated preset's 500-disc run at 3x the paper's platen speed (2026-12-16; a change that
#: moves these numbers says why in docs/accuracy.md section 7)
CAL_PINS = {"ucs": 221.3288e6, "young": 29.8555e9, "steps": 20449, "cracks": 101}


def test_calibrated_preset_reduced_run_is_pinned():
    sc = longmaxi_shale(n_particles=500, calibrated=True)
    sc.loading.velocity = 0.15
    r = run_trials([sc])[0]
    for key, pin in CAL_PINS.items():
        assert r[key] == pytest.approx(pin, rel=1e-3), (key, r[key], pin)
