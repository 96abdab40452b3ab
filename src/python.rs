//! Python bindings: the extension module `insbench._insbench` (docs/python.md).
//!
//! Thin by design: each function converts numpy arrays and keyword
//! parameters into what the library already takes (a `toml::Table` of the
//! method's `params`, exactly as a scenario holds it), so names, defaults,
//! validation and error messages are the library's own. Keyword handling and
//! array dtype/layout conversion live in `python/insbench/__init__.py`.
//! Computation runs without the GIL and inside `catch_unwind`, so a panic
//! becomes a `RuntimeError` instead of crossing into Python.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::denoise::fos::{Fos, FosTerm};
use crate::denoise::wavelet::Wavelet;
use crate::denoise::{self, Segmentation};
use crate::error::Error;
use crate::results::{RunOptions, Shard};
use crate::scenario::Scenario;

/// Why a call failed: a library error or a caught panic.
enum Failure {
    Lib(Error),
    Panic(String),
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        Failure::Lib(e)
    }
}

/// Map a failure to the exception the CLI's exit code corresponds to:
/// bad input (exit 2) is `ValueError`, file-system trouble `OSError`.
fn to_pyerr(f: Failure, prefix: &str) -> PyErr {
    match f {
        Failure::Lib(e) => {
            // As the CLI: bad input names its file already.
            let msg = if e.is_bad_input() {
                e.to_string()
            } else {
                format!("{prefix}{e}")
            };
            match e {
                Error::Io { .. } | Error::Unreadable { .. } => PyOSError::new_err(msg),
                Error::Parquet { .. } | Error::Internal(_) => PyRuntimeError::new_err(msg),
                _ => PyValueError::new_err(msg),
            }
        }
        Failure::Panic(m) => PyRuntimeError::new_err(format!("insbench internal error: {m}")),
    }
}

/// Run `f` without the GIL, turning a panic into a [`Failure`].
fn compute<T: Send>(
    py: Python<'_>,
    prefix: &str,
    f: impl FnOnce() -> Result<T, Failure> + Send,
) -> PyResult<T> {
    py.detach(|| match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let m = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "panic".to_string());
            Err(Failure::Panic(m))
        }
    })
    .map_err(|f| to_pyerr(f, prefix))
}

/// A Python value as a TOML value; `None` means "absent" (the default applies).
fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<Option<toml::Value>> {
    // numpy scalars and arrays become plain Python values first.
    let v = if v.hasattr("tolist")? && !v.is_instance_of::<PyList>() {
        v.call_method0("tolist")?
    } else {
        v.clone()
    };
    if v.is_none() {
        return Ok(None);
    }
    let value = if v.is_instance_of::<PyBool>() {
        toml::Value::Boolean(v.extract()?)
    } else if v.is_instance_of::<PyInt>() {
        let i: i64 = v.extract().map_err(|_| {
            PyValueError::new_err(format!("parameter `{key}`: integer {v} is out of range"))
        })?;
        toml::Value::Integer(i)
    } else if v.is_instance_of::<PyFloat>() {
        toml::Value::Float(v.extract()?)
    } else if v.is_instance_of::<PyString>() {
        toml::Value::String(v.extract()?)
    } else if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for item in v.try_iter()? {
            if let Some(x) = to_toml(&item?, key)? {
                out.push(x);
            }
        }
        toml::Value::Array(out)
    } else if let Ok(d) = v.cast::<PyDict>() {
        toml::Value::Table(to_table(d)?)
    } else {
        return Err(PyValueError::new_err(format!(
            "parameter `{key}`: unsupported type {}",
            v.get_type().name()?
        )));
    };
    Ok(Some(value))
}

/// Keyword parameters as the `params` table of a scenario's `[[method]]`.
fn to_table(d: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        if let Some(x) = to_toml(&v, &key)? {
            t.insert(key, x);
        }
    }
    Ok(t)
}

/// The samples of a 1-D float64 array, whatever its strides.
fn samples(y: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    y.as_array().to_vec()
}

/// One FOS term as the dict the Python API documents.
fn term_dict<'py>(py: Python<'py>, t: &FosTerm) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("freq_hz", t.freq_hz)?;
    d.set_item("amplitude", t.amplitude)?;
    d.set_item("phase_rad", t.phase_rad)?;
    d.set_item("cos_coef", t.cos_coef)?;
    d.set_item("sin_coef", t.sin_coef)?;
    d.set_item("mse_reduction", t.mse_reduction)?;
    d.set_item("synthesized", t.synthesized)?;
    Ok(d)
}

/// Recently used FOS de-noisers by parameter table: a `Fos` keeps its FFT plans
/// and sin/cos tables, which cost more than a search; the engine builds one per
/// method, and a Python loop over segments must not rebuild them on every call.
static FOS_CACHE: Mutex<Vec<(toml::Table, Fos)>> = Mutex::new(Vec::new());

/// The FOS de-noiser for `table`, from the cache when it was used recently.
fn cached_fos(table: &toml::Table) -> Result<Fos, Failure> {
    let mut cache = FOS_CACHE.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((_, f)) = cache.iter().find(|(t, _)| t == table) {
        return Ok(f.clone());
    }
    let f = Fos::from_table(table, "insbench.fos")?;
    if cache.len() >= 8 {
        cache.remove(0);
    }
    cache.push((table.clone(), f.clone()));
    Ok(f)
}

/// FOS on one segment: the synthesised signal and the selected terms.
#[pyfunction]
fn fos<'py>(
    py: Python<'py>,
    y: PyReadonlyArray1<'py, f64>,
    fs: f64,
    params: &Bound<'py, PyDict>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyList>)> {
    let table = to_table(params)?;
    let y = samples(&y);
    let fit = compute(py, "", move || Ok(cached_fos(&table)?.fit(&y, fs)?))?;
    let terms = PyList::empty(py);
    for t in &fit.report.terms {
        terms.append(term_dict(py, t)?)?;
    }
    Ok((PyArray1::from_vec(py, fit.synthesized), terms))
}

/// MATLAB-style `wden` on one signal.
#[pyfunction]
fn wden<'py>(
    py: Python<'py>,
    y: PyReadonlyArray1<'py, f64>,
    params: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let table = to_table(params)?;
    let y = samples(&y);
    let out = compute(py, "", move || {
        let w = Wavelet::from_table(&table, "insbench.wden")?;
        Ok(w.wden(&y)?.0)
    })?;
    Ok(PyArray1::from_vec(py, out))
}

/// Any method on a whole signal, segmented as the engine does.
#[pyfunction]
#[pyo3(name = "denoise")]
fn denoise_signal<'py>(
    py: Python<'py>,
    y: PyReadonlyArray1<'py, f64>,
    fs: f64,
    method: String,
    segmentation: &Bound<'py, PyDict>,
    params: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let seg = to_table(segmentation)?;
    let table = to_table(params)?;
    let y = samples(&y);
    let out = compute(py, "", move || {
        let ctx = format!("insbench.denoise: method `{method}`");
        let seg: Segmentation = denoise::params_from_table(&seg, &ctx).map_err(|e| match e {
            Error::InvalidParameter {
                context, message, ..
            } => Error::invalid(context, "segmentation", message),
            other => other,
        })?;
        seg.validate(&ctx)?;
        let d = denoise::build(&method, &table, &ctx)?;
        Ok(d.denoise(&y, fs, &seg)?.signal)
    })?;
    Ok(PyArray1::from_vec(py, out))
}

/// The Monte Carlo engine (`insbench run --no-report`); returns the results folder.
#[pyfunction]
#[pyo3(signature = (scenario, out, runs=None, seed=None, jobs=None))]
fn run(
    py: Python<'_>,
    scenario: PathBuf,
    out: PathBuf,
    runs: Option<usize>,
    seed: Option<u64>,
    jobs: Option<usize>,
) -> PyResult<String> {
    let prefix = format!("running {}: ", scenario.display());
    let opts = RunOptions {
        runs,
        seed,
        jobs,
        shard: Shard::ALL,
        out: Some(out),
        progress: false,
        fresh: false,
        ..Default::default()
    };
    let rep = compute(py, &prefix, move || {
        Ok(crate::results::run(&scenario, &opts)?)
    })?;
    Ok(rep.out.display().to_string())
}

/// The reference trajectory and error-free IMU (`insbench simulate`), written to `out_file`.
#[pyfunction]
fn simulate(py: Python<'_>, scenario: PathBuf, out_file: PathBuf) -> PyResult<usize> {
    compute(py, "", move || {
        let s = Scenario::load(&scenario)?;
        let r = s.reference()?;
        let t = crate::results::reference::reference_table(&r);
        t.write_parquet(&out_file)?;
        Ok(t.n_rows())
    })
}

/// The noisy IMU of the first `runs` runs (`insbench noise`), written to `out_file`, each
/// row stamped with its run's fingerprint; the number of rows.
#[pyfunction]
#[pyo3(signature = (scenario, out_file, runs, seed=None))]
fn noise(
    py: Python<'_>,
    scenario: PathBuf,
    out_file: PathBuf,
    runs: usize,
    seed: Option<u64>,
) -> PyResult<usize> {
    compute(py, "", move || {
        let text = std::fs::read_to_string(&scenario).map_err(|e| Error::read(&scenario, e))?;
        let mut s = Scenario::parse(&text, &scenario)?;
        if let Some(seed) = seed {
            s.seed = seed;
        }
        Ok(crate::results::noise::write_noisy(
            &s, &text, runs, &out_file,
        )?)
    })
}

/// A dataset (`insbench dataset`) written to `out`; its parts as dicts (split, variant,
/// setting, seed, runs, folder). `vary` maps dotted scenario keys to lists of values.
#[pyfunction]
#[pyo3(signature = (scenario, out, runs, split, vary, rows_per_file, jobs=None))]
#[allow(clippy::too_many_arguments)]
fn dataset<'py>(
    py: Python<'py>,
    scenario: PathBuf,
    out: PathBuf,
    runs: usize,
    split: [f64; 3],
    vary: &Bound<'py, PyDict>,
    rows_per_file: usize,
    jobs: Option<usize>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let mut axes = Vec::new();
    for (k, v) in vary.iter() {
        let key: String = k.extract()?;
        let values = match to_toml(&v, &key)? {
            Some(toml::Value::Array(a)) => a,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "vary `{key}`: expected a list of values"
                )));
            }
        };
        axes.push((key, values));
    }
    let opts = crate::results::dataset::DatasetOptions {
        runs,
        splits: split,
        vary: axes,
        rows_per_file,
        jobs,
    };
    let rep = compute(py, "", move || {
        Ok(crate::results::dataset::dataset(&scenario, &out, &opts)?)
    })?;
    rep.parts
        .iter()
        .map(|p| {
            let d = PyDict::new(py);
            d.set_item("split", p.split)?;
            d.set_item("variant", p.variant)?;
            d.set_item("setting", &p.setting)?;
            d.set_item("seed", p.seed)?;
            d.set_item("runs", p.runs)?;
            d.set_item("folder", p.dir.display().to_string())?;
            Ok(d)
        })
        .collect()
}

/// A recorded drive with GNSS outages (`insbench evaluate --no-report`): its tables
/// written to `out`; the number of outage rows.
#[pyfunction]
#[pyo3(signature = (config, out, jobs=None))]
fn evaluate(py: Python<'_>, config: PathBuf, out: PathBuf, jobs: Option<usize>) -> PyResult<usize> {
    compute(py, "", move || {
        let cfg = crate::realdata::EvalConfig::load(&config)?;
        let opts = crate::realdata::EvalOptions {
            threads: jobs,
            ..Default::default()
        };
        let ev = crate::realdata::evaluate(&cfg, &opts)?;
        crate::realdata::write(&ev, &out)?;
        Ok(ev.outages.n_rows())
    })
}

/// The text of a scenario shipped in the module (`scenarios/<name>.toml`).
#[pyfunction]
fn scenario_text(name: &str) -> PyResult<&'static str> {
    crate::scenario::shipped::shipped(name).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The names of the shipped scenarios.
#[pyfunction]
fn scenario_names() -> Vec<&'static str> {
    crate::scenario::shipped::SHIPPED
        .iter()
        .map(|(n, _)| *n)
        .collect()
}

/// What a caller of the engine needs of a scenario before running it: name, run count,
/// seed, sample rate and samples per run.
#[pyfunction]
fn scenario_info<'py>(py: Python<'py>, scenario: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let s = compute(py, "", move || Ok(Scenario::load(&scenario)?))?;
    let d = PyDict::new(py);
    d.set_item("name", &s.name)?;
    d.set_item("runs", s.evaluation.runs)?;
    d.set_item("seed", s.seed)?;
    d.set_item("sample_rate_hz", s.sample_rate_hz)?;
    d.set_item("n_samples", s.n_samples())?;
    let labels: Vec<&str> = s.methods.iter().map(|m| m.label.as_str()).collect();
    d.set_item("methods", labels)?;
    Ok(d)
}

/// The extension module `insbench._insbench`.
#[pymodule]
fn _insbench(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fos, m)?)?;
    m.add_function(wrap_pyfunction!(wden, m)?)?;
    m.add_function(wrap_pyfunction!(denoise_signal, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(noise, m)?)?;
    m.add_function(wrap_pyfunction!(dataset, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_text, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_names, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_info, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
