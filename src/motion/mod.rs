//! Vehicle motion from windowed sinusoids (docs/design.md §5) and the reference
//! trajectory and error-free IMU built from it.
//!
//! Each channel is a sum of manoeuvres a·w((t − t0)/T)·sin(2πf(t − t0) + φ0).
//! Speed and angles are their integrals, by Gauss–Legendre quadrature on each
//! IMU interval split at the window's breakpoints (where the integrand is
//! analytic, so the quadrature error is at rounding level); positions follow
//! from the velocities by the mechanization's own trapezoid recursion and the
//! IMU from the exact inverse step ([`crate::nav::inverse_step`]).

pub mod random;

use nalgebra::Vector3;
use serde::Deserialize;

use crate::error::{Error, Result};
use crate::imu::ImuSeries;
use crate::nav::{self, NavState};

/// Initial state of the vehicle (`[initial]` in a scenario).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// Geodetic latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Ellipsoidal height, m (default 0).
    #[serde(default)]
    pub height_m: f64,
    /// Initial speed along body y, m/s (default 0).
    #[serde(default)]
    pub speed_mps: f64,
    /// Initial azimuth, degrees clockwise from north (default 0).
    #[serde(default)]
    pub azimuth_deg: f64,
    /// Initial pitch, degrees, nose up positive (default 0).
    #[serde(default)]
    pub pitch_deg: f64,
    /// Initial roll, degrees (default 0).
    #[serde(default)]
    pub roll_deg: f64,
}

impl InitialConfig {
    /// Reject impossible initial values; fields are reported as `initial.<name>`.
    pub fn validate(&self, ctx: &str) -> Result<()> {
        let finite = [
            ("lat_deg", self.lat_deg),
            ("lon_deg", self.lon_deg),
            ("height_m", self.height_m),
            ("speed_mps", self.speed_mps),
            ("azimuth_deg", self.azimuth_deg),
            ("pitch_deg", self.pitch_deg),
            ("roll_deg", self.roll_deg),
        ];
        for (name, v) in finite {
            if !v.is_finite() {
                return Err(Error::invalid(
                    ctx,
                    format!("initial.{name}"),
                    "must be a finite number",
                ));
            }
        }
        // tan φ in the transport rate is infinite at the poles.
        if self.lat_deg.abs() >= 90.0 {
            return Err(Error::invalid(
                ctx,
                "initial.lat_deg",
                "must lie strictly between -90 and 90",
            ));
        }
        if self.speed_mps < 0.0 {
            return Err(Error::invalid(
                ctx,
                "initial.speed_mps",
                "must not be negative",
            ));
        }
        if self.pitch_deg.abs() >= 90.0 {
            return Err(Error::invalid(
                ctx,
                "initial.pitch_deg",
                "must lie strictly between -90 and 90",
            ));
        }
        Ok(())
    }
}

/// Window shape of a manoeuvre on u = (t − t0)/T ∈ [0, 1]; zero outside.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Window {
    /// w(u) = sin²(πu) (docs/design.md §5 default).
    #[default]
    Hann,
    /// Flat top with cosine tapers of total fraction `tukey_alpha` (α = 0 rect, α = 1 Hann).
    Tukey,
    /// w(u) = 1: abrupt start and end.
    Rect,
}

/// One windowed-sinusoid manoeuvre (a `[[motion.<channel>]]` entry).
///
/// The amplitude carries its unit in the field name: `amplitude_mps2` on
/// forward_accel, `amplitude_deg_s` on the rate channels.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Manoeuvre {
    /// Start time t0, s.
    pub start_s: f64,
    /// Window length T, s.
    pub duration_s: f64,
    /// Amplitude of a forward_accel manoeuvre, m/s².
    #[serde(default)]
    pub amplitude_mps2: Option<f64>,
    /// Amplitude of a rate manoeuvre, °/s.
    #[serde(default)]
    pub amplitude_deg_s: Option<f64>,
    /// Sinusoid frequency f, Hz (0 with phase 90° gives the bare window).
    pub frequency_hz: f64,
    /// Sinusoid phase φ0 at t0, degrees (default 0).
    #[serde(default)]
    pub phase_deg: f64,
    /// Window shape (default hann).
    #[serde(default)]
    pub window: Window,
    /// Taper fraction of a tukey window, in [0, 1] (default 0.5).
    #[serde(default)]
    pub tukey_alpha: Option<f64>,
}

/// Manoeuvres per motion channel (`[motion]` in a scenario).
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct MotionConfig {
    /// d(speed)/dt, m/s².
    #[serde(default)]
    pub forward_accel: Vec<Manoeuvre>,
    /// dA/dt, azimuth rate (positive = right turn).
    #[serde(default)]
    pub yaw_rate: Vec<Manoeuvre>,
    /// dp/dt, pitch rate.
    #[serde(default)]
    pub pitch_rate: Vec<Manoeuvre>,
    /// dr/dt, roll rate.
    #[serde(default)]
    pub roll_rate: Vec<Manoeuvre>,
    /// A seeded random trajectory instead of hand-written manoeuvres.
    #[serde(default)]
    pub random: Option<random::RandomMotion>,
}

/// The four motion channels, in [`MotionConfig`] field order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Forward acceleration, m/s².
    ForwardAccel,
    /// Azimuth rate.
    YawRate,
    /// Pitch rate.
    PitchRate,
    /// Roll rate.
    RollRate,
}

impl Channel {
    /// All channels.
    pub const ALL: [Channel; 4] = [
        Channel::ForwardAccel,
        Channel::YawRate,
        Channel::PitchRate,
        Channel::RollRate,
    ];

    /// Field name in `[motion]`.
    pub fn name(self) -> &'static str {
        match self {
            Channel::ForwardAccel => "forward_accel",
            Channel::YawRate => "yaw_rate",
            Channel::PitchRate => "pitch_rate",
            Channel::RollRate => "roll_rate",
        }
    }

    fn amplitude_field(self) -> &'static str {
        match self {
            Channel::ForwardAccel => "amplitude_mps2",
            _ => "amplitude_deg_s",
        }
    }
}

impl MotionConfig {
    /// Manoeuvres of one channel.
    pub fn channel(&self, c: Channel) -> &[Manoeuvre] {
        match c {
            Channel::ForwardAccel => &self.forward_accel,
            Channel::YawRate => &self.yaw_rate,
            Channel::PitchRate => &self.pitch_rate,
            Channel::RollRate => &self.roll_rate,
        }
    }

    /// Reject impossible manoeuvres, naming the field as `motion.<channel>[i].<field>`.
    ///
    /// Every manoeuvre must lie inside [0, `duration_s`] and its frequency at
    /// or below the Nyquist frequency `sample_rate_hz`/2.
    pub fn validate(&self, ctx: &str, duration_s: f64, sample_rate_hz: f64) -> Result<()> {
        if self.random.is_some() && Channel::ALL.iter().any(|&c| !self.channel(c).is_empty()) {
            return Err(Error::invalid(
                ctx,
                "motion.random",
                "cannot be combined with hand-written [[motion.<channel>]] manoeuvres",
            ));
        }
        for c in Channel::ALL {
            for (i, m) in self.channel(c).iter().enumerate() {
                m.validate(ctx, c, i, duration_s, sample_rate_hz)?;
            }
        }
        Ok(())
    }
}

impl Manoeuvre {
    /// Every field of manoeuvre `i` of channel `c`, against the scenario's length and rate.
    fn validate(&self, ctx: &str, c: Channel, i: usize, duration_s: f64, fs: f64) -> Result<()> {
        let path = |f: &str| format!("motion.{}[{i}].{f}", c.name());
        let bad = |(f, msg): (&str, String)| Error::invalid(ctx, path(f), msg);
        self.check_finite().map_err(bad)?;
        self.check_amplitude(ctx, c, i)?;
        self.check_timing(duration_s).map_err(bad)?;
        self.check_frequency(fs).map_err(bad)?;
        self.check_window().map_err(bad)
    }

    /// Every number given is finite.
    fn check_finite(&self) -> std::result::Result<(), (&'static str, String)> {
        let bad = |f: &'static str, msg: String| Err((f, msg));
        let named = [
            ("start_s", Some(self.start_s)),
            ("duration_s", Some(self.duration_s)),
            ("amplitude_mps2", self.amplitude_mps2),
            ("amplitude_deg_s", self.amplitude_deg_s),
            ("frequency_hz", Some(self.frequency_hz)),
            ("phase_deg", Some(self.phase_deg)),
            ("tukey_alpha", self.tukey_alpha),
        ];
        for (f, v) in named {
            if let Some(v) = v
                && !v.is_finite()
            {
                return bad(f, format!("must be a finite number, got {v}"));
            }
        }
        Ok(())
    }

    /// The amplitude is given, in the unit of its channel.
    fn check_amplitude(&self, ctx: &str, c: Channel, i: usize) -> Result<()> {
        let bad = |f: &str, msg: String| {
            Err(Error::invalid(
                ctx,
                format!("motion.{}[{i}].{f}", c.name()),
                msg,
            ))
        };
        let (right, wrong) = match c {
            Channel::ForwardAccel => (self.amplitude_mps2, self.amplitude_deg_s),
            _ => (self.amplitude_deg_s, self.amplitude_mps2),
        };
        let right_name = c.amplitude_field();
        if wrong.is_some() {
            let wrong_name = if right_name == "amplitude_mps2" {
                "amplitude_deg_s"
            } else {
                "amplitude_mps2"
            };
            return bad(
                wrong_name,
                format!("wrong unit for channel {}: use `{right_name}`", c.name()),
            );
        }
        if right.is_none() {
            return Err(Error::invalid(
                ctx,
                format!("motion.{}[{i}]", c.name()),
                format!("missing `{right_name}`"),
            ));
        }
        Ok(())
    }

    /// Starts at or after 0 s, lasts a positive time and ends within the run.
    fn check_timing(&self, duration_s: f64) -> std::result::Result<(), (&'static str, String)> {
        let bad = |f: &'static str, msg: String| Err((f, msg));
        if self.start_s < 0.0 {
            return bad(
                "start_s",
                format!("must not be negative, got {}", self.start_s),
            );
        }
        if self.duration_s <= 0.0 {
            return bad(
                "duration_s",
                format!("must be positive, got {}", self.duration_s),
            );
        }
        let end = self.start_s + self.duration_s;
        // A small slack lets manoeuvres written to end at the last epoch pass rounding.
        if end > duration_s * (1.0 + 1e-12) {
            return bad(
                "duration_s",
                format!(
                    "manoeuvre ends at {end} s, after the scenario's duration_s = {duration_s} s"
                ),
            );
        }
        Ok(())
    }

    /// A frequency from 0 Hz up to the Nyquist frequency.
    fn check_frequency(&self, fs: f64) -> std::result::Result<(), (&'static str, String)> {
        let bad = |f: &'static str, msg: String| Err((f, msg));
        if self.frequency_hz < 0.0 {
            return bad(
                "frequency_hz",
                format!("must not be negative, got {}", self.frequency_hz),
            );
        }
        if self.frequency_hz > 0.5 * fs {
            return bad(
                "frequency_hz",
                format!(
                    "{} Hz is above the Nyquist frequency {} Hz of sample_rate_hz",
                    self.frequency_hz,
                    0.5 * fs
                ),
            );
        }
        Ok(())
    }

    /// `tukey_alpha` only with a Tukey window, and within [0, 1].
    fn check_window(&self) -> std::result::Result<(), (&'static str, String)> {
        let bad = |f: &'static str, msg: String| Err((f, msg));
        match (self.window, self.tukey_alpha) {
            (Window::Tukey, Some(a)) if !(0.0..=1.0).contains(&a) => {
                return bad("tukey_alpha", format!("must lie in [0, 1], got {a}"));
            }
            (Window::Hann | Window::Rect, Some(_)) => {
                return bad("tukey_alpha", "only applies to window = \"tukey\"".into());
            }
            _ => {}
        }
        Ok(())
    }
}

/// A manoeuvre in SI units, ready to evaluate and integrate.
#[derive(Debug, Clone, Copy)]
struct Pulse {
    t0: f64,
    len: f64,
    amp: f64,
    omega: f64,
    phase: f64,
    window: Window,
    alpha: f64,
    /// Breakpoints t0 ≤ b1 ≤ b2 ≤ t1 between which the integrand is analytic.
    breaks: [f64; 4],
    /// Highest angular frequency in the product window·sinusoid, rad/s.
    omega_max: f64,
}

/// Gauss–Legendre 8-point nodes and weights on [−1, 1] (Abramowitz & Stegun, Table 25.4).
const GL8: [(f64, f64); 4] = [
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

impl Pulse {
    fn new(m: &Manoeuvre, c: Channel) -> Pulse {
        let amp = match c {
            Channel::ForwardAccel => m.amplitude_mps2.unwrap_or(0.0),
            _ => m.amplitude_deg_s.unwrap_or(0.0).to_radians(),
        };
        let alpha = match m.window {
            Window::Hann => 1.0,
            Window::Rect => 0.0,
            Window::Tukey => m.tukey_alpha.unwrap_or(0.5),
        };
        let (t0, len) = (m.start_s, m.duration_s);
        let taper = 0.5 * alpha * len;
        let omega = std::f64::consts::TAU * m.frequency_hz;
        let omega_window = if alpha > 0.0 {
            std::f64::consts::TAU / (alpha * len)
        } else {
            0.0
        };
        Pulse {
            t0,
            len,
            amp,
            omega,
            phase: m.phase_deg.to_radians(),
            window: m.window,
            alpha,
            breaks: [t0, t0 + taper, t0 + len - taper, t0 + len],
            omega_max: omega + omega_window,
        }
    }

    /// Value at time t (zero outside the window).
    fn value(&self, t: f64) -> f64 {
        let tau = t - self.t0;
        if !(0.0..=self.len).contains(&tau) {
            return 0.0;
        }
        let u = tau / self.len;
        let w = match self.window {
            Window::Rect => 1.0,
            Window::Hann => {
                let s = (std::f64::consts::PI * u).sin();
                s * s
            }
            Window::Tukey => {
                let a = self.alpha;
                if a > 0.0 && u < 0.5 * a {
                    0.5 * (1.0 - (std::f64::consts::TAU * u / a).cos())
                } else if a > 0.0 && u > 1.0 - 0.5 * a {
                    0.5 * (1.0 - (std::f64::consts::TAU * (1.0 - u) / a).cos())
                } else {
                    1.0
                }
            }
        };
        self.amp * w * (self.omega * tau + self.phase).sin()
    }

    /// ∫_a^b value dt by Gauss–Legendre on each analytic piece.
    fn integral(&self, a: f64, b: f64) -> f64 {
        let mut total = 0.0;
        for j in 0..3 {
            let lo = a.max(self.breaks[j]);
            let hi = b.min(self.breaks[j + 1]);
            if hi <= lo {
                continue;
            }
            // Sub-pieces with ω_max·h ≤ 1 keep the 8-point rule's error
            // (≈ (ωh)¹⁷/10²³) far below rounding even at the Nyquist frequency.
            let m = ((hi - lo) * self.omega_max).ceil().max(1.0) as usize;
            let h = (hi - lo) / m as f64;
            for q in 0..m {
                let mid = lo + (q as f64 + 0.5) * h;
                let half = 0.5 * h;
                let mut s = 0.0;
                for &(x, w) in &GL8 {
                    s += w * (self.value(mid - half * x) + self.value(mid + half * x));
                }
                total += s * half;
            }
        }
        total
    }
}

/// A channel's manoeuvres, evaluable and integrable in SI units.
#[derive(Debug, Clone)]
pub struct ChannelSignal {
    pulses: Vec<Pulse>,
}

impl ChannelSignal {
    /// The signal of channel `c` (rates in rad/s, forward acceleration in m/s²).
    pub fn new(cfg: &MotionConfig, c: Channel) -> Self {
        ChannelSignal {
            pulses: cfg.channel(c).iter().map(|m| Pulse::new(m, c)).collect(),
        }
    }

    /// Channel value at time t.
    pub fn value(&self, t: f64) -> f64 {
        self.pulses.iter().map(|p| p.value(t)).sum()
    }

    /// ∫_a^b of the channel, a ≤ b.
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        self.pulses
            .iter()
            .filter(|p| p.breaks[3] > a && p.t0 < b)
            .map(|p| p.integral(a, b))
            .sum()
    }
}

/// The pulses of one channel that can overlap the next interval: intervals only move
/// forward, so a pulse joins once it has started and leaves once it has ended. The sum
/// runs over them in the channel's order, as [`ChannelSignal::integral`]'s does, so it
/// has its bits, without testing every pulse of a long drive at every epoch.
#[derive(Debug, Clone)]
struct ActivePulses {
    /// Pulse indices by start time.
    by_start: Vec<usize>,
    next: usize,
    /// Started and not yet known to have ended, in the channel's order.
    active: Vec<usize>,
}

impl ActivePulses {
    fn new(sig: &ChannelSignal) -> Self {
        let mut by_start: Vec<usize> = (0..sig.pulses.len()).collect();
        by_start.sort_by(|&i, &j| sig.pulses[i].t0.total_cmp(&sig.pulses[j].t0));
        ActivePulses {
            by_start,
            next: 0,
            active: Vec::new(),
        }
    }

    /// ∫_a^b of the channel, for intervals given in increasing order.
    fn integral(&mut self, sig: &ChannelSignal, a: f64, b: f64) -> f64 {
        while let Some(&i) = self.by_start.get(self.next)
            && sig.pulses[i].t0 < b
        {
            let at = self.active.partition_point(|&j| j < i);
            self.active.insert(at, i);
            self.next += 1;
        }
        self.active.retain(|&i| sig.pulses[i].breaks[3] > a);
        self.active
            .iter()
            .map(|&i| &sig.pulses[i])
            .filter(|p| p.breaks[3] > a && p.t0 < b)
            .map(|p| p.integral(a, b))
            .sum()
    }
}

/// Compensated (Neumaier) running sum: keeps long integrals at rounding level.
#[derive(Debug, Clone, Copy)]
struct Sum {
    s: f64,
    c: f64,
}

impl Sum {
    fn new(x: f64) -> Self {
        Sum { s: x, c: 0.0 }
    }
    fn add(&mut self, x: f64) {
        let t = self.s + x;
        if self.s.abs() >= x.abs() {
            self.c += (self.s - t) + x;
        } else {
            self.c += (x - t) + self.s;
        }
        self.s = t;
    }
    fn get(&self) -> f64 {
        self.s + self.c
    }
}

/// The reference: states at every IMU epoch and the error-free IMU between them.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Epoch times, s (len = imu.len() + 1).
    pub t_s: Vec<f64>,
    /// Reference navigation state at each epoch.
    pub states: Vec<NavState>,
    /// Error-free IMU; sample k covers [t_k, t_{k+1}].
    pub imu: ImuSeries,
}

/// What the reference trajectory needs of a scenario (and nothing else, so motion
/// does not depend on the scenario module): `Scenario::flight` builds it.
#[derive(Debug, Clone)]
pub struct Flight<'a> {
    /// Names the scenario file in error messages.
    pub context: String,
    /// Initial state.
    pub initial: &'a InitialConfig,
    /// Manoeuvres (or the random generator drawing them).
    pub motion: &'a MotionConfig,
    /// IMU sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Number of IMU samples.
    pub n_samples: usize,
    /// Earth model.
    pub earth: crate::earth::Earth,
    /// Master seed (the random generator's default seed).
    pub seed: u64,
}

/// Build the reference trajectory and IMU of a scenario.
///
/// Epochs t_k = k/fs, k = 0..=N. Speed, azimuth, pitch and roll integrate the
/// channels; v^l = speed·[sin A cos p, cos A cos p, sin p] (no side slip);
/// positions follow by [`nav::position_step`]; the IMU by [`nav::inverse`].
pub fn reference(flight: &Flight<'_>) -> Result<Reference> {
    reference_of(flight, &motion_for(flight, 0))
}

/// The manoeuvres of run `run`: the scenario's own, or those drawn by its
/// `[motion.random]` table for that run.
pub fn motion_for<'a>(flight: &Flight<'a>, run: u64) -> std::borrow::Cow<'a, MotionConfig> {
    match &flight.motion.random {
        None => std::borrow::Cow::Borrowed(flight.motion),
        Some(r) => std::borrow::Cow::Owned(r.generate(
            r.seed_or(flight.seed),
            run,
            flight.duration_s,
            flight.initial.speed_mps,
        )),
    }
}

/// The integrated forward speed, which must not go negative (rounding when braking
/// exactly to a stop is not a reversal).
fn forward_speed(v: f64, t: f64, ctx: &str) -> Result<f64> {
    if v.is_nan() || v >= 0.0 {
        Ok(v)
    } else if v > -1e-9 {
        Ok(0.0)
    } else {
        Err(Error::invalid(
            ctx,
            "motion.forward_accel",
            format!("speed goes negative ({v:.6} m/s) at t = {t:.4} s: the vehicle cannot reverse"),
        ))
    }
}

/// Pitch must stay inside ±90° (the Euler attitude is singular there).
fn check_pitch(p: f64, t: f64, ctx: &str) -> Result<()> {
    if p.abs() >= std::f64::consts::FRAC_PI_2 {
        return Err(Error::invalid(
            ctx,
            "motion.pitch_rate",
            format!(
                "pitch reaches {:.3} deg at t = {t:.4} s; it must stay within ±90 deg",
                p.to_degrees()
            ),
        ));
    }
    Ok(())
}

/// Build the reference trajectory and IMU of a scenario flown with `motion`
/// (validated here like hand-written manoeuvres).
pub fn reference_of(flight: &Flight<'_>, motion: &MotionConfig) -> Result<Reference> {
    Generator::new(flight, motion)?.reference()
}

/// What makes the reference epoch by epoch: the validated manoeuvres of one flight.
/// A long reference is made again by every run from it instead of being held
/// (docs/store.md); both ways give the same bits, as every epoch follows from the one
/// before by the same operations.
#[derive(Debug, Clone)]
pub struct Generator {
    ctx: String,
    sig: [ChannelSignal; 4],
    /// Earth model.
    pub earth: crate::earth::Earth,
    /// IMU sample rate, Hz.
    pub fs: f64,
    n: usize,
    start: (f64, f64, f64),
    angles0: [f64; 4],
}

impl Generator {
    /// The generator of `flight` flown with `motion` (validated here).
    pub fn new(flight: &Flight<'_>, motion: &MotionConfig) -> Result<Generator> {
        let ctx = flight.context.clone();
        let ini = flight.initial;
        ini.validate(&ctx)?;
        let fs = flight.sample_rate_hz;
        motion.validate(&ctx, flight.duration_s, fs)?;
        Ok(Generator {
            ctx,
            sig: Channel::ALL.map(|c| ChannelSignal::new(motion, c)),
            earth: flight.earth,
            fs,
            n: flight.n_samples,
            start: (
                ini.lat_deg.to_radians(),
                ini.lon_deg.to_radians(),
                ini.height_m,
            ),
            angles0: [
                ini.speed_mps,
                ini.azimuth_deg.to_radians(),
                ini.pitch_deg.to_radians(),
                ini.roll_deg.to_radians(),
            ],
        })
    }

    /// Number of IMU samples (the states are one more).
    pub fn n_samples(&self) -> usize {
        self.n
    }

    /// The whole reference: every state, and the IMU by [`nav::inverse`].
    pub fn reference(&self) -> Result<Reference> {
        let n_epochs = self.n + 1;
        let mut stream = self.stream();
        let mut states = Vec::with_capacity(n_epochs);
        for _ in 0..n_epochs {
            states.push(stream.next_state()?);
        }
        let fs = self.fs;
        Ok(Reference {
            t_s: (0..n_epochs).map(|k| k as f64 / fs).collect(),
            imu: nav::inverse(&self.earth, &states, fs),
            states,
        })
    }

    /// The states from epoch 0 on.
    pub fn stream(&self) -> RefStream<'_> {
        RefStream {
            g: self,
            sums: self.angles0.map(Sum::new),
            active: std::array::from_fn(|c| ActivePulses::new(&self.sig[c])),
            prev: None,
            k: 0,
        }
    }
}

/// The reference states of a [`Generator`], made one after another from epoch 0.
#[derive(Debug, Clone)]
pub struct RefStream<'g> {
    g: &'g Generator,
    /// Speed, azimuth, pitch and roll, integrated up to epoch `k - 1`.
    sums: [Sum; 4],
    /// Each channel's pulses that can still overlap the next interval.
    active: [ActivePulses; 4],
    prev: Option<NavState>,
    k: usize,
}

impl RefStream<'_> {
    /// The epoch the next state is of.
    pub fn epoch(&self) -> usize {
        self.k
    }

    /// The state of the next epoch (t_k = k/fs): speed, azimuth, pitch and roll
    /// integrate the channels; v^l = speed·[sin A cos p, cos A cos p, sin p] (no side
    /// slip); the position follows by [`nav::position_step`].
    pub fn next_state(&mut self) -> Result<NavState> {
        let (g, k) = (self.g, self.k);
        let t = k as f64 / g.fs;
        if k > 0 {
            let a = (k - 1) as f64 / g.fs;
            for ((s, sig), on) in self.sums.iter_mut().zip(&g.sig).zip(&mut self.active) {
                s.add(on.integral(sig, a, t));
            }
        }
        let [speed, az, pitch, roll] = &self.sums;
        let v = forward_speed(speed.get(), t, &g.ctx)?;
        let (a, p, r) = (az.get(), pitch.get(), roll.get());
        check_pitch(p, t, &g.ctx)?;
        let vel = Vector3::new(a.sin() * p.cos(), a.cos() * p.cos(), p.sin()) * v;
        let (lat, lon, h) = match &self.prev {
            None => g.start,
            Some(prev) => nav::position_step(&g.earth, prev, &vel, 1.0 / g.fs),
        };
        let s = NavState::from_euler(lat, lon, h, vel, r, p, a);
        self.prev = Some(s);
        self.k += 1;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use std::f64::consts::{PI, TAU};
    use std::path::Path;

    const HEAD: &str = "name = \"t\"\nsample_rate_hz = 75.0\nduration_s = 20.0\n\
        [initial]\nlat_deg = 44.2\nlon_deg = -76.5\nspeed_mps = 10.0\n";

    fn parse(extra: &str) -> Result<Scenario> {
        Scenario::parse(&format!("{HEAD}{extra}"), Path::new("m.toml"))
    }

    /// Scenario::parse validates the motion, so the error comes from parsing.
    fn validate_err(extra: &str) -> String {
        parse(extra).unwrap_err().to_string()
    }

    #[test]
    fn parses_all_fields_and_defaults() {
        let s = parse(
            "[[motion.yaw_rate]]\nstart_s = 1.0\nduration_s = 4.0\namplitude_deg_s = 10.0\n\
             frequency_hz = 0.25\n\
             [[motion.yaw_rate]]\nstart_s = 6.0\nduration_s = 4.0\namplitude_deg_s = -5.0\n\
             frequency_hz = 0.0\nphase_deg = 90.0\nwindow = \"tukey\"\ntukey_alpha = 0.3\n\
             [[motion.forward_accel]]\nstart_s = 0.0\nduration_s = 20.0\namplitude_mps2 = 0.5\n\
             frequency_hz = 0.1\nwindow = \"rect\"\n",
        )
        .unwrap();
        let m = &s.motion;
        assert_eq!(m.yaw_rate.len(), 2);
        assert_eq!(m.yaw_rate[0].window, Window::Hann);
        assert_eq!(m.yaw_rate[0].phase_deg, 0.0);
        assert_eq!(m.yaw_rate[1].tukey_alpha, Some(0.3));
        assert_eq!(m.forward_accel[0].window, Window::Rect);
        assert!(m.validate("m.toml", 20.0, 75.0).is_ok());
    }

    #[test]
    fn unknown_manoeuvre_field_names_line_and_field() {
        let err = parse("[[motion.yaw_rate]]\nstart_s = 1.0\nduration_s = 4.0\nampl = 3\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("m.toml") && err.contains("line 11") && err.contains("ampl"),
            "{err}"
        );
    }

    #[test]
    fn validation_names_the_field() {
        let m = "[[motion.yaw_rate]]\nstart_s = 1.0\nduration_s = 4.0\namplitude_deg_s = 1.0\nfrequency_hz = 0.1\n";
        let e = validate_err(&format!(
            "{m}{}",
            m.replace("duration_s = 4.0", "duration_s = -1.0")
        ));
        assert!(e.contains("motion.yaw_rate[1].duration_s"), "{e}");
        let e = validate_err(&m.replace("amplitude_deg_s", "amplitude_mps2"));
        assert!(
            e.contains("motion.yaw_rate[0].amplitude_mps2") && e.contains("amplitude_deg_s"),
            "{e}"
        );
        let e = validate_err(&m.replace("amplitude_deg_s = 1.0", "amplitude_deg_s = nan"));
        assert!(
            e.contains("motion.yaw_rate[0].amplitude_deg_s") && e.contains("finite"),
            "{e}"
        );
        let e = validate_err(&m.replace("[motion.yaw_rate]", "[motion.forward_accel]"));
        assert!(e.contains("motion.forward_accel[0].amplitude_deg_s"), "{e}");
        let e = validate_err(&m.replace("amplitude_deg_s = 1.0\n", ""));
        assert!(
            e.contains("motion.yaw_rate[0]") && e.contains("missing"),
            "{e}"
        );
        let e = validate_err(&m.replace("start_s = 1.0", "start_s = 18.0"));
        assert!(
            e.contains("motion.yaw_rate[0].duration_s") && e.contains("after"),
            "{e}"
        );
        let e = validate_err(&m.replace("frequency_hz = 0.1", "frequency_hz = 40.0"));
        assert!(e.contains("frequency_hz") && e.contains("Nyquist"), "{e}");
        let e = validate_err(&format!("{m}tukey_alpha = 0.2\n"));
        assert!(e.contains("motion.yaw_rate[0].tukey_alpha"), "{e}");
        let e = validate_err(&format!("{m}window = \"tukey\"\ntukey_alpha = 1.5\n"));
        assert!(e.contains("tukey_alpha") && e.contains("[0, 1]"), "{e}");
    }

    #[test]
    fn negative_speed_is_an_error_naming_the_time() {
        // 10 m/s minus a 2 m/s² Hann bump of 20 s (Δv = −20 m/s) crosses zero mid-window.
        let s = parse(
            "[[motion.forward_accel]]\nstart_s = 0.0\nduration_s = 20.0\namplitude_mps2 = -2.0\n\
             frequency_hz = 0.0\nphase_deg = 90.0\n",
        )
        .unwrap();
        let e = s.reference().unwrap_err().to_string();
        assert!(
            e.contains("motion.forward_accel") && e.contains("t = 10."),
            "{e}"
        );
    }

    #[test]
    fn initial_validation_names_the_field() {
        let e = Scenario::parse(
            "name = \"t\"\nsample_rate_hz = 75.0\nduration_s = 2.0\n[initial]\nlat_deg = 95.0\nlon_deg = 0.0\n",
            Path::new("m.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("initial.lat_deg"), "{e}");
    }

    #[test]
    fn active_pulses_integrate_with_the_bits_of_every_pulse() {
        // Pulses out of start order, three at once, nested and touching.
        let mut m = String::new();
        for (start, dur, f) in [
            (9.0, 3.0, 0.3),
            (0.5, 2.0, 0.0),
            (1.0, 12.0, 0.1),
            (2.5, 0.5, 1.0),
            (3.0, 2.0, 0.2),
            (12.0, 4.0, 0.4),
        ] {
            m += &format!(
                "[[motion.yaw_rate]]\nstart_s = {start}\nduration_s = {dur}\namplitude_deg_s = 3.0\n\
                 frequency_hz = {f}\nwindow = \"tukey\"\ntukey_alpha = 0.4\n"
            );
        }
        let s = parse(&m).unwrap();
        let sig = ChannelSignal::new(&s.motion, Channel::ALL[1]);
        let mut on = ActivePulses::new(&sig);
        let fs = 75.0;
        for k in 1..=(20.0 * fs) as usize {
            let (a, b) = ((k - 1) as f64 / fs, k as f64 / fs);
            let (x, y) = (on.integral(&sig, a, b), sig.integral(a, b));
            assert_eq!(x.to_bits(), y.to_bits(), "interval {k}");
        }
        assert!(on.active.is_empty(), "every pulse has ended by 20 s");
    }

    /// Closed form ∫ a·sin(ωτ + φ) dτ from 0 to τ.
    fn int_sin(a: f64, w: f64, ph: f64, tau: f64) -> f64 {
        if w == 0.0 {
            a * ph.sin() * tau
        } else {
            a * (ph.cos() - (w * tau + ph).cos()) / w
        }
    }

    #[test]
    fn angles_match_closed_form_integrals() {
        // Hann·sin = ½sin(ωτ+φ) − ¼sin((ω+Ω)τ+φ) − ¼sin((ω−Ω)τ+φ), Ω = 2π/T (product to sum).
        let s = parse(
            "[[motion.yaw_rate]]\nstart_s = 2.0\nduration_s = 9.0\namplitude_deg_s = 20.0\n\
             frequency_hz = 0.37\nphase_deg = 30.0\n\
             [[motion.roll_rate]]\nstart_s = 3.3\nduration_s = 5.0\namplitude_deg_s = 2.0\n\
             frequency_hz = 0.5\nphase_deg = -40.0\nwindow = \"rect\"\n",
        )
        .unwrap();
        let r = s.reference().unwrap();
        let (a, w, ph, t0, len) = (20f64.to_radians(), TAU * 0.37, 30f64.to_radians(), 2.0, 9.0);
        let big = TAU / len;
        let (ra, rw, rph) = (2f64.to_radians(), TAU * 0.5, -40f64.to_radians());
        let mut worst: f64 = 0.0;
        for (k, st) in r.states.iter().enumerate() {
            let t = r.t_s[k];
            let tau = (t - t0).clamp(0.0, len);
            let yaw = int_sin(0.5 * a, w, ph, tau)
                - int_sin(0.25 * a, w + big, ph, tau)
                - int_sin(0.25 * a, w - big, ph, tau);
            let roll = int_sin(ra, rw, rph, (t - 3.3).clamp(0.0, 5.0));
            let (r_, _, az) = st.euler();
            let daz = (az - yaw + PI).rem_euclid(TAU) - PI;
            worst = worst.max(daz.abs()).max((r_ - roll).abs());
        }
        assert!(worst < 1e-13, "worst angle error {worst:e} rad");
    }

    #[test]
    fn tukey_window_shape() {
        let m = Manoeuvre {
            start_s: 0.0,
            duration_s: 10.0,
            amplitude_mps2: Some(1.0),
            amplitude_deg_s: None,
            frequency_hz: 0.0,
            phase_deg: 90.0,
            window: Window::Tukey,
            tukey_alpha: Some(0.4),
        };
        let p = Pulse::new(&m, Channel::ForwardAccel);
        assert!((p.value(1.0) - 0.5).abs() < 1e-15); // mid-taper
        assert!((p.value(5.0) - 1.0).abs() < 1e-15);
        assert!((p.value(9.0) - 0.5).abs() < 1e-15);
        assert_eq!(p.value(10.5), 0.0);
        // ∫ = T(1 − α/2) for a unit Tukey window.
        assert!((p.integral(-1.0, 11.0) - 8.0).abs() < 1e-13);
    }
}
