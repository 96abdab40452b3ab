//! One Monte Carlo run in step: the noise is made block by block, and every method
//! takes the pieces of it it can de-noise (its segments, or blocks), navigates them and
//! measures them as they come. Only the noise some method still needs is held, and no
//! method's output or series is held whole (docs/store.md); a method compensated with a
//! navigation state is the exception, made over the whole series at once.
//!
//! A run with idle threads beside it ([`Within::SideBySide`]) advances its methods side
//! by side on the pool's threads and de-noises a method's segments in parallel, then
//! takes them in order. Each method does the same operations in the same order as it
//! would alone, so the results depend neither on the interleaving nor on the threads.

use super::navigate::{Filtered, FreeInertial, Nav, NavCtx, PartOut, Series, SeriesPart};
use super::refwindow::{RefSource, RefView};
use super::{FosTerms, MethodRun, Prepared, RunOutput, SeriesSink, WRITE_SLICE_ROWS, Within};
use crate::denoise::{Compensate, NavFrame, Piece, Pieces, compensate};
use crate::error::Result;
use crate::imu::ImuSeries;
use crate::kf;
use crate::metrics::epoch::RmseAcc;
use crate::metrics::{KfStats, MethodMetrics};
use crate::nav::NavState;
use crate::sensors::Noise;
use rayon::prelude::*;

/// What every method of one run shares.
struct RunCtx<'a> {
    p: &'a Prepared,
    /// The reference (the scenario's, or this run's own).
    source: &'a RefSource,
    /// Number of samples and their rate, Hz.
    n: usize,
    fs_hz: f64,
    inputs: Option<kf::AidedRun<'a>>,
    keep: bool,
    /// The run's index.
    run: u64,
    /// The methods and their segments on the pool's threads.
    side_by_side: bool,
}

impl<'a> RunCtx<'a> {
    /// The navigation stage of a method: the filter with fixes, free-inertial without
    /// (from `solved`, the states a `nav` compensation mechanized, if given).
    fn nav(&'a self, solved: Option<&'a [NavState]>, r: &RefView) -> Nav<'a> {
        let c = NavCtx {
            earth: &self.p.earth,
            outages: &self.p.outages,
            keep: self.keep,
            dt: 1.0 / self.fs_hz,
        };
        match &self.inputs {
            Some(inputs) => Nav::Filtered(Filtered::new(c, inputs, self.n, self.fs_hz, r)),
            None => Nav::Free(FreeInertial::new(c, solved, r)),
        }
    }

    /// Take in samples `k0..` of a method's output: signal RMSE, navigation, and for a
    /// kept run the signals and the errors due so far (`r` holds those samples).
    fn take(
        &self,
        (k0, block): (usize, [&[f64]; 6]),
        r: &RefView,
        nav: &mut Nav,
        rmse: &mut [RmseAcc; 6],
        out: Option<&mut PartOut>,
    ) -> Result<()> {
        let len = block[0].len();
        RmseAcc::push_six(rmse, block, r.imu(k0, k0 + len));
        nav.feed(k0, block, r);
        if let Some(out) = out {
            let t_s = r.t_s(k0, k0 + len);
            out(SeriesPart::Signals {
                k0,
                t_s,
                axes: block,
            })?;
            nav.flush(WRITE_SLICE_ROWS, out)?;
        }
        Ok(())
    }
}

/// The run's noise from sample `lo` on, as far as it has been made.
#[derive(Default)]
struct NoiseWindow {
    lo: usize,
    axes: [Vec<f64>; 6],
}

impl NoiseWindow {
    /// One past the last sample made.
    fn hi(&self) -> usize {
        self.lo + self.axes[0].len()
    }

    /// Make the noise up to sample `hi` (`r` holds the error-free samples).
    fn extend_to(&mut self, noise: &mut Noise, hi: usize, r: &RefView) {
        let (old, from) = (self.axes[0].len(), self.hi());
        let add = hi.saturating_sub(from);
        for v in &mut self.axes {
            v.resize(old + add, 0.0);
        }
        let [a, b, c, d, e, f] = &mut self.axes;
        let truth = r.imu(from, from + add);
        noise.fill(truth, [a, b, c, d, e, f].map(|v| &mut v[old..]), None);
    }

    /// Samples `a..b` of every axis.
    fn slice(&self, a: usize, b: usize) -> [&[f64]; 6] {
        std::array::from_fn(|i| &self.axes[i][a - self.lo..b - self.lo])
    }

    /// Forget the samples before `k` once a block's worth is unneeded (so the rest is
    /// moved down rarely).
    fn forget_before(&mut self, k: usize) {
        if k >= self.lo + crate::denoise::BLOCK_SAMPLES {
            for v in &mut self.axes {
                v.drain(..k - self.lo);
            }
            self.lo = k;
        }
    }

    /// The whole noise as a series, lent to `f` (all of it must be made and kept; `r` is
    /// the held reference's IMU).
    fn with_series<T>(&mut self, r: &ImuSeries, f: impl FnOnce(&ImuSeries) -> T) -> T {
        debug_assert!(self.lo == 0 && self.hi() == r.len());
        let series = ImuSeries {
            fs_hz: r.fs_hz,
            t_s: r.t_s.clone(),
            axes: std::mem::take(&mut self.axes),
        };
        let out = f(&series);
        self.axes = series.axes;
        out
    }
}

/// Where one method stands in the run.
// One per method and run: the size difference between the variants costs nothing.
#[allow(clippy::large_enum_variant)]
enum State<'a> {
    /// Made, navigated and measured piece by piece.
    Pieces {
        pieces: Pieces,
        nav: Nav<'a>,
        rmse: [RmseAcc; 6],
        terms: FosTerms,
    },
    /// Compensated: made over the whole series once all the noise is made.
    Whole,
    /// Finished.
    Done(MethodRun),
}

/// One method's progress through the run.
struct MethodStream<'a> {
    mi: usize,
    state: State<'a>,
    /// The kept series when no sink takes them.
    kept: Option<Series>,
    /// An external method's samples of this run, which it takes in place of the noise.
    input: Option<[Vec<f64>; 6]>,
}

impl<'a> MethodStream<'a> {
    /// Method `mi` at the start of the run (`r` holds epoch 0).
    fn new(c: &'a RunCtx<'a>, mi: usize, sinks: bool, r: &RefView) -> Result<Self> {
        let m = &c.p.methods[mi];
        let input = external_input(c, mi)?;
        let state = match m.compensate {
            Compensate::None => State::Pieces {
                pieces: Pieces::new(m, c.n, c.fs_hz),
                nav: c.nav(None, r),
                rmse: [RmseAcc::default(); 6],
                terms: FosTerms::default(),
            },
            _ => State::Whole,
        };
        Ok(MethodStream {
            mi,
            state,
            kept: (c.keep && !sinks).then(|| Series::empty(c.fs_hz)),
            input,
        })
    }

    /// One past the last sample the next piece needs (`None` when finished).
    fn next_end(&self, n: usize) -> Option<usize> {
        match &self.state {
            State::Pieces { pieces, .. } => pieces.next_piece().map(|(_, b)| b),
            State::Whole => Some(n),
            State::Done(_) => None,
        }
    }

    /// The first sample still needed (`None` when finished).
    fn needs_from(&self) -> Option<usize> {
        match &self.state {
            State::Pieces { pieces, .. } => pieces.next_piece().map(|(a, _)| a),
            State::Whole => Some(0),
            State::Done(_) => None,
        }
    }

    /// Whether the method is made piece by piece (and so may advance beside the others).
    fn in_pieces(&self) -> bool {
        matches!(self.state, State::Pieces { .. })
    }

    /// Make every piece the noise made so far allows; finish when all are made (`r`
    /// holds the reference as far as the noise). Methods in pieces read `win` only, so
    /// they may advance on several threads at once, sharing `sink`.
    fn advance_pieces(
        &mut self,
        c: &'a RunCtx<'a>,
        win: &NoiseWindow,
        r: &RefView,
        sink: Option<&SeriesSink>,
    ) -> Result<()> {
        let (mi, m) = (self.mi, &c.p.methods[self.mi]);
        let kept = &mut self.kept;
        let mut to_out = |part: SeriesPart<'_>| to_sink(sink, kept, mi, part);
        let mut out: Option<&mut PartOut> = if c.keep { Some(&mut to_out) } else { None };
        let input = self.input.as_ref();
        let slice = |a: usize, b: usize| match input {
            Some(x) => std::array::from_fn(|i| &x[i][a..b]),
            None => win.slice(a, b),
        };
        let State::Pieces {
            pieces,
            nav,
            rmse,
            terms,
        } = &mut self.state
        else {
            return Ok(());
        };
        // The pieces the noise allows, made (on the pool's threads when side by side)
        // and then taken in order; the first error in order is the one returned.
        let ready = pieces.ready(win.hi());
        let make = |&(a, b): &(usize, usize)| pieces.compute(m, (a, b), slice(a, b));
        let made: Vec<Result<Piece>> = if c.side_by_side {
            ready.par_iter().map(make).collect()
        } else {
            ready.iter().map(make).collect()
        };
        for piece in made {
            let piece = piece?;
            let a = piece.start();
            let y = pieces.record(piece);
            terms.take_reports(pieces);
            let block = std::array::from_fn(|i| y[i].as_slice());
            c.take((a, block), r, nav, rmse, out.as_deref_mut())?;
        }
        if pieces.next_piece().is_some() {
            return Ok(());
        }
        let State::Pieces {
            nav, rmse, terms, ..
        } = std::mem::replace(&mut self.state, State::Whole)
        else {
            unreachable!("a method making pieces")
        };
        let run = finished(nav, rmse, terms, out)?;
        self.state = State::Done(run);
        Ok(())
    }

    /// Make a compensated method once all the noise is made (`r` views the reference
    /// whole then).
    fn advance_whole(
        &mut self,
        c: &'a RunCtx<'a>,
        win: &mut NoiseWindow,
        r: &RefView,
        sink: Option<&SeriesSink>,
    ) -> Result<()> {
        if !matches!(self.state, State::Whole) || win.hi() < c.n {
            return Ok(());
        }
        let mi = self.mi;
        let kept = &mut self.kept;
        let mut to_out = |part: SeriesPart<'_>| to_sink(sink, kept, mi, part);
        let out: Option<&mut PartOut> = if c.keep { Some(&mut to_out) } else { None };
        let held = c.source.held().ok_or_else(|| {
            crate::error::Error::Internal("a compensated method without the whole reference".into())
        })?;
        let run = win.with_series(&held.imu, |noisy| whole(c, mi, noisy, r, out))?;
        self.state = State::Done(run);
        Ok(())
    }

    /// The method's results, with its kept series when no sink took them.
    fn into_run(self) -> MethodRun {
        match self.state {
            State::Done(mut r) => {
                r.series = self.kept;
                r
            }
            _ => unreachable!("the run loop ends when every method is done"),
        }
    }
}

/// Method `mi`'s samples of the run when it is external (`None` for a built-in one).
fn external_input(c: &RunCtx, mi: usize) -> Result<Option<[Vec<f64>; 6]>> {
    let (p, run) = (c.p, c.run);
    if p.methods[mi].kind != crate::denoise::EXTERNAL {
        return Ok(None);
    }
    let label = &p.methods[mi].label;
    let source = p.external[mi].as_ref().ok_or_else(|| {
        crate::error::Error::Input(format!(
            "method `{label}`: an external method's samples are read from its `path` by `insbench run`"
        ))
    })?;
    let x = source.samples(run)?;
    if let Some(bad) = x.iter().find(|a| a.len() != c.n) {
        return Err(crate::error::Error::Input(format!(
            "method `{label}`, run {run}: {} samples, the run has {}",
            bad.len(),
            c.n
        )));
    }
    Ok(Some(x))
}

/// Hand a piece of method `mi`'s series to the sink, or keep it when there is none.
fn to_sink(
    sink: Option<&SeriesSink>,
    kept: &mut Option<Series>,
    mi: usize,
    part: SeriesPart<'_>,
) -> Result<()> {
    match (sink, kept.as_mut()) {
        (Some(sink), _) => sink(mi, part),
        (None, Some(k)) => {
            k.push(part);
            Ok(())
        }
        (None, None) => Ok(()),
    }
}

/// Advance every method as far as the noise made so far allows: those in pieces (on
/// the pool's threads at once when side by side; each does the same operations as
/// alone, so the results do not depend on the threads), then a compensated one.
fn advance_all<'a>(
    c: &'a RunCtx<'a>,
    methods: &mut [MethodStream<'a>],
    win: &mut NoiseWindow,
    r: &RefView,
    sink: Option<&SeriesSink>,
) -> Result<()> {
    let shared: &NoiseWindow = win;
    let advance = |s: &mut MethodStream<'a>| s.advance_pieces(c, shared, r, sink);
    if c.side_by_side {
        (methods.par_iter_mut())
            .filter(|s| s.in_pieces())
            .try_for_each(advance)?;
    } else {
        methods
            .iter_mut()
            .filter(|s| s.in_pieces())
            .try_for_each(advance)?;
    }
    for s in methods.iter_mut() {
        s.advance_whole(c, win, r, sink)?;
    }
    Ok(())
}

/// A compensated method over the whole noise `noisy`: its output, navigation and metrics
/// (`r` views the held reference whole).
fn whole(
    c: &RunCtx,
    mi: usize,
    noisy: &ImuSeries,
    r: &RefView,
    mut out: Option<&mut PartOut>,
) -> Result<MethodRun> {
    let m = &c.p.methods[mi];
    let held = c.source.held().expect("checked by the caller");
    let frame = NavFrame {
        earth: &c.p.earth,
        initial: &held.states[0],
        reference: &held.states,
    };
    let comp = match m.compensate {
        Compensate::Nav => compensate::with_nav(m, noisy, &frame)?,
        _ => compensate::with_reference(m, noisy, &frame)?,
    };
    let solved = (m.compensate == Compensate::Nav).then_some(comp.advanced.as_slice());
    let mut nav = c.nav(solved, r);
    let mut rmse = [RmseAcc::default(); 6];
    let block = std::array::from_fn(|i| comp.imu.axes[i].as_slice());
    c.take((0, block), r, &mut nav, &mut rmse, out.as_deref_mut())?;
    finished(nav, rmse, FosTerms::of(&comp.reports), out)
}

/// A method's results once its last piece is taken in.
fn finished(
    nav: Nav,
    rmse: [RmseAcc; 6],
    fos_terms: FosTerms,
    out: Option<&mut PartOut>,
) -> Result<MethodRun> {
    let navd = nav.finish(out)?;
    Ok(MethodRun {
        metrics: MethodMetrics {
            whole: navd.whole,
            outages: navd.outages,
            rmse: rmse.map(|r| r.finish()),
            kf: navd.kf.map(|(s, sigma)| KfStats {
                mean_nis: s.mean_nis,
                updates: s.updates,
                outage_end_horiz_sigma_m: sigma,
            }),
        },
        fos_terms,
        series: None,
    })
}

/// Run `run` of master seed `seed` (see [`Prepared::run_streaming`]).
pub(super) fn run(
    p: &Prepared,
    seed: u64,
    run: u64,
    sink: Option<&SeriesSink>,
    within: Within,
) -> Result<RunOutput> {
    let own = p.own_reference(run)?;
    let source = own.as_ref().unwrap_or(&p.reference);
    let gps = p.fixes(source, seed, run);
    let c = RunCtx {
        p,
        source,
        n: source.n_samples(),
        fs_hz: p.scenario.sample_rate_hz,
        inputs: gps.as_ref().map(|(cfg, fixes)| kf::AidedRun {
            earth: &p.earth,
            cfg,
            model: &p.model,
            init_true: source.first(),
            fixes,
            outages: &p.outages,
            seed,
            run,
        }),
        keep: p.keeps_series(run),
        run,
        side_by_side: within == Within::SideBySide,
    };
    let mut refs = source.window()?;
    let mut noise = Noise::new(&p.model, c.fs_hz, seed, run);
    let mut win = NoiseWindow::default();
    let sinks = sink.is_some();
    let mut methods: Vec<MethodStream> = (0..p.methods.len())
        .map(|mi| MethodStream::new(&c, mi, sinks, &refs.view()))
        .collect::<Result<_>>()?;
    loop {
        let r = refs.view();
        advance_all(&c, &mut methods, &mut win, &r, sink)?;
        if let Some(from) = methods.iter().filter_map(MethodStream::needs_from).min() {
            win.forget_before(from);
            refs.forget_before(from);
        }
        // Far enough for every method's next piece, so each has work in every round
        // (the noise and the reference come out the same whatever the steps).
        let Some(need) = methods.iter().filter_map(|s| s.next_end(c.n)).max() else {
            break;
        };
        refs.extend_to(need)?;
        win.extend_to(&mut noise, need, &refs.view());
    }
    Ok(RunOutput {
        run,
        methods: methods.into_iter().map(MethodStream::into_run).collect(),
    })
}
