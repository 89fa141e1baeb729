//! `collide encounter` end to end: JSON lines in, one JSON line out per record (results,
//! a flyby, a record's validation errors), and with `--out` an SPH run written as
//! `collide run` writes it, with its result beside it.

use std::process::Command;

/// Two planetesimals touching head-on at 300 m/s, in SI, and a flyby of the same pair 2000
/// km apart passing at 2 km/s, 80° off the line of centres (pericentre far above 250 km).
const COLLISION: &str = r#"{"record_type": "collision", "units": {"length": "m", "time": "s", "mass": "kg"},
 "bodies": [{"name": "a", "m": 3.4e19, "r": 150e3, "x": [0, 0, 0], "v": [0, 0, 0], "water_mass_fraction": 0.3},
            {"name": "b", "m": 9.5e18, "r": 100e3, "x": [249e3, 0, 0], "v": [-300, 0, 0]}]}"#;
const FLYBY: &str = r#"{"record_type": "encounter", "t": 5, "units": {"length": "m", "time": "s", "mass": "kg"},
 "bodies": [{"name": "a", "m": 3.4e19, "r": 150e3, "x": [0, 0, 0], "v": [0, 0, 0]},
            {"name": "b", "m": 9.5e18, "r": 100e3, "x": [2e6, 0, 0], "v": [-347.3, 1969.6, 0]}]}"#;
const BAD: &str = r#"{"record_type": "collision", "units": {"length": "m", "time": "s", "mass": "kg"},
 "bodies": [{"name": "a", "r": 150e3, "x": [0, 0, 0], "v": [0, 0, 0]},
            {"name": "b", "m": 9.5e18, "r": 100e3, "x": [249e3, 0, 0], "v": [-300, 0, 0]}]}"#;

/// A scratch folder that is removed when the test ends, passed or failed.
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("collide-{name}-")).tempdir().unwrap()
}

fn one_line(s: &str) -> String {
    serde_json::to_string(&serde_json::from_str::<serde_json::Value>(s).unwrap()).unwrap()
}

fn collide(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_collide")).args(args).args(["--threads", "2"]).output().unwrap()
}

fn lines(out: &std::process::Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// The scaling law answers the collision, the flyby returns its bodies, the bad record gets
/// its errors with the field path — one line each, in order — and the command fails
/// because one record got no result.
#[test]
fn scaling_law_batch_prints_one_line_per_record() {
    let scratch = scratch("encounter-lines");
    let file = scratch.path().join("records.jsonl");
    std::fs::write(&file, [one_line(COLLISION), one_line(FLYBY), one_line(BAD)].join("\n")).unwrap();
    let out = collide(&["encounter", file.to_str().unwrap(), "--model", "scaling-law"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 of 3 records got no result"));
    let l = lines(&out);
    assert_eq!(l.len(), 3);
    assert_eq!(l[0]["model"], "scaling-law");
    assert_eq!(l[0]["encounter_id"], "a+b#0");
    // 300 m/s is 2.0 v_esc at the materials' radii (168 + 94 km), and Q_R = 0.36 Q'*_RD:
    // LS12's partial accretion.
    assert_eq!(l[0]["outcome"]["class"], "partial_accretion");
    assert_eq!(l[1]["model"], "none");
    assert_eq!(l[1]["encounter_id"], "a+b@5");
    assert_eq!(l[1]["geometry"]["recorded"]["contact"], false);
    assert_eq!(l[1]["bodies"].as_array().unwrap().len(), 2);
    assert_eq!(l[2]["index"], 2);
    assert_eq!(l[2]["errors"][0]["path"], "records[2].bodies[0].m");
}

/// A key the schema does not know is a warning on stderr, with its path, besides the result.
#[test]
fn unknown_keys_are_warned_on_stderr() {
    let scratch = scratch("encounter-unknown");
    let file = scratch.path().join("records.json");
    let mut record: serde_json::Value = serde_json::from_str(COLLISION).unwrap();
    record["bodies"][1]["water_fraction"] = serde_json::json!(0.2);
    std::fs::write(&file, record.to_string()).unwrap();
    let out = collide(&["encounter", file.to_str().unwrap(), "--model", "scaling-law"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("warning: records[0].bodies[1].water_fraction: unknown key, ignored"),
        "{stderr}"
    );
    assert_eq!(lines(&out).len(), 1);
}

/// With `--out`, an SPH run of ~300 particles for one collision time writes snapshots,
/// `summary.json` (done) and `result.json`, and prints the same result.
#[test]
fn sph_run_writes_its_outputs() {
    let scratch = scratch("encounter-out");
    let dir = scratch.path();
    let file = dir.join("record.json");
    std::fs::write(&file, COLLISION).unwrap();
    let out_dir = dir.join("out");
    let out = collide(&[
        "encounter",
        file.to_str().unwrap(),
        "--particles",
        "300",
        "--end-time-factor",
        "1",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let l = lines(&out);
    assert_eq!(l.len(), 1);
    assert_eq!(l[0]["model"], "sph");
    let run = out_dir.join("a+b_0");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "done");
    for f in ["snapshot_000.vtu", "snapshot_003.vtu", "scenario.toml", "checkpoint.bin"] {
        assert!(run.join(f).is_file(), "{f}");
    }
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["bodies"], l[0]["bodies"]);
    let m_out: f64 =
        result["bodies"].as_array().unwrap().iter().map(|b| b["m_SI"].as_f64().unwrap()).sum::<f64>()
            + result["debris"]["m_SI"].as_f64().unwrap();
    assert!((m_out / (3.4e19 + 9.5e18) - 1.0).abs() < 1e-14, "{m_out}");
}

#[test]
fn records_on_standard_input_are_answered_as_from_a_file() {
    use std::io::Write as _;
    let dir = scratch("stdin");
    let file = dir.path().join("records.jsonl");
    let lines = format!("{}\n{}\n", one_line(COLLISION), one_line(FLYBY));
    std::fs::write(&file, &lines).unwrap();
    let from_file = collide(&["encounter", file.to_str().unwrap(), "--model", "scaling-law"]);
    assert!(from_file.status.success(), "{}", String::from_utf8_lossy(&from_file.stderr));
    let mut child = Command::new(env!("CARGO_BIN_EXE_collide"))
        .args(["encounter", "-", "--model", "scaling-law", "--threads", "2"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(lines.as_bytes()).unwrap();
    let from_stdin = child.wait_with_output().unwrap();
    assert!(from_stdin.status.success());
    assert_eq!(from_stdin.stdout, from_file.stdout, "the same answers, line for line");
    assert_eq!(String::from_utf8_lossy(&from_stdin.stdout).lines().count(), 2);
}
