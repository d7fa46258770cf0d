//! `v2x sweep --scenario FILE --grid GRID.toml [--out DIR] [--jobs N]`: many
//! emulated runs over a grid of scenario parameters, in process on virtual
//! time, in parallel, to one CSV row per run (and figures, [`crate::plot`]).
//!
//! `grid` parses the grid file, `one_run` turns one run into metric
//! cells, this module runs them all and writes the folder [`crate::results`]
//! describes.
//!
//! # The grid file
//!
//! ```toml
//! seeds = 20                 # repetitions of every grid point
//! # base_seed = 1            # default: the scenario's run.seed
//! [axes]                     # quoted dotted paths (as `--set` takes them) to lists
//! "dsh.profile" = ["none", "step", "step-sigmoid", "single-sigmoid"]
//! "link.loss" = [0.0, 0.5]
//! [[cases.loss]]             # a case axis: each case sets several fields at once
//! label = "bursty-0.5"       # required: the `loss` column
//! mean_loss = 0.5            # any other key is a column of its own (for plots)
//! set = { "link.gilbert.p_good_bad" = 0.05, "link.gilbert.p_bad_good" = 0.05 }
//! [plot]                     # optional, see `crate::results::PlotSpec`
//! ```
//!
//! The runs are the cartesian product of the axes (value axes in the order of
//! their names, then case axes in the order of their names; the last varies
//! fastest) times the seeds (fastest of all). Repetition `r` runs with
//! `run.seed = base_seed + r`. Each run's `--set` list is built from its grid
//! point and applied to the scenario text, read once, with
//! [`Scenario::from_toml_str`]; the profile is the resulting `dsh.profile`.
//!
//! # Determinism
//!
//! A run depends only on its scenario and seed (the emulation is
//! deterministic per seed), results are collected by run number and written in
//! grid order, and the column set is the union over the runs in grid order, so
//! `results.csv` is byte-identical whatever `--jobs` and thread scheduling.
//!
//! # Interruption
//!
//! `v2x sweep` appends each run's cells to `runs.partial.jsonl` in the output
//! folder as the run finishes (module `journal`), builds `results.csv` and
//! `sweep.json` from the journal in run order at the end, writes them under
//! temporary names and renames them into place, then removes the journal. A
//! sweep killed part-way leaves the journal; `--resume` checks it belongs to
//! the same scenario and grid texts, runs only the runs it lacks and writes
//! the same bytes as an uninterrupted sweep. Without `--resume`, a folder
//! holding a journal is refused rather than overwritten.
//!
//! # Shards
//!
//! `--shard K/N` runs only the runs whose number is K modulo N (a run's
//! parameters and seed depend on its number alone, never on N) and leaves
//! them in the folder's journal; `v2x sweep merge SHARD_DIR... --out DIR`
//! checks that the shards are of the same scenario and grid, that together
//! they hold every run once (a run in two shards must have the same cells),
//! and writes the folder an unsharded sweep writes, byte for byte. A shard
//! resumes like a sweep (`--shard K/N --resume`). With no cluster engine:
//! `for k in 0 1 2 3; do v2x sweep --shard $k/4 --out s$k ...; done`, then
//! `v2x sweep merge s0 s1 s2 s3 --out DIR`.
//!
//! # `results.csv`
//!
//! `run` (grid index), one column per varied parameter (a value axis: its
//! path; a case axis: its name holding the case label, its other keys, then
//! the paths its cases set, empty where a case leaves one unset), `seed`, then
//! every field of `metrics.json` flattened with dots (`max_decel_mps2`,
//! `messages.senders.2.age_ms_p99`, `senders.1.stats.queue_warnings_sent`,
//! `link.dropped.out_of_range`; arrays of objects with an `id` are keyed by
//! it), then the link statistics of [`LINK_STATS_DOC`]. Empty cells are
//! absent values (no activation, no such sender, no such drop reason).

mod grid;
mod journal;
mod one_run;

use crate::results::{self, PlotSpec};
use crate::scenario::Scenario;
use anyhow::Context;
use journal::{Cells, Journal, JOURNAL};
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};
use v2x_emulators::write_atomic;

pub use crate::results::{Axis, AxisKind, Manifest, Point, Table};
pub use grid::Grid;
pub use one_run::LINK_STATS_DOC;

/// Arguments of `v2x sweep`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// `v2x sweep merge`: shards into one sweep.
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// Scenario file (TOML).
    #[arg(long, required = true)]
    pub scenario: Option<PathBuf>,
    /// Grid file (TOML): `seeds`, `[axes]`, optional `[[cases.NAME]]` and `[plot]`.
    #[arg(long, required = true)]
    pub grid: Option<PathBuf>,
    /// Output folder. Default: `out/sweep-<grid file stem>/`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Runs in parallel. Default: the available cores.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Threads within each run when runs go one at a time (`--jobs 1`; a
    /// frame's receivers decided in parallel, results the same for any
    /// number). With more jobs each run is one thread and the jobs share
    /// the cores. Default: the available cores.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_plot: bool,
    /// Run a grid of more than a million runs.
    #[arg(long)]
    pub force: bool,
    /// Continue the interrupted sweep in the output folder: run only the runs
    /// its journal (`runs.partial.jsonl`) lacks. Needs the same scenario and
    /// grid files; the results are the bytes an uninterrupted sweep writes.
    #[arg(long)]
    pub resume: bool,
    /// Run only shard K of N (the runs numbered K modulo N, K from 0) and
    /// leave them in the folder's journal for `v2x sweep merge`.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
}

/// What `v2x sweep` can do besides sweeping.
#[derive(Debug, clap::Subcommand)]
pub enum SweepCommand {
    /// Merge the shards of a sweep (`--shard K/N`) into the folder the
    /// unsharded sweep writes, byte for byte.
    Merge(MergeArgs),
}

/// `--shard K/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, from 0.
    pub index: usize,
    /// How many.
    pub count: usize,
}

impl Shard {
    /// Whether run `run` is in this shard.
    pub fn holds(&self, run: usize) -> bool {
        run % self.count == self.index
    }
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("{s:?}: expected K/N, e.g. 0/4"))?;
    let k: usize = k
        .trim()
        .parse()
        .map_err(|_| format!("{s:?}: K is not a number"))?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| format!("{s:?}: N is not a number"))?;
    if n == 0 || k >= n {
        return Err(format!("{s:?}: need 0 <= K < N"));
    }
    Ok(Shard { index: k, count: n })
}

/// Arguments of `v2x sweep merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shards' output folders (`v2x sweep --shard K/N --out DIR`).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Where to write the merged sweep.
    #[arg(long)]
    pub out: PathBuf,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_plot: bool,
}

/// Runs the whole grid on `scenario_text` with `jobs` runs at a time (one
/// at a time: on `threads` threads); `progress` draws a progress bar on
/// stderr (hidden when stderr is not a terminal).
pub fn run_sweep(
    scenario_text: &str,
    grid: &Grid,
    jobs: usize,
    threads: usize,
    progress: bool,
) -> anyhow::Result<(Table, Manifest)> {
    let (base, base_seed) = check_grid(scenario_text, grid)?;
    let mut done = BTreeMap::new();
    run_missing(
        scenario_text,
        grid,
        base_seed,
        (jobs, threads),
        progress,
        &mut done,
        |_| true,
        |_, _| Ok(()),
    )?;
    Ok(assemble(grid, &base, base_seed, &done))
}

/// The base scenario and the first seed; fails fast on a bad grid point,
/// before any run.
fn check_grid(scenario_text: &str, grid: &Grid) -> anyhow::Result<(Scenario, u64)> {
    let base = Scenario::from_toml_str(scenario_text, &[]).context("the scenario")?;
    let base_seed = grid.base_seed.unwrap_or(base.run.seed);
    for p in 0..grid.points() {
        let (sets, _, _) = grid.run_sets(base_seed, p * grid.seeds as usize);
        Scenario::from_toml_str(scenario_text, &sets)
            .with_context(|| format!("grid point with --set {}", sets.join(" ")))?;
    }
    Ok((base, base_seed))
}

/// Runs every run of the grid that `keep` selects (a shard's, or all) and
/// `done` lacks, `jobs` at a time (one at a time on `threads` threads),
/// handing each one's cells to `record` as
/// it finishes (from the worker threads, in completion order), then adds
/// them to `done`. Returns how many ran.
#[allow(clippy::too_many_arguments)] // private; every caller names each one
fn run_missing(
    scenario_text: &str,
    grid: &Grid,
    base_seed: u64,
    (jobs, threads): (usize, usize),
    progress: bool,
    done: &mut BTreeMap<usize, Cells>,
    keep: impl Fn(usize) -> bool,
    record: impl Fn(usize, &Cells) -> anyhow::Result<()> + Sync,
) -> anyhow::Result<usize> {
    let total = grid.runs();
    let missing: Vec<usize> = (0..total)
        .filter(|r| keep(*r) && !done.contains_key(r))
        .collect();
    let bar = if progress {
        indicatif::ProgressBar::new(total as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} {wide_bar} {pos}/{len} runs, {per_sec}, ETA {eta}",
        )
        .expect("valid template"),
    );
    bar.set_position(done.len() as u64);
    bar.reset_eta();
    let sequential = jobs <= 1;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(if sequential { threads.max(1) } else { jobs })
        .build()
        .context("thread pool")?;
    // A run that fails (or panics) is recorded as a row with its error in an
    // `error` column, and the sweep goes on.
    let one = |&run: &usize| {
        let (sets, _, _) = grid.run_sets(base_seed, run);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            one_run::run_one(scenario_text, &sets)
        }));
        let cells = match r {
            Ok(Ok(cells)) => cells,
            Ok(Err(e)) => vec![("error".to_string(), format!("{e:#}"))],
            Err(panic) => vec![(
                "error".to_string(),
                format!(
                    "panicked: {}",
                    panic
                        .downcast_ref::<String>()
                        .map(String::as_str)
                        .or_else(|| panic.downcast_ref::<&str>().copied())
                        .unwrap_or("(no message)")
                ),
            )],
        };
        record(run, &cells)?;
        bar.inc(1);
        Ok((run, cells))
    };
    let results: Vec<(usize, Cells)> = pool.install(|| {
        if sequential {
            missing.iter().map(one).collect::<anyhow::Result<_>>()
        } else {
            missing.par_iter().map(one).collect::<anyhow::Result<_>>()
        }
    })?;
    bar.finish_and_clear();
    let ran = results.len();
    done.extend(results);
    Ok(ran)
}

/// The table and manifest of a finished sweep from every run's cells: rows in
/// run order, the metric columns the union over the runs in run order.
fn assemble(
    grid: &Grid,
    base: &Scenario,
    base_seed: u64,
    done: &BTreeMap<usize, Cells>,
) -> (Table, Manifest) {
    let total = grid.runs();
    debug_assert!(done.len() == total && done.keys().copied().eq(0..total));
    let mut header: Vec<String> = vec!["run".into()];
    header.extend(grid.parameter_columns());
    header.push("seed".into());
    let fixed = header.len();
    let mut known: HashSet<String> = header.iter().cloned().collect();
    for row in done.values() {
        for (k, _) in row {
            if known.insert(k.clone()) {
                header.push(k.clone());
            }
        }
    }
    let rows = done
        .iter()
        .map(|(&run, metrics)| {
            let (_, cells, seed) = grid.run_sets(base_seed, run);
            let mut row = vec![run.to_string()];
            row.extend(cells.into_iter().map(Option::unwrap_or_default));
            row.push(seed.to_string());
            let m: HashMap<&str, &str> = metrics
                .iter()
                .map(|(k, v)| (k.as_str(), v.as_str()))
                .collect();
            row.extend(
                header[fixed..]
                    .iter()
                    .map(|k| m.get(k.as_str()).copied().unwrap_or_default().to_string()),
            );
            row
        })
        .collect();
    let manifest = Manifest {
        scenario: base.name.clone(),
        seeds: grid.seeds,
        base_seed,
        runs: total,
        axes: grid.axes.clone(),
        plot: grid.plot.clone(),
        link_stats: LINK_STATS_DOC.to_string(),
    };
    (Table { header, rows }, manifest)
}

/// `v2x sweep`.
pub fn execute(mut args: SweepArgs) -> anyhow::Result<()> {
    if let Some(SweepCommand::Merge(m)) = args.command.take() {
        return merge(m);
    }
    let (Some(scenario_path), Some(grid_path)) = (args.scenario.clone(), args.grid.clone()) else {
        anyhow::bail!("v2x sweep needs --scenario and --grid");
    };
    let scenario_text = std::fs::read_to_string(&scenario_path)
        .with_context(|| format!("cannot read scenario {}", scenario_path.display()))?;
    let grid_text = std::fs::read_to_string(&grid_path)
        .with_context(|| format!("cannot read grid {}", grid_path.display()))?;
    let grid = Grid::parse(&grid_text, args.force)
        .with_context(|| format!("in {}", grid_path.display()))?;
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = grid_path
            .file_stem()
            .map_or_else(|| "grid".into(), |s| s.to_string_lossy().into_owned());
        Path::new("out").join(format!("sweep-{stem}"))
    });
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let jobs = crate::run::check_threads("--jobs", args.jobs.unwrap_or(cores))?;
    let threads = crate::run::check_threads("--threads", args.threads.unwrap_or(cores))?;
    let (base, base_seed) = check_grid(&scenario_text, &grid)
        .with_context(|| format!("sweeping {}", scenario_path.display()))?;
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let total = grid.runs();
    let fp = journal::fingerprint(&scenario_text, &grid_text);
    let (journal, mut done) = if args.resume {
        let (j, done) = Journal::resume(&out, &fp, total)?;
        // A shard counts only its own runs.
        let mine = |run: &usize| args.shard.is_none_or(|s| s.holds(*run));
        let owned = (0..total).filter(mine).count();
        let finished = done.keys().filter(|r| mine(r)).count();
        println!(
            "resuming: {finished} of {owned} runs in {}, {} to run",
            out.join(JOURNAL).display(),
            owned - finished
        );
        (j, done)
    } else {
        (Journal::create(&out, &fp, total)?, BTreeMap::new())
    };
    write_atomic(&out.join("grid.toml"), grid_text.as_bytes())?;
    write_atomic(&out.join("scenario.toml"), scenario_text.as_bytes())?;
    let start = std::time::Instant::now();
    let ran = run_missing(
        &scenario_text,
        &grid,
        base_seed,
        (jobs, threads),
        true,
        &mut done,
        |run| args.shard.is_none_or(|s| s.holds(run)),
        |run, cells| journal.append(run, cells),
    )
    .with_context(|| format!("sweeping {}", scenario_path.display()))?;
    let elapsed = start.elapsed().as_secs_f64();
    if let Some(s) = args.shard {
        println!(
            "shard {}/{}: {ran} runs in {elapsed:.2} s, {} of the grid's {total} in {}; \
             merge the shards with `v2x sweep merge DIR... --out DIR`",
            s.index,
            s.count,
            done.len(),
            out.join(JOURNAL).display()
        );
        return Ok(());
    }
    finish(&out, &grid, &base, base_seed, &done, !args.no_plot)?;
    journal.remove()?;
    println!(
        "{ran} runs in {elapsed:.2} s ({:.1} runs/s, {jobs} jobs); results in {}",
        ran as f64 / elapsed.max(1e-9),
        out.join(results::RESULTS_CSV).display()
    );
    Ok(())
}

/// Writes the results of a whole sweep (and its figures) to `out`.
fn finish(
    out: &Path,
    grid: &Grid,
    base: &Scenario,
    base_seed: u64,
    done: &BTreeMap<usize, Cells>,
    plot: bool,
) -> anyhow::Result<()> {
    let (table, manifest) = assemble(grid, base, base_seed, done);
    results::write_dir(out, &table, &manifest)?;
    if plot {
        let figures = crate::plot::plot_dir(out, &PlotSpec::default())?;
        println!("{} figures in {}", figures, out.display());
    }
    Ok(())
}

/// `v2x sweep merge`: the shards' journals into the folder an unsharded
/// sweep writes (module docs, "Shards").
pub fn merge(args: MergeArgs) -> anyhow::Result<()> {
    let read = |dir: &Path, name: &str| {
        let path = dir.join(name);
        std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))
    };
    let first = &args.shards[0];
    let scenario_text = read(first, "scenario.toml")?;
    let grid_text = read(first, "grid.toml")?;
    let grid = Grid::parse(&grid_text, true).with_context(|| format!("in {}", first.display()))?;
    let base = Scenario::from_toml_str(&scenario_text, &[]).context("the scenario")?;
    let base_seed = grid.base_seed.unwrap_or(base.run.seed);
    let fp = journal::fingerprint(&scenario_text, &grid_text);
    let total = grid.runs();
    let mut done: BTreeMap<usize, Cells> = BTreeMap::new();
    for dir in &args.shards {
        if read(dir, "scenario.toml")? != scenario_text || read(dir, "grid.toml")? != grid_text {
            anyhow::bail!(
                "{} is a shard of another sweep than {} (scenario or grid differ)",
                dir.display(),
                first.display()
            );
        }
        for (run, cells) in Journal::read(dir, &fp, total)? {
            match done.get(&run) {
                Some(prev) if *prev != cells => anyhow::bail!(
                    "run {run} differs between the shards ({} and another)",
                    dir.display()
                ),
                Some(_) => {}
                None => {
                    done.insert(run, cells);
                }
            }
        }
    }
    let missing: Vec<usize> = (0..total).filter(|r| !done.contains_key(r)).collect();
    if let Some(first_missing) = missing.first() {
        anyhow::bail!(
            "the shards hold {} of the grid's {total} runs; missing {} runs, the first run {first_missing}",
            done.len(),
            missing.len()
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    write_atomic(&args.out.join("grid.toml"), grid_text.as_bytes())?;
    write_atomic(&args.out.join("scenario.toml"), scenario_text.as_bytes())?;
    finish(&args.out, &grid, &base, base_seed, &done, !args.no_plot)?;
    println!(
        "merged {} shards: {total} runs; results in {}",
        args.shards.len(),
        args.out.join(results::RESULTS_CSV).display()
    );
    Ok(())
}
