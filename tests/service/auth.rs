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
