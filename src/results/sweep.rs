//! Parameter sweeps: a grid over method parameters (and scenario-level
//! settings) evaluated on the same seeded noise, written as one Parquet table.
//!
//! Method variants of one scenario-level combination run as methods of one
//! generated scenario, so every variant sees the same noise realisation in
//! each run (paired comparison). Each combination's scenario is written
//! beside its results, so any row of the table can be re-run alone.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::seeds::{SEED_MEDIAN_MAX, SEED_MEDIAN_MIN, SEEDS};
use super::{RunOptions, run};
use crate::error::{Error, Result, describe_toml_error};
use crate::io::atomic::write_string;
use crate::io::{Column, Table};
use crate::metrics::registry::{
    IMP_MAX_HORIZ, IMP_MEAN_HORIZ, IMP_RMSE_GYRO_Z, MAX_ATT, MAX_HEADING, MAX_HORIZ, MAX_PITCH,
    MAX_ROLL, MEAN_HORIZ,
};

/// Where a swept value is written in a method entry.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Scope {
    /// Only the shared `params` table: per-axis overrides stay.
    #[default]
    Shared,
    /// `params` and every `axes.<axis>` table that sets the key.
    All,
}

/// One swept parameter.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Vary {
    /// Label of the method to vary; absent = a scenario-level setting (dotted path).
    #[serde(default)]
    pub method: Option<String>,
    /// Parameter name (`segment_s` sets the segmentation), or a dotted scenario path.
    pub param: String,
    /// Values to try.
    pub values: Vec<toml::Value>,
    /// Where a method value is written.
    #[serde(default)]
    pub scope: Scope,
}

/// A sweep file.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// Base scenario, relative to the sweep file.
    pub scenario: PathBuf,
    /// Monte Carlo runs per combination.
    pub runs: usize,
    /// Master seed (default: the scenario's).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Master seeds per combination, pooled (default 1): the seed, then the next ones.
    #[serde(default)]
    pub seeds: Option<usize>,
    /// The grid.
    #[serde(rename = "vary")]
    pub vary: Vec<Vary>,
}

/// A varied value as written in settings: text bare, anything else as TOML.
pub(crate) fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// All combinations of the given axes (cartesian product, first axis slowest).
fn product<'a>(axes: &[&'a Vary]) -> Vec<Vec<(&'a Vary, &'a toml::Value)>> {
    let mut out: Vec<Vec<(&Vary, &toml::Value)>> = vec![Vec::new()];
    for v in axes {
        out = out
            .into_iter()
            .flat_map(|combo| {
                v.values.iter().map(move |x| {
                    let mut c = combo.clone();
                    c.push((*v, x));
                    c
                })
            })
            .collect();
    }
    out
}

/// Set the dotted key `path` of a scenario table to `value` (tables made on the way).
pub(crate) fn set_path(
    table: &mut toml::Table,
    path: &str,
    value: toml::Value,
    ctx: &str,
) -> Result<()> {
    let mut parts: Vec<&str> = path.split('.').collect();
    let last = parts.pop().expect("split yields one part");
    let mut t = table;
    for p in parts {
        t = t
            .entry(p)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| Error::invalid(ctx, path, format!("`{p}` is not a table")))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// Prefix of a combination's results folder in a sweep's folder (`combo-000`, …).
pub const COMBO_PREFIX: &str = "combo-";
/// `sweep.parquet`: whether the row is its combination's baseline (the map leaves it out).
pub const BASELINE: &str = "baseline";
/// `sweep.parquet`: median max horizontal error, m.
pub const MEDIAN_MAX: &str = "median_max_horiz_err_m";
/// `sweep.parquet`: median mean horizontal error, m.
pub const MEDIAN_MEAN: &str = "median_mean_horiz_err_m";
/// `sweep.parquet`: median improvement of the max horizontal error over the baseline, %.
pub const MEDIAN_IMP_MAX: &str = "median_improvement_max_horiz_pct";
/// `sweep.parquet`: median improvement of the mean horizontal error over the baseline, %.
pub const MEDIAN_IMP_MEAN: &str = "median_improvement_mean_horiz_pct";
/// `sweep.parquet`: paired win rate of the max horizontal error against the baseline.
pub const WIN_MAX: &str = "win_rate_vs_baseline_max_horiz";
/// `sweep.parquet`: the smallest per-seed median improvement of the max error, % (null
/// for one seed).
pub const SEED_MIN_IMP_MAX: &str = "seed_min_improvement_max_horiz_pct";
/// `sweep.parquet`: the largest per-seed median improvement of the max error, %.
pub const SEED_MAX_IMP_MAX: &str = "seed_max_improvement_max_horiz_pct";
/// `sweep.parquet`: paired win rate of the mean horizontal error against the baseline.
pub const WIN_MEAN: &str = "win_rate_vs_baseline_mean_horiz";

/// What a sweep produced.
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// The sweep table (also written as sweep.parquet).
    pub table: Table,
}

/// A base scenario a combination starts from: the sweep's own, or one value of
/// a `param = "scenario"` axis (a file, or `{ file, set, name }`).
#[derive(Debug, Clone)]
struct Base {
    name: String,
    path: PathBuf,
    table: toml::Table,
}

/// Variant label → (method label, its varied parameters as `k=v k=v`).
type VariantMap = BTreeMap<String, (String, String)>;

/// One scenario-level combination, fully built and validated before anything is written.
struct Combo {
    dir: PathBuf,
    scenario_path: PathBuf,
    body: String,
    setting: String,
    variant_of: VariantMap,
    baseline: String,
}

/// Keys of a `[[method]]` table that a method-level vary sets outside `params`.
fn method_key_path(param: &str) -> Option<&'static str> {
    match param {
        "segment_s" => Some("segmentation.segment_s"),
        "compensate" => Some("compensate"),
        _ => None,
    }
}

fn read_toml(path: &Path) -> Result<toml::Table> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
    toml::from_str(&text).map_err(|e| Error::Config {
        file: path.to_path_buf(),
        message: describe_toml_error(&text, &e),
    })
}

fn label(m: &toml::Table) -> String {
    m.get("label")
        .and_then(|l| l.as_str())
        .unwrap_or("")
        .to_string()
}

fn methods_of(scen: &toml::Table) -> Vec<toml::Table> {
    scen.get("method")
        .and_then(|m| m.as_array())
        .map(|a| a.iter().filter_map(|x| x.as_table().cloned()).collect())
        .unwrap_or_default()
}

/// Read and check a sweep file and every scenario it generates; writes nothing.
pub fn check(path: &Path) -> Result<()> {
    let cfg = load_config(path)?;
    plan(&cfg, path, Path::new("sweep-check")).map(|_| ())
}

fn load_config(path: &Path) -> Result<SweepConfig> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
    let cfg: SweepConfig = toml::from_str(&text).map_err(|e| Error::Config {
        file: path.to_path_buf(),
        message: describe_toml_error(&text, &e),
    })?;
    let ctx = path.display().to_string();
    if cfg.runs == 0 {
        return Err(Error::invalid(&ctx, "runs", "must be at least 1"));
    }
    for (i, v) in cfg.vary.iter().enumerate() {
        if v.values.is_empty() {
            return Err(Error::invalid(
                &ctx,
                format!("vary[{i}].values"),
                "is empty",
            ));
        }
        if v.param == "scenario" && v.method.is_some() {
            return Err(Error::invalid(
                &ctx,
                format!("vary[{i}].param"),
                "`scenario` is a scenario-level axis: remove `method`",
            ));
        }
    }
    Ok(cfg)
}

/// One value of a `scenario` axis: a file name, or a table `{ file, set, name }`.
fn base_of(v: &toml::Value, dir: &Path, ctx: &str, field: &str) -> Result<Base> {
    let bad = |msg: &str| Error::invalid(ctx, field, msg.to_string());
    let (file, set, name) = match v {
        toml::Value::String(f) => (f.clone(), toml::Table::new(), None),
        toml::Value::Table(t) => {
            for k in t.keys() {
                if !["file", "set", "name"].contains(&k.as_str()) {
                    return Err(bad(&format!("unknown key `{k}`; expected file, set, name")));
                }
            }
            let file = t
                .get("file")
                .and_then(|f| f.as_str())
                .ok_or_else(|| bad("a table value needs `file = \"...\"`"))?;
            let set = match t.get("set") {
                None => toml::Table::new(),
                Some(toml::Value::Table(s)) => s.clone(),
                Some(_) => return Err(bad("`set` must be a table of dotted path = value")),
            };
            let name = t.get("name").and_then(|n| n.as_str()).map(str::to_string);
            (file.to_string(), set, name)
        }
        _ => {
            return Err(bad(
                "values must be file names or { file, set, name } tables",
            ));
        }
    };
    let path = dir.join(&file);
    let mut table = read_toml(&path)?;
    for (k, x) in set {
        set_path(&mut table, &k, x, ctx)?;
    }
    let name = name.unwrap_or_else(|| {
        Path::new(&file)
            .file_stem()
            .map_or(file.clone(), |s| s.to_string_lossy().into_owned())
    });
    Ok(Base { name, path, table })
}

/// Every method vary must name a method that every base scenario has.
fn check_labels(cfg: &SweepConfig, bases: &[Base], ctx: &str) -> Result<()> {
    for (i, v) in cfg.vary.iter().enumerate() {
        let Some(m) = &v.method else { continue };
        for b in bases {
            if !methods_of(&b.table).iter().any(|t| &label(t) == m) {
                return Err(Error::invalid(
                    ctx,
                    format!("vary[{i}].method"),
                    format!(
                        "the scenario {} has no method labelled `{m}`",
                        b.path.display()
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The method entries of one combination: every variant of every varied method.
fn variants(
    cfg: &SweepConfig,
    methods: &[toml::Table],
    ctx: &str,
) -> Result<(Vec<toml::Value>, VariantMap)> {
    let mut new_methods = Vec::new();
    let mut variant_of = BTreeMap::new();
    for m in methods {
        let ml = label(m);
        let inner: Vec<&Vary> = cfg
            .vary
            .iter()
            .filter(|v| v.method.as_deref() == Some(ml.as_str()))
            .collect();
        if inner.is_empty() {
            variant_of.insert(ml.clone(), (ml.clone(), String::new()));
            new_methods.push(toml::Value::Table(m.clone()));
            continue;
        }
        for combo in product(&inner) {
            let mut t = m.clone();
            let mut parts = Vec::new();
            for (v, x) in &combo {
                parts.push(format!("{}={}", v.param, value_text(x)));
                set_method_param(&mut t, v, x, ctx)?;
            }
            let vl = format!("{ml} {}", parts.join(" "));
            t.insert("label".into(), toml::Value::String(vl.clone()));
            variant_of.insert(vl, (ml.clone(), parts.join(" ")));
            new_methods.push(toml::Value::Table(t));
        }
    }
    Ok((new_methods, variant_of))
}

fn set_method_param(t: &mut toml::Table, v: &Vary, x: &toml::Value, ctx: &str) -> Result<()> {
    if let Some(path) = method_key_path(&v.param) {
        return set_path(t, path, x.clone(), ctx);
    }
    set_path(t, &format!("params.{}", v.param), x.clone(), ctx)?;
    if v.scope == Scope::All
        && let Some(axes) = t.get_mut("axes").and_then(|a| a.as_table_mut())
    {
        for (_, at) in axes.iter_mut() {
            if let Some(at) = at.as_table_mut()
                && at.contains_key(&v.param)
            {
                at.insert(v.param.clone(), x.clone());
            }
        }
    }
    Ok(())
}

/// The base scenarios of the `scenario` axis, if the sweep has one (at most one).
fn scenario_choices(cfg: &SweepConfig, dir: &Path, ctx: &str) -> Result<Vec<Base>> {
    let mut choices = Vec::new();
    for (i, v) in cfg.vary.iter().enumerate() {
        if v.param == "scenario" {
            if !choices.is_empty() {
                return Err(Error::invalid(
                    ctx,
                    format!("vary[{i}].param"),
                    "only one `scenario` axis is allowed",
                ));
            }
            for (j, x) in v.values.iter().enumerate() {
                choices.push(base_of(x, dir, ctx, &format!("vary[{i}].values[{j}]"))?);
            }
        }
    }
    Ok(choices)
}

/// Build and validate every combination's scenario (nothing is written yet).
fn plan(cfg: &SweepConfig, path: &Path, out: &Path) -> Result<Vec<Combo>> {
    let ctx = path.display().to_string();
    let dir = path.parent().unwrap_or(Path::new("."));
    let default = Base {
        name: "base".into(),
        path: dir.join(&cfg.scenario),
        table: read_toml(&dir.join(&cfg.scenario))?,
    };
    let choices = scenario_choices(cfg, dir, &ctx)?;
    let mut all = vec![default.clone()];
    all.extend(choices.iter().cloned());
    check_labels(cfg, &all, &ctx)?;
    let outer: Vec<&Vary> = cfg.vary.iter().filter(|v| v.method.is_none()).collect();
    let mut combos = Vec::new();
    for (ci, combo) in product(&outer).into_iter().enumerate() {
        let (mut scen, base, setting) = combo_scenario(&combo, &default, &choices, &ctx)?;
        let methods = methods_of(&scen);
        let (new_methods, variant_of) = variants(cfg, &methods, &ctx)?;
        scen.insert("method".into(), toml::Value::Array(new_methods));
        // Series of every variant would be large and are not needed for a sweep.
        set_path(
            &mut scen,
            "evaluation.series_runs",
            toml::Value::Array(Vec::new()),
            &ctx,
        )?;
        let baseline = baseline_of(&scen, &methods);
        let dir = out.join(format!("{COMBO_PREFIX}{ci:03}"));
        let scenario_path = dir.join("scenario.toml");
        let body = format!(
            "# Generated by `insbench sweep {}` from {}; setting: {}\n{}",
            path.display(),
            base.path.display(),
            if setting.is_empty() { "base" } else { &setting },
            toml::to_string(&scen).map_err(|e| Error::Input(format!("sweep scenario: {e}")))?
        );
        // Validate now, so a typo anywhere in the grid stops the sweep before it writes.
        crate::scenario::Scenario::parse(&body, &scenario_path)?;
        combos.push(Combo {
            dir,
            scenario_path,
            body,
            setting,
            variant_of,
            baseline,
        });
    }
    Ok(combos)
}

/// The scenario table of one combination of the outer axes, the base it starts from,
/// and its setting as text (`param=value` pairs).
fn combo_scenario<'b>(
    combo: &[(&Vary, &toml::Value)],
    default: &'b Base,
    choices: &'b [Base],
    ctx: &str,
) -> Result<(toml::Table, &'b Base, String)> {
    let mut base = default;
    for (v, x) in combo {
        if v.param == "scenario"
            && let Some(j) = v.values.iter().position(|y| std::ptr::eq(y, *x))
        {
            base = &choices[j];
        }
    }
    let mut scen = base.table.clone();
    let mut setting = Vec::new();
    for (v, x) in combo {
        if v.param == "scenario" {
            setting.push(format!("scenario={}", base.name));
            continue;
        }
        set_path(&mut scen, &v.param, (*x).clone(), ctx)?;
        setting.push(format!("{}={}", v.param, value_text(x)));
    }
    Ok((scen, base, setting.join(" ")))
}

/// The label of the scenario's improvement baseline: `evaluation.baseline`, or the
/// first `raw` method.
fn baseline_of(scen: &toml::Table, methods: &[toml::Table]) -> String {
    scen.get("evaluation")
        .and_then(|e| e.get("baseline"))
        .and_then(|b| b.as_str())
        .map(str::to_string)
        .or_else(|| {
            methods
                .iter()
                .find(|m| m.get("kind").and_then(|k| k.as_str()) == Some("raw"))
                .map(label)
        })
        .unwrap_or_default()
}

/// Run a sweep file; results go to `out` (one folder per scenario-level combination),
/// the table to `out/sweep.parquet`.
pub fn sweep(path: &Path, out: &Path, jobs: Option<usize>) -> Result<SweepReport> {
    let cfg = load_config(path)?;
    let combos = plan(&cfg, path, out)?;
    let mut rows = SweepRows::default();
    for (ci, c) in combos.iter().enumerate() {
        write_string(&c.scenario_path, &c.body)?;
        let opts = RunOptions {
            runs: Some(cfg.runs),
            seed: cfg.seed,
            jobs,
            out: Some(c.dir.clone()),
            // A sweep always recomputes: its generated scenarios change with the sweep file.
            fresh: true,
            ..Default::default()
        };
        let summary = match cfg.seeds {
            Some(k) if k != 1 => super::seeds::run(&c.scenario_path, &opts, k)?.summary,
            _ => run(&c.scenario_path, &opts)?
                .summary
                .expect("an unsharded run merges its summary"),
        };
        for (vl, (ml, params)) in &c.variant_of {
            rows.push(sweep_row(
                &summary,
                ci,
                &c.setting,
                vl,
                ml,
                params,
                &c.baseline,
            ));
        }
    }
    let table = rows.finish(cfg.runs, cfg.seeds.unwrap_or(1));
    table.write_parquet(&out.join("sweep.parquet"))?;
    Ok(SweepReport { table })
}

/// A statistic of `method` / `metric` from a summary table (`versus` empty for distributions).
fn summary_stat(
    summary: &Table,
    method: &str,
    metric: &str,
    stat: &str,
    versus: &str,
) -> Option<f64> {
    let (Some(Column::Str(m)), Some(Column::Str(me)), Some(Column::Str(vs)), Some(Column::F64(v))) = (
        summary.column("method"),
        summary.column("metric"),
        summary.column("versus"),
        summary.column(stat),
    ) else {
        return None;
    };
    (0..m.len())
        .find(|&i| m[i] == method && me[i] == metric && vs[i] == versus)
        .and_then(|i| v[i])
}

fn sweep_row(
    summary: &Table,
    ci: usize,
    setting: &str,
    vl: &str,
    ml: &str,
    params: &str,
    baseline: &str,
) -> SweepRow {
    let get =
        |metric: &str, stat: &str, versus: &str| summary_stat(summary, vl, metric, stat, versus);
    SweepRow {
        baseline: vl == baseline,
        combo: ci as i64,
        setting: setting.to_string(),
        method: ml.to_string(),
        variant: vl.to_string(),
        params: params.to_string(),
        med_max: get(MAX_HORIZ, "median", ""),
        med_max_lo: get(MAX_HORIZ, "median_ci95_low", ""),
        med_max_hi: get(MAX_HORIZ, "median_ci95_high", ""),
        med_mean: get(MEAN_HORIZ, "median", ""),
        med_mean_lo: get(MEAN_HORIZ, "median_ci95_low", ""),
        med_mean_hi: get(MEAN_HORIZ, "median_ci95_high", ""),
        imp_max: get(IMP_MAX_HORIZ, "median", ""),
        imp_mean: get(IMP_MEAN_HORIZ, "median", ""),
        win_max: get("win_rate_max_horiz_err_m", "win_rate", baseline),
        win_mean: get("win_rate_mean_horiz_err_m", "win_rate", baseline),
        med_max_att: get(MAX_ATT, "median", ""),
        imp_rmse_gyro_z: get(IMP_RMSE_GYRO_Z, "median", ""),
        med_att: ATTITUDE_MAX.map(|m| get(m, "median", "")),
        imp_max_seed_lo: get(IMP_MAX_HORIZ, SEED_MEDIAN_MIN, ""),
        imp_max_seed_hi: get(IMP_MAX_HORIZ, SEED_MEDIAN_MAX, ""),
    }
}

struct SweepRow {
    baseline: bool,
    combo: i64,
    setting: String,
    method: String,
    variant: String,
    params: String,
    med_max: Option<f64>,
    med_max_lo: Option<f64>,
    med_max_hi: Option<f64>,
    med_mean: Option<f64>,
    med_mean_lo: Option<f64>,
    med_mean_hi: Option<f64>,
    imp_max: Option<f64>,
    imp_mean: Option<f64>,
    win_max: Option<f64>,
    win_mean: Option<f64>,
    med_max_att: Option<f64>,
    imp_rmse_gyro_z: Option<f64>,
    med_att: [Option<f64>; 3],
    imp_max_seed_lo: Option<f64>,
    imp_max_seed_hi: Option<f64>,
}

/// The roll, pitch and heading metrics whose medians a sweep row keeps, and its columns.
const ATTITUDE_MAX: [&str; 3] = [MAX_ROLL, MAX_PITCH, MAX_HEADING];
const ATTITUDE_COLUMNS: [&str; 3] = [
    "median_max_roll_err_rad",
    "median_max_pitch_err_rad",
    "median_max_heading_err_rad",
];

/// Reads one metric of a sweep row.
type Getter = fn(&SweepRow) -> Option<f64>;

#[derive(Default)]
struct SweepRows(Vec<SweepRow>);

impl SweepRows {
    fn push(&mut self, r: SweepRow) {
        self.0.push(r);
    }

    fn finish(self, runs: usize, seeds: usize) -> Table {
        let r = &self.0;
        let mut t = Table::new();
        t.push("combo", Column::I64(r.iter().map(|x| x.combo).collect()));
        t.push(
            "setting",
            Column::Str(r.iter().map(|x| x.setting.clone()).collect()),
        );
        t.push(
            "method",
            Column::Str(r.iter().map(|x| x.method.clone()).collect()),
        );
        t.push(
            "variant",
            Column::Str(r.iter().map(|x| x.variant.clone()).collect()),
        );
        t.push(
            "params",
            Column::Str(r.iter().map(|x| x.params.clone()).collect()),
        );
        t.push(
            BASELINE,
            Column::Bool(r.iter().map(|x| x.baseline).collect()),
        );
        t.push("runs", Column::I64(vec![runs as i64; r.len()]));
        t.push(SEEDS, Column::I64(vec![seeds as i64; r.len()]));
        let cols: [(&str, Getter); 14] = [
            (MEDIAN_MAX, |x| x.med_max),
            ("median_max_horiz_err_ci95_low_m", |x| x.med_max_lo),
            ("median_max_horiz_err_ci95_high_m", |x| x.med_max_hi),
            (MEDIAN_MEAN, |x| x.med_mean),
            ("median_mean_horiz_err_ci95_low_m", |x| x.med_mean_lo),
            ("median_mean_horiz_err_ci95_high_m", |x| x.med_mean_hi),
            (MEDIAN_IMP_MAX, |x| x.imp_max),
            (MEDIAN_IMP_MEAN, |x| x.imp_mean),
            (WIN_MAX, |x| x.win_max),
            (WIN_MEAN, |x| x.win_mean),
            ("median_max_att_err_rad", |x| x.med_max_att),
            ("median_improvement_rmse_gyro_z_pct", |x| x.imp_rmse_gyro_z),
            (SEED_MIN_IMP_MAX, |x| x.imp_max_seed_lo),
            (SEED_MAX_IMP_MAX, |x| x.imp_max_seed_hi),
        ];
        for (name, f) in cols {
            t.push(name, Column::F64(r.iter().map(f).collect()));
        }
        for (k, name) in ATTITUDE_COLUMNS.into_iter().enumerate() {
            t.push(name, Column::F64(r.iter().map(|x| x.med_att[k]).collect()));
        }
        t
    }
}
