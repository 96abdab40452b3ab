"""Methods computed in Python, scored by the engine as ``kind = "external"`` (docs/external.md)."""

import json
import os
import tempfile

import numpy as np

from . import _insbench

CHANNELS = ("gyro_x_radps", "gyro_y_radps", "gyro_z_radps", "acc_x_mps2", "acc_y_mps2", "acc_z_mps2")


def noise_table(scenario_path, runs, seed, path):
    """Write ``insbench noise``'s table to ``path`` and return it as a pyarrow table."""
    import pyarrow.parquet as pq

    _insbench.noise(os.fspath(scenario_path), os.fspath(path), int(runs), seed)
    return pq.read_table(path, memory_map=False)


def run_arrays(table, run, n):
    """Rows of run ``run`` (runs are contiguous, ``n`` rows each): ``(imu[n, 6], fingerprint, t_s)``."""
    part = table.slice(run * n, n)
    imu = np.column_stack([part.column(c).to_numpy() for c in CHANNELS])
    return imu, part.column("fingerprint"), part.column("t_s")


def _entry(label, entry):
    if callable(entry):
        return entry, None
    if isinstance(entry, dict) and callable(entry.get("fn")):
        unknown = set(entry) - {"fn", "segment_s"}
        if unknown:
            raise ValueError(f"method {label}: unknown keys {sorted(unknown)}; known: fn, segment_s")
        return entry["fn"], entry.get("segment_s")
    raise ValueError(f"method {label}: expected a function fn(noisy[n, 6], fs) -> [n, 6], or {{'fn': fn, 'segment_s': s}}")


def _segments(n, fs, segment_s):
    """Consecutive segments of ``segment_s`` seconds; the last takes what remains."""
    if segment_s is None:
        return [(0, n)]
    step = int(round(float(segment_s) * fs))
    if step < 1:
        raise ValueError(f"segment_s = {segment_s}: shorter than one sample at {fs} Hz")
    return [(a, min(a + step, n)) for a in range(0, n, step)]


def apply(label, fn, segment_s, noisy, fs, run):
    """``fn`` over run ``run``'s samples, segment by segment; checked shape and values."""
    out = np.empty_like(noisy)
    for a, b in _segments(len(noisy), fs, segment_s):
        try:
            y = fn(noisy[a:b].copy(), fs)
        except Exception as e:
            raise ValueError(f"method {label}, run {run}: the function raised {type(e).__name__}: {e}") from e
        y = np.asarray(y, dtype=np.float64)
        if y.shape != (b - a, 6):
            raise ValueError(f"method {label}, run {run}: the function returned shape {y.shape}, expected ({b - a}, 6)")
        bad = np.argwhere(~np.isfinite(y))
        if len(bad):
            i, c = bad[0]
            raise ValueError(f"method {label}, run {run}: the function returned {y[i, c]} at sample {a + i}, column {CHANNELS[c]}")
        out[a:b] = y
    return out


def write_external(path, table, label, fn, segment_s, runs, n, fs):
    """The external file of ``fn`` over every run of ``table``, written a run at a time."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    writer = None
    try:
        for r in range(runs):
            noisy, fingerprint, t_s = run_arrays(table, r, n)
            y = apply(label, fn, segment_s, noisy, fs, r)
            cols = {"run": pa.array(np.full(n, r, dtype=np.int64)), "fingerprint": fingerprint, "t_s": t_s}
            cols.update({c: pa.array(y[:, i]) for i, c in enumerate(CHANNELS)})
            batch = pa.table(cols)
            if writer is None:
                writer = pq.ParquetWriter(path, batch.schema)
            writer.write_table(batch)
    finally:
        if writer is not None:
            writer.close()


def with_methods(scenario_path, files, out_path):
    """The scenario's text with one external ``[[method]]`` per ``(label, file)`` appended."""
    with open(scenario_path, encoding="utf-8") as f:
        text = f.read()
    for label, file in files:
        # JSON strings are TOML basic strings.
        text += f"\n[[method]]\nlabel = {json.dumps(label)}\nkind = \"external\"\npath = {json.dumps(os.path.abspath(file))}\n"
    with open(out_path, "w", encoding="utf-8") as f:
        f.write(text)


def benchmark(scenario_path, methods, runs, seed, jobs, run):
    """See ``insbench.benchmark``."""
    info = _insbench.scenario_info(os.fspath(scenario_path))
    runs = info["runs"] if runs is None else int(runs)
    fs, n = info["sample_rate_hz"], info["n_samples"]
    for label in methods:
        if label in info["methods"]:
            raise ValueError(f"method {label}: the scenario already has a method of that label")
    with tempfile.TemporaryDirectory(prefix="insbench-bench-") as tmp:
        table = noise_table(scenario_path, runs, seed, os.path.join(tmp, "noisy.parquet"))
        files = []
        for i, (label, entry) in enumerate(methods.items()):
            fn, segment_s = _entry(label, entry)
            path = os.path.join(tmp, f"external-{i}.parquet")
            write_external(path, table, label, fn, segment_s, runs, n, fs)
            files.append((label, path))
        del table
        scenario = os.path.join(tmp, os.path.basename(os.fspath(scenario_path)))
        with_methods(scenario_path, files, scenario)
        return run(scenario, runs=runs, seed=seed, jobs=jobs)
