"""aekit.locate: pickers, association, 2D/3D location and its uncertainty, setup files, CLI.

Every number is checked against an independent answer: the analytic source position of
synthetic arrivals, Maeda's AIC by definition (tests/naive_locate.py), a brute-force grid, the
known onset of a synthetic burst, and Monte-Carlo scatter for the covariance.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import aekit
from aekit.catalogue import make_catalogue, read_catalogue
from aekit.cli import main
from aekit.errors import AEKitError, FormatError, ParameterError
from aekit.locate import (Outline, SensorArray, Velocity, aic, associate, fit_velocity,
                          pick_aic, pick_hinkley, pick_hits, pick_threshold, read_setup,
                          solve_event, TravelTimeGrid)
from naive_locate import brute_force_locate, naive_aic

V = 5000.0
# a 300 x 300 mm plate with four corner sensors and one in the middle of each side
PLATE = {"1": (0.0, 0.0), "2": (0.3, 0.0), "3": (0.3, 0.3), "4": (0.0, 0.3),
         "5": (0.15, 0.0), "6": (0.3, 0.15), "7": (0.15, 0.3), "8": (0.0, 0.15)}


def _plate():
    return SensorArray.from_mapping(PLATE, outline=Outline.box((0, 0), (0.3, 0.3)))


def _hits(src, arr, vel, t0=0.01, noise=0.0, rng=None):
    t = t0 + vel.times(np.asarray(src, float), arr.positions)
    if noise:
        t = t + rng.normal(0.0, noise, t.size)
    return make_catalogue({"time": t, "channel": list(arr.names)}, source="detected")


# ------------------------------------------------------------------------------- pickers
def _burst(n=1200, onset=500.3, snr=100.0, seed=0, period=20.0):
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=float)
    tau = np.clip(t - onset, 0, None)
    s = np.where(t >= onset, np.sin(2 * np.pi * tau / period) * np.exp(-tau / 300), 0.0)
    return s + rng.normal(0.0, 1.0 / snr, n)


def test_aic_wrapper_equals_definition():
    x = _burst(n=120, onset=60.5, snr=10.0, seed=3)
    ours, ref = aic(x), naive_aic(x)
    fin = np.isfinite(ref)
    np.testing.assert_allclose(ours[fin], ref[fin], rtol=1e-12, atol=1e-10)
    # Maeda's textbook weights move the minimum by at most one sample here
    assert abs(int(np.argmin(ours)) - int(np.argmin(naive_aic(x, textbook=True)))) <= 1


@pytest.mark.parametrize("onset", [500.0, 500.3, 500.8, 731.5])
def test_aic_picks_known_onset(onset):
    # 40 dB SNR: within one sample of the true onset, every seed
    picks = [pick_aic(_burst(onset=onset, snr=100.0, seed=s)) for s in range(10)]
    assert np.max(np.abs(np.array(picks) - onset)) < 1.0
    # at 10 dB the pick is still within 5 samples (a 20-sample period: a quarter cycle)
    low = [pick_aic(_burst(onset=onset, snr=3.16, seed=s)) for s in range(10)]
    assert np.median(np.abs(np.array(low) - onset)) < 5.0


def test_hinkley_and_threshold_pickers():
    onset = 400.4
    x = _burst(onset=onset, snr=300.0, seed=1)
    assert abs(pick_hinkley(x) - onset) < 2.0
    # threshold: the interpolated crossing of a noiseless burst, against the analytic crossing
    # of sin(2 pi tau / 20) = 0.5 at tau = 20/12 (the decay over 1.7 samples is < 0.6 %)
    clean = _burst(onset=onset, snr=1e12, seed=1)
    p = pick_threshold(clean, 0.5)
    assert abs(p - (onset + 20 / 12)) < 0.05
    assert math.isnan(pick_threshold(np.zeros(10), 0.5))


def test_pickers_reject_bad_windows():
    with pytest.raises(ParameterError):
        pick_aic(np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="non-finite"):
        pick_aic(np.r_[np.zeros(10), np.nan])
    with pytest.raises(ParameterError):
        pick_threshold(np.ones(5), -1)
    assert math.isnan(pick_aic(np.ones(20)))


def test_pick_hits_on_kept_waveforms():
    from aekit.hits import detect

    fs = 1e6
    x = np.concatenate([_burst(n=1500, onset=700.25, snr=200.0, seed=s) for s in (4, 5)])
    cat = detect(x * 1e-3, 1e-4, hdt="100us", sampling_rate=fs, keep_waveforms=True,
                 pretrigger="300 samples", spectra=False)
    assert len(cat) == 2
    out = pick_hits(cat, method="aic")
    truth = np.array([700.25, 1500 + 700.25]) / fs
    np.testing.assert_allclose(out["arrival"].to_numpy(), truth, atol=1.0 / fs)
    # the threshold crossing is later than the AIC onset
    assert np.all(cat["time"].to_numpy() > out["arrival"].to_numpy())


# ------------------------------------------------------------------------------- location
SOURCES_2D = [(0.05, 0.07), (0.15, 0.15), (0.21, 0.04), (0.27, 0.26), (0.11, 0.24)]


@pytest.mark.parametrize("src", SOURCES_2D)
def test_point_source_noiseless_2d(src):
    arr, vel = _plate(), Velocity(V)
    ev = aekit.locate(_hits(src, arr, vel), arr, vel)
    assert len(ev) == 1
    err = math.hypot(ev.x[0] - src[0], ev.y[0] - src[1])
    assert err < 1e-6 * arr.spacing                    # stated: 1e-6 of the spacing
    assert abs(ev.time[0] - 0.01) < 1e-12
    assert ev.residual[0] < 1e-12 and not ev.outside[0] and ev.converged[0]
    # grid alone: within one grid step of the analytic answer
    grid = aekit.locate(_hits(src, arr, vel), arr, vel, method="grid", grid_step=0.002)
    assert math.hypot(grid.x[0] - src[0], grid.y[0] - src[1]) <= 0.002 * math.sqrt(2) / 2 + 1e-12


def test_grid_search_equals_brute_force():
    arr, vel = _plate(), Velocity(V)
    rng = np.random.default_rng(7)
    hits = _hits((0.123, 0.201), arr, vel, noise=2e-6, rng=rng)
    ev = aekit.locate(hits, arr, vel, method="grid", grid_step=0.005)
    ref = brute_force_locate(hits.time.to_numpy(), list(PLATE.values()), V, (0, 0), (0.3, 0.3),
                             0.005)
    np.testing.assert_allclose([ev.x[0], ev.y[0]], ref, atol=1e-12)


def test_point_source_noisy_2d_and_covariance():
    """Noisy picks: errors within 2 % of the spacing, scatter matching the predicted sigma."""
    arr, vel = _plate(), Velocity(V)
    src = (0.11, 0.19)
    sigma_t = 0.2e-6                                 # 1 mm of travel at 5 km/s
    rng = np.random.default_rng(11)
    pos, pred = [], []
    for _ in range(300):
        ev = aekit.locate(_hits(src, arr, vel, noise=sigma_t, rng=rng), arr, vel,
                          pick_error=sigma_t)
        pos.append((ev.x[0], ev.y[0]))
        pred.append((ev.sigma_x[0], ev.sigma_y[0]))
    pos, pred = np.array(pos), np.array(pred)
    err = np.hypot(pos[:, 0] - src[0], pos[:, 1] - src[1])
    assert np.max(err) < 0.02 * arr.spacing          # stated: 2 % of the spacing at 1 mm noise
    # the covariance from the Jacobian predicts the Monte-Carlo scatter (within 15 %)
    np.testing.assert_allclose(pos.std(axis=0), pred.mean(axis=0), rtol=0.15)
    # the standard ellipse holds ~39 % of the solutions (chi2, 2 dof)
    one = aekit.locate(_hits(src, arr, vel), arr, vel, pick_error=sigma_t)
    cov = np.array([[one.sigma_x[0] ** 2, 0], [0, one.sigma_y[0] ** 2]])
    a, b, ang = one.ellipse_major[0], one.ellipse_minor[0], math.radians(one.ellipse_angle[0])
    R = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
    u = (pos - src) @ R
    inside = (u[:, 0] / a) ** 2 + (u[:, 1] / b) ** 2 <= 1
    assert 0.30 < inside.mean() < 0.48
    assert a >= b > 0 and np.all(np.isfinite(cov))


def test_point_source_3d_cylinder():
    # a 50 x 100 mm core, eight sensors on two rings
    ang = np.deg2rad([0, 90, 180, 270])
    pos = {}
    for k, (z, off) in enumerate(((0.025, 0.0), (0.075, np.pi / 4))):
        for q, a in enumerate(ang + off):
            pos[f"s{4 * k + q}"] = (0.025 * math.cos(a), 0.025 * math.sin(a), z)
    arr = SensorArray.from_mapping(pos, outline=Outline.cylinder((0, 0), 0.025, 0.0, 0.1))
    vel = Velocity(4500.0)
    src = (0.006, -0.011, 0.058)
    ev = aekit.locate(_hits(src, arr, vel), arr, vel)
    assert math.dist((ev.x[0], ev.y[0], ev.z[0]), src) < 1e-6 * arr.spacing
    rng = np.random.default_rng(2)
    errs = []
    for _ in range(50):
        e = aekit.locate(_hits(src, arr, vel, noise=0.1e-6, rng=rng), arr, vel)
        errs.append(math.dist((e.x[0], e.y[0], e.z[0]), src))
    assert np.median(errs) < 0.05 * arr.spacing      # 0.45 mm of travel noise -> < 1 mm
    assert {"z", "sigma_z"} <= set(ev.columns)


def test_transversely_isotropic_velocity():
    arr = _plate()
    ti = Velocity(5000.0, v_normal=3500.0)
    src = (0.08, 0.22)
    hits = _hits(src, arr, ti)
    ev = aekit.locate(hits, arr, ti)
    assert math.hypot(ev.x[0] - src[0], ev.y[0] - src[1]) < 1e-9
    iso = aekit.locate(hits, arr, Velocity(5000.0))
    assert math.hypot(iso.x[0] - src[0], iso.y[0] - src[1]) > 5e-3   # the model matters
    # gradient of the TI travel time against central differences
    s = np.array([0.1, 0.2])
    T, G = ti.gradient(s, arr.positions)
    h = 1e-7
    for k in range(2):
        d = np.zeros(2)
        d[k] = h
        num = (ti.times(s + d, arr.positions) - ti.times(s - d, arr.positions)) / (2 * h)
        np.testing.assert_allclose(G[:, k], num, rtol=1e-6, atol=1e-12)


def test_outside_flag_and_unknown_channels():
    arr, vel = _plate(), Velocity(V)
    src = (0.36, 0.1)   # 60 mm beyond the right edge
    hits = _hits(src, SensorArray.from_mapping(PLATE), vel)
    extra = make_catalogue({"time": [0.5], "channel": ["99"]}, source="detected")
    allhits = make_catalogue(pd.concat([hits, extra]), source="detected")
    free = SensorArray.from_mapping(PLATE, outline=Outline.box((-0.2, -0.2), (0.5, 0.5)))
    ev = aekit.locate(allhits, free, vel)
    assert math.hypot(ev.x[0] - src[0], ev.y[0] - src[1]) < 1e-6
    assert ev.settings["location"]["n_hits_no_sensor"] == 1
    flagged = aekit.locate(hits, arr, vel)
    assert bool(flagged.outside[0])                   # grid limited to the plate: flagged


def test_association_keeps_unassociated_hits():
    arr, vel = _plate(), Velocity(V)
    a = _hits((0.1, 0.1), arr, vel, t0=0.01)
    b = _hits((0.2, 0.25), arr, vel, t0=0.0101)      # 100 us later: its own event
    stray = make_catalogue({"time": [0.02, 0.0201], "channel": ["1", "2"]}, source="detected")
    hits = make_catalogue(pd.concat([a, b, stray]), source="detected")
    ev, assoc = aekit.locate(hits, arr, vel, return_hits=True)
    assert len(ev) == 2 and len(assoc) == len(hits)
    assert assoc["event"].isna().sum() == 2
    assert sorted(assoc["event"].dropna().value_counts().tolist()) == [8, 8]
    np.testing.assert_allclose(ev.time.to_numpy(), [0.01, 0.0101], atol=1e-12)
    # a window shorter than the spread splits nothing into too-small events
    tight = associate(a, window=1e-6, min_hits=4)
    assert tight["event"].isna().all()


def test_fit_velocity_from_known_sources():
    arr = _plate()
    rng = np.random.default_rng(5)
    srcs = [(0.05, 0.05), (0.2, 0.1), (0.15, 0.27)]
    picks = []
    for k, s in enumerate(srcs):
        t = 0.1 * k + np.hypot(*(arr.positions - s).T) / 4321.0 + rng.normal(0, 1e-8, len(arr))
        picks.append(dict(zip(arr.names, t)))
    v, sd = fit_velocity(srcs, picks, arr)
    assert abs(v - 4321.0) < 3 * sd and sd < 10.0
    with pytest.raises(ParameterError):
        fit_velocity(srcs[:1], picks, arr)


def test_solve_event_underdetermined_has_no_error():
    arr, vel = _plate(), Velocity(V)
    t = vel.times(np.array([0.1, 0.1]), arr.positions[:3])
    s = solve_event(t, [0, 1, 2], arr, vel, TravelTimeGrid(arr, vel))
    assert math.isnan(s.ellipse()[0]) and np.allclose(s.position, [0.1, 0.1], atol=1e-9)


# ------------------------------------------------------------------------------- files, CLI
TOML = """
units = "mm"
[outline]
kind = "box"
lower = [0, 0]
upper = [300, 300]
[sensors]
{sensors}
[velocity]
v = 5000
"""


def _toml(tmp_path):
    lines = "\n".join(f'"{k}" = [{x * 1e3:g}, {y * 1e3:g}]' for k, (x, y) in PLATE.items())
    p = tmp_path / "plate.toml"
    p.write_text(TOML.format(sensors=lines))
    return p


def test_read_setup_toml(tmp_path):
    arr, vel = read_setup(_toml(tmp_path))
    assert arr.names == tuple(PLATE)
    np.testing.assert_allclose(arr.positions, np.array(list(PLATE.values())), atol=1e-15)
    assert arr.outline == Outline.box((0, 0), (0.3, 0.3)) and vel == Velocity(5000.0)
    bad = tmp_path / "bad.toml"
    bad.write_text('[sensors]\n1 = [0, "x"]\n')
    with pytest.raises(FormatError, match="need"):
        read_setup(bad)
    bad.write_text("units = 'inch'\n[sensors]\n1 = [0, 0]\n")
    with pytest.raises(FormatError, match="units"):
        read_setup(bad)
    with pytest.raises(FormatError):
        read_setup(tmp_path / "missing.toml")


def test_cli_locate(tmp_path, capsys):
    arr, vel = _plate(), Velocity(V)
    hits = make_catalogue(pd.concat([_hits((0.1, 0.2), arr, vel, t0=0.01),
                                     _hits((0.25, 0.05), arr, vel, t0=0.02)]), source="detected")
    src = tmp_path / "hits.parquet"
    hits.write(src)
    out = tmp_path / "events.csv"
    rc = main(["locate", str(src), "--sensors", str(_toml(tmp_path)), "-o", str(out),
               "--figure", "--hits-output", str(tmp_path / "assoc.parquet"), "--quiet"])
    assert rc == 0
    ev = read_catalogue(out)
    np.testing.assert_allclose(ev[["x", "y"]].to_numpy(), [[0.1, 0.2], [0.25, 0.05]], atol=1e-9)
    assert (tmp_path / "events.png").stat().st_size > 1000
    assert read_catalogue(tmp_path / "assoc.parquet")["event"].tolist() == [0] * 8 + [1] * 8
    # bad input: one line on stderr, exit status 2
    rc = main(["locate", str(src), "-o", str(out)])
    assert rc == 2 and "error" in capsys.readouterr().err
    rc = main(["locate", str(src), "--sensors", str(_toml(tmp_path)), "--velocity", "-3",
               "-o", str(out)])
    assert rc == 2


def test_bad_parameters_raise_aekit_errors():
    arr = _plate()
    hits = _hits((0.1, 0.1), arr, Velocity(V))
    for kwargs in ({"method": "simplex"}, {"pick_error": -1.0}, {"window": 0.0},
                   {"min_hits": 0}):
        with pytest.raises(AEKitError):
            aekit.locate(hits, arr, V, **kwargs)
    with pytest.raises(ParameterError):
        aekit.locate(hits, arr, "fast")
    with pytest.raises(ParameterError):
        SensorArray.from_mapping({"1": (0, 0), "2": (1, 1, 1)})


def test_empty_and_unpickable_hits():
    arr, vel = _plate(), Velocity(V)
    empty = make_catalogue({"time": np.zeros(0), "channel": np.zeros(0, dtype=object)},
                           source="detected")
    ev = aekit.locate(empty, arr, vel)
    assert len(ev) == 0 and {"x", "y", "residual", "outside"} <= set(ev.columns)
    # a hit whose arrival could not be picked (NaN) stays unassociated; the rest still locate
    hits = _hits((0.1, 0.2), arr, vel)
    hits["arrival"] = hits["time"]
    hits.loc[3, "arrival"] = np.nan
    ev, assoc = aekit.locate(hits, arr, vel, return_hits=True)
    assert len(ev) == 1 and int(ev.n_picks[0]) == 7 and assoc["event"].isna().sum() == 1
    assert math.hypot(ev.x[0] - 0.1, ev.y[0] - 0.2) < 1e-6


def test_pick_hits_on_records_per_hit():
    """Waveforms as one record per hit (as a tradb): each hit is picked on the record holding it."""
    from aekit.core import Trace

    fs = 2e6
    recs, times = [], []
    for k, (start, onset) in enumerate(((0.010, 300.4), (0.020, 250.7))):
        x = _burst(n=800, onset=onset, snr=300.0, seed=10 + k) * 1e-3
        recs.append(Trace(x, sampling_rate=fs, channel="1", starttime=start))
        times.append(start + (onset + 2) / fs)          # a crossing 2 samples after the onset
    hits = make_catalogue({"time": times + [0.5], "channel": ["1", "1", "1"]}, source="detected")
    out = pick_hits(hits, recs, "aic")
    np.testing.assert_allclose(out["arrival"].to_numpy()[:2],
                               [0.010 + 300.4 / fs, 0.020 + 250.7 / fs], atol=1.0 / fs)
    assert math.isnan(out["arrival"].iloc[2])            # no record holds t = 0.5 s


def test_fit_ti_velocity_from_pencil_lead_breaks():
    from aekit.locate import fit_ti_velocity

    arr = _plate()
    true = Velocity(5200.0, v_normal=3400.0)
    rng = np.random.default_rng(8)
    srcs = [(0.05, 0.05), (0.2, 0.1), (0.15, 0.27), (0.26, 0.2)]
    picks = [dict(zip(arr.names, 0.01 * k + true.times(np.array(s), arr.positions)
                      + rng.normal(0, 2e-8, len(arr)))) for k, s in enumerate(srcs)]
    vel, sv, svn = fit_ti_velocity(srcs, picks, arr)
    assert abs(vel.v - 5200.0) < 4 * sv and abs(vel.v_normal - 3400.0) < 4 * svn
    assert sv < 20 and svn < 20
    # the isotropic fit of the same picks lies between the two speeds
    v_iso, _ = fit_velocity(srcs, picks, arr)
    assert 3400.0 < v_iso < 5200.0
