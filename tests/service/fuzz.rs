//! A deterministic fuzz of the whole API (seed 20261218, 10,000 requests over every route, the
//! server's own runner behind it): records and run settings mutated with extreme, wrong-typed,
//! missing and unknown values, unknown ids and paths, wrong methods, malformed bodies and
//! content types, missing, wrong and read-only tokens, reused Idempotency-Keys. Checked: no
//! response is a 5xx; every error is `{error, detail}`, an `invalid_body` names its field's
//! JSON pointer and an `invalid_records` every record's; statistics answer 200 whatever was
//! stored; a rejected request leaves no row (the stored batches and jobs are exactly those the
//! 202s announced); the server is alive at the end.

use crate::support::*;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde_json::{json, Value};
use std::collections::{HashMap, HashSet};
use std::sync::{Arc, Mutex};

const REQUESTS: usize = 10_000;
const IN_FLIGHT: usize = 8;
const WRITER: &str = "fuzz-writer-0123456789";
const OTHER: &str = "fuzz-other-0123456789";
const READER: &str = "fuzz-reader-0123456789";

/// Values that break naive validation: extremes, wrong types, empties.
fn nasty(rng: &mut Pcg64Mcg) -> Value {
    let deep = (0..200).fold(json!(1), |v, _| json!([v]));
    let pool = [
        json!(1e160),
        json!(-1e160),
        json!(1e-300),
        json!(0),
        json!(-0.0),
        json!(-1),
        json!(1.7e308),
        json!(u64::MAX),
        json!(i64::MIN),
        json!(3),
        json!("1.0"),
        json!(""),
        json!("NaN"),
        json!("ü€𝄞\u{0}"),
        json!("x".repeat(5000)),
        Value::Null,
        json!(true),
        json!([]),
        json!({}),
        json!([1, 2]),
        json!([1, 2, 3, 4]),
        json!([1e300, -1e300, 1e300]),
        json!({"a": 1}),
        deep,
    ];
    pool.choose(rng).expect("a non-empty pool").clone()
}

/// Every pointer to a value inside `v`.
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                pointers(x, format!("{at}/{k}"), out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                pointers(x, format!("{at}/{i}"), out);
            }
        }
        _ => {}
    }
    if !at.is_empty() {
        out.push(at);
    }
}

/// `v` with up to three of its values replaced, removed, or given unknown keys (none in four
/// cases of five, so that whole batches also get through).
fn mutate(rng: &mut Pcg64Mcg, mut v: Value) -> Value {
    let times = if rng.gen_bool(0.8) { 0 } else { rng.gen_range(1..=3) };
    for _ in 0..times {
        let mut all = Vec::new();
        pointers(&v, String::new(), &mut all);
        let Some(p) = all.choose(rng).cloned() else { break };
        match rng.gen_range(0..10) {
            0 => {
                let (parent, key) = p.rsplit_once('/').expect("a pointer has a parent");
                if let Some(Value::Object(m)) = v.pointer_mut(parent) {
                    m.remove(key);
                }
            }
            1 => {
                if let Some(Value::Object(m)) = v.pointer_mut(&p) {
                    m.insert(["note", "vx", "mass", "x"].choose(rng).unwrap().to_string(), nasty(rng));
                }
            }
            2 => return nasty(rng),
            _ => {
                if let Some(x) = v.pointer_mut(&p) {
                    *x = nasty(rng);
                }
            }
        }
    }
    v
}

fn base_record(rng: &mut Pcg64Mcg, i: usize) -> Value {
    let mut r = match rng.gen_range(0..3) {
        0 => miss(),
        _ => tiny_collision(),
    };
    r["t"] = json!(i as f64);
    if rng.gen_bool(0.3) {
        r["id"] = json!(format!("r{}", rng.gen_range(0..20)));
    }
    r
}

fn run_settings(rng: &mut Pcg64Mcg) -> Value {
    let mut run = json!({"model": "scaling-law"});
    if rng.gen_bool(0.3) {
        let model = *["sph", "scaling-law"].choose(rng).unwrap();
        let particles = rng.gen_range(200..600);
        run = json!({"model": model, "particles": particles,
            "end_time_factor": 0.2});
    }
    if rng.gen_bool(0.3) {
        run = mutate(rng, run);
        if run.is_object() && rng.gen_bool(0.5) {
            let field =
                ["particles", "model", "end_time_factor", "keep_outputs", "speed"].choose(rng).unwrap();
            let value = [
                json!(0),
                json!(100),
                json!(2001),
                json!(1e6),
                json!(-5),
                json!("5"),
                json!("magic"),
                json!(1e12),
                json!(101),
                json!(true),
                json!(null),
            ]
            .choose(rng)
            .unwrap()
            .clone();
            run[*field] = value;
        }
    }
    run
}

/// One generated request.
struct Request {
    method: reqwest::Method,
    path: String,
    body: Option<Vec<u8>>,
    content_type: Option<&'static str>,
    token: Option<&'static str>,
    key: Option<String>,
    /// The records sent, for checking `invalid_records` indices.
    records: usize,
}

fn request(rng: &mut Pcg64Mcg, i: usize, ids: &Ids) -> Request {
    use reqwest::Method;
    let token = match rng.gen_range(0..20) {
        0 => None,
        1 => Some("not-a-token-of-this-server"),
        2 | 3 => Some(READER),
        4 => Some(OTHER),
        _ => Some(WRITER),
    };
    let any_id = |rng: &mut Pcg64Mcg, known: &[String]| -> String {
        let fresh = uuid::Uuid::from_u128(rng.gen()).to_string();
        match rng.gen_range(0..4) {
            0 => fresh,
            1 => {
                let junk = [
                    "x".to_owned(),
                    "..%2F..".into(),
                    "%00".into(),
                    uuid::Uuid::nil().to_string(),
                    "9".repeat(300),
                ];
                junk.choose(rng).unwrap().clone()
            }
            _ => known.choose(rng).cloned().unwrap_or(fresh),
        }
    };
    let (jobs, batches) = {
        let g = ids.lock().unwrap();
        (g.0.clone(), g.1.clone())
    };
    let get = |path: String| Request {
        method: Method::GET,
        path,
        body: None,
        content_type: None,
        token,
        key: None,
        records: 0,
    };
    match rng.gen_range(0..100) {
        0..=34 => {
            let n = rng.gen_range(0..8);
            let encounters: Vec<Value> = (0..n)
                .map(|k| {
                    let r = base_record(rng, i * 8 + k);
                    mutate(rng, r)
                })
                .collect();
            let mut body = json!({"encounters": encounters, "campaign": format!("c{}", rng.gen_range(0..3)),
                "run": run_settings(rng)});
            if rng.gen_bool(0.1) {
                body = mutate(rng, body);
            }
            let n = body["encounters"].as_array().map_or(0, Vec::len);
            let key = rng.gen_bool(0.2).then(|| format!("k{}", rng.gen_range(0..10)));
            Request {
                method: Method::POST,
                path: "/v1/batches".into(),
                body: Some(serde_json::to_vec(&body).unwrap()),
                content_type: Some("application/json"),
                token,
                key,
                records: n,
            }
        }
        35..=49 => {
            let record = base_record(rng, i);
            let record = mutate(rng, record);
            Request {
                method: Method::POST,
                path: "/v1/evaluate".into(),
                body: Some(serde_json::to_vec(&record).unwrap()),
                content_type: Some("application/json"),
                token,
                key: None,
                records: 1,
            }
        }
        50..=56 => get(format!("/v1/jobs/{}", any_id(rng, &jobs))),
        57..=60 => get(format!("/v1/jobs/{}/result", any_id(rng, &jobs))),
        61..=62 => get(format!("/v1/jobs/{}/files", any_id(rng, &jobs))),
        63 => get(format!(
            "/v1/jobs/{}/files/{}",
            any_id(rng, &jobs),
            ["result.json", "..", "a%2Fb", "snapshot_000.vtu", "%00"].choose(rng).unwrap()
        )),
        64..=67 => get(format!("/v1/batches/{}", any_id(rng, &batches))),
        68..=71 => {
            let q = [
                "",
                "?limit=0",
                "?limit=1001",
                "?limit=2",
                "?status=done",
                "?status=zzz",
                "?cursor=x",
                "?batch=y",
            ];
            get(format!("/v1/jobs{}", q.choose(rng).unwrap()))
        }
        72..=77 => {
            let q = [
                "",
                "?format=csv",
                "?format=jsonl",
                "?format=xml",
                "?limit=5&cursor=1.2",
                "?cursor=zz",
                "?campaign=c1",
                "?format=csv&limit=3",
            ];
            get(format!("/v1/results{}", q.choose(rng).unwrap()))
        }
        78..=85 => {
            let q = ["", "?campaign=c0", "?model=sph", "?model=none", "?model=zz", "?batch=nope"];
            get(format!("/v1/statistics{}", q.choose(rng).unwrap()))
        }
        86..=87 => get(["/healthz", "/metrics", "/v1/openapi.json"].choose(rng).unwrap().to_string()),
        88..=91 => {
            let path = if rng.gen_bool(0.5) {
                format!("/v1/jobs/{}", any_id(rng, &jobs))
            } else {
                format!("/v1/batches/{}", any_id(rng, &batches))
            };
            Request { method: Method::DELETE, ..get(path) }
        }
        _ => {
            let bodies: [&[u8]; 5] =
                [b"{\"encounters\": [", b"[]", b"3", b"\xff\xfe", b"{\"encounters\": [{}]}"];
            let body = bodies.choose(rng).unwrap().to_vec();
            match rng.gen_range(0..5) {
                0 => Request { method: Method::PUT, ..get("/v1/batches".into()) },
                1 => get(format!("/v2/{}", rng.gen_range(0..99))),
                2 => Request {
                    method: Method::POST,
                    body: Some(body),
                    content_type: Some(
                        ["text/plain", "application/json; charset=utf-8", "application/x+json"]
                            .choose(rng)
                            .unwrap(),
                    ),
                    ..get("/v1/batches".into())
                },
                3 => Request {
                    method: Method::POST,
                    body: Some(body),
                    content_type: Some("application/json"),
                    ..get("/v1/evaluate".into())
                },
                _ => Request { method: Method::PATCH, ..get("/v1/jobs".into()) },
            }
        }
    }
}

/// Job and batch ids the server announced, for requests that name them.
type Ids = Arc<Mutex<(Vec<String>, Vec<String>)>>;

#[tokio::test]
async fn ten_thousand_seeded_requests_get_no_5xx_structured_errors_and_leave_no_rows() {
    let dir = scratch();
    let db = db_path(&dir);
    let tokens = dir.path().join("tokens.toml");
    std::fs::write(
        &tokens,
        format!(
            "[[callers]]\nname = \"fuzz\"\ntoken = \"{WRITER}\"\n[[callers]]\nname = \"fuzz\"\ntoken = \"{READER}\"\n\
             access = \"read\"\n[[callers]]\nname = \"other\"\ntoken = \"{OTHER}\"\n"
        ),
    )
    .unwrap();
    let server = Server::start_runner(
        &db,
        Runner::Encounter,
        &[
            "--workers",
            "1",
            "--threads-per-job",
            "1",
            "--max-particles-per-job",
            "2000",
            "--tokens-file",
            tokens.to_str().unwrap(),
            "--max-body-bytes",
            "262144",
        ],
        "warn",
    );
    let mut rng = Pcg64Mcg::seed_from_u64(20261218);
    let ids: Ids = Arc::default();
    let created: Arc<Mutex<HashMap<String, usize>>> = Arc::default();
    let statuses: Arc<Mutex<HashMap<u16, usize>>> = Arc::default();
    let c = client();
    let mut in_flight = tokio::task::JoinSet::new();
    for i in 0..REQUESTS {
        if in_flight.len() >= IN_FLIGHT {
            in_flight.join_next().await.unwrap().unwrap();
        }
        let req = request(&mut rng, i, &ids);
        let (c, url) = (c.clone(), server.url(&req.path));
        let (ids, created, statuses) = (ids.clone(), created.clone(), statuses.clone());
        in_flight.spawn(async move {
            let mut r = c.request(req.method.clone(), &url);
            if let Some(t) = req.token {
                r = r.bearer_auth(t);
            }
            if let Some(k) = &req.key {
                r = r.header("idempotency-key", k);
            }
            if let Some(ct) = req.content_type {
                r = r.header("content-type", ct);
            }
            if let Some(b) = req.body {
                r = r.body(b);
            }
            let response =
                r.send().await.unwrap_or_else(|e| panic!("{} {url}: no response: {e}", req.method));
            let status = response.status().as_u16();
            let text = response.text().await.unwrap();
            *statuses.lock().unwrap().entry(status).or_default() += 1;
            assert!(status < 500, "{} {url}: {status} {text}", req.method);
            if status >= 400 {
                let e: Value = serde_json::from_str(&text)
                    .unwrap_or_else(|_| panic!("{url}: {status} not JSON: {text}"));
                assert!(e["error"].is_string() && e["detail"].is_string(), "{url}: {e}");
                let pointer_ok = |p: &Value| p.as_str().is_some_and(|p| p.is_empty() || p.starts_with('/'));
                match e["error"].as_str() {
                    Some("invalid_body") => assert!(pointer_ok(&e["path"]), "{url}: {e}"),
                    Some("invalid_records") => {
                        let errors = e["errors"].as_array().expect("errors listed");
                        assert!(!errors.is_empty(), "{e}");
                        for x in errors {
                            assert!(
                                x["index"].as_u64().is_some_and(|k| (k as usize) < req.records.max(1)),
                                "{e}"
                            );
                            assert!(pointer_ok(&x["path"]), "{e}");
                            assert!(x["reason"].as_str().is_some_and(|r| !r.is_empty()), "{e}");
                        }
                    }
                    _ => {}
                }
            }
            if status == 202 && req.path == "/v1/batches" {
                let v: Value = serde_json::from_str(&text).unwrap();
                let batch = v["batch_id"].as_str().unwrap().to_owned();
                let jobs: Vec<String> = v["jobs"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|j| j["job_id"].as_str().unwrap().to_owned())
                    .collect();
                created.lock().unwrap().insert(batch.clone(), jobs.len());
                let mut g = ids.lock().unwrap();
                g.0.extend(jobs);
                g.1.push(batch);
            }
        });
    }
    while let Some(done) = in_flight.join_next().await {
        done.unwrap();
    }
    let statuses = statuses.lock().unwrap().clone();
    let mut table: Vec<_> = statuses.iter().collect();
    table.sort();
    println!("{REQUESTS} requests by status: {table:?}");
    assert_eq!(statuses.values().sum::<usize>(), REQUESTS);
    assert!(statuses.get(&202).copied().unwrap_or(0) > 100, "enough batches got through to mean something");
    assert!(statuses.get(&422).copied().unwrap_or(0) > 100, "enough invalid ones were refused");

    for path in ["/v1/statistics", "/v1/statistics?campaign=c0", "/v1/results?format=csv", "/healthz"] {
        let r = c.get(server.url(path)).bearer_auth(WRITER).send().await.unwrap();
        assert_eq!(r.status(), 200, "{path} after the fuzz");
    }
    let created = created.lock().unwrap().clone();
    let pool = sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db))
        .await
        .unwrap();
    let stored: HashSet<String> =
        sqlx::query_scalar("SELECT id FROM batches").fetch_all(&pool).await.unwrap().into_iter().collect();
    let announced: HashSet<String> = created.keys().cloned().collect();
    assert_eq!(stored, announced, "the stored batches are exactly the ones answered 202");
    let jobs: i64 = sqlx::query_scalar("SELECT count(*) FROM jobs").fetch_one(&pool).await.unwrap();
    assert_eq!(jobs as usize, created.values().sum::<usize>(), "and so are their jobs");
}
