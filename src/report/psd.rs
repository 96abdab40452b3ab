//! Welch power spectral density and the per-axis PSD figures (the paper's Figure 7).

use std::path::Path;

use plotters::style::RGBColor;
use realfft::RealFftPlanner;

use super::data::{Results, select, sorted_by, values};
use super::style::{self, LineFigure, LinePanel, Series};
use super::{Figure, Section, axis_title};
use crate::axis::Axis;
use crate::error::{Error, Result};

/// A one-sided power spectral density estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Psd {
    /// Bin frequencies 0, fs/n, …, fs/2, Hz.
    pub freq_hz: Vec<f64>,
    /// Density in (signal unit)²/Hz.
    pub density: Vec<f64>,
    /// Number of averaged segments.
    pub segments: usize,
}

/// Welch's averaged periodogram (Welch 1967, IEEE Trans. Audio Electroacoust. 15(2)):
/// periodic Hann window of `nperseg` samples, 50 % overlap, each segment's mean removed,
/// one-sided density scaled by 1/(fs·Σw²) with the non-DC, non-Nyquist bins doubled —
/// the conventions of `scipy.signal.welch(x, fs, 'hann', nperseg)`. Trailing samples that
/// do not fill a segment are dropped.
pub fn welch(x: &[f64], fs_hz: f64, nperseg: usize) -> Result<Psd> {
    check_welch(x, fs_hz, nperseg)?;
    let step = nperseg / 2;
    let window = hann_periodic(nperseg);
    let s2: f64 = window.iter().map(|w| w * w).sum();
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(nperseg);
    let mut input = fft.make_input_vec();
    let mut spectrum = fft.make_output_vec();
    let nbins = nperseg / 2 + 1;
    let mut acc = vec![0.0; nbins];
    let segments = (x.len() - nperseg) / step + 1;
    for s in 0..segments {
        let seg = &x[s * step..s * step + nperseg];
        let mean = seg.iter().sum::<f64>() / nperseg as f64;
        for ((d, &v), &w) in input.iter_mut().zip(seg).zip(&window) {
            *d = (v - mean) * w;
        }
        fft.process(&mut input, &mut spectrum)
            .map_err(|e| Error::Input(format!("welch: FFT failed: {e}")))?;
        for (a, c) in acc.iter_mut().zip(&spectrum) {
            *a += c.norm_sqr();
        }
    }
    let scale = 1.0 / (fs_hz * s2 * segments as f64);
    let density: Vec<f64> = acc
        .iter()
        .enumerate()
        .map(|(k, a)| {
            let one_sided = if k == 0 || (nperseg.is_multiple_of(2) && k == nbins - 1) {
                1.0
            } else {
                2.0
            };
            a * scale * one_sided
        })
        .collect();
    let freq_hz = (0..nbins)
        .map(|k| k as f64 * fs_hz / nperseg as f64)
        .collect();
    Ok(Psd {
        freq_hz,
        density,
        segments,
    })
}

/// Reject a rate, segment length or signal [`welch`] cannot work with.
fn check_welch(x: &[f64], fs_hz: f64, nperseg: usize) -> Result<()> {
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(Error::invalid("welch", "fs_hz", "must be positive"));
    }
    if nperseg < 2 {
        return Err(Error::invalid("welch", "nperseg", "must be at least 2"));
    }
    if x.len() < nperseg {
        return Err(Error::invalid(
            "welch",
            "nperseg",
            format!("{nperseg} exceeds the signal length {}", x.len()),
        ));
    }
    Ok(())
}

/// The periodic Hann window of `n` samples, sin²(πi/n).
fn hann_periodic(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let s = (std::f64::consts::PI * i as f64 / n as f64).sin();
            s * s
        })
        .collect()
}

/// Segment length for a signal of `n` samples: the largest power of two giving at least
/// 8 half-overlapping segments, but no shorter than 64 samples (or `n`).
pub fn default_nperseg(n: usize) -> usize {
    let mut m = 64usize;
    while (n.saturating_sub(2 * m)) / m + 1 >= 8 {
        m *= 2;
    }
    m.min(n)
}

/// Decibels of a density (floor at 1e-30 so zeros stay finite).
fn db(p: f64) -> f64 {
    10.0 * p.max(1e-30).log10()
}

/// Methods and reference go through the same estimate, so their curves stay comparable.
fn spectrum_series(
    x: &[f64],
    fs: f64,
    label: String,
    color: RGBColor,
    width: u32,
) -> Result<Series> {
    let p = welch(x, fs, default_nperseg(x.len()))?;
    Ok(Series {
        label,
        color,
        width,
        band: false,
        points: p
            .freq_hz
            .iter()
            .zip(&p.density)
            .filter(|(f, _)| **f > 0.0)
            .map(|(&f, &d)| (f, db(d)))
            .collect(),
    })
}

/// The spectra of every method's output on one axis of the series run, then the
/// reference's (empty when no method has a usable signal).
fn axis_series(
    r: &Results,
    sig: &crate::io::Table,
    run: i64,
    axis: Axis,
    fs: f64,
) -> Result<Vec<Series>> {
    let mut series = Vec::new();
    for m in &r.methods {
        let rows = sorted_by(sig, "t_s", select(sig, &m.label, &[("run", run)]));
        let x: Vec<f64> = values(sig, axis.column(), &rows);
        if x.len() < 64 || x.iter().any(|v| !v.is_finite()) {
            continue;
        }
        series.push(spectrum_series(&x, fs, m.label.clone(), m.color, 2)?);
    }
    if series.is_empty() {
        return Ok(series);
    }
    // The reference has no noise, so its PSD mostly sits far below: draw it last as a
    // thin black line to show where the motion energy is.
    let refx: Vec<f64> = r
        .reference_column(axis.column())?
        .into_iter()
        .filter(|v| v.is_finite())
        .collect();
    if refx.len() >= 64 {
        series.push(spectrum_series(
            &refx,
            fs,
            "reference".into(),
            style::REFERENCE,
            1,
        )?);
    }
    Ok(series)
}

/// The PSD figure of one axis from its spectra.
fn axis_figure(series: Vec<Series>, axis: Axis, run: i64, fs: f64) -> LineFigure {
    let unit = if axis.is_gyro() {
        "(rad/s)²/Hz"
    } else {
        "(m/s²)²/Hz"
    };
    // Limit the y range to the methods' spectra (plus 10 dB), so a reference far below
    // the noise floor does not squash them.
    let methods_db = series
        .iter()
        .filter(|s| s.label != "reference")
        .flat_map(|s| s.points.iter().map(|p| p.1));
    let (lo, hi) = style::range(methods_db, 0.05);
    // The lowest bin above 0 Hz (a log axis cannot show 0 Hz).
    let f_min = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .fold(f64::INFINITY, f64::min)
        .min(fs / 4.0);
    LineFigure {
        title: format!("Power spectral density, {} (run {run})", axis_title(axis)),
        panels: vec![(
            LinePanel {
                caption: "Welch: Hann window, 50 % overlap, one-sided; log frequency axis".into(),
                x_desc: "frequency (Hz)".into(),
                y_desc: format!("PSD (dB re 1 {unit})"),
                series,
                x_range: Some((f_min, fs / 2.0)),
                log_x: true,
                y_range: Some((lo - 10.0, hi)),
                ..Default::default()
            },
            1,
        )],
        size: style::SIZE,
    }
}

/// One PSD figure per axis: reference and every method of the series run.
pub fn figures(r: &Results, out: &Path, figs: &mut Vec<Figure>) -> Result<()> {
    let Some((sig, run, t_ref)) = r.series_signals()? else {
        return Ok(());
    };
    let fs = 1.0 / (t_ref[1] - t_ref[0]);
    for axis in Axis::ALL {
        let series = axis_series(r, sig, run, axis, fs)?;
        if series.is_empty() {
            continue;
        }
        let fig = axis_figure(series, axis, run, fs);
        let title = fig.title.clone();
        let name = format!("psd_{}", axis.name());
        figs.push(Figure::rendered(&fig, out, name, title, Section::Psd)?);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn white_noise_has_the_analytic_level() {
        // One-sided density of white noise of variance σ² sampled at fs is 2σ²/fs.
        let (fs, sigma) = (100.0, 0.5);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = Normal::new(0.0, sigma).unwrap();
        let x: Vec<f64> = (0..200_000).map(|_| n.sample(&mut rng)).collect();
        let p = welch(&x, fs, 256).unwrap();
        assert_eq!(p.freq_hz.len(), 129);
        assert_eq!(p.segments, (200_000 - 256) / 128 + 1);
        let level = 2.0 * sigma * sigma / fs;
        let inner = &p.density[1..128];
        let mean = inner.iter().sum::<f64>() / inner.len() as f64;
        // ~1560 segments: each bin's relative standard error is about 1/√(0.9·1560) ≈ 2.7 %,
        // the mean over 127 bins about 0.3 %.
        assert!((mean / level - 1.0).abs() < 0.02, "mean {mean} vs {level}");
        // Bin 1 lies in the Hann main lobe of DC, so removing each segment's mean takes
        // some of its power (≈ 20 % here, as in scipy); the bins above are untouched.
        assert!(p.density[1] < level);
        for &d in &p.density[2..128] {
            assert!((d / level - 1.0).abs() < 0.15, "bin {d} vs {level}");
        }
        // DC is not doubled and the mean is removed per segment: it is near zero.
        assert!(p.density[0] < 0.5 * level);
    }

    #[test]
    fn sinusoid_peak_sits_at_its_frequency_with_its_power() {
        // A cos of amplitude A on bin k0 gives a peak 2|X|²/(fs Σw²) = A²(Σw)²/(2 fs Σw²) there,
        // and its total power A²/2 is the integral of the density.
        let (fs, n, amp) = (64.0, 512usize, 3.0);
        let k0 = 40usize;
        let f0 = k0 as f64 * fs / n as f64;
        let x: Vec<f64> = (0..8192)
            .map(|i| amp * (2.0 * std::f64::consts::PI * f0 * i as f64 / fs + 0.3).cos())
            .collect();
        let p = welch(&x, fs, n).unwrap();
        let kmax = (0..p.density.len())
            .max_by(|&a, &b| p.density[a].total_cmp(&p.density[b]))
            .unwrap();
        assert_eq!(kmax, k0);
        assert!((p.freq_hz[kmax] - f0).abs() < 1e-12);
        let w: Vec<f64> = (0..n)
            .map(|i| (std::f64::consts::PI * i as f64 / n as f64).sin().powi(2))
            .collect();
        let s1: f64 = w.iter().sum();
        let s2: f64 = w.iter().map(|v| v * v).sum();
        let peak = amp * amp * s1 * s1 / (2.0 * fs * s2);
        assert!(
            (p.density[k0] / peak - 1.0).abs() < 1e-9,
            "{} vs {peak}",
            p.density[k0]
        );
        let df = fs / n as f64;
        let power: f64 = p.density.iter().sum::<f64>() * df;
        assert!((power / (amp * amp / 2.0) - 1.0).abs() < 1e-9, "{power}");
    }

    #[test]
    fn matches_scipy_welch() {
        // Golden values from scipy 1.x:
        //   x = sin(0.37 n) + 0.1 cos(1.3 n) + 0.001 n, n = 0..300
        //   f, p = scipy.signal.welch(x, fs=10.0, window='hann', nperseg=64)
        let x: Vec<f64> = (0..300)
            .map(|n| {
                let n = n as f64;
                (0.37 * n).sin() + 0.1 * (1.3 * n).cos() + 0.001 * n
            })
            .collect();
        let p = welch(&x, 10.0, 64).unwrap();
        assert_eq!(p.density.len(), 33);
        let golden = [
            (0, 0.008433503318763023),
            (1, 0.0027715485284889006),
            (10, 2.6510883437153618e-06),
            (32, 7.886857329322504e-11),
        ];
        for (k, want) in golden {
            assert!(
                (p.density[k] / want - 1.0).abs() < 1e-9,
                "bin {k}: {} vs {want}",
                p.density[k]
            );
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        let x = vec![0.0; 100];
        assert!(
            welch(&x, 0.0, 32)
                .unwrap_err()
                .to_string()
                .contains("fs_hz")
        );
        assert!(
            welch(&x, 10.0, 1)
                .unwrap_err()
                .to_string()
                .contains("nperseg")
        );
        assert!(
            welch(&x, 10.0, 101)
                .unwrap_err()
                .to_string()
                .contains("nperseg")
        );
    }

    #[test]
    fn default_segment_gives_enough_averages() {
        assert_eq!(default_nperseg(9000), 1024);
        assert_eq!(default_nperseg(1000), 128);
        assert_eq!(default_nperseg(50), 50);
    }
}
