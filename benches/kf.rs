//! Criterion benchmarks of the INS/GPS filter: one covariance propagation (beside the
//! same with dense products), one filter epoch (propagation + GPS position update) and
//! one aided minute at 75 Hz.
//!
//! The run time of the whole 1 h road scenario is measured with the CLI
//! (`insbench run scenarios/tg6000-road.toml --runs 1`), not here.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector, Vector3};

use insbench::earth::Earth;
use insbench::kf::filter::{ErrorStateEkf, FilterConfig, ImuNoise, Interval};
use insbench::kf::{self, GpsConfig};
use insbench::nav::NavState;
use insbench::sensors::ImuErrorConfig;

fn tg6000() -> insbench::sensors::ErrorModel {
    let cfg: ImuErrorConfig = toml::from_str("profile = \"tg6000\"").unwrap();
    cfg.resolve("bench").unwrap()
}

fn bench(c: &mut Criterion) {
    let model = tg6000();
    let earth = Earth::default();
    let noise = ImuNoise::from_model(&model);
    let state = NavState::from_euler(
        0.77,
        -1.33,
        90.0,
        Vector3::new(8.0, 12.0, 0.0),
        0.01,
        0.02,
        0.6,
    );
    let iv = Interval {
        dt: 0.1,
        c_mean: state.c_bl,
        f_mean: Vector3::new(0.5, 1.2, 9.81),
        state,
    };
    let mut h = SMatrix::<f64, 3, 15>::zeros();
    let mut r = SMatrix::<f64, 3, 3>::zeros();
    let sig = GpsConfig::default().position_sigma_m();
    for i in 0..3 {
        h[(i, i)] = 1.0;
        r[(i, i)] = sig[i] * sig[i];
    }
    let z = SVector::<f64, 3>::new(1.0, -2.0, 3.0);
    let mut ekf = ErrorStateEkf::new(&FilterConfig::default(), noise, earth);
    c.bench_function("kf_propagate_0.1s", |b| {
        b.iter(|| {
            ekf.propagate(black_box(&iv));
        })
    });
    // The same step with nalgebra's dense products (the form before kf/products.rs):
    // its ratio to the bench above is what skipping the zero terms gains.
    let mut dense = ErrorStateEkf::new(&FilterConfig::default(), noise, earth);
    c.bench_function("kf_propagate_0.1s_dense_products", |b| {
        b.iter(|| {
            let iv = black_box(&iv);
            let ft = dense.f_matrix(iv) * iv.dt;
            let phi = SMatrix::<f64, 15, 15>::identity() + ft + ft * ft * 0.5;
            let q = dense.q_matrix(iv);
            let qd = (phi * q * phi.transpose() + q) * (0.5 * iv.dt);
            let p = phi * dense.p * phi.transpose() + qd;
            dense.p = (p + p.transpose()) * 0.5;
        })
    });
    let mut ekf = ErrorStateEkf::new(&FilterConfig::default(), noise, earth);
    c.bench_function("kf_epoch_propagate_plus_position_update", |b| {
        b.iter(|| {
            ekf.propagate(black_box(&iv));
            black_box(ekf.update(black_box(&z), &h, &r));
        })
    });

    // One aided second at 75 Hz (75 mechanization steps, 10 propagations, 1 update),
    // measured as 60 s of a stationary vehicle and reported per run.
    let fs = 75.0;
    let n = 60 * 75;
    let mut imu = insbench::imu::ImuSeries::zeros(fs, 0.0, n);
    let states = vec![state; n + 1];
    let (g, a) = insbench::nav::inverse_step(
        &earth,
        &NavState {
            vel_enu: Vector3::zeros(),
            ..state
        },
        &NavState {
            vel_enu: Vector3::zeros(),
            ..state
        },
        1.0 / fs,
    );
    for k in 0..n {
        for i in 0..3 {
            imu.axes[i][k] = g[i];
            imu.axes[3 + i][k] = a[i];
        }
    }
    let gps = GpsConfig::default();
    let fixes = kf::simulate(&gps, &earth, &states, fs, 1, 0);
    let mut group = c.benchmark_group("kf_aided");
    group.sample_size(10);
    group.bench_function("aided_60s_at_75Hz", |b| {
        b.iter(|| {
            let mut last = 0.0;
            let inputs = kf::AidedRun {
                earth: &earth,
                cfg: &gps,
                model: &model,
                init_true: &states[0],
                fixes: &fixes,
                outages: &[],
                seed: 1,
                run: 0,
            };
            kf::run(&inputs, black_box(&imu), |e| last = e.state.h_m);
            black_box(last)
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    // Criterion's plots need a system font, which this crate deliberately does not use.
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
