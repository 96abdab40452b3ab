//! A recorded drive ready for the filter: IMU samples in the body frame
//! (x right, y forward, z up; SI) on the GNSS clock, GNSS epochs in ENU
//! terms, the lever arm, and the initial alignment (docs/realdata.md §3).

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

use super::config::EvalConfig;
use crate::earth::Earth;
use crate::earth::G0;
use crate::error::{Error, Result};
use crate::imu::ImuSeries;
use crate::io::rtklib::{self, PosEpoch};
use crate::kf::gps;
use crate::nav::NavState;

/// One GNSS epoch, times in seconds after the first epoch of the file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// Time, s after the first GNSS epoch.
    pub t_s: f64,
    /// Latitude, rad.
    pub lat_rad: f64,
    /// Longitude, rad.
    pub lon_rad: f64,
    /// Ellipsoidal height, m.
    pub h_m: f64,
    /// Solution quality.
    pub q: u8,
    /// σ east, north, up, m.
    pub sd_enu_m: [f64; 3],
    /// Velocity east, north, up, m/s, with its σ, where given.
    pub vel: Option<([f64; 3], [f64; 3])>,
}

impl Fix {
    fn from_pos(e: &PosEpoch, t0: f64) -> Fix {
        let [sn, se, su] = e.sd_neu_m;
        Fix {
            t_s: e.t_s - t0,
            lat_rad: e.lat_deg.to_radians(),
            lon_rad: e.lon_deg.to_radians(),
            h_m: e.h_m,
            q: e.q,
            sd_enu_m: [se, sn, su],
            vel: e
                .vel_neu_mps
                .zip(e.sd_vel_neu_mps)
                .map(|(v, s)| ([v[1], v[0], v[2]], [s[1], s[0], s[2]])),
        }
    }

    /// Horizontal speed, m/s (0 without velocity).
    pub fn speed(&self) -> f64 {
        self.vel.map_or(0.0, |(v, _)| v[0].hypot(v[1]))
    }
}

/// The initial navigation state and gyro biases from the data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Init {
    /// IMU epoch the filter starts at.
    pub k0: usize,
    /// State at that epoch (IMU position).
    pub state: NavState,
    /// Gyro biases from the static window, rad/s (body x, y, z).
    pub gyro_bias: [f64; 3],
    /// Time of the GNSS epoch whose course gave the heading, s.
    pub heading_from_s: f64,
}

/// A loaded drive.
#[derive(Debug, Clone)]
pub struct Drive {
    /// IMU in the body frame, SI, `t_s` in seconds after the first GNSS epoch.
    pub imu: ImuSeries,
    /// GNSS epochs.
    pub fixes: Vec<Fix>,
    /// Antenna position relative to the IMU, body frame (x right, y forward, z up), m.
    pub lever_b: Vector3<f64>,
    /// GPST of the first GNSS epoch, s since 1970.
    pub t_ref_gpst_s: f64,
    /// The GNSS file (for messages).
    pub gnss_file: PathBuf,
    /// The IMU file (for messages).
    pub imu_file: PathBuf,
    /// The log's counter of each sample, ms: a de-noised copy of the log must repeat it.
    pub counter_ms: Vec<f64>,
}

/// The samples of a raw log in body axes and SI, into `imu` (as long as the log).
fn to_body(raw: &rtklib::RawImu, c: &Matrix3<f64>, imu: &mut ImuSeries) {
    for (k, (gd, ag)) in raw.gyro_dps.iter().zip(&raw.acc_g).enumerate() {
        let g = c * Vector3::from(gd.map(f64::to_radians));
        let a = c * Vector3::from(ag.map(|x| x * G0));
        for i in 0..3 {
            imu.axes[i][k] = g[i];
            imu.axes[3 + i][k] = a[i];
        }
    }
}

/// Aerospace roll-pitch-yaw DCM Rz(ψ)·Ry(θ)·Rx(φ), angles in degrees.
pub fn rpy_dcm(deg: [f64; 3]) -> Matrix3<f64> {
    let [r, p, y] = deg.map(f64::to_radians);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, r.cos(), -r.sin(), 0.0, r.sin(), r.cos());
    let ry = Matrix3::new(p.cos(), 0.0, p.sin(), 0.0, 1.0, 0.0, -p.sin(), 0.0, p.cos());
    let rz = Matrix3::new(y.cos(), -y.sin(), 0.0, y.sin(), y.cos(), 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// (forward, right, down) to this crate's body axes (right, forward, up).
pub fn frd_to_body() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// Sensor axes to body axes: C = P · R(misalignment) · R(rotation) (docs/realdata.md §2).
pub fn sensor_to_body(rotation_deg: [f64; 3], misalignment_deg: [f64; 3]) -> Matrix3<f64> {
    frd_to_body() * rpy_dcm(misalignment_deg) * rpy_dcm(rotation_deg)
}

impl Drive {
    /// Read the IMU log, its tag file and the GNSS solution a config names.
    pub fn load(cfg: &EvalConfig) -> Result<Drive> {
        let imu_file = cfg.resolve(&cfg.imu.file);
        let tag_file = cfg.resolve(&cfg.imu.tag);
        let gnss_file = cfg.resolve(&cfg.gnss.file);
        let raw = rtklib::parse_raw_imu(
            &rtklib::read_bytes(&imu_file)?,
            &imu_file,
            cfg.imu.max_step_s * 1000.0,
        )?;
        let tag = rtklib::parse_tag(&rtklib::read_bytes(&tag_file)?, &tag_file)?;
        let timing = rtklib::imu_timing(
            &raw,
            &tag,
            cfg.imu.logging_delay_s,
            cfg.imu.tag_span_tolerance,
            &imu_file,
            &tag_file,
        )?;
        let pos = rtklib::parse_pos(&rtklib::read_bytes(&gnss_file)?, &gnss_file)?;
        let t_ref = pos.epochs[0].t_s;
        let c = sensor_to_body(cfg.mounting.rotation_deg, cfg.mounting.misalignment_deg);
        let mut imu = ImuSeries::zeros(timing.fs_hz, timing.t0_s - t_ref, raw.len());
        to_body(&raw, &c, &mut imu);
        let lever_frd = Vector3::from(cfg.mounting.antenna_lever_arm_frd_m)
            - Vector3::from(cfg.mounting.imu_lever_arm_frd_m);
        let fixes = pos.epochs.iter().map(|e| Fix::from_pos(e, t_ref)).collect();
        let t_end = imu.t_s.last().copied().unwrap_or(0.0) + imu.dt();
        if imu.t_s[0] >= pos.epochs.last().map_or(0.0, |e| e.t_s - t_ref) || t_end <= 0.0 {
            return Err(Error::Data {
                file: imu_file,
                message: format!(
                    "field `time`: the log ({:.1} … {:.1} s after the first GNSS epoch) does not overlap the GNSS solution {}",
                    imu.t_s[0],
                    t_end,
                    gnss_file.display()
                ),
            });
        }
        Ok(Drive {
            imu,
            fixes,
            lever_b: frd_to_body() * lever_frd,
            t_ref_gpst_s: t_ref,
            gnss_file,
            imu_file,
            counter_ms: raw.counter_ms,
        })
    }

    /// A de-noised copy of the log (an external method's `path`): read as the log is, in
    /// its columns and units, and checked against its length and counter sample by sample.
    pub fn external_imu(&self, cfg: &EvalConfig, path: &Path, label: &str) -> Result<ImuSeries> {
        let raw = rtklib::parse_raw_imu(
            &rtklib::read_bytes(path)?,
            path,
            cfg.imu.max_step_s * 1000.0,
        )?;
        let fault = |message: String| Error::Data {
            file: path.to_path_buf(),
            message: format!("external method `{label}`: {message}"),
        };
        if raw.len() != self.counter_ms.len() {
            return Err(fault(format!(
                "field `rows`: {} samples, the log {} has {}",
                raw.len(),
                self.imu_file.display(),
                self.counter_ms.len()
            )));
        }
        if let Some(k) = (0..raw.len()).find(|&k| raw.counter_ms[k] != self.counter_ms[k]) {
            return Err(fault(format!(
                "sample {k}: field `counter_ms` is {}, the log's is {}: a de-noised copy keeps the log's time column",
                raw.counter_ms[k], self.counter_ms[k]
            )));
        }
        let c = sensor_to_body(cfg.mounting.rotation_deg, cfg.mounting.misalignment_deg);
        let mut imu = self.imu.clone();
        to_body(&raw, &c, &mut imu);
        Ok(imu)
    }

    /// Time of the last GNSS epoch, s.
    pub fn last_fix_s(&self) -> f64 {
        self.fixes.last().map_or(0.0, |f| f.t_s)
    }

    /// Fix linearly interpolated at `t` (position and velocity), from epochs of quality in `use_q`.
    fn fix_at(&self, t: f64, use_q: &[u8]) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let good: Vec<&Fix> = self.fixes.iter().filter(|f| use_q.contains(&f.q)).collect();
        let j = good.iter().position(|f| f.t_s >= t)?;
        let b = good[j];
        let a = if j > 0 { good[j - 1] } else { b };
        let w = if b.t_s > a.t_s {
            (t - a.t_s) / (b.t_s - a.t_s)
        } else {
            0.0
        };
        let lerp = |x: f64, y: f64| x + (y - x) * w;
        let v = |f: &Fix| f.vel.map_or(Vector3::zeros(), |(v, _)| Vector3::from(v));
        Some((
            Vector3::new(
                lerp(a.lat_rad, b.lat_rad),
                lerp(a.lon_rad, b.lon_rad),
                lerp(a.h_m, b.h_m),
            ),
            v(a) + (v(b) - v(a)) * w,
        ))
    }

    /// Static levelling over the first `static_s` of the log, heading from the
    /// GNSS course at the first epoch faster than `min_speed`.
    pub fn align(
        &self,
        earth: &Earth,
        static_s: f64,
        min_speed: f64,
        use_q: &[u8],
    ) -> Result<Init> {
        let k0 = self.imu.t_s.iter().position(|&t| t >= 0.0).unwrap_or(0);
        let t0 = self.imu.t_s[k0];
        let head = self.heading_fix(t0, min_speed, use_q)?;
        self.check_static(t0, static_s)?;
        let k1 = self
            .imu
            .t_s
            .iter()
            .position(|&t| t > t0 + static_s)
            .unwrap_or(self.imu.len());
        let n = (k1 - k0) as f64;
        let mean = |i: usize| self.imu.axes[i][k0..k1].iter().sum::<f64>() / n;
        let f = Vector3::new(mean(3), mean(4), mean(5));
        let w = Vector3::new(mean(0), mean(1), mean(2));
        let (v, _) = head.vel.expect("a moving fix has velocity");
        let azimuth = v[0].atan2(v[1]);
        // f_b = C_blᵀ(0, 0, g) at rest (docs/design.md §2: body x right, y forward, z up).
        let pitch = f.y.atan2(f.x.hypot(f.z));
        let roll = (-f.x).atan2(f.z);
        let (p, vel) = self.fix_at(t0, use_q).ok_or_else(|| Error::Data {
            file: self.gnss_file.clone(),
            message: "field `Q`: no usable epoch after the log starts".into(),
        })?;
        let mut state = NavState::from_euler(p.x, p.y, p.z, vel, roll, pitch, azimuth);
        let w_ie_b = state.c_bl.transpose() * earth.omega_ie(state.lat_rad);
        let arm = state.c_bl * self.lever_b;
        let (lat, lon, h) = gps::offset_enu(earth, p.x, p.y, p.z, &-arm);
        state.lat_rad = lat;
        state.lon_rad = lon;
        state.h_m = h;
        Ok(Init {
            k0,
            state,
            gyro_bias: [w.x - w_ie_b.x, w.y - w_ie_b.y, w.z - w_ie_b.z],
            heading_from_s: head.t_s,
        })
    }

    /// The first usable fix after `t0` faster than `min_speed`: slower courses give no reliable heading.
    fn heading_fix(&self, t0: f64, min_speed: f64, use_q: &[u8]) -> Result<&Fix> {
        self.fixes
            .iter()
            .find(|f| f.t_s > t0 && use_q.contains(&f.q) && f.speed() > min_speed)
            .ok_or_else(|| Error::Data {
                file: self.gnss_file.clone(),
                message: format!(
                    "field `vn`/`ve`: the horizontal speed never exceeds alignment.min_speed_mps = {min_speed} m/s (no motion for the heading alignment{})",
                    if self.fixes.iter().any(|f| f.vel.is_some()) { "" } else { "; the file has no velocity columns" }
                ),
            })
    }

    /// Refuses motion in the levelling window, as levelling assumes the vehicle is at rest.
    fn check_static(&self, t0: f64, static_s: f64) -> Result<()> {
        let moving = self
            .fixes
            .iter()
            .find(|f| f.t_s >= t0 && f.t_s <= t0 + static_s && f.speed() > 0.2);
        if let Some(m) = moving {
            return Err(Error::Data {
                file: self.gnss_file.clone(),
                message: format!(
                    "field `vn`/`ve`: the vehicle moves ({:.2} m/s at {:.2} s) inside the static levelling window (alignment.static_s = {static_s} s)",
                    m.speed(),
                    m.t_s
                ),
            });
        }
        Ok(())
    }
}
