//! Overlapping Allan deviation at octave-spaced cluster times, and the standard
//! read-offs (IEEE Std 952-1997 Annex C; El-Sheimy, Hou & Niu, IEEE TIM 57(1), 2008).

use crate::error::{Error, Result};

/// One point of an Allan deviation curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllanPoint {
    /// Cluster time τ = m/fs, s.
    pub tau_s: f64,
    /// Cluster size m in samples.
    pub m: usize,
    /// Overlapping Allan deviation σ_A(τ), in the unit of the input samples.
    pub adev: f64,
    /// Number of overlapping second differences averaged (N − 2m + 1).
    pub n_terms: usize,
    /// Approximate 1σ relative error 1/√(2(N/m − 1)) (IEEE Std 952 Annex C,
    /// non-overlapping clusters; conservative for the overlapping estimate).
    pub rel_error: f64,
}

/// Overlapping Allan deviation of `samples` taken at `fs_hz`, for m = 1, 2, 4, ... while 2m ≤ N.
///
/// With θ_k = Δt·Σ_{i<k} y_i (k = 0..N),
/// σ²(τ) = Σ_{k=0}^{N−2m} (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2τ²(N − 2m + 1)),
/// which costs O(N) per τ. The mean is removed first: it cancels in the second
/// difference but would cost precision in the cumulative sum (e.g. gravity on acc_z).
pub fn allan_deviation(samples: &[f64], fs_hz: f64) -> Result<Vec<AllanPoint>> {
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(Error::Input(format!(
            "Allan deviation: sample rate must be a positive number, got {fs_hz}"
        )));
    }
    let n = samples.len();
    if n < 2 {
        return Err(Error::Input(format!(
            "Allan deviation needs at least 2 samples, got {n}"
        )));
    }
    if let Some(i) = samples.iter().position(|v| !v.is_finite()) {
        return Err(Error::Input(format!(
            "Allan deviation: sample {i} is not finite ({})",
            samples[i]
        )));
    }
    let dt = 1.0 / fs_hz;
    let mean = samples.iter().sum::<f64>() / n as f64;
    let mut theta = Vec::with_capacity(n + 1);
    theta.push(0.0);
    let mut acc = 0.0;
    for &y in samples {
        acc += (y - mean) * dt;
        theta.push(acc);
    }
    let mut points = Vec::new();
    let mut m = 1usize;
    while 2 * m <= n {
        let terms = n - 2 * m + 1;
        let mut s = 0.0;
        for k in 0..terms {
            let d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k];
            s += d * d;
        }
        let tau = m as f64 * dt;
        let avar = s / (2.0 * tau * tau * terms as f64);
        let clusters = n as f64 / m as f64;
        points.push(AllanPoint {
            tau_s: tau,
            m,
            adev: avar.sqrt(),
            n_terms: terms,
            rel_error: 1.0 / (2.0 * (clusters - 1.0)).sqrt(),
        });
        m *= 2;
    }
    Ok(points)
}

/// White noise of density N: σ_A(T) = N/√T (docs/design.md §6).
pub fn white_adev(density: f64, tau_s: f64) -> f64 {
    density / tau_s.sqrt()
}

/// First-order Gauss–Markov (σ, τ_c): σ_A²(T) = (2σ²τ_c/T)[1 − (τ_c/2T)(3 − 4e^{−T/τ_c} + e^{−2T/τ_c})]
/// (docs/design.md §6; peak 0.6174σ at T = 1.893τ_c).
pub fn gauss_markov_adev(sigma: f64, tau_c: f64, tau_s: f64) -> f64 {
    let r = tau_s / tau_c;
    let bracket = 1.0 - (3.0 - 4.0 * (-r).exp() + (-2.0 * r).exp()) / (2.0 * r);
    (2.0 * sigma * sigma / r * bracket).sqrt()
}

/// Rate random walk K: σ_A(T) = K√(T/3) (docs/design.md §6).
pub fn rrw_adev(k: f64, tau_s: f64) -> f64 {
    k * (tau_s / 3.0).sqrt()
}

/// Flicker-floor factor: σ_A at the floor = √(2 ln 2/π)·B ≈ 0.664 B (IEEE Std 952 Annex C).
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664_282_5;

/// Largest relative error of a point used in the rate-random-walk fit: the last
/// octaves average a handful of clusters and would dominate the fit otherwise.
pub const RRW_FIT_MAX_REL_ERROR: f64 = 0.3;

/// Read-offs of an Allan deviation curve, SI units of the input signal `u`
/// (rad/s for gyros, m/s² for accelerometers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllanSummary {
    /// White-noise density (ARW / VRW) = σ_A(1 s)·√(1 s), in u·√s
    /// (log-log interpolation; `None` when τ = 1 s is outside the curve).
    pub white_density: Option<f64>,
    /// Bias-instability B = min σ_A / 0.664, in u.
    pub bias_instability: Option<f64>,
    /// τ at the minimum of the curve, s.
    pub bias_instability_tau_s: Option<f64>,
    /// Rate random walk K from a slope-½ fit after the minimum, in u/√s.
    pub rrw: Option<f64>,
    /// Free least-squares log-log slope over the points of the RRW fit (≈ +0.5 when RRW dominates).
    pub rrw_slope: Option<f64>,
    /// Number of points used in the RRW fit.
    pub rrw_points: usize,
}

/// Read ARW/VRW, bias instability and RRW off an Allan deviation curve.
pub fn summarize(points: &[AllanPoint]) -> AllanSummary {
    let white_density = interpolate_loglog(points, 1.0);
    let imin = points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.adev > 0.0)
        .min_by(|a, b| a.1.adev.total_cmp(&b.1.adev))
        .map(|(i, _)| i);
    let (bias_instability, bias_instability_tau_s) = match imin {
        Some(i) => (
            Some(points[i].adev / BIAS_INSTABILITY_FACTOR),
            Some(points[i].tau_s),
        ),
        None => (None, None),
    };
    let fit: Vec<&AllanPoint> = match imin {
        Some(i) => points[i + 1..]
            .iter()
            .filter(|p| p.adev > 0.0 && p.rel_error <= RRW_FIT_MAX_REL_ERROR)
            .collect(),
        None => Vec::new(),
    };
    let (rrw, rrw_slope) = if fit.len() >= 2 {
        // ln σ = ln K + ½ ln(T/3): with the slope fixed, ln K is the mean residual.
        let ln_k = fit
            .iter()
            .map(|p| p.adev.ln() - 0.5 * (p.tau_s / 3.0).ln())
            .sum::<f64>()
            / fit.len() as f64;
        let xs: Vec<f64> = fit.iter().map(|p| p.tau_s.ln()).collect();
        let ys: Vec<f64> = fit.iter().map(|p| p.adev.ln()).collect();
        let mx = xs.iter().sum::<f64>() / xs.len() as f64;
        let my = ys.iter().sum::<f64>() / ys.len() as f64;
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
        (Some(ln_k.exp()), Some(sxy / sxx))
    } else {
        (None, None)
    };
    AllanSummary {
        white_density,
        bias_instability,
        bias_instability_tau_s,
        rrw,
        rrw_slope,
        rrw_points: if rrw.is_some() { fit.len() } else { 0 },
    }
}

/// σ_A at `tau_s` by linear interpolation of ln σ against ln τ between the bracketing points.
pub fn interpolate_loglog(points: &[AllanPoint], tau_s: f64) -> Option<f64> {
    points.windows(2).find_map(|w| {
        let (a, b) = (&w[0], &w[1]);
        if a.tau_s <= tau_s && tau_s <= b.tau_s && a.adev > 0.0 && b.adev > 0.0 {
            let f = (tau_s.ln() - a.tau_s.ln()) / (b.tau_s.ln() - a.tau_s.ln());
            Some((a.adev.ln() + f * (b.adev.ln() - a.adev.ln())).exp())
        } else {
            None
        }
    })
}

/// What a signal measures, for the units of the read-offs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalKind {
    /// Angular rate in rad/s: ARW °/√h, bias instability °/h, RRW °/h/√h.
    Gyro,
    /// Specific force in m/s²: VRW m/s/√h, bias instability mg, RRW mg/√h.
    Acc,
    /// Anything else: SI read-offs in the signal's own unit u.
    Other,
}

impl SignalKind {
    /// Guess from a column name: `gyro_*` → Gyro, `acc_*` → Acc, else Other.
    pub fn from_column(name: &str) -> SignalKind {
        let n = name.to_ascii_lowercase();
        if n.starts_with("gyro") {
            SignalKind::Gyro
        } else if n.starts_with("acc") {
            SignalKind::Acc
        } else {
            SignalKind::Other
        }
    }
}

/// One row of a read-off table.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryLine {
    /// Quantity (`ARW`, `VRW`, `white density`, `bias instability`, `RRW`, `RRW slope`).
    pub name: &'static str,
    /// Value in `unit`.
    pub value: f64,
    /// Unit text.
    pub unit: &'static str,
    /// τ the value was read at, s, where meaningful.
    pub tau_s: Option<f64>,
}

impl AllanSummary {
    /// Rows in the customary units of `kind` (the CLI's table), skipping read-offs that are absent.
    pub fn lines(&self, kind: SignalKind) -> Vec<SummaryLine> {
        let deg = 180.0 / std::f64::consts::PI;
        let mg = 1.0 / (crate::earth::G0 * 1e-3);
        // (white name, white factor, white unit, BI factor, BI unit, RRW factor, RRW unit)
        let (wn, wf, wu, bf, bu, rf, ru) = match kind {
            SignalKind::Gyro => (
                "ARW",
                deg * 60.0,
                "deg/rt-h",
                deg * 3600.0,
                "deg/h",
                deg * 3600.0 * 60.0,
                "deg/h/rt-h",
            ),
            SignalKind::Acc => ("VRW", 60.0, "m/s/rt-h", mg, "mg", mg * 60.0, "mg/rt-h"),
            SignalKind::Other => ("white density", 1.0, "u*rt-s", 1.0, "u", 1.0, "u/rt-s"),
        };
        let mut v = Vec::new();
        if let Some(w) = self.white_density {
            v.push(SummaryLine {
                name: wn,
                value: w * wf,
                unit: wu,
                tau_s: Some(1.0),
            });
        }
        if let Some(b) = self.bias_instability {
            v.push(SummaryLine {
                name: "bias instability",
                value: b * bf,
                unit: bu,
                tau_s: self.bias_instability_tau_s,
            });
        }
        if let Some(k) = self.rrw {
            v.push(SummaryLine {
                name: "RRW",
                value: k * rf,
                unit: ru,
                tau_s: None,
            });
        }
        if let Some(s) = self.rrw_slope {
            v.push(SummaryLine {
                name: "RRW slope",
                value: s,
                unit: "",
                tau_s: None,
            });
        }
        v
    }
}

/// An Allan analysis of one column of a table (what `insbench allan` prints and writes).
#[derive(Debug, Clone)]
pub struct AllanAnalysis {
    /// The column analysed.
    pub column: String,
    /// Samples used (rows of the run, trailing empty cells dropped).
    pub n: usize,
    /// Sample rate, Hz (given, or from the `t_s` column).
    pub fs_hz: f64,
    /// The curve.
    pub points: Vec<AllanPoint>,
    /// The read-offs.
    pub summary: AllanSummary,
    /// Reasons the read-offs may not mean what their names say.
    pub warnings: Vec<String>,
}

/// Analyse `column` of `t` (read from `file`), the rows of `run` when there is a `run`
/// column, at `rate` Hz or the rate the `t_s` column gives.
///
/// Trailing empty cells are dropped: a reference table's last epoch has no IMU sample.
pub fn analyse_table(
    t: &crate::io::Table,
    file: &std::path::Path,
    column: &str,
    rate: Option<f64>,
    run: i64,
) -> Result<AllanAnalysis> {
    use crate::io::Column;
    let mut rows: Vec<usize> = match t.column("run") {
        Some(Column::I64(r)) => (0..r.len()).filter(|&i| r[i] == run).collect(),
        Some(Column::F64(r)) => (0..r.len()).filter(|&i| r[i] == Some(run as f64)).collect(),
        _ => (0..t.n_rows()).collect(),
    };
    let all = t.f64_column(column, file)?;
    while rows.last().is_some_and(|&i| all[i].is_nan()) {
        rows.pop();
    }
    if rows.len() < 2 {
        return Err(Error::Data {
            file: file.to_path_buf(),
            message: format!("fewer than two samples of `{column}` for run {run}"),
        });
    }
    let x: Vec<f64> = rows.iter().map(|&i| all[i]).collect();
    let fs_hz = match rate {
        Some(r) => r,
        None => {
            let ts = t.f64_column("t_s", file).map_err(|e| Error::Data {
                file: file.to_path_buf(),
                message: format!("no --rate given and no time column: {e}"),
            })?;
            let (a, b) = (ts[rows[0]], ts[rows[rows.len() - 1]]);
            (rows.len() - 1) as f64 / (b - a)
        }
    };
    let points = allan_deviation(&x, fs_hz).map_err(|e| Error::Data {
        file: file.to_path_buf(),
        message: format!("column `{column}`: {e}"),
    })?;
    let summary = summarize(&points);
    let warnings = warnings(&x, &points, &summary);
    Ok(AllanAnalysis {
        column: column.to_string(),
        n: x.len(),
        fs_hz,
        points,
        summary,
        warnings,
    })
}

/// How far the signal may vary beyond its sample-to-sample noise before it counts as motion.
const MOTION_RATIO: f64 = 3.0;

/// Why the read-offs of `x` may mislead: motion on the channel, or a record too short.
///
/// The read-offs assume a static sensor whose curve falls (white noise), flattens (bias
/// instability) and rises with slope +½ (rate random walk) (IEEE Std 952 Annex C).
pub fn warnings(x: &[f64], points: &[AllanPoint], s: &AllanSummary) -> Vec<String> {
    let mut w = Vec::new();
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let std = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    let diff = x.windows(2).map(|p| (p[1] - p[0]).powi(2)).sum::<f64>() / (n - 1.0);
    let white = (diff / 2.0).sqrt();
    if std > MOTION_RATIO * white {
        w.push(format!(
            "the signal varies {:.0}x more than its sample-to-sample noise: the channel carries \
             motion (or a large drift); the read-offs assume a static sensor and do not hold",
            std / white
        ));
    }
    if let (Some(tau), Some(first), Some(last)) =
        (s.bias_instability_tau_s, points.first(), points.last())
    {
        if tau == first.tau_s {
            w.push(
                "the deviation is smallest at the shortest tau: no white-noise region, so the \
                 bias instability is not a read-off"
                    .into(),
            );
        } else if tau == last.tau_s {
            w.push(format!(
                "the deviation still falls at the longest tau ({:.3} s): the record is too short \
                 for a bias-instability read-off (the value is an upper bound) and for RRW",
                last.tau_s
            ));
        }
    }
    if let Some(slope) = s.rrw_slope
        && (slope - 0.5).abs() > 0.25
    {
        w.push(format!(
            "the rising part has slope {slope:.2}, not +0.5: it is not rate random walk \
             (slope +1 is a rate ramp, e.g. motion)"
        ));
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(f: impl Fn(f64) -> f64, n: usize) -> Vec<AllanPoint> {
        (0..16)
            .map(|i| {
                let m = 1usize << i;
                let tau = m as f64 / 10.0;
                AllanPoint {
                    tau_s: tau,
                    m,
                    adev: f(tau),
                    n_terms: n - 2 * m + 1,
                    rel_error: 1.0 / (2.0 * (n as f64 / m as f64 - 1.0)).sqrt(),
                }
            })
            .collect()
    }

    #[test]
    fn readoffs_on_analytic_curves() {
        let n = 10_000_000;
        let w = summarize(&curve(|t| white_adev(0.02, t), n));
        assert!((w.white_density.unwrap() / 0.02 - 1.0).abs() < 1e-12);
        assert!(w.rrw.is_none());
        let r = summarize(&curve(|t| rrw_adev(3e-4, t), n));
        assert!((r.rrw.unwrap() / 3e-4 - 1.0).abs() < 1e-12);
        assert!((r.rrw_slope.unwrap() - 0.5).abs() < 1e-12);
        let b = summarize(&curve(|_| 0.664_282_5 * 7.0, n));
        assert!((b.bias_instability.unwrap() - 7.0).abs() < 1e-9);
    }

    #[test]
    fn gm_closed_form_peak() {
        // docs/design.md §6: peak 0.6174σ at T = 1.893τ.
        let v = gauss_markov_adev(1.0, 1.0, 1.893);
        assert!((v - 0.6174).abs() < 1e-3, "{v}");
        assert!(gauss_markov_adev(1.0, 1.0, 1.7) < v && gauss_markov_adev(1.0, 1.0, 2.1) < v);
    }

    #[test]
    fn constant_signal_has_zero_adev() {
        let p = allan_deviation(&[9.8; 100], 10.0).unwrap();
        assert!(p.iter().all(|p| p.adev < 1e-12));
        assert_eq!(p.last().unwrap().m, 32);
    }

    #[test]
    fn bad_input_is_rejected() {
        assert!(allan_deviation(&[1.0], 10.0).is_err());
        assert!(allan_deviation(&[1.0, 2.0], 0.0).is_err());
        assert!(allan_deviation(&[1.0, f64::NAN, 2.0], 1.0).is_err());
    }

    #[test]
    fn matches_direct_definition() {
        // Overlapping AVAR from cluster means, computed the slow way.
        let y: Vec<f64> = (0..257)
            .map(|i| ((i * 7919) % 101) as f64 * 0.01 + (i as f64 * 0.3).sin())
            .collect();
        let fs = 4.0;
        for p in allan_deviation(&y, fs).unwrap() {
            let m = p.m;
            let mean = |k: usize| y[k..k + m].iter().sum::<f64>() / m as f64;
            let terms = y.len() - 2 * m + 1;
            let s: f64 = (0..terms).map(|k| (mean(k + m) - mean(k)).powi(2)).sum();
            let direct = (s / (2.0 * terms as f64)).sqrt();
            assert!(
                (p.adev - direct).abs() <= 1e-10 * direct.max(1e-300),
                "m={m}: {} vs {direct}",
                p.adev
            );
        }
    }

    #[test]
    fn a_moving_channel_and_a_short_record_are_flagged() {
        let fs = 100.0;
        let noise = |i: usize| ((i as f64 * 12.9898).sin() * 43758.5453).fract() - 0.5;
        let still: Vec<f64> = (0..20_000).map(noise).collect();
        let pts = allan_deviation(&still, fs).unwrap();
        let s = summarize(&pts);
        let w = warnings(&still, &pts, &s);
        assert!(!w.iter().any(|m| m.contains("motion")), "{w:?}");
        // White noise alone never flattens: too short for a bias-instability read-off.
        assert!(w.iter().any(|m| m.contains("too short")), "{w:?}");
        let moving: Vec<f64> = (0..20_000)
            .map(|i| noise(i) + 5.0 * (i as f64 / fs * 0.2).sin())
            .collect();
        let pts = allan_deviation(&moving, fs).unwrap();
        let w = warnings(&moving, &pts, &summarize(&pts));
        assert!(w.iter().any(|m| m.contains("motion")), "{w:?}");
    }
}
