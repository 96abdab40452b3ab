//! `insbench` command-line interface: a thin shell over the library.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use insbench::engine::{RunOptions, Shard};
use insbench::io::Table;
use insbench::scenario::Scenario;

/// Simulation and benchmark suite for de-noising inertial sensors.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build the reference trajectory and error-free IMU of a scenario.
    Simulate {
        /// Scenario TOML file.
        scenario: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Also write reference.csv.
        #[arg(long)]
        csv: bool,
    },
    /// Write the noisy IMU of the first N Monte Carlo runs for inspection.
    Noise {
        /// Scenario TOML file.
        scenario: PathBuf,
        /// Number of runs.
        #[arg(long, default_value_t = 1)]
        runs: usize,
        /// Output folder (writes noisy.parquet).
        #[arg(long)]
        out: PathBuf,
    },
    /// Overlapping Allan deviation of one column of a Parquet or CSV file.
    Allan {
        /// Input file (.parquet or .csv), e.g. noisy.parquet from `insbench noise`.
        input: PathBuf,
        /// Column to analyse (e.g. gyro_x_radps).
        #[arg(long)]
        column: String,
        /// Sample rate in Hz (default: from the `t_s` column).
        #[arg(long)]
        rate: Option<f64>,
        /// Only the rows of this run when the file has a `run` column.
        #[arg(long, default_value_t = 0)]
        run: i64,
        /// Output folder for the table and the plot (default: beside the input).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run the Monte Carlo evaluation of a scenario (resumes an interrupted run).
    Run {
        /// Scenario TOML file.
        scenario: PathBuf,
        /// Number of runs (default: the scenario's `evaluation.runs`).
        #[arg(long)]
        runs: Option<usize>,
        /// Master seed (default: the scenario's `seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Compute only shard K of N (runs K, K+N, …); combine with `insbench merge`.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Output folder (default: results/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Do not write the report at the end.
        #[arg(long)]
        no_report: bool,
        /// Discard earlier results in the output folder instead of resuming them.
        #[arg(long)]
        fresh: bool,
    },
    /// De-noise your own IMU log (CSV or Parquet) with a method from a config file.
    Denoise {
        /// Label (or kind) of the `[[method]]` in the config file to use.
        #[arg(long)]
        method: String,
        /// Config TOML: `[input]` (time column, units, column names) and `[[method]]` entries.
        #[arg(long)]
        config: PathBuf,
        /// Input log (.csv or .parquet).
        input: PathBuf,
        /// Output file (.csv or .parquet), same columns and units as the input.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Write the figures, report.html and report.md of a results folder into DIR/report/
    /// (of a sweep folder: its map, DIR/map.png and map.svg).
    Report {
        /// Results folder written by `insbench run` or `insbench merge`.
        dir: PathBuf,
    },
    /// Run a parameter sweep (grid over method and scenario settings) into one Parquet table.
    Sweep {
        /// Sweep TOML file (see scenarios/sweep-paper.toml).
        sweep: PathBuf,
        /// Output folder (writes sweep.parquet, sweep.md and one folder per combination).
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Write the trajectory a `[motion.random]` scenario draws for one run as an ordinary scenario.
    Trajectory {
        /// Scenario TOML file with a `[motion.random]` table.
        scenario: PathBuf,
        /// Which run's trajectory (the draws are seeded per run).
        #[arg(long, default_value_t = 0)]
        run: u64,
        /// Output scenario file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Evaluate every method on a recorded drive with GNSS outages (see data/drive_0708/).
    Evaluate {
        /// Evaluation TOML: logs, mounting, filter model, `[outages]`, `[[method]]`.
        config: PathBuf,
        /// Output folder (outages.parquet, runs.parquet, errors.parquet, summary.md, report/).
        #[arg(long)]
        out: PathBuf,
        /// Runs of random placements (default: the config's `outages.runs`).
        #[arg(long)]
        runs: Option<usize>,
        /// Placement seed (default: the config's `outages.seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Do not write the report.
        #[arg(long)]
        no_report: bool,
    },
    /// Merge the results folders of the shards of one experiment.
    Merge {
        /// Shard results folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder for the merged results.
        #[arg(long)]
        out: PathBuf,
        /// Do not write the report.
        #[arg(long)]
        no_report: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            // Bad input (scenario, parameters, data files, signals) exits 2; I/O and other failures 1.
            let input = e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<insbench::Error>(),
                    Some(
                        insbench::Error::Config { .. }
                            | insbench::Error::InvalidParameter { .. }
                            | insbench::Error::Data { .. }
                            | insbench::Error::Input(_)
                    )
                )
            });
            ExitCode::from(if input { 2 } else { 1 })
        }
    }
}

fn dispatch(cmd: Command) -> Result<()> {
    match cmd {
        Command::Evaluate {
            config,
            out,
            runs,
            seed,
            jobs,
            no_report,
        } => evaluate(&config, &out, runs, seed, jobs, no_report)?,
        Command::Simulate { scenario, out, csv } => {
            let s = Scenario::load(&scenario)?;
            let r = insbench::motion::reference(&s)?;
            let t = insbench::io::reference::reference_table(&r);
            let p = out.join("reference.parquet");
            t.write_parquet(&p)?;
            println!("wrote {} ({} epochs)", p.display(), t.n_rows());
            if csv {
                let p = out.join("reference.csv");
                t.write_csv(&p)?;
                println!("wrote {}", p.display());
            }
        }
        Command::Noise {
            scenario,
            runs,
            out,
        } => {
            let s = Scenario::load(&scenario)?;
            let r = insbench::motion::reference(&s)?;
            let model = s.imu.resolve(&s.context())?;
            let mut all = Table::new();
            for run in 0..runs as u64 {
                let noisy = insbench::sensors::corrupt(&model, &r.imu, s.seed, run);
                let mut t = Table::new();
                t.push(
                    "run",
                    insbench::io::Column::I64(vec![run as i64; noisy.len()]),
                );
                let imu = insbench::io::reference::imu_table(&noisy);
                t.names.extend(imu.names);
                t.columns.extend(imu.columns);
                all.append(&t)?;
            }
            let p = out.join("noisy.parquet");
            all.write_parquet(&p)?;
            println!("wrote {} ({runs} runs, {} rows)", p.display(), all.n_rows());
        }
        Command::Allan {
            input,
            column,
            rate,
            run,
            out,
        } => allan(&input, &column, rate, run, out)?,
        Command::Run {
            scenario,
            runs,
            seed,
            jobs,
            shard,
            out,
            no_report,
            fresh,
        } => {
            let shard = match shard {
                Some(s) => Shard::parse(&s)?,
                None => Shard::ALL,
            };
            let opts = RunOptions {
                runs,
                seed,
                jobs,
                shard,
                out,
                progress: true,
                fresh,
            };
            let rep = insbench::engine::run(&scenario, &opts)
                .with_context(|| format!("running {}", scenario.display()))?;
            eprintln!(
                "{}: {} runs computed, {} already present",
                rep.out.display(),
                rep.computed,
                rep.resumed
            );
            match rep.summary_md {
                Some(md) => {
                    println!("{md}");
                    if !no_report {
                        report(&rep.out)?;
                    }
                }
                None => eprintln!(
                    "shard {}/{} done; combine the shards with `insbench merge DIR... --out OUT`",
                    shard.index, shard.count
                ),
            }
        }
        Command::Denoise {
            method,
            config,
            input,
            output,
        } => {
            let cfg = insbench::io::imu_log::DenoiseConfig::load(&config)?;
            let n = insbench::io::imu_log::denoise_log(&cfg, &method, &input, &output)?;
            println!(
                "wrote {} ({n} samples de-noised with {method})",
                output.display()
            );
        }
        Command::Report { dir } => report(&dir)?,
        Command::Sweep { sweep, out, jobs } => {
            let rep = insbench::engine::sweep::sweep(&sweep, &out, jobs)?;
            println!("{}", rep.markdown);
            println!("wrote {}", out.join("sweep.parquet").display());
        }
        Command::Trajectory {
            scenario,
            run,
            output,
        } => {
            let text = std::fs::read_to_string(&scenario)
                .map_err(|e| insbench::Error::io(&scenario, e))?;
            let s = Scenario::parse(&text, &scenario)?;
            let body = insbench::motion::random::materialize(&text, &s, run)?;
            // The written file must itself be a valid scenario.
            Scenario::parse(&body, &output)?;
            insbench::io::atomic::write_string(&output, &body)?;
            println!("wrote {}", output.display());
        }
        Command::Merge {
            dirs,
            out,
            no_report,
        } => {
            let md = insbench::engine::merge(&dirs, &out)?;
            println!("{md}");
            if !no_report {
                report(&out)?;
            }
        }
    }
    Ok(())
}

fn report(dir: &std::path::Path) -> Result<()> {
    let sweep = dir.join("sweep.parquet");
    if sweep.exists() {
        // A sweep folder: its report is the map.
        let t = Table::read_parquet(&sweep)?;
        let title = format!("Sweep {}", dir.display());
        insbench::report::map::Map::from_sweep(&t, &title).render(&dir.join("map"))?;
        eprintln!("map: {}", dir.join("map.png").display());
        return Ok(());
    }
    let p = insbench::report::write_report(dir)?;
    eprintln!("report: {}", p.join("report.html").display());
    Ok(())
}

fn allan(
    input: &std::path::Path,
    column: &str,
    rate: Option<f64>,
    run: i64,
    out: Option<PathBuf>,
) -> Result<()> {
    use insbench::io::Column;
    use insbench::sensors::allan;
    let t = Table::read_any(input)?;
    let rows: Vec<usize> = match t.column("run") {
        Some(Column::I64(r)) => (0..r.len()).filter(|&i| r[i] == run).collect(),
        Some(Column::F64(r)) => (0..r.len()).filter(|&i| r[i] == Some(run as f64)).collect(),
        _ => (0..t.n_rows()).collect(),
    };
    if rows.is_empty() {
        anyhow::bail!("{}: no rows for run {run}", input.display());
    }
    let all = t.f64_column(column, input)?;
    let x: Vec<f64> = rows.iter().map(|&i| all[i]).collect();
    let fs = match rate {
        Some(r) => r,
        None => {
            let ts = t.f64_column("t_s", input).context("no --rate given")?;
            let (a, b) = (ts[rows[0]], ts[*rows.last().expect("non-empty")]);
            (rows.len() - 1) as f64 / (b - a)
        }
    };
    let points = allan::allan_deviation(&x, fs)
        .with_context(|| format!("{}: column `{column}`", input.display()))?;
    let kind = allan::SignalKind::from_column(column);
    let summary = allan::summarize(&points);
    let out = out.unwrap_or_else(|| input.parent().map(PathBuf::from).unwrap_or_default());
    let mut table = Table::new();
    table.push_f64("tau_s", points.iter().map(|p| p.tau_s).collect());
    table.push_f64("adev", points.iter().map(|p| p.adev).collect());
    table.push_f64("rel_error", points.iter().map(|p| p.rel_error).collect());
    let base = out.join(format!("allan_{column}"));
    table.write_csv(&base.with_extension("csv"))?;
    table.write_parquet(&base.with_extension("parquet"))?;
    insbench::report::allan_plot(&points, column, column, &base.with_extension("png"))?;
    println!(
        "Allan deviation of `{column}` ({} samples at {fs} Hz)",
        x.len()
    );
    println!("{:>10} {:>14} {:>8}", "tau_s", "adev", "rel_err");
    for p in &points {
        println!("{:>10.4} {:>14.6e} {:>8.3}", p.tau_s, p.adev, p.rel_error);
    }
    for l in summary.lines(kind) {
        match l.tau_s {
            Some(tau) => println!(
                "{}: {:.6} {} (at tau = {tau:.3} s)",
                l.name, l.value, l.unit
            ),
            None => println!("{}: {:.6} {}", l.name, l.value, l.unit),
        }
    }
    println!("wrote {}.{{csv,parquet,png}}", base.display());
    Ok(())
}

fn evaluate(
    config: &std::path::Path,
    out: &std::path::Path,
    runs: Option<usize>,
    seed: Option<u64>,
    jobs: Option<usize>,
    no_report: bool,
) -> Result<()> {
    use insbench::realdata;
    let cfg = realdata::EvalConfig::load(config)?;
    let opts = realdata::EvalOptions {
        runs,
        seed,
        threads: jobs,
    };
    let ev = realdata::evaluate(&cfg, &opts)?;
    realdata::write(&ev, out)?;
    if !no_report {
        insbench::report::realdata::write_report(&ev, out)?;
    }
    print!("{}", ev.summary_md);
    let t = ev.timing;
    println!(
        "wrote {} ({} outage rows); time: load {:.2} s, de-noise {:.2} s, filter {:.2} s",
        out.display(),
        ev.outages.n_rows(),
        t.load_s,
        t.denoise_s,
        t.filter_s
    );
    Ok(())
}
