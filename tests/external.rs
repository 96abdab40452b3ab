//! A method computed outside insbench (`kind = "external"`): fed the noise itself it is
//! NSY bit for bit, fed FOS's output it is FOS bit for bit, and every bad file exits 2
//! naming the run, row and column, with nothing written.

use std::path::{Path, PathBuf};
use std::process::Command;

use insbench::axis::Axis;
use insbench::earth::G0;
use insbench::experiment::Prepared;
use insbench::io::{Column, Table};
use insbench::results::external::{RUN, noise_fingerprint, run_fingerprint};
use insbench::results::noise::{stamped, truth_imu, write_noisy};
use insbench::results::{RunOptions, run};
use insbench::scenario::Scenario;

const RUNS: usize = 3;
const PAPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper-120s.toml");

fn paper() -> (String, Scenario) {
    let text = std::fs::read_to_string(PAPER).unwrap();
    let s = Scenario::parse(&text, Path::new(PAPER)).unwrap();
    (text, s)
}

/// The paper scenario in `dir` with an external method `EXT` reading `file`.
fn with_external(dir: &Path, file: &str) -> PathBuf {
    let (text, _) = paper();
    let p = dir.join("s.toml");
    let ext = format!("\n[[method]]\nlabel = \"EXT\"\nkind = \"external\"\npath = \"{file}\"\n");
    std::fs::write(&p, text + &ext).unwrap();
    p
}

/// The bits of every numeric cell of `method`'s rows of runs.parquet, in run order.
fn bits(out: &Path, method: &str, runs: usize) -> Vec<(String, Vec<Option<u64>>)> {
    let t = Table::read_parquet(&out.join("runs.parquet")).unwrap();
    let Some(Column::Str(m)) = t.column("method") else {
        panic!("no method column")
    };
    let rows: Vec<usize> = (0..m.len()).filter(|&i| m[i] == method).collect();
    assert_eq!(rows.len(), runs, "{method}");
    t.names
        .iter()
        .zip(&t.columns)
        .filter_map(|(name, c)| match c {
            Column::F64(v) => Some((
                name.clone(),
                rows.iter().map(|&i| v[i].map(f64::to_bits)).collect(),
            )),
            _ => None,
        })
        .collect()
}

fn run_paper(scenario: &Path, out: &Path, runs: usize) {
    let opts = RunOptions {
        runs: Some(runs),
        out: Some(out.to_path_buf()),
        progress: false,
        ..Default::default()
    };
    run(scenario, &opts).unwrap();
}

#[test]
fn the_noise_itself_scores_as_nsy_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let (text, s) = paper();
    // 8 runs of 9000 rows: run 7 straddles the file's two row groups of 65 536 rows.
    let runs = 8;
    write_noisy(&s, &text, runs, &dir.path().join("noisy.parquet")).unwrap();
    let groups =
        insbench::io::table::parquet_row_groups(&dir.path().join("noisy.parquet")).unwrap();
    assert_eq!(groups, vec![65_536, runs * s.n_samples() - 65_536]);
    let out = dir.path().join("out");
    run_paper(&with_external(dir.path(), "noisy.parquet"), &out, runs);
    let (nsy, ext) = (bits(&out, "NSY", runs), bits(&out, "EXT", runs));
    assert!(nsy.len() > 10);
    assert_eq!(nsy, ext);
}

#[test]
fn fos_output_scores_as_fos_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let (text, s) = paper();
    let noise = noise_fingerprint(&text, &s.source).unwrap();
    let p = Prepared::new(s.clone()).unwrap();
    let fos = p.methods.iter().find(|m| m.label == "FOS").unwrap();
    let model = s.imu.resolve("").unwrap();
    let mut all = Table::new();
    for r in 0..RUNS as u64 {
        let noisy = insbench::sensors::corrupt(&model, &truth_imu(&s, r).unwrap(), s.seed, r);
        let (y, _) = fos.apply_plain(&noisy).unwrap();
        all.append(&stamped(&y, r, &run_fingerprint(&noise, s.seed, r)))
            .unwrap();
    }
    all.write_parquet(&dir.path().join("fos.parquet")).unwrap();
    let out = dir.path().join("out");
    run_paper(&with_external(dir.path(), "fos.parquet"), &out, RUNS);
    assert_eq!(bits(&out, "FOS", RUNS), bits(&out, "EXT", RUNS));
}

/// The noise file, changed by `edit`, run through the CLI: exit 2, the message holds
/// every needle, and no results folder appears.
fn refused(name: &str, edit: impl Fn(&mut Table), needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let (text, s) = paper();
    let good = dir.path().join("good.parquet");
    write_noisy(&s, &text, RUNS + 1, &good).unwrap();
    let mut t = Table::read_parquet(&good).unwrap();
    edit(&mut t);
    t.write_parquet(&dir.path().join("ext.parquet")).unwrap();
    let scenario = with_external(dir.path(), "ext.parquet");
    let out = dir.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_insbench"))
        .args([
            "run",
            scenario.to_str().unwrap(),
            "--runs",
            &RUNS.to_string(),
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{name}: {e}");
    assert!(e.contains("ext.parquet"), "{name}: {e}");
    for n in needles {
        assert!(e.contains(n), "{name}: `{n}` not in: {e}");
    }
    assert!(!out.exists(), "{name}: a results folder was written");
}

/// Keep the rows where `keep(run, row)`.
fn keep_rows(t: &mut Table, keep: impl Fn(i64, usize) -> bool) {
    let Some(Column::I64(runs)) = t.column(RUN) else {
        panic!("no run column")
    };
    let rows: Vec<usize> = (0..runs.len()).filter(|&i| keep(runs[i], i)).collect();
    for c in &mut t.columns {
        *c = match c {
            Column::F64(v) => Column::F64(rows.iter().map(|&i| v[i]).collect()),
            Column::I64(v) => Column::I64(rows.iter().map(|&i| v[i]).collect()),
            Column::Str(v) => Column::Str(rows.iter().map(|&i| v[i].clone()).collect()),
            _ => panic!("unexpected column type"),
        };
    }
}

fn floats<'a>(t: &'a mut Table, name: &str) -> &'a mut Vec<Option<f64>> {
    let i = t.names.iter().position(|n| n == name).unwrap();
    match &mut t.columns[i] {
        Column::F64(v) => v,
        _ => panic!("{name} is not a float column"),
    }
}

#[test]
fn a_missing_an_extra_or_a_short_run_is_refused() {
    let n = paper().1.n_samples();
    refused(
        "missing",
        |t| keep_rows(t, |r, _| r < 2),
        &["run 2 is missing"],
    );
    refused("extra", |_| {}, &["run 3 is not a run of the experiment"]);
    refused(
        "short",
        |t| keep_rows(t, |r, i| r < 3 && i != 2 * n - 1),
        &[&format!(
            "run 1 has {} samples; the scenario's runs have {n}",
            n - 1
        )],
    );
    refused(
        "repeated",
        |t| keep_rows(t, |r, i| r < 3 && !(n..2 * n).contains(&i)),
        &["run 2 where run 1 was due"],
    );
}

#[test]
fn other_noise_is_refused_by_its_fingerprint() {
    let (text, mut s) = paper();
    s.seed += 1;
    let dir = tempfile::tempdir().unwrap();
    let other = dir.path().join("other.parquet");
    write_noisy(&s, &text, RUNS, &other).unwrap();
    let theirs = Table::read_parquet(&other).unwrap();
    refused(
        "other seed",
        |t| *t = theirs.clone(),
        &["run 0, row 0 (sample 0)", "made from other noise"],
    );
}

#[test]
fn non_finite_values_wrong_units_and_a_wrong_time_are_refused() {
    let n = paper().1.n_samples();
    let three = |t: &mut Table| keep_rows(t, |r, _| r < 3);
    refused(
        "nan",
        |t| {
            three(t);
            floats(t, Axis::AccY.column())[n + 5] = Some(f64::NAN);
        },
        &[&format!(
            "run 1, row {} (sample 5), column acc_y_mps2: NaN",
            n + 5
        )],
    );
    refused(
        "inf",
        |t| {
            three(t);
            floats(t, Axis::GyroZ.column())[7] = Some(f64::INFINITY);
        },
        &["run 0, row 7 (sample 7), column gyro_z_radps: inf"],
    );
    refused(
        "acc in g",
        |t| {
            three(t);
            for a in [Axis::AccX, Axis::AccY, Axis::AccZ] {
                for v in floats(t, a.column()).iter_mut() {
                    *v = v.map(|x| x / G0);
                }
            }
        },
        &["run 0: the accelerometers' mean norm", "in g"],
    );
    refused(
        "deg/s column",
        |t| {
            three(t);
            let i = t.names.iter().position(|c| c == "gyro_x_radps").unwrap();
            t.names[i] = "gyro_x_degps".into();
        },
        &["column gyro_x_degps: not the SI column gyro_x_radps"],
    );
    refused(
        "time",
        |t| {
            three(t);
            floats(t, "t_s")[n + 3] = Some(0.5);
        },
        &[&format!("run 1, row {} (sample 3), column t_s", n + 3)],
    );
}
