//! Callers: with a token file every request needs the token (reads too, unless
//! `--public-reads`; `/healthz` and the OpenAPI document stay open); with a tokens file each
//! named caller sees and cancels only its own batches, read-only tokens only read, admins see
//! all, and Idempotency-Keys are per caller. Start-up refuses an unreadable token file, weak
//! or repeated tokens, and an exposed address without a token.

use crate::support::*;
use serde_json::{json, Value};

#[tokio::test]
async fn with_a_token_every_request_needs_it_except_health_and_the_document() {
    let dir = scratch();
    let token_file = dir.path().join("token");
    std::fs::write(&token_file, "s3cret-token\n").unwrap();
    let server = Server::start(&db_path(&dir), &["--token-file", token_file.to_str().unwrap()]);
    let c = client();
    let body = json!({"encounters": [record(0)], "run": {"model": "scaling-law"}});
    for auth in [None, Some("Bearer wrong"), Some("s3cret-token"), Some("Basic s3cret-token")] {
        let mut req = c.post(server.url("/v1/batches")).json(&body);
        if let Some(a) = auth {
            req = req.header("authorization", a);
        }
        let r = req.send().await.unwrap();
        assert_eq!(r.status(), 401, "{auth:?}");
        assert_eq!(r.headers()["www-authenticate"], "Bearer");
        let e: Value = r.json().await.unwrap();
        assert_eq!(e["error"], "unauthorized");
    }
    for scheme in ["bearer", "BEARER", "Bearer"] {
        let r = c
            .post(server.url("/v1/evaluate"))
            .header("authorization", format!("{scheme} s3cret-token"))
            .json(&record(1))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "the scheme is case-insensitive: {scheme}");
    }
    let r = c.post(server.url("/v1/batches")).bearer_auth("s3cret-token").json(&body).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let created: Value = r.json().await.unwrap();
    let id = job_ids(&created).remove(0);
    for path in [
        format!("/v1/jobs/{id}"),
        "/v1/jobs".into(),
        "/v1/statistics".into(),
        "/v1/results".into(),
        "/metrics".into(),
    ] {
        let r = c.get(server.url(&path)).send().await.unwrap();
        assert_eq!(r.status(), 401, "a read needs the token too: {path}");
        let r = c.get(server.url(&path)).bearer_auth("s3cret-token").send().await.unwrap();
        assert_eq!(r.status(), 200, "{path}");
    }
    for path in ["/healthz", "/v1/openapi.json"] {
        assert_eq!(c.get(server.url(path)).send().await.unwrap().status(), 200, "{path} stays open");
    }
    let doc = get_json(&c, &server.url("/v1/openapi.json")).await;
    assert_eq!(doc["paths"]["/v1/jobs"]["get"]["security"], json!([{"bearer": []}]), "reads need the token");
    assert_eq!(doc["paths"]["/v1/jobs"]["get"]["responses"]["401"]["description"], "Missing or wrong token");
    assert!(doc["paths"]["/healthz"]["get"].get("security").is_none());
    let r = c.delete(server.url(&format!("/v1/jobs/{id}"))).send().await.unwrap();
    assert_eq!(r.status(), 401);
    let r = c.delete(server.url(&format!("/v1/jobs/{id}"))).bearer_auth("s3cret-token").send().await.unwrap();
    assert_eq!(r.status(), 409, "with the token the request gets through (and the job is done)");
    let r = c.post(server.url("/v1/evaluate")).json(&record(1)).send().await.unwrap();
    assert_eq!(r.status(), 401);
}

const ALICE: &str = "alice-writes-0123456789";
const ALICE_READS: &str = "alice-reads-0123456789";
const BOB: &str = "bob-writes-0123456789";
const OPS: &str = "ops-admin-0123456789";

fn tokens_file(dir: &tempfile::TempDir) -> String {
    let path = dir.path().join("tokens.toml");
    std::fs::write(
        &path,
        format!(
            "[[callers]]\nname = \"alice\"\ntoken = \"{ALICE}\"\n\n\
             [[callers]]\nname = \"alice\"\ntoken = \"{ALICE_READS}\"\naccess = \"read\"\n\n\
             [[callers]]\nname = \"bob\"\ntoken = \"{BOB}\"\naccess = \"write\"\n\n\
             [[callers]]\nname = \"ops\"\ntoken = \"{OPS}\"\naccess = \"admin\"\n"
        ),
    )
    .unwrap();
    path.to_str().unwrap().to_owned()
}

async fn submit(c: &reqwest::Client, server: &Server, token: &str, key: &str, body: &Value) -> (u16, Value) {
    let r = c
        .post(server.url("/v1/batches"))
        .bearer_auth(token)
        .header("idempotency-key", key)
        .json(body)
        .send()
        .await
        .unwrap();
    (r.status().as_u16(), r.json().await.unwrap())
}

async fn status(
    c: &reqwest::Client,
    server: &Server,
    method: reqwest::Method,
    path: &str,
    token: &str,
) -> u16 {
    c.request(method, server.url(path)).bearer_auth(token).send().await.unwrap().status().as_u16()
}

async fn get(c: &reqwest::Client, server: &Server, path: &str, token: &str) -> Value {
    let r = c.get(server.url(path)).bearer_auth(token).send().await.unwrap();
    assert_eq!(r.status(), 200, "{path}");
    r.json().await.unwrap()
}

/// Two callers cannot see or cancel each other's batches, jobs and results; their listings and
/// statistics hold their own; the same Idempotency-Key names a batch of each; a read-only
/// token reads its caller's and writes nothing; an admin sees and cancels everyone's.
#[tokio::test]
async fn callers_own_their_batches_and_idempotency_keys() {
    use reqwest::Method;
    let dir = scratch();
    let server = Server::start(&db_path(&dir), &["--workers", "1", "--tokens-file", &tokens_file(&dir)]);
    let c = client();
    let alices = json!({"campaign": "shared", "encounters": [record(0)], "run": {"model": "scaling-law"}});
    let bobs =
        json!({"campaign": "shared", "encounters": [record(1), record(2)], "run": {"particles": 100000}});
    let (code, a) = submit(&c, &server, ALICE, "run-1", &alices).await;
    assert_eq!(code, 202, "{a}");
    let (code, b) = submit(&c, &server, BOB, "run-1", &bobs).await;
    assert_eq!(code, 202, "the same key from another caller is another batch: {b}");
    assert_ne!(a["batch_id"], b["batch_id"]);
    let (code, again) = submit(&c, &server, ALICE, "run-1", &alices).await;
    assert_eq!((code, &again["batch_id"]), (202, &a["batch_id"]), "alice's retry replays her batch");
    let (code, conflict) = submit(&c, &server, ALICE, "run-1", &bobs).await;
    assert_eq!(code, 409, "{conflict}");
    assert!(!conflict.to_string().contains(b["batch_id"].as_str().unwrap()), "no other caller's id leaks");

    let (a_batch, b_batch) = (a["batch_id"].as_str().unwrap(), b["batch_id"].as_str().unwrap());
    let a_job = job_ids(&a).remove(0);
    let b_job = job_ids(&b).remove(0);
    for path in [
        format!("/v1/batches/{a_batch}"),
        format!("/v1/jobs/{a_job}"),
        format!("/v1/jobs/{a_job}/result"),
        format!("/v1/jobs/{a_job}/files"),
        format!("/v1/results?batch={a_batch}"),
    ] {
        assert_eq!(status(&c, &server, Method::GET, &path, BOB).await, 404, "bob cannot read {path}");
        assert_eq!(status(&c, &server, Method::GET, &path, ALICE).await, 200, "alice reads {path}");
        assert_eq!(
            status(&c, &server, Method::GET, &path, ALICE_READS).await,
            200,
            "alice's reader reads {path}"
        );
        assert_eq!(status(&c, &server, Method::GET, &path, OPS).await, 200, "the admin reads {path}");
    }
    for path in [format!("/v1/batches/{b_batch}"), format!("/v1/jobs/{b_job}")] {
        assert_eq!(
            status(&c, &server, Method::DELETE, &path, ALICE).await,
            404,
            "alice cannot cancel {path}"
        );
        assert_eq!(status(&c, &server, Method::DELETE, &path, ALICE_READS).await, 403, "{path}");
    }
    let listed = |v: &Value, key: &str| v[key].as_array().map(Vec::len).unwrap_or(0);
    assert_eq!(listed(&get(&c, &server, "/v1/jobs", ALICE).await, "jobs"), 1);
    assert_eq!(listed(&get(&c, &server, "/v1/jobs", BOB).await, "jobs"), 2);
    assert_eq!(listed(&get(&c, &server, "/v1/jobs", OPS).await, "jobs"), 3);
    assert_eq!(listed(&get(&c, &server, "/v1/results?campaign=shared", ALICE_READS).await, "results"), 1);
    assert_eq!(listed(&get(&c, &server, "/v1/results?campaign=shared", BOB).await, "results"), 2);
    let stats = get(&c, &server, "/v1/statistics?campaign=shared", ALICE).await;
    assert_eq!(stats["results"], 1, "alice's statistics count her one answered record: {stats}");
    let stats = get(&c, &server, "/v1/statistics?campaign=shared", BOB).await;
    assert_eq!(stats["results"], 0, "bob's jobs have not run yet: {stats}");

    let (code, e) = submit(&c, &server, ALICE_READS, "run-2", &alices).await;
    assert_eq!((code, e["error"].as_str()), (403, Some("forbidden")), "a read-only token cannot submit");
    assert_eq!(
        status(&c, &server, Method::DELETE, &format!("/v1/jobs/{b_job}"), BOB).await,
        202,
        "bob cancels his"
    );
    let other = job_ids(&b).remove(1);
    assert_eq!(
        status(&c, &server, Method::DELETE, &format!("/v1/jobs/{other}"), OPS).await,
        202,
        "the admin cancels bob's"
    );
}

/// `--public-reads`: a GET without a token reads every batch; writes still need a token.
#[tokio::test]
async fn public_reads_open_gets_to_everyone_and_nothing_else() {
    let dir = scratch();
    let server = Server::start(
        &db_path(&dir),
        &["--workers", "1", "--tokens-file", &tokens_file(&dir), "--public-reads"],
    );
    let c = client();
    let body = json!({"encounters": [record(0)], "run": {"model": "scaling-law"}});
    let (code, a) = submit(&c, &server, ALICE, "k", &body).await;
    assert_eq!(code, 202);
    let id = job_ids(&a).remove(0);
    let j = job(&c, &server, &id).await;
    assert_eq!(j["status"], "done", "read without a token: {j}");
    let r = c.get(server.url("/v1/jobs")).bearer_auth("not-a-token-of-this-server").send().await.unwrap();
    assert_eq!(r.status(), 401, "a wrong token is refused, not read as none");
    let r = c.post(server.url("/v1/batches")).json(&body).send().await.unwrap();
    assert_eq!(r.status(), 401);
    let r = c.delete(server.url(&format!("/v1/jobs/{id}"))).send().await.unwrap();
    assert_eq!(r.status(), 401);
}

#[test]
fn start_up_refuses_an_unreadable_token_file_and_an_open_address_without_a_token() {
    let dir = scratch();
    let db = db_path(&dir);
    let missing = dir.path().join("no-such-token");
    let err = refused(&[
        "--bind",
        "127.0.0.1:0",
        "--db",
        db.to_str().unwrap(),
        "--token-file",
        missing.to_str().unwrap(),
    ]);
    assert!(err.contains("token file") && err.contains("cannot be read"), "{err}");
    let err = refused(&["--bind", "0.0.0.0:0", "--db", db.to_str().unwrap()]);
    assert!(err.contains("--insecure"), "{err}");
    let tokens = dir.path().join("tokens.toml");
    for (text, says) in [
        ("[[callers]]\nname = \"a\"\ntoken = \"short\"\n", "at least 16"),
        ("[[callers]]\nname = \"a b\"\ntoken = \"0123456789abcdef\"\n", "callers[0].name"),
        (
            "[[callers]]\nname = \"a\"\ntoken = \"0123456789abcdef\"\n[[callers]]\nname = \"b\"\ntoken = \"0123456789abcdef\"\n",
            "given twice",
        ),
        ("[[callers]]\nname = \"a\"\ntoken = \"0123456789abcdef\"\naccess = \"root\"\n", "unknown variant"),
    ] {
        std::fs::write(&tokens, text).unwrap();
        let err = refused(&["--bind", "127.0.0.1:0", "--db", db.to_str().unwrap(), "--tokens-file", tokens.to_str().unwrap()]);
        assert!(err.contains(says), "{text}: {err}");
    }
    let err = refused(&["--bind", "127.0.0.1:0", "--db", db.to_str().unwrap(), "--public-reads"]);
    assert!(err.contains("public_reads needs"), "{err}");
    assert!(!db.exists(), "nothing was created before the refusal");
}

/// A 401 on a keep-alive POST whose body follows its headers 50 ms later: the response says
/// the connection closes and the server closes it after the response (no half-read request
/// left on it), and the next connection is served.
#[tokio::test]
async fn a_401_closes_its_connection_properly_and_the_next_one_is_served() {
    use std::io::{Read, Write};
    let dir = scratch();
    let token_file = dir.path().join("token");
    std::fs::write(&token_file, "s3cret-token\n").unwrap();
    let server = Server::start(&db_path(&dir), &["--token-file", token_file.to_str().unwrap()]);
    let addr = server.base.trim_start_matches("http://").to_owned();
    let body =
        serde_json::to_string(&json!({"encounters": [record(0)], "run": {"model": "scaling-law"}})).unwrap();
    let answer = tokio::task::spawn_blocking(move || {
        let mut s = std::net::TcpStream::connect(&addr).unwrap();
        s.set_read_timeout(Some(std::time::Duration::from_secs(10))).unwrap();
        let head = format!(
            "POST /v1/batches HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: keep-alive\r\n\r\n",
            body.len()
        );
        s.write_all(head.as_bytes()).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(50));
        let _ = s.write_all(body.as_bytes());
        let mut text = Vec::new();
        // Reads to the end: the server must close the connection after its response.
        s.read_to_end(&mut text).unwrap();
        String::from_utf8_lossy(&text).into_owned()
    })
    .await
    .unwrap();
    assert!(answer.starts_with("HTTP/1.1 401"), "{answer}");
    assert!(answer.to_ascii_lowercase().contains("connection: close"), "{answer}");
    let r = client().get(server.url("/healthz")).send().await.unwrap();
    assert_eq!(r.status(), 200, "a new connection is served");
}
