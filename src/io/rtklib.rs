//! Readers for recorded logs in RTKLIB's formats (docs/realdata.md §1):
//! a raw IMU CSV with a millisecond counter plus the binary time-tag file
//! RTKLIB's logger writes beside it, and RTKLIB `.pos` solution files.
//!
//! Every parser takes bytes and the file name, so bad data names the file,
//! line and field, and arbitrary bytes give an error, never a panic.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Length of the tag file's text header, bytes ("TIMETAG RTKLIB …", NUL padded).
pub const TAG_TEXT_LEN: usize = 60;
/// Offset of the first 8-byte record: text, uint32 tick, uint32 time, float64 fraction.
pub const TAG_RECORDS_AT: usize = TAG_TEXT_LEN + 4 + 4 + 8;

/// The time-tag file of a logged stream.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeTag {
    /// Text of the header, NULs stripped.
    pub header: String,
    /// Logger tick (ms) when the file was opened.
    pub tick0: u32,
    /// GPST of the file opening, whole seconds since 1970-01-01 (RTKLIB's gtime_t).
    pub time_s: u32,
    /// Fraction of a second of that time.
    pub frac_s: f64,
    /// Tick (ms since opening) of each record.
    pub ticks_ms: Vec<u32>,
}

impl TimeTag {
    /// GPST (s since 1970) of the first record.
    pub fn start_s(&self) -> f64 {
        self.time_s as f64 + self.frac_s + self.ticks_ms[0] as f64 / 1000.0
    }

    /// GPST (s since 1970) of the last record.
    pub fn end_s(&self) -> f64 {
        self.time_s as f64 + self.frac_s + *self.ticks_ms.last().unwrap_or(&0) as f64 / 1000.0
    }
}

fn data_err(file: &Path, message: String) -> Error {
    Error::Data {
        file: file.to_path_buf(),
        message,
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Parse a tag file: header, start time, then (tick, file position) records.
pub fn parse_tag(bytes: &[u8], file: &Path) -> Result<TimeTag> {
    if bytes.len() < TAG_RECORDS_AT + 8 {
        return Err(data_err(
            file,
            format!(
                "field `records`: {} bytes is too short for a time-tag file (header {TAG_RECORDS_AT} bytes and at least one 8-byte record)",
                bytes.len()
            ),
        ));
    }
    let text: String = bytes[..TAG_TEXT_LEN]
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as char)
        .collect();
    if !text.starts_with("TIMETAG") {
        return Err(data_err(
            file,
            "field `header`: not an RTKLIB time-tag file (no `TIMETAG` header)".into(),
        ));
    }
    let tick0 = u32_at(bytes, TAG_TEXT_LEN);
    let time_s = u32_at(bytes, TAG_TEXT_LEN + 4);
    let mut f = [0u8; 8];
    f.copy_from_slice(&bytes[TAG_TEXT_LEN + 8..TAG_RECORDS_AT]);
    let frac_s = f64::from_le_bytes(f);
    if !(frac_s.is_finite() && (0.0..1.0).contains(&frac_s)) {
        return Err(data_err(
            file,
            format!("field `time fraction`: {frac_s} is not in [0, 1) s"),
        ));
    }
    let recs = &bytes[TAG_RECORDS_AT..];
    let n = recs.len() / 8;
    let mut ticks_ms = Vec::with_capacity(n);
    for i in 0..n {
        let t = u32_at(recs, 8 * i);
        if let Some(&prev) = ticks_ms.last()
            && t < prev
        {
            return Err(data_err(
                file,
                format!("field `tick`: record {i} goes back in time ({t} ms after {prev} ms)"),
            ));
        }
        ticks_ms.push(t);
    }
    Ok(TimeTag {
        header: text,
        tick0,
        time_s,
        frac_s,
        ticks_ms,
    })
}

/// Raw rows of an IMU CSV: `ax,ay,az` (g), `gx,gy,gz` (°/s), millisecond counter.
#[derive(Debug, Clone, PartialEq)]
pub struct RawImu {
    /// Accelerometer samples in the sensor axes, g.
    pub acc_g: Vec<[f64; 3]>,
    /// Gyro samples in the sensor axes, °/s.
    pub gyro_dps: Vec<[f64; 3]>,
    /// Logger counter of each sample, ms.
    pub counter_ms: Vec<f64>,
    /// Whether an incomplete last line was dropped.
    pub dropped_partial_last: bool,
}

impl RawImu {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.counter_ms.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.counter_ms.is_empty()
    }
}

const IMU_FIELDS: [&str; 7] = ["ax", "ay", "az", "gx", "gy", "gz", "counter_ms"];

/// Parse the raw IMU CSV. A first line that is not numeric is taken as a header;
/// an incomplete last line (no newline, too few fields) is dropped, as loggers
/// stopped mid-line leave one. The counter must increase by at most `max_step_ms`.
pub fn parse_raw_imu(bytes: &[u8], file: &Path, max_step_ms: f64) -> Result<RawImu> {
    let text =
        std::str::from_utf8(bytes).map_err(|e| data_err(file, format!("not UTF-8 text: {e}")))?;
    let mut out = RawImu {
        acc_g: Vec::new(),
        gyro_dps: Vec::new(),
        counter_ms: Vec::new(),
        dropped_partial_last: false,
    };
    let ends_with_newline = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, raw) in lines.iter().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let last = i + 1 == lines.len();
        if i == 0 && fields.first().is_some_and(|f| f.parse::<f64>().is_err()) {
            continue; // header line
        }
        if fields.len() != IMU_FIELDS.len() {
            if last && !ends_with_newline && fields.len() < IMU_FIELDS.len() {
                out.dropped_partial_last = true;
                continue;
            }
            return Err(field_count_error(file, line_no, fields.len()));
        }
        let v = parse_imu_row(&fields, file, line_no)?;
        if let Some(&prev) = out.counter_ms.last() {
            check_counter_step(prev, v[6], max_step_ms, file, line_no)?;
        }
        out.acc_g.push([v[0], v[1], v[2]]);
        out.gyro_dps.push([v[3], v[4], v[5]]);
        out.counter_ms.push(v[6]);
    }
    if out.len() < 2 {
        return Err(data_err(
            file,
            format!("field `rows`: {} samples, need at least 2", out.len()),
        ));
    }
    Ok(out)
}

/// The error for a row whose field count does not match the CSV layout, naming the layout.
fn field_count_error(file: &Path, line_no: usize, n_fields: usize) -> Error {
    data_err(
        file,
        format!(
            "line {line_no}: {n_fields} fields, expected {} ({})",
            IMU_FIELDS.len(),
            IMU_FIELDS.join(",")
        ),
    )
}

/// Parses one complete row, so a bad value is reported with its line and field name.
fn parse_imu_row(fields: &[&str], file: &Path, line_no: usize) -> Result<[f64; 7]> {
    let mut v = [0.0; 7];
    for (j, f) in fields.iter().enumerate() {
        v[j] = match f.parse::<f64>() {
            Ok(x) if x.is_finite() => x,
            _ => {
                return Err(data_err(
                    file,
                    format!(
                        "line {line_no}, field `{}`: `{f}` is not a finite number",
                        IMU_FIELDS[j]
                    ),
                ));
            }
        };
    }
    Ok(v)
}

/// Refuses a counter that stalls or jumps, as either would misplace every later sample in time.
fn check_counter_step(
    prev: f64,
    counter: f64,
    max_step_ms: f64,
    file: &Path,
    line_no: usize,
) -> Result<()> {
    let step = counter - prev;
    if step <= 0.0 {
        return Err(data_err(
            file,
            format!(
                "line {line_no}, field `counter_ms`: time stalls ({counter} ms after {prev} ms)"
            ),
        ));
    }
    if step > max_step_ms {
        return Err(data_err(
            file,
            format!(
                "line {line_no}, field `counter_ms`: time jumps by {step} ms (tolerance {max_step_ms} ms)"
            ),
        ));
    }
    Ok(())
}

/// Sample times of a raw log on the tag file's clock (docs/realdata.md §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuTiming {
    /// GPST (s since 1970) of the first sample, logging delay included.
    pub t0_s: f64,
    /// Mean sample rate, Hz: (n − 1) / (end − start).
    pub fs_hz: f64,
}

/// Map the counter linearly onto the tag file's [start, end] and add the
/// logging delay; refuses a tag file whose span differs from the log's by
/// more than `tolerance` (relative).
///
/// Samples are then equally spaced: the counter's 8–11 ms steps are the
/// logger's read-out jitter, not the sampling clock's, and the span is what
/// the two clocks share.
pub fn imu_timing(
    raw: &RawImu,
    tag: &TimeTag,
    delay_s: f64,
    tolerance: f64,
    log: &Path,
    tag_file: &Path,
) -> Result<ImuTiming> {
    let span_log = (raw.counter_ms[raw.len() - 1] - raw.counter_ms[0]) / 1000.0;
    let span_tag = tag.end_s() - tag.start_s();
    if span_tag.is_nan() || span_tag <= 0.0 || ((span_tag - span_log) / span_log).abs() > tolerance
    {
        return Err(data_err(
            tag_file,
            format!(
                "field `ticks`: the tag file spans {span_tag:.3} s but the log {} spans {span_log:.3} s (tolerance {:.2} %): not this log's tag file",
                log.display(),
                tolerance * 100.0
            ),
        ));
    }
    Ok(ImuTiming {
        t0_s: tag.start_s() + delay_s,
        fs_hz: (raw.len() - 1) as f64 / span_tag,
    })
}

/// One epoch of an RTKLIB `.pos` solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosEpoch {
    /// GPST, seconds since 1970-01-01.
    pub t_s: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub h_m: f64,
    /// Solution quality (1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP).
    pub q: u8,
    /// Number of satellites.
    pub ns: u32,
    /// σ north, east, up, m.
    pub sd_neu_m: [f64; 3],
    /// Velocity north, east, up, m/s, where the file has it.
    pub vel_neu_mps: Option<[f64; 3]>,
    /// σ of that velocity, m/s.
    pub sd_vel_neu_mps: Option<[f64; 3]>,
}

/// A parsed `.pos` file.
#[derive(Debug, Clone, PartialEq)]
pub struct PosFile {
    /// The file it came from.
    pub file: PathBuf,
    /// Epochs in time order.
    pub epochs: Vec<PosEpoch>,
}

/// Days from 1970-01-01 to a civil date (proleptic Gregorian; H. Hinnant's algorithm).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// `YYYY/MM/DD` and `hh:mm:ss.sss` as seconds since 1970 (no leap seconds: GPST).
pub fn parse_gpst(date: &str, time: &str) -> Option<f64> {
    let d: Vec<&str> = date.split('/').collect();
    let t: Vec<&str> = time.split(':').collect();
    if d.len() != 3 || t.len() != 3 {
        return None;
    }
    let (y, mo, dd) = (
        d[0].parse::<i64>().ok()?,
        d[1].parse::<i64>().ok()?,
        d[2].parse::<i64>().ok()?,
    );
    let (hh, mm) = (t[0].parse::<i64>().ok()?, t[1].parse::<i64>().ok()?);
    let ss = t[2].parse::<f64>().ok()?;
    let ok = (1900..=2200).contains(&y)
        && (1..=12).contains(&mo)
        && (1..=31).contains(&dd)
        && (0..24).contains(&hh)
        && (0..60).contains(&mm)
        && ss.is_finite()
        && (0.0..61.0).contains(&ss);
    ok.then(|| (days_from_civil(y, mo, dd) * 86_400 + hh * 3600 + mm * 60) as f64 + ss)
}

const POS_FIELDS: [&str; 15] = [
    "date",
    "time",
    "latitude",
    "longitude",
    "height",
    "Q",
    "ns",
    "sdn",
    "sde",
    "sdu",
    "sdne",
    "sdeu",
    "sdun",
    "age",
    "ratio",
];
const VEL_FIELDS: [&str; 6] = ["vn", "ve", "vu", "sdvn", "sdve", "sdvu"];

fn pos_number(s: &str, line: usize, field: &str, file: &Path) -> Result<f64> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(data_err(
            file,
            format!("line {line}, field `{field}`: `{s}` is not a finite number"),
        )),
    }
}

/// Parse an RTKLIB `.pos` file with GPST date/time and latitude/longitude/height
/// (the layout `rnx2rtkp` writes with `out-solformat = llh`), velocity columns optional.
pub fn parse_pos(bytes: &[u8], file: &Path) -> Result<PosFile> {
    let text =
        std::str::from_utf8(bytes).map_err(|e| data_err(file, format!("not UTF-8 text: {e}")))?;
    let mut epochs: Vec<PosEpoch> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('%') {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        let epoch = pos_epoch(&f, line_no, file)?;
        if let Some(prev) = epochs.last()
            && epoch.t_s <= prev.t_s
        {
            return Err(data_err(
                file,
                format!(
                    "line {line_no}, field `time`: does not increase ({:+.3} s from the previous epoch)",
                    epoch.t_s - prev.t_s
                ),
            ));
        }
        epochs.push(epoch);
    }
    if epochs.is_empty() {
        return Err(data_err(file, "field `epochs`: no solution epochs".into()));
    }
    Ok(PosFile {
        file: file.to_path_buf(),
        epochs,
    })
}

/// One solution line split into fields `f`: time, position, quality, σ and velocity if present.
fn pos_epoch(f: &[&str], line_no: usize, file: &Path) -> Result<PosEpoch> {
    if f.len() < POS_FIELDS.len() {
        return Err(data_err(
            file,
            format!(
                "line {line_no}: {} fields, expected at least {} ({})",
                f.len(),
                POS_FIELDS.len(),
                POS_FIELDS.join(" ")
            ),
        ));
    }
    let t_s = parse_gpst(f[0], f[1]).ok_or_else(|| {
        data_err(
            file,
            format!(
                "line {line_no}, field `time`: `{} {}` is not a GPST date and time (YYYY/MM/DD hh:mm:ss.sss)",
                f[0], f[1]
            ),
        )
    })?;
    let v = pos_numbers(f, line_no, file)?;
    let (vel, sdv) = pos_velocity(f, line_no, file)?;
    Ok(PosEpoch {
        t_s,
        lat_deg: v[2],
        lon_deg: v[3],
        h_m: v[4],
        q: v[5] as u8,
        ns: v[6].max(0.0) as u32,
        sd_neu_m: [v[7], v[8], v[9]],
        vel_neu_mps: vel,
        sd_vel_neu_mps: sdv,
    })
}

/// Fields 2..15 of a solution line as numbers (slots 0 and 1 are left 0), checked:
/// position in range, quality 1–6, positive σ.
fn pos_numbers(f: &[&str], line_no: usize, file: &Path) -> Result<[f64; 15]> {
    let mut v = [0.0; 15];
    for (j, slot) in v.iter_mut().enumerate().skip(2) {
        *slot = pos_number(f[j], line_no, POS_FIELDS[j], file)?;
    }
    if !(-90.0..=90.0).contains(&v[2]) || !(-180.0..=360.0).contains(&v[3]) {
        return Err(data_err(
            file,
            format!("line {line_no}, field `latitude`/`longitude`: out of range"),
        ));
    }
    let q = v[5];
    if !(q.fract() == 0.0 && (1.0..=6.0).contains(&q)) {
        return Err(data_err(
            file,
            format!("line {line_no}, field `Q`: {q} is not a solution quality 1–6"),
        ));
    }
    for (j, s) in v[7..10].iter().enumerate() {
        if s.is_nan() || *s <= 0.0 {
            return Err(data_err(
                file,
                format!(
                    "line {line_no}, field `{}`: σ {s} must be positive",
                    POS_FIELDS[7 + j]
                ),
            ));
        }
    }
    Ok(v)
}

/// The velocity columns and their σ when the line has them.
type PosVelocity = (Option<[f64; 3]>, Option<[f64; 3]>);

fn pos_velocity(f: &[&str], line_no: usize, file: &Path) -> Result<PosVelocity> {
    if f.len() < POS_FIELDS.len() + VEL_FIELDS.len() {
        return Ok((None, None));
    }
    let mut w = [0.0; 6];
    for (j, slot) in w.iter_mut().enumerate() {
        *slot = pos_number(f[15 + j], line_no, VEL_FIELDS[j], file)?;
    }
    if w[3..].iter().any(|s| s.is_nan() || *s <= 0.0) {
        return Err(data_err(
            file,
            format!("line {line_no}, field `sdvn`/`sdve`/`sdvu`: σ must be positive"),
        ));
    }
    Ok((Some([w[0], w[1], w[2]]), Some([w[3], w[4], w[5]])))
}

/// Read a file's bytes, naming it on failure.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::read(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gpst_of_a_known_date() {
        // 2025-07-08 19:34:21 is 1752003261 s after 1970 (the drive's tag file).
        assert_eq!(parse_gpst("2025/07/08", "19:34:21"), Some(1_752_003_261.0));
        assert_eq!(parse_gpst("1970/01/01", "00:00:00.5"), Some(0.5));
        assert_eq!(parse_gpst("2025/13/08", "19:34:21"), None);
    }

    #[test]
    fn raw_imu_stall_and_jump_name_the_line() {
        let p = Path::new("x.csv");
        let ok = b"0,0,1,0,0,0,100\n0,0,1,0,0,0,110\n0,0,1,0,0,";
        let r = parse_raw_imu(ok, p, 50.0).unwrap();
        assert_eq!(r.len(), 2);
        assert!(r.dropped_partial_last);
        let stall = b"0,0,1,0,0,0,100\n0,0,1,0,0,0,100\n";
        let e = parse_raw_imu(stall, p, 50.0).unwrap_err().to_string();
        assert!(
            e.contains("line 2") && e.contains("counter_ms") && e.contains("stalls"),
            "{e}"
        );
        let jump = b"0,0,1,0,0,0,100\n0,0,1,0,0,0,110\n0,0,1,0,0,0,300\n";
        let e = parse_raw_imu(jump, p, 50.0).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("jumps"), "{e}");
        let nan = b"0,0,1,0,x,0,100\n0,0,1,0,0,0,110\n";
        let e = parse_raw_imu(nan, p, 50.0).unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("`gy`"), "{e}");
    }

    #[test]
    fn pos_q_out_of_range_is_named() {
        let line = "2025/07/08 19:34:18.499 40.0 -105.0 1601.0 7 21 0.01 0.01 0.01 0 0 0 0 0\n";
        let e = parse_pos(line.as_bytes(), Path::new("g.pos"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("g.pos") && e.contains("`Q`") && e.contains("line 1"),
            "{e}"
        );
    }
}
