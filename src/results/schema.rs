//! The per-run result tables: their names, one row builder per table, and the rows a
//! batch of runs (or one piece of a kept run's series) makes. Column names are written
//! once, here, or in the metric registry.

use crate::axis::Axis;
use crate::error::Result;
use crate::experiment::{
    FosRow, MethodRun, Prepared, RunOutput, Series, SeriesPart, WRITE_SLICE_ROWS,
};
use crate::io::{Column, Table};
use crate::metrics::epoch::EpochError;
use crate::metrics::improvement_pct;
use crate::metrics::registry::{
    FINAL_HORIZ, IMP_FINAL_HORIZ, IMP_MAX_HORIZ, IMP_MEAN_HORIZ, MAX_ATT, MAX_HORIZ, MAX_VEL,
    MAX_VERT, MEAN_HORIZ, RUN_METRICS,
};

/// One per-run result table of a results folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ResultTable {
    /// `runs`: one row per run × method, every metric of the registry.
    Runs,
    /// `outages`: one row per outage window × run × method.
    Outages,
    /// `fos_terms`: every term of every segment of every method that reports terms.
    FosTerms,
    /// `errors`: per-epoch navigation errors of the series runs.
    Errors,
    /// `outage_errors`: per-epoch errors inside the outage windows of the series runs.
    OutageErrors,
    /// `signals`: the de-noised IMU of the series runs.
    Signals,
}

impl ResultTable {
    /// Every table, in the order they are written.
    pub const ALL: [ResultTable; 6] = [
        ResultTable::Runs,
        ResultTable::Outages,
        ResultTable::FosTerms,
        ResultTable::Errors,
        ResultTable::OutageErrors,
        ResultTable::Signals,
    ];

    /// The tables every run adds rows to, written per chunk.
    pub const PER_RUN: [ResultTable; 3] = [
        ResultTable::Runs,
        ResultTable::Outages,
        ResultTable::FosTerms,
    ];

    /// The tables made from the kept runs' per-epoch series, written per run and method.
    pub const SERIES: [ResultTable; 3] = [
        ResultTable::Errors,
        ResultTable::OutageErrors,
        ResultTable::Signals,
    ];

    /// The table's file stem (`runs` for `runs.parquet`).
    pub fn name(self) -> &'static str {
        match self {
            ResultTable::Runs => "runs",
            ResultTable::Outages => "outages",
            ResultTable::FosTerms => "fos_terms",
            ResultTable::Errors => "errors",
            ResultTable::OutageErrors => "outage_errors",
            ResultTable::Signals => "signals",
        }
    }

    /// Whether the table holds kept runs' per-epoch series.
    pub fn is_series(self) -> bool {
        self.series_slot().is_some()
    }

    /// The position of a series table in [`ResultTable::SERIES`].
    pub fn series_slot(self) -> Option<usize> {
        Self::SERIES.iter().position(|&t| t == self)
    }
}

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

/// Build one result table, `which`, of a batch of runs (rows ordered by run,
/// then method). One table at a time, so only one is in memory while it is written.
pub fn table(p: &Prepared, seed: u64, outputs: &[RunOutput], which: ResultTable) -> Table {
    let mut t = TableBuilder::default();
    for c in method_runs(p, seed, outputs) {
        match (which, &c.m.series) {
            (ResultTable::Runs, _) => runs_row(&mut t, &c),
            (ResultTable::Outages, _) => outage_rows(&mut t, &c),
            (ResultTable::FosTerms, _) => fos_term_rows(&mut t, &c, &c.m.fos_terms.rows()),
            (ResultTable::Errors, Some(s)) => {
                error_rows(&mut t, (0, &s.errors, &s.positions), &c.series())
            }
            (ResultTable::OutageErrors, Some(s)) => {
                outage_error_rows(&mut t, &s.outage_errors, &c.series())
            }
            (ResultTable::Signals, Some(s)) => {
                let axes = std::array::from_fn(|i| s.signals.axes[i].as_slice());
                signal_rows(&mut t, &s.signals.t_s, axes, &c.series())
            }
            _ => {}
        }
    }
    t.finish()
}

/// [`table`] handed to `emit` in pieces of at most [`WRITE_SLICE_ROWS`] rows of one
/// method run (FOS terms and per-epoch series), so neither a run's terms (a quarter of
/// a million rows on a 4 h road run) nor a long series run is ever held as one table.
pub fn table_slices(
    p: &Prepared,
    seed: u64,
    outputs: &[RunOutput],
    which: ResultTable,
    mut emit: impl FnMut(Table) -> Result<()>,
) -> Result<()> {
    if which == ResultTable::FosTerms {
        for c in method_runs(p, seed, outputs) {
            c.m.fos_terms.for_each_piece(WRITE_SLICE_ROWS, |rows| {
                let mut t = TableBuilder::default();
                fos_term_rows(&mut t, &c, rows);
                emit(t.finish())
            })?;
        }
        return Ok(());
    }
    if !which.is_series() {
        return emit(table(p, seed, outputs, which));
    }
    for c in method_runs(p, seed, outputs) {
        if let Some(s) = &c.m.series {
            series_slices(s, &c.series(), which, &mut emit)?;
        }
    }
    Ok(())
}

/// The rows of table `which` (one of [`ResultTable::SERIES`]) of one method's whole series,
/// handed to `emit` in pieces of at most [`WRITE_SLICE_ROWS`] per-epoch rows (the outage
/// windows, short, in one piece), as [`part_table`] makes them.
pub fn series_slices(
    s: &Series,
    c: &SeriesCtx,
    which: ResultTable,
    mut emit: impl FnMut(Table) -> Result<()>,
) -> Result<()> {
    if which == ResultTable::OutageErrors {
        return emit(part_table(&SeriesPart::OutageErrors(&s.outage_errors), c).1);
    }
    let n = if which == ResultTable::Errors {
        s.errors.len()
    } else {
        s.signals.len()
    };
    for a in (0..n).step_by(WRITE_SLICE_ROWS) {
        let r = a..(a + WRITE_SLICE_ROWS).min(n);
        let part = if which == ResultTable::Errors {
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

/// The rows one piece of a kept method run's series adds, and the table they belong to.
pub fn part_table(part: &SeriesPart, c: &SeriesCtx) -> (ResultTable, Table) {
    let mut t = TableBuilder::default();
    let which = match *part {
        SeriesPart::Errors {
            k0,
            errors,
            positions,
        } => {
            error_rows(&mut t, (k0, errors, positions), c);
            ResultTable::Errors
        }
        SeriesPart::Signals { t_s, axes, .. } => {
            signal_rows(&mut t, t_s, axes, c);
            ResultTable::Signals
        }
        SeriesPart::OutageErrors(o) => {
            outage_error_rows(&mut t, o, c);
            ResultTable::OutageErrors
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
        r.opt(metric.name, (metric.value)(&m.metrics));
    }
    for metric in RUN_METRICS {
        if let Some(col) = metric.improvement {
            let b = base.and_then(|b| (metric.value)(&b.metrics));
            r.opt(
                col,
                b.zip((metric.value)(&m.metrics))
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
    for (oi, o) in m.metrics.outages.iter().enumerate() {
        let w = &p.scenario.evaluation.outages[oi];
        let b = base.map(|b| &b.metrics.outages[oi]);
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
            m.metrics
                .kf
                .as_ref()
                .map(|k| k.outage_end_horiz_sigma_m[oi]),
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
    /// The column `name` of the current row, made by `empty` on the first row.
    fn slot(&mut self, name: &str, empty: impl FnOnce() -> Column) -> &mut Column {
        if self.rows == 0 {
            self.table.names.push(name.to_string());
            self.table.columns.push(empty());
        }
        assert_eq!(
            self.table.names[self.col], name,
            "row {} of a result table names its columns in another order",
            self.rows
        );
        let c = &mut self.table.columns[self.col];
        self.col += 1;
        c
    }
    fn f(&mut self, name: &str, v: f64) {
        self.opt(name, Some(v));
    }
    fn opt(&mut self, name: &str, v: Option<f64>) {
        match self.slot(name, || Column::F64(Vec::new())) {
            Column::F64(c) => c.push(v),
            _ => wrong_type(name, "a float"),
        }
    }
    fn int(&mut self, name: &str, v: i64) {
        match self.slot(name, || Column::I64(Vec::new())) {
            Column::I64(c) => c.push(v),
            _ => wrong_type(name, "an integer"),
        }
    }
    fn u64(&mut self, name: &str, v: u64) {
        match self.slot(name, || Column::U64(Vec::new())) {
            Column::U64(c) => c.push(v),
            _ => wrong_type(name, "an unsigned integer"),
        }
    }
    fn str(&mut self, name: &str, v: &str) {
        match self.slot(name, || Column::Str(Vec::new())) {
            Column::Str(c) => c.push(v.to_string()),
            _ => wrong_type(name, "a text"),
        }
    }
    fn opt_str(&mut self, name: &str, v: Option<&str>) {
        // An absent text is the empty cell, written as NULL (see `Column::Str`).
        self.str(name, v.unwrap_or(""));
    }
    fn bool(&mut self, name: &str, v: bool) {
        match self.slot(name, || Column::Bool(Vec::new())) {
            Column::Bool(c) => c.push(v),
            _ => wrong_type(name, "a boolean"),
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

/// A row builder given a value of another type than its column's first row: a defect
/// of the table's row function, never of the data, so it stops rather than drop the value.
fn wrong_type(name: &str, what: &str) -> ! {
    panic!("result column `{name}` was given {what}, unlike its first row")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_table_has_its_own_name_and_is_per_run_or_series() {
        let names: Vec<&str> = ResultTable::ALL.iter().map(|t| t.name()).collect();
        let mut unique = names.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), names.len());
        for t in ResultTable::ALL {
            let per_run = ResultTable::PER_RUN.contains(&t);
            assert!(
                per_run != t.is_series(),
                "{t:?} is in exactly one of the two groups"
            );
        }
        assert_eq!(
            ResultTable::PER_RUN.len() + ResultTable::SERIES.len(),
            names.len()
        );
    }

    #[test]
    #[should_panic(expected = "result column `x` was given an integer")]
    fn a_value_of_another_type_than_its_column_stops_the_builder() {
        let mut t = TableBuilder::default();
        t.f("x", 1.0);
        t.end_row();
        t.int("x", 2);
    }
}
