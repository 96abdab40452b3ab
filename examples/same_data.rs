//! Compare the data of two results folders table by table, ignoring Parquet metadata:
//! `cargo run --release --example same_data -- A B`. Prints, per table, whether the
//! bytes and the data are the same, and for each column that differs how many rows
//! and by how much. Exit 0 when every table's data is equal, 1 otherwise.
//!
//! Text cells read back as "" whether they were written as '' or NULL, so the change to
//! NULL for absent text does not count as a difference (the bytes do show it).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use insbench::io::{Column, Table};

/// Rows that differ between two columns, and the largest absolute difference of numbers
/// (NaN for text).
fn column_difference(a: &Column, b: &Column) -> Option<(usize, f64)> {
    let (mut rows, mut max) = (0usize, 0.0f64);
    let mut count = |same: bool, diff: f64| {
        if !same {
            rows += 1;
            max = if diff.is_nan() { diff } else { max.max(diff) };
        }
    };
    match (a, b) {
        (Column::F64(x), Column::F64(y)) if x.len() == y.len() => {
            for (p, q) in x.iter().zip(y) {
                let same = p.map(f64::to_bits) == q.map(f64::to_bits);
                let diff = match (p, q) {
                    (Some(p), Some(q)) => (p - q).abs(),
                    _ => f64::INFINITY,
                };
                count(same, diff);
            }
        }
        (Column::I64(x), Column::I64(y)) if x.len() == y.len() => {
            x.iter()
                .zip(y)
                .for_each(|(p, q)| count(p == q, (p - q).abs() as f64));
        }
        (Column::U64(x), Column::U64(y)) if x.len() == y.len() => {
            x.iter()
                .zip(y)
                .for_each(|(p, q)| count(p == q, p.abs_diff(*q) as f64));
        }
        (Column::Str(x), Column::Str(y)) if x.len() == y.len() => {
            x.iter().zip(y).for_each(|(p, q)| count(p == q, f64::NAN));
        }
        (Column::Bool(x), Column::Bool(y)) if x.len() == y.len() => {
            x.iter().zip(y).for_each(|(p, q)| count(p == q, 1.0));
        }
        _ => return Some((a.len().max(b.len()), f64::INFINITY)),
    }
    (rows > 0).then_some((rows, max))
}

/// The first row at which two text columns differ.
fn first_row(a: &Column, b: &Column) -> usize {
    (0..a.len()).find(|&i| a.cell(i) != b.cell(i)).unwrap_or(0)
}

/// Print how `name` differs between the folders; true when its data is the same.
fn compare(a_dir: &Path, b_dir: &Path, name: &str) -> Result<bool, insbench::Error> {
    let (pa, pb) = (a_dir.join(name), b_dir.join(name));
    if !pb.exists() {
        println!("{name}: only in {}", a_dir.display());
        return Ok(false);
    }
    let bytes = std::fs::read(&pa).ok() == std::fs::read(&pb).ok();
    let (a, b) = (Table::read_parquet(&pa)?, Table::read_parquet(&pb)?);
    let mut same = a.names == b.names;
    let mut notes = Vec::new();
    for n in a.names.iter().filter(|n| !b.names.contains(n)) {
        notes.push(format!("column {n} only in the first"));
    }
    for n in b.names.iter().filter(|n| !a.names.contains(n)) {
        notes.push(format!("column {n} only in the second"));
    }
    for (n, col) in a.names.iter().zip(&a.columns) {
        if let Some(other) = b.column(n)
            && let Some((rows, max)) = column_difference(col, other)
        {
            same = false;
            let by = if max.is_nan() {
                format!(
                    "e.g. `{}` → `{}`",
                    col.cell(first_row(col, other)),
                    other.cell(first_row(col, other))
                )
            } else {
                format!("max |Δ| {max:e}")
            };
            notes.push(format!("column {n}: {rows} rows differ, {by}"));
        }
    }
    let verdict = match (bytes, same) {
        (true, _) => "bytes identical",
        (false, true) => "data identical (bytes differ: metadata)",
        (false, false) => "data differ",
    };
    println!("{name}: {} rows, {verdict}", a.n_rows());
    for n in notes {
        println!("  {n}");
    }
    Ok(same && a.names == b.names)
}

fn main() -> ExitCode {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [a, b] = args.as_slice() else {
        eprintln!("usage: same_data RESULTS_A RESULTS_B");
        return ExitCode::from(2);
    };
    let mut names: Vec<String> = match std::fs::read_dir(a) {
        Ok(d) => d
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter(|n| n.ends_with(".parquet"))
            .collect(),
        Err(e) => {
            eprintln!("{}: {e}", a.display());
            return ExitCode::from(2);
        }
    };
    names.sort();
    let mut all = true;
    for n in &names {
        match compare(a, b, n) {
            Ok(same) => all &= same,
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::from(2);
            }
        }
    }
    if all {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
