//! One Monte Carlo run of a scenario, in memory: its noise, every method on that same
//! noise, mechanization or the filter, and the metrics (docs/design.md §1). It knows
//! no files: a kept run's per-epoch series go, piece by piece, to a sink its caller
//! gives.

pub mod fos_terms;
pub mod navigate;
mod pipeline;
pub mod refwindow;

pub use fos_terms::{FosRow, FosTerms};
pub use navigate::{Series, SeriesPart};

use crate::denoise::{AxisMethods, Compensate};
use crate::earth::Earth;
use crate::error::{Error, Result};
use crate::kf;
use crate::metrics::MethodMetrics;
use crate::motion;
use crate::scenario::{OutageMode, Scenario};
use crate::sensors::ErrorModel;
use refwindow::RefSource;
use std::sync::Arc;

/// Rows per piece of a kept run's series as it is handed to the sink: one row group of
/// an intermediate file, so a piece is built, encoded and dropped before the next.
pub const WRITE_SLICE_ROWS: usize = crate::io::table::INTERMEDIATE_ROW_GROUP_ROWS;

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
    /// Per method, where an external method's samples come from (see
    /// [`Prepared::set_external`]); `None` for the built-in ones.
    pub external: Vec<Option<Arc<dyn ExternalSamples>>>,
}

/// De-noised samples of one method computed outside insbench, run by run
/// (docs/external.md): the files behind them are the caller's, as `experiment` knows none.
pub trait ExternalSamples: Send + Sync {
    /// Run `run`'s six channels in [`crate::axis::Axis::ALL`] order, one value per IMU sample.
    fn samples(&self, run: u64) -> Result<[Vec<f64>; 6]>;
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

/// The manoeuvres run `run` flies: its own draw when the scenario draws a trajectory per
/// run, else run 0's.
pub fn run_motion(scenario: &Scenario, run: u64) -> std::borrow::Cow<'_, motion::MotionConfig> {
    let per_run = scenario.motion.random.as_ref().is_some_and(|r| r.per_run);
    motion::motion_for(&scenario.flight(), if per_run { run } else { 0 })
}

impl Prepared {
    /// Build the reference, the error model and the methods of a scenario.
    pub fn new(scenario: Scenario) -> Result<Prepared> {
        let ctx = scenario.context();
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
        let external = methods.iter().map(|_| None).collect();
        Ok(Prepared {
            external,
            earth,
            scenario,
            reference,
            model,
            methods,
            baseline,
            outages,
        })
    }

    /// Give the external method labelled `label` its samples.
    pub fn set_external(&mut self, label: &str, source: Arc<dyn ExternalSamples>) -> Result<()> {
        let mi = (self.methods.iter())
            .position(|m| m.label == label && m.kind == crate::denoise::EXTERNAL)
            .ok_or_else(|| Error::Input(format!("no external method is labelled `{label}`")))?;
        self.external[mi] = Some(source);
        Ok(())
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
    fn own_reference(&self, run: u64) -> Result<Option<RefSource>> {
        match &self.scenario.motion.random {
            Some(r) if r.per_run && run != 0 => {
                let motion = run_motion(&self.scenario, run);
                Ok(Some(reference_source(&self.scenario, &motion)?))
            }
            _ => Ok(None),
        }
    }

    /// One set of fixes per run: every method is aided by the same GPS noise (paired comparison).
    fn fixes<'a>(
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
    /// is made (see `experiment/pipeline.rs`), so no method's output or series is held whole.
    pub fn run_streaming(
        &self,
        seed: u64,
        run: u64,
        sink: Option<&SeriesSink>,
        within: Within,
    ) -> Result<RunOutput> {
        pipeline::run(self, seed, run, sink, within)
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

/// Results of one method in one run.
#[derive(Debug, Clone)]
pub struct MethodRun {
    /// The metrics the registry's per-run metrics are computed from.
    pub metrics: MethodMetrics,
    /// FOS terms (none for other methods).
    pub fos_terms: FosTerms,
    /// Per-epoch series, for chosen runs only.
    pub series: Option<Series>,
}

/// Results of all methods in one run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Run index.
    pub run: u64,
    /// One entry per method, in scenario order.
    pub methods: Vec<MethodRun>,
}
