//! One Monte Carlo run: noise, every method on that same noise, mechanization
//! and metrics; and the result tables built from a batch of runs.

use super::registry::{
    FINAL_HORIZ, IMP_FINAL_HORIZ, IMP_MAX_HORIZ, IMP_MEAN_HORIZ, MAX_ATT, MAX_HORIZ, MAX_VEL,
    MAX_VERT, MEAN_HORIZ,
};
use crate::axis::Axis;
use crate::denoise::{AxisMethods, Compensate};
use crate::earth::Earth;
use crate::engine::OutageMode;
pub use crate::engine::fos_terms::{FosRow, FosTerms};
use crate::engine::metrics::{EpochError, NavMetrics, improvement_pct};
pub use crate::engine::navigate::{Series, SeriesPart};
use crate::engine::refwindow::RefSource;
use crate::engine::registry::RUN_METRICS;
use crate::error::{Error, Result};
use crate::io::{Column, Table};
use crate::kf;
use crate::motion;
use crate::scenario::Scenario;
use crate::sensors::ErrorModel;

/// Everything that is the same for all runs of a scenario, computed once.
pub struct Prepared {
    /// The scenario.
    pub scenario: Scenario,
    /// Reference trajectory and error-free IMU: held whole, or made again by every run
    /// (docs/store.md).
    pub reference: RefSource,
    /// Resolved sensor error model.
    pub model: ErrorModel,
    /// Methods, built for all axes.
    pub methods: Vec<AxisMethods>,
    /// Earth model.
    pub earth: Earth,
    /// Index into `methods` of the improvement baseline, if any.
    pub baseline: Option<usize>,
    /// Outage windows as epoch ranges `(k0, k1)`, k1 inclusive.
    pub outages: Vec<(usize, usize)>,
    /// Where a long run's FOS terms are spilled (`FosTerms`; none: all are held).
    pub spill_dir: Option<std::path::PathBuf>,
    /// Rows per part of a kept run's series file (`store::SERIES_PART_ROWS`).
    pub series_part_rows: usize,
}

/// The reference of `scenario` flown with `motion`. A compensated method de-noises the
/// whole series at once against it, so then it is held whole at any length; otherwise a
/// long one keeps the states at the scenario's GPS fix epochs (none without a filter).
fn reference_source(scenario: &Scenario, motion: &motion::MotionConfig) -> Result<RefSource> {
    let generator = motion::Generator::new(&scenario.flight(), motion)?;
    let hold = scenario
        .methods
        .iter()
        .any(|m| m.compensate != Compensate::None);
    let n_epochs = generator.n_samples() + 1;
    let fixes = match (scenario.evaluation.outage_mode, &scenario.gps) {
        (OutageMode::Kf, Some(cfg)) => kf::fix_epochs(cfg, n_epochs, scenario.sample_rate_hz),
        _ => Vec::new(),
    };
    RefSource::new(generator, hold, &fixes)
}

impl Prepared {
    /// Build the reference, the error model and the methods of a scenario.
    pub fn new(scenario: Scenario) -> Result<Prepared> {
        let ctx = scenario.context();
        // Made before the methods' tables, as the reference always was.
        let reference = reference_source(&scenario, &motion::motion_for(&scenario.flight(), 0))?;
        let n = reference.n_samples();
        let model = scenario.imu.resolve(&ctx)?;
        let methods = scenario
            .methods
            .iter()
            .map(|m| m.build(&ctx))
            .collect::<Result<Vec<_>>>()?;
        if methods.is_empty() {
            return Err(Error::invalid(
                &ctx,
                "method",
                "the scenario names no [[method]] to evaluate",
            ));
        }
        let baseline = match &scenario.evaluation.baseline {
            Some(label) => Some(methods.iter().position(|m| &m.label == label).ok_or_else(
                || {
                    Error::invalid(
                        &ctx,
                        "evaluation.baseline",
                        format!("no method is labelled `{label}`"),
                    )
                },
            )?),
            None => methods.iter().position(|m| m.kind == "raw"),
        };
        let fs = scenario.sample_rate_hz;
        let outages = scenario
            .evaluation
            .outages
            .iter()
            .map(|w| {
                let k0 = (w.start_s * fs).round() as usize;
                let k1 = ((w.start_s + w.duration_s) * fs).round() as usize;
                (k0.min(n), k1.min(n))
            })
            .collect();
        let earth = scenario.earth();
        Ok(Prepared {
            earth,
            scenario,
            reference,
            model,
            methods,
            baseline,
            outages,
            spill_dir: None,
            series_part_rows: super::store::SERIES_PART_ROWS,
        })
    }

    /// The sampling interval, s.
    pub fn dt(&self) -> f64 {
        1.0 / self.scenario.sample_rate_hz
    }

    /// Whether per-epoch series are kept for `run`.
    pub fn keeps_series(&self, run: u64) -> bool {
        self.scenario.evaluation.series_runs.contains(&run)
    }

    /// Run `run`'s own reference when the scenario draws a trajectory per run (else
    /// the runs share [`Prepared::reference`]).
    pub(super) fn own_reference(&self, run: u64) -> Result<Option<RefSource>> {
        match &self.scenario.motion.random {
            Some(r) if r.per_run && run != 0 => {
                let motion = motion::motion_for(&self.scenario.flight(), run);
                Ok(Some(reference_source(&self.scenario, &motion)?))
            }
            _ => Ok(None),
        }
    }

    /// One set of fixes per run: every method is aided by the same GPS noise (paired comparison).
    pub(super) fn fixes<'a>(
        &'a self,
        reference: &RefSource,
        seed: u64,
        run: u64,
    ) -> Option<(&'a kf::GpsConfig, Vec<kf::GpsFix>)> {
        match (self.scenario.evaluation.outage_mode, &self.scenario.gps) {
            (OutageMode::Kf, Some(cfg)) => Some((
                cfg,
                reference.fixes(cfg, &self.earth, self.scenario.sample_rate_hz, seed, run),
            )),
            _ => None,
        }
    }

    /// Do run `run` with master seed `seed` on this thread; a kept run's series stay in
    /// its output.
    pub fn run(&self, seed: u64, run: u64) -> Result<RunOutput> {
        self.run_streaming(seed, run, None, Within::OneThread)
    }

    /// [`Prepared::run`] on the threads of the current rayon pool: its methods side by
    /// side and their segments in parallel, with the same bits.
    pub fn run_side_by_side(&self, seed: u64, run: u64) -> Result<RunOutput> {
        self.run_streaming(seed, run, None, Within::SideBySide)
    }

    /// [`Prepared::run`], handing a kept run's series to `sink` piece by piece as they
    /// are made (and not keeping them): the methods advance in step on the noise as it
    /// is made (see `engine/pipeline.rs`), so no method's output or series is held whole.
    pub fn run_streaming(
        &self,
        seed: u64,
        run: u64,
        sink: Option<&SeriesSink>,
        within: Within,
    ) -> Result<RunOutput> {
        super::pipeline::run(self, seed, run, sink, within)
    }
}

/// How one run uses the threads of the rayon pool it runs in (the bits are the same).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Within {
    /// All of it on the calling thread: for runs that already fill the pool, where
    /// jobs of one run waiting on another's would leave threads idle.
    OneThread,
    /// Its methods side by side and their segments in parallel on the pool's threads:
    /// for a run with idle threads beside it.
    SideBySide,
}

/// Takes the pieces of the series of method `mi` of a kept run as they are made (see
/// [`Prepared::run_streaming`]); the methods may advance on several threads at once, so
/// it may be called concurrently, but for one method always in the order its pieces are
/// made.
pub type SeriesSink<'a> = dyn Fn(usize, SeriesPart<'_>) -> Result<()> + Sync + 'a;

/// Filter diagnostics of one method in one run (`outage_mode = "kf"`).
#[derive(Debug, Clone, PartialEq)]
pub struct KfStats {
    /// Mean normalised innovation squared of the GPS updates (expected: the measurement dimension).
    pub mean_nis: f64,
    /// Number of GPS updates.
    pub updates: usize,
    /// Filter's own 1σ horizontal position uncertainty √(P_EE + P_NN) at the end of each outage, m.
    pub outage_end_horiz_sigma_m: Vec<f64>,
}

/// Results of one method in one run.
#[derive(Debug, Clone)]
pub struct MethodRun {
    /// Whole-run navigation metrics.
    pub whole: NavMetrics,
    /// Metrics per outage window.
    pub outages: Vec<NavMetrics>,
    /// Signal RMSE per axis against the reference IMU.
    pub rmse: [f64; 6],
    /// FOS terms (none for other methods).
    pub fos_terms: FosTerms,
    /// Per-epoch series, for chosen runs only.
    pub series: Option<Series>,
    /// Filter diagnostics when the outages are evaluated with the filter.
    pub kf: Option<KfStats>,
}

/// Results of all methods in one run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Run index.
    pub run: u64,
    /// One entry per method, in scenario order.
    pub methods: Vec<MethodRun>,
}

/// Names of the per-run result tables, in the order they are written.
pub const TABLES: [&str; 6] = [
    "runs",
    "outages",
    "fos_terms",
    "errors",
    "outage_errors",
    "signals",
];

/// Index in [`TABLES`] of the FOS terms.
const FOS_TERMS: usize = 2;
/// Index in [`TABLES`] of the per-epoch errors of the series runs.
const ERRORS: usize = 3;
/// Index in [`TABLES`] of the per-epoch errors inside the outage windows of the series runs.
const OUTAGE_ERRORS: usize = 4;
/// Index in [`TABLES`] of the de-noised signals of the series runs.
const SIGNALS: usize = 5;
/// Indices in [`TABLES`] of the tables made from the kept runs' per-epoch series.
pub const SERIES_TABLES: [usize; 3] = [ERRORS, OUTAGE_ERRORS, SIGNALS];

/// Rows per piece when a per-epoch series is written to an intermediate file: one of
/// its row groups, so a piece is built, encoded and dropped before the next.
pub const WRITE_SLICE_ROWS: usize = crate::io::table::INTERMEDIATE_ROW_GROUP_ROWS;

/// The row context of every method run of a batch, in row order (run, then method).
fn method_runs<'a>(
    p: &'a Prepared,
    seed: u64,
    outputs: &'a [RunOutput],
) -> impl Iterator<Item = RowCtx<'a>> {
    let dt = p.dt();
    outputs.iter().flat_map(move |out| {
        let base = p.baseline.map(|b| &out.methods[b]);
        out.methods.iter().enumerate().map(move |(mi, m)| RowCtx {
            p,
            seed,
            run: out.run,
            mi,
            m,
            base,
            dt,
        })
    })
}

/// Build one result table, `TABLES[which]`, of a batch of runs (rows ordered by run,
/// then method). One table at a time, so only one is in memory while it is written.
pub fn table(p: &Prepared, seed: u64, outputs: &[RunOutput], which: usize) -> Result<Table> {
    let mut t = TableBuilder::default();
    for c in method_runs(p, seed, outputs) {
        match (which, &c.m.series) {
            (0, _) => runs_row(&mut t, &c),
            (1, _) => outage_rows(&mut t, &c),
            (FOS_TERMS, _) => fos_term_rows(&mut t, &c, &c.m.fos_terms.rows()?),
            (ERRORS, Some(s)) => error_rows(&mut t, (0, &s.errors, &s.positions), &c.series()),
            (OUTAGE_ERRORS, Some(s)) => outage_error_rows(&mut t, &s.outage_errors, &c.series()),
            (SIGNALS, Some(s)) => {
                let axes = std::array::from_fn(|i| s.signals.axes[i].as_slice());
                signal_rows(&mut t, &s.signals.t_s, axes, &c.series())
            }
            _ => {}
        }
    }
    Ok(t.finish())
}

/// [`table`] handed to `emit` in pieces of at most [`WRITE_SLICE_ROWS`] rows of one
/// method run (FOS terms and per-epoch series), so neither a run's terms (a quarter of
/// a million rows on a 4 h road run) nor a long series run is ever held as one table.
pub fn table_slices(
    p: &Prepared,
    seed: u64,
    outputs: &[RunOutput],
    which: usize,
    mut emit: impl FnMut(Table) -> Result<()>,
) -> Result<()> {
    if which == FOS_TERMS {
        for c in method_runs(p, seed, outputs) {
            c.m.fos_terms.for_each_piece(WRITE_SLICE_ROWS, |rows| {
                let mut t = TableBuilder::default();
                fos_term_rows(&mut t, &c, rows);
                emit(t.finish())
            })?;
        }
        return Ok(());
    }
    if !SERIES_TABLES.contains(&which) {
        return emit(table(p, seed, outputs, which)?);
    }
    for c in method_runs(p, seed, outputs) {
        if let Some(s) = &c.m.series {
            series_slices(s, &c.series(), which, &mut emit)?;
        }
    }
    Ok(())
}

/// The rows of table `which` (one of [`SERIES_TABLES`]) of one method's whole series,
/// handed to `emit` in pieces of at most [`WRITE_SLICE_ROWS`] per-epoch rows (the outage
/// windows, short, in one piece), as [`part_table`] makes them.
pub fn series_slices(
    s: &Series,
    c: &SeriesCtx,
    which: usize,
    mut emit: impl FnMut(Table) -> Result<()>,
) -> Result<()> {
    if which == OUTAGE_ERRORS {
        return emit(part_table(&SeriesPart::OutageErrors(&s.outage_errors), c).1);
    }
    let n = if which == ERRORS {
        s.errors.len()
    } else {
        s.signals.len()
    };
    for a in (0..n).step_by(WRITE_SLICE_ROWS) {
        let r = a..(a + WRITE_SLICE_ROWS).min(n);
        let part = if which == ERRORS {
            SeriesPart::Errors {
                k0: a,
                errors: &s.errors[r.clone()],
                positions: &s.positions[r],
            }
        } else {
            SeriesPart::Signals {
                k0: a,
                t_s: &s.signals.t_s[r.clone()],
                axes: std::array::from_fn(|i| &s.signals.axes[i][r.clone()]),
            }
        };
        emit(part_table(&part, c).1)?;
    }
    Ok(())
}

/// The rows one piece of a kept method run's series adds, and the index in [`TABLES`]
/// of the table they belong to.
pub fn part_table(part: &SeriesPart, c: &SeriesCtx) -> (usize, Table) {
    let mut t = TableBuilder::default();
    let which = match *part {
        SeriesPart::Errors {
            k0,
            errors,
            positions,
        } => {
            error_rows(&mut t, (k0, errors, positions), c);
            ERRORS
        }
        SeriesPart::Signals { t_s, axes, .. } => {
            signal_rows(&mut t, t_s, axes, c);
            SIGNALS
        }
        SeriesPart::OutageErrors(o) => {
            outage_error_rows(&mut t, o, c);
            OUTAGE_ERRORS
        }
    };
    (which, t.finish())
}

/// What the per-epoch rows of one method's series need besides the series.
#[derive(Clone, Copy)]
pub struct SeriesCtx<'a> {
    /// The scenario's prepared state (method labels, outage windows).
    pub p: &'a Prepared,
    /// Run index.
    pub run: u64,
    /// Method index in scenario order.
    pub mi: usize,
}

/// What the rows of one method in one run share.
#[derive(Clone, Copy)]
struct RowCtx<'a> {
    p: &'a Prepared,
    seed: u64,
    run: u64,
    mi: usize,
    m: &'a MethodRun,
    base: Option<&'a MethodRun>,
    dt: f64,
}

/// One row of `runs.parquet`: the method's metrics from the registry and their improvements.
impl RowCtx<'_> {
    /// The context of this method run's series rows.
    fn series(&self) -> SeriesCtx<'_> {
        SeriesCtx {
            p: self.p,
            run: self.run,
            mi: self.mi,
        }
    }
}

fn runs_row(r: &mut TableBuilder, c: &RowCtx) {
    let RowCtx {
        p,
        seed,
        run,
        mi,
        m,
        base,
        ..
    } = *c;
    let (name, label) = (&p.scenario.name, &p.methods[mi].label);
    let kind = &p.methods[mi].kind;
    r.str("scenario", name);
    r.int("run", run as i64);
    r.u64("seed", seed);
    r.str("method", label);
    r.str("kind", kind);
    r.str("compensate", p.methods[mi].compensate.name());
    for metric in RUN_METRICS {
        r.opt(metric.name, (metric.value)(m));
    }
    for metric in RUN_METRICS {
        if let Some(col) = metric.improvement {
            let b = base.and_then(|b| (metric.value)(b));
            r.opt(
                col,
                b.zip((metric.value)(m))
                    .and_then(|(b, x)| improvement_pct(b, x)),
            );
        }
    }
    r.str("outage_mode", p.scenario.evaluation.outage_mode.name());
    r.end_row();
}

/// The method's rows of `outages.parquet`, one per window.
fn outage_rows(outages: &mut TableBuilder, c: &RowCtx) {
    let RowCtx {
        p,
        run,
        mi,
        m,
        base,
        ..
    } = *c;
    let (name, label) = (&p.scenario.name, &p.methods[mi].label);
    for (oi, o) in m.outages.iter().enumerate() {
        let w = &p.scenario.evaluation.outages[oi];
        let b = base.map(|b| &b.outages[oi]);
        let t = &mut *outages;
        t.str("scenario", name);
        t.int("run", run as i64);
        t.str("method", label);
        t.int("outage", oi as i64);
        t.f("start_s", w.start_s);
        t.f("duration_s", w.duration_s);
        t.f(MAX_HORIZ, o.horiz.max);
        t.f(MEAN_HORIZ, o.horiz.mean);
        t.f(FINAL_HORIZ, o.horiz.last);
        t.f(MAX_VERT, o.vert.max);
        t.f(MAX_VEL, o.vel.max);
        t.f(MAX_ATT, o.att.max);
        t.opt(
            IMP_MAX_HORIZ,
            b.and_then(|b| improvement_pct(b.horiz.max, o.horiz.max)),
        );
        t.opt(
            IMP_MEAN_HORIZ,
            b.and_then(|b| improvement_pct(b.horiz.mean, o.horiz.mean)),
        );
        t.opt(
            IMP_FINAL_HORIZ,
            b.and_then(|b| improvement_pct(b.horiz.last, o.horiz.last)),
        );
        t.str("outage_mode", p.scenario.evaluation.outage_mode.name());
        t.opt(
            "kf_final_horiz_sigma_m",
            m.kf.as_ref().map(|k| k.outage_end_horiz_sigma_m[oi]),
        );
        t.end_row();
    }
}

/// Rows of `fos_terms.parquet` for `rows`, some of the FOS terms of one method run.
fn fos_term_rows(fos: &mut TableBuilder, c: &RowCtx, rows: &[FosRow]) {
    let RowCtx { p, run, mi, dt, .. } = *c;
    let (name, label) = (&p.scenario.name, &p.methods[mi].label);
    for row in rows {
        let t = &mut *fos;
        t.str("scenario", name);
        t.int("run", run as i64);
        t.str("method", label);
        t.str("axis", row.axis.name());
        t.int("segment", row.segment as i64);
        t.f("segment_start_s", row.start as f64 * dt);
        t.int("segment_len", row.len as i64);
        t.int("term", row.term as i64);
        t.f("freq_hz", row.freq_hz);
        t.f("amplitude", row.amplitude);
        t.f("phase_rad", row.phase_rad);
        t.f("mse_reduction", row.mse_reduction);
        t.bool("synthesized", row.synthesized);
        t.opt_str("stop_reason", row.stop);
        t.end_row();
    }
}

/// Epochs `k0..` of the navigation errors and positions of one kept method run.
type ErrorPiece<'a> = (usize, &'a [EpochError], &'a [(f64, f64, f64)]);

/// The rows of epochs `k0..` of the navigation errors and positions of one kept method run.
fn error_rows(errors: &mut TableBuilder, (k0, e, pos): ErrorPiece, c: &SeriesCtx) {
    let SeriesCtx { p, run, mi } = *c;
    let dt = p.dt();
    let label = &p.methods[mi].label;
    for (k, (e, pos)) in (k0..).zip(e.iter().zip(pos)) {
        let t = &mut *errors;
        t.int("run", run as i64);
        t.str("method", label);
        t.f("t_s", k as f64 * dt);
        t.f("lat_rad", pos.0);
        t.f("lon_rad", pos.1);
        t.f("h_m", pos.2);
        t.f("horiz_err_m", e.horiz_m);
        t.f("vert_err_m", e.vert_m);
        t.f("vel_err_mps", e.vel_mps);
        t.f("att_err_rad", e.att_rad);
        t.f("roll_err_rad", e.roll_rad);
        t.f("pitch_err_rad", e.pitch_rad);
        t.f("heading_err_rad", e.heading_rad);
        t.end_row();
    }
}

/// The per-epoch errors inside each outage window of one kept method run.
fn outage_error_rows(outage_errors: &mut TableBuilder, windows: &[Vec<EpochError>], c: &SeriesCtx) {
    let SeriesCtx { p, run, mi } = *c;
    let dt = p.dt();
    let label = &p.methods[mi].label;
    for (oi, series) in windows.iter().enumerate() {
        let k0 = p.outages[oi].0;
        for (k, e) in series.iter().enumerate() {
            let t = &mut *outage_errors;
            t.int("run", run as i64);
            t.str("method", label);
            t.int("outage", oi as i64);
            t.f("t_s", (k0 + k) as f64 * dt);
            t.f("horiz_err_m", e.horiz_m);
            t.f("vert_err_m", e.vert_m);
            t.end_row();
        }
    }
}

/// Samples of the de-noised IMU of one kept method run (times `t_s`, six `axes`).
fn signal_rows(signals: &mut TableBuilder, t_s: &[f64], axes: [&[f64]; 6], c: &SeriesCtx) {
    let SeriesCtx { p, run, mi } = *c;
    let label = &p.methods[mi].label;
    for (k, &t_k) in t_s.iter().enumerate() {
        let t = &mut *signals;
        t.int("run", run as i64);
        t.str("method", label);
        t.f("t_s", t_k);
        for axis in Axis::ALL {
            t.f(axis.column(), axes[axis.index()][k]);
        }
        t.end_row();
    }
}

/// Row-wise builder of a [`Table`]: the first row fixes the columns.
#[derive(Default)]
struct TableBuilder {
    table: Table,
    col: usize,
    rows: usize,
}

impl TableBuilder {
    fn slot(&mut self, name: &str, empty: impl FnOnce() -> Column) -> &mut Column {
        if self.rows == 0 {
            self.table.names.push(name.to_string());
            self.table.columns.push(empty());
        }
        debug_assert_eq!(self.table.names[self.col], name);
        let c = &mut self.table.columns[self.col];
        self.col += 1;
        c
    }
    fn f(&mut self, name: &str, v: f64) {
        self.opt(name, Some(v));
    }
    fn opt(&mut self, name: &str, v: Option<f64>) {
        if let Column::F64(c) = self.slot(name, || Column::F64(Vec::new())) {
            c.push(v);
        }
    }
    fn int(&mut self, name: &str, v: i64) {
        if let Column::I64(c) = self.slot(name, || Column::I64(Vec::new())) {
            c.push(v);
        }
    }
    fn u64(&mut self, name: &str, v: u64) {
        if let Column::U64(c) = self.slot(name, || Column::U64(Vec::new())) {
            c.push(v);
        }
    }
    fn str(&mut self, name: &str, v: &str) {
        if let Column::Str(c) = self.slot(name, || Column::Str(Vec::new())) {
            c.push(v.to_string());
        }
    }
    fn opt_str(&mut self, name: &str, v: Option<&str>) {
        // An absent text is the empty cell, written as NULL (see `Column::Str`).
        self.str(name, v.unwrap_or(""));
    }
    fn bool(&mut self, name: &str, v: bool) {
        if let Column::Bool(c) = self.slot(name, || Column::Bool(Vec::new())) {
            c.push(v);
        }
    }
    fn end_row(&mut self) {
        self.col = 0;
        self.rows += 1;
    }
    fn finish(self) -> Table {
        self.table
    }
}
