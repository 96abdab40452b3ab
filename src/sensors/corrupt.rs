//! Applying an [`ErrorModel`] to a reference IMU series, docs/design.md §6:
//! ỹ = (1 + s)·y + m·(cross-axis) + b₀ + b_GM(t) + b_RW(t) + w(t), then
//! saturation at the input range, then quantisation of the increment.

use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use super::model::{AxisErrors, ErrorModel};
use super::streams::{self, Term};
use super::{random_walk, white};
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

/// The noisy series and, if `keep_bias`, the bias series; without it one axis's bias
/// at a time is held (in one reused buffer), not six.
fn corrupt_keeping(
    model: &ErrorModel,
    reference: &ImuSeries,
    seed: u64,
    run: u64,
    keep_bias: bool,
) -> (ImuSeries, Option<ImuSeries>) {
    let n = reference.len();
    let dt = reference.dt();
    let zeros = || ImuSeries {
        fs_hz: reference.fs_hz,
        t_s: reference.t_s.clone(),
        axes: std::array::from_fn(|_| vec![0.0; n]),
    };
    let mut noisy = zeros();
    let mut bias = keep_bias.then(zeros);
    let mut scratch = Vec::new();
    for axis in Axis::ALL {
        let p = model.axis(axis);
        let b = match bias.as_mut() {
            Some(bias) => &mut bias.axes[axis.index()],
            None => {
                scratch.clear();
                scratch.resize(n, 0.0);
                &mut scratch
            }
        };
        add_bias(b, p, dt, seed, run, axis);
        let out = &mut noisy.axes[axis.index()];
        let triad = if axis.is_gyro() { 0 } else { 3 };
        let own = &reference.axes[axis.index()];
        let c = axis.component();
        for k in 0..n {
            let mut y = (1.0 + p.scale_factor) * own[k] + b[k];
            for j in 0..3 {
                if j != c && p.misalignment[j] != 0.0 {
                    y += p.misalignment[j] * reference.axes[triad + j][k];
                }
            }
            out[k] = y;
        }
        if p.white_density > 0.0 {
            let mut rng = streams::rng(seed, run, axis, Term::White);
            white::add(out, p.white_sigma(reference.fs_hz), &mut rng);
        }
        if p.range.is_finite() {
            for y in out.iter_mut() {
                *y = y.clamp(-p.range, p.range);
            }
        }
        if p.quantization > 0.0 {
            quantize_increments(out, p.quantization, dt);
        }
    }
    (noisy, bias)
}

/// Turn-on + Gauss–Markov + rate-random-walk bias of one axis, each from its own stream.
fn add_bias(b: &mut [f64], p: &AxisErrors, dt: f64, seed: u64, run: u64, axis: Axis) {
    let mut b0 = p.bias;
    if p.bias_sigma > 0.0 {
        let mut rng = streams::rng(seed, run, axis, Term::TurnOnBias);
        let z: f64 = StandardNormal.sample(&mut rng);
        b0 += p.bias_sigma * z;
    }
    if b0 != 0.0 {
        b.iter_mut().for_each(|v| *v += b0);
    }
    if let Some(gm) = p.gauss_markov(dt) {
        let mut rng = streams::rng(seed, run, axis, Term::GaussMarkov);
        gm.add(b, p.gm_start, &mut rng);
    }
    if p.rrw > 0.0 {
        let mut rng = streams::rng(seed, run, axis, Term::RateRandomWalk);
        random_walk::add(b, p.rrw, dt, &mut rng);
    }
}

/// Quantise each sample's increment (y·Δt) to multiples of `step`, carrying the
/// remainder into the next sample as an accumulating increment counter does;
/// the integrated signal then never drifts more than step/2 from the truth
/// (angle / velocity quantisation noise, IEEE Std 952-1997, Annex C).
pub fn quantize_increments(samples: &mut [f64], step: f64, dt: f64) {
    let mut carry = 0.0;
    for y in samples.iter_mut() {
        let inc = *y * dt + carry;
        let q = (inc / step).round() * step;
        carry = inc - q;
        *y = q / dt;
    }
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
