//! Bad input is refused with its code, in the API's error format, and stores nothing.

use crate::support::*;
use serde_json::{json, Value};

async fn error_of(r: reqwest::Response) -> (u16, Value) {
    let status = r.status().as_u16();
    let body: Value = r.json().await.expect("error bodies are JSON");
    assert!(body["error"].is_string() && body["detail"].is_string(), "error body shape: {body}");
    (status, body)
}

#[tokio::test]
async fn an_invalid_record_rejects_the_whole_batch_and_stores_nothing() {
    let dir = scratch();
    let db = db_path(&dir);
    let server = Server::start(&db, &["--workers", "1"]);
    let c = client();
    let mut bad = record(1);
    bad["bodies"][0]["m"] = json!(-1.0);
    bad["bodies"][1]["x"] = json!([1.0, 2.0]);
    bad["colour"] = json!("red");
    let body = json!({"encounters": [record(0), bad, record(2)]});
    let before = row_counts(&db).await;
    let (status, e) = error_of(c.post(server.url("/v1/batches")).json(&body).send().await.unwrap()).await;
    assert_eq!(status, 422);
    assert_eq!(e["error"], "invalid_records");
    let errors = e["errors"].as_array().unwrap();
    let paths: Vec<&str> = errors.iter().map(|x| x["path"].as_str().unwrap()).collect();
    assert!(errors.iter().all(|x| x["index"] == 1), "{e}");
    assert_eq!(paths, ["/colour", "/bodies/0/m", "/bodies/1/x"], "{e}");
    assert_eq!(row_counts(&db).await, before, "nothing stored");

    let mut twin = record(3);
    twin["id"] = json!("same");
    let mut other = record(4);
    other["id"] = json!("same");
    let (status, e) = error_of(
        c.post(server.url("/v1/batches")).json(&json!({"encounters": [twin, other]})).send().await.unwrap(),
    )
    .await;
    assert_eq!(
        (status, e["errors"][0]["index"].clone(), e["errors"][0]["path"].clone()),
        (422, json!(1), json!("/id"))
    );

    let particles = json!({"encounters": [record(0)], "run": {"particles": 1_000_000_000u64}});
    let (status, e) =
        error_of(c.post(server.url("/v1/batches")).json(&particles).send().await.unwrap()).await;
    assert_eq!((status, e["error"].as_str().unwrap()), (422, "invalid_body"));
    assert!(e["detail"].as_str().unwrap().contains("/run/particles"));
    for factor in [1e12, 0.0, 100.5] {
        let long = json!({"encounters": [record(0)], "run": {"end_time_factor": factor}});
        let (status, e) = error_of(c.post(server.url("/v1/batches")).json(&long).send().await.unwrap()).await;
        assert_eq!((status, e["error"].as_str().unwrap()), (422, "invalid_body"), "{factor}");
        assert!(
            e["detail"]
                .as_str()
                .unwrap()
                .starts_with("/run/end_time_factor: must be positive and at most 100"),
            "{e}"
        );
        assert_eq!(e["path"], "/run/end_time_factor", "{e}");
    }
    // A field of the wrong type, or one the body does not know, is named by its pointer.
    for (body, path) in [
        (json!({"encounters": [record(0)], "run": {"particles": "many"}}), "/run/particles"),
        (json!({"encounters": [record(0)], "run": {"particle": 300}}), "/run/particle"),
        (json!({"encounters": 3}), "/encounters"),
    ] {
        let (status, e) = error_of(c.post(server.url("/v1/batches")).json(&body).send().await.unwrap()).await;
        assert_eq!((status, e["error"].as_str().unwrap()), (422, "invalid_body"), "{body}");
        assert_eq!(e["path"], path, "{body}: {e}");
        assert!(
            !e["detail"].as_str().unwrap().contains(" at line "),
            "the pointer replaces the position: {e}"
        );
    }
    assert_eq!(row_counts(&db).await, before, "nothing stored");
}

#[tokio::test]
async fn malformed_wrong_type_unknown_and_oversized_requests_get_their_codes() {
    let dir = scratch();
    let db = db_path(&dir);
    let server = Server::start(
        &db,
        &["--max-body-bytes", "20000", "--max-encounters-per-batch", "5", "--max-queue", "3"],
    );
    let c = client();
    let cases: Vec<(reqwest::RequestBuilder, u16, &str)> = vec![
        (
            c.post(server.url("/v1/batches"))
                .header("content-type", "application/json")
                .body("{\"encounters\": ["),
            400,
            "malformed_json",
        ),
        (
            c.post(server.url("/v1/batches")).header("content-type", "text/plain").body("{}"),
            415,
            "unsupported_media_type",
        ),
        (c.post(server.url("/v1/batches")).body("{}"), 415, "unsupported_media_type"),
        (
            c.post(server.url("/v1/batches")).json(&json!({"encounters": [{"pad": "x".repeat(30_000)}]})),
            413,
            "too_large",
        ),
        (
            c.post(server.url("/v1/batches"))
                .json(&json!({"encounters": (0..6).map(record).collect::<Vec<_>>()})),
            422,
            "invalid_body",
        ),
        (
            c.post(server.url("/v1/batches")).json(
                &json!({"encounters": (0..4).map(record).collect::<Vec<_>>(), "run": {"particles": 100}}),
            ),
            503,
            "queue_full",
        ),
        (c.get(server.url(&format!("/v1/jobs/{}", uuid::Uuid::now_v7()))), 404, "not_found"),
        (c.get(server.url("/v1/jobs/not-a-uuid/result")), 404, "not_found"),
        (c.get(server.url(&format!("/v1/batches/{}", uuid::Uuid::now_v7()))), 404, "not_found"),
        (c.delete(server.url(&format!("/v1/jobs/{}", uuid::Uuid::now_v7()))), 404, "not_found"),
        (c.get(server.url("/v1/nowhere")), 404, "no_route"),
        (c.put(server.url("/v1/jobs")), 405, "method_not_allowed"),
        (c.get(server.url("/v1/jobs?limit=ten")), 400, "bad_request"),
        (c.get(server.url("/v1/jobs?status=sleeping")), 400, "bad_request"),
    ];
    let before = row_counts(&db).await;
    for (req, want_status, want_code) in cases {
        let r = req.send().await.unwrap();
        let retry = r.headers().get("retry-after").cloned();
        let (status, e) = error_of(r).await;
        assert_eq!((status, e["error"].as_str().unwrap()), (want_status, want_code), "{e}");
        if status == 503 {
            assert_eq!(retry.expect("503 carries Retry-After"), "30");
        }
    }
    assert_eq!(row_counts(&db).await, before, "nothing stored");
}

#[tokio::test]
async fn a_retried_post_with_the_same_idempotency_key_creates_nothing_new() {
    let dir = scratch();
    let db = db_path(&dir);
    let server = Server::start(&db, &["--workers", "1"]);
    let c = client();
    let body = json!({"encounters": [record(0), record(1)], "run": {"model": "scaling-law"}});
    let post =
        |b: &Value| c.post(server.url("/v1/batches")).header("Idempotency-Key", "retry-1").json(b).send();
    let first = post(&body).await.unwrap();
    assert_eq!(first.status(), 202);
    let first: Value = first.json().await.unwrap();
    let after_first = row_counts(&db).await;
    let again = post(&body).await.unwrap();
    assert_eq!(again.status(), 202);
    let again: Value = again.json().await.unwrap();
    assert_eq!(again["batch_id"], first["batch_id"]);
    assert_eq!(job_ids(&again), job_ids(&first));
    assert_eq!(row_counts(&db).await, after_first, "the retry created nothing");
    let (status, e) = error_of(post(&json!({"encounters": [record(2)]})).await.unwrap()).await;
    assert_eq!((status, e["error"].as_str().unwrap()), (409, "idempotency_key_reused"));
    assert_eq!(row_counts(&db).await, after_first);
}
