"""Generated AE recordings of mixed formats for the batch tests and benchmarks/bench_batch.py.

Every signal is Gaussian noise (10 uV rms) plus decaying sinusoid bursts (0.3-10 mV, 100-300 kHz,
tau 20-60 us) at random times, in volts at 2 MHz; seeded, so the files are the same every time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FS = 2_000_000
#: Read hints that make every generated file a Stream in volts at FS.
HINTS = {"sampling_rate": float(FS), "units": "V"}


def signal(n: int, rng: np.random.Generator, n_bursts: int, dtype=np.float64) -> np.ndarray:
    """Noise plus ``n_bursts`` bursts, ``n`` samples."""
    x = rng.normal(0.0, 10e-6, n)
    t = np.arange(int(400e-6 * FS)) / FS
    for _ in range(n_bursts):
        i = int(rng.integers(0, max(n - t.size, 1)))
        a = 10 ** rng.uniform(np.log10(3e-4), np.log10(1e-2))
        f = rng.uniform(1e5, 3e5)
        tau = rng.uniform(20e-6, 60e-6)
        w = a * np.exp(-t / tau) * np.sin(2 * np.pi * f * t)
        m = min(t.size, n - i)
        x[i:i + m] += w[:m]
    return x.astype(dtype)


def write_tradb(path: Path, records: list[np.ndarray]) -> Path:
    """A Vallen tradb (vallenae's writer) holding ``records`` (volts) on channel 1."""
    import vallenae

    db = vallenae.io.TraDatabase(str(path), mode="rwc")
    con = db.connection()
    con.execute('INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) '
                "VALUES (1, 1, 1, 0.5, 0.001)")
    con.commit()
    t = 0.0
    for k, data in enumerate(records):
        db.write(vallenae.io.TraRecord(time=t, channel=1, param_id=1, pretrigger=0,
                                       threshold=100e-6, samplerate=FS, samples=data.size,
                                       data=data, trai=k + 1))
        t += 1.0
    db.close()
    return path


def write_recordings(folder: Path, n_files: int, n_samples: int = 40_000, seed: int = 0,
                     formats: tuple[str, ...] = ("npy", "wav", "tradb")) -> list[Path]:
    """``n_files`` recordings cycling through ``formats``; returns their paths (sorted)."""
    from scipy.io import wavfile

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n_files):
        fmt = formats[k % len(formats)]
        bursts = max(1, n_samples // 20_000)
        p = folder / f"rec{k:04d}.{fmt}"
        if fmt == "npy":
            np.save(p, signal(n_samples, rng, bursts))
        elif fmt == "wav":
            x = np.stack([signal(n_samples, rng, bursts), signal(n_samples, rng, bursts)], 1)
            wavfile.write(p, FS, x.astype(np.float32))
        elif fmt == "tradb":
            m = 4
            write_tradb(p, [signal(n_samples // m, rng, 1) for _ in range(m)])
        else:
            raise ValueError(fmt)
        out.append(p)
    return sorted(out)
