//! Monte Carlo throughput on the paper's 120 s scenario (NSY + WDN + FOS):
//! one run at a time on one thread (beside the same scenario with NSY alone, so the
//! de-noisers' share is a ratio measured in one run, and with three NSY methods, the
//! floor of a three-method run whose de-noisers cost nothing) and on all threads, and
//! a batch of runs on all threads.

use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;

use insbench::experiment::Prepared;
use insbench::scenario::Scenario;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-120s.toml");
    let scenario = Scenario::load(&path).unwrap();
    let seed = scenario.seed;
    let p = Prepared::new(scenario).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let raw_only = Prepared::new(Scenario::parse(&raw_only(&text), &path).unwrap()).unwrap();
    assert_eq!(raw_only.methods.len(), 1);
    let three_raw = Prepared::new(Scenario::parse(&raw_thrice(&text), &path).unwrap()).unwrap();
    assert_eq!(three_raw.methods.len(), 3);
    let mut g = c.benchmark_group("engine_paper_120s");
    g.sample_size(10);
    g.throughput(Throughput::Elements(1));
    // A run side by side uses the pool's threads: "one thread" is a pool of one.
    let one = pool(Some(1));
    let pool = pool(None);
    let threads = pool.current_num_threads();
    for (name, p, pool) in [
        ("one_run_one_thread".to_string(), &p, &one),
        ("one_run_one_thread_raw_only".to_string(), &raw_only, &one),
        ("one_run_one_thread_three_raw".to_string(), &three_raw, &one),
        (format!("one_run_{threads}_threads"), &p, &pool),
    ] {
        let mut run = 0u64;
        g.bench_function(name, |b| {
            b.iter(|| {
                run += 1;
                pool.install(|| p.run_side_by_side(seed, run)).unwrap()
            })
        });
    }
    let batch = 32u64;
    g.throughput(Throughput::Elements(batch));
    g.bench_function(
        format!("batch_{batch}_runs_{}_threads", pool.current_num_threads()),
        |b| {
            b.iter(|| {
                pool.install(|| {
                    (0..batch)
                        .into_par_iter()
                        .map(|r| p.run(seed, r).unwrap())
                        .count()
                })
            })
        },
    );
    g.finish();
}

/// A pool of `threads` threads, or of one per core.
fn pool(threads: Option<usize>) -> rayon::ThreadPool {
    let b = rayon::ThreadPoolBuilder::new();
    match threads {
        Some(t) => b.num_threads(t),
        None => b,
    }
    .build()
    .unwrap()
}

/// The paper scenario with its first method (NSY, raw) alone: the methods after it,
/// up to `[evaluation]`, cut out.
fn raw_only(text: &str) -> String {
    let second = text.match_indices("[[method]]").nth(1).unwrap().0;
    let evaluation = text.find("\n[evaluation]").unwrap();
    assert!(second < evaluation);
    format!("{}{}", &text[..second], &text[evaluation..])
}

/// The paper scenario with NSY three times over (as three methods, each
/// mechanized and measured) in place of NSY, WDN and FOS.
fn raw_thrice(text: &str) -> String {
    let only = raw_only(text);
    let evaluation = only.find("\n[evaluation]").unwrap();
    let more = "\n[[method]]\nlabel = \"NSY 2\"\nkind = \"raw\"\n\n[[method]]\nlabel = \"NSY 3\"\nkind = \"raw\"\n";
    format!("{}{more}{}", &only[..evaluation], &only[evaluation..])
}

/// The paper scenario with every de-noiser compensated from the INS's own state.
fn compensated(text: &str) -> String {
    text.replace(
        "kind = \"wavelet\"",
        "kind = \"wavelet\"\ncompensate = \"nav\"",
    )
    .replace("kind = \"fos\"", "kind = \"fos\"\ncompensate = \"nav\"")
}

/// The cost of `compensate = "nav"`: the same runs with and without it, in one group.
fn bench_compensation(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-120s.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let nav = compensated(&text);
    assert_eq!(nav.matches("compensate = \"nav\"").count(), 2);
    let mut g = c.benchmark_group("engine_paper_120s_compensation");
    g.sample_size(10);
    g.throughput(Throughput::Elements(1));
    for (name, t) in [("none", text.as_str()), ("nav", nav.as_str())] {
        let scenario = Scenario::parse(t, &path).unwrap();
        let seed = scenario.seed;
        let p = Prepared::new(scenario).unwrap();
        let mut run = 0u64;
        g.bench_function(format!("one_run_one_thread_compensate_{name}"), |b| {
            b.iter(|| {
                run += 1;
                p.run(seed, run % 64).unwrap()
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    // Criterion's plots need a system font, which this crate deliberately does not use.
    config = Criterion::default().without_plots();
    targets = bench, bench_compensation
}
criterion_main!(benches);
