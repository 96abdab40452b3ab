//! One method's navigation in one run, fed the method's output block by block (so the
//! output is never held whole): the free-inertial solution with its outage windows,
//! or the INS/GPS filter. Metrics are taken epoch by epoch; a kept run's per-epoch
//! series leave in pieces as they are made (docs/store.md).

use super::refwindow::RefView;
use crate::earth::Earth;
use crate::error::Result;
use crate::imu::ImuSeries;
use crate::kf;
use crate::metrics::epoch::{EpochError, NavAccumulator, NavMetrics};
use crate::nav::{self, NavState};

/// A piece of a kept run's per-epoch series of one method, handed on as it is made.
#[derive(Debug, Clone, Copy)]
pub enum SeriesPart<'a> {
    /// Epochs `k0..` of the navigation errors and of the positions they came from.
    Errors {
        /// First epoch.
        k0: usize,
        /// Errors, one per epoch.
        errors: &'a [EpochError],
        /// Estimated (lat rad, lon rad, h m), one per epoch.
        positions: &'a [(f64, f64, f64)],
    },
    /// Samples `k0..` of the method's output.
    Signals {
        /// First sample.
        k0: usize,
        /// Sample times, s.
        t_s: &'a [f64],
        /// The six axes in `Axis::ALL` order.
        axes: [&'a [f64]; 6],
    },
    /// The errors inside each outage window (one piece, at the end).
    OutageErrors(&'a [Vec<EpochError>]),
}

/// Per-epoch series kept for chosen runs.
#[derive(Debug, Clone)]
pub struct Series {
    /// Mechanized positions (lat rad, lon rad, h m) at each epoch.
    pub positions: Vec<(f64, f64, f64)>,
    /// Whole-run errors at each epoch.
    pub errors: Vec<EpochError>,
    /// Errors in each outage window.
    pub outage_errors: Vec<Vec<EpochError>>,
    /// The method's output signals.
    pub signals: ImuSeries,
}

impl Series {
    /// No epochs yet, for output sampled at `fs_hz`.
    pub fn empty(fs_hz: f64) -> Series {
        Series {
            positions: Vec::new(),
            errors: Vec::new(),
            outage_errors: Vec::new(),
            signals: ImuSeries {
                fs_hz,
                t_s: Vec::new(),
                axes: Default::default(),
            },
        }
    }

    /// Append one piece (pieces of a kind come in epoch order).
    pub fn push(&mut self, part: SeriesPart) {
        match part {
            SeriesPart::Errors {
                errors, positions, ..
            } => {
                self.errors.extend_from_slice(errors);
                self.positions.extend_from_slice(positions);
            }
            SeriesPart::Signals { t_s, axes, .. } => {
                self.signals.t_s.extend_from_slice(t_s);
                for (all, a) in self.signals.axes.iter_mut().zip(axes) {
                    all.extend_from_slice(a);
                }
            }
            SeriesPart::OutageErrors(o) => self.outage_errors = o.to_vec(),
        }
    }
}

/// Where a kept method run's pieces go.
pub type PartOut<'a> = dyn FnMut(SeriesPart<'_>) -> Result<()> + 'a;

/// One trajectory's errors taken epoch by epoch: its metrics always; its error and
/// position series only when asked (kept runs), until [`Trace::flush`] hands them on.
struct Trace {
    acc: NavAccumulator,
    errors: Vec<EpochError>,
    positions: Vec<(f64, f64, f64)>,
    keep_errors: bool,
    keep_positions: bool,
    /// Epochs already handed on.
    flushed: usize,
}

impl Trace {
    /// An empty trace.
    fn new(keep_errors: bool, keep_positions: bool) -> Trace {
        Trace {
            acc: NavAccumulator::default(),
            errors: Vec::new(),
            positions: Vec::new(),
            keep_errors,
            keep_positions,
            flushed: 0,
        }
    }

    /// Take in one epoch: its errors and the estimated state they came from.
    fn push(&mut self, e: EpochError, s: &NavState) {
        self.acc.push(&e);
        if self.keep_errors {
            self.errors.push(e);
        }
        if self.keep_positions {
            self.positions.push((s.lat_rad, s.lon_rad, s.h_m));
        }
    }

    /// Hand the kept epochs on to `out` once at least `min` are held (0: whatever is held).
    fn flush(&mut self, min: usize, out: &mut PartOut) -> Result<()> {
        let held = self.errors.len();
        if held == 0 || held < min {
            return Ok(());
        }
        out(SeriesPart::Errors {
            k0: self.flushed,
            errors: &self.errors,
            positions: &self.positions,
        })?;
        self.flushed += held;
        self.errors.clear();
        self.positions.clear();
        Ok(())
    }
}

/// The (gyro, accelerometer) sample `j` of a six-axis block.
// Inlined into the epoch loops: as an iterator, its `next` stayed a call per epoch
// (about 1 % of a paper run in the profile).
#[inline(always)]
fn sample(block: &[&[f64]; 6], j: usize) -> ([f64; 3], [f64; 3]) {
    (
        [block[0][j], block[1][j], block[2][j]],
        [block[3][j], block[4][j], block[5][j]],
    )
}

/// What both navigation stages share.
#[derive(Clone, Copy)]
pub struct NavCtx<'a> {
    /// Earth model.
    pub earth: &'a Earth,
    /// Outage windows as epoch ranges (k0, k1), k1 inclusive.
    pub outages: &'a [(usize, usize)],
    /// Keep the per-epoch series (a kept run).
    pub keep: bool,
    /// Sampling interval, s.
    pub dt: f64,
}

/// One method's navigation results in one run.
pub struct Navigated {
    /// Whole-run metrics.
    pub whole: NavMetrics,
    /// Metrics of each outage window.
    pub outages: Vec<NavMetrics>,
    /// Filter diagnostics (`outage_mode = "kf"`): mean NIS, updates, end-of-outage σ.
    pub kf: Option<(kf::AidedSummary, Vec<f64>)>,
}

/// An outage window of the free-inertial mode: mechanized again from the reference
/// state at its start, alone.
struct Window {
    span: (usize, usize),
    s: NavState,
    trace: Option<Trace>,
    done: Option<NavMetrics>,
}

/// The free-inertial solution of the whole run (or the states a `nav` compensation
/// already mechanized) and its outage windows.
pub struct FreeInertial<'a> {
    c: NavCtx<'a>,
    solved: Option<&'a [NavState]>,
    s: NavState,
    k: usize,
    whole: Trace,
    windows: Vec<Window>,
    kept_windows: Vec<Vec<EpochError>>,
}

impl<'a> FreeInertial<'a> {
    /// At epoch 0, from the reference (or from `solved`, one state per epoch).
    pub fn new(c: NavCtx<'a>, solved: Option<&'a [NavState]>, r: &RefView) -> Self {
        let s = solved.map_or(*r.state(0), |st| st[0]);
        let mut whole = Trace::new(c.keep, c.keep);
        whole.push(r.error(c.earth, 0, &s), &s);
        let windows = c
            .outages
            .iter()
            .map(|&span| Window {
                span,
                s,
                trace: None,
                done: None,
            })
            .collect();
        let mut f = FreeInertial {
            c,
            solved,
            s,
            k: 0,
            whole,
            windows,
            kept_windows: vec![Vec::new(); c.outages.len()],
        };
        f.at_epoch(0, r);
        f
    }

    /// Step over samples `k0..` (`block`, the six axes) into the epochs after them
    /// (`r` holds those epochs).
    pub fn feed(&mut self, k0: usize, block: [&[f64]; 6], r: &RefView) {
        debug_assert_eq!(k0, self.k, "blocks come in order");
        let (earth, dt) = (self.c.earth, self.c.dt);
        for j in 0..block[0].len() {
            let (g, a) = sample(&block, j);
            let i = k0 + j;
            self.s = match self.solved {
                Some(st) => st[i + 1],
                None => nav::step(earth, &self.s, g, a, dt),
            };
            self.whole.push(r.error(earth, i + 1, &self.s), &self.s);
            for w in &mut self.windows {
                // A window's trace is there from its first epoch to its last.
                if let Some(t) = w.trace.as_mut() {
                    w.s = nav::step(earth, &w.s, g, a, dt);
                    t.push(r.error(earth, i + 1, &w.s), &w.s);
                }
            }
            self.k = i + 1;
            self.at_epoch(i + 1, r);
        }
    }

    /// Start the windows that begin at epoch `k` and close those that end there.
    fn at_epoch(&mut self, k: usize, r: &RefView) {
        for (w, kept) in self.windows.iter_mut().zip(&mut self.kept_windows) {
            if w.span.0 == k {
                w.s = *r.state(k);
                let mut t = Trace::new(self.c.keep, false);
                t.push(r.error(self.c.earth, k, &w.s), &w.s);
                w.trace = Some(t);
            }
            if w.span.1 == k
                && let Some(t) = w.trace.take()
            {
                w.done = Some(t.acc.finish());
                *kept = t.errors;
            }
        }
    }

    /// Hand the whole run's kept epochs on once `min` are held.
    pub fn flush(&mut self, min: usize, out: &mut PartOut) -> Result<()> {
        self.whole.flush(min, out)
    }

    /// The metrics; the rest of a kept run's series goes to `out`.
    pub fn finish(mut self, out: Option<&mut PartOut>) -> Result<Navigated> {
        if let Some(out) = out {
            self.whole.flush(0, out)?;
            out(SeriesPart::OutageErrors(&self.kept_windows))?;
        }
        Ok(Navigated {
            whole: self.whole.acc.finish(),
            outages: self
                .windows
                .into_iter()
                .map(|w| w.done.unwrap_or_else(|| NavAccumulator::default().finish()))
                .collect(),
            kf: None,
        })
    }
}

/// What the filter's epochs are measured into.
struct FilterTrace<'a> {
    c: NavCtx<'a>,
    whole: Trace,
    windows: Vec<NavAccumulator>,
    end_sigma: Vec<f64>,
    kept_windows: Vec<Vec<EpochError>>,
}

impl FilterTrace<'_> {
    /// One epoch of the filter's solution (`r` holds its epoch).
    fn take(&mut self, e: &kf::AidedEpoch, r: &RefView) {
        let err = r.error(self.c.earth, e.k, e.state);
        for (i, &(k0, k1)) in self.c.outages.iter().enumerate() {
            if (k0..=k1).contains(&e.k) {
                self.windows[i].push(&err);
                if self.c.keep {
                    self.kept_windows[i].push(err);
                }
            }
            if e.k == k1 {
                self.end_sigma[i] = (e.p[(0, 0)] + e.p[(1, 1)]).sqrt();
            }
        }
        self.whole.push(err, e.state);
    }
}

/// The closed-loop INS/GPS filter solution; each outage window is a stretch of it.
pub struct Filtered<'a> {
    aided: kf::Aided<'a>,
    t: FilterTrace<'a>,
    k: usize,
}

impl<'a> Filtered<'a> {
    /// At epoch 0, for a series of `n` samples at `fs_hz`.
    pub fn new(
        c: NavCtx<'a>,
        inputs: &'a kf::AidedRun<'a>,
        n: usize,
        fs_hz: f64,
        r: &RefView,
    ) -> Self {
        let w = c.outages.len();
        let mut f = Filtered {
            aided: kf::Aided::new(inputs, n, fs_hz),
            t: FilterTrace {
                c,
                whole: Trace::new(c.keep, c.keep),
                windows: vec![NavAccumulator::default(); w],
                end_sigma: vec![0.0; w],
                kept_windows: vec![Vec::new(); w],
            },
            k: 0,
        };
        let t = &mut f.t;
        f.aided.epoch(0, None, &mut |e| t.take(e, r));
        f
    }

    /// Step over samples `k0..` (`block`, the six axes) into the epochs after them
    /// (`r` holds those epochs).
    pub fn feed(&mut self, k0: usize, block: [&[f64]; 6], r: &RefView) {
        debug_assert_eq!(k0, self.k, "blocks come in order");
        let t = &mut self.t;
        for j in 0..block[0].len() {
            self.aided
                .epoch(k0 + j + 1, Some(sample(&block, j)), &mut |e| t.take(e, r));
        }
        self.k = k0 + block[0].len();
    }

    /// Hand the whole run's kept epochs on once `min` are held.
    pub fn flush(&mut self, min: usize, out: &mut PartOut) -> Result<()> {
        self.t.whole.flush(min, out)
    }

    /// The metrics; the rest of a kept run's series goes to `out`.
    pub fn finish(mut self, out: Option<&mut PartOut>) -> Result<Navigated> {
        if let Some(out) = out {
            self.t.whole.flush(0, out)?;
            out(SeriesPart::OutageErrors(&self.t.kept_windows))?;
        }
        let summary = self.aided.finish();
        Ok(Navigated {
            whole: self.t.whole.acc.finish(),
            outages: self
                .t
                .windows
                .into_iter()
                .map(NavAccumulator::finish)
                .collect(),
            kf: Some((summary, self.t.end_sigma)),
        })
    }
}

/// Either navigation stage.
// One per method run, made once: the size difference between the variants costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum Nav<'a> {
    /// Free-inertial, with outage windows restarted from the reference.
    Free(FreeInertial<'a>),
    /// The INS/GPS filter.
    Filtered(Filtered<'a>),
}

impl Nav<'_> {
    /// Step over samples `k0..` of the method's output (`r` holds the epochs after them).
    pub fn feed(&mut self, k0: usize, block: [&[f64]; 6], r: &RefView) {
        match self {
            Nav::Free(f) => f.feed(k0, block, r),
            Nav::Filtered(f) => f.feed(k0, block, r),
        }
    }

    /// Hand the kept epochs on once `min` are held.
    pub fn flush(&mut self, min: usize, out: &mut PartOut) -> Result<()> {
        match self {
            Nav::Free(f) => f.flush(min, out),
            Nav::Filtered(f) => f.flush(min, out),
        }
    }

    /// The metrics; the rest of a kept run's series goes to `out`.
    pub fn finish(self, out: Option<&mut PartOut>) -> Result<Navigated> {
        match self {
            Nav::Free(f) => f.finish(out),
            Nav::Filtered(f) => f.finish(out),
        }
    }
}
