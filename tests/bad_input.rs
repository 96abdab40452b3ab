//! Bad input of every kind exits 2 with one message naming the file; parsers fed
//! arbitrary bytes, strings and mutated valid files never panic.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use insbench::denoise::log::{DenoiseConfig, read_log};
use insbench::results::sweep;
use insbench::scenario::Scenario;
use proptest::prelude::*;

fn cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_insbench"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 2, and the message names `needle` once (the OS error is not printed twice).
fn assert_bad_input(o: &Output, needle: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains(needle), "{needle}: {e}");
}

#[test]
fn missing_unreadable_and_non_utf8_files_exit_2_with_the_os_error_once() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.toml");
    let o = cli(&["run", missing.to_str().unwrap(), "--out", "x"]);
    assert_bad_input(&o, "nope.toml");
    assert_eq!(
        stderr(&o).matches("No such file").count(),
        1,
        "{}",
        stderr(&o)
    );
    let binary = dir.path().join("bin.toml");
    std::fs::write(&binary, [0xff, 0xfe, 0x00, 0x41]).unwrap();
    for args in [
        vec!["run", binary.to_str().unwrap(), "--out", "x"],
        vec!["sweep", binary.to_str().unwrap(), "--out", "x"],
        vec!["trajectory", binary.to_str().unwrap(), "-o", "x.toml"],
        vec!["evaluate", binary.to_str().unwrap(), "--out", "x"],
    ] {
        let o = cli(&args);
        assert_bad_input(&o, "bin.toml");
        assert_eq!(stderr(&o).matches("UTF-8").count(), 1, "{}", stderr(&o));
    }
    // A directory where a file is expected, and a "Parquet" file that is not one.
    let o = cli(&["run", dir.path().to_str().unwrap(), "--out", "x"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let fake = dir.path().join("fake.parquet");
    std::fs::write(&fake, b"PAR1 but not really").unwrap();
    let o = cli(&["allan", fake.to_str().unwrap(), "--column", "gyro_x_radps"]);
    assert_bad_input(&o, "fake.parquet");
    assert!(!dir.path().join("x").exists());
}

#[test]
fn huge_sizes_are_refused_before_anything_is_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 1, 1, common::BASIC_METHODS);
    let text = std::fs::read_to_string(&s).unwrap();
    for (from, to, field) in [
        (
            "sample_rate_hz = 50.0",
            "sample_rate_hz = 1e15",
            "sample_rate_hz",
        ),
        ("\nduration_s = 20.0", "\nduration_s = 1e15", "duration_s"),
    ] {
        std::fs::write(&s, text.replacen(from, to, 1)).unwrap();
        let out = dir.path().join("o");
        let o = cli(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_bad_input(&o, field);
        assert!(stderr(&o).contains("limit"), "{}", stderr(&o));
        assert!(!out.exists());
    }
}

#[test]
fn a_segment_longer_than_the_run_is_bad_input_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let methods = format!(
        "{}segmentation = {{ segment_s = 25.0 }}\n",
        common::BASIC_METHODS
    );
    // 20 s of signal, 25 s segments.
    let s = common::small_scenario(dir.path(), 1, 1, &methods);
    let out = dir.path().join("o");
    let o = cli(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_bad_input(&o, "segmentation.segment_s");
    assert!(
        stderr(&o).contains("longer than the signal"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

#[test]
fn a_log_shorter_than_its_segment_is_bad_input_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("short.csv");
    let mut text = String::from("time,gx,gy,gz,ax,ay,az\n");
    for k in 0..200 {
        text.push_str(&format!("{},0,0,0,0,0,1\n", k as f64 / 100.0));
    }
    std::fs::write(&log, text).unwrap();
    let cfg = dir.path().join("dn.toml");
    std::fs::write(
        &cfg,
        "[input]\ntime_column = \"time\"\ngyro_unit = \"deg_s\"\nacc_unit = \"g\"\n\
         [input.columns]\ngyro_x = \"gx\"\ngyro_y = \"gy\"\ngyro_z = \"gz\"\n\
         acc_x = \"ax\"\nacc_y = \"ay\"\nacc_z = \"az\"\n\
         [[method]]\nlabel = \"MA\"\nkind = \"moving_average\"\n\
         params = { window_s = 0.1 }\nsegmentation = { segment_s = 15.0 }\n",
    )
    .unwrap();
    let out = dir.path().join("clean.csv");
    let o = cli(&[
        "denoise",
        "--method",
        "MA",
        "--config",
        cfg.to_str().unwrap(),
        log.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_bad_input(&o, "short.csv");
    assert!(
        stderr(&o).contains("longer than the signal (2 s)"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

#[test]
fn jobs_0_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 1, 1, common::BASIC_METHODS);
    let out = dir.path().join("o");
    let o = cli(&[
        "run",
        s.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "0",
    ]);
    assert_bad_input(&o, "jobs");
    assert!(!out.exists());
}

#[test]
fn allan_reads_a_simulate_file_and_warns_on_a_moving_channel() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 1, 1, common::BASIC_METHODS);
    let out = dir.path().join("sim");
    let o = cli(&[
        "simulate",
        s.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The reference's last epoch has no IMU sample (an empty cell): it is skipped.
    let r = out.join("reference.parquet");
    let o = cli(&["allan", r.to_str().unwrap(), "--column", "acc_y_mps2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("carries motion"), "{}", stderr(&o));
}

/// A scenario every mutation starts from: the paper's, as shipped.
fn paper_text() -> String {
    std::fs::read_to_string(root().join("scenarios/paper-120s.toml")).unwrap()
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Replace the `which`-th number in `text` by `with`, or drop/duplicate a line.
fn mutate(text: &str, op: u8, which: usize, with: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let li = which % lines.len().max(1);
    match op % 4 {
        0 => lines
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != li)
            .map(|(_, l)| *l)
            .collect::<Vec<_>>()
            .join("\n"),
        1 => {
            let mut v = lines.clone();
            v.insert(li, lines[li]);
            v.join("\n")
        }
        _ => {
            let spans: Vec<(usize, usize)> = {
                let b = text.as_bytes();
                let mut v = Vec::new();
                let mut i = 0;
                while i < b.len() {
                    if b[i].is_ascii_digit() {
                        let j = (i..b.len())
                            .find(|&j| !(b[j].is_ascii_digit() || b[j] == b'.'))
                            .unwrap_or(b.len());
                        v.push((i, j));
                        i = j;
                    } else {
                        i += 1;
                    }
                }
                v
            };
            if spans.is_empty() {
                return text.to_string();
            }
            let (a, b) = spans[which % spans.len()];
            format!("{}{}{}", &text[..a], with, &text[b..])
        }
    }
}

const ODD_VALUES: [&str; 12] = [
    "0",
    "-1",
    "1e15",
    "nan",
    "inf",
    "-inf",
    "1e-300",
    "99999999999",
    "\"x\"",
    "[]",
    "{}",
    "0.0",
];

/// Parse as each of the three config formats; any error must be bad input, never a panic.
fn parse_all(text: &str, dir: &Path) {
    let p = dir.join("f.toml");
    if let Err(e) = Scenario::parse(text, &p) {
        assert!(e.is_bad_input(), "scenario: {e}");
    }
    if let Err(e) = DenoiseConfig::parse(text, &p) {
        assert!(e.is_bad_input(), "denoise config: {e}");
    }
    std::fs::write(&p, text).unwrap();
    if let Err(e) = sweep::check(&p) {
        assert!(e.is_bad_input(), "sweep: {e}");
    }
}

const LOG_CONFIG: &str = "[input]\ntime_column = \"t\"\ngyro_unit = \"deg_s\"\nacc_unit = \"g\"\n[input.columns]\ngyro_x = \"gx\"\ngyro_y = \"gy\"\ngyro_z = \"gz\"\nacc_x = \"ax\"\nacc_y = \"ay\"\nacc_z = \"az\"\n[[method]]\nlabel = \"NSY\"\nkind = \"raw\"\n";

const SWEEP: &str = "scenario = \"paper-120s.toml\"\nruns = 4\n\n[[vary]]\nmethod = \"FOS\"\nparam = \"max_terms\"\nvalues = [3, 6]\n";
const DENOISE: &str = "[input]\ntime_column = \"t\"\ntime_unit = \"s\"\nrate_tolerance = 0.01\n\n[[method]]\nlabel = \"W\"\nkind = \"wavelet\"\nparams = { wavelet = \"db4\", level = 3 }\n";

#[test]
fn the_unmutated_files_are_valid() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.toml");
    Scenario::parse(&paper_text(), &p).unwrap();
    DenoiseConfig::parse(DENOISE, &p).unwrap();
    std::fs::copy(
        root().join("scenarios/paper-120s.toml"),
        dir.path().join("paper-120s.toml"),
    )
    .unwrap();
    std::fs::write(&p, SWEEP).unwrap();
    sweep::check(&p).unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn arbitrary_bytes_and_strings_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400), s in "\\PC{0,200}") {
        let dir = tempfile::tempdir().unwrap();
        parse_all(&String::from_utf8_lossy(&bytes), dir.path());
        parse_all(&s, dir.path());
    }

    #[test]
    fn arbitrary_and_mutated_logs_are_read_or_refused_as_bad_input(
        bytes in proptest::collection::vec(any::<u8>(), 0..400),
        op in any::<u8>(),
        which in any::<usize>(),
        v in 0..ODD_VALUES.len(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let cfg = DenoiseConfig::parse(LOG_CONFIG, &dir.path().join("c.toml")).unwrap();
        let log = dir.path().join("log.csv");
        let mut valid = String::from("t,gx,gy,gz,ax,ay,az\n");
        for k in 0..50 {
            valid.push_str(&format!("{},0.1,0,0,0,0,1\n", k as f64 / 50.0));
        }
        for text in [String::from_utf8_lossy(&bytes).into_owned(), mutate(&valid, op, which, ODD_VALUES[v])] {
            std::fs::write(&log, &text).unwrap();
            if let Err(e) = read_log(&cfg, &log) {
                prop_assert!(e.is_bad_input(), "log: {e}");
            }
        }
        std::fs::write(&log, &bytes).unwrap();
        if let Err(e) = read_log(&cfg, &log) {
            prop_assert!(e.is_bad_input(), "raw bytes: {e}");
        }
    }

    #[test]
    fn mutated_valid_files_never_panic(op in any::<u8>(), which in any::<usize>(), v in 0..ODD_VALUES.len()) {
        let dir = tempfile::tempdir().unwrap();
        let base = paper_text();
        parse_all(&mutate(&base, op, which, ODD_VALUES[v]), dir.path());
        // A sweep over the paper scenario, mutated, and a de-noise config, mutated.
        std::fs::copy(root().join("scenarios/paper-120s.toml"), dir.path().join("paper-120s.toml")).unwrap();
        parse_all(&mutate(SWEEP, op, which, ODD_VALUES[v]), dir.path());
        parse_all(&mutate(DENOISE, op, which, ODD_VALUES[v]), dir.path());
    }
}

#[test]
fn seeds_0_an_unknown_grid_or_error_switch_and_a_free_grid_too_long_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 1, 1, common::BASIC_METHODS);
    let out = dir.path().join("o");
    let o = cli(&[
        "run",
        s.to_str().unwrap(),
        "--seeds",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_bad_input(&o, "seeds");
    assert!(!out.exists());
    let random = root().join("scenarios/random-120s.toml");
    let text = std::fs::read_to_string(&random).unwrap();
    for (from, to, needles) in [
        (
            "\ngrid = \"free\"",
            "\ngrid = \"aligned\"",
            &["grid", "segment", "free"][..],
        ),
        (
            "\nprofile = \"tg6000\"",
            "\nprofile = \"tg6000\"\nerrors = \"gyros\"",
            &["errors", "gyro", "accel", "none"][..],
        ),
        (
            "\nmanoeuvre_s = [8.0, 22.0]",
            "\nmanoeuvre_s = [130.0, 140.0]",
            &["motion.random.manoeuvre_s"][..],
        ),
    ] {
        assert!(text.contains(from), "{from}");
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        let o = cli(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        for n in needles {
            assert_bad_input(&o, n);
        }
        assert!(!out.exists());
    }
}

#[test]
fn a_report_of_a_folder_that_does_not_exist_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-results");
    let o = cli(&["report", missing.to_str().unwrap()]);
    assert_bad_input(&o, "no such folder");
    assert!(!missing.exists());
}
