//! `insbench evaluate`: de-noise a recorded drive with every method, run the
//! filter with GNSS withheld in the outages, and write the tables and the
//! summary (docs/realdata.md §5).

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, Uniform};
use rayon::prelude::*;

use super::config::EvalConfig;
use super::drive::{Drive, Init};
use super::filter::{PassResult, PassSetup, run_pass};
use crate::earth::Earth;
use crate::engine::metrics::{Distribution, improvement_pct, win_rate};
use crate::error::{Error, Result};
use crate::imu::ImuSeries;
use crate::io::atomic::write_string;
use crate::io::{Column, Table};

/// Command-line overrides.
#[derive(Debug, Clone, Default)]
pub struct EvalOptions {
    /// Runs (random placements only); default the config's `outages.runs`.
    pub runs: Option<usize>,
    /// Placement seed; default the config's `outages.seed`.
    pub seed: Option<u64>,
    /// Worker threads; default all cores.
    pub threads: Option<usize>,
}

/// One set of outage windows the filter runs with.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// Run index (0 for explicit windows).
    pub run: usize,
    /// Outage length of this group, s (NaN for explicit windows of mixed lengths).
    pub length_s: f64,
    /// The windows (start, end], s after the first GNSS epoch.
    pub windows: Vec<(f64, f64)>,
}

/// Wall-clock split of an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Timing {
    /// Reading and aligning the data, s.
    pub load_s: f64,
    /// De-noising every method, s.
    pub denoise_s: f64,
    /// Every filter pass, s.
    pub filter_s: f64,
}

/// What an evaluation produced.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// One row per method × run × outage.
    pub outages: Table,
    /// One row per method × run (× length).
    pub runs: Table,
    /// The Markdown summary.
    pub summary_md: String,
    /// Filter accuracy with GNSS on per method: (label, RMS m) of a pass without outages.
    pub gnss_rms: Vec<(String, f64)>,
    /// Timing.
    pub timing: Timing,
    /// The placements used.
    pub placements: Vec<Placement>,
    /// Per-epoch errors of run 0 (method, outage, t since start, error).
    pub series: Table,
    /// Config name.
    pub name: String,
    /// (label, kind) of each method, in config order.
    pub methods: Vec<(String, String)>,
    /// Fixes as (t s, east m, north m) from the first epoch, for plan views.
    pub track_en: Vec<(f64, f64, f64)>,
}

/// The usable span for outages: after the heading alignment, before the last fix.
fn data_span(drive: &Drive, init: &Init) -> (f64, f64) {
    let imu_end = drive.imu.t_s.last().copied().unwrap_or(0.0);
    (init.heading_from_s, drive.last_fix_s().min(imu_end))
}

fn outside(cfg: &EvalConfig, w: (f64, f64), lo: f64, hi: f64) -> Error {
    Error::invalid(
        cfg.context(),
        "outages.windows_s",
        format!(
            "window [{}, {}] lies outside the data: outages must start after the heading alignment at {lo:.2} s and end by {hi:.2} s (seconds after the first GNSS epoch)",
            w.0, w.1
        ),
    )
}

/// Random non-overlapping windows of `len` s, `count` per run, seeded by (seed, run, length index).
fn random_windows(
    cfg: &EvalConfig,
    len: f64,
    li: usize,
    run: usize,
    seed: u64,
    span: (f64, f64),
) -> Result<Vec<(f64, f64)>> {
    let o = &cfg.outages;
    let count = o.count.unwrap_or(1);
    let lo = o.min_start_s.unwrap_or(0.0).max(span.0);
    let hi = span.1 - len;
    let need = count as f64 * (len + o.min_gap_s) - o.min_gap_s;
    if hi < lo || need > span.1 - lo {
        return Err(Error::invalid(
            cfg.context(),
            "outages",
            format!(
                "{count} outages of {len} s with gaps of {} s do not fit between {lo:.2} s and {:.2} s",
                o.min_gap_s, span.1
            ),
        ));
    }
    // Stream per (seed, run, length): any run can be recomputed alone.
    let key = seed ^ (run as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((li as u64) << 56);
    let mut rng = ChaCha8Rng::seed_from_u64(key);
    let u = Uniform::new_inclusive(lo, hi)
        .map_err(|e| Error::invalid(cfg.context(), "outages", e.to_string()))?;
    for _ in 0..100_000 {
        let mut starts: Vec<f64> = (0..count).map(|_| u.sample(&mut rng)).collect();
        starts.sort_by(f64::total_cmp);
        if starts.windows(2).all(|p| p[1] - p[0] >= len + o.min_gap_s) {
            return Ok(starts.into_iter().map(|s| (s, s + len)).collect());
        }
    }
    Err(Error::invalid(
        cfg.context(),
        "outages.count",
        format!(
            "could not place {count} non-overlapping outages of {len} s; lower count or min_gap_s"
        ),
    ))
}

/// The placements a config asks for.
pub fn placements(
    cfg: &EvalConfig,
    drive: &Drive,
    init: &Init,
    opts: &EvalOptions,
) -> Result<Vec<Placement>> {
    let (lo, hi) = data_span(drive, init);
    if let Some(ws) = &cfg.outages.windows_s {
        let windows: Vec<(f64, f64)> = ws.iter().map(|w| (w[0], w[1])).collect();
        for &w in &windows {
            if w.0 < lo || w.1 > hi {
                return Err(outside(cfg, w, lo, hi));
            }
        }
        let l0 = windows[0].1 - windows[0].0;
        let same = windows.iter().all(|w| ((w.1 - w.0) - l0).abs() < 1e-9);
        return Ok(vec![Placement {
            run: 0,
            length_s: if same { l0 } else { f64::NAN },
            windows,
        }]);
    }
    let lengths = cfg
        .outages
        .length_s
        .as_ref()
        .map(|l| l.to_vec())
        .unwrap_or_default();
    let runs = opts.runs.unwrap_or(cfg.outages.runs);
    let seed = opts.seed.or(cfg.outages.seed).unwrap_or(0);
    let mut out = Vec::new();
    for (li, &len) in lengths.iter().enumerate() {
        for run in 0..runs {
            out.push(Placement {
                run,
                length_s: len,
                windows: random_windows(cfg, len, li, run, seed, (lo, hi))?,
            });
        }
    }
    Ok(out)
}

/// Evaluate a config; writes nothing (see [`write`]).
pub fn evaluate(cfg: &EvalConfig, opts: &EvalOptions) -> Result<Evaluation> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = opts.threads {
        b = b.num_threads(n);
    }
    let pool = b
        .build()
        .map_err(|e| Error::Input(format!("thread pool: {e}")))?;
    pool.install(|| evaluate_in_pool(cfg, opts))
}

fn evaluate_in_pool(cfg: &EvalConfig, opts: &EvalOptions) -> Result<Evaluation> {
    let t0 = Instant::now();
    let earth = Earth::default();
    let drive = Drive::load(cfg)?;
    let al = &cfg.alignment;
    let init = drive.align(&earth, al.static_s, al.min_speed_mps, &cfg.gnss.use_q)?;
    let placements = placements(cfg, &drive, &init, opts)?;
    let ctx = cfg.context();
    let built = cfg
        .methods
        .iter()
        .map(|m| m.build(&ctx))
        .collect::<Result<Vec<_>>>()?;
    let t1 = Instant::now();
    let imus: Vec<ImuSeries> = built
        .par_iter()
        .map(|m| m.apply(&drive.imu, None).map(|(s, _)| s))
        .collect::<Result<Vec<_>>>()?;
    let t2 = Instant::now();
    let setup = PassSetup {
        drive: &drive,
        init: &init,
        cfg,
        earth,
    };
    let jobs: Vec<(usize, usize)> = (0..imus.len())
        .flat_map(|m| (0..placements.len()).map(move |p| (m, p)))
        .collect();
    let results: Vec<PassResult> = jobs
        .par_iter()
        .map(|&(m, p)| run_pass(&setup, &imus[m], &placements[p].windows))
        .collect();
    // Accuracy with GNSS on: one pass per method without outages.
    let on: Vec<f64> = imus
        .par_iter()
        .map(|imu| run_pass(&setup, imu, &[]).gnss_rms_horiz_m)
        .collect();
    let t3 = Instant::now();
    let labels: Vec<String> = cfg.methods.iter().map(|m| m.label.clone()).collect();
    let (outages, runs, series) = tables(&labels, &placements, &jobs, &results);
    let gnss_rms: Vec<(String, f64)> = labels.iter().cloned().zip(on).collect();
    let summary_md = summary(cfg, &labels, &gnss_rms, &placements, &jobs, &results);
    Ok(Evaluation {
        outages,
        runs,
        summary_md,
        gnss_rms,
        timing: Timing {
            load_s: (t1 - t0).as_secs_f64(),
            denoise_s: (t2 - t1).as_secs_f64(),
            filter_s: (t3 - t2).as_secs_f64(),
        },
        placements,
        series,
        name: cfg.name.clone(),
        methods: cfg
            .methods
            .iter()
            .map(|m| (m.label.clone(), m.kind.clone()))
            .collect(),
        track_en: track(&drive, &earth),
    })
}

fn track(drive: &Drive, earth: &Earth) -> Vec<(f64, f64, f64)> {
    let f0 = drive.fixes[0];
    drive
        .fixes
        .iter()
        .map(|f| {
            let d = crate::kf::gps::diff_enu(
                earth,
                (f.lat_rad, f.lon_rad, f.h_m),
                (f0.lat_rad, f0.lon_rad, f0.h_m),
            );
            (f.t_s, d.x, d.y)
        })
        .collect()
}

fn tables(
    labels: &[String],
    placements: &[Placement],
    jobs: &[(usize, usize)],
    results: &[PassResult],
) -> (Table, Table, Table) {
    let (mut om, mut orun, mut olen, mut oi, mut os, mut oe) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    let (mut omax, mut omean, mut oend, mut on) = (vec![], vec![], vec![], vec![]);
    let (mut rm, mut rrun, mut rlen, mut rn, mut rmax, mut rmean, mut rend, mut rrms, mut rup) = (
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
    );
    let (mut sm, mut so, mut st, mut se) = (vec![], vec![], vec![], vec![]);
    for (&(m, p), r) in jobs.iter().zip(results) {
        let pl = &placements[p];
        for (i, o) in r.outages.iter().enumerate() {
            om.push(labels[m].clone());
            orun.push(pl.run as i64);
            olen.push(o.end_s - o.start_s);
            oi.push(i as i64);
            os.push(o.start_s);
            oe.push(o.end_s);
            omax.push(o.max_m);
            omean.push(o.mean_m);
            oend.push(o.end_m);
            on.push(o.n_fixes as i64);
            if pl.run == 0 {
                for &(t, e) in &o.series {
                    sm.push(labels[m].clone());
                    so.push(i as i64);
                    st.push(t);
                    se.push(e);
                }
            }
        }
        let mean = |f: fn(&super::filter::OutageError) -> f64| {
            r.outages.iter().map(f).sum::<f64>() / r.outages.len().max(1) as f64
        };
        rm.push(labels[m].clone());
        rrun.push(pl.run as i64);
        rlen.push(pl.length_s);
        rn.push(r.outages.len() as i64);
        rmax.push(mean(|o| o.max_m));
        rmean.push(mean(|o| o.mean_m));
        rend.push(mean(|o| o.end_m));
        rrms.push(r.gnss_rms_horiz_m);
        rup.push(r.updates as i64);
    }
    let mut o = Table::new();
    o.push("method", Column::Str(om))
        .push("run", Column::I64(orun))
        .push("outage", Column::I64(oi))
        .push_f64("length_s", olen)
        .push_f64("start_s", os)
        .push_f64("end_s", oe)
        .push_f64("max_horiz_err_m", omax)
        .push_f64("mean_horiz_err_m", omean)
        .push_f64("end_horiz_err_m", oend)
        .push("n_fixes", Column::I64(on));
    let mut t = Table::new();
    t.push("method", Column::Str(rm))
        .push("run", Column::I64(rrun))
        .push_f64("length_s", rlen)
        .push("n_outages", Column::I64(rn))
        .push_f64("mean_max_horiz_err_m", rmax)
        .push_f64("mean_mean_horiz_err_m", rmean)
        .push_f64("mean_end_horiz_err_m", rend)
        .push_f64("gnss_rms_horiz_m", rrms)
        .push("updates", Column::I64(rup));
    let mut s = Table::new();
    s.push("method", Column::Str(sm))
        .push("outage", Column::I64(so))
        .push_f64("t_since_start_s", st)
        .push_f64("horiz_err_m", se);
    (o, t, s)
}

/// One per-outage figure (max, mean or end error).
type Metric = fn(&super::filter::OutageError) -> f64;

fn f2(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "–".into()
    }
}

fn pct(base: f64, x: f64) -> String {
    improvement_pct(base, x).map_or("–".into(), |p| format!("{p:+.1} %"))
}

/// Per-method values of one metric over every outage of the given placements, paired by order.
fn per_outage(
    m: usize,
    ps: &[usize],
    jobs: &[(usize, usize)],
    results: &[PassResult],
    f: fn(&super::filter::OutageError) -> f64,
) -> Vec<f64> {
    let mut v = Vec::new();
    for &p in ps {
        let j = jobs
            .iter()
            .position(|&x| x == (m, p))
            .expect("every job ran");
        v.extend(results[j].outages.iter().map(f));
    }
    v
}

fn summary(
    cfg: &EvalConfig,
    labels: &[String],
    gnss_rms: &[(String, f64)],
    placements: &[Placement],
    jobs: &[(usize, usize)],
    results: &[PassResult],
) -> String {
    let mut md = String::new();
    let base = labels
        .iter()
        .position(|l| l == cfg.baseline_label())
        .unwrap_or(0);
    let _ = writeln!(md, "# {} — recorded drive, GNSS outages\n", cfg.name);
    let _ = writeln!(
        md,
        "Filter accuracy with GNSS on throughout (RMS of the horizontal prediction error at the fixes used, before each update):\n"
    );
    let _ = writeln!(md, "| method | RMS (m) |\n|---|---|");
    for (l, r) in gnss_rms {
        let _ = writeln!(md, "| {l} | {r:.3} |");
    }
    md.push('\n');
    let mut groups: Vec<f64> = Vec::new();
    for p in placements {
        if !groups.iter().any(|g| g.to_bits() == p.length_s.to_bits()) {
            groups.push(p.length_s);
        }
    }
    let random = cfg.outages.windows_s.is_none();
    for g in groups {
        let ps: Vec<usize> = (0..placements.len())
            .filter(|&i| placements[i].length_s.to_bits() == g.to_bits())
            .collect();
        if random {
            random_section(&mut md, g, labels, base, &ps, jobs, results);
        } else {
            explicit_section(
                &mut md,
                labels,
                base,
                &placements[ps[0]],
                ps[0],
                jobs,
                results,
            );
        }
    }
    md
}

fn explicit_section(
    md: &mut String,
    labels: &[String],
    base: usize,
    pl: &Placement,
    p: usize,
    jobs: &[(usize, usize)],
    results: &[PassResult],
) {
    let get = |m: usize| &results[jobs.iter().position(|&x| x == (m, p)).expect("ran")];
    for (title, tab) in [
        (
            "Table 5 layout: max / mean horizontal error during each outage (m)",
            5,
        ),
        (
            "Table 6 layout: horizontal error at the end of each outage (m)",
            6,
        ),
    ] {
        let _ = writeln!(md, "## {title}\n");
        let mut head = String::from("| outage | window (s) |");
        let mut rule = String::from("|---|---|");
        for l in labels {
            let _ = write!(head, " {l} |");
            rule.push_str("---|");
        }
        let _ = writeln!(md, "{head}\n{rule}");
        for (i, w) in pl.windows.iter().enumerate() {
            let mut row = format!("| {} | {:.0}–{:.0} |", i + 1, w.0, w.1);
            for m in 0..labels.len() {
                let o = &get(m).outages[i];
                if tab == 5 {
                    let _ = write!(row, " {} / {} |", f2(o.max_m), f2(o.mean_m));
                } else {
                    let _ = write!(row, " {} |", f2(o.end_m));
                }
            }
            let _ = writeln!(md, "{row}");
        }
        let mean = |m: usize, f: fn(&super::filter::OutageError) -> f64| {
            let r = get(m);
            r.outages.iter().map(f).sum::<f64>() / r.outages.len() as f64
        };
        let mut row = String::from("| **mean** | |");
        let mut imp = format!("| improvement over {} | |", labels[base]);
        for m in 0..labels.len() {
            if tab == 5 {
                let (a, b) = (mean(m, |o| o.max_m), mean(m, |o| o.mean_m));
                let _ = write!(row, " **{} / {}** |", f2(a), f2(b));
                let _ = write!(
                    imp,
                    " {} / {} |",
                    pct(mean(base, |o| o.max_m), a),
                    pct(mean(base, |o| o.mean_m), b)
                );
            } else {
                let a = mean(m, |o| o.end_m);
                let _ = write!(row, " **{}** |", f2(a));
                let _ = write!(imp, " {} |", pct(mean(base, |o| o.end_m), a));
            }
        }
        let _ = writeln!(md, "{row}\n{imp}\n");
    }
}

fn random_section(
    md: &mut String,
    len: f64,
    labels: &[String],
    base: usize,
    ps: &[usize],
    jobs: &[(usize, usize)],
    results: &[PassResult],
) {
    let n_out: usize = ps
        .iter()
        .map(|&p| {
            results[jobs.iter().position(|&x| x == (0, p)).expect("ran")]
                .outages
                .len()
        })
        .sum();
    let _ = writeln!(
        md,
        "## Random placements of {len} s outages ({} runs, {n_out} outages)\n",
        ps.len()
    );
    let _ = writeln!(
        md,
        "Over the outages: mean [95 % interval of the mean], median [distribution-free 95 % interval]; improvement of the mean over {}; paired win rate = share of outages where the method's error is below {}'s.\n",
        labels[base], labels[base]
    );
    let _ = writeln!(
        md,
        "| method | metric | mean [95 % CI] | median [95 % CI] | improvement | win rate vs {} |\n|---|---|---|---|---|---|",
        labels[base]
    );
    let metrics: [(&str, Metric); 3] = [
        ("max", |o| o.max_m),
        ("mean", |o| o.mean_m),
        ("end", |o| o.end_m),
    ];
    for (m, l) in labels.iter().enumerate() {
        for (name, f) in metrics {
            let v = per_outage(m, ps, jobs, results, f);
            let b = per_outage(base, ps, jobs, results, f);
            let (Some(d), Some(db)) = (Distribution::of(&v), Distribution::of(&b)) else {
                continue;
            };
            let win = if m == base {
                "–".into()
            } else {
                format!("{:.0} %", 100.0 * win_rate(&v, &b))
            };
            let _ = writeln!(
                md,
                "| {l} | {name} (m) | {} [{}, {}] | {} [{}, {}] | {} | {win} |",
                f2(d.mean),
                f2(d.mean_ci_low),
                f2(d.mean_ci_high),
                f2(d.median),
                f2(d.median_ci_low),
                f2(d.median_ci_high),
                if m == base {
                    "–".into()
                } else {
                    pct(db.mean, d.mean)
                },
            );
        }
    }
    md.push('\n');
}

/// Write `outages.parquet`, `runs.parquet`, `errors.parquet` and `summary.md` into `out`.
pub fn write(ev: &Evaluation, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    ev.outages.write_parquet(&out.join("outages.parquet"))?;
    ev.runs.write_parquet(&out.join("runs.parquet"))?;
    ev.series.write_parquet(&out.join("errors.parquet"))?;
    write_string(&out.join("summary.md"), &ev.summary_md)
}
