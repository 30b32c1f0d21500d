//! `gyrofuse run` end to end: outputs against the reference and their schemas, identical
//! bytes for any thread count, resume and --force, failures that spare the other inputs,
//! MCAP results, weights at the input rate, and the real ADIS16405 recordings.

#![allow(clippy::needless_range_loop)]

mod common;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use arrow_array::cast::AsArray;
use arrow_array::types::Float64Type;
use arrow_array::{Array, RecordBatch};
use common::*;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gyrofuse")).args(args).output().expect("binary runs")
}

/// No hidden entry in an output folder but the claims (`.name.lock`).
fn no_leftovers(out: &Path) -> bool {
    std::fs::read_dir(out).unwrap().all(|e| {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        !name.starts_with('.') || name.ends_with(".lock")
    })
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gyrofuse-run-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The reference recording with its exact calibration beside it.
fn reference_input(dir: &Path) -> PathBuf {
    let src = shared_dir().join("reference/paper_like_seed1.parquet");
    let dst = dir.join("paper_like_seed1.parquet");
    std::fs::copy(&src, &dst).unwrap();
    let truth = read_json("paper_like_seed1.truth.json");
    let mut text = String::new();
    for g in truth["gyros"].as_array().unwrap() {
        text += &format!(
            "[gyros.gyro{}]\nnull_v = {}\nscale_factor_v_per_dps = {}\n\n",
            g["gyro"], g["null_v"], g["scale_factor_v_per_dps"]
        );
    }
    std::fs::write(dir.join("paper_like_seed1.calibration.toml"), text).unwrap();
    dst
}

fn read_parquet(path: &Path) -> (Vec<RecordBatch>, std::collections::HashMap<String, String>) {
    let (b, m, _) = read_parquet_schema(path);
    (b, m)
}

fn column(batches: &[RecordBatch], name: &str) -> Vec<f64> {
    batches
        .iter()
        .flat_map(|b| {
            let c = b.column_by_name(name).unwrap().as_primitive::<Float64Type>();
            (0..c.len()).map(move |i| if c.is_null(i) { f64::NAN } else { c.value(i) }).collect::<Vec<_>>()
        })
        .collect()
}

fn check_report_schema(report: &serde_json::Value) {
    let schema: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/report.schema.json")).unwrap(),
    )
    .unwrap();
    let mut schemas = boon::Schemas::new();
    let mut compiler = boon::Compiler::new();
    compiler.add_resource("report.schema.json", schema).unwrap();
    let idx = compiler.compile("report.schema.json", &mut schemas).unwrap();
    if let Err(e) = schemas.validate(report, idx) {
        panic!("report.json does not follow schemas/report.schema.json: {e}");
    }
}

#[test]
fn run_on_the_reference_matches_it_and_follows_the_schemas() {
    let d = tmpdir("ref");
    let input = reference_input(&d);
    let out = d.join("out");
    // the reference's fusion keeps the faulty gyro 4: compare with the paper's method alone
    let pipeline = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/paper-method-only.toml");
    let o = run(&[
        "run",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--pipeline",
        pipeline.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let dir = out.join("paper_like_seed1");
    let gyros = ["gyro1", "gyro2", "gyro3", "gyro4", "gyro5", "gyro6"];
    check_schema(&dir.join("fused.parquet"), "fused.json", &gyros);
    check_schema(&dir.join("weights.parquet"), "weights.json", &gyros);
    check_schema(&dir.join("windows.parquet"), "windows.json", &gyros);
    check_schema(&dir.join("faults.parquet"), "faults.json", &gyros);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    check_report_schema(&report);
    let refj = reference();
    assert_eq!(report["samples"], 3600);
    assert_eq!(report["windows"], 108);
    // ARCH-LM on the whole demeaned series
    for (a, r) in report["arch_lm"].as_array().unwrap().iter().zip(refj["arch_lm"]["full_series"].as_array().unwrap()) {
        assert!(rel(a["statistic"].as_f64().unwrap(), r["lm_stat"].as_f64().unwrap()) < 1e-9);
        assert!(rel(a["p_value"].as_f64().unwrap(), r["lm_pvalue"].as_f64().unwrap()) < 1e-9);
    }
    // first window: GARCH, DCC from our own pipeline, Engle-Sheppard on our own z
    let fw = &report["first_window"];
    for (g, r) in fw["garch"].as_array().unwrap().iter().zip(refj["garch_first_window"]["gyros"].as_array().unwrap()) {
        let p = f64s(&r["exact_mle"]["params"]);
        assert!((g["mu"].as_f64().unwrap() - p[0]).abs() < 1e-5);
        assert!(rel(g["omega"].as_f64().unwrap(), p[1]) < 5e-3);
        assert!((g["alpha"].as_f64().unwrap() - p[2]).abs() < 1e-3);
        assert!(g["loglik"].as_f64().unwrap() >= r["exact_mle"]["loglik"].as_f64().unwrap() - 1e-5);
        let se = f64s(&r["exact_mle"]["std_err_robust"]);
        assert!(rel(g["se"]["beta"].as_f64().unwrap(), se[3]) < 0.02);
    }
    let dcc = &refj["dcc_first_window"]["primary"];
    assert!((fw["dcc"]["a"].as_f64().unwrap() - dcc["a"].as_f64().unwrap()).abs() < 1e-3);
    assert!((fw["dcc"]["b"].as_f64().unwrap() - dcc["b"].as_f64().unwrap()).abs() < 1e-2);
    assert!(fw["dcc"]["se_a"].as_f64().unwrap() > 0.0 && fw["dcc"]["se_b"].as_f64().unwrap() > 0.0);
    let es = &refj["engle_sheppard_first_window"]["1"];
    assert!(rel(fw["engle_sheppard"]["statistic"].as_f64().unwrap(), es["statistic"].as_f64().unwrap()) < 1e-3);
    // accuracy of the gyros and the average over the fused rows equals Table 3 exactly
    let t3 = &refj["table3"];
    let acc = &report["accuracy"];
    for r in t3["gyros"].as_array().unwrap().iter().chain(std::iter::once(&t3["simple_average"])) {
        let name = r["series"].as_str().unwrap().replace("simple_average", "average");
        for (ours, theirs) in [
            ("mean", "mean_dps"),
            ("std", "std_dps"),
            ("arw_deg_sqrt_h", "arw_deg_per_sqrt_h"),
            ("bias_instability_deg_h", "bias_instability_deg_per_h"),
        ] {
            let (a, b) = (acc[&name][ours].as_f64().unwrap(), r[theirs].as_f64().unwrap());
            assert!(rel(a, b) < 1e-9, "{name} {ours}: {a} vs {b}");
        }
    }
    // the fused series: as in the library test, equal to the reference outside the windows
    // where we found better GARCH optima (about 10 % of the rows here)
    let (fb, _) = read_parquet(&dir.join("fused.parquet"));
    let fused = column(&fb, "rate");
    let f = File::open(shared_dir().join("reference/paper_like_seed1.reference_series.parquet")).unwrap();
    let rb: Vec<RecordBatch> =
        ParquetRecordBatchReaderBuilder::try_new(f).unwrap().build().unwrap().map(|b| b.unwrap()).collect();
    let rf = column(&rb, "dcc_fused_dps");
    let mut d_all: Vec<f64> = (360..3600).map(|t| (fused[t] - rf[t]).abs()).collect();
    d_all.sort_by(f64::total_cmp);
    assert!(d_all[d_all.len() / 2] < 1e-6, "median fused difference {}", d_all[d_all.len() / 2]);
    // the first 360 rows are the simple average
    let avg = column(&rb, "simple_average_dps");
    assert!((0..360).all(|t| (fused[t] - avg[t]).abs() < 1e-12));
    check_method_comparison(&report, &dir);
    std::fs::remove_dir_all(&d).ok();
}

/// Table 3 for every method, the verdict from its numbers, and the page and summary made
/// from the same report.
fn check_method_comparison(report: &serde_json::Value, dir: &Path) {
    let methods: Vec<&str> =
        report["methods"].as_array().unwrap().iter().map(|m| m["method"].as_str().unwrap()).collect();
    assert_eq!(methods, ["average", "kalman_rw", "kalman_markov", "static_olc", "ccc", "dcc"]);
    assert_eq!(report["method"], "dcc");
    let acc = &report["accuracy"];
    let fig = |m: &str, k: &str| acc[m][k].as_f64().unwrap();
    for m in &methods {
        assert!(fig(m, "std") > 0.0 && fig(m, "bias_instability_deg_h") > 0.0, "{m}");
    }
    // the reference shows DCC beating the simple average on mean error and bias instability
    assert!(fig("dcc", "mean").abs() < fig("average", "mean").abs());
    assert!(fig("dcc", "bias_instability_deg_h") < fig("average", "bias_instability_deg_h"));
    // the verdict is the ranking of the numbers
    for v in report["verdict"]["figures"].as_array().unwrap() {
        let key = match v["figure"].as_str().unwrap() {
            "mean" => "mean",
            "std" => "std",
            "arw" => "arw_deg_sqrt_h",
            _ => "bias_instability_deg_h",
        };
        let best = methods.iter().min_by(|a, b| fig(a, key).abs().total_cmp(&fig(b, key).abs())).unwrap();
        assert_eq!(v["best"].as_str().unwrap(), *best, "{v}");
    }
    let sentences = report["verdict"]["sentences"].to_string();
    assert!(sentences.contains("dcc against the simple average: mean error better"), "{sentences}");
    // Fig. 9 has a curve for every gyro and method; the readings are Table 3's
    let allan = report["allan"].as_array().unwrap();
    assert_eq!(allan.len(), 12);
    for a in allan {
        let name = a["series"].as_str().unwrap();
        assert_eq!(a["bias_instability_deg_h"], acc[name]["bias_instability_deg_h"]);
        assert!(a["tau_s"].as_array().unwrap().len() >= 10);
    }
    // the page: every figure, drawn
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    for id in ["fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9"] {
        let at = html.find(&format!("<figure id=\"{id}\">")).unwrap_or_else(|| panic!("no {id}"));
        assert!(html[at..].starts_with(&format!("<figure id=\"{id}\"><svg")), "{id} has no SVG");
    }
    // `gyrofuse report DIR` prints the summary; --render rebuilds the same page from the JSON
    std::fs::remove_file(dir.join("report.html")).unwrap();
    let o = run(&["report", dir.to_str().unwrap(), "--render"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("Table 3") && text.contains("dcc *") && text.contains("Verdict"), "{text}");
    assert_eq!(std::fs::read_to_string(dir.join("report.html")).unwrap(), html);
    let o = run(&["report", dir.parent().unwrap().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("report.json"), "{}", stderr(&o));
}

#[test]
fn every_method_can_be_the_output() {
    let d = tmpdir("methods");
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/array6_1h.parquet");
    for m in ["average", "kalman_rw", "kalman_markov", "static_olc", "ccc", "dcc"] {
        let out = d.join(m);
        let o = run(&["run", sample.to_str().unwrap(), "--out", out.to_str().unwrap(), "--method", m, "--quiet"]);
        assert!(o.status.success(), "{m}: {}", stderr(&o));
        let dir = out.join("array6_1h");
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
        check_report_schema(&report);
        assert_eq!(report["method"], m);
        let primary: Vec<&str> = report["methods"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["primary"] == true)
            .map(|e| e["method"].as_str().unwrap())
            .collect();
        assert_eq!(primary, [m]);
        // the output is that method's series: its rows say so, and its Table 3 row is the file's
        let (fb, _) = read_parquet(&dir.join("fused.parquet"));
        let modes: std::collections::BTreeSet<String> = fb
            .iter()
            .flat_map(|b| {
                let c = b.column_by_name("mode").unwrap().as_string::<i32>().clone();
                (0..c.len()).map(move |i| c.value(i).to_string()).collect::<Vec<_>>()
            })
            .collect();
        assert!(modes.contains(m), "{m}: {modes:?}");
        // the sample's gyro 4 turns noisy at 1000 s: the array then runs on five
        assert!(modes.contains("degraded_5_of_6"), "{m}: {modes:?}");
        assert!(
            modes.iter().all(|x| x == m || x == "warmup" || x == "fallback" || x == "degraded_5_of_6"),
            "{m}: {modes:?}"
        );
        let rate = column(&fb, "rate");
        let compared = report["compared"]["samples"].as_u64().unwrap() as usize;
        let y = &rate[rate.len() - compared..];
        let mean = y.iter().sum::<f64>() / y.len() as f64;
        assert!(rel(mean, report["accuracy"][m]["mean"].as_f64().unwrap()) < 1e-12, "{m}");
    }
    let o = run(&["run", sample.to_str().unwrap(), "--out", d.to_str().unwrap(), "--method", "median"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("kalman_rw"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn allan_prints_the_noise_figures_and_writes_svg_and_kalibr_yaml() {
    let d = tmpdir("allan");
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/array6_1h.parquet");
    let sample = sample.to_str().unwrap();
    let o = run(&["allan", sample]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("deg/√h") && text.contains("deg/s/√Hz") && text.contains("gyro6"), "{text}");
    let o = run(&["allan", sample, "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let g1 = &j["gyros"][0]["allan"];
    assert_eq!(g1["series"], "gyro1");
    // the same readings as Table 3 would give on the same samples: ARW = 60 N
    let arw = g1["arw_deg_sqrt_h"].as_f64().unwrap();
    assert!(rel(g1["noise_density_dps_sqrt_hz"].as_f64().unwrap() * 60.0, arw) < 1e-12);
    let (svg, yaml) = (d.join("allan.svg"), d.join("imu.yaml"));
    let o = run(&["allan", sample, "--kalibr", yaml.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "several gyros need --gyro");
    let o =
        run(&["allan", sample, "--svg", svg.to_str().unwrap(), "--kalibr", yaml.to_str().unwrap(), "--gyro", "gyro1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    let y = std::fs::read_to_string(&yaml).unwrap();
    let value = |key: &str| -> f64 {
        let line = y.lines().find(|l| l.starts_with(key)).unwrap_or_else(|| panic!("no {key} in {y}"));
        line.split(':').nth(1).unwrap().split('#').next().unwrap().trim().parse().unwrap()
    };
    // Kalibr's units: rad/s/sqrt(Hz)
    let want = arw / 60.0 * std::f64::consts::PI / 180.0;
    assert!(rel(value("gyroscope_noise_density"), want) < 1e-5, "{y}");
    assert!(value("gyroscope_random_walk") > 0.0);
    assert!((value("update_rate") - 1.0).abs() < 1e-9, "{y}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn outputs_are_byte_identical_for_one_and_two_threads_and_reruns_resume() {
    let d = tmpdir("threads");
    let input = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/array6_1h.parquet");
    let (o1, o2) = (d.join("t1"), d.join("t2"));
    for (out, threads) in [(&o1, "1"), (&o2, "2")] {
        let o = run(&[
            "run",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            threads,
            "--format",
            "both",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    for f in ["fused.parquet", "weights.parquet", "windows.parquet", "faults.parquet", "report.json", "array6_1h.mcap"]
    {
        let a = std::fs::read(o1.join("array6_1h").join(f)).unwrap();
        let b = std::fs::read(o2.join("array6_1h").join(f)).unwrap();
        assert!(a == b, "{f} differs between 1 and 2 threads");
    }
    // a rerun skips the up-to-date input and leaves the files alone
    let fused = o1.join("array6_1h/fused.parquet");
    let before = std::fs::metadata(&fused).unwrap().modified().unwrap();
    let o = run(&["run", input.to_str().unwrap(), "--out", o1.to_str().unwrap(), "--format", "both"]);
    assert!(o.status.success());
    assert!(stderr(&o).contains("up to date"), "{}", stderr(&o));
    assert_eq!(std::fs::metadata(&fused).unwrap().modified().unwrap(), before);
    // another configuration is not up to date; --force recomputes
    let o = run(&["run", input.to_str().unwrap(), "--out", o1.to_str().unwrap(), "--format", "parquet"]);
    assert!(o.status.success() && !stderr(&o).contains("up to date"), "{}", stderr(&o));
    let o = run(&["run", input.to_str().unwrap(), "--out", o1.to_str().unwrap(), "--force"]);
    assert!(o.status.success() && !stderr(&o).contains("up to date"));
    // no temporary folders remain (only the claims, `.name.lock`)
    assert!(no_leftovers(&o1));
    // the MCAP results carry the three topics, the report and the run metadata
    let mcap_path = o2.join("array6_1h/array6_1h.mcap");
    let msgs = gyrofuse::io::mcap::raw_messages(&mcap_path).unwrap();
    let count = |t: &str| msgs.iter().filter(|m| m.topic == t).count();
    assert_eq!(count("/gyrofuse/fused"), 3600);
    assert_eq!(count("/gyrofuse/weights"), 3600);
    let first: serde_json::Value =
        serde_json::from_slice(&msgs.iter().find(|m| m.topic == "/gyrofuse/weights").unwrap().data).unwrap();
    assert!((first.as_object().unwrap().values().map(|v| v.as_f64().unwrap()).sum::<f64>() - 1.0).abs() < 1e-12);
    let bytes = std::fs::read(&mcap_path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.attachment_indexes.iter().any(|a| a.name == "report.json"));
    assert!(summary.metadata_indexes.iter().any(|m| m.name == "gyrofuse.run"));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_failing_input_does_not_stop_the_others() {
    let d = tmpdir("fail");
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/array6_1h.parquet");
    let volts_without_cal = d.join("nocal.parquet");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/raw/array6_200hz_1min.parquet"),
        &volts_without_cal,
    )
    .unwrap();
    let garbage = d.join("garbage.mcap");
    std::fs::write(&garbage, b"not an mcap at all").unwrap();
    let out = d.join("out");
    let o = run(&[
        "run",
        good.to_str().unwrap(),
        volts_without_cal.to_str().unwrap(),
        garbage.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("FAILED") && e.contains("nocal.parquet") && e.contains("--calibration"), "{e}");
    assert!(e.contains("garbage.mcap") && e.contains("2 of 3 inputs failed"), "{e}");
    assert!(out.join("array6_1h/manifest.json").exists());
    assert!(!out.join("nocal").exists() && !out.join("garbage").exists());
    assert!(no_leftovers(&out));
    // configuration errors: exit code 2
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[rolling]\nwindoww = 100\n").unwrap();
    let o = run(&["run", good.to_str().unwrap(), "--pipeline", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("windoww"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn weights_apply_at_the_input_rate_when_asked() {
    let d = tmpdir("inrate");
    let rec = d.join("rec.parquet");
    let o = run(&[
        "simulate",
        "-o",
        rec.to_str().unwrap(),
        "--gyros",
        "4",
        "--rate",
        "20",
        "--duration",
        "300",
        "--seed",
        "5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let pipe = d.join("p.toml");
    std::fs::write(&pipe, "[rolling]\nwindow = 60\nstep = 10\n[fusion]\ninput_rate_output = true\n").unwrap();
    let out = d.join("out");
    let o = run(&["run", rec.to_str().unwrap(), "--pipeline", pipe.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let dir = out.join("rec");
    check_schema(&dir.join("fused_input_rate.parquet"), "fused_input_rate.json", &[]);
    let (b, _) = read_parquet(&dir.join("fused_input_rate.parquet"));
    let rate = column(&b, "rate");
    assert_eq!(rate.len(), 6000);
    // the block average of the input-rate fusion is the model-rate fusion
    let (fb, _) = read_parquet(&dir.join("fused.parquet"));
    let fused = column(&fb, "rate");
    for k in [70usize, 150, 299] {
        let m: f64 = rate[k * 20..(k + 1) * 20].iter().sum::<f64>() / 20.0;
        assert!((m - fused[k]).abs() < 1e-12, "block {k}: {m} vs {}", fused[k]);
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn real_adis16405_recordings_fuse_to_better_than_half_the_gyro_arw() {
    let d = tmpdir("real");
    let out = d.join("out");
    let files: Vec<String> = ["x", "y", "z"]
        .iter()
        .map(|a| shared_dir().join(format!("realdata/adis16405_gyro_{a}.parquet")).display().to_string())
        .collect();
    let mut args = vec!["run", "--out", out.to_str().unwrap(), "--quiet"];
    args.extend(files.iter().map(|s| s.as_str()));
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    for a in ["x", "y", "z"] {
        let r: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("adis16405_gyro_{a}/report.json"))).unwrap(),
        )
        .unwrap();
        let acc = &r["accuracy"];
        let gyros: Vec<f64> = (1..=6).map(|i| acc[format!("gyro{i}")]["arw_deg_sqrt_h"].as_f64().unwrap()).collect();
        let mean = gyros.iter().sum::<f64>() / 6.0;
        let fused = acc["dcc"]["arw_deg_sqrt_h"].as_f64().unwrap();
        eprintln!("axis {a}: mean gyro ARW {mean:.4}, fused {fused:.4} deg/sqrt(h): {:.2}x", mean / fused);
        assert!(mean / fused >= 2.0, "axis {a}: only {:.2}x", mean / fused);
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn every_shipped_pipeline_parses_and_the_ros2_one_runs_on_its_sample() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for f in std::fs::read_dir(root.join("pipelines")).unwrap() {
        let f = f.unwrap().path();
        gyrofuse::pipeline::Pipeline::load(&f).unwrap_or_else(|e| panic!("{e}"));
    }
    let d = tmpdir("ros2");
    let o = run(&[
        "run",
        root.join("testdata/ros2/imu6_10hz_10min.mcap").to_str().unwrap(),
        "--pipeline",
        root.join("pipelines/ros2-imu.toml").to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("imu6_10hz_10min/report.json")).unwrap()).unwrap();
    assert_eq!(r["samples"], 600);
    assert_eq!(r["windows"], 48);
    assert_eq!(r["window_summary"]["fitted"], 48);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_new_calibration_is_not_up_to_date_and_a_stuck_gyro_gets_no_weight() {
    let d = tmpdir("stuck");
    let rec = d.join("rec.parquet");
    // gyro 3 sticks at t = 1200 s of 1 h
    let o = run(&[
        "simulate",
        "-o",
        rec.to_str().unwrap(),
        "--gyros",
        "5",
        "--rate",
        "1",
        "--duration",
        "3600",
        "--seed",
        "12",
        "--fault",
        "3:stuck@1200",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = d.join("out");
    let o = run(&["run", rec.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (wb, _) = read_parquet(&out.join("rec/weights.parquet"));
    let w3 = column(&wb, "gyro3");
    // from the first window lying wholly in the stuck period, gyro 3 is left out
    assert!(w3[1200 + 360 + 30..].iter().all(|w| *w == 0.0), "the stuck gyro kept some weight");
    assert!(w3[400..1100].iter().any(|w| *w > 0.05));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("rec/report.json")).unwrap()).unwrap();
    assert!(
        r["faults"].as_array().unwrap().iter().any(|f| f["gyro"] == "gyro3" && f["kind"] == "stuck"),
        "{}",
        r["faults"]
    );
    // a changed calibration beside the input makes the outputs stale
    let cal = d.join("rec.calibration.toml");
    let mut c: gyrofuse::calibrate::CalibrationFile = toml::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    c.gyros.get_mut("gyro1").unwrap().null_v += 1e-4;
    std::fs::write(&cal, c.to_toml()).unwrap();
    let o = run(&["run", rec.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success() && !stderr(&o).contains("up to date"), "{}", stderr(&o));
    let o = run(&["run", rec.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(stderr(&o).contains("up to date"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_table_in_memory_fuses_to_the_rows_the_file_job_writes() {
    use gyrofuse::io::arrow::read_table;
    use gyrofuse::pipeline::Pipeline;
    use gyrofuse::run::{fuse_table, run_job, JobOptions, MemoryRecording, OutputFormat};

    let dir = tmpdir("memory");
    let testdata = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata");
    let input = testdata.join("raw/array6_200hz_1min.parquet");
    let mut p = Pipeline::parse(
        "[resample]\nmodel_rate_hz = 10.0\n[rolling]\nwindow = 120\nstep = 10\n[fusion]\ninput_rate_output = true\n",
        Path::new("test.toml"),
    )
    .unwrap();
    p.input.calibration = Some(testdata.join("raw/array6_200hz_1min.calibration.toml"));
    let opts = JobOptions { pipeline: &p, out_dir: &dir, format: OutputFormat::Parquet, force: true, cancel: None };
    run_job(&input, "file", &opts, &|_| {}, &|| {}).unwrap();

    // a table of the recording, in batches unlike the file's
    let (schema, batches) = read_table(&input, &p.read_options()).unwrap();
    let odd: Vec<RecordBatch> = batches
        .iter()
        .flat_map(|b| (0..b.num_rows()).step_by(5_003).map(move |a| b.slice(a, 5_003.min(b.num_rows() - a))))
        .collect();
    assert!(odd.len() > batches.len());
    let table = MemoryRecording { name: "minute".into(), schema, batches: odd };
    let r = fuse_table(&table, &p, None, None).unwrap();
    let t = &r.tables;
    let pairs = [
        ("fused", &t.fused),
        ("weights", &t.weights),
        ("windows", &t.windows),
        ("faults", &t.faults),
        ("fused_input_rate", t.input_rate.as_ref().expect("asked for")),
    ];
    for (name, kept) in pairs {
        let (written, meta, schema) = read_parquet_schema(&dir.join(format!("file/{name}.parquet")));
        assert_eq!(kept.schema.fields(), schema.fields(), "{name}");
        assert_eq!(kept.schema.metadata().get("pipeline"), meta.get("pipeline"), "{name}");
        let flat = |batches: &[RecordBatch]| -> Vec<String> {
            batches
                .iter()
                .flat_map(|b| (0..b.num_rows()).map(move |i| format!("{:?}", b.slice(i, 1).columns())))
                .collect()
        };
        assert_eq!(flat(&kept.batches), flat(&written), "{name}");
    }
    let file_report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("file/report.json")).unwrap()).unwrap();
    let mut mine: serde_json::Value = serde_json::from_str(&r.report_json).unwrap();
    assert_eq!(mine["input"]["format"], "arrow");
    mine["input"] = file_report["input"].clone();
    assert_eq!(mine, file_report);
    std::fs::remove_dir_all(&dir).unwrap();
}
