//! Sweeps: every grid point gets a row, scenario-level values change the scenario.

mod common;

use insbench::io::Column;
use insbench::results::sweep::sweep;

#[test]
fn sweep_writes_one_row_per_variant_and_setting() {
    let dir = tempfile::tempdir().unwrap();
    common::small_scenario(dir.path(), 3, 3, common::BASIC_METHODS);
    let sw = dir.path().join("sweep.toml");
    std::fs::write(
        &sw,
        "scenario = \"small.toml\"\nruns = 3\n\
         [[vary]]\nparam = \"earth_rotation\"\nvalues = [true, false]\n\
         [[vary]]\nmethod = \"MA\"\nparam = \"window_s\"\nvalues = [0.2, 1.0, 2.0]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let rep = sweep(&sw, &out, Some(1)).unwrap();
    // 2 settings × (NSY + 3 MA variants).
    assert_eq!(rep.table.n_rows(), 8);
    assert!(out.join("sweep.parquet").exists());
    let Some(Column::F64(med)) = rep.table.column("median_max_horiz_err_m") else {
        panic!("no median column");
    };
    assert!(
        med.iter()
            .all(|v| v.is_some_and(|x| x.is_finite() && x > 0.0))
    );
    let generated = std::fs::read_to_string(out.join("combo-001/scenario.toml")).unwrap();
    assert!(generated.contains("earth_rotation = false"), "{generated}");
    // The report writes the sweep's text and map, and each combination's summary.
    let md = insbench::report::sweep::write(&out, "Sweep test").unwrap();
    assert!(
        md.starts_with("# Sweep test: 3 runs per combination"),
        "{md}"
    );
    assert_eq!(
        md.lines().filter(|l| l.starts_with("| ")).count(),
        1 + 8,
        "{md}"
    );
    assert_eq!(std::fs::read_to_string(out.join("sweep.md")).unwrap(), md);
    for f in [
        "map.png",
        "map.svg",
        "combo-000/summary.md",
        "combo-001/summary.md",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // A grid on a method the scenario does not have is an error naming the field.
    std::fs::write(&sw, "scenario = \"small.toml\"\nruns = 1\n[[vary]]\nmethod = \"X\"\nparam = \"a\"\nvalues = [1]\n").unwrap();
    let e = sweep(&sw, &dir.path().join("bad"), Some(1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("vary[0].method"), "{e}");
}
