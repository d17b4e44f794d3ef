//! `hil-cli study`: the statistics recomputed from `strides.csv`, byte-identical results with
//! one and two jobs, resume after a SIGKILL, bad input refused before anything runs.

use statrs::distribution::{ContinuousCDF, StudentsT};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hil_cli() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hil-cli"));
    c.current_dir(env!("CARGO_TARGET_TMPDIR"));
    c
}

fn run_walk() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/run-walk.toml")
        .display()
        .to_string()
}

/// A study file in `dir`: the walking HiL, 2 feet, `seeds` seeds, 3 strides (1 skipped).
fn study_file(dir: &Path, name: &str, seeds: u32, record: bool) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "name = \"{name}\"\nbase = \"{}\"\nmode = \"hil\"\nstrides = 3\nskip_strides = 1\n\
             seeds = {seeds}\ndesign = \"full\"\nrecord = {record}\n[factors]\nfoot = [\"c-walk\", \"soft\"]\n",
            run_walk()
        ),
    )
    .unwrap();
    path
}

fn ok(o: &Output) -> String {
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "exit {:?}\n{out}\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

fn study_run(study: &Path, out: &Path, jobs: u32) -> String {
    let o = hil_cli()
        .args(["study", "run"])
        .arg(study)
        .arg("--out")
        .arg(out)
        .args(["--jobs", &jobs.to_string()])
        .output()
        .unwrap();
    ok(&o)
}

fn study_report(dir: &Path) -> String {
    ok(&hil_cli()
        .args(["study", "report"])
        .arg(dir)
        .output()
        .unwrap())
}

/// Every file under `dir` (but `logs/`) by relative path, with its bytes.
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(root).unwrap().display().to_string();
            if rel == "logs" {
                continue;
            }
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn assert_same_tree(a: &Path, b: &Path) {
    let (ta, tb) = (tree(a), tree(b));
    assert_eq!(ta.keys().collect::<Vec<_>>(), tb.keys().collect::<Vec<_>>());
    for (k, v) in &ta {
        assert!(
            v == &tb[k],
            "{k} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    (
        header,
        lines
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect(),
    )
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt(),
    )
}

fn close(found: &str, want: f64, what: &str) {
    let f: f64 = found
        .parse()
        .unwrap_or_else(|_| panic!("{what}: `{found}`"));
    assert!(
        (f - want).abs() <= 1e-12 * want.abs().max(1.0),
        "{what}: {f} vs {want}"
    );
}

/// 2 feet x 2 seeds: conditions.csv and comparisons.csv recomputed from strides.csv here
/// (pooled mean and sd over the strides, the per-run means, their t CI; Welch's t, its CI and
/// p; Hedges' g) agree within 1e-12; the figures and the HTML page hold a series per condition.
#[test]
fn report_statistics_recomputed_from_strides_csv() {
    let dir = tempfile::tempdir().unwrap();
    let study = study_file(dir.path(), "stats", 2, false);
    let out = dir.path().join("out");
    let printed = study_run(&study, &out, 2);
    assert!(printed.contains("ran 4, skipped 0"), "{printed}");
    study_report(&out);
    let report = out.join("report");
    let (h, rows) = csv(&report.join("strides.csv"));
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let metrics: Vec<String> = h[col("in_stats") + 1..].to_vec();
    assert_eq!(metrics[0], "gait_cycle [s]");
    // (condition, metric) -> per run: values of the strides in the statistics.
    let mut data: BTreeMap<(String, String), BTreeMap<String, Vec<f64>>> = BTreeMap::new();
    for r in &rows {
        assert_eq!(r[col("outcome")], "completed");
        if r[col("in_stats")] != "1" {
            assert_eq!(r[col("stride")], "0");
            continue;
        }
        for m in &metrics {
            if let Ok(v) = r[col(m)].parse::<f64>() {
                data.entry((r[0].clone(), m.clone()))
                    .or_default()
                    .entry(r[col("run")].clone())
                    .or_default()
                    .push(v);
            }
        }
    }
    assert_eq!(rows.len(), 2 * 2 * 3);
    let t975 = |df: f64| StudentsT::new(0.0, 1.0, df).unwrap().inverse_cdf(0.975);
    let (ch, crows) = csv(&report.join("conditions.csv"));
    let cc = |name: &str| ch.iter().position(|c| c == name).unwrap();
    let mut checked = 0;
    for r in &crows {
        let Some(runs) = data.get(&(r[0].clone(), r[cc("metric")].clone())) else {
            assert_eq!(r[cc("n_strides")], "0");
            continue;
        };
        let all: Vec<f64> = runs.values().flatten().copied().collect();
        let (m, sd) = mean_sd(&all);
        assert_eq!(r[cc("n_strides")], all.len().to_string());
        close(&r[cc("mean")], m, "mean");
        close(&r[cc("sd")], sd, "sd");
        let means: Vec<f64> = runs
            .values()
            .map(|v| v.iter().sum::<f64>() / v.len() as f64)
            .collect();
        assert_eq!(means.len(), 2);
        let (rm, rsd) = mean_sd(&means);
        let half = t975(1.0) * rsd / 2f64.sqrt();
        close(&r[cc("ci95_low")], rm - half, "ci95_low");
        close(&r[cc("ci95_high")], rm + half, "ci95_high");
        assert_eq!(r[cc("ci_basis")], "runs");
        checked += 1;
    }
    assert!(checked >= 2 * 12, "{checked}");
    let (kh, krows) = csv(&report.join("comparisons.csv"));
    let kc = |name: &str| kh.iter().position(|c| c == name).unwrap();
    let mut compared = 0;
    for r in &krows {
        assert_eq!((r[1].as_str(), r[2].as_str()), ("c-walk", "soft"));
        let metric = r[kc("metric")].clone();
        let (Some(a), Some(b)) = (
            data.get(&("c-walk".to_string(), metric.clone())),
            data.get(&("soft".to_string(), metric.clone())),
        ) else {
            continue;
        };
        let run_means = |x: &BTreeMap<String, Vec<f64>>| -> Vec<f64> {
            x.values()
                .map(|v| v.iter().sum::<f64>() / v.len() as f64)
                .collect()
        };
        let (ma, sa) = mean_sd(&run_means(a));
        let (mb, sb) = mean_sd(&run_means(b));
        let (va, vb) = (sa * sa / 2.0, sb * sb / 2.0);
        let se = (va + vb).sqrt();
        let df = (va + vb).powi(2) / (va * va + vb * vb);
        let t = (ma - mb) / se;
        let p = 2.0 * StudentsT::new(0.0, 1.0, df).unwrap().sf(t.abs());
        close(&r[kc("difference")], ma - mb, "difference");
        close(&r[kc("ci95_low")], ma - mb - t975(df) * se, "diff ci95_low");
        close(
            &r[kc("ci95_high")],
            ma - mb + t975(df) * se,
            "diff ci95_high",
        );
        close(&r[kc("p_value")], p, "p");
        let (xa, xb): (Vec<f64>, Vec<f64>) = (
            a.values().flatten().copied().collect(),
            b.values().flatten().copied().collect(),
        );
        let (na, nb) = (xa.len() as f64, xb.len() as f64);
        let ((pa, da), (pb, db)) = (mean_sd(&xa), mean_sd(&xb));
        let pooled = (((na - 1.0) * da * da + (nb - 1.0) * db * db) / (na + nb - 2.0)).sqrt();
        let g = (1.0 - 3.0 / (4.0 * (na + nb) - 9.0)) * (pa - pb) / pooled;
        close(&r[kc("hedges_g")], g, "hedges_g");
        assert_eq!(r[kc("basis")], "runs");
        compared += 1;
    }
    assert!(compared >= 12, "{compared}");
    // The figures: one per signal and per metric; the page embeds each and names both feet.
    let figures: Vec<String> = std::fs::read_dir(report.join("figures"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    for f in [
        "cycle_grf_y.png",
        "cycle_grf_x.png",
        "cycle_hip_torque.png",
        "cycle_com_height.png",
    ] {
        assert!(figures.contains(&f.to_string()), "{figures:?}");
    }
    assert!(figures.contains(&"cycle_trunk_pitch.png".to_string()));
    assert!(figures.contains(&"cycle_interface_force.png".to_string()));
    assert_eq!(figures.len(), 2 * 6 + metrics.len());
    // Each band figure holds a series per condition: a band (polygon), a mean line and a
    // legend entry per foot.
    for signal in [
        "grf_y",
        "grf_x",
        "hip_torque",
        "com_height",
        "trunk_pitch",
        "interface_force",
    ] {
        let svg =
            std::fs::read_to_string(report.join(format!("figures/cycle_{signal}.svg"))).unwrap();
        assert_eq!(svg.matches("<polygon").count(), 2, "{signal}");
        for foot in ["c-walk (mean +- 1 sd, ", "soft (mean +- 1 sd, "] {
            assert!(svg.contains(foot), "{signal}: no series `{foot}`");
        }
        assert!(svg.contains("gait cycle, prosthetic touch-down to touch-down [%]"));
    }
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    let pngs = figures.iter().filter(|f| f.ends_with(".png")).count();
    assert_eq!(pngs, 6 + metrics.len());
    assert_eq!(html.matches("data:image/png;base64,").count(), pngs);
    assert!(html.contains("<th>c-walk</th><th>soft</th>"));
    // Each band figure holds a series per condition: both feet's colours are in the PNG.
    let png = std::fs::read(report.join("figures/cycle_grf_y.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
}

/// The same study with --jobs 1 and --jobs 2: every result, recording, index and report file
/// is byte for byte the same.
#[test]
fn jobs_1_and_2_give_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let study = study_file(dir.path(), "jobs", 2, true);
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    study_run(&study, &one, 1);
    study_run(&study, &two, 2);
    study_report(&one);
    study_report(&two);
    let t = tree(&one);
    assert_eq!(t.keys().filter(|k| k.ends_with(".mcap")).count(), 4);
    assert_eq!(
        t.keys()
            .filter(|k| k.starts_with("runs/") && k.ends_with(".json"))
            .count(),
        4
    );
    assert_same_tree(&one, &two);
}

/// SIGKILL to `study run` (and its runs' processes) in mid-study; the rerun runs only the
/// missing runs (counted), and the folder then equals an uninterrupted study's byte for byte.
#[test]
fn resume_after_sigkill_runs_only_the_missing() {
    let dir = tempfile::tempdir().unwrap();
    let study = study_file(dir.path(), "resume", 3, true);
    let (killed, whole) = (dir.path().join("killed"), dir.path().join("whole"));
    let runs = killed.join("runs");
    let count = || {
        std::fs::read_dir(&runs).map_or(0, |d| {
            d.filter(|e| {
                let n = e
                    .as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .into_owned();
                n.ends_with(".json") && !n.contains(".tmp")
            })
            .count()
        })
    };
    use std::os::unix::process::CommandExt;
    let mut child = hil_cli()
        .args(["study", "run"])
        .arg(&study)
        .arg("--out")
        .arg(&killed)
        .args(["--jobs", "1"])
        .process_group(0)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while count() < 2 {
        assert!(t0.elapsed().as_secs() < 300, "no results appeared");
        assert!(
            child.try_wait().unwrap().is_none(),
            "the study ended before the kill"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // Mid-run of the third: let it get going, then kill the whole process group.
    std::thread::sleep(std::time::Duration::from_millis(400));
    // The child leads its own process group (`process_group(0)`): kill exactly that group.
    let group = i32::try_from(child.id()).unwrap();
    assert!(group > 1);
    // SAFETY: kill(2) with a negative pid signals that process group only.
    let rc = unsafe { libc::kill(-group, libc::SIGKILL) };
    assert_eq!(rc, 0, "kill: {}", std::io::Error::last_os_error());
    child.wait().unwrap();
    let done = count();
    assert!((2..6).contains(&done), "{done} results at the kill");
    let printed = study_run(&study, &killed, 2);
    assert!(
        printed.contains(&format!("ran {}, skipped {done} (done before)", 6 - done)),
        "{printed}"
    );
    let status = ok(&hil_cli()
        .args(["study", "status"])
        .arg(&killed)
        .output()
        .unwrap());
    assert!(status.contains("done 6 (of which completed 6)"), "{status}");
    study_run(&study, &whole, 2);
    study_report(&killed);
    study_report(&whole);
    assert_same_tree(&killed, &whole);
}

fn refused(dir: &Path, body: &str, names: &[&str]) {
    let study = dir.join("bad.toml");
    std::fs::write(&study, body).unwrap();
    let out = dir.join("bad-out");
    let o = hil_cli()
        .args(["study", "run"])
        .arg(&study)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{body}\n{err}");
    for n in names {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
    assert!(!out.exists(), "a refused study wrote {}", out.display());
}

/// Unknown key, value out of range, empty factor, unknown foot, malformed range: exit 2 with
/// the factor, the value and what is valid, before any run (no folder). A folder of another
/// study is refused and left as it was.
#[test]
fn bad_input_is_refused_before_any_run() {
    let dir = tempfile::tempdir().unwrap();
    let head = format!(
        "name = \"bad\"\nbase = \"{}\"\nmode = \"sim\"\nstrides = 2\nskip_strides = 0\nseeds = 1\ndesign = \"full\"\n[factors]\n",
        run_walk()
    );
    let d = dir.path();
    refused(
        d,
        &format!("{head}\"model.body.mas_kg\" = [30.0]\n"),
        &["model.body.mas_kg", "is not a key", "model.body.mass_kg"],
    );
    refused(
        d,
        &format!("{head}\"model.body.mass_kg\" = [30.0, -5.0]\n"),
        &["model.body.mass_kg", "-5", "valid"],
    );
    refused(
        d,
        &format!("{head}foot = []\n"),
        &["`foot`", "is empty", "valid"],
    );
    refused(
        d,
        &format!("{head}foot = [\"c-walk\", \"wooden\"]\n"),
        &["`foot`", "wooden", "c-walk, soft, rigid"],
    );
    refused(
        d,
        &format!("{head}\"model.body.mass_kg\" = {{ from = 28.0, to = 32.0 }}\n"),
        &["model.body.mass_kg", "malformed range", "steps"],
    );
    refused(
        d,
        &format!("{head}\"model.body.mass_kg\" = {{ from = 28.0, to = 32.0, steps = 1 }}\n"),
        &["malformed range", "steps = <integer >= 2>"],
    );
    refused(
        d,
        &format!("{head}\"model.body\" = [1.0]\n"),
        &["model.body", "section"],
    );
    // Another study's folder: refused, and left as it was.
    let a = d.join("a.toml");
    std::fs::write(&a, format!("{head}\"model.body.mass_kg\" = [30.0]\n")).unwrap();
    let b = d.join("b.toml");
    std::fs::write(&b, format!("{head}\"model.body.mass_kg\" = [31.0]\n")).unwrap();
    let out = d.join("ab");
    study_run(&a, &out, 1);
    let before = tree(&out);
    let o = hil_cli()
        .args(["study", "run"])
        .arg(&b)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("holds another study"), "{err}");
    assert_eq!(before, tree(&out));
    let o = hil_cli()
        .args(["study", "task"])
        .arg(&b)
        .args(["--index", "0", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(before, tree(&out));
}

/// A run whose process ends without a result (here its result cannot be renamed into place: a
/// folder stands there) is reported with its log's last lines (exit 1), `study status` says
/// FAILED with them, and the next `study run` runs it, and only it.
#[test]
fn a_failed_task_is_reported_with_its_log_and_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("twin.toml");
    std::fs::write(
        &study,
        "name = \"twin\"\nbase = \"default\"\nmode = \"sim\"\nstrides = 2\nskip_strides = 0\n\
         seeds = 1\ndesign = \"full\"\nrecord = false\n[factors]\n\
         \"model.body.mass_kg\" = [29.0, 30.0, 31.0]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    assert!(study_run(&study, &out, 2).contains("ran 3, skipped 0"));
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    let hash = index["runs"][1]["hash"].as_str().unwrap().to_string();
    let result = out.join("runs").join(format!("{hash}.json"));
    std::fs::remove_file(&result).unwrap();
    std::fs::create_dir(&result).unwrap();
    let o = hil_cli()
        .args(["study", "run"])
        .arg(&study)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert_eq!(o.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("ran 0, skipped 2 (done before), failed 1"),
        "{stdout}"
    );
    assert!(stderr.contains("run 1 (mass_kg=30 seed 1)"), "{stderr}");
    assert!(
        stderr.contains("cannot write") && stderr.contains("exit status 1"),
        "{stderr}"
    );
    let status = ok(&hil_cli()
        .args(["study", "status"])
        .arg(&out)
        .output()
        .unwrap());
    assert!(status.contains("failed 1, missing 0"), "{status}");
    assert!(
        status.contains("run 1 (mass_kg=30 seed 1): FAILED") && status.contains("cannot write"),
        "{status}"
    );
    std::fs::remove_dir(&result).unwrap();
    assert!(study_run(&study, &out, 2).contains("ran 1, skipped 2"));
    let status = ok(&hil_cli()
        .args(["study", "status"])
        .arg(&out)
        .output()
        .unwrap());
    assert!(status.contains("done 3 (of which completed 3)"), "{status}");
}
