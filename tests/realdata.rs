//! The recorded drive data/drive_0708: readers (golden values), the filter
//! with GNSS on, raw-data outage drift, determinism across threads, and bad
//! input exiting 2 with the file and field named.

use std::path::{Path, PathBuf};
use std::process::Command;

use insbench::earth::Earth;
use insbench::io::rtklib;
use insbench::realdata::{self, Drive, EvalConfig, EvalOptions, PassSetup, run_pass};
use proptest::prelude::*;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/drive_0708")
        .join(name)
}

fn config_text(outages: &str, methods: &str, files: (&Path, &Path, &Path)) -> String {
    let base = std::fs::read_to_string(data("outages-30s.toml")).unwrap();
    let head = base.split("[outages]").next().unwrap();
    let head = head
        .replace(
            "\"imu_1934.csv\"",
            &format!("{:?}", files.0.display().to_string()),
        )
        .replace(
            "\"imu_1934.csv.tag\"",
            &format!("{:?}", files.1.display().to_string()),
        )
        .replace(
            "\"gnss_1934_sf.pos\"",
            &format!("{:?}", files.2.display().to_string()),
        );
    format!("{head}\n[outages]\n{outages}\n{methods}")
}

fn std_files() -> (PathBuf, PathBuf, PathBuf) {
    (
        data("imu_1934.csv"),
        data("imu_1934.csv.tag"),
        data("gnss_1934_sf.pos"),
    )
}

const RAW: &str = "[[method]]\nlabel = \"NSY\"\nkind = \"raw\"\n";

fn cfg(outages: &str, methods: &str) -> EvalConfig {
    let (a, b, c) = std_files();
    EvalConfig::parse(
        &config_text(outages, methods, (&a, &b, &c)),
        Path::new("test.toml"),
    )
    .unwrap()
}

#[test]
fn imu_and_tag_golden() {
    let p = data("imu_1934.csv");
    let raw = rtklib::parse_raw_imu(&std::fs::read(&p).unwrap(), &p, 50.0).unwrap();
    assert_eq!(raw.len(), 54_860);
    assert_eq!(raw.acc_g[0], [0.119, 0.027, 1.013]);
    assert_eq!(raw.gyro_dps[0], [-0.671, 3.082, 0.198]);
    assert_eq!(raw.counter_ms[0], 261_906.0);
    assert_eq!(raw.acc_g[54_859], [0.108, 0.022, 1.010]);
    assert_eq!(raw.gyro_dps[54_859], [-0.229, 0.465, 0.099]);
    assert_eq!(raw.counter_ms[54_859], 810_496.0);
    let t = data("imu_1934.csv.tag");
    let tag = rtklib::parse_tag(&std::fs::read(&t).unwrap(), &t).unwrap();
    assert_eq!(tag.header, "TIMETAG RTKLIB demo5");
    assert_eq!(tag.time_s, 1_752_003_261);
    assert!((tag.frac_s - 0.854).abs() < 1e-9);
    assert_eq!(tag.ticks_ms.len(), 37_632);
    assert_eq!(
        (tag.ticks_ms[0], *tag.ticks_ms.last().unwrap()),
        (131, 548_731)
    );
    // 2025-07-08 19:34:21.985 GPST, log delay −0.125 s.
    let tm = rtklib::imu_timing(&raw, &tag, -0.125, 0.01, &p, &t).unwrap();
    assert!((tm.t0_s - (1_752_003_261.0 + 0.854 + 0.131 - 0.125)).abs() < 1e-6);
    // The span is a difference of two GPST values near 1.75e9 s (ulp 2.4e-7 s).
    assert!((tm.fs_hz - 54_859.0 / 548.6).abs() < 1e-6, "{}", tm.fs_hz);
}

#[test]
fn pos_golden() {
    let p = data("gnss_1934_sf.pos");
    let pos = rtklib::parse_pos(&std::fs::read(&p).unwrap(), &p).unwrap();
    assert_eq!(pos.epochs.len(), 2_197);
    assert_eq!(pos.epochs.iter().filter(|e| e.q == 1).count(), 2_189);
    assert_eq!(pos.epochs.iter().filter(|e| e.q == 2).count(), 8);
    let a = pos.epochs[0];
    assert!((a.t_s - rtklib::parse_gpst("2025/07/08", "19:34:18.499").unwrap()).abs() < 1e-9);
    assert_eq!(
        (a.lat_deg, a.lon_deg, a.h_m),
        (40.0966268, -105.1474483, 1601.474)
    );
    assert_eq!(a.sd_neu_m, [0.0098995, 0.0098995, 0.01]);
    assert_eq!(a.vel_neu_mps, Some([0.01, -0.002, 0.009]));
    let z = pos.epochs[2_196];
    assert!((z.t_s - a.t_s - 549.0).abs() < 1e-6);
    assert_eq!(
        (z.lat_deg, z.lon_deg, z.h_m, z.q, z.ns),
        (40.0966402, -105.147472, 1601.468, 1, 23)
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    #[test]
    fn parsers_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let p = Path::new("fuzz");
        // Every failure is bad input (exit 2), never an internal error.
        if let Err(e) = rtklib::parse_raw_imu(&bytes, p, 50.0) {
            prop_assert!(e.is_bad_input(), "{e}");
        }
        if let Err(e) = rtklib::parse_tag(&bytes, p) {
            prop_assert!(e.is_bad_input(), "{e}");
        }
        if let Err(e) = rtklib::parse_pos(&bytes, p) {
            prop_assert!(e.is_bad_input(), "{e}");
        }
    }

    #[test]
    fn numeric_noise_lines_never_panic(lines in proptest::collection::vec("[-0-9., /:%a-z]{0,60}", 0..20)) {
        let text = lines.join("\n");
        let p = Path::new("fuzz");
        if let Err(e) = rtklib::parse_raw_imu(text.as_bytes(), p, 50.0) {
            prop_assert!(e.is_bad_input(), "{e}");
        }
        if let Err(e) = rtklib::parse_pos(text.as_bytes(), p) {
            prop_assert!(e.is_bad_input(), "{e}");
        }
    }
}

fn setup_pass(c: &EvalConfig, windows: &[(f64, f64)]) -> realdata::PassResult {
    let earth = Earth::default();
    let drive = Drive::load(c).unwrap();
    let al = &c.alignment;
    let init = drive
        .align(&earth, al.static_s, al.min_speed_mps, &c.gnss.use_q)
        .unwrap();
    let s = PassSetup {
        drive: &drive,
        init: &init,
        cfg: c,
        earth,
    };
    run_pass(&s, &drive.imu, windows)
}

#[test]
fn gnss_throughout_rms_within_20_cm() {
    let c = cfg("windows_s = [[40.0, 70.0]]", RAW);
    let r = setup_pass(&c, &[]);
    assert!(r.gnss_n > 2000, "{}", r.gnss_n);
    assert!(
        r.gnss_rms_horiz_m <= 0.2,
        "horizontal RMS {} m",
        r.gnss_rms_horiz_m
    );
}

/// Bound on the mean of the per-outage max horizontal error of raw data in the
/// source's six 30 s windows; set from the measured value (see README, Real data).
const RAW_30S_BOUND_M: f64 = 65.0;

#[test]
fn raw_30s_outages_within_measured_bound() {
    let ws = [40.0, 130.0, 220.0, 310.0, 400.0, 490.0];
    let windows: Vec<(f64, f64)> = ws.iter().map(|&s| (s, s + 30.0)).collect();
    let c = cfg("windows_s = [[40.0, 70.0]]", RAW);
    let r = setup_pass(&c, &windows);
    let mean = r.outages.iter().map(|o| o.max_m).sum::<f64>() / 6.0;
    // 4 Hz fixes: 120 per 30 s window, less the drive's 8 float (Q = 2) epochs,
    // which use_q excludes and which all lie in the first window (measured: 112).
    assert_eq!(
        r.outages.iter().map(|o| o.n_fixes).sum::<usize>(),
        6 * 120 - 8,
        "{:?}",
        r.outages.iter().map(|o| o.n_fixes).collect::<Vec<_>>()
    );
    assert!(
        r.outages.iter().all(|o| o.n_fixes >= 112),
        "{:?}",
        r.outages.iter().map(|o| o.n_fixes).collect::<Vec<_>>()
    );
    assert!(mean <= RAW_30S_BOUND_M, "mean of per-outage max {mean} m");
}

#[test]
fn same_tables_for_one_and_two_threads() {
    let methods = format!(
        "{RAW}\n[[method]]\nlabel = \"Butterworth\"\nkind = \"butterworth\"\nparams = {{ order = 4, cutoff_hz = 10.0 }}\n"
    );
    let c = cfg(
        "length_s = 30.0\ncount = 2\nseed = 5\nmin_start_s = 40.0\nmin_gap_s = 20.0\nruns = 2",
        &methods,
    );
    let run = |n| {
        realdata::evaluate(
            &c,
            &EvalOptions {
                threads: Some(n),
                ..Default::default()
            },
        )
        .unwrap()
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.outages, b.outages);
    assert_eq!(a.runs, b.runs);
    let summary = insbench::report::realdata::summary_markdown;
    assert_eq!(summary(&a), summary(&b));
    assert_eq!(a.outages.n_rows(), 2 * 2 * 2);
    let dir = tempfile::tempdir().unwrap();
    for (ev, d) in [(&a, "a"), (&b, "b")] {
        realdata::write(ev, &dir.path().join(d)).unwrap();
        insbench::report::realdata::write_summary(ev, &dir.path().join(d)).unwrap();
    }
    for f in ["outages.parquet", "runs.parquet", "summary.md"] {
        assert_eq!(
            std::fs::read(dir.path().join("a").join(f)).unwrap(),
            std::fs::read(dir.path().join("b").join(f)).unwrap(),
            "{f}"
        );
    }
}

fn run_bad(config: &str, dir: &Path) -> (i32, String) {
    let p = dir.join("bad.toml");
    std::fs::write(&p, config).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_insbench"))
        .args([
            "evaluate",
            p.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
            "--no-report",
        ])
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn modified(dir: &Path, name: &str, f: impl Fn(String) -> String) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, f(std::fs::read_to_string(data(name)).unwrap())).unwrap();
    p
}

#[test]
fn bad_input_exits_2_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (imu, tag, pos) = std_files();
    let w = "windows_s = [[40.0, 70.0]]";
    // Time jump: drop 10 rows in the middle of the log.
    let jump = modified(d, "imu_1934.csv", |s| {
        let lines: Vec<&str> = s.lines().collect();
        [&lines[..1000], &lines[1010..]].concat().join("\n") + "\n"
    });
    let (code, err) = run_bad(&config_text(w, RAW, (&jump, &tag, &pos)), d);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("imu_1934.csv")
            && err.contains("line 1001")
            && err.contains("counter_ms")
            && err.contains("jumps"),
        "{err}"
    );
    // Stall: a repeated counter.
    let stall = modified(d, "imu_1934.csv", |s| {
        let mut lines: Vec<String> = s.lines().map(String::from).collect();
        lines[500] = lines[499].clone();
        lines.join("\n") + "\n"
    });
    let (code, err) = run_bad(&config_text(w, RAW, (&stall, &tag, &pos)), d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("line 501") && err.contains("stalls"), "{err}");
    // Tag file of another log: the log ends early.
    let short = modified(d, "imu_1934.csv", |s| {
        s.lines().take(30_000).collect::<Vec<_>>().join("\n") + "\n"
    });
    let (code, err) = run_bad(&config_text(w, RAW, (&short, &tag, &pos)), d);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("imu_1934.csv.tag") && err.contains("`ticks`"),
        "{err}"
    );
    // A quality that is not a solution quality.
    let badq = modified(d, "gnss_1934_sf.pos", |s| {
        s.replacen(" 1.0000000 21.0000000", " 9.0000000 21.0000000", 1)
    });
    let (code, err) = run_bad(&config_text(w, RAW, (&imu, &tag, &badq)), d);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("gnss_1934_sf.pos") && err.contains("`Q`") && err.contains("line 2"),
        "{err}"
    );
    // A Q set that is not qualities.
    let text = config_text(w, RAW, (&imu, &tag, &pos)).replace("use_q = [1]", "use_q = [0]");
    let (code, err) = run_bad(&text, d);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("bad.toml") && err.contains("gnss.use_q"),
        "{err}"
    );
    // Windows overlapping, and outside the data.
    for (ws, what) in [
        ("windows_s = [[40.0, 70.0], [60.0, 90.0]]", "overlap"),
        ("windows_s = [[530.0, 560.0]]", "outside the data"),
        ("windows_s = [[10.0, 40.0]]", "outside the data"),
    ] {
        let (code, err) = run_bad(&config_text(ws, RAW, (&imu, &tag, &pos)), d);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("bad.toml") && err.contains("outages.windows_s") && err.contains(what),
            "{err}"
        );
    }
    // No motion: only the first 30 s of the solution (the car stands still).
    let still = modified(d, "gnss_1934_sf.pos", |s| {
        s.lines().take(121).collect::<Vec<_>>().join("\n") + "\n"
    });
    let (code, err) = run_bad(&config_text(w, RAW, (&imu, &tag, &still)), d);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("gnss_1934_sf.pos") && err.contains("`vn`/`ve`") && err.contains("no motion"),
        "{err}"
    );
    // Unknown field.
    let text =
        config_text(w, RAW, (&imu, &tag, &pos)).replace("[alignment]", "[alignment]\nbogus = 1");
    let (code, err) = run_bad(&text, d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("bad.toml") && err.contains("bogus"), "{err}");
}

/// An external method reading `file`: a de-noised copy of the log.
fn external(file: &Path) -> String {
    format!(
        "{RAW}\n[[method]]\nlabel = \"EXT\"\nkind = \"external\"\npath = {:?}\n",
        file.display().to_string()
    )
}

#[test]
fn the_log_itself_as_an_external_method_is_nsy_and_a_bad_copy_is_refused() {
    let w = "windows_s = [[40.0, 70.0], [130.0, 160.0]]";
    let ev = realdata::evaluate(
        &cfg(w, &external(&data("imu_1934.csv"))),
        &EvalOptions::default(),
    )
    .unwrap();
    let at = |l: &str| {
        let i = ev.methods.iter().position(|(m, _)| m == l).unwrap();
        (0..ev.passes.placements)
            .map(|p| {
                ev.passes
                    .result(i, p)
                    .outages
                    .iter()
                    .map(|o| o.max_m.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(at("NSY"), at("EXT"));
    assert_eq!(ev.gnss_rms[0].1.to_bits(), ev.gnss_rms[1].1.to_bits());
    // A copy one row short, and one whose counter moved, exit 2 naming the copy.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, tag, pos) = std_files();
    let short = d.join("short.csv");
    let log = std::fs::read_to_string(data("imu_1934.csv")).unwrap();
    let lines: Vec<&str> = log.lines().collect();
    std::fs::write(&short, lines[..lines.len() - 1].join("\n") + "\n").unwrap();
    let (code, err) = run_bad(
        &config_text(w, &external(&short), (&data("imu_1934.csv"), &tag, &pos)),
        d,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("short.csv")
            && err.contains("field `rows`")
            && err.contains("external method `EXT`"),
        "{err}"
    );
    let moved = d.join("moved.csv");
    let mut fields: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let last = fields[5].rsplit_once(',').unwrap().0.to_string();
    let c: f64 = fields[5].rsplit_once(',').unwrap().1.parse().unwrap();
    fields[5] = format!("{last},{}", c + 1.0);
    std::fs::write(&moved, fields.join("\n") + "\n").unwrap();
    let (code, err) = run_bad(
        &config_text(w, &external(&moved), (&data("imu_1934.csv"), &tag, &pos)),
        d,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("moved.csv") && err.contains("sample 5: field `counter_ms`"),
        "{err}"
    );
    assert!(!d.join("out").exists());
}
