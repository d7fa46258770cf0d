//! `v2x sweep` and `v2x plot`: a small sweep is deterministic whatever
//! `--jobs`, its CSV has the expected rows and columns, and two effects the
//! experiments rely on hold on quick.toml (long loss bursts delay activation;
//! delay compensation removes the speed excess a growing queue causes).

use std::path::{Path, PathBuf};
use std::process::Command;

use v2x::sweep::{run_sweep, Grid, Table};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn quick() -> String {
    std::fs::read_to_string(root().join("scenarios/quick.toml")).unwrap()
}

fn v2x(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "v2x {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn sweep(grid: &str, seeds_from: Option<u64>) -> Table {
    let mut text = grid.to_string();
    if let Some(b) = seeds_from {
        text = format!("base_seed = {b}\n{text}");
    }
    let grid = Grid::from_toml_str(&text).unwrap();
    run_sweep(&quick(), &grid, 2, 1, false).unwrap().0
}

/// Mean of `metric` over the rows where `column == value` (absent counts as
/// `absent`).
fn mean_where(t: &Table, column: &str, value: &str, metric: &str, absent: f64) -> f64 {
    let cells = t.cells(column).unwrap();
    let values = t.numbers(metric).unwrap();
    let picked: Vec<f64> = cells
        .iter()
        .zip(values)
        .filter(|(c, _)| **c == value)
        .map(|(_, v)| v.unwrap_or(absent))
        .collect();
    assert!(!picked.is_empty(), "no rows with {column} = {value}");
    picked.iter().sum::<f64>() / picked.len() as f64
}

fn flatten_keys(prefix: &str, v: &serde_json::Value, out: &mut Vec<String>) {
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        serde_json::Value::Object(m) => m.iter().for_each(|(k, x)| flatten_keys(&key(k), x, out)),
        serde_json::Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| {
            let id = x["id"].as_u64().map_or(i.to_string(), |id| id.to_string());
            flatten_keys(&key(&id), x, out)
        }),
        _ => out.push(prefix.to_string()),
    }
}

const SMALL_GRID: &str = r#"
seeds = 2
[axes]
"link.loss" = [0.0, 0.5]
"dsh.profile" = ["none", "single-sigmoid"]
"#;

#[test]
fn small_sweep_is_deterministic_whatever_jobs_and_has_the_expected_table() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(&grid, SMALL_GRID).unwrap();
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    let run = |out: &Path, jobs: &str, plot: bool| {
        let mut args = vec![
            "sweep",
            "--scenario",
            "scenarios/quick.toml",
            "--grid",
            grid.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            jobs,
        ];
        if !plot {
            args.push("--no-plot");
        }
        v2x(&args)
    };
    let printed = run(&one, "1", false);
    assert!(printed.starts_with("8 runs in "), "{printed}");
    run(&two, "2", true);
    let a = std::fs::read(one.join("results.csv")).unwrap();
    let b = std::fs::read(two.join("results.csv")).unwrap();
    assert!(a == b, "results.csv differs between --jobs 1 and --jobs 2");

    let t = Table::from_csv(&a).unwrap();
    assert_eq!(t.rows.len(), 8);
    assert!(t.rows.iter().all(|r| r.len() == t.header.len()));
    assert_eq!(
        &t.header[..4],
        ["run", "dsh.profile", "link.loss", "seed"],
        "parameters first, in grid order"
    );
    // Grid order: axes by name (dsh.profile, then link.loss), seeds fastest.
    let key: Vec<(String, String, String)> = t
        .rows
        .iter()
        .map(|r| (r[1].clone(), r[2].clone(), r[3].clone()))
        .collect();
    let mut expected = Vec::new();
    for p in ["none", "single-sigmoid"] {
        for l in ["0", "0.5"] {
            for s in ["1", "2"] {
                expected.push((p.to_string(), l.to_string(), s.to_string()));
            }
        }
    }
    assert_eq!(key, expected);
    assert_eq!(t.cells("profile").unwrap(), t.cells("dsh.profile").unwrap());

    // Every field of the metrics.json that `v2x run` writes is a column.
    let run_out = dir.path().join("run");
    v2x(&[
        "run",
        "scenarios/quick.toml",
        "--profile",
        "single-sigmoid",
        "--out",
        run_out.to_str().unwrap(),
    ]);
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run_out.join("single-sigmoid/metrics.json")).unwrap(),
    )
    .unwrap();
    let mut keys = Vec::new();
    flatten_keys("", &json, &mut keys);
    assert!(keys.len() > 40, "{keys:?}");
    for k in &keys {
        assert!(t.index(k).is_some(), "metrics.json field {k} missing");
    }
    // ... and the run with the same inputs has the same values.
    let row = &t.rows[4];
    let flat = |k: &str| {
        let mut v = &json;
        for p in k.split('.') {
            v = v.get(p).unwrap_or(&serde_json::Value::Null);
        }
        v.as_f64()
    };
    for k in ["max_jerk_mps3", "fuel_l", "activation_distance_m"] {
        let cell: f64 = row[t.index(k).unwrap()].parse().unwrap();
        assert_eq!(Some(cell), flat(k), "{k}");
    }

    // Link statistics.
    for c in [
        "pdr.1",
        "pdr.2",
        "pdr_in_range.1",
        "pdr_in_range.2",
        "messages.senders.1.age_ms_p50",
        "messages.senders.2.age_ms_p99",
        "first_in_range_s",
        "reception_delay_s",
        "activation_delay_s",
        "activated",
    ] {
        assert!(t.index(c).is_some(), "column {c} missing");
    }
    let loss = t.cells("link.loss").unwrap();
    for id in ["1", "2"] {
        let in_range = t.numbers(&format!("pdr_in_range.{id}")).unwrap();
        let all = t.numbers(&format!("pdr.{id}")).unwrap();
        for ((l, p), q) in loss.iter().zip(&in_range).zip(&all) {
            let (p, q) = (p.unwrap(), q.unwrap());
            match *l {
                "0" => assert_eq!(p, 1.0, "no loss within range"),
                _ => assert!((0.35..0.65).contains(&p), "pdr_in_range {p} at loss 0.5"),
            }
            assert!(
                q < p,
                "the whole-run PDR counts the frames sent out of range"
            );
        }
    }
    // quick.toml: 600 m range from the BOQ at 700 m, 20 m/s from d = 0:
    // first possible reception at about 5 s; activation 500 m out, about 5 s later.
    for (f, d) in t
        .numbers("first_in_range_s")
        .unwrap()
        .iter()
        .zip(t.numbers("activation_delay_s").unwrap())
        .skip(4)
    {
        assert!((4.9..5.2).contains(&f.unwrap()), "{f:?}");
        assert!((4.5..6.0).contains(&d.unwrap()), "{d:?}");
    }
    let activated = t.cells("activated").unwrap();
    assert_eq!(activated, ["0", "0", "0", "0", "1", "1", "1", "1"]);

    // Figures and summary.
    for f in [
        "line-activation_distance_m-vs-link_loss.png",
        "line-activation_distance_m-vs-link_loss.svg",
        "line-speed_excess_at_boq_mps-vs-link_loss.png",
        "summary.csv",
        "sweep.json",
        "grid.toml",
    ] {
        let p = two.join(f);
        assert!(
            std::fs::metadata(&p).is_ok_and(|m| m.len() > 20),
            "{f} missing"
        );
    }
    let summary = Table::from_csv(&std::fs::read(two.join("summary.csv")).unwrap()).unwrap();
    assert_eq!(summary.rows.len(), 4, "one row per grid point");
    assert_eq!(
        summary.cells("activation_distance_m.n").unwrap(),
        ["0", "0", "2", "2"]
    );
    // `v2x plot` redraws from the folder alone.
    let printed = v2x(&["plot", two.to_str().unwrap(), "--metric", "fuel_l"]);
    assert!(printed.starts_with("1 figure(s)"), "{printed}");
    assert!(two.join("line-fuel_l-vs-link_loss.svg").exists());
}

#[test]
fn grid_errors_are_reported_before_any_run() {
    for bad in [
        "seeds = 0\n[axes]\n\"link.loss\" = [0.1]",
        "seeds = 1\n[axes]\n\"run.seed\" = [1, 2]",
        "seeds = 1\n[axes]\n\"link.loss\" = []",
        "seeds = 1\n[axes]\n\"link.loss\" = 0.1",
        "seeds = 1\nseed = 3",
        "seeds = 1\n[[cases.x]]\nset = { \"link.loss\" = 0.1 }",
    ] {
        assert!(Grid::from_toml_str(bad).is_err(), "accepted: {bad}");
    }
    // Grids too large to run are refused before anything is allocated: the
    // count is checked (64 two-point axes overflow) and limited unless forced.
    let mut huge = String::from("seeds = 1\n[axes]\n");
    for i in 0..64 {
        huge.push_str(&format!("\"x{i}\" = [1, 2]\n"));
    }
    let err = Grid::parse(&huge, true).unwrap_err();
    assert!(format!("{err:#}").contains("overflows"), "{err:#}");
    let many = "seeds = 4294967295\n[axes]\n\"link.loss\" = [0.1]";
    let err = Grid::from_toml_str(many).unwrap_err();
    assert!(format!("{err:#}").contains("--force"), "{err:#}");
    assert_eq!(Grid::parse(many, true).unwrap().runs(), 4_294_967_295);
    // A bad value fails on the scenario, naming the point.
    let grid = Grid::from_toml_str("seeds = 50\n[axes]\n\"link.loss\" = [0.1, 1.5]").unwrap();
    let err = run_sweep(&quick(), &grid, 2, 1, false).unwrap_err();
    assert!(format!("{err:#}").contains("link.loss=1.5"), "{err:#}");
}

/// Bursty loss (Gilbert-Elliott, mean bad burst 200 frames, about 18 s of one
/// sender's traffic) against Bernoulli loss at the same mean (0.8): with the
/// radio range equal to the activation range (500 m), activation waits for the
/// first frame that gets through, and a long burst makes it wait for tens of
/// metres or more; independent losses let a frame through within a few frames.
/// Unsecured: signed, the first frame that counts is the first *certificate*
/// frame (one in ten), which the loss process delays in both cases.
#[test]
fn long_loss_bursts_lower_the_activation_distance() {
    let grid = r#"
seeds = 8
[axes]
"dsh.profile" = ["single-sigmoid"]
"link.range_m" = [500.0]
"security.mode" = ["unsecured"]
[[cases.loss]]
label = "bernoulli"
set = { "link.loss" = 0.8 }
[[cases.loss]]
label = "bursty"
set = { "link.gilbert" = { p_good_bad = 0.02, p_bad_good = 0.005, loss_good = 0.0, loss_bad = 1.0 } }
"#;
    let t = sweep(grid, None);
    assert_eq!(t.rows.len(), 16);
    // A run that never activated met the queue with no DSH at all: count it
    // as activating at 0 m.
    let bernoulli = mean_where(&t, "loss", "bernoulli", "activation_distance_m", 0.0);
    let bursty = mean_where(&t, "loss", "bursty", "activation_distance_m", 0.0);
    assert!(bernoulli > 480.0, "bernoulli {bernoulli}");
    assert!(
        bursty < bernoulli - 50.0,
        "bursty {bursty} against bernoulli {bernoulli}"
    );
    // Same mean loss within range (roughly: 8 short runs of a slow chain).
    let p = |l: &str| mean_where(&t, "loss", l, "pdr_in_range.1", f64::NAN);
    assert!((0.15..0.25).contains(&p("bernoulli")), "{}", p("bernoulli"));
    assert!((0.03..0.45).contains(&p("bursty")), "{}", p("bursty"));
}

/// A queue growing at 5 m/s, reports 2 s old on delivery (validity raised to
/// 5 s so they stay valid): without delay compensation Single-Sigmoid aims at
/// a BOQ that has since moved towards the car and meets the real one too fast.
/// The receivers' 1609.2 window is widened to match (by default it refuses
/// SPDUs generated more than 2 s ago).
#[test]
fn delay_compensation_lowers_the_speed_excess_at_the_boq() {
    let grid = r#"
seeds = 2
[axes]
"security.max_age_ms" = [10000]
"dsh.profile" = ["single-sigmoid"]
"link.latency_ms" = [2000.0]
"queue.growth_mps" = [5.0]
"rsu.0.validity_s" = [5.0]
"uav.validity_s" = [5.0]
"dsh.delay_compensation" = [false, true]
"#;
    let t = sweep(grid, None);
    assert_eq!(t.rows.len(), 4);
    let off = mean_where(
        &t,
        "dsh.delay_compensation",
        "false",
        "speed_excess_at_boq_mps",
        f64::NAN,
    );
    let on = mean_where(
        &t,
        "dsh.delay_compensation",
        "true",
        "speed_excess_at_boq_mps",
        f64::NAN,
    );
    assert!(off > 2.0, "without compensation {off}");
    assert!(on < off - 1.5, "with {on}, without {off}");
    // The messages really were 2 s old.
    for age in t.numbers("messages.senders.1.age_ms_p50").unwrap() {
        assert!((1990.0..2100.0).contains(&age.unwrap()), "{age:?}");
    }
}

#[test]
fn confidence_interval_uses_student_t() {
    let (m, ci, n) = v2x::plot::mean_ci95(&[1.0, 2.0, 3.0]).unwrap();
    assert_eq!((m, n), (2.0, 3));
    assert!((ci.unwrap() - 4.303 / 3f64.sqrt()).abs() < 1e-9);
    assert_eq!(v2x::plot::mean_ci95(&[5.0]), Some((5.0, None, 1)));
    assert_eq!(v2x::plot::t_crit_95(19), 2.093);
    assert_eq!(v2x::plot::t_crit_95(10_000), 1.960);
}

/// `v2x plot` on a metric that is NaN in every row draws what is finite and
/// says what it skipped, instead of hanging on an unbounded axis (issue 13).
#[test]
fn plot_skips_non_finite_values() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(&grid, SMALL_GRID).unwrap();
    let out = dir.path().join("sweep");
    v2x(&[
        "sweep",
        "--scenario",
        "scenarios/quick.toml",
        "--grid",
        grid.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plot",
    ]);
    let csv = out.join("results.csv");
    let mut t = Table::from_csv(&std::fs::read(&csv).unwrap()).unwrap();
    let col = t
        .header
        .iter()
        .position(|h| h == "speed_at_boq_mps")
        .unwrap();
    for row in &mut t.rows {
        row[col] = "NaN".into();
    }
    std::fs::write(&csv, t.to_csv().unwrap()).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .args([
            "plot",
            out.to_str().unwrap(),
            "--metric",
            "speed_at_boq_mps",
        ])
        .current_dir(root())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("v2x plot hung on an all-NaN column");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{err}");
    assert!(err.contains("non-finite value(s) skipped"), "{err}");
}

fn v2x_fails(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!out.status.success(), "v2x {args:?} succeeded");
    String::from_utf8(out.stderr).unwrap()
}

const RESUME_GRID: &str = r#"
seeds = 6
[axes]
"link.loss" = [0.0, 0.5]
"dsh.profile" = ["none", "single-sigmoid"]
"#;

fn sweep_args<'a>(grid: &'a Path, out: &'a Path, jobs: &'a str) -> Vec<&'a str> {
    vec![
        "sweep",
        "--scenario",
        "scenarios/quick.toml",
        "--grid",
        grid.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        jobs,
        "--no-plot",
    ]
}

/// Every complete line of a journal after its header, as JSON.
fn journal_runs(text: &str) -> Vec<serde_json::Value> {
    text.split_inclusive('\n')
        .skip(1)
        .filter(|l| l.ends_with('\n'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A sweep killed (SIGKILL) part-way leaves its finished runs in
/// `runs.partial.jsonl`; `--resume` runs only the others and writes the bytes
/// of an uninterrupted sweep, a torn last journal line notwithstanding; a
/// journal of another grid is refused (issue 13).
#[test]
fn an_interrupted_sweep_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(&grid, RESUME_GRID).unwrap();
    let full = dir.path().join("full");
    let printed = v2x(&sweep_args(&grid, &full, "2"));
    assert!(printed.starts_with("24 runs in "), "{printed}");
    assert!(!full.join("runs.partial.jsonl").exists(), "journal left");
    let expected = std::fs::read(full.join("results.csv")).unwrap();

    // Interrupted: killed once three runs are journaled.
    let cut = dir.path().join("cut");
    let journal = cut.join("runs.partial.jsonl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .args(sweep_args(&grid, &cut, "1"))
        .current_dir(root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    loop {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the sweep finished before it could be interrupted"
        );
        assert!(std::time::Instant::now() < deadline, "no runs journaled");
        let text = std::fs::read_to_string(&journal).unwrap_or_default();
        if journal_runs(&text).len() >= 3 {
            child.kill().unwrap();
            child.wait().unwrap();
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    assert!(!cut.join("results.csv").exists());
    assert!(!cut.join("sweep.json").exists());
    // Keep the header and three runs, then a torn line.
    let text = std::fs::read_to_string(&journal).unwrap();
    let mut kept: String = text.split_inclusive('\n').take(4).collect();
    let runs = journal_runs(&kept);
    assert_eq!(runs.len(), 3);
    let third = kept.lines().nth(3).unwrap().to_string();
    kept.push_str(&third[..third.len() / 2]);
    std::fs::write(&journal, &kept).unwrap();

    // The same journal with a run's cell changed, and one for another grid.
    let tampered = dir.path().join("tampered");
    let other = dir.path().join("other");
    let first_run = runs[0]["run"].as_u64().unwrap() as usize;
    let mut lines: Vec<String> = kept.split_inclusive('\n').map(String::from).collect();
    let mut line: serde_json::Value = serde_json::from_str(&lines[1]).unwrap();
    for cell in line["cells"].as_array_mut().unwrap() {
        if cell[0] == "fuel_l" {
            cell[1] = "12345".into();
        }
    }
    lines[1] = line.to_string() + "\n";
    for (d, t) in [(&tampered, lines.concat()), (&other, kept.clone())] {
        std::fs::create_dir(d).unwrap();
        std::fs::write(d.join("runs.partial.jsonl"), t).unwrap();
    }

    let printed = v2x(&[sweep_args(&grid, &cut, "2"), vec!["--resume"]].concat());
    assert!(
        printed.starts_with("resuming: 3 of 24 runs in "),
        "{printed}"
    );
    assert!(printed.contains("\n21 runs in "), "{printed}");
    assert!(
        std::fs::read(cut.join("results.csv")).unwrap() == expected,
        "a resumed sweep's results.csv differs from an uninterrupted one"
    );
    assert_eq!(
        std::fs::read(cut.join("sweep.json")).unwrap(),
        std::fs::read(full.join("sweep.json")).unwrap()
    );
    assert!(!journal.exists(), "journal left");
    let err = v2x_fails(&[sweep_args(&grid, &cut, "2"), vec!["--resume"]].concat());
    assert!(err.contains("nothing to resume"), "{err}");

    // The journaled runs are taken from the journal, not run again.
    v2x(&[sweep_args(&grid, &tampered, "2"), vec!["--resume"]].concat());
    let t = Table::from_csv(&std::fs::read(tampered.join("results.csv")).unwrap()).unwrap();
    let fuel = t.cells("fuel_l").unwrap();
    for (run, cell) in fuel.iter().enumerate() {
        assert_eq!(*cell == "12345", run == first_run, "run {run}: {cell}");
    }

    // Another grid's journal is refused, and a new sweep does not clobber it.
    let grid2 = dir.path().join("grid2.toml");
    std::fs::write(&grid2, RESUME_GRID.replace("seeds = 6", "seeds = 5")).unwrap();
    let err = v2x_fails(&[sweep_args(&grid2, &other, "2"), vec!["--resume"]].concat());
    assert!(err.contains("different grid or scenario"), "{err}");
    let err = v2x_fails(&sweep_args(&grid2, &other, "2"));
    assert!(err.contains("--resume"), "{err}");
    assert_eq!(
        std::fs::read_to_string(other.join("runs.partial.jsonl")).unwrap(),
        kept
    );
    assert!(!other.join("results.csv").exists());
}

/// A point that fails when it runs (here: a PKI folder that does not exist,
/// which only the run itself can find out) is a row with its error, and the
/// sweep goes on with the others.
#[test]
fn a_run_that_fails_is_a_row_with_its_error() {
    let grid = r#"
seeds = 2
[axes]
"dsh.profile" = ["single-sigmoid"]
[[cases.pki]]
label = "seeded"
[[cases.pki]]
label = "missing"
set = { "security.pki" = "no-such-pki-folder" }
"#;
    let t = sweep(grid, None);
    assert_eq!(t.rows.len(), 4);
    let labels = t.cells("pki").unwrap();
    let errors = t.cells("error").unwrap();
    let speeds = t.cells("speed_at_boq_mps").unwrap();
    for ((label, error), speed) in labels.iter().zip(&errors).zip(&speeds) {
        match *label {
            "seeded" => {
                assert!(error.is_empty(), "{error}");
                assert!(speed.parse::<f64>().is_ok(), "{speed:?}");
            }
            _ => {
                assert!(error.contains("no-such-pki-folder"), "{error}");
                assert!(error.contains("root.oer"), "{error}");
                assert!(speed.is_empty(), "{speed:?}");
            }
        }
    }
}

/// Every file of a sweep folder, by name.
fn folder(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

/// RESUME_GRID, unsecured (the test is about the folders, not the runs).
const SHARD_GRID: &str = r#"
seeds = 6
[axes]
"link.loss" = [0.0, 0.5]
"dsh.profile" = ["none", "single-sigmoid"]
"security.mode" = ["unsecured"]
"#;

/// `--shard K/N` runs the runs numbered K modulo N; `v2x sweep merge` of the
/// three shards writes the unsharded sweep's folder byte for byte (figures
/// included), and refuses an incomplete set or a shard of another grid.
#[test]
fn shards_merge_to_the_unsharded_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(&grid, SHARD_GRID).unwrap();
    let whole = dir.path().join("whole");
    let mut args = sweep_args(&grid, &whole, "2");
    args.pop(); // with figures
    v2x(&args);
    let shards: Vec<PathBuf> = (0..3)
        .map(|k| dir.path().join(format!("shard-{k}")))
        .collect();
    for (k, out) in shards.iter().enumerate() {
        let spec = format!("{k}/3");
        let mut args = sweep_args(&grid, out, "1");
        args.extend(["--shard", &spec]);
        let printed = v2x(&args);
        assert!(printed.contains(&format!("shard {k}/3")), "{printed}");
        assert!(
            !out.join("results.csv").exists(),
            "a shard writes no results"
        );
        // 24 runs: 8 in each shard, those numbered k modulo 3.
        let journal = std::fs::read_to_string(out.join("runs.partial.jsonl")).unwrap();
        let runs: Vec<u64> = journal_runs(&journal)
            .iter()
            .map(|l| l["run"].as_u64().unwrap())
            .collect();
        assert_eq!(runs.len(), 8, "{runs:?}");
        assert!(runs.iter().all(|r| r % 3 == k as u64), "{runs:?}");
        // A finished shard resumed (a requeued array task) counts its own runs.
        let mut again = args.clone();
        again.push("--resume");
        let printed = v2x(&again);
        assert!(
            printed.starts_with("resuming: 8 of 8 runs in ") && printed.contains(", 0 to run"),
            "{printed}"
        );
    }
    let merged = dir.path().join("merged");
    let s: Vec<&str> = shards.iter().map(|p| p.to_str().unwrap()).collect();
    let mut args = vec!["sweep", "merge"];
    args.extend(&s);
    args.extend(["--out", merged.to_str().unwrap()]);
    v2x(&args);
    let (a, b) = (folder(&whole), folder(&merged));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    assert!(a.len() > 4, "{:?}", a.keys());
    for (name, bytes) in &a {
        assert!(
            *bytes == b[name],
            "{name} differs between the merged and the whole sweep"
        );
    }
    // Two shards of three: refused, naming what is missing.
    let err = v2x_fails(&[
        "sweep",
        "merge",
        s[0],
        s[1],
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(err.contains("missing 8 runs"), "{err}");
    // A shard of another grid.
    let other = dir.path().join("other.toml");
    std::fs::write(&other, SHARD_GRID.replace("seeds = 6", "seeds = 3")).unwrap();
    let odd = dir.path().join("odd");
    let mut args = sweep_args(&other, &odd, "1");
    args.extend(["--shard", "0/1"]);
    v2x(&args);
    let err = v2x_fails(&[
        "sweep",
        "merge",
        s[0],
        s[1],
        s[2],
        odd.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(err.contains("another sweep"), "{err}");
    assert!(v2x_fails(&[
        "sweep",
        "--scenario",
        "scenarios/quick.toml",
        "--grid",
        grid.to_str().unwrap(),
        "--shard",
        "3/3"
    ])
    .contains("0 <= K < N"));
}
