//! `collide eos` run as a user runs it: the built binary, its JSON on stdout, its errors on
//! stderr.

use std::process::{Command, Output};

fn collide_eos(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_collide"))
        .arg("eos")
        .args(args)
        .output()
        .expect("the collide binary runs")
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "collide eos failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn stderr_of_failure(out: &Output) -> String {
    assert!(!out.status.success(), "collide eos should have failed");
    assert!(out.stdout.is_empty(), "no JSON on failure");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn basalt_in_the_partial_vaporisation_band_matches_the_reference_table() {
    // crates/sph/tests/data/tillotson_reference.csv, basalt at ρ = 2160, E = 8.09e6:
    // P = 2.90876282e10 (formula_raw), cs = 7005.36 (formula_raw_numeric_cs). Tolerances as
    // in tillotson_reference.rs: the table's printed precision (9 and 6 digits), with margin.
    let out = collide_eos(&["--material", "basalt", "--density", "2160", "--energy", "8.09e6"]);
    let v = json_of(&out);
    assert_eq!(v["material"], "basalt");
    assert_eq!(v["region"], "partial_vaporisation");
    let p = v["pressure"].as_f64().expect("pressure is a number");
    let c = v["sound_speed"].as_f64().expect("sound_speed is a number");
    assert!((p - 2.90876282e10).abs() <= 2e-8 * 2.90876282e10, "P = {p}");
    assert!((c - 7005.36).abs() <= 1e-5 * 7005.36, "c = {c}");
}

#[test]
fn every_builtin_answers_with_its_region() {
    for (material, region) in [("ice", "vaporised"), ("lucite", "compressed")] {
        let density = if material == "ice" { "91.7" } else { "1300" };
        let v = json_of(&collide_eos(&["--material", material, "--density", density, "--energy", "1.52e7"]));
        assert_eq!(v["material"], material);
        assert_eq!(v["region"], region);
    }
}

#[test]
fn a_material_file_without_regions_gives_a_null_region() {
    let path = std::env::temp_dir().join(format!("collide-cli-eos-{}.toml", std::process::id()));
    std::fs::write(
        &path,
        "name = \"air\"\n[eos]\nmodel = \"ideal_gas\"\ngamma = 1.4\n[rheology]\nmodel = \"fluid\"\n",
    )
    .unwrap();
    let out = collide_eos(&["--material", path.to_str().unwrap(), "--density", "1", "--energy", "2.5"]);
    std::fs::remove_file(&path).unwrap();
    let v = json_of(&out);
    assert_eq!(v["material"], "air");
    assert!(v["region"].is_null());
    // P = (γ − 1) ρ u = 1 exactly in float64 up to one rounding.
    assert!((v["pressure"].as_f64().unwrap() - 1.0).abs() <= 1e-15);
}

#[test]
fn a_bad_density_is_refused_naming_the_flag() {
    for density in ["-2700", "0", "nan", "inf"] {
        let err =
            stderr_of_failure(&collide_eos(&["--material", "basalt", "--density", density, "--energy", "0"]));
        assert!(err.contains("--density"), "{density}: {err}");
    }
    // Not a number at all: clap refuses it, also naming the flag.
    let err =
        stderr_of_failure(&collide_eos(&["--material", "basalt", "--density", "dense", "--energy", "0"]));
    assert!(err.contains("--density"), "{err}");
}

#[test]
fn a_bad_energy_or_material_is_refused_naming_the_flag() {
    let err =
        stderr_of_failure(&collide_eos(&["--material", "basalt", "--density", "2700", "--energy", "-1"]));
    assert!(err.contains("--energy"), "{err}");
    let err =
        stderr_of_failure(&collide_eos(&["--material", "granite", "--density", "2700", "--energy", "0"]));
    assert!(err.contains("--material") && err.contains("granite"), "{err}");
    assert!(err.contains("basalt, ice, lucite"), "{err}");
}
