//! `insbench evaluate`: de-noise a recorded drive with every method, run the
//! filter with GNSS withheld in the outages, and write the tables and the
//! summary (docs/realdata.md §5).

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, Uniform};
use rayon::prelude::*;

use super::config::EvalConfig;
use super::drive::{Drive, Init};
use super::filter::{OutageError, PassResult, PassSetup, run_pass};
use crate::earth::Earth;
use crate::engine::metrics::{Distribution, improvement_pct, win_rate};
use crate::engine::registry::{MAX_HORIZ, MEAN_HORIZ};
use crate::error::{Error, Result};
use crate::imu::ImuSeries;
use crate::io::atomic::write_string;
use crate::io::{Column, Table};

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
    /// The Markdown summary.
    pub summary_md: String,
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
    let imus: Vec<ImuSeries> = built
        .par_iter()
        .map(|m| m.apply(&drive.imu, None).map(|(s, _)| s))
        .collect::<Result<Vec<_>>>()?;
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
    let summary_md = summary(cfg, &labels, &gnss_rms, &placements, &jobs, &results);
    Ok(Evaluation {
        outages,
        runs,
        summary_md,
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

/// All (method, placement) passes and the GNSS-on ones, in parallel since each is independent.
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

/// One per-outage figure (max, mean or end error).
type Metric = fn(&super::filter::OutageError) -> f64;

fn f2(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "–".into()
    }
}

fn pct(base: f64, x: f64) -> String {
    improvement_pct(base, x).map_or("–".into(), |p| format!("{p:+.1} %"))
}

/// Per-method values of one metric over every outage of the given placements, paired by order.
fn per_outage(
    m: usize,
    ps: &[usize],
    jobs: &[(usize, usize)],
    results: &[PassResult],
    f: fn(&super::filter::OutageError) -> f64,
) -> Vec<f64> {
    let mut v = Vec::new();
    for &p in ps {
        let j = jobs
            .iter()
            .position(|&x| x == (m, p))
            .expect("every job ran");
        v.extend(results[j].outages.iter().map(f));
    }
    v
}

fn summary(
    cfg: &EvalConfig,
    labels: &[String],
    gnss_rms: &[(String, f64)],
    placements: &[Placement],
    jobs: &[(usize, usize)],
    results: &[PassResult],
) -> String {
    let mut md = String::new();
    let base = labels
        .iter()
        .position(|l| l == cfg.baseline_label())
        .unwrap_or(0);
    let _ = writeln!(md, "# {} — recorded drive, GNSS outages\n", cfg.name);
    let _ = writeln!(
        md,
        "Filter accuracy with GNSS on throughout (RMS of the horizontal prediction error at the fixes used, before each update):\n"
    );
    let _ = writeln!(md, "| method | RMS (m) |\n|---|---|");
    for (l, r) in gnss_rms {
        let _ = writeln!(md, "| {l} | {r:.3} |");
    }
    md.push('\n');
    let mut groups: Vec<f64> = Vec::new();
    for p in placements {
        if !groups.iter().any(|g| g.to_bits() == p.length_s.to_bits()) {
            groups.push(p.length_s);
        }
    }
    let random = cfg.outages.windows_s.is_none();
    let passes = Passes {
        labels,
        base,
        jobs,
        results,
    };
    for g in groups {
        let ps: Vec<usize> = (0..placements.len())
            .filter(|&i| placements[i].length_s.to_bits() == g.to_bits())
            .collect();
        if random {
            random_section(&mut md, &passes, g, &ps);
        } else {
            explicit_section(&mut md, &passes, &placements[ps[0]], ps[0]);
        }
    }
    md
}

/// What every summary section reads, bundled so the section writers take few arguments.
struct Passes<'a> {
    /// Method labels, in config order.
    labels: &'a [String],
    /// Index of the baseline method the improvements are over.
    base: usize,
    /// (method, placement) of each result.
    jobs: &'a [(usize, usize)],
    /// One result per job.
    results: &'a [PassResult],
}

impl Passes<'_> {
    /// The pass of method `m` on placement `p`; every pair ran, so a miss is a bug.
    fn result(&self, m: usize, p: usize) -> &PassResult {
        &self.results[self.jobs.iter().position(|&x| x == (m, p)).expect("ran")]
    }
}

/// Explicit windows are reported window by window, in the layout of the paper's Tables 5 and 6.
fn explicit_section(md: &mut String, s: &Passes, pl: &Placement, p: usize) {
    let labels = s.labels;
    for (title, tab) in [
        (
            "Table 5 layout: max / mean horizontal error during each outage (m)",
            5,
        ),
        (
            "Table 6 layout: horizontal error at the end of each outage (m)",
            6,
        ),
    ] {
        let _ = writeln!(md, "## {title}\n");
        let mut head = String::from("| outage | window (s) |");
        let mut rule = String::from("|---|---|");
        for l in labels {
            let _ = write!(head, " {l} |");
            rule.push_str("---|");
        }
        let _ = writeln!(md, "{head}\n{rule}");
        for (i, w) in pl.windows.iter().enumerate() {
            let mut row = format!("| {} | {:.0}–{:.0} |", i + 1, w.0, w.1);
            for m in 0..labels.len() {
                let o = &s.result(m, p).outages[i];
                if tab == 5 {
                    let _ = write!(row, " {} / {} |", f2(o.max_m), f2(o.mean_m));
                } else {
                    let _ = write!(row, " {} |", f2(o.end_m));
                }
            }
            let _ = writeln!(md, "{row}");
        }
        explicit_means(md, s, p, tab);
    }
}

/// The mean and improvement rows closing a Table 5 (`tab` 5) or 6 layout, as the paper's do.
fn explicit_means(md: &mut String, s: &Passes, p: usize, tab: i32) {
    let (labels, base) = (s.labels, s.base);
    let mean = |m: usize, f: Metric| {
        let r = s.result(m, p);
        r.outages.iter().map(f).sum::<f64>() / r.outages.len() as f64
    };
    let mut row = String::from("| **mean** | |");
    let mut imp = format!("| improvement over {} | |", labels[base]);
    for m in 0..labels.len() {
        if tab == 5 {
            let (a, b) = (mean(m, |o| o.max_m), mean(m, |o| o.mean_m));
            let _ = write!(row, " **{} / {}** |", f2(a), f2(b));
            let _ = write!(
                imp,
                " {} / {} |",
                pct(mean(base, |o| o.max_m), a),
                pct(mean(base, |o| o.mean_m), b)
            );
        } else {
            let a = mean(m, |o| o.end_m);
            let _ = write!(row, " **{}** |", f2(a));
            let _ = write!(imp, " {} |", pct(mean(base, |o| o.end_m), a));
        }
    }
    let _ = writeln!(md, "{row}\n{imp}\n");
}

/// Random placements are too many to list, so each length gets statistics over all its outages.
fn random_section(md: &mut String, s: &Passes, len: f64, ps: &[usize]) {
    let (labels, base) = (s.labels, s.base);
    random_intro(md, s, len, ps);
    let metrics: [(&str, Metric); 3] = [
        ("max", |o| o.max_m),
        ("mean", |o| o.mean_m),
        ("end", |o| o.end_m),
    ];
    for (m, l) in labels.iter().enumerate() {
        for (name, f) in metrics {
            let v = per_outage(m, ps, s.jobs, s.results, f);
            let b = per_outage(base, ps, s.jobs, s.results, f);
            let (Some(d), Some(db)) = (Distribution::of(&v), Distribution::of(&b)) else {
                continue;
            };
            let win = if m == base {
                "–".into()
            } else {
                format!("{:.0} %", 100.0 * win_rate(&v, &b))
            };
            let _ = writeln!(
                md,
                "| {l} | {name} (m) | {} [{}, {}] | {} [{}, {}] | {} | {win} |",
                f2(d.mean),
                f2(d.mean_ci_low),
                f2(d.mean_ci_high),
                f2(d.median),
                f2(d.median_ci_low),
                f2(d.median_ci_high),
                if m == base {
                    "–".into()
                } else {
                    pct(db.mean, d.mean)
                },
            );
        }
    }
    md.push('\n');
}

/// Heading, reading guide and table head of a random section, so its statistics read right.
fn random_intro(md: &mut String, s: &Passes, len: f64, ps: &[usize]) {
    let (labels, base) = (s.labels, s.base);
    let n_out: usize = ps.iter().map(|&p| s.result(0, p).outages.len()).sum();
    let _ = writeln!(
        md,
        "## Random placements of {len} s outages ({} runs, {n_out} outages)\n",
        ps.len()
    );
    let _ = writeln!(
        md,
        "Over the outages: mean [95 % interval of the mean], median [distribution-free 95 % interval]; improvement of the mean over {}; paired win rate = share of outages where the method's error is below {}'s.\n",
        labels[base], labels[base]
    );
    let _ = writeln!(
        md,
        "| method | metric | mean [95 % CI] | median [95 % CI] | improvement | win rate vs {} |\n|---|---|---|---|---|---|",
        labels[base]
    );
}

/// Write `outages.parquet`, `runs.parquet`, `errors.parquet` and `summary.md` into `out`.
pub fn write(ev: &Evaluation, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    ev.outages.write_parquet(&out.join("outages.parquet"))?;
    ev.runs.write_parquet(&out.join("runs.parquet"))?;
    ev.series.write_parquet(&out.join("errors.parquet"))?;
    write_string(&out.join("summary.md"), &ev.summary_md)
}
