//! Engine integration tests: determinism across threads and shards, resume after SIGKILL.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use insbench::io::{Column, Table};
use insbench::results::{RunOptions, Shard, merge, run};

fn opts(out: &Path, jobs: usize, shard: Shard) -> RunOptions {
    RunOptions {
        jobs: Some(jobs),
        shard,
        out: Some(out.to_path_buf()),
        progress: false,
        ..Default::default()
    }
}

fn read(dir: &Path, name: &str) -> Table {
    Table::read_parquet(&dir.join(format!("{name}.parquet"))).unwrap()
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 6, 4, common::BASIC_METHODS);
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    run(&s, &opts(&a, 1, Shard::ALL)).unwrap();
    run(&s, &opts(&b, 2, Shard::ALL)).unwrap();
    for name in ["runs", "outages", "errors", "signals"] {
        let ta = read(&a, name);
        assert!(ta.n_rows() > 0, "{name} is empty");
        assert_eq!(ta, read(&b, name), "{name} differs between 1 and 2 threads");
    }
    // Same bytes, not only the same values.
    assert_eq!(
        std::fs::read(a.join("runs.parquet")).unwrap(),
        std::fs::read(b.join("runs.parquet")).unwrap()
    );
    let runs = read(&a, "runs");
    assert_eq!(runs.n_rows(), 6 * 2);
}

/// The final tables of a results folder that merged shards must reproduce.
const FINAL_TABLES: [&str; 6] = [
    "runs",
    "outages",
    "errors",
    "outage_errors",
    "signals",
    "summary",
];

/// Shards 0..n of scenario `s`, each computed alone into `dir/part<k>` (and not summarised).
fn shard_parts(s: &Path, dir: &Path, n: usize) -> Vec<std::path::PathBuf> {
    (0..n)
        .map(|k| {
            let p = dir.join(format!("part{k}"));
            let r = run(s, &opts(&p, 1, Shard { index: k, count: n })).unwrap();
            assert!(r.summary.is_none(), "a shard must not summarise alone");
            p
        })
        .collect()
}

#[test]
fn merged_shards_equal_an_unsharded_run() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 7, 2, common::BASIC_METHODS);
    let whole = dir.path().join("whole");
    run(&s, &opts(&whole, 2, Shard::ALL)).unwrap();
    let parts = shard_parts(&s, dir.path(), 3);
    let merged = dir.path().join("merged");
    merge(&parts, &merged).unwrap();
    for name in FINAL_TABLES {
        assert_eq!(read(&whole, name), read(&merged, name), "{name} differs");
    }
    assert_eq!(
        insbench::report::summary::write(&whole).unwrap(),
        insbench::report::summary::write(&merged).unwrap()
    );
    // A missing shard is an error, not a silently smaller result.
    let err = merge(&parts[..2], &dir.path().join("bad")).unwrap_err();
    assert!(err.to_string().contains("missing shards"), "{err}");
}

#[test]
fn a_different_experiment_in_the_same_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 2, 2, common::BASIC_METHODS);
    let out = dir.path().join("o");
    run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    let mut o = opts(&out, 1, Shard::ALL);
    o.seed = Some(99);
    let err = run(&s, &o).unwrap_err();
    assert!(err.to_string().contains("different experiment"), "{err}");
    // --fresh discards the old results and runs the new experiment.
    o.fresh = true;
    run(&s, &o).unwrap();
    let runs = read(&out, "runs");
    assert!(
        matches!(runs.column("seed"), Some(insbench::io::Column::U64(v)) if v.iter().all(|&x| x == 99))
    );
}

#[test]
fn killed_run_resumes_to_identical_results() {
    let dir = tempfile::tempdir().unwrap();
    let runs = 60;
    let s = common::small_scenario(dir.path(), runs, 1, common::BASIC_METHODS);
    let exe = env!("CARGO_BIN_EXE_insbench");
    let out = dir.path().join("killed");
    let args = |o: &Path| {
        vec![
            "run".to_string(),
            s.display().to_string(),
            "--out".into(),
            o.display().to_string(),
            "--jobs".into(),
            "1".into(),
            "--no-report".into(),
        ]
    };
    let mut child = Command::new(exe).args(args(&out)).spawn().unwrap();
    let chunks = out.join("chunks");
    let start = Instant::now();
    let done = |p: &Path| {
        std::fs::read_dir(p).map_or(0, |d| {
            d.filter(|e| {
                e.as_ref()
                    .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "done"))
            })
            .count()
        })
    };
    while done(&chunks) < 3 {
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    let at_kill = done(&chunks);
    assert!(at_kill < runs, "the run finished before it could be killed");
    assert!(!out.join("runs.parquet").exists());

    let st = Command::new(exe).args(args(&out)).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(msg.contains("already present"), "{msg}");

    let fresh = dir.path().join("fresh");
    let st = Command::new(exe).args(args(&fresh)).output().unwrap();
    assert!(st.status.success());
    let a = read(&out, "runs");
    assert_eq!(a.n_rows(), runs * 2, "lost or duplicated rows");
    assert_eq!(a, read(&fresh, "runs"));
    assert_eq!(read(&out, "summary"), read(&fresh, "summary"));
}

#[test]
fn bad_scenario_exits_2_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(
        dir.path(),
        2,
        2,
        "[[method]]\nlabel = \"X\"\nkind = \"raw\"\nwindow = 3\n",
    );
    let exe = env!("CARGO_BIN_EXE_insbench");
    let out = dir.path().join("o");
    let st = Command::new(exe)
        .args(["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(
        msg.contains("small.toml") && msg.contains("window"),
        "{msg}"
    );
    assert!(!out.exists(), "a failed run left output behind");
}

#[test]
fn per_run_trajectories_and_nav_compensation_are_deterministic_across_threads() {
    let dir = tempfile::tempdir().unwrap();
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/random-120s.toml");
    let text = std::fs::read_to_string(p)
        .unwrap()
        .replace("kind = \"fos\"", "kind = \"fos\"\ncompensate = \"nav\"")
        .replace("duration_s = 120.0", "duration_s = 30.0");
    let s = dir.path().join("random.toml");
    std::fs::write(&s, text).unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let o = |out: &Path, jobs| RunOptions {
        runs: Some(4),
        ..opts(out, jobs, Shard::ALL)
    };
    run(&s, &o(&a, 1)).unwrap();
    run(&s, &o(&b, 2)).unwrap();
    assert_eq!(
        std::fs::read(a.join("runs.parquet")).unwrap(),
        std::fs::read(b.join("runs.parquet")).unwrap()
    );
    // The compensation mode is recorded per method.
    let runs = read(&a, "runs");
    let Some(insbench::io::Column::Str(c)) = runs.column("compensate") else {
        panic!("no compensate column");
    };
    assert!(c.iter().any(|x| x == "nav") && c.iter().any(|x| x == "none"));
    // Every registry metric is in runs.parquet and summarised in summary.parquet.
    let summary = read(&a, "summary");
    let Some(insbench::io::Column::Str(metrics)) = summary.column("metric") else {
        panic!("no metric column");
    };
    for name in insbench::metrics::registry::summary_columns() {
        if name == "kf_mean_nis" || name.contains("outage") {
            continue;
        }
        assert!(runs.column(name).is_some(), "runs.parquet lacks {name}");
        assert!(metrics.iter().any(|m| m == name), "summary lacks {name}");
    }
    let md = insbench::report::summary::write(&a).unwrap();
    for heading in [
        "gyro z RMSE (°/s)",
        "max heading error (°)",
        "mean roll error (°)",
    ] {
        assert!(md.contains(heading), "summary.md lacks {heading}");
    }
}

#[test]
fn editing_a_comment_or_the_layout_is_the_same_experiment() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 3, 2, common::BASIC_METHODS);
    let out = dir.path().join("o");
    run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    let text = std::fs::read_to_string(&s).unwrap();
    std::fs::write(
        &s,
        format!(
            "# a note\n{}",
            text.replace("runs = 3", "runs   =   3 # same")
        ),
    )
    .unwrap();
    let again = run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    assert_eq!((again.computed, again.resumed), (0, 3));
    // A real change is still a different experiment.
    std::fs::write(&s, text.replace("speed_mps = 10.0", "speed_mps = 11.0")).unwrap();
    let err = run(&s, &opts(&out, 1, Shard::ALL)).unwrap_err();
    assert!(err.to_string().contains("different experiment"), "{err}");
}

/// `runs` runs of scenario `s` computed at once into `dir/fresh`.
fn fresh_run(s: &Path, dir: &Path, runs: usize) -> std::path::PathBuf {
    let fresh = dir.join("fresh");
    let mut f = opts(&fresh, 1, Shard::ALL);
    f.runs = Some(runs);
    run(s, &f).unwrap();
    fresh
}

#[test]
fn more_runs_extend_a_finished_folder_computing_only_the_missing_ones() {
    let dir = tempfile::tempdir().unwrap();
    // 5 runs in chunks of 2: the last chunk (run 4) keeps run 4 and gets run 5 appended;
    // run 6 opens a new chunk. Only runs 5 and 6 are computed.
    let s = common::small_scenario(dir.path(), 5, 2, common::BASIC_METHODS);
    let out = dir.path().join("o");
    run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    let mut o = opts(&out, 2, Shard::ALL);
    o.runs = Some(7);
    let ext = run(&s, &o).unwrap();
    assert_eq!((ext.computed, ext.resumed), (2, 5));
    assert!(!out.join("chunks/c00002.partial").exists());
    let fresh = fresh_run(&s, dir.path(), 7);
    for name in ["runs", "summary", "errors", "outages"] {
        assert_eq!(read(&out, name), read(&fresh, name), "{name}");
        let bytes = |d: &Path| std::fs::read(d.join(format!("{name}.parquet"))).unwrap();
        assert!(bytes(&out) == bytes(&fresh), "{name}.parquet bytes differ");
    }
    // Fewer runs than the folder holds is refused, not silently truncated.
    o.runs = Some(4);
    assert!(run(&s, &o).is_err());
}

#[test]
fn an_interrupted_extension_extended_again_loses_no_run() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 5, 2, common::BASIC_METHODS);
    let out = dir.path().join("o");
    run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    // What an extension to 6 runs leaves when killed before computing: run 4's chunk
    // marked partial (run 4 kept), the manifest already at 6 runs.
    let chunks = out.join("chunks");
    std::fs::remove_file(chunks.join("c00002.done")).unwrap();
    std::fs::write(chunks.join("c00002.partial"), "4").unwrap();
    let m = std::fs::read_to_string(out.join("manifest.toml")).unwrap();
    assert!(m.contains("runs = 5"), "{m}");
    std::fs::write(out.join("manifest.toml"), m.replace("runs = 5", "runs = 6")).unwrap();
    let mut o = opts(&out, 2, Shard::ALL);
    o.runs = Some(7);
    let ext = run(&s, &o).unwrap();
    assert_eq!((ext.computed, ext.resumed), (2, 5));
    let fresh = fresh_run(&s, dir.path(), 7);
    for name in ["runs", "summary", "errors", "outages"] {
        assert_eq!(read(&out, name), read(&fresh, name), "{name}");
    }
}

#[test]
fn a_scenario_that_fails_validation_or_jobs_0_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    // 2 s segments at 50 Hz (100 samples) cannot take 6 levels of db4.
    let methods = "[[method]]\nlabel = \"W\"\nkind = \"wavelet\"\nsegmentation = { segment_s = 2.0 }\nparams = { wavelet = \"db4\", level = 6 }\n";
    let s = common::small_scenario(dir.path(), 2, 2, methods);
    let out = dir.path().join("o");
    let err = run(&s, &opts(&out, 1, Shard::ALL)).unwrap_err();
    assert!(
        err.is_bad_input() && err.to_string().contains("level"),
        "{err}"
    );
    assert!(!out.exists(), "a failed start left output behind");
    let ok = common::small_scenario(dir.path(), 2, 2, common::BASIC_METHODS);
    let err = run(&ok, &opts(&out, 0, Shard::ALL)).unwrap_err();
    assert!(
        err.is_bad_input() && err.to_string().contains("jobs"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn parquet_files_carry_version_scenario_fingerprint_and_units() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 2, 2, common::BASIC_METHODS);
    let out = dir.path().join("o");
    run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    let manifest = std::fs::read_to_string(out.join("manifest.toml")).unwrap();
    for name in ["runs", "summary", "errors", "reference"] {
        let file = std::fs::File::open(out.join(format!("{name}.parquet"))).unwrap();
        let reader = parquet::file::reader::SerializedFileReader::new(file).unwrap();
        let kv = parquet::file::reader::FileReader::metadata(&reader)
            .file_metadata()
            .key_value_metadata()
            .cloned()
            .unwrap_or_default();
        let get = |k: &str| {
            kv.iter()
                .find(|e| e.key == k)
                .and_then(|e| e.value.clone())
                .unwrap_or_else(|| panic!("{name}: no `{k}`"))
        };
        assert_eq!(get("insbench_version"), env!("CARGO_PKG_VERSION"));
        assert_eq!(get("scenario"), "small");
        assert!(manifest.contains(&get("scenario_fingerprint")), "{name}");
        let t = read(&out, name);
        for col in &t.names {
            if let Some(u) = insbench::io::units::unit_of(col) {
                assert_eq!(get(&format!("unit.{col}")), u, "{name}.{col}");
            }
        }
    }
}

#[test]
fn series_written_as_they_are_made_equal_those_built_in_memory() {
    // The merge reads each kept run's own series files; its rows must be the in-memory tables.
    use insbench::experiment::Prepared;
    use insbench::results::schema::{ResultTable, table};
    use insbench::scenario::Scenario;
    let dir = tempfile::tempdir().unwrap();
    // Series runs 0 and 3 fall in different chunks of 4; 2 workers.
    let s = common::small_scenario(dir.path(), 6, 4, common::BASIC_METHODS);
    let a = dir.path().join("a");
    run(&s, &opts(&a, 2, Shard::ALL)).unwrap();
    let scenario = Scenario::load(&s).unwrap();
    let seed = scenario.seed;
    let p = Prepared::new(scenario).unwrap();
    let outputs: Vec<_> = (0..6).map(|r| p.run(seed, r).unwrap()).collect();
    for which in ResultTable::SERIES {
        let (name, mem) = (which.name(), table(&p, seed, &outputs, which));
        assert!(mem.n_rows() > 0, "{name}: the scenario keeps series");
        let file = read(&a, name);
        assert_eq!(file.names, mem.names, "{name}");
        assert_eq!(file.columns, mem.columns, "{name}");
    }
    // Each method of each kept run has its own series files (runs 0 and 3, both in chunk
    // 0 of 4 runs; the methods advance in step); the chunks hold none of their own.
    let mut series_files: Vec<_> = std::fs::read_dir(a.join("chunks"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| {
            ResultTable::SERIES
                .iter()
                .any(|w| n.ends_with(&format!(".{}.parquet", w.name())))
        })
        .collect();
    series_files.sort();
    let methods = p.methods.len();
    assert!(methods > 1, "the scenario has methods to interleave");
    let mut want: Vec<String> = [0, 3]
        .iter()
        .flat_map(|r| (0..methods).map(move |m| (r, m)))
        .flat_map(|(r, m)| {
            ResultTable::SERIES.map(|w| format!("c00000.r{r}.m{m}.{}.parquet", w.name()))
        })
        .collect();
    want.sort();
    assert_eq!(series_files, want);
}

#[test]
fn series_written_in_parts_merge_to_the_bytes_of_whole_files() {
    // A long kept run writes each series file in parts (their writers' metadata would
    // otherwise grow with the run); the merge reads the parts in order.
    use insbench::results::ResultTable;
    let dir = tempfile::tempdir().unwrap();
    // FOS hands its signals on a 5 s segment (250 samples) at a time: 4 pieces a run,
    // and each of two methods has parts of its own.
    let fos = |label: &str| {
        format!(
            "[[method]]\nlabel = \"{label}\"\nkind = \"fos\"\nsegmentation = {{ segment_s = 5.0 }}\n\
             params = {{ band_hz = [0.0, 0.6] }}\n"
        )
    };
    let methods = format!("{}\n{}", fos("F"), fos("G"));
    let s = common::small_scenario(dir.path(), 4, 4, &methods);
    let (whole, parts) = (dir.path().join("whole"), dir.path().join("parts"));
    run(&s, &opts(&whole, 2, Shard::ALL)).unwrap();
    let small = RunOptions {
        series_part_rows: 37,
        ..opts(&parts, 2, Shard::ALL)
    };
    run(&s, &small).unwrap();
    let names = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d.join("chunks"))
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        v.sort();
        v
    };
    let (a, b) = (names(&whole), names(&parts));
    // Part 2 of FOS's signals of run 0 is there, and none of the whole run's.
    let signals = ResultTable::Signals.name();
    assert!(
        b.contains(&format!("c00000.r0.m1.p2.{signals}.parquet")),
        "{b:?}"
    );
    assert!(!a.iter().any(|n| n.contains(".p1.")), "{a:?}");
    assert!(b.len() > a.len());
    for name in ResultTable::ALL
        .map(ResultTable::name)
        .iter()
        .chain(&["summary"])
    {
        let f = format!("{name}.parquet");
        let (x, y) = (
            std::fs::read(whole.join(&f)).unwrap(),
            std::fs::read(parts.join(&f)).unwrap(),
        );
        assert!(x == y, "{f} differs");
    }
}

#[test]
fn a_kept_run_whose_series_cannot_be_written_fails_with_that_error_and_leaves_no_series() {
    // A kept run's series are written as each method makes them: when a file cannot be
    // written, the run stops with that file's error, and no part of the run's series,
    // written or half-written, is left for a later merge to read.
    use insbench::results::ResultTable;
    let dir = tempfile::tempdir().unwrap();
    let fos = "[[method]]\nlabel = \"F\"\nkind = \"fos\"\nsegmentation = { segment_s = 1.0 }\n\
               params = { band_hz = [0.0, 5.0] }\n";
    let s = common::small_scenario(dir.path(), 2, 2, fos);
    let out = dir.path().join("out");
    // The temporary name of the second part of F's signals in run 0 (50-sample pieces
    // of 37-row parts: made after the first part is closed) is taken by a folder.
    let signals = ResultTable::Signals.name();
    let blocked = out.join("chunks").join(format!(
        ".c00000.r0.m0.p1.{signals}.parquet.tmp-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&blocked).unwrap();
    let small = RunOptions {
        series_part_rows: 37,
        ..opts(&out, 1, Shard::ALL)
    };
    let err = run(&s, &small).unwrap_err().to_string();
    assert!(
        err.contains(&format!("c00000.r0.m0.p1.{signals}.parquet")),
        "{err}"
    );
    let left: Vec<String> = std::fs::read_dir(out.join("chunks"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.contains(".r0."))
        .collect();
    let folder = blocked.file_name().unwrap().to_str().unwrap().to_string();
    assert_eq!(left, vec![folder], "series files left behind");
    assert!(!out.join("chunks").join("c00000.done").exists());
}

/// Every result of one method in one run as text: Debug prints every float in its
/// shortest round-trip form, so equal text is equal bits.
fn method_bits(r: &insbench::experiment::MethodRun) -> String {
    format!(
        "{:?} {:?} {:?} {:?} {:?} {:?}",
        r.metrics.whole, r.metrics.outages, r.metrics.rmse, r.fos_terms, r.metrics.kf, r.series
    )
}

/// Methods whose pieces differ: blocks for raw, segments of two lengths, the whole
/// series for overlapping segments and for a compensated method.
const STEP_METHODS: [&str; 5] = [
    "[[method]]\nlabel = \"NSY\"\nkind = \"raw\"\n",
    "[[method]]\nlabel = \"W\"\nkind = \"wavelet\"\nsegmentation = { segment_s = 5.0 }\n\
     params = { wavelet = \"db3\", level = 3, threshold = \"rigrsure\", mode = \"soft\", rescaling = \"one\" }\n",
    "[[method]]\nlabel = \"F\"\nkind = \"fos\"\nsegmentation = { segment_s = 7.0 }\n\
     params = { band_hz = [0.0, 0.6] }\n",
    "[[method]]\nlabel = \"MA\"\nkind = \"moving_average\"\n\
     segmentation = { segment_s = 6.0, overlap_s = 1.0 }\nparams = { window_s = 0.5 }\n",
    "[[method]]\nlabel = \"C\"\nkind = \"moving_average\"\ncompensate = \"nav\"\n\
     segmentation = { segment_s = 4.0 }\nparams = { window_s = 0.5 }\n",
];

#[test]
fn methods_computed_in_step_give_the_bits_each_gives_alone() {
    // A run advances every method on the same noise piece by piece, and the pieces
    // differ: blocks for raw, segments of two lengths, the whole series for overlapping
    // segments and for a compensated method. None may change another's bits.
    use insbench::experiment::Prepared;
    use insbench::scenario::Scenario;
    let prepared = |dir: &Path, m: &str| {
        std::fs::create_dir_all(dir).unwrap();
        let s = common::small_scenario(dir, 4, 4, m);
        Prepared::new(Scenario::load(&s).unwrap()).unwrap()
    };
    let dir = tempfile::tempdir().unwrap();
    let all = prepared(&dir.path().join("all"), &STEP_METHODS.concat());
    let seed = all.scenario.seed;
    // Run 3 keeps its series, run 1 does not.
    for run in [1, 3] {
        let together = all.run(seed, run).unwrap();
        assert_eq!(together.methods.len(), STEP_METHODS.len());
        for (mi, m) in STEP_METHODS.iter().enumerate() {
            let alone = prepared(&dir.path().join(format!("m{mi}")), m)
                .run(seed, run)
                .unwrap();
            let (t, a) = (&together.methods[mi], &alone.methods[0]);
            assert_eq!(method_bits(t), method_bits(a), "run {run}, method {mi}");
            assert_eq!(t.series.is_some(), run == 3);
        }
    }
}

#[test]
fn a_run_on_one_thread_and_on_four_gives_the_same_bits() {
    // Within a run the methods advance on the pool's threads at once and their segments
    // are made in parallel, then taken in order: the thread count must not show.
    use insbench::experiment::Prepared;
    use insbench::scenario::Scenario;
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 4, 4, &STEP_METHODS.concat());
    let p = Prepared::new(Scenario::load(&s).unwrap()).unwrap();
    let seed = p.scenario.seed;
    let in_pool = |threads: usize, run: u64| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let o = pool.install(|| p.run_side_by_side(seed, run)).unwrap();
        o.methods.iter().map(method_bits).collect::<Vec<_>>()
    };
    // Run 3 keeps its series, run 1 does not.
    for run in [1, 3] {
        let one = in_pool(1, run);
        assert_eq!(one.len(), STEP_METHODS.len());
        assert_eq!(one, in_pool(4, run), "run {run}");
        let alone = p.run(seed, run).unwrap();
        let alone: Vec<String> = alone.methods.iter().map(method_bits).collect();
        assert_eq!(one, alone, "run {run} on the calling thread alone");
    }
}

#[test]
fn held_made_and_per_epoch_reference_terms_give_the_same_bits() {
    // A short reference is held with the reference side of every epoch error; a held
    // one without them computes it at each epoch; a long one is made again by every
    // run. Free-inertial and filtered runs alike must not see the difference.
    use insbench::experiment::Prepared;
    use insbench::experiment::refwindow::RefSource;
    use insbench::scenario::Scenario;
    let gps = "[gps]\nrate_hz = 1.0\nhorizontal_cep50_m = 6.0\nvertical_p50_m = 11.0\n\
               velocity_sigma_mps = 0.06\n\n[gps.filter]\ninit_horizontal_sigma_m = 3.0\n\
               init_vertical_sigma_m = 5.0\ninit_velocity_sigma_mps = 0.1\n\
               init_tilt_sigma_deg = 0.1\ninit_heading_sigma_deg = 1.0\n\n\
               [evaluation]\noutage_mode = \"kf\"\n";
    let methods = "[[method]]\nlabel = \"NSY\"\nkind = \"raw\"\n\n[[method]]\nlabel = \"F\"\n\
                   kind = \"fos\"\nsegmentation = { segment_s = 5.0 }\n\
                   params = { band_hz = [0.0, 0.6] }\n";
    for kf in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let s = common::small_scenario(dir.path(), 4, 4, methods);
        if kf {
            let text = std::fs::read_to_string(&s).unwrap();
            std::fs::write(&s, text.replacen("[evaluation]\n", gps, 1)).unwrap();
        }
        let kept = Prepared::new(Scenario::load(&s).unwrap()).unwrap();
        let Some(held) = kept.reference.held() else {
            panic!("a short reference is held")
        };
        let n_epochs = held.states.len();
        let mut computed = Prepared::new(Scenario::load(&s).unwrap()).unwrap();
        match &mut computed.reference {
            RefSource::Held { terms, .. } => {
                assert_eq!(terms.len(), n_epochs);
                terms.clear();
            }
            RefSource::Made(_) => unreachable!("held above"),
        }
        let mut made = Prepared::new(Scenario::load(&s).unwrap()).unwrap();
        let flight = made.scenario.flight();
        let generator = insbench::motion::Generator::new(&flight, flight.motion).unwrap();
        let fix_epochs = match &made.scenario.gps {
            Some(cfg) if kf => {
                insbench::kf::fix_epochs(cfg, n_epochs, made.scenario.sample_rate_hz)
            }
            _ => Vec::new(),
        };
        let source = RefSource::with_bound(generator, false, &fix_epochs, 0).unwrap();
        assert!(source.held().is_none());
        made.reference = source;
        let seed = kept.scenario.seed;
        for run in [1, 3] {
            let runs = [&kept, &computed, &made].map(|p| p.run(seed, run).unwrap());
            assert_eq!(runs[0].methods.len(), 2);
            // Debug prints every float in its shortest round-trip form: equal text, equal bits.
            let bits = |o: &insbench::experiment::RunOutput| {
                o.methods
                    .iter()
                    .map(|r| {
                        format!(
                            "{:?} {:?} {:?} {:?} {:?}",
                            r.metrics.whole,
                            r.metrics.outages,
                            r.metrics.kf,
                            r.metrics.rmse,
                            r.series
                        )
                    })
                    .collect::<Vec<_>>()
            };
            assert_eq!(
                bits(&runs[0]),
                bits(&runs[1]),
                "kf {kf}, run {run}: per-epoch terms"
            );
            assert_eq!(
                bits(&runs[0]),
                bits(&runs[2]),
                "kf {kf}, run {run}: made reference"
            );
            assert!(runs[0].methods.iter().all(|m| m.metrics.kf.is_some() == kf));
        }
    }
}

#[test]
fn a_merged_folder_is_extended_by_its_experiment_and_refuses_another() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 7, 2, common::BASIC_METHODS);
    let parts = shard_parts(&s, dir.path(), 3);
    let merged = dir.path().join("merged");
    merge(&parts, &merged).unwrap();
    // The same experiment: nothing to compute.
    let same = run(&s, &opts(&merged, 2, Shard::ALL)).unwrap();
    assert_eq!((same.computed, same.resumed), (0, 7));
    // More runs: only the new ones are computed, and the files are a fresh run's.
    let mut o = opts(&merged, 2, Shard::ALL);
    o.runs = Some(9);
    let ext = run(&s, &o).unwrap();
    assert_eq!((ext.computed, ext.resumed), (2, 7));
    let fresh = fresh_run(&s, dir.path(), 9);
    for name in FINAL_TABLES {
        let bytes = |d: &Path| std::fs::read(d.join(format!("{name}.parquet"))).unwrap();
        assert!(
            bytes(&merged) == bytes(&fresh),
            "{name}.parquet bytes differ"
        );
    }
    // Another experiment is refused, and so is a merge into one of its own parts.
    o.seed = Some(99);
    let err = run(&s, &o).unwrap_err();
    assert!(err.to_string().contains("different experiment"), "{err}");
    let err = merge(&parts, &parts[1]).unwrap_err();
    assert!(
        err.to_string().contains("one of the folders merged"),
        "{err}"
    );
}

#[test]
fn results_without_a_manifest_are_refused_not_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 2, 2, common::BASIC_METHODS);
    let out = dir.path().join("o");
    run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    std::fs::remove_file(out.join("manifest.toml")).unwrap();
    let before = std::fs::read(out.join("runs.parquet")).unwrap();
    let err = run(&s, &opts(&out, 1, Shard::ALL)).unwrap_err();
    assert!(err.to_string().contains("without a manifest"), "{err}");
    assert_eq!(std::fs::read(out.join("runs.parquet")).unwrap(), before);
    let mut o = opts(&out, 1, Shard::ALL);
    o.fresh = true;
    run(&s, &o).unwrap();
}

#[test]
fn new_runs_remove_the_report_of_the_earlier_ones() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 2, 2, common::BASIC_METHODS);
    let out = dir.path().join("o");
    run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    std::fs::create_dir_all(out.join("report")).unwrap();
    std::fs::write(out.join("report/report.md"), "2 runs").unwrap();
    let again = run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    assert!(!again.report_removed && out.join("report/report.md").exists());
    let mut o = opts(&out, 1, Shard::ALL);
    o.runs = Some(3);
    let ext = run(&s, &o).unwrap();
    assert!(ext.report_removed && !out.join("report").exists());
}

#[test]
fn seeds_pool_folders_equal_to_single_seed_runs_with_their_spread() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 5, 2, common::BASIC_METHODS);
    let out = dir.path().join("seeds");
    let o = opts(&out, 2, Shard::ALL);
    let rep = insbench::results::seeds::run(&s, &o, 3).unwrap();
    assert_eq!(rep.seeds.len(), 3);
    // Each seed's folder is the run of that seed.
    let single = dir.path().join("single");
    let mut one = opts(&single, 1, Shard::ALL);
    one.seed = Some(rep.seeds[1]);
    run(&s, &one).unwrap();
    let seed_dir = out.join(format!("seed-{}", rep.seeds[1]));
    let bytes = |d: &Path| std::fs::read(d.join("runs.parquet")).unwrap();
    assert!(bytes(&seed_dir) == bytes(&single));
    // The pool holds every run of every seed, and each pooled median lies in the
    // range of the per-seed medians (5 runs per seed, 15 pooled: no interpolation).
    let runs = read(&out, "runs");
    assert_eq!(runs.n_rows(), 3 * read(&single, "runs").n_rows());
    let t = read(&out, "summary");
    let col = |n: &str| match t.column(n) {
        Some(Column::F64(v)) => v.clone(),
        _ => panic!("no {n}"),
    };
    let (med, lo, hi) = (
        col("median"),
        col("seed_median_min"),
        col("seed_median_max"),
    );
    let mut checked = 0;
    for i in 0..t.n_rows() {
        if let (Some(m), Some(l), Some(h)) = (med[i], lo[i], hi[i]) {
            assert!(l <= m && m <= h, "row {i}: {l} ≤ {m} ≤ {h}");
            checked += 1;
        }
    }
    assert!(checked > 10, "{checked}");
    let md = insbench::report::summary::write(&out).unwrap();
    assert!(md.contains("Across 3 seeds"), "{md}");
}

#[test]
fn the_floor_is_the_experiment_without_sensor_errors() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::small_scenario(dir.path(), 3, 2, common::BASIC_METHODS);
    let out = dir.path().join("o");
    run(&s, &opts(&out, 1, Shard::ALL)).unwrap();
    let floor = read(&out.join("floor"), "runs");
    let t = read(&out, "summary");
    let (Some(Column::Str(m)), Some(Column::Str(k)), Some(Column::F64(v))) =
        (t.column("method"), t.column("metric"), t.column("median"))
    else {
        panic!("summary columns");
    };
    let median = |method: &str, metric: &str| {
        (0..m.len())
            .find(|&i| m[i] == method && k[i] == metric)
            .and_then(|i| v[i])
            .unwrap()
    };
    let floor_max = |method: &str| median(method, "floor_max_horiz_err_m");
    let noisy_max = |method: &str| median(method, "max_horiz_err_m");
    let methods = insbench::results::summary::methods(&floor);
    assert!(methods.len() >= 2, "{methods:?}");
    // Raw data without errors navigates to the truth; the errors make it drift.
    assert!(floor_max(&methods[0]) < 1e-3, "{}", floor_max(&methods[0]));
    assert!(noisy_max(&methods[0]) > 100.0 * floor_max(&methods[0]).max(1e-6));
    assert!(
        insbench::report::summary::write(&out)
            .unwrap()
            .contains("Distortion floor")
    );
}
