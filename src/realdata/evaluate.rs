//! `insbench evaluate`: de-noise a recorded drive with every method, run the
//! filter with GNSS withheld in the outages, and write the tables (docs/realdata.md
//! §5); the report writes the summary.

use std::path::Path;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, Uniform};
use rayon::prelude::*;

use super::config::EvalConfig;
use super::drive::{Drive, Init};
use super::filter::{OutageError, PassResult, PassSetup, run_pass};
use crate::denoise::AxisMethods;
use crate::earth::Earth;
use crate::error::{Error, Result};
use crate::imu::ImuSeries;
use crate::io::{Column, Table};
use crate::metrics::registry::{MAX_HORIZ, MEAN_HORIZ};

/// Command-line overrides.
#[derive(Debug, Clone, Default)]
pub struct EvalOptions {
    /// Runs (random placements only); default the config's `outages.runs`.
    pub runs: Option<usize>,
    /// Placement seed; default the config's `outages.seed`.
    pub seed: Option<u64>,
    /// Worker threads; default all cores.
    pub threads: Option<usize>,
}

/// One set of outage windows the filter runs with.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// Run index (0 for explicit windows).
    pub run: usize,
    /// Outage length of this group, s (NaN for explicit windows of mixed lengths).
    pub length_s: f64,
    /// The windows (start, end], s after the first GNSS epoch.
    pub windows: Vec<(f64, f64)>,
}

/// Wall-clock split of an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Timing {
    /// Reading and aligning the data, s.
    pub load_s: f64,
    /// De-noising every method, s.
    pub denoise_s: f64,
    /// Every filter pass, s.
    pub filter_s: f64,
}

/// What an evaluation produced.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// One row per method × run × outage.
    pub outages: Table,
    /// One row per method × run (× length).
    pub runs: Table,
    /// Every (method, placement) pass.
    pub passes: Passes,
    /// Index of the baseline method the improvements are over.
    pub baseline: usize,
    /// Whether the placements are random (else the config's explicit windows).
    pub random: bool,
    /// Filter accuracy with GNSS on per method: (label, RMS m) of a pass without outages.
    pub gnss_rms: Vec<(String, f64)>,
    /// Timing.
    pub timing: Timing,
    /// The placements used.
    pub placements: Vec<Placement>,
    /// Per-epoch errors of run 0 (method, outage, t since start, error).
    pub series: Table,
    /// Config name.
    pub name: String,
    /// (label, kind) of each method, in config order.
    pub methods: Vec<(String, String)>,
    /// Fixes as (t s, east m, north m) from the first epoch, for plan views.
    pub track_en: Vec<(f64, f64, f64)>,
}

/// The result of every method on every placement.
#[derive(Debug, Clone)]
pub struct Passes {
    /// Number of placements.
    pub placements: usize,
    /// One result per (method, placement), method-major: index m·P + p.
    pub results: Vec<PassResult>,
}

impl Passes {
    /// The pass of method `m` on placement `p`.
    pub fn result(&self, m: usize, p: usize) -> &PassResult {
        &self.results[m * self.placements + p]
    }
}

/// The usable span for outages: after the heading alignment, before the last fix.
fn data_span(drive: &Drive, init: &Init) -> (f64, f64) {
    let imu_end = drive.imu.t_s.last().copied().unwrap_or(0.0);
    (init.heading_from_s, drive.last_fix_s().min(imu_end))
}

fn outside(cfg: &EvalConfig, w: (f64, f64), lo: f64, hi: f64) -> Error {
    Error::invalid(
        cfg.context(),
        "outages.windows_s",
        format!(
            "window [{}, {}] lies outside the data: outages must start after the heading alignment at {lo:.2} s and end by {hi:.2} s (seconds after the first GNSS epoch)",
            w.0, w.1
        ),
    )
}

/// Random non-overlapping windows of `len` s, `count` per run, seeded by (seed, run, length index).
fn random_windows(
    cfg: &EvalConfig,
    len: f64,
    li: usize,
    run: usize,
    seed: u64,
    span: (f64, f64),
) -> Result<Vec<(f64, f64)>> {
    let o = &cfg.outages;
    let count = o.count.unwrap_or(1);
    let lo = o.min_start_s.unwrap_or(0.0).max(span.0);
    let hi = span.1 - len;
    let need = count as f64 * (len + o.min_gap_s) - o.min_gap_s;
    if hi < lo || need > span.1 - lo {
        return Err(Error::invalid(
            cfg.context(),
            "outages",
            format!(
                "{count} outages of {len} s with gaps of {} s do not fit between {lo:.2} s and {:.2} s",
                o.min_gap_s, span.1
            ),
        ));
    }
    // Stream per (seed, run, length): any run can be recomputed alone.
    let key = seed ^ (run as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((li as u64) << 56);
    let mut rng = ChaCha8Rng::seed_from_u64(key);
    let u = Uniform::new_inclusive(lo, hi)
        .map_err(|e| Error::invalid(cfg.context(), "outages", e.to_string()))?;
    for _ in 0..100_000 {
        let mut starts: Vec<f64> = (0..count).map(|_| u.sample(&mut rng)).collect();
        starts.sort_by(f64::total_cmp);
        if starts.windows(2).all(|p| p[1] - p[0] >= len + o.min_gap_s) {
            return Ok(starts.into_iter().map(|s| (s, s + len)).collect());
        }
    }
    Err(Error::invalid(
        cfg.context(),
        "outages.count",
        format!(
            "could not place {count} non-overlapping outages of {len} s; lower count or min_gap_s"
        ),
    ))
}

/// The placements a config asks for.
pub fn placements(
    cfg: &EvalConfig,
    drive: &Drive,
    init: &Init,
    opts: &EvalOptions,
) -> Result<Vec<Placement>> {
    let (lo, hi) = data_span(drive, init);
    if let Some(ws) = &cfg.outages.windows_s {
        let windows: Vec<(f64, f64)> = ws.iter().map(|w| (w[0], w[1])).collect();
        for &w in &windows {
            if w.0 < lo || w.1 > hi {
                return Err(outside(cfg, w, lo, hi));
            }
        }
        let l0 = windows[0].1 - windows[0].0;
        let same = windows.iter().all(|w| ((w.1 - w.0) - l0).abs() < 1e-9);
        return Ok(vec![Placement {
            run: 0,
            length_s: if same { l0 } else { f64::NAN },
            windows,
        }]);
    }
    let lengths = cfg
        .outages
        .length_s
        .as_ref()
        .map(|l| l.to_vec())
        .unwrap_or_default();
    let runs = opts.runs.unwrap_or(cfg.outages.runs);
    let seed = opts.seed.or(cfg.outages.seed).unwrap_or(0);
    let mut out = Vec::new();
    for (li, &len) in lengths.iter().enumerate() {
        for run in 0..runs {
            out.push(Placement {
                run,
                length_s: len,
                windows: random_windows(cfg, len, li, run, seed, (lo, hi))?,
            });
        }
    }
    Ok(out)
}

/// Evaluate a config; writes nothing (see [`write`]).
pub fn evaluate(cfg: &EvalConfig, opts: &EvalOptions) -> Result<Evaluation> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = opts.threads {
        b = b.num_threads(n);
    }
    let pool = b
        .build()
        .map_err(|e| Error::Internal(format!("thread pool: {e}")))?;
    pool.install(|| evaluate_in_pool(cfg, opts))
}

fn evaluate_in_pool(cfg: &EvalConfig, opts: &EvalOptions) -> Result<Evaluation> {
    let t0 = Instant::now();
    let earth = Earth::default();
    let drive = Drive::load(cfg)?;
    let al = &cfg.alignment;
    let init = drive.align(&earth, al.static_s, al.min_speed_mps, &cfg.gnss.use_q)?;
    let placements = placements(cfg, &drive, &init, opts)?;
    let ctx = cfg.context();
    let built = cfg
        .methods
        .iter()
        .map(|m| m.build(&ctx))
        .collect::<Result<Vec<_>>>()?;
    let t1 = Instant::now();
    let imus = method_imus(cfg, &drive, &built)?;
    let t2 = Instant::now();
    let setup = PassSetup {
        drive: &drive,
        init: &init,
        cfg,
        earth,
    };
    let (jobs, results, on) = run_passes(&setup, &imus, &placements);
    let t3 = Instant::now();
    let labels: Vec<String> = cfg.methods.iter().map(|m| m.label.clone()).collect();
    let (outages, runs, series) = tables(&labels, &placements, &jobs, &results);
    let gnss_rms: Vec<(String, f64)> = labels.iter().cloned().zip(on).collect();
    let baseline = labels
        .iter()
        .position(|l| l == cfg.baseline_label())
        .unwrap_or(0);
    Ok(Evaluation {
        outages,
        runs,
        passes: Passes {
            placements: placements.len(),
            results,
        },
        baseline,
        random: cfg.outages.windows_s.is_none(),
        gnss_rms,
        timing: Timing {
            load_s: (t1 - t0).as_secs_f64(),
            denoise_s: (t2 - t1).as_secs_f64(),
            filter_s: (t3 - t2).as_secs_f64(),
        },
        placements,
        series,
        name: cfg.name.clone(),
        methods: cfg
            .methods
            .iter()
            .map(|m| (m.label.clone(), m.kind.clone()))
            .collect(),
        track_en: track(&drive, &earth),
    })
}

/// Every method's IMU series: a built-in method's output over the log, or an external
/// method's de-noised copy of it.
fn method_imus(cfg: &EvalConfig, drive: &Drive, built: &[AxisMethods]) -> Result<Vec<ImuSeries>> {
    (built.par_iter().zip(&cfg.methods))
        .map(
            |(m, c)| match (&c.path, c.kind == crate::denoise::EXTERNAL) {
                (Some(p), true) => drive.external_imu(cfg, &cfg.resolve(p), &c.label),
                _ => m.apply(&drive.imu, None).map(|(s, _)| s),
            },
        )
        .collect()
}

/// All (method, placement) passes, method-major, and the GNSS-on ones, in parallel since
/// each is independent.
fn run_passes(
    setup: &PassSetup,
    imus: &[ImuSeries],
    placements: &[Placement],
) -> (Vec<(usize, usize)>, Vec<PassResult>, Vec<f64>) {
    let jobs: Vec<(usize, usize)> = (0..imus.len())
        .flat_map(|m| (0..placements.len()).map(move |p| (m, p)))
        .collect();
    let results: Vec<PassResult> = jobs
        .par_iter()
        .map(|&(m, p)| run_pass(setup, &imus[m], &placements[p].windows))
        .collect();
    // Accuracy with GNSS on: one pass per method without outages.
    let on: Vec<f64> = imus
        .par_iter()
        .map(|imu| run_pass(setup, imu, &[]).gnss_rms_horiz_m)
        .collect();
    (jobs, results, on)
}

fn track(drive: &Drive, earth: &Earth) -> Vec<(f64, f64, f64)> {
    let f0 = drive.fixes[0];
    drive
        .fixes
        .iter()
        .map(|f| {
            let d = crate::kf::gps::diff_enu(
                earth,
                (f.lat_rad, f.lon_rad, f.h_m),
                (f0.lat_rad, f0.lon_rad, f0.h_m),
            );
            (f.t_s, d.x, d.y)
        })
        .collect()
}

/// Fills the three output tables in one pass over the jobs, so all list rows in job order.
fn tables(
    labels: &[String],
    placements: &[Placement],
    jobs: &[(usize, usize)],
    results: &[PassResult],
) -> (Table, Table, Table) {
    let mut oc = OutageColumns::default();
    let mut rc = RunColumns::default();
    let mut sc = SeriesColumns::default();
    for (&(m, p), r) in jobs.iter().zip(results) {
        let pl = &placements[p];
        for (i, o) in r.outages.iter().enumerate() {
            oc.push(&labels[m], pl, i, o);
            if pl.run == 0 {
                sc.push(&labels[m], i, o);
            }
        }
        rc.push(&labels[m], pl, r);
    }
    (oc.table(), rc.table(), sc.table())
}

/// Columns of `outages.parquet`, grown one outage at a time.
#[derive(Default)]
struct OutageColumns {
    method: Vec<String>,
    run: Vec<i64>,
    length_s: Vec<f64>,
    outage: Vec<i64>,
    start_s: Vec<f64>,
    end_s: Vec<f64>,
    max_m: Vec<f64>,
    mean_m: Vec<f64>,
    end_m: Vec<f64>,
    n_fixes: Vec<i64>,
}

impl OutageColumns {
    /// Adds outage `i` of placement `pl`, keeping its run and index so rows can be paired later.
    fn push(&mut self, label: &str, pl: &Placement, i: usize, o: &OutageError) {
        self.method.push(label.to_string());
        self.run.push(pl.run as i64);
        self.length_s.push(o.end_s - o.start_s);
        self.outage.push(i as i64);
        self.start_s.push(o.start_s);
        self.end_s.push(o.end_s);
        self.max_m.push(o.max_m);
        self.mean_m.push(o.mean_m);
        self.end_m.push(o.end_m);
        self.n_fixes.push(o.n_fixes as i64);
    }

    /// The finished table; its column order is part of the output format.
    fn table(self) -> Table {
        let mut t = Table::new();
        t.push("method", Column::Str(self.method))
            .push("run", Column::I64(self.run))
            .push("outage", Column::I64(self.outage))
            .push_f64("length_s", self.length_s)
            .push_f64("start_s", self.start_s)
            .push_f64("end_s", self.end_s)
            .push_f64(MAX_HORIZ, self.max_m)
            .push_f64(MEAN_HORIZ, self.mean_m)
            .push_f64("end_horiz_err_m", self.end_m)
            .push("n_fixes", Column::I64(self.n_fixes));
        t
    }
}

/// Columns of `runs.parquet`, grown one pass at a time.
#[derive(Default)]
struct RunColumns {
    method: Vec<String>,
    run: Vec<i64>,
    length_s: Vec<f64>,
    n_outages: Vec<i64>,
    max_m: Vec<f64>,
    mean_m: Vec<f64>,
    end_m: Vec<f64>,
    gnss_rms: Vec<f64>,
    updates: Vec<i64>,
}

impl RunColumns {
    /// Adds one pass, its outage errors averaged so runs of any outage count compare.
    fn push(&mut self, label: &str, pl: &Placement, r: &PassResult) {
        let mean = |f: fn(&OutageError) -> f64| {
            r.outages.iter().map(f).sum::<f64>() / r.outages.len().max(1) as f64
        };
        self.method.push(label.to_string());
        self.run.push(pl.run as i64);
        self.length_s.push(pl.length_s);
        self.n_outages.push(r.outages.len() as i64);
        self.max_m.push(mean(|o| o.max_m));
        self.mean_m.push(mean(|o| o.mean_m));
        self.end_m.push(mean(|o| o.end_m));
        self.gnss_rms.push(r.gnss_rms_horiz_m);
        self.updates.push(r.updates as i64);
    }

    /// The finished table; its column order is part of the output format.
    fn table(self) -> Table {
        let mut t = Table::new();
        t.push("method", Column::Str(self.method))
            .push("run", Column::I64(self.run))
            .push_f64("length_s", self.length_s)
            .push("n_outages", Column::I64(self.n_outages))
            .push_f64("mean_max_horiz_err_m", self.max_m)
            .push_f64("mean_mean_horiz_err_m", self.mean_m)
            .push_f64("mean_end_horiz_err_m", self.end_m)
            .push_f64("gnss_rms_horiz_m", self.gnss_rms)
            .push("updates", Column::I64(self.updates));
        t
    }
}

/// Columns of `errors.parquet`, grown one withheld fix at a time.
#[derive(Default)]
struct SeriesColumns {
    method: Vec<String>,
    outage: Vec<i64>,
    t_s: Vec<f64>,
    err_m: Vec<f64>,
}

impl SeriesColumns {
    /// Adds the error curve of outage `i`, for the figures of error against time.
    fn push(&mut self, label: &str, i: usize, o: &OutageError) {
        for &(t, e) in &o.series {
            self.method.push(label.to_string());
            self.outage.push(i as i64);
            self.t_s.push(t);
            self.err_m.push(e);
        }
    }

    /// The finished table; its column order is part of the output format.
    fn table(self) -> Table {
        let mut t = Table::new();
        t.push("method", Column::Str(self.method))
            .push("outage", Column::I64(self.outage))
            .push_f64("t_since_start_s", self.t_s)
            .push_f64("horiz_err_m", self.err_m);
        t
    }
}

/// Write `outages.parquet`, `runs.parquet` and `errors.parquet` into `out`.
pub fn write(ev: &Evaluation, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    ev.outages.write_parquet(&out.join("outages.parquet"))?;
    ev.runs.write_parquet(&out.join("runs.parquet"))?;
    ev.series.write_parquet(&out.join("errors.parquet"))
}
