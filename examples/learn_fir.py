"""A de-noiser learned from insbench data, scored against FOS, WDN and NSY (docs/learned.md).

1. `insbench.dataset` makes noisy/true IMU pairs from a random-trajectory scenario at the
   recorded drive's 100 Hz, for the TG-6000 and the Crossbow profiles.
2. A FIR filter is fitted by ridge regression from the window of noisy samples centred on
   sample k to the true sample k: one filter for the three gyros and one for the three
   accelerometers, without an intercept, so it is linear in the units and applies to any
   axis and unit. The ridge weight is chosen on the validation split.
3. The test split's noisy IMU, filtered, is written as an external method's file and
   scored by the engine beside the scenario's NSY, WDN and FOS on the same runs.
4. The same filters, applied to the recorded drive's log in its own units, are scored
   by `insbench.evaluate` beside the drive config's methods.

numpy, pyarrow and insbench only:  python examples/learn_fir.py [--runs N]
"""

import argparse
import os
import tempfile

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

import insbench

# The learned filters: label → whether the DC gain is held at 1.
LEARNED = {"FIR": False, "FIR1": True}
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GYROS, ACCS = insbench.CHANNELS[:3], insbench.CHANNELS[3:]


def windows(y, half):
    """Row k: samples k-half … k+half of y, the ends repeated beyond the signal."""
    return np.lib.stride_tricks.sliding_window_view(np.pad(y, half, mode="edge"), 2 * half + 1)


def runs_of(table):
    """The table's rows cut at run (and variant) changes."""
    key = np.asarray(table.column("variant")) * 1_000_000 + np.asarray(table.column("run"))
    cuts = np.flatnonzero(np.diff(key)) + 1
    bounds = np.concatenate([[0], cuts, [len(key)]])
    return [table.slice(a, b - a) for a, b in zip(bounds[:-1], bounds[1:])]


def normal_equations(table, channels, half):
    """Σ XᵀX and Σ Xᵀy over every run and channel of the group."""
    taps = 2 * half + 1
    xtx, xty = np.zeros((taps, taps)), np.zeros(taps)
    for run in runs_of(table):
        for c in channels:
            x = windows(np.asarray(run.column(c)), half)
            y = np.asarray(run.column("true_" + c))
            xtx += x.T @ x
            xty += x.T @ y
    return xtx, xty


def ridge(xtx, xty, weight, unit_dc=False):
    """argmin ‖Xw − y‖² + λ‖w‖², λ = weight · trace(XᵀX) / taps; with ``unit_dc`` subject
    to Σw = 1 (a constant passes unchanged: no scale-factor error on slow signals)."""
    a = xtx + weight * np.trace(xtx) / len(xty) * np.eye(len(xty))
    w = np.linalg.solve(a, xty)
    if not unit_dc:
        return w
    # Lagrange: w = A⁻¹(b + μ·1), μ chosen so that 1ᵀw = 1.
    u = np.linalg.solve(a, np.ones(len(xty)))
    return w + (1.0 - w.sum()) / u.sum() * u


def filtered(y, w):
    """The FIR w over the signal y, centred, the ends repeated."""
    return windows(np.asarray(y, dtype=float), len(w) // 2) @ w


def mse(table, channels, w):
    err = [filtered(run.column(c), w) - np.asarray(run.column("true_" + c)) for run in runs_of(table) for c in channels]
    return float(np.mean(np.concatenate(err) ** 2))


def fit(data, half, weights, unit_dc):
    """Per group, the filter whose ridge weight gives the least validation MSE."""
    filters, chosen = {}, {}
    for name, channels in (("gyro", GYROS), ("acc", ACCS)):
        xtx, xty = normal_equations(data["train"]["imu"], channels, half)
        fits = [ridge(xtx, xty, lam, unit_dc) for lam in weights]
        scored = [(mse(data["validation"]["imu"], channels, w), i) for i, w in enumerate(fits)]
        best = min(scored)[1]
        filters[name], chosen[name] = fits[best], weights[best]
    return filters, chosen


def denoise(imu, filters):
    """The filters over an [n, 6] array in insbench.CHANNELS order."""
    out = np.empty_like(imu)
    for i in range(6):
        out[:, i] = filtered(imu[:, i], filters["gyro" if i < 3 else "acc"])
    return out


def external_file(path, imu, variant, filters):
    """The test runs of one variant, filtered, in the external-method schema."""
    runs = []
    for run in runs_of(imu.filter(pa.compute.equal(imu.column("variant"), variant))):
        x = np.column_stack([np.asarray(run.column(c)) for c in insbench.CHANNELS])
        y = denoise(x, filters)
        cols = {"run": run.column("run"), "fingerprint": run.column("fingerprint"), "t_s": run.column("t_s")}
        cols.update({c: pa.array(y[:, i]) for i, c in enumerate(insbench.CHANNELS)})
        runs.append(pa.table(cols))
    pq.write_table(pa.concat_tables(runs), path)


def score_test_split(part, imu, learned, tmp, jobs):
    """The part's test runs, filtered by each learned filter, as external methods of the
    part's own scenario (the split's runs, not made again)."""
    with open(os.path.join(part["folder"], "scenario.toml"), encoding="utf-8") as f:
        text = f.read()
    for label, filters in learned.items():
        path = os.path.join(tmp, f"{label}-v{part['variant']}.parquet")
        external_file(path, imu, part["variant"], filters)
        text += f'\n[[method]]\nlabel = "{label}"\nkind = "external"\npath = "{path}"\n'
    scenario = os.path.join(tmp, f"test-v{part['variant']}.toml")
    with open(scenario, "w", encoding="utf-8") as f:
        f.write(text)
    return insbench.run(scenario, jobs=jobs)["summary"]


def median_of(summary, method, metric):
    for r in summary.to_pylist():
        if r["method"] == method and r["metric"] == metric and r["versus"] is None:
            return r["median"], r["median_ci95_low"], r["median_ci95_high"]
    return None


def print_test_table(results):
    print("\nTest split: median max horizontal error, m [95 % interval], and median improvement over NSY")
    print(f"{'variant':<34} {'method':<6} {'max error, m':>26} {'improvement':>12}")
    for setting, summary in results:
        for m in ("NSY", "WDN", "FOS") + tuple(LEARNED):
            e = median_of(summary, m, "max_horiz_err_m")
            i = median_of(summary, m, "improvement_max_horiz_pct")
            if e is None:
                continue
            print(f"{setting:<34} {m:<6} {e[0]:>9.1f} [{e[1]:>6.1f}, {e[2]:>6.1f}] {i[0]:>+11.1f} %")


def drive_copy(log_path, filters, out_path):
    """The log with its samples filtered, in its own columns and units; the counter kept."""
    with open(log_path, encoding="utf-8") as f:
        lines = [ln for ln in f.read().splitlines() if ln.strip() and not ln.startswith("#")]
    head = [] if lines[0].split(",")[0].strip().lstrip("-").replace(".", "", 1).isdigit() else [lines.pop(0)]
    fields = [ln.split(",") for ln in lines if len(ln.split(",")) == 7]
    x = np.array([[float(v) for v in f[:6]] for f in fields])
    # The log's columns: ax, ay, az (g), gx, gy, gz (deg/s); the filters are unit-free.
    y = np.column_stack([filtered(x[:, i], filters["acc" if i < 3 else "gyro"]) for i in range(6)])
    with open(out_path, "w", encoding="utf-8") as f:
        for h in head:
            f.write(h + "\n")
        for row, src in zip(y, fields):
            f.write(",".join(repr(float(v)) for v in row) + "," + src[6].strip() + "\n")


def score_drive(config, learned, tmp, jobs):
    """The drive config with a filtered copy of its log per learned filter as more methods."""
    with open(config, encoding="utf-8") as f:
        text = f.read()
    here = os.path.dirname(os.path.abspath(config))
    for name in ("imu_1934.csv.tag", "imu_1934.csv", "gnss_1934_sf.pos"):
        text = text.replace(f'"{name}"', f'"{os.path.join(here, name)}"')
    for label, filters in learned.items():
        copy = os.path.join(tmp, f"imu_{label}.csv")
        drive_copy(os.path.join(here, "imu_1934.csv"), filters, copy)
        text += f'\n[[method]]\nlabel = "{label}"\nkind = "external"\npath = "{copy}"\n'
    cfg = os.path.join(tmp, "drive.toml")
    with open(cfg, "w", encoding="utf-8") as f:
        f.write(text)
    return insbench.evaluate(cfg, jobs=jobs)


def print_drive_table(ev):
    rows = ev["outages"].to_pylist()
    methods = list(dict.fromkeys(r["method"] for r in rows))
    print("\nRecorded drive, 30 s outages: mean of the per-outage max horizontal error, m")
    for m in methods:
        v = [r["max_horiz_err_m"] for r in rows if r["method"] == m]
        print(f"  {m:<12} {np.mean(v):7.2f}  ({len(v)} outages)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=60, help="runs per IMU profile (60 %% train, 20 %% validation, 20 %% test)")
    ap.add_argument("--half", type=int, default=15, help="FIR half-width in samples (2·half+1 taps)")
    ap.add_argument("--scenario", default=os.path.join(ROOT, "scenarios", "random-120s.toml"))
    ap.add_argument("--drive", default=os.path.join(ROOT, "data", "drive_0708", "outages-30s.toml"))
    ap.add_argument("--jobs", type=int, default=None)
    a = ap.parse_args()
    vary = {"sample_rate_hz": [100.0], "imu.profile": ["tg6000", "crossbow"]}
    with tempfile.TemporaryDirectory(prefix="learn-fir-") as tmp:
        data = insbench.dataset(a.scenario, runs=a.runs, split=(0.6, 0.2, 0.2), vary=vary,
                                out=os.path.join(tmp, "dataset"), jobs=a.jobs)
        learned = {}
        print(f"trained on {data['train']['imu'].num_rows} samples of each of 6 channels; FIR taps: {2 * a.half + 1}")
        for label, unit_dc in LEARNED.items():
            learned[label], chosen = fit(data, a.half, (1e-4, 1e-3, 1e-2, 1e-1), unit_dc)
            print(f"{label:<5} ridge weight gyro {chosen['gyro']:g}, acc {chosen['acc']:g}; "
                  f"DC gain gyro {learned[label]['gyro'].sum():.4f}, acc {learned[label]['acc'].sum():.4f}")
        results = [(p["setting"], score_test_split(p, data["test"]["imu"], learned, tmp, a.jobs))
                   for p in data["test"]["parts"]]
        print_test_table(results)
        print_drive_table(score_drive(a.drive, learned, tmp, a.jobs))


if __name__ == "__main__":
    main()
