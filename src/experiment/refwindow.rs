//! The reference as the runs see it (docs/store.md): a short reference is held whole
//! with the reference's side of its epoch errors; a long one is made again by every run,
//! epoch by epoch from its [`Generator`], and only the epochs some method still needs
//! are kept. Made again, every epoch has the bits of the held reference's, as it follows
//! from the one before by the same operations.

use crate::earth::Earth;
use crate::error::Result;
use crate::kf;
use crate::metrics::epoch::{EpochError, RefEpoch, epoch_error_at};
use crate::motion::{Generator, RefStream, Reference};
use crate::nav::{self, NavState};

/// Longest reference the runs hold whole, with its [`RefEpoch`] terms (6 MB of them):
/// enough for the paper's runs, while a long road run makes its reference again epoch
/// by epoch instead of holding 240 B per epoch (docs/store.md).
pub const REF_HELD_MAX_EPOCHS: usize = 1 << 17;

/// The reference of a scenario, or of one run of a per-run trajectory.
pub enum RefSource {
    /// Held whole: a short reference, or one a compensated method needs whole.
    Held {
        /// The states and the error-free IMU.
        reference: Reference,
        /// The reference's side of the epoch errors, or none for a reference longer
        /// than [`REF_HELD_MAX_EPOCHS`] (each epoch then computes its own).
        terms: Vec<RefEpoch>,
    },
    /// Made again by every run.
    Made(Made),
}

/// A reference made again by every run: its generator, and the states a run needs
/// before it starts.
pub struct Made {
    generator: Generator,
    first: NavState,
    /// The states at the GPS fix epochs (`kf::fix_epochs`), none without fixes.
    fix_states: Vec<NavState>,
}

impl RefSource {
    /// The reference `generator` makes: held whole when it has at most
    /// [`REF_HELD_MAX_EPOCHS`] epochs or `hold` asks for it; else only its first state and
    /// its states at `fix_epochs` (ascending) are kept. Either way every epoch is made
    /// once here, so a manoeuvre the vehicle cannot fly fails before any run.
    pub fn new(generator: Generator, hold: bool, fix_epochs: &[usize]) -> Result<RefSource> {
        Self::with_bound(generator, hold, fix_epochs, REF_HELD_MAX_EPOCHS)
    }

    /// [`RefSource::new`] with `max_held` for the bound (0: made unless `hold`).
    pub fn with_bound(
        generator: Generator,
        hold: bool,
        fix_epochs: &[usize],
        max_held: usize,
    ) -> Result<RefSource> {
        let n_epochs = generator.n_samples() + 1;
        if hold || n_epochs <= max_held {
            let reference = generator.reference()?;
            // Past the bound (held only for a compensated method) its epochs compute
            // their own terms.
            let terms = if n_epochs > REF_HELD_MAX_EPOCHS {
                Vec::new()
            } else {
                RefEpoch::all(&generator.earth, &reference.states)
            };
            return Ok(RefSource::Held { reference, terms });
        }
        let mut stream = generator.stream();
        let first = stream.next_state()?;
        let mut fix_states = Vec::with_capacity(fix_epochs.len());
        let mut s = first;
        for k in 0..n_epochs {
            if k > 0 {
                s = stream.next_state()?;
            }
            while fix_states.len() < fix_epochs.len() && fix_epochs[fix_states.len()] == k {
                fix_states.push(s);
            }
        }
        Ok(RefSource::Made(Made {
            generator,
            first,
            fix_states,
        }))
    }

    /// The reference when it is held whole.
    pub fn held(&self) -> Option<&Reference> {
        match self {
            RefSource::Held { reference, .. } => Some(reference),
            RefSource::Made(_) => None,
        }
    }

    /// Number of IMU samples (the epochs are one more).
    pub fn n_samples(&self) -> usize {
        match self {
            RefSource::Held { reference, .. } => reference.imu.len(),
            RefSource::Made(m) => m.generator.n_samples(),
        }
    }

    /// The state at epoch 0.
    pub fn first(&self) -> &NavState {
        match self {
            RefSource::Held { reference, .. } => &reference.states[0],
            RefSource::Made(m) => &m.first,
        }
    }

    /// The GPS fixes of run `run` over this reference ([`kf::simulate`]).
    pub fn fixes(
        &self,
        cfg: &kf::GpsConfig,
        earth: &Earth,
        fs_hz: f64,
        seed: u64,
        run: u64,
    ) -> Vec<kf::GpsFix> {
        match self {
            RefSource::Held { reference, .. } => {
                kf::simulate(cfg, earth, &reference.states, fs_hz, seed, run)
            }
            RefSource::Made(m) => {
                let n_epochs = m.generator.n_samples() + 1;
                kf::simulate_at(cfg, earth, &m.fix_states, n_epochs, fs_hz, seed, run)
            }
        }
    }

    /// Epochs `0..` in consecutive blocks of `rows` (the last shorter): `make` gets each
    /// with the reference it is in and its range there (the held reference itself, or a
    /// made block as a reference of its own), and `take` what it made once a made block
    /// is dropped, so only one block, or what was made of it, is held at a time.
    pub fn for_each_block<T>(
        &self,
        rows: usize,
        mut make: impl FnMut(&Reference, std::ops::Range<usize>) -> Result<T>,
        mut take: impl FnMut(T) -> Result<()>,
    ) -> Result<()> {
        let n_epochs = self.n_samples() + 1;
        let m = match self {
            RefSource::Held { reference, .. } => {
                for a in (0..n_epochs).step_by(rows) {
                    take(make(reference, a..(a + rows).min(n_epochs))?)?;
                }
                return Ok(());
            }
            RefSource::Made(m) => m,
        };
        let (earth, fs) = (m.generator.earth, m.generator.fs);
        let mut stream = m.generator.stream();
        let mut s = stream.next_state()?;
        for a in (0..n_epochs).step_by(rows) {
            let b = (a + rows).min(n_epochs);
            let samples = b.min(n_epochs - 1) - a;
            let mut block = Reference {
                t_s: (a..b).map(|k| k as f64 / fs).collect(),
                states: Vec::with_capacity(b - a),
                imu: crate::imu::ImuSeries {
                    fs_hz: fs,
                    t_s: (a..a + samples).map(|k| k as f64 / fs).collect(),
                    axes: std::array::from_fn(|_| Vec::with_capacity(samples)),
                },
            };
            for k in a..b {
                block.states.push(s);
                if k + 1 < n_epochs {
                    let next = stream.next_state()?;
                    push_sample(&mut block.imu.axes, &earth, (&s, &next), 1.0 / fs);
                    s = next;
                }
            }
            let made = make(&block, 0..b - a)?;
            drop(block);
            take(made)?;
        }
        Ok(())
    }

    /// A run's window on the reference, holding epoch 0.
    pub fn window(&self) -> Result<RefWindow<'_>> {
        Ok(match self {
            RefSource::Held { reference, terms } => RefWindow::Held { reference, terms },
            RefSource::Made(m) => {
                let mut w = MadeWindow {
                    earth: m.generator.earth,
                    dt: 1.0 / m.generator.fs,
                    fs: m.generator.fs,
                    stream: m.generator.stream(),
                    lo: 0,
                    states: Vec::new(),
                    terms: Vec::new(),
                    imu: Default::default(),
                    t_s: Vec::new(),
                };
                w.make_state()?;
                RefWindow::Made(Box::new(w))
            }
        })
    }
}

/// The epochs of the reference a run holds: all of a held reference, or the stretch
/// of a made one that some method still needs.
pub enum RefWindow<'a> {
    /// A held reference, lent whole.
    Held {
        /// The reference.
        reference: &'a Reference,
        /// Its kept terms (maybe none).
        terms: &'a [RefEpoch],
    },
    /// A reference made as the run goes.
    Made(Box<MadeWindow<'a>>),
}

/// Epochs `lo..` of a made reference: states (and their terms) one more than the IMU
/// samples between them.
pub struct MadeWindow<'a> {
    earth: Earth,
    dt: f64,
    fs: f64,
    stream: RefStream<'a>,
    lo: usize,
    states: Vec<NavState>,
    terms: Vec<RefEpoch>,
    imu: [Vec<f64>; 6],
    t_s: Vec<f64>,
}

impl MadeWindow<'_> {
    /// Make the next state, and the IMU sample that leads to it.
    fn make_state(&mut self) -> Result<()> {
        let k = self.stream.epoch();
        let s = self.stream.next_state()?;
        if let Some(prev) = self.states.last() {
            push_sample(&mut self.imu, &self.earth, (prev, &s), self.dt);
            self.t_s.push((k - 1) as f64 / self.fs);
        }
        self.terms.push(RefEpoch::of(&self.earth, &s));
        self.states.push(s);
        Ok(())
    }
}

/// Append the error-free IMU sample that leads from `s.0` to `s.1` ([`nav::inverse`]'s).
fn push_sample(imu: &mut [Vec<f64>; 6], earth: &Earth, s: (&NavState, &NavState), dt: f64) {
    let (g, a) = nav::inverse_step(earth, s.0, s.1, dt);
    for (v, x) in imu.iter_mut().zip(g.iter().chain(&a)) {
        v.push(*x);
    }
}

impl RefWindow<'_> {
    /// Hold the reference up to epoch `k` (and the IMU samples before it).
    pub fn extend_to(&mut self, k: usize) -> Result<()> {
        if let RefWindow::Made(w) = self {
            while w.lo + w.states.len() <= k {
                w.make_state()?;
            }
        }
        Ok(())
    }

    /// Forget the epochs before `k` once a block's worth is unneeded (so the rest is
    /// moved down rarely).
    pub fn forget_before(&mut self, k: usize) {
        if let RefWindow::Made(w) = self
            && k >= w.lo + crate::denoise::BLOCK_SAMPLES
        {
            // The last state made is always kept: the next sample starts from it (so
            // the samples held stay one fewer than the states).
            let d = (k - w.lo).min(w.states.len() - 1);
            w.states.drain(..d);
            w.terms.drain(..d);
            w.t_s.drain(..d);
            for v in &mut w.imu {
                v.drain(..d);
            }
            w.lo += d;
        }
    }

    /// What the window holds, to read.
    pub fn view(&self) -> RefView<'_> {
        match self {
            RefWindow::Held { reference, terms } => RefView {
                k0: 0,
                states: &reference.states,
                terms,
                imu: std::array::from_fn(|i| reference.imu.axes[i].as_slice()),
                t_s: &reference.imu.t_s,
            },
            RefWindow::Made(w) => RefView {
                k0: w.lo,
                states: &w.states,
                terms: &w.terms,
                imu: std::array::from_fn(|i| w.imu[i].as_slice()),
                t_s: &w.t_s,
            },
        }
    }
}

/// Epochs `k0..` of the reference, indexed by absolute epoch.
#[derive(Clone, Copy)]
pub struct RefView<'a> {
    k0: usize,
    states: &'a [NavState],
    terms: &'a [RefEpoch],
    imu: [&'a [f64]; 6],
    t_s: &'a [f64],
}

impl<'a> RefView<'a> {
    /// The reference state at epoch `k`.
    pub fn state(&self, k: usize) -> &'a NavState {
        &self.states[k - self.k0]
    }

    /// The errors of `est` against the reference at epoch `k`.
    pub fn error(&self, earth: &Earth, k: usize, est: &NavState) -> EpochError {
        let r = self.state(k);
        match self.terms.get(k - self.k0) {
            Some(t) => epoch_error_at(t, r, est),
            None => epoch_error_at(&RefEpoch::of(earth, r), r, est),
        }
    }

    /// The error-free IMU samples `a..b`, six axes in `Axis::ALL` order.
    pub fn imu(&self, a: usize, b: usize) -> [&'a [f64]; 6] {
        self.imu.map(|x| &x[a - self.k0..b - self.k0])
    }

    /// The times of samples `a..b`, s.
    pub fn t_s(&self, a: usize, b: usize) -> &'a [f64] {
        &self.t_s[a - self.k0..b - self.k0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use std::path::Path;

    fn scenario(duration_s: f64) -> Scenario {
        Scenario::parse(
            &format!(
                "name = \"t\"\nsample_rate_hz = 50.0\nduration_s = {duration_s}\n\
                 earth_rotation = true\n\
                 [initial]\nlat_deg = 44.2\nlon_deg = -76.5\nspeed_mps = 10.0\n\
                 [[motion.yaw_rate]]\nstart_s = 1.0\nduration_s = 30.0\n\
                 amplitude_deg_s = 8.0\nfrequency_hz = 0.2\n\
                 [[motion.forward_accel]]\nstart_s = 5.0\nduration_s = 40.0\n\
                 amplitude_mps2 = 0.7\nfrequency_hz = 0.1\n"
            ),
            Path::new("w.toml"),
        )
        .unwrap()
    }

    /// The reference of `s` made again by every run (as past the bound).
    fn made(s: &Scenario, fix_epochs: &[usize]) -> RefSource {
        let flight = s.flight();
        let g = Generator::new(&flight, flight.motion).unwrap();
        let r = RefSource::with_bound(g, false, fix_epochs, 0).unwrap();
        assert!(r.held().is_none());
        r
    }

    fn bits(s: &NavState) -> Vec<u64> {
        let mut v = vec![s.lat_rad.to_bits(), s.lon_rad.to_bits(), s.h_m.to_bits()];
        v.extend(s.vel_enu.iter().map(|x| x.to_bits()));
        v.extend(s.c_bl.iter().map(|x| x.to_bits()));
        v
    }

    #[test]
    fn a_made_window_has_the_bits_of_the_held_reference_wherever_it_is_cut() {
        let s = scenario(60.0);
        let held = s.reference().unwrap();
        let made = made(&s, &[]);
        let earth = s.earth();
        let mut w = made.window().unwrap();
        let n = held.imu.len();
        // Windows moved forward in uneven steps, forgetting what is behind.
        let mut lo = 0;
        let mut hi = 0;
        for step in [1usize, 7, 300, 8192, 5, 9000, 2, 4000, 10_000] {
            let new_hi = (hi + step).min(n);
            w.extend_to(new_hi).unwrap();
            let v = w.view();
            for k in lo..=new_hi {
                assert_eq!(bits(v.state(k)), bits(&held.states[k]), "state {k}");
                let t = RefEpoch::of(&earth, &held.states[k]);
                let est = held.states[(k + 1).min(n)];
                let (a, b) = (
                    v.error(&earth, k, &est),
                    epoch_error_at(&t, &held.states[k], &est),
                );
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "error at {k}");
            }
            for (ax, y) in v.imu(lo, new_hi).iter().zip(&held.imu.axes) {
                let want: Vec<u64> = y[lo..new_hi].iter().map(|x| x.to_bits()).collect();
                let got: Vec<u64> = ax.iter().map(|x| x.to_bits()).collect();
                assert_eq!(got, want);
            }
            assert_eq!(v.t_s(lo, new_hi), &held.imu.t_s[lo..new_hi]);
            hi = new_hi;
            lo = (lo + step / 2).min(hi);
            w.forget_before(lo);
        }
        assert_eq!(hi, n);
    }

    #[test]
    fn made_blocks_are_the_rows_of_the_held_reference() {
        let s = scenario(60.0);
        let flight = s.flight();
        let held =
            RefSource::new(Generator::new(&flight, flight.motion).unwrap(), true, &[]).unwrap();
        let made = made(&s, &[]);
        let n_epochs = held.n_samples() + 1;
        for rows in [1000, 3001, n_epochs, n_epochs + 5] {
            let batches = |src: &RefSource| {
                let mut v = Vec::new();
                src.for_each_block(rows, crate::results::reference::reference_batch, |b| {
                    v.push(b);
                    Ok(())
                })
                .unwrap();
                v
            };
            let (a, b) = (batches(&held), batches(&made));
            assert_eq!(a.len(), n_epochs.div_ceil(rows));
            assert_eq!(a, b, "blocks of {rows}");
        }
    }

    #[test]
    fn fixes_from_the_kept_states_are_those_of_the_held_reference() {
        let s = scenario(60.0);
        let held = s.reference().unwrap();
        let cfg = kf::GpsConfig::default();
        let ks = kf::fix_epochs(&cfg, held.states.len(), 50.0);
        let made = made(&s, &ks);
        let earth = s.earth();
        let a = made.fixes(&cfg, &earth, 50.0, 7, 3);
        let b = kf::simulate(&cfg, &earth, &held.states, 50.0, 7, 3);
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        assert_eq!(a.len(), 61);
    }
}
