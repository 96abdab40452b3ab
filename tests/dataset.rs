//! `insbench dataset`: the same bytes whatever the threads; every split is the experiment
//! its scenario names (its noisy IMU is `insbench noise`'s, its target the reference), so
//! a split's parts score as NSY through `kind = "external"`; bad arguments write nothing.

mod common;

use std::path::{Path, PathBuf};

use insbench::axis::Axis;
use insbench::io::{Column, Table};
use insbench::results::dataset::{DatasetOptions, TRUE_PREFIX, dataset, parse_vary};
use insbench::results::noise::{truth_imu, write_noisy};
use insbench::results::{RunOptions, run};
use insbench::scenario::Scenario;

fn options(jobs: usize) -> DatasetOptions {
    DatasetOptions {
        runs: 10,
        splits: [0.6, 0.2, 0.2],
        vary: vec![parse_vary("imu.white_noise_scale=1,3").unwrap()],
        rows_per_file: 2500,
        jobs: Some(jobs),
    }
}

/// Every file under `dir`, by relative path, with its bytes.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

fn floats(t: &Table, name: &str) -> Vec<u64> {
    match t.column(name) {
        Some(Column::F64(v)) => v.iter().map(|x| x.unwrap().to_bits()).collect(),
        _ => panic!("no float column {name}"),
    }
}

#[test]
fn the_same_bytes_on_one_thread_and_on_two() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 1, 1, common::BASIC_METHODS);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let rep = dataset(&s, &a, &options(1)).unwrap();
    dataset(&s, &b, &options(2)).unwrap();
    let (fa, fb) = (files(&a), files(&b));
    // 3 splits × 2 variants; 6 train runs of 1000 rows in parts of at most 2 runs.
    assert_eq!(rep.parts.len(), 6);
    assert!(
        fa.iter()
            .any(|(p, _)| p.ends_with("train/v1/imu/part-00002.parquet")),
        "{:?}",
        fa.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    assert_eq!(fa.len(), fb.len());
    for ((pa, ba), (pb, bb)) in fa.iter().zip(&fb) {
        assert_eq!(pa, pb);
        assert!(ba == bb, "{} differs", pa.display());
    }
}

#[test]
fn a_split_is_the_experiment_its_scenario_names() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 1, 1, common::BASIC_METHODS);
    let out = dir.path().join("ds");
    dataset(&s, &out, &options(2)).unwrap();
    let split = out.join("test/v1");
    let scenario_path = split.join("scenario.toml");
    let text = std::fs::read_to_string(&scenario_path).unwrap();
    let sc = Scenario::parse(&text, &scenario_path).unwrap();
    assert_eq!(sc.evaluation.runs, 2);
    assert_eq!(sc.imu.white_noise_scale, Some(3.0));
    // Its noisy IMU is what `insbench noise` makes of its scenario; its target the truth.
    let noise = dir.path().join("noisy.parquet");
    write_noisy(&sc, &text, 2, &noise).unwrap();
    let noisy = Table::read_parquet(&noise).unwrap();
    // 2 runs of 1000 rows in parts of at most 2500 rows: one part.
    let parts = Table::read_parquet(&split.join("imu/part-00000.parquet")).unwrap();
    let truth = truth_imu(&sc, 1).unwrap();
    for a in Axis::ALL {
        assert_eq!(
            floats(&parts, a.column()),
            floats(&noisy, a.column()),
            "{}",
            a.column()
        );
        let t: Vec<u64> = floats(&parts, &format!("{TRUE_PREFIX}{}", a.column()))[1000..].to_vec();
        assert_eq!(
            t,
            truth
                .axis(a)
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        );
    }
    let errors = Table::read_parquet(&split.join("errors.parquet")).unwrap();
    assert_eq!(errors.n_rows(), 2 * 6);
    // The split's parts, as an external method, score as NSY.
    let scored = dir.path().join("scored.toml");
    let ext = format!(
        "\n[[method]]\nlabel = \"EXT\"\nkind = \"external\"\npath = {:?}\n",
        split.join("imu")
    );
    std::fs::write(&scored, text + &ext).unwrap();
    let res = dir.path().join("res");
    let opts = RunOptions {
        out: Some(res.clone()),
        progress: false,
        ..Default::default()
    };
    run(&scored, &opts).unwrap();
    let runs = Table::read_parquet(&res.join("runs.parquet")).unwrap();
    let Some(Column::Str(m)) = runs.column("method") else {
        panic!()
    };
    let Some(Column::F64(max)) = runs.column("max_horiz_err_m") else {
        panic!()
    };
    let of = |label: &str| {
        (0..m.len())
            .filter(|&i| m[i] == label)
            .map(|i| max[i].unwrap().to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(of("NSY").len(), 2);
    assert_eq!(of("NSY"), of("EXT"));
}

#[test]
fn bad_arguments_and_a_used_folder_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 1, 1, common::BASIC_METHODS);
    let out = dir.path().join("ds");
    let mut o = options(1);
    o.vary = vec![parse_vary("imu.no_such_key=1,2").unwrap()];
    let e = dataset(&s, &out, &o).unwrap_err();
    assert!(
        e.is_bad_input() && e.to_string().contains("no_such_key"),
        "{e}"
    );
    assert!(!out.exists());
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let e = dataset(&s, &out, &options(1)).unwrap_err();
    assert!(e.to_string().contains("not empty"), "{e}");
    assert_eq!(
        std::fs::read_to_string(out.join("keep.txt")).unwrap(),
        "mine"
    );
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(
        !names
            .iter()
            .any(|n| n.to_string_lossy().contains("partial")),
        "{names:?}"
    );
}
