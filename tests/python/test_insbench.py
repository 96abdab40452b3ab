"""The Python package against the CLI on the same input (docs/python.md).

The CLI binary comes from INSBENCH_BIN (scripts/test sets it) or
target/debug/insbench; a missing binary fails the tests rather than skipping.
"""

import os
import subprocess
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import insbench

ROOT = Path(__file__).resolve().parents[2]
AXES = ["gyro_x_radps", "gyro_y_radps", "gyro_z_radps", "acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]
FS = 75.0
TABLE2 = dict(band_hz=[0.0, 0.6], resolution=8, outside_band=True, constant="first", max_terms=6,
              white_noise_test=True, acceptance_fraction=0.04, synthesis_hz=[0.0, 0.6],
              iterative_passes=2)

# label, kind, params (TOML inline table), the same as Python keywords
METHODS = [
    ("FOS", "fos", TABLE2),
    ("WDN", "wavelet", dict(wavelet="db3", level=6, threshold="rigrsure", mode="soft", rescaling="one")),
    ("BW", "butterworth", dict(order=4, cutoff_hz=2.0)),
    ("MA", "moving_average", dict(window_s=0.5)),
]


@pytest.fixture(scope="module")
def cli():
    exe = Path(os.environ.get("INSBENCH_BIN", ROOT / "target" / "debug" / "insbench"))
    if not exe.is_file():
        pytest.fail(f"insbench CLI not found at {exe}; build it with `cargo build` or set INSBENCH_BIN")
    return exe


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return f'"{v}"'
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


def inline(params):
    return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in params.items()) + " }"


def signal(n, seed, fs=FS):
    """A motion-like signal: slow sinusoids plus white noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    return 0.3 * np.sin(2 * np.pi * 0.05 * t + 0.4) + 0.1 * np.cos(2 * np.pi * 0.3 * t) + 0.2 * rng.standard_normal(n)


def bits(a):
    return np.asarray(a, dtype=np.float64).view(np.uint64)


def assert_same_bits(a, b):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape
    diff = np.flatnonzero(bits(a) != bits(b))
    assert diff.size == 0, f"{diff.size} samples differ, first at {diff[:3]}: {a[diff[:3]]} vs {b[diff[:3]]}"


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """A 32 s IMU log at 75 Hz (segments of 1125, 1125 and a merged 150) and its config."""
    d = tmp_path_factory.mktemp("log")
    n = 2400
    t = np.arange(n) / FS
    cols = [signal(n, k) for k in range(6)]
    lines = ["t_s," + ",".join(AXES)]
    for i in range(n):
        lines.append(",".join(repr(float(x)) for x in [t[i]] + [c[i] for c in cols]))
    (d / "log.csv").write_text("\n".join(lines) + "\n")
    cfg = []
    for label, kind, params in METHODS:
        cfg.append(f'[[method]]\nlabel = "{label}"\nkind = "{kind}"\n'
                   f"segmentation = {{ segment_s = 15.0 }}\nparams = {inline(params)}\n")
    (d / "c.toml").write_text("\n".join(cfg))
    return d


def read_csv_log(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    t = data[:, 0]
    # The sample rate as the CLI derives it: 1 / median time step.
    steps = np.diff(t)
    dt = np.sort(steps)[len(steps) // 2]
    return 1.0 / dt, data[:, 1:]


@pytest.mark.parametrize("label,kind,params", METHODS, ids=[m[0] for m in METHODS])
def test_denoise_equals_cli_bit_for_bit(cli, log, tmp_path, label, kind, params):
    out = tmp_path / "out.parquet"
    subprocess.run([cli, "denoise", "--method", label, "--config", log / "c.toml", log / "log.csv", "-o", out],
                   check=True, capture_output=True)
    want = pq.read_table(out)
    fs, data = read_csv_log(log / "log.csv")
    for j, axis in enumerate(AXES):
        got = insbench.denoise(data[:, j], fs, method=kind, segment_s=15.0, **params)
        assert_same_bits(got, want.column(axis).to_numpy())
        assert not np.array_equal(got, data[:, j]), "the method changed nothing"


def test_fos_terms_and_output():
    y = signal(1125, 3)
    y_hat, terms = insbench.fos(y, FS, **TABLE2)
    assert isinstance(y_hat, np.ndarray) and y_hat.dtype == np.float64 and y_hat.shape == y.shape
    assert terms, "no term selected"
    keys = {"freq_hz", "amplitude", "phase_rad", "cos_coef", "sin_coef", "mse_reduction", "synthesized"}
    assert all(set(t) == keys for t in terms)
    # The 0.05 Hz sinusoid (amplitude 0.3) is in the band: FOS must find it near 0.05 Hz.
    sines = [t for t in terms if t["freq_hz"] > 0 and t["synthesized"]]
    best = max(sines, key=lambda t: t["amplitude"])
    assert abs(best["freq_hz"] - 0.05) < 75 / (1125 * 8) * 2
    assert abs(best["amplitude"] - 0.3) < 0.05
    # One segment with no segmentation is exactly what the engine computes.
    assert_same_bits(y_hat, insbench.denoise(y, FS, method="fos", **TABLE2))


def test_wden_defaults_are_the_paper_table1():
    y = signal(1125, 4)
    a = insbench.wden(y)
    b = insbench.denoise(y, FS, method="wavelet", wavelet="db3", level=6)
    assert_same_bits(a, b)
    assert not np.array_equal(a, y)
    assert_same_bits(insbench.wden(y, wavelet="db1", level="max", mode="hard"),
                     insbench.denoise(y, FS, method="wavelet", wavelet="db1", level="max", mode="hard"))


def layouts(y):
    """The same samples as float64 in several memory layouts."""
    m = np.stack([y, -y, 2 * y])
    c, f = np.ascontiguousarray(m), np.asfortranarray(m)
    padded = np.empty(2 * len(y))
    padded[::2] = y
    rev = y[::-1].copy()[::-1]
    return {"C row": c[0], "F row (strided)": f[0], "F column-major 2nd row": -f[1],
            "step 2 view": padded[::2], "negative stride": rev, "list": list(y)}


@pytest.mark.parametrize("fn", ["fos", "wden", "denoise"])
def test_layouts_and_dtypes(fn):
    y = signal(1125, 5)
    call = {"fos": lambda v: insbench.fos(v, FS, **TABLE2)[0],
            "wden": lambda v: insbench.wden(v),
            "denoise": lambda v: insbench.denoise(v, FS, method="fos", segment_s=5.0, **TABLE2)}[fn]
    want = call(y)
    for name, v in layouts(y).items():
        assert_same_bits(call(v), want), name
    y32 = y.astype(np.float32)
    assert_same_bits(call(y32), call(y32.astype(np.float64)))
    for m in (np.ascontiguousarray(np.stack([y32, y32]).T), np.asfortranarray(np.stack([y32, y32]))):
        assert_same_bits(call(m[:, 1] if m.shape[1] == 2 else m[1]), call(y32.astype(np.float64)))


def test_numpy_parameters_are_accepted():
    y = signal(1125, 6)
    a = insbench.fos(y, np.float32(75.0), band_hz=np.array([0.0, 0.6]), max_terms=np.int64(6))[0]
    assert_same_bits(a, insbench.fos(y, 75.0, band_hz=[0.0, 0.6], max_terms=6)[0])


def cli_error(cli, args):
    r = subprocess.run([cli, *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    return r.stderr.strip().removeprefix("error: ")


def tail(msg):
    """The message from the field name on: the context (file or function) differs by design."""
    return msg[msg.index("field"):]


@pytest.mark.parametrize("kind,params", [
    ("fos", dict(band_hz=[0.0, 0.6], resolution=0)),
    ("fos", dict(band_hz=[0.6, 0.1])),
    ("fos", dict(band_hz=[0.0, 0.6], acceptance_fraction=1.5)),
    ("wavelet", dict(wavelet="db99", level=6)),
    ("wavelet", dict(wavelet="db3", level=6, threshold="minimaxi")),
    ("butterworth", dict(order=4, cutoff_hz=-1.0)),
])
def test_bad_parameter_raises_value_error_with_the_cli_message(cli, log, tmp_path, kind, params):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(f'[[method]]\nlabel = "X"\nkind = "{kind}"\nparams = {inline(params)}\n')
    want = cli_error(cli, ["denoise", "--method", "X", "--config", cfg, log / "log.csv", "-o", tmp_path / "o.csv"])
    with pytest.raises(ValueError) as e:
        insbench.denoise(signal(1125, 1), FS, method=kind, **params)
    assert tail(str(e.value)) == tail(want)


def test_other_bad_input_raises_value_error():
    y = signal(1125, 1)
    with pytest.raises(ValueError, match="unknown field `bandwidth`"):
        insbench.fos(y, FS, band_hz=[0.0, 0.6], bandwidth=3)
    with pytest.raises(ValueError, match="missing field `band_hz`"):
        insbench.fos(y, FS)
    with pytest.raises(ValueError, match="level 12 exceeds the maximum"):
        insbench.wden(y, level=12)
    with pytest.raises(ValueError, match="unknown method `kalman`"):
        insbench.denoise(y, FS, method="kalman")
    with pytest.raises(ValueError, match="segmentation.overlap_s"):
        insbench.denoise(y, FS, method="fos", segment_s=2.0, overlap_s=1.5, band_hz=[0.0, 0.6])
    with pytest.raises(ValueError, match="sample 7 of the segment is not finite"):
        insbench.denoise(np.where(np.arange(1125) == 7, np.nan, y), FS, method="wavelet", wavelet="db3", level=6)
    with pytest.raises(ValueError, match="sampling rate must be positive"):
        insbench.fos(y, -1.0, band_hz=[0.0, 0.6])
    with pytest.raises(ValueError, match="1-D"):
        insbench.wden(np.stack([y, y]))
    with pytest.raises(ValueError, match="unsupported type"):
        insbench.fos(y, FS, band_hz=[0.0, 0.6], resolution=object())


SCENARIO = """
name = "small"
sample_rate_hz = 50.0
duration_s = 20.0
seed = 7

[initial]
lat_deg = 44.23
lon_deg = -76.49
height_m = 90.0
speed_mps = 10.0
azimuth_deg = 30.0
pitch_deg = 0.0
roll_deg = 0.0

[[motion.forward_accel]]
start_s = 1.0
duration_s = 8.0
amplitude_mps2 = 1.0
frequency_hz = 0.0625
window = "hann"

[[motion.yaw_rate]]
start_s = 8.0
duration_s = 8.0
amplitude_deg_s = 10.0
frequency_hz = 0.0625
window = "hann"

[imu]
profile = "tg6000"

[evaluation]
runs = 3
chunk_runs = 2
series_runs = [0]
outages = [{ start_s = 5.0, duration_s = 10.0 }]

[[method]]
label = "NSY"
kind = "raw"

[[method]]
label = "FOS"
kind = "fos"
segmentation = { segment_s = 10.0 }
params = { band_hz = [0.0, 0.6], iterative_passes = 1 }

[[method]]
label = "WDN"
kind = "wavelet"
segmentation = { segment_s = 10.0 }
params = { wavelet = "db3", level = 4 }
"""


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    p = tmp_path_factory.mktemp("scn") / "small.toml"
    p.write_text(SCENARIO)
    return p


def test_run_equals_cli_byte_for_byte(cli, scenario, tmp_path):
    a, b = tmp_path / "cli", tmp_path / "py"
    subprocess.run([cli, "run", scenario, "--runs", "2", "--seed", "11", "--out", a, "--no-report"],
                   check=True, capture_output=True)
    tables = insbench.run(scenario, runs=2, seed=11, out=b)
    assert set(tables) == {"runs", "summary", "outages"}
    for name, table in tables.items():
        assert (a / f"{name}.parquet").read_bytes() == (b / f"{name}.parquet").read_bytes(), name
        assert table.equals(pq.read_table(a / f"{name}.parquet")), name
    assert tables["runs"].num_rows == 2 * 3
    assert set(tables["runs"].column("seed").to_pylist()) == {11}
    # Without `out` the results come from a temporary folder: the same tables.
    tmp = insbench.run(scenario, runs=2, seed=11)
    for name, table in tmp.items():
        assert table.equals(tables[name]), name


def test_simulate_equals_cli(cli, scenario, tmp_path):
    subprocess.run([cli, "simulate", scenario, "--out", tmp_path], check=True, capture_output=True)
    t = insbench.simulate(scenario)
    assert t.equals(pq.read_table(tmp_path / "reference.parquet"))


def test_bad_scenario_raises_value_error_with_the_cli_message(cli, tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(SCENARIO.replace('window = "hann"', 'window = "hamming"', 1))
    want = cli_error(cli, ["run", p, "--out", tmp_path / "o", "--no-report"])
    with pytest.raises(ValueError) as e:
        insbench.run(p, out=tmp_path / "o2")
    assert str(e.value) == want
    with pytest.raises(ValueError) as e:
        insbench.simulate(p)
    assert want.endswith(str(e.value))
    with pytest.raises(OSError):
        insbench.simulate(tmp_path / "missing.toml")


def metric_bits(runs, method):
    """Every numeric cell of ``method``'s rows of a runs table, as bits, in run order."""
    rows = [r for r in runs.to_pylist() if r["method"] == method]
    rows.sort(key=lambda r: r["run"])
    return [{k: v for k, v in r.items() if isinstance(v, float) and k != "method"} for r in rows]


def test_noise_equals_cli_and_has_one_fingerprint_per_run(cli, scenario, tmp_path):
    subprocess.run([cli, "noise", scenario, "--runs", "2", "--out", tmp_path], check=True, capture_output=True)
    t = insbench.noise(scenario, runs=2, table=True)
    assert t.equals(pq.read_table(tmp_path / "noisy.parquet"))
    d = insbench.noise(scenario, runs=2)
    assert d["imu"].shape == (2, 1000, 6) and d["fs"] == 50.0
    assert len(set(d["fingerprint"])) == 2
    assert_same_bits(d["imu"][1][:, 3], t.column("acc_x_mps2").to_numpy()[1000:])


def test_benchmark_of_the_identity_is_nsy_bit_for_bit(scenario):
    tables = insbench.benchmark(scenario, {"MINE": lambda y, fs: y}, runs=2)
    runs = tables["runs"]
    assert set(runs.column("method").to_pylist()) == {"NSY", "FOS", "WDN", "MINE"}
    nsy, mine = metric_bits(runs, "NSY"), metric_bits(runs, "MINE")
    assert len(nsy) == 2 and len(nsy[0]) > 10
    assert [{k: bits(np.array([v])) for k, v in r.items()} for r in nsy] == \
           [{k: bits(np.array([v])) for k, v in r.items()} for r in mine]
    # Per segment, the identity is still the identity.
    seg = insbench.benchmark(scenario, {"MINE": {"fn": lambda y, fs: y, "segment_s": 7.0}}, runs=2)["runs"]
    assert metric_bits(seg, "MINE") == metric_bits(runs, "MINE")


def test_benchmark_of_a_smoother_changes_the_errors(scenario):
    def smooth(y, fs):
        k = np.ones(5) / 5
        return np.column_stack([np.convolve(y[:, c], k, mode="same") for c in range(6)])

    runs = insbench.benchmark(scenario, {"MA5": smooth}, runs=2)["runs"]
    assert metric_bits(runs, "MA5") != metric_bits(runs, "NSY")


def test_benchmark_names_the_run_of_a_failing_function(scenario):
    def fails_on_run_1(y, fs, calls=[]):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("boom")
        return y

    with pytest.raises(ValueError, match=r"method MINE, run 1: the function raised RuntimeError: boom"):
        insbench.benchmark(scenario, {"MINE": fails_on_run_1}, runs=2)
    with pytest.raises(ValueError, match=r"method MINE, run 0: the function returned shape \(1000, 5\), expected \(1000, 6\)"):
        insbench.benchmark(scenario, {"MINE": lambda y, fs: y[:, :5]}, runs=2)
    with pytest.raises(ValueError, match=r"run 0: the function returned nan at sample 0, column gyro_x_radps"):
        insbench.benchmark(scenario, {"MINE": lambda y, fs: y * np.nan}, runs=2)
    with pytest.raises(ValueError, match=r"already has a method of that label"):
        insbench.benchmark(scenario, {"FOS": lambda y, fs: y}, runs=2)


def test_dataset_equals_cli_byte_for_byte(cli, scenario, tmp_path):
    a, b = tmp_path / "cli", tmp_path / "py"
    subprocess.run([cli, "dataset", scenario, "--runs", "5", "--split", "0.6,0.2,0.2",
                    "--vary", "imu.white_noise_scale=1,3", "--out", a], check=True, capture_output=True)
    d = insbench.dataset(scenario, runs=5, split=(0.6, 0.2, 0.2), vary={"imu.white_noise_scale": [1, 3]}, out=b)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) > 10
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    train = d["train"]["imu"]
    assert train.num_rows == 3 * 2 * 1000
    assert set(train.column("variant").to_pylist()) == {0, 1}
    assert "true_acc_z_mps2" in train.column_names and "azimuth_rad" in train.column_names
    assert d["test"]["errors"].num_rows == 1 * 2 * 6
    # Without `out`, the same tables from a folder that is gone.
    tmp = insbench.dataset(scenario, runs=5, split=(0.6, 0.2, 0.2), vary={"imu.white_noise_scale": [1, 3]})
    assert tmp["train"]["imu"].equals(train)


def test_the_learning_example_runs_and_scores_every_method():
    import sys
    example = Path(__file__).resolve().parents[2] / "examples" / "learn_fir.py"
    out = subprocess.run([sys.executable, example, "--runs", "5"], check=True, capture_output=True, text=True).stdout
    for line in ("imu.profile=tg6000 FIR1", "imu.profile=crossbow FOS", "Recorded drive"):
        assert line in out, out
    drive = out.split("Recorded drive")[1]
    for m in ("NSY", "WDN", "FOS", "FIR", "FIR1"):
        assert f"  {m} " in drive, out


def test_denoise_with_the_wavelet_defaults_is_wden_per_segment():
    y = signal(3 * 1125, 5)
    out = insbench.denoise(y, 75.0, method="wavelet", segment_s=15.0)
    by_hand = np.concatenate([insbench.wden(y[i:i + 1125]) for i in range(0, len(y), 1125)])
    assert_same_bits(out, by_hand)


def test_shipped_scenarios_are_the_repository_files():
    root = Path(__file__).resolve().parents[2] / "scenarios"
    names = insbench.scenarios()
    assert "paper-120s" in names and not any(n.startswith("sweep-") for n in names)
    for n in names:
        assert Path(insbench.scenario(n)).read_text() == (root / f"{n}.toml").read_text(), n
    with pytest.raises(ValueError, match="shipped: paper-120s"):
        insbench.scenario("paper")
