//! Applying an [`ErrorModel`] to a reference IMU series, docs/design.md §6:
//! ỹ = (1 + s)·y + m·(cross-axis) + b₀ + b_GM(t) + b_RW(t) + w(t), then
//! saturation at the input range, then quantisation of the increment.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use super::gauss_markov::GaussMarkov;
use super::model::{AxisErrors, ErrorModel};
use super::random_walk;
use super::streams::{self, Term};
use crate::axis::Axis;
use crate::imu::ImuSeries;

/// Add the errors of `model` to `reference` for Monte Carlo run `run` of master seed `seed`.
///
/// Deterministic: depends only on (seed, run) and the model, never on threads or call order.
pub fn corrupt(model: &ErrorModel, reference: &ImuSeries, seed: u64, run: u64) -> ImuSeries {
    corrupt_keeping(model, reference, seed, run, false).0
}

/// Like [`corrupt`], also returning the slowly varying bias of each axis
/// (turn-on + Gauss–Markov + rate random walk, SI units) that was added.
///
/// The bias series is what a filter estimating sensor biases should recover.
pub fn corrupt_with_truth(
    model: &ErrorModel,
    reference: &ImuSeries,
    seed: u64,
    run: u64,
) -> (ImuSeries, ImuSeries) {
    let (noisy, bias) = corrupt_keeping(model, reference, seed, run, true);
    (noisy, bias.expect("bias kept when asked"))
}

/// The noisy series and, if `keep_bias`, the bias series, in one block of a [`Noise`].
fn corrupt_keeping(
    model: &ErrorModel,
    reference: &ImuSeries,
    seed: u64,
    run: u64,
    keep_bias: bool,
) -> (ImuSeries, Option<ImuSeries>) {
    let n = reference.len();
    let zeros = || ImuSeries {
        fs_hz: reference.fs_hz,
        t_s: reference.t_s.clone(),
        axes: std::array::from_fn(|_| vec![0.0; n]),
    };
    let mut noisy = zeros();
    let mut bias = keep_bias.then(zeros);
    let mut noise = Noise::new(model, reference.fs_hz, seed, run);
    let truth = std::array::from_fn(|i| reference.axes[i].as_slice());
    noise.fill(truth, slices(&mut noisy), bias.as_mut().map(slices));
    (noisy, bias)
}

/// The six axes of `imu` as mutable slices.
fn slices(imu: &mut ImuSeries) -> [&mut [f64]; 6] {
    let [a, b, c, d, e, f] = &mut imu.axes;
    [a, b, c, d, e, f].map(|v| v.as_mut_slice())
}

/// The errors of run `run` of master seed `seed` generated block by block, each source
/// carried from one block to the next: blocks of any sizes give the samples
/// [`corrupt`] gives (each source draws from its own stream, in sample order).
pub struct Noise {
    fs_hz: f64,
    axes: [AxisNoise; 6],
}

/// The error sources of one axis and their states between samples.
struct AxisNoise {
    p: AxisErrors,
    b0: f64,
    gm: Option<(GaussMarkov, f64, ChaCha8Rng)>,
    rw: Option<(f64, f64, ChaCha8Rng)>,
    white: Option<(f64, ChaCha8Rng)>,
    carry: f64,
}

impl AxisNoise {
    /// The sources of `axis` at sample 0 (the turn-on bias and x₀ of the Gauss–Markov drawn).
    fn new(p: AxisErrors, fs_hz: f64, seed: u64, run: u64, axis: Axis) -> Self {
        let dt = 1.0 / fs_hz;
        let rng = |term| streams::rng(seed, run, axis, term);
        let mut b0 = p.bias;
        if p.bias_sigma > 0.0 {
            let z: f64 = StandardNormal.sample(&mut rng(Term::TurnOnBias));
            b0 += p.bias_sigma * z;
        }
        let gm = p.gauss_markov(dt).map(|gm| {
            let mut r = rng(Term::GaussMarkov);
            let x0 = gm.start(p.gm_start, &mut r);
            (gm, x0, r)
        });
        let rw =
            (p.rrw > 0.0).then(|| (random_walk::step(p.rrw, dt), 0.0, rng(Term::RateRandomWalk)));
        let white = (p.white_density > 0.0).then(|| (p.white_sigma(fs_hz), rng(Term::White)));
        AxisNoise {
            p,
            b0,
            gm,
            rw,
            white,
            carry: 0.0,
        }
    }

    /// The bias of the next sample: turn-on + Gauss–Markov + rate random walk.
    #[inline]
    fn bias(&mut self) -> f64 {
        let mut b = 0.0;
        if self.b0 != 0.0 {
            b += self.b0;
        }
        if let Some((gm, x, r)) = &mut self.gm {
            b += *x;
            *x = gm.next(*x, r);
        }
        if let Some((step, x, r)) = &mut self.rw {
            b += *x;
            *x = random_walk::next(*x, *step, r);
        }
        b
    }
}

/// The per-run draws of one axis's errors, in the axis unit (rad/s or m/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drawn {
    /// Turn-on bias: the fixed bias plus its per-run random part.
    pub turn_on_bias: f64,
    /// The Gauss–Markov state at sample 0 (0 without a Gauss–Markov term).
    pub gm_start: f64,
}

impl Noise {
    /// What run's errors drew before sample 0, per axis in `Axis::ALL` order (call it before
    /// [`Noise::fill`], which moves the Gauss–Markov state on).
    pub fn drawn(&self) -> [Drawn; 6] {
        self.axes.each_ref().map(|a| Drawn {
            turn_on_bias: a.b0,
            gm_start: a.gm.as_ref().map_or(0.0, |(_, x0, _)| *x0),
        })
    }

    /// The errors of `model` on an IMU sampled at `fs_hz`, for run `run`, at sample 0.
    pub fn new(model: &ErrorModel, fs_hz: f64, seed: u64, run: u64) -> Self {
        Noise {
            fs_hz,
            axes: Axis::ALL.map(|a| AxisNoise::new(*model.axis(a), fs_hz, seed, run, a)),
        }
    }

    /// The next samples of every axis, as many as `out[0]` holds, over the error-free
    /// samples `truth` (as many, in `Axis::ALL` order; the bias added, into `bias` if
    /// given): ỹ = (1 + s)·y + m·(cross-axis) + b + w, saturated, quantised.
    pub fn fill(
        &mut self,
        truth: [&[f64]; 6],
        out: [&mut [f64]; 6],
        mut bias: Option<[&mut [f64]; 6]>,
    ) {
        let len = out[0].len();
        debug_assert!(truth.iter().all(|t| t.len() == len), "one truth per sample");
        let dt = 1.0 / self.fs_hz;
        for axis in Axis::ALL {
            let i = axis.index();
            let s = &mut self.axes[i];
            let p = s.p;
            let triad = if axis.is_gyro() { 0 } else { 3 };
            let c = axis.component();
            let own = truth[i];
            for (j, y) in out[i].iter_mut().enumerate() {
                let b = s.bias();
                if let Some(bias) = bias.as_mut() {
                    bias[i][j] = b;
                }
                let mut v = (1.0 + p.scale_factor) * own[j] + b;
                for m in 0..3 {
                    if m != c && p.misalignment[m] != 0.0 {
                        v += p.misalignment[m] * truth[triad + m][j];
                    }
                }
                if let Some((sigma, rng)) = &mut s.white {
                    let n: f64 = StandardNormal.sample(rng);
                    v += *sigma * n;
                }
                if p.range.is_finite() {
                    v = v.clamp(-p.range, p.range);
                }
                if p.quantization > 0.0 {
                    v = quantize_one(v, p.quantization, dt, &mut s.carry);
                }
                *y = v;
            }
        }
    }
}

/// Quantise each sample's increment (y·Δt) to multiples of `step`, carrying the
/// remainder into the next sample as an accumulating increment counter does;
/// the integrated signal then never drifts more than step/2 from the truth
/// (angle / velocity quantisation noise, IEEE Std 952-1997, Annex C).
pub fn quantize_increments(samples: &mut [f64], step: f64, dt: f64) {
    let mut carry = 0.0;
    for y in samples.iter_mut() {
        *y = quantize_one(*y, step, dt, &mut carry);
    }
}

/// One sample of [`quantize_increments`], the remainder carried in `carry`.
#[inline]
fn quantize_one(y: f64, step: f64, dt: f64, carry: &mut f64) -> f64 {
    let inc = y * dt + *carry;
    let q = (inc / step).round() * step;
    *carry = inc - q;
    q / dt
}

/// [`corrupt`] for several runs in parallel (rayon); the result for each run
/// equals a single `corrupt(model, reference, seed, run)` call.
pub fn corrupt_many(
    model: &ErrorModel,
    reference: &ImuSeries,
    seed: u64,
    runs: &[u64],
) -> Vec<ImuSeries> {
    runs.par_iter()
        .map(|&run| corrupt(model, reference, seed, run))
        .collect()
}
