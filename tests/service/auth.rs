//! The bearer token: POST and DELETE need it when a token file is set; start-up refuses an
//! unreadable token file and an exposed address without a token.

use crate::support::*;
use serde_json::json;

#[tokio::test]
async fn writes_need_the_token_and_reads_do_not() {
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
        let e: serde_json::Value = r.json().await.unwrap();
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
    let created: serde_json::Value = r.json().await.unwrap();
    let id = job_ids(&created).remove(0);
    assert_eq!(status_of(&c, &server, &id).await, "done", "GET needs no token");
    let r = c.delete(server.url(&format!("/v1/jobs/{id}"))).send().await.unwrap();
    assert_eq!(r.status(), 401);
    let r = c.delete(server.url(&format!("/v1/jobs/{id}"))).bearer_auth("s3cret-token").send().await.unwrap();
    assert_eq!(r.status(), 409, "with the token the request gets through (and the job is done)");
    let r = c.post(server.url("/v1/evaluate")).json(&record(1)).send().await.unwrap();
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
