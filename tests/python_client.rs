//! The Python client (`clients/python`, from the checkout's source) and the two examples
//! against the built binary: pytest's suite (client, REBOUND resolver, replay), then
//! `examples/rebound_disk.py` (mass, momentum and water closing in REBOUND's frame) and
//! `examples/replay.py` (two collisions answered again with SPH).
//!
//! The interpreter is `$COLLIDE_PYTHON` (`.ci/run` sets it to a virtual environment with
//! `rebound` and `pytest`, so there the test cannot be skipped); without it, `python3` if it
//! has both packages, and otherwise the test says it skipped and why — the README's test
//! command must also pass on a machine with only the Rust toolchain.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("COLLIDE_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let probe = Command::new("python3").args(["-c", "import rebound, pytest"]).output();
    match probe {
        Ok(o) if o.status.success() => Some(PathBuf::from("python3")),
        _ => None,
    }
}

fn run(python: &Path, args: &[&str]) -> Output {
    let out = Command::new(python)
        .args(args)
        .current_dir(repo())
        .env("COLLIDE_BIN", env!("CARGO_BIN_EXE_collide"))
        .env("PYTHONPATH", repo().join("clients/python/src"))
        .output()
        .unwrap_or_else(|e| panic!("{} does not start: {e}", python.display()));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{args:?} failed\nstdout:\n{stdout}\nstderr:\n{stderr}");
    println!("{args:?}:\n{stdout}");
    out
}

#[test]
fn the_python_client_its_rebound_resolver_and_the_examples_work_against_the_built_server() {
    let Some(python) = python() else {
        println!(
            "skipped: no Python with rebound and pytest (set COLLIDE_PYTHON, or run .ci/run, which \
             installs them)"
        );
        return;
    };
    run(&python, &["-m", "pytest", "-q", "-p", "no:cacheprovider", "clients/python/tests"]);

    let disk = run(&python, &["examples/rebound_disk.py"]);
    let report: serde_json::Value = serde_json::from_slice(&disk.stdout).expect("the disk prints JSON");
    assert!(report["collisions"].as_u64().unwrap() >= 5, "{report}");
    for what in ["mass", "momentum", "water"] {
        let e = report["relative_error"][what].as_f64().unwrap();
        assert!(e <= 1e-12, "{what} closes to {e:e} in REBOUND's frame");
    }

    let replay = run(&python, &["examples/replay.py", "--collisions", "2", "--particles", "300"]);
    let text = String::from_utf8_lossy(&replay.stdout);
    let rows = text.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| t ")).count();
    assert_eq!(rows, 2, "two collisions compared:\n{text}");
    let json_start = text.find("\n{").expect("the aggregate follows the table");
    let aggregate: serde_json::Value = serde_json::from_str(&text[json_start..]).unwrap();
    assert_eq!(aggregate["aggregate"]["collisions"], 2);
}
