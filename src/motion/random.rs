//! Seeded random land-vehicle trajectories (docs/trajectories.md).
//!
//! Each of the forward-acceleration and yaw-rate channels gets a sequence of
//! Hann-windowed manoeuvres. On the `"segment"` grid the run is cut into
//! segments (15 s by default, the paper's de-noising segment) and each channel
//! gets one manoeuvre per segment; on the `"free"` grid (the default) each
//! channel's manoeuvres have lengths and gaps drawn from ranges, so they start
//! and end independently of any de-noising segment. With probability
//! `dc_share` a manoeuvre is DC (the bare window: a net speed or heading
//! change); otherwise it is an oscillation of a whole number (≥ 2) of carrier
//! cycles inside its own window, whose integral is exactly zero, so speed and
//! heading come back. The draws come from a ChaCha stream of their own per
//! (seed, run), so a trajectory depends on nothing else.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use super::{Manoeuvre, MotionConfig, Window};
use crate::error::{Error, Result};

fn default_segment() -> f64 {
    15.0
}
fn default_margin() -> f64 {
    0.5
}
fn default_lateral() -> f64 {
    4.0
}
fn default_manoeuvre() -> [f64; 2] {
    [8.0, 22.0]
}
fn default_gap() -> [f64; 2] {
    [0.0, 4.0]
}

/// Where the manoeuvres of a random trajectory lie in time.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Grid {
    /// One manoeuvre per channel in every `segment_s` segment, `margin_s` from its edges:
    /// aligned with a de-noiser that uses the same segments (the favourable case).
    Segment,
    /// Lengths drawn from `manoeuvre_s` and gaps from `gap_s`, per channel: no
    /// manoeuvre boundary follows any segment grid.
    #[default]
    Free,
}

/// The `[motion.random]` table: ranges the manoeuvres are drawn from.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RandomMotion {
    /// Where the manoeuvres lie: on the segment grid or free (default).
    #[serde(default)]
    pub grid: Grid,
    /// Free grid: range of manoeuvre lengths `[lo, hi]`, s.
    #[serde(default = "default_manoeuvre")]
    pub manoeuvre_s: [f64; 2],
    /// Free grid: range of the pause before each manoeuvre `[lo, hi]`, s.
    #[serde(default = "default_gap")]
    pub gap_s: [f64; 2],
    /// Segment grid: segment length, s (one manoeuvre per channel per segment).
    #[serde(default = "default_segment")]
    pub segment_s: f64,
    /// Segment grid: gap between a manoeuvre's window and its segment's edges, s.
    #[serde(default = "default_margin")]
    pub margin_s: f64,
    /// Share of manoeuvres that are DC (net speed or heading change), in [0, 1].
    pub dc_share: f64,
    /// Range of forward-acceleration amplitudes `[lo, hi]`, m/s².
    pub accel_amplitude_mps2: [f64; 2],
    /// Range of yaw-rate amplitudes `[lo, hi]`, °/s.
    pub yaw_rate_amplitude_deg_s: [f64; 2],
    /// Range of oscillation carriers `[lo, hi]`, Hz (rounded to whole cycles per window).
    pub carrier_hz: [f64; 2],
    /// Speeds the vehicle stays within `[lo, hi]`, m/s; the initial speed must lie inside.
    pub speed_mps: [f64; 2],
    /// Largest lateral acceleration speed·yaw rate a manoeuvre may reach, m/s².
    #[serde(default = "default_lateral")]
    pub max_lateral_mps2: f64,
    /// Draw a new trajectory for every Monte Carlo run (else one for all runs, from run 0).
    #[serde(default)]
    pub per_run: bool,
    /// Seed of the trajectory draws (default: the scenario's seed).
    #[serde(default)]
    pub seed: Option<u64>,
}

/// Domain tag of the trajectory streams, distinct from the sensor errors' tag.
const DOMAIN: &[u8; 16] = b"insbench-motion.";

fn rng(seed: u64, run: u64) -> ChaCha8Rng {
    let mut k = [0u8; 32];
    k[..8].copy_from_slice(&seed.to_le_bytes());
    k[8..16].copy_from_slice(&run.to_le_bytes());
    k[16..].copy_from_slice(DOMAIN);
    ChaCha8Rng::from_seed(k)
}

fn uniform(r: &mut ChaCha8Rng, [lo, hi]: [f64; 2]) -> f64 {
    lo + (hi - lo) * r.random::<f64>()
}

impl RandomMotion {
    /// Reject impossible ranges, naming the field as `motion.random.<field>`.
    pub fn validate(&self, ctx: &str, duration_s: f64, fs: f64, speed0: f64) -> Result<()> {
        let bad = |(f, msg): (&str, String)| Error::invalid(ctx, format!("motion.random.{f}"), msg);
        self.check_ranges(duration_s).map_err(bad)?;
        self.check_fit(fs, speed0).map_err(bad)
    }

    /// Every range ordered and non-negative, every share and margin in its interval.
    fn check_ranges(&self, duration_s: f64) -> std::result::Result<(), (&'static str, String)> {
        let bad = |f: &'static str, msg: String| Err((f, msg));
        let ranges = [
            ("accel_amplitude_mps2", self.accel_amplitude_mps2),
            ("yaw_rate_amplitude_deg_s", self.yaw_rate_amplitude_deg_s),
            ("carrier_hz", self.carrier_hz),
            ("speed_mps", self.speed_mps),
            ("manoeuvre_s", self.manoeuvre_s),
            ("gap_s", self.gap_s),
        ];
        for (f, [lo, hi]) in ranges {
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi) {
                return bad(
                    f,
                    format!("must be [lo, hi] with 0 ≤ lo ≤ hi, got [{lo}, {hi}]"),
                );
            }
        }
        if !(self.dc_share.is_finite() && (0.0..=1.0).contains(&self.dc_share)) {
            return bad(
                "dc_share",
                format!("must lie in [0, 1], got {}", self.dc_share),
            );
        }
        if !(self.margin_s.is_finite() && self.margin_s >= 0.0) {
            return bad("margin_s", format!("must be ≥ 0, got {}", self.margin_s));
        }
        if self.grid == Grid::Free {
            let [mlo, _] = self.manoeuvre_s;
            if mlo <= 0.0 || mlo + self.gap_s[0] > duration_s {
                return bad(
                    "manoeuvre_s",
                    format!(
                        "the shortest manoeuvre must be positive and fit the run with the shortest \
                         gap: {mlo} s + gap_s {} s ≤ duration_s = {duration_s} s",
                        self.gap_s[0]
                    ),
                );
            }
            return Ok(());
        }
        let window = self.segment_s - 2.0 * self.margin_s;
        if !(self.segment_s.is_finite() && window > 0.0 && self.segment_s <= duration_s) {
            return bad(
                "segment_s",
                format!(
                    "must exceed 2·margin_s = {} s and not exceed duration_s = {duration_s} s, got {}",
                    2.0 * self.margin_s,
                    self.segment_s
                ),
            );
        }
        Ok(())
    }

    /// Carriers below Nyquist and with two whole cycles per window, the initial speed
    /// inside its range, a positive lateral limit.
    fn check_fit(&self, fs: f64, speed0: f64) -> std::result::Result<(), (&'static str, String)> {
        let bad = |f: &'static str, msg: String| Err((f, msg));
        let (window, what) = match self.grid {
            Grid::Segment => (
                self.segment_s - 2.0 * self.margin_s,
                "segment_s − 2·margin_s",
            ),
            Grid::Free => (self.manoeuvre_s[0], "the shortest manoeuvre_s"),
        };
        let [flo, fhi] = self.carrier_hz;
        if flo <= 0.0 || fhi > 0.5 * fs {
            return bad(
                "carrier_hz",
                format!(
                    "must lie in (0, {}] Hz (Nyquist), got [{flo}, {fhi}]",
                    0.5 * fs
                ),
            );
        }
        if fhi * window < 2.0 && self.dc_share < 1.0 {
            return bad(
                "carrier_hz",
                format!("two whole cycles of {fhi} Hz do not fit a {window} s window ({what})"),
            );
        }
        let [vlo, vhi] = self.speed_mps;
        if !(vlo..=vhi).contains(&speed0) {
            return bad(
                "speed_mps",
                format!("the initial speed {speed0} m/s must lie inside [{vlo}, {vhi}]"),
            );
        }
        if !(self.max_lateral_mps2.is_finite() && self.max_lateral_mps2 > 0.0) {
            return bad(
                "max_lateral_mps2",
                format!("must be positive, got {}", self.max_lateral_mps2),
            );
        }
        Ok(())
    }

    /// The seed the draws use for a scenario seeded with `scenario_seed`.
    pub fn seed_or(&self, scenario_seed: u64) -> u64 {
        self.seed.unwrap_or(scenario_seed)
    }

    /// Draw the manoeuvres of run `run` for a `duration_s` run starting at `speed0` m/s.
    pub fn generate(&self, seed: u64, run: u64, duration_s: f64, speed0: f64) -> MotionConfig {
        let mut r = rng(seed, if self.per_run { run } else { 0 });
        match self.grid {
            Grid::Segment => self.on_segments(&mut r, duration_s, speed0),
            Grid::Free => self.free(&mut r, duration_s, speed0),
        }
    }

    /// One manoeuvre per channel in every whole segment.
    fn on_segments(&self, r: &mut ChaCha8Rng, duration_s: f64, speed0: f64) -> MotionConfig {
        let mut out = MotionConfig::default();
        let mut speed = speed0;
        let n_seg = (duration_s / self.segment_s).floor() as usize;
        for i in 0..n_seg {
            let t0 = i as f64 * self.segment_s + self.margin_s;
            let len = self.segment_s - 2.0 * self.margin_s;
            let (acc, peak) = self.accel(r, t0, len, &mut speed);
            out.forward_accel.push(acc);
            out.yaw_rate.push(self.yaw(r, t0, len, peak));
        }
        out
    }

    /// Each channel's own sequence of drawn gaps and lengths: the forward channel first
    /// (its speeds bound the yaw rates), then the yaw channel.
    fn free(&self, r: &mut ChaCha8Rng, duration_s: f64, speed0: f64) -> MotionConfig {
        let mut out = MotionConfig::default();
        let mut speed = speed0;
        // (start, end, highest speed in the window, speed after it)
        let mut spans: Vec<(f64, f64, f64, f64)> = Vec::new();
        for (t0, len) in self.free_windows(r, duration_s) {
            let (acc, peak) = self.accel(r, t0, len, &mut speed);
            out.forward_accel.push(acc);
            spans.push((t0, t0 + len, peak, speed));
        }
        for (t0, len) in self.free_windows(r, duration_s) {
            let peak = peak_speed(&spans, speed0, (t0, t0 + len));
            out.yaw_rate.push(self.yaw(r, t0, len, peak));
        }
        out
    }

    /// Windows `(start, length)` of one channel on the free grid: a gap, a manoeuvre, and
    /// so on while one fits; the last is shortened to the run's end when at least the
    /// shortest length remains.
    fn free_windows(&self, r: &mut ChaCha8Rng, duration_s: f64) -> Vec<(f64, f64)> {
        let mut w = Vec::new();
        let mut t = 0.0;
        loop {
            let start = t + uniform(r, self.gap_s);
            let len = uniform(r, self.manoeuvre_s).min(duration_s - start);
            if len < self.manoeuvre_s[0] {
                return w;
            }
            w.push((start, len));
            t = start + len;
        }
    }

    /// Whole cycles of a carrier drawn from the range, at least two, in a window of `len` s.
    fn carrier(&self, r: &mut ChaCha8Rng, len: f64) -> f64 {
        let f = uniform(r, self.carrier_hz);
        let max_cycles = (self.carrier_hz[1] * len).floor().max(2.0);
        (f * len).round().clamp(2.0, max_cycles) / len
    }

    /// One forward-acceleration manoeuvre; updates `speed` to the end speed and
    /// returns the highest speed reached in the window.
    fn accel(&self, r: &mut ChaCha8Rng, t0: f64, len: f64, speed: &mut f64) -> (Manoeuvre, f64) {
        let [vlo, vhi] = self.speed_mps;
        let dc = r.random::<f64>() < self.dc_share;
        let mut a = uniform(r, self.accel_amplitude_mps2);
        let phase = uniform(r, [0.0, 360.0]);
        let f = self.carrier(r, len);
        let (freq, phase, peak) = if dc {
            // A Hann bump changes the speed by a·T/2: pick the direction with room, then fit it.
            let up = *speed + a * len / 2.0 <= vhi || *speed - vlo < vhi - *speed;
            let room = if up { vhi - *speed } else { *speed - vlo };
            a = a.min(2.0 * room / len);
            if !up {
                a = -a;
            }
            *speed += a * len / 2.0;
            (0.0, 90.0, speed.max(*speed - a * len / 2.0))
        } else {
            // |∫ a·w·sin| ≤ a/(π f) for a Hann window: keep the excursion inside the speed range.
            let room = (*speed - vlo).min(vhi - *speed);
            a = a.min(room * std::f64::consts::PI * f);
            (f, phase, *speed + a / (std::f64::consts::PI * f))
        };
        let m = Manoeuvre {
            start_s: t0,
            duration_s: len,
            amplitude_mps2: Some(a),
            amplitude_deg_s: None,
            frequency_hz: freq,
            phase_deg: phase,
            window: Window::Hann,
            tukey_alpha: None,
        };
        (m, peak)
    }

    /// One yaw-rate manoeuvre whose lateral acceleration at `peak_speed` stays within the limit.
    fn yaw(&self, r: &mut ChaCha8Rng, t0: f64, len: f64, peak_speed: f64) -> Manoeuvre {
        let dc = r.random::<f64>() < self.dc_share;
        let mut a = uniform(r, self.yaw_rate_amplitude_deg_s);
        let phase = uniform(r, [0.0, 360.0]);
        let f = self.carrier(r, len);
        if peak_speed > 0.0 {
            a = a.min((self.max_lateral_mps2 / peak_speed).to_degrees());
        }
        if r.random::<bool>() {
            a = -a;
        }
        let (freq, phase) = if dc { (0.0, 90.0) } else { (f, phase) };
        Manoeuvre {
            start_s: t0,
            duration_s: len,
            amplitude_mps2: None,
            amplitude_deg_s: Some(a),
            frequency_hz: freq,
            phase_deg: phase,
            window: Window::Hann,
            tukey_alpha: None,
        }
    }
}

/// The highest speed over `(a, b)` of a forward channel given as `(start, end, peak
/// speed, speed after)` spans, starting at `speed0` (constant between the spans).
fn peak_speed(spans: &[(f64, f64, f64, f64)], speed0: f64, (a, b): (f64, f64)) -> f64 {
    let overlaps = |x0: f64, x1: f64| x0 < b && a < x1;
    let (mut best, mut v, mut prev_end) = (0.0_f64, speed0, 0.0);
    for &(s, e, peak, after) in spans {
        if overlaps(prev_end, s) {
            best = best.max(v);
        }
        if overlaps(s, e) {
            best = best.max(peak);
        }
        (v, prev_end) = (after, e);
    }
    if overlaps(prev_end, f64::INFINITY) {
        best = best.max(v);
    }
    best
}

fn manoeuvre_table(m: &Manoeuvre) -> toml::Value {
    let mut t = toml::Table::new();
    t.insert("start_s".into(), m.start_s.into());
    t.insert("duration_s".into(), m.duration_s.into());
    if let Some(a) = m.amplitude_mps2 {
        t.insert("amplitude_mps2".into(), a.into());
    }
    if let Some(a) = m.amplitude_deg_s {
        t.insert("amplitude_deg_s".into(), a.into());
    }
    t.insert("frequency_hz".into(), m.frequency_hz.into());
    t.insert("phase_deg".into(), m.phase_deg.into());
    toml::Value::Table(t)
}

/// The scenario `text` (whose flight is `flight`) with its `[motion.random]` table
/// replaced by the manoeuvres it draws for run `run`: an ordinary scenario file
/// that flies that one trajectory in every run.
pub fn materialize(text: &str, flight: &super::Flight<'_>, run: u64) -> Result<String> {
    let Some(r) = &flight.motion.random else {
        return Err(Error::invalid(
            &flight.context,
            "motion.random",
            "the scenario draws no random trajectory",
        ));
    };
    let motion = r.generate(
        r.seed_or(flight.seed),
        run,
        flight.duration_s,
        flight.initial.speed_mps,
    );
    let mut table: toml::Table = toml::from_str(text).map_err(|e| Error::Config {
        file: flight.context.clone().into(),
        message: e.to_string(),
    })?;
    let mut m = toml::Table::new();
    m.insert(
        "forward_accel".into(),
        toml::Value::Array(motion.forward_accel.iter().map(manoeuvre_table).collect()),
    );
    m.insert(
        "yaw_rate".into(),
        toml::Value::Array(motion.yaw_rate.iter().map(manoeuvre_table).collect()),
    );
    table.insert("motion".into(), toml::Value::Table(m));
    let body = toml::to_string(&table).map_err(|e| Error::Input(format!("trajectory: {e}")))?;
    Ok(format!(
        "# Drawn by `insbench trajectory` from {} (run {run}, seed {}, dc_share {}).\n{body}",
        flight.context,
        r.seed_or(flight.seed),
        r.dc_share
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{Channel, ChannelSignal};

    fn cfg(dc_share: f64) -> RandomMotion {
        RandomMotion {
            grid: Grid::Segment,
            manoeuvre_s: default_manoeuvre(),
            gap_s: default_gap(),
            segment_s: 15.0,
            margin_s: 0.5,
            dc_share,
            accel_amplitude_mps2: [0.3, 1.5],
            yaw_rate_amplitude_deg_s: [2.0, 12.0],
            carrier_hz: [0.1, 0.5],
            speed_mps: [5.0, 25.0],
            max_lateral_mps2: 4.0,
            per_run: true,
            seed: None,
        }
    }

    #[test]
    fn zero_dc_share_gives_zero_mean_segments() {
        let m = cfg(0.0).generate(1, 3, 120.0, 12.0);
        for c in [Channel::ForwardAccel, Channel::YawRate] {
            let s = ChannelSignal::new(&m, c);
            for i in 0..8 {
                let a = i as f64 * 15.0;
                let peak = m.channel(c)[i]
                    .amplitude_mps2
                    .or(m.channel(c)[i].amplitude_deg_s);
                let integral = s.integral(a, a + 15.0);
                assert!(
                    integral.abs() < 1e-9 * (1.0 + peak.unwrap().abs()),
                    "{c:?} segment {i}: ∫ = {integral}"
                );
            }
        }
    }

    #[test]
    fn same_seed_and_run_same_trajectory_and_runs_differ() {
        let c = cfg(0.5);
        assert_eq!(c.generate(7, 2, 120.0, 10.0), c.generate(7, 2, 120.0, 10.0));
        assert_ne!(c.generate(7, 2, 120.0, 10.0), c.generate(7, 3, 120.0, 10.0));
        let once = RandomMotion {
            per_run: false,
            ..c
        };
        assert_eq!(
            once.generate(7, 2, 120.0, 10.0),
            once.generate(7, 9, 120.0, 10.0)
        );
    }

    #[test]
    fn dc_share_one_gives_net_changes_and_speed_stays_in_range() {
        let c = cfg(1.0);
        for run in 0..50 {
            let m = c.generate(11, run, 120.0, 12.0);
            assert!(m.forward_accel.iter().all(|x| x.frequency_hz == 0.0));
            let s = ChannelSignal::new(&m, Channel::ForwardAccel);
            let mut v = 12.0;
            for k in 0..1200 {
                v += s.integral(k as f64 * 0.1, (k + 1) as f64 * 0.1);
                assert!(
                    (5.0 - 1e-9..=25.0 + 1e-9).contains(&v),
                    "run {run}: speed {v}"
                );
            }
        }
    }

    #[test]
    fn impossible_ranges_name_the_field() {
        let mut c = cfg(0.2);
        c.carrier_hz = [0.5, 0.1];
        let e = c
            .validate("s.toml", 120.0, 75.0, 10.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("motion.random.carrier_hz"), "{e}");
        let mut c = cfg(0.2);
        c.speed_mps = [15.0, 25.0];
        let e = c
            .validate("s.toml", 120.0, 75.0, 10.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("motion.random.speed_mps"), "{e}");
        let mut c = cfg(1.5);
        c.dc_share = 1.5;
        let e = c
            .validate("s.toml", 120.0, 75.0, 10.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("motion.random.dc_share"), "{e}");
        let mut c = cfg(0.0);
        c.carrier_hz = [0.01, 0.1];
        c.segment_s = 15.0;
        let e = c
            .validate("s.toml", 120.0, 75.0, 10.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("whole cycles"), "{e}");
    }

    fn free(dc_share: f64) -> RandomMotion {
        RandomMotion {
            grid: Grid::Free,
            ..cfg(dc_share)
        }
    }

    #[test]
    fn free_windows_lie_in_the_run_with_drawn_lengths_and_whole_cycles() {
        let c = free(0.0);
        let mut starts = Vec::new();
        for run in 0..20 {
            let m = c.generate(5, run, 120.0, 12.0);
            for ch in [Channel::ForwardAccel, Channel::YawRate] {
                let s = ChannelSignal::new(&m, ch);
                let w = m.channel(ch);
                assert!(w.len() >= 4, "run {run}: {} manoeuvres", w.len());
                for (k, x) in w.iter().enumerate() {
                    let end = x.start_s + x.duration_s;
                    assert!(x.start_s >= 0.0 && end <= 120.0 + 1e-9, "{x:?}");
                    assert!((8.0..=22.0).contains(&x.duration_s), "{x:?}");
                    if k > 0 {
                        let prev = &w[k - 1];
                        assert!(x.start_s >= prev.start_s + prev.duration_s - 1e-9);
                    }
                    let peak = x.amplitude_mps2.or(x.amplitude_deg_s).unwrap().abs();
                    let integral = s.integral(x.start_s, end);
                    assert!(integral.abs() < 1e-9 * (1.0 + peak), "∫ = {integral}");
                    starts.push(x.start_s);
                }
            }
        }
        // Not on the 15 s grid: starts fall anywhere in the segment.
        let phases: Vec<f64> = starts.iter().map(|t| t.rem_euclid(15.0)).collect();
        let late = phases.iter().filter(|&&p| p > 7.5).count();
        assert!(late * 4 > phases.len(), "{late} of {}", phases.len());
    }

    #[test]
    fn free_grid_keeps_speed_and_lateral_acceleration_in_range() {
        let c = free(0.5);
        for run in 0..30 {
            let m = c.generate(3, run, 120.0, 12.0);
            let acc = ChannelSignal::new(&m, Channel::ForwardAccel);
            let yaw = ChannelSignal::new(&m, Channel::YawRate);
            let mut v = 12.0;
            for k in 0..1200 {
                let (a, b) = (k as f64 * 0.1, (k + 1) as f64 * 0.1);
                v += acc.integral(a, b);
                assert!((5.0 - 1e-9..=25.0 + 1e-9).contains(&v), "run {run}: {v}");
                let lateral = (yaw.integral(a, b) / 0.1).to_radians().abs() * v;
                assert!(lateral <= 4.0 * 1.05, "run {run} t {a}: {lateral} m/s²");
            }
        }
    }

    #[test]
    fn free_ranges_that_cannot_fit_name_the_field() {
        let mut c = free(0.2);
        c.manoeuvre_s = [130.0, 140.0];
        let e = c.validate("s.toml", 120.0, 75.0, 10.0).unwrap_err();
        assert!(e.to_string().contains("motion.random.manoeuvre_s"), "{e}");
        let mut c = free(0.2);
        c.gap_s = [5.0, 1.0];
        let e = c.validate("s.toml", 120.0, 75.0, 10.0).unwrap_err();
        assert!(e.to_string().contains("motion.random.gap_s"), "{e}");
    }

    #[test]
    fn an_unknown_grid_lists_the_choices() {
        let e = toml::from_str::<RandomMotion>(
            "grid = \"aligned\"\ndc_share = 0\naccel_amplitude_mps2 = [0, 1]\n\
             yaw_rate_amplitude_deg_s = [0, 1]\ncarrier_hz = [0.1, 0.5]\nspeed_mps = [0, 20]",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("segment") && e.contains("free"), "{e}");
    }
}
