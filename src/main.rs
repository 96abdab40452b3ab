//! `insbench` command-line interface: a thin shell over the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

use insbench::io::Table;
use insbench::results::{RunOptions, Shard};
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
    /// Training data for learned de-noisers: noisy and error-free IMU, trajectory and
    /// error draws per run, split into train/validation/test by seed (docs/dataset.md).
    Dataset(DatasetArgs),
    /// Write the noisy IMU of the first N Monte Carlo runs, stamped for external methods.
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
    Run(RunArgs),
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
    Evaluate(EvaluateArgs),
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
            // Bad input exits 2 (insbench::Error::is_bad_input); I/O and internal failures 1.
            let input = e.chain().any(|c| {
                c.downcast_ref::<insbench::Error>()
                    .is_some_and(insbench::Error::is_bad_input)
            });
            ExitCode::from(if input { 2 } else { 1 })
        }
    }
}

/// Arguments of `insbench run`.
#[derive(clap::Args)]
struct RunArgs {
    /// Scenario TOML file.
    scenario: PathBuf,
    /// Number of runs (default: the scenario's `evaluation.runs`).
    #[arg(long)]
    runs: Option<usize>,
    /// Master seed (default: the scenario's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Repeat the experiment for K master seeds (the seed, then the next K − 1), each into
    /// `OUT/seed-S/`, and pool them in OUT (default: results/<scenario name>-seeds).
    #[arg(long, value_name = "K")]
    seeds: Option<usize>,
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
}

/// Arguments of `insbench evaluate`.
#[derive(clap::Args)]
struct EvaluateArgs {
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
}

fn dispatch(cmd: Command) -> Result<()> {
    match cmd {
        Command::Evaluate(a) => evaluate(&a),
        Command::Simulate { scenario, out, csv } => simulate(&scenario, &out, csv),
        Command::Dataset(a) => dataset(&a),
        Command::Noise {
            scenario,
            runs,
            out,
        } => noise(&scenario, runs, &out),
        Command::Allan {
            input,
            column,
            rate,
            run,
            out,
        } => allan(&input, &column, rate, run, out),
        Command::Run(a) => run_command(a),
        Command::Denoise {
            method,
            config,
            input,
            output,
        } => denoise(&method, &config, &input, &output),
        Command::Report { dir } => report(&dir),
        Command::Sweep { sweep, out, jobs } => sweep_command(&sweep, &out, jobs),
        Command::Trajectory {
            scenario,
            run,
            output,
        } => trajectory(&scenario, run, &output),
        Command::Merge {
            dirs,
            out,
            no_report,
        } => merge(&dirs, &out, no_report),
    }
}

/// `insbench run`: the options of the library's run, then the report.
fn run_command(a: RunArgs) -> Result<()> {
    let shard = match a.shard {
        Some(s) => Shard::parse(&s)?,
        None => Shard::ALL,
    };
    let opts = RunOptions {
        runs: a.runs,
        seed: a.seed,
        jobs: a.jobs,
        shard,
        out: a.out,
        progress: true,
        fresh: a.fresh,
        ..Default::default()
    };
    match a.seeds {
        Some(k) => run_seeds(&a.scenario, &opts, k, a.no_report),
        None => run(&a.scenario, &opts, a.no_report),
    }
}

/// `insbench run --seeds K`: every seed's folder, the pooled summary, then the report.
fn run_seeds(scenario: &Path, opts: &RunOptions, k: usize, no_report: bool) -> Result<()> {
    let rep = doing(insbench::results::seeds::run(scenario, opts, k), || {
        format!("running {}", scenario.display())
    })?;
    eprintln!(
        "{}: {} seeds, {} runs computed, {} already present",
        rep.out.display(),
        rep.seeds.len(),
        rep.computed,
        rep.resumed
    );
    println!("{}", insbench::report::summary::write(&rep.out)?);
    if no_report { Ok(()) } else { report(&rep.out) }
}

/// `insbench denoise`: one method of a config file over a user's log.
fn denoise(method: &str, config: &Path, input: &Path, output: &Path) -> Result<()> {
    let cfg = insbench::denoise::log::DenoiseConfig::load(config)?;
    let n = insbench::denoise::log::denoise_log(&cfg, method, input, output)?;
    println!(
        "wrote {} ({n} samples de-noised with {method})",
        output.display()
    );
    Ok(())
}

/// `insbench sweep`: the grid, its table and its map.
fn sweep_command(sweep: &Path, out: &Path, jobs: Option<usize>) -> Result<()> {
    insbench::results::sweep::sweep(sweep, out, jobs)?;
    let md = insbench::report::sweep::write(out, &format!("Sweep {}", sweep.display()))?;
    println!("{md}");
    println!("wrote {}", out.join("sweep.parquet").display());
    Ok(())
}

/// `insbench merge`: the shards into one folder, then its report.
fn merge(dirs: &[PathBuf], out: &Path, no_report: bool) -> Result<()> {
    insbench::results::merge(dirs, out)?;
    println!("{}", insbench::report::summary::write(out)?);
    if no_report { Ok(()) } else { report(out) }
}

fn simulate(scenario: &Path, out: &Path, csv: bool) -> Result<()> {
    let s = Scenario::load(scenario)?;
    let t = insbench::results::reference::reference_table(&s.reference()?);
    let p = out.join("reference.parquet");
    t.write_parquet(&p)?;
    println!("wrote {} ({} epochs)", p.display(), t.n_rows());
    if csv {
        let p = out.join("reference.csv");
        t.write_csv(&p)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// `insbench dataset`'s arguments.
#[derive(clap::Args)]
struct DatasetArgs {
    /// Scenario TOML file (a random-trajectory one gives a trajectory per run).
    scenario: PathBuf,
    /// Runs per variant, over the three splits.
    #[arg(long, default_value_t = 10)]
    runs: usize,
    /// Output folder (must not exist, or be empty).
    #[arg(long)]
    out: PathBuf,
    /// Fractions of the runs in train, validation and test.
    #[arg(long, default_value = "0.8,0.1,0.1")]
    split: String,
    /// A scenario key and its values, KEY=V1,V2,… (repeat for a grid of variants).
    #[arg(long)]
    vary: Vec<String>,
    /// Rows per Parquet part at most (parts hold whole runs).
    #[arg(long, default_value_t = 1_000_000)]
    rows_per_file: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
}

fn dataset(a: &DatasetArgs) -> Result<()> {
    use insbench::results::dataset::{DatasetOptions, parse_split, parse_vary};
    let opts = DatasetOptions {
        runs: a.runs,
        splits: parse_split(&a.split)?,
        vary: a
            .vary
            .iter()
            .map(|v| parse_vary(v))
            .collect::<Result<_, _>>()?,
        rows_per_file: a.rows_per_file,
        jobs: a.jobs,
    };
    let t0 = std::time::Instant::now();
    let rep = insbench::results::dataset::dataset(&a.scenario, &a.out, &opts)?;
    let secs = t0.elapsed().as_secs_f64();
    for p in &rep.parts {
        let setting = if p.setting.is_empty() { "" } else { &p.setting };
        println!(
            "{:<10} v{} seed {:>6} {:>5} runs  {}",
            p.split, p.variant, p.seed, p.runs, setting
        );
    }
    println!(
        "wrote {} ({} IMU samples in {secs:.2} s, {:.2} M samples/s)",
        rep.out.display(),
        rep.samples,
        rep.samples as f64 / secs / 1e6
    );
    Ok(())
}

fn noise(scenario: &Path, runs: usize, out: &Path) -> Result<()> {
    let text =
        std::fs::read_to_string(scenario).map_err(|e| insbench::error::Error::read(scenario, e))?;
    let s = Scenario::parse(&text, scenario)?;
    let p = out.join("noisy.parquet");
    let rows = insbench::results::noise::write_noisy(&s, &text, runs, &p)?;
    println!("wrote {} ({runs} runs, {rows} rows)", p.display());
    Ok(())
}

/// Bad input names its file and field already; any other failure is told what was being done.
fn doing<T>(r: insbench::Result<T>, what: impl FnOnce() -> String) -> Result<T> {
    r.map_err(|e| {
        if e.is_bad_input() {
            anyhow::Error::from(e)
        } else {
            anyhow::Error::from(e).context(what())
        }
    })
}

fn run(scenario: &Path, opts: &RunOptions, no_report: bool) -> Result<()> {
    let rep = doing(insbench::results::run(scenario, opts), || {
        format!("running {}", scenario.display())
    })?;
    eprintln!(
        "{}: {} runs computed, {} already present",
        rep.out.display(),
        rep.computed,
        rep.resumed
    );
    match rep.summary {
        Some(_) => {
            println!("{}", insbench::report::summary::write(&rep.out)?);
            if !no_report {
                report(&rep.out)?;
            } else if rep.report_removed {
                eprintln!(
                    "{}/report removed: it described the earlier results; \
                     `insbench report {}` writes one for these",
                    rep.out.display(),
                    rep.out.display()
                );
            }
        }
        None => eprintln!(
            "shard {}/{} done; combine the shards with `insbench merge DIR... --out OUT`",
            opts.shard.index, opts.shard.count
        ),
    }
    Ok(())
}

fn trajectory(scenario: &Path, run: u64, output: &Path) -> Result<()> {
    let text = std::fs::read_to_string(scenario).map_err(|e| insbench::Error::read(scenario, e))?;
    let s = Scenario::parse(&text, scenario)?;
    let body = insbench::motion::random::materialize(&text, &s.flight(), run)?;
    // The written file must itself be a valid scenario.
    Scenario::parse(&body, output)?;
    insbench::io::atomic::write_string(output, &body)?;
    println!("wrote {}", output.display());
    Ok(())
}

fn report(dir: &Path) -> Result<()> {
    let sweep = dir.join("sweep.parquet");
    if sweep.exists() {
        // A sweep folder: its report is the map.
        insbench::report::sweep::map(dir, &format!("Sweep {}", dir.display()))?;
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
    use insbench::sensors::allan;
    let t = Table::read_any(input)?;
    let a = allan::analyse_table(&t, input, column, rate, run)?;
    let out = out.unwrap_or_else(|| input.parent().map(PathBuf::from).unwrap_or_default());
    let base = out.join(format!("allan_{column}"));
    insbench::report::write_allan(&a, &base)?;
    println!(
        "Allan deviation of `{column}` ({} samples at {} Hz)",
        a.n, a.fs_hz
    );
    println!("{:>10} {:>14} {:>8}", "tau_s", "adev", "rel_err");
    for p in &a.points {
        println!("{:>10.4} {:>14.6e} {:>8.3}", p.tau_s, p.adev, p.rel_error);
    }
    for l in a.summary.lines(allan::SignalKind::from_column(column)) {
        match l.tau_s {
            Some(tau) => println!(
                "{}: {:.6} {} (at tau = {tau:.3} s)",
                l.name, l.value, l.unit
            ),
            None => println!("{}: {:.6} {}", l.name, l.value, l.unit),
        }
    }
    for w in &a.warnings {
        eprintln!("warning: {w}");
    }
    println!("wrote {}.{{csv,parquet,png}}", base.display());
    Ok(())
}

/// `insbench evaluate`: a recorded drive with GNSS outages.
fn evaluate(a: &EvaluateArgs) -> Result<()> {
    use insbench::realdata;
    let (out, no_report) = (&a.out, a.no_report);
    let cfg = realdata::EvalConfig::load(&a.config)?;
    let opts = realdata::EvalOptions {
        runs: a.runs,
        seed: a.seed,
        threads: a.jobs,
    };
    let ev = realdata::evaluate(&cfg, &opts)?;
    realdata::write(&ev, out)?;
    let md = insbench::report::realdata::write_summary(&ev, out)?;
    if !no_report {
        insbench::report::realdata::write_report(&ev, out)?;
    }
    print!("{md}");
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
