//! The OpenAPI document against validators: `openapi-spec-validator` checks the document
//! itself (every reference resolves, the schemas are valid OpenAPI 3.1), and schemathesis
//! (fixed seed and example budget) sends generated requests to every operation of a server
//! without tokens and of one with a tokens file, and checks that no response is a 5xx and
//! every response matches the document (status codes, content types, headers, schemas).
//!
//! The interpreter is `$COLLIDE_PYTHON` (`.ci/run` installs both packages there, so the test
//! cannot be skipped in CI); without it, `python3` if it has both, else the test says it
//! skipped and why.

use crate::support::*;
use std::path::PathBuf;
use std::process::Command;

fn python() -> Option<PathBuf> {
    let candidates =
        std::env::var_os("COLLIDE_PYTHON").map(PathBuf::from).into_iter().chain([PathBuf::from("python3")]);
    for python in candidates {
        let probe =
            Command::new(&python).args(["-c", "import schemathesis, openapi_spec_validator"]).output();
        if matches!(probe, Ok(o) if o.status.success()) {
            return Some(python);
        }
        if std::env::var_os("COLLIDE_PYTHON").is_some() {
            panic!("$COLLIDE_PYTHON lacks schemathesis or openapi-spec-validator (.ci/run installs them)");
        }
    }
    None
}

/// The checks that concern the document; the heuristics about which generated bodies a server
/// "should" take are left out: records are checked against physics the schema cannot say.
const CHECKS: &str = "not_a_server_error,status_code_conformance,content_type_conformance,\
    response_headers_conformance,response_schema_conformance";

/// Runs schemathesis in `dir` (where it keeps its cache), against `server`.
fn schemathesis(python: &PathBuf, dir: &std::path::Path, server: &Server, token: Option<&str>) -> String {
    let mut args = vec![
        "-m".to_owned(),
        "schemathesis.cli".to_owned(),
        "run".to_owned(),
        server.url("/v1/openapi.json"),
        "--seed".to_owned(),
        "20261218".to_owned(),
        "--max-examples".to_owned(),
        "60".to_owned(),
        // One worker: with two, hypothesis (describing its lambdas through Python's `ast`)
        // once failed in CI with CPython 3.11's "AST constructor recursion depth mismatch",
        // an error of the tool (its counter is per interpreter, not per thread), not of the
        // server; one worker has not shown it.
        "--workers".to_owned(),
        "1".to_owned(),
        "--checks".to_owned(),
        CHECKS.to_owned(),
        "--no-color".to_owned(),
    ];
    if let Some(t) = token {
        args.extend(["--header".to_owned(), format!("Authorization: Bearer {t}")]);
    }
    let out = Command::new(python)
        .args(&args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .output()
        .expect("schemathesis starts");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let summary = text.rfind("SUMMARY").map_or(&text[..], |i| &text[i..]);
    assert!(
        out.status.success(),
        "schemathesis found failures:\n{}\n{}",
        &text[..text.len().min(20_000)],
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{summary}");
    summary.to_owned()
}

#[tokio::test]
async fn the_openapi_document_is_valid_and_the_server_conforms_to_it() {
    let Some(python) = python() else {
        println!("skipped: no Python with schemathesis and openapi-spec-validator (set COLLIDE_PYTHON, or run .ci/run)");
        return;
    };
    let dir = scratch();
    let server = start(&dir, &["--max-particles-per-job", "3000"]);
    let document = c_get(&server, "/v1/openapi.json").await;
    let doc_file = dir.path().join("openapi.json");
    std::fs::write(&doc_file, &document).unwrap();
    let out = Command::new(&python)
        .args(["-c", "import json, sys; from openapi_spec_validator import validate; validate(json.load(open(sys.argv[1]))); print('valid')"])
        .arg(&doc_file)
        .output()
        .unwrap();
    assert!(out.status.success(), "the document is invalid: {}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_str(&document).unwrap();
    let encounters = &doc["components"]["schemas"]["BatchRequest"]["properties"]["encounters"];
    assert_eq!(encounters["maxItems"], 10_000, "the limits are the server's: {encounters}");
    assert_eq!(doc["components"]["schemas"]["RunSettings"]["properties"]["particles"]["maximum"], 3000);

    let open = schemathesis(&python, dir.path(), &server, None);
    assert!(open.contains("passed"), "{open}");
    drop(server);

    let tokens = dir.path().join("tokens.toml");
    let token = "conformance-token-0123456789";
    std::fs::write(&tokens, format!("[[callers]]\nname = \"st\"\ntoken = \"{token}\"\n")).unwrap();
    let dir2 = scratch();
    let server = start(&dir2, &["--tokens-file", tokens.to_str().unwrap()]);
    let with_tokens = schemathesis(&python, dir2.path(), &server, Some(token));
    assert!(with_tokens.contains("passed"), "{with_tokens}");
}

/// A server with the coupling's runner, one single-threaded worker and a 1 MiB body limit
/// (schemathesis's generated bodies stay small), with `extra` flags.
fn start(dir: &tempfile::TempDir, extra: &[&str]) -> Server {
    let mut args = vec!["--workers", "1", "--threads-per-job", "1", "--max-body-bytes", "1048576"];
    args.extend_from_slice(extra);
    Server::start_runner(&db_path(dir), Runner::Encounter, &args, "warn")
}

async fn c_get(server: &Server, path: &str) -> String {
    client().get(server.url(path)).send().await.unwrap().text().await.unwrap()
}
