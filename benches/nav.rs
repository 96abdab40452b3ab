//! Throughput of the forward mechanization step and its exact inverse
//! over the paper-120s reference (9000 epochs per iteration), in epochs/s;
//! with and without the error metrics the engine takes in the same pass.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};

use insbench::earth::Earth;
use insbench::metrics::epoch::{
    EpochError, NavAccumulator, NavMetrics, RefEpoch, epoch_error, epoch_error_at,
};
use insbench::motion;
use insbench::nav;
use insbench::scenario::Scenario;

fn paper_reference() -> (Scenario, motion::Reference) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-120s.toml");
    let s = Scenario::load(&path).expect("paper scenario");
    let r = s.reference().expect("reference");
    (s, r)
}

fn bench_nav(c: &mut Criterion) {
    let (s, r) = paper_reference();
    let earth = s.earth();
    let n = r.imu.len() as u64;
    let mut g = c.benchmark_group("nav");
    g.throughput(Throughput::Elements(n));
    g.bench_function("forward_step", |b| {
        b.iter(|| {
            let mut last = r.states[0];
            nav::mechanize_each(
                &earth,
                black_box(&r.states[0]),
                black_box(&r.imu),
                |_, st| last = *st,
            );
            black_box(last)
        })
    });
    // The engine's metric pass: each epoch compared with the reference and taken into
    // the run's metrics as it is made (no stored series).
    g.bench_function("forward_step_with_error_metrics", |b| {
        b.iter(|| metric_pass(&earth, &r, |k, st| epoch_error(&earth, &r.states[k], st)))
    });
    // As the engine runs a scenario of at most 2^17 epochs: the reference's side of
    // the errors computed once (outside the timed loop), only the estimate's per epoch.
    let terms = RefEpoch::all(&earth, &r.states);
    g.bench_function(
        "forward_step_with_error_metrics_kept_reference_terms",
        |b| {
            b.iter(|| {
                metric_pass(&earth, &r, |k, st| {
                    epoch_error_at(&terms[k], &r.states[k], st)
                })
            })
        },
    );
    let dt = r.imu.dt();
    g.bench_function("inverse_step", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for w in black_box(&r.states).windows(2) {
                let (gy, ac) = nav::inverse_step(&earth, &w[0], &w[1], dt);
                acc += gy[2] + ac[0];
            }
            black_box(acc)
        })
    });
    g.bench_function("reference_paper_120s", |b| {
        b.iter(|| black_box(black_box(&s).reference().unwrap().imu.len()))
    });
    g.finish();
}

/// Mechanize the reference's IMU and take every epoch's errors (`err`) into the
/// run's metrics as they are made, as the engine does (no stored series).
fn metric_pass(
    earth: &Earth,
    r: &motion::Reference,
    err: impl Fn(usize, &nav::NavState) -> EpochError,
) -> NavMetrics {
    let mut acc = NavAccumulator::default();
    nav::mechanize_each(
        earth,
        black_box(&r.states[0]),
        black_box(&r.imu),
        |k, st| acc.push(&err(k, st)),
    );
    black_box(acc.finish())
}

criterion_group! {
    name = benches;
    // Plots off: criterion's plotters backend panics here (FontUnavailable).
    config = Criterion::default().without_plots();
    targets = bench_nav
}
criterion_main!(benches);
