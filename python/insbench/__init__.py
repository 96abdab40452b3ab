"""insbench from Python: FOS, wavelet and the Monte Carlo engine (docs/python.md).

Arrays go in as anything numpy can turn into a 1-D float array (float32 or
float64, C or F order, strided views) and come out as float64 arrays. Keyword
parameters have the names and defaults of the TOML ``params`` of a scenario's
``[[method]]``. Bad input raises ``ValueError`` with the CLI's message.
"""

import os
import tempfile

import numpy as np

from . import _external, _insbench

__all__ = ["fos", "wden", "denoise", "run", "simulate", "noise", "benchmark", "dataset", "evaluate", "scenario", "scenarios"]
__version__ = _insbench.__version__

_TABLES = ("runs", "summary", "outages")


def _signal(y):
    a = np.ascontiguousarray(y, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"y: expected a 1-D array of samples, got shape {a.shape}")
    return a


def fos(y, fs, **params):
    """FOS on one segment; returns ``(y_hat, terms)``, ``terms`` a list of dicts.

    ``band_hz`` is required, as in a scenario; other parameters default as there.
    """
    return _insbench.fos(_signal(y), float(fs), params)


def wden(y, wavelet="db3", level=6, threshold="rigrsure", mode="soft", rescaling="one", unit_scale=1.0):
    """MATLAB-style ``wden`` (SURE/universal thresholds, Daubechies wavelets); returns ``y_hat``."""
    params = dict(wavelet=wavelet, level=level, threshold=threshold, mode=mode,
                  rescaling=rescaling, unit_scale=unit_scale)
    return _insbench.wden(_signal(y), params)


def denoise(y, fs, method="fos", segment_s=None, overlap_s=0.0, last="auto", **params):
    """De-noise a whole signal with ``method``, segment by segment as the engine does."""
    seg = dict(segment_s=segment_s, overlap_s=overlap_s, last=last)
    return _insbench.denoise(_signal(y), float(fs), str(method), seg, params)


def _read(path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    # The engine writes no outages.parquet for a scenario without outage windows.
    if not os.path.exists(path):
        return pa.table({})
    return pq.read_table(path, memory_map=False)


def run(scenario_path, runs=None, seed=None, out=None, jobs=None):
    """Run the Monte Carlo evaluation (as ``insbench run --no-report``).

    Returns ``{"runs", "summary", "outages"}`` as ``pyarrow.Table`` (``outages``
    empty when the scenario has no outage windows). With
    ``out=None`` the results go to a temporary folder that is removed;
    otherwise to ``out``, resuming earlier results there as the CLI does.
    """
    if out is not None:
        d = _insbench.run(os.fspath(scenario_path), os.fspath(out), runs, seed, jobs)
        return {name: _read(os.path.join(d, f"{name}.parquet")) for name in _TABLES}
    with tempfile.TemporaryDirectory(prefix="insbench-") as tmp:
        d = _insbench.run(os.fspath(scenario_path), tmp, runs, seed, jobs)
        return {name: _read(os.path.join(d, f"{name}.parquet")) for name in _TABLES}


def simulate(scenario_path):
    """Reference trajectory and error-free IMU (``insbench simulate``) as a ``pyarrow.Table``."""
    with tempfile.TemporaryDirectory(prefix="insbench-") as tmp:
        path = os.path.join(tmp, "reference.parquet")
        _insbench.simulate(os.fspath(scenario_path), path)
        return _read(path)


def noise(scenario_path, runs=1, seed=None, table=False):
    """The noisy IMU of the first ``runs`` runs (``insbench noise``).

    Returns ``{"imu": ndarray[runs, n, 6], "t_s": ndarray[n], "fingerprint": [str per run],
    "fs": Hz}`` (channels in SI, the order of ``CHANNELS``), or with ``table=True`` the
    ``pyarrow.Table`` of ``noisy.parquet`` (one row per sample, for large data).
    """
    with tempfile.TemporaryDirectory(prefix="insbench-") as tmp:
        t = _external.noise_table(scenario_path, runs, seed, os.path.join(tmp, "noisy.parquet"))
    if table:
        return t
    info = _insbench.scenario_info(os.fspath(scenario_path))
    n = info["n_samples"]
    parts = [_external.run_arrays(t, r, n) for r in range(runs)]
    return {
        "imu": np.stack([p[0] for p in parts]),
        "t_s": parts[0][2].to_numpy() if parts else np.empty(0),
        "fingerprint": [p[1][0].as_py() for p in parts],
        "fs": info["sample_rate_hz"],
    }


CHANNELS = _external.CHANNELS


def benchmark(scenario_path, methods, runs=None, seed=None, jobs=None):
    """Score Python de-noisers paired with the scenario's own methods on the same runs.

    ``methods`` maps a label to ``fn(noisy: ndarray[n, 6], fs) -> ndarray[n, 6]``
    (channels in SI, the order of ``CHANNELS``), called once per run, or to
    ``{"fn": fn, "segment_s": s}``, called once per consecutive ``s``-second segment (the
    last takes what remains). Each becomes a ``kind = "external"`` method of a copy of
    the scenario, run by the engine. Returns the tables of :func:`run`. An exception, a
    wrong shape or a non-finite value from ``fn`` raises ``ValueError`` naming the run.
    """
    return _external.benchmark(scenario_path, methods, runs, seed, jobs, run)


def dataset(scenario_path, runs=10, out=None, split=(0.8, 0.1, 0.1), vary=None, rows_per_file=1_000_000, jobs=None):
    """Training data for learned de-noisers (``insbench dataset``, docs/dataset.md).

    ``vary`` maps dotted scenario keys to lists of values (every combination is a
    variant, e.g. ``{"imu.profile": ["tg6000", "crossbow"]}``). Returns
    ``{"train", "validation", "test"}``, each ``{"imu": pyarrow.Table, "errors":
    pyarrow.Table, "parts": [dict]}`` over its variants (a ``variant`` column tells them
    apart); a part's ``folder`` holds its ``scenario.toml``, to score a de-noised copy
    of its ``imu/`` as ``kind = "external"``. With ``out=None`` the files go to a
    temporary folder that is removed (the tables are read first); with ``out`` they stay.
    """
    def read(folder):
        import pyarrow as pa
        import pyarrow.parquet as pq

        parts = sorted(os.listdir(folder))
        tables = [pq.read_table(os.path.join(folder, p), memory_map=False) for p in parts if p.endswith(".parquet")]
        return pa.concat_tables(tables)

    def collect(d):
        import pyarrow as pa

        parts = _insbench.dataset(os.fspath(scenario_path), os.fspath(d), int(runs), [float(x) for x in split],
                                  dict(vary or {}), int(rows_per_file), jobs)
        out_ = {}
        for name in ("train", "validation", "test"):
            mine = [p for p in parts if p["split"] == name]
            if not mine:
                continue
            imu = pa.concat_tables([read(os.path.join(p["folder"], "imu")) for p in mine])
            errors = pa.concat_tables([
                _read(os.path.join(p["folder"], "errors.parquet")).append_column(
                    "variant", pa.array([p["variant"]] * p["runs"] * 6)) for p in mine])
            out_[name] = {"imu": imu, "errors": errors, "parts": mine}
        return out_

    if out is not None:
        return collect(out)
    with tempfile.TemporaryDirectory(prefix="insbench-") as tmp:
        return collect(os.path.join(tmp, "dataset"))


def evaluate(config_path, out=None, jobs=None):
    """A recorded drive with GNSS outages (``insbench evaluate --no-report``).

    Returns ``{"outages", "runs", "errors"}`` as pyarrow tables. A ``kind = "external"``
    method's ``path`` is a de-noised copy of the log in the log's own columns and units
    (docs/external.md).
    """
    def collect(d):
        _insbench.evaluate(os.fspath(config_path), os.fspath(d), jobs)
        return {name: _read(os.path.join(d, f"{name}.parquet")) for name in ("outages", "runs", "errors")}

    if out is not None:
        return collect(out)
    with tempfile.TemporaryDirectory(prefix="insbench-") as tmp:
        return collect(tmp)


def scenarios():
    """The names of the scenarios shipped in the package (those of ``scenarios/``, sweeps aside)."""
    return list(_insbench.scenario_names())


def scenario(name):
    """The path of shipped scenario ``name`` (e.g. ``"paper-120s"``), for any function here.

    The text is compiled into the package and written once per version into the
    temporary folder, so it works outside the repository; an unknown name raises
    ``ValueError`` listing the shipped ones.
    """
    text = _insbench.scenario_text(str(name))
    stem = str(name)[:-5] if str(name).endswith(".toml") else str(name)
    d = os.path.join(tempfile.gettempdir(), f"insbench-{__version__}-scenarios")
    os.makedirs(d, exist_ok=True)
    path = os.path.join(d, f"{stem}.toml")
    try:
        with open(path, encoding="utf-8") as f:
            if f.read() == text:
                return path
    except OSError:
        pass
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)
    return path
