//! `collide run` end to end: outputs, summary (with fragment, aggregate, water and outcome
//! statistics), a clear error for a bad file, and a resumed run that equals the
//! uninterrupted one bit for bit.

use std::path::{Path, PathBuf};
use std::process::Command;

const SCENARIO: &str = r#"
name = "resume_check"
end_time = 4e-5
output_times = [1e-5, 4e-5]
[resolution]
spacing = 0.1
[[bodies]]
name = "target"
shape = { sphere = 0.5 }
material = "basalt"
weibull = "ba94"
[[bodies]]
name = "projectile"
shape = { sphere = 0.2 }
material = "ice"
[impact]
target = "target"
projectile = "projectile"
speed = 300.0
impact_parameter = 0.2
"#;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("collide-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn collide(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_collide")).args(args).arg("--threads").arg("2").output().unwrap()
}

fn ok(out: std::process::Output) -> serde_json::Value {
    assert!(out.status.success(), "collide failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn resumed_run_equals_the_uninterrupted_one() {
    let dir = scratch("resume");
    let file = dir.join("scenario.toml");
    std::fs::write(&file, SCENARIO).unwrap();
    let (whole, part) = (dir.join("whole"), dir.join("part"));
    // Without --json it prints where the summary is and its headline figures.
    let short = ok(collide(&["run", s(&file), "--out", s(&whole)]));
    assert_eq!(short["summary"], s(&whole.join("summary.json")));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "done");
    assert_eq!(summary["outputs"].as_array().unwrap().len(), 2);
    for key in ["status", "steps", "time", "wall_seconds"] {
        assert_eq!(short[key], summary[key], "{key}");
    }
    assert_eq!(short["outputs"], 2);
    assert_eq!(short["outcome_class"], summary["outcome"]["measured"]["damage_aware"]["class"]);
    assert!(short.to_string().len() < 1000, "the short form is short: {short}");
    for f in [
        "snapshot_000.vtu",
        "snapshot_001.vtu",
        "damage_000.png",
        "damage_001.png",
        "snapshots.pvd",
        "summary.json",
    ] {
        assert!(whole.join(f).is_file(), "{f} is written");
    }
    let stopped = ok(collide(&["run", s(&file), "--out", s(&part), "--end-time", "1e-5", "--json"]));
    assert_eq!(stopped["outputs"].as_array().unwrap().len(), 1);
    let resumed = ok(collide(&["run", "--resume", s(&part), "--json"]));
    assert_eq!(resumed["status"], "done");
    assert_eq!(resumed["steps"], summary["steps"]);
    // Fragments, aggregates, water and outcome of the final state; the resumed run carries
    // the peak energies over, so its statistics equal the uninterrupted run's exactly.
    for key in ["fragments", "aggregates", "water", "outcome"] {
        assert!(summary[key].is_object(), "summary.json has \"{key}\"");
        assert_eq!(resumed[key], summary[key], "{key} after resume");
    }
    for variant in ["plain", "damage_aware"] {
        let bins = &summary["water"][variant]["bins"];
        let sum: f64 =
            ["retained", "bound_below_cut", "unbound"].iter().map(|k| bins[k].as_f64().unwrap()).sum();
        // The issue's bound for the water bookkeeping: 1e-14 relative.
        assert!((sum / bins["initial"].as_f64().unwrap() - 1.0).abs() < 1e-14, "{variant}: {bins}");
        assert!(summary["outputs"][0]["statistics"][variant]["fragments"].as_u64().unwrap() >= 1);
        let measured = &summary["outcome"]["measured"][variant];
        assert!(measured["class"].is_string() && measured["largest_fraction"].as_f64().unwrap() > 0.0);
    }
    assert!(summary["outcome"]["prediction"]["q_r"].as_f64().unwrap() > 0.0);
    let bytes = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert!(bytes(&whole, "snapshot_001.vtu") == bytes(&part, "snapshot_001.vtu"), "final snapshots differ");
    assert!(bytes(&whole, "checkpoint.bin") == bytes(&part, "checkpoint.bin"), "final states differ");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_scenario_names_the_field() {
    let dir = scratch("bad");
    let file = dir.join("bad.toml");
    std::fs::write(&file, SCENARIO.replace("speed = 300.0", "speed = -3.0")).unwrap();
    let out = collide(&["run", s(&file), "--out", s(&dir.join("out"))]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("impact.speed") && err.contains("positive"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
