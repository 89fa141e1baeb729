//! `GET /v1/results`: a batch's answers in the order its records were sent (a duplicate
//! repeats its first's job), the same answers as `GET /v1/jobs/{id}/result`, in JSON pages,
//! JSON lines and CSV, scoped by batch and campaign.

use crate::support::*;
use serde_json::{json, Value};
use std::time::Duration;

async fn text(c: &reqwest::Client, url: &str) -> (u16, String, String) {
    let r = c.get(url).send().await.expect("the server answers");
    let status = r.status().as_u16();
    let ct = r.headers().get("content-type").map(|v| v.to_str().unwrap().to_owned()).unwrap_or_default();
    (status, ct, r.text().await.unwrap())
}

#[tokio::test]
async fn results_come_in_record_order_in_every_format_and_match_each_jobs_result() {
    let dir = scratch();
    let server = Server::start(&db_path(&dir), &["--workers", "2", "--threads-per-job", "1"]);
    let c = client();
    // Records 0, 1, a miss, a duplicate of 0 and record 2: five records, four jobs.
    let records = vec![record(0), record(1), miss(), record(0), record(2)];
    let body = json!({"campaign": "listing", "encounters": records, "run": {"particles": 200}});
    let (status, created) = post_batch(&c, &server, &body).await;
    assert_eq!(status, 202, "{created}");
    let jobs = job_ids(&created);
    let record_jobs: Vec<String> =
        created["record_jobs"].as_array().unwrap().iter().map(|j| j.as_str().unwrap().to_owned()).collect();
    assert_eq!(record_jobs, [&jobs[0], &jobs[1], &jobs[2], &jobs[0], &jobs[3]].map(|j| j.clone()));
    let other = json!({"campaign": "elsewhere", "encounters": [record(7)], "run": {"particles": 200}});
    assert_eq!(post_batch(&c, &server, &other).await.0, 202);

    let batch = created["batch_id"].as_str().unwrap();
    let batch_url = server.url(&format!("/v1/batches/{batch}"));
    wait_for(Duration::from_secs(30), "every job final", || async {
        let b = get_json(&c, &batch_url).await;
        (b["counts"]["done"] == 3).then_some(())
    })
    .await;

    // JSON pages of two: three pages, the cursor carrying on where the last page stopped.
    let mut listed: Vec<Value> = Vec::new();
    let mut cursor: Option<String> = None;
    let mut pages = 0;
    loop {
        let mut url = server.url(&format!("/v1/results?batch={batch}&limit=2"));
        if let Some(c) = &cursor {
            url.push_str(&format!("&cursor={c}"));
        }
        let page = get_json(&c, &url).await;
        pages += 1;
        listed.extend(page["results"].as_array().unwrap().iter().cloned());
        match page["next_cursor"].as_str() {
            Some(next) => cursor = Some(next.to_owned()),
            None => break,
        }
    }
    assert_eq!(pages, 3);
    assert_eq!(listed.len(), records.len(), "one answer per record, duplicates included");
    for (i, answer) in listed.iter().enumerate() {
        assert_eq!(answer["index"], i);
        assert_eq!(answer["job_id"], record_jobs[i].as_str());
        assert_eq!(answer["batch_id"], batch);
        let r = c.get(server.url(&format!("/v1/jobs/{}/result", record_jobs[i]))).send().await.unwrap();
        if answer["status"] == "no_contact" {
            assert_eq!(r.status(), 409);
            assert!(answer["result"].is_null());
        } else {
            assert_eq!(answer["status"], "done");
            let stored: Value = r.json().await.unwrap();
            assert_eq!(answer["result"], stored, "record {i}'s answer is its job's result");
        }
    }
    assert_eq!(listed[3]["result"], listed[0]["result"], "the duplicate repeats its first's answer");

    // JSON lines: the same answers, whole.
    let (status, ct, lines) = text(&c, &server.url(&format!("/v1/results?batch={batch}&format=jsonl"))).await;
    assert_eq!((status, ct.as_str()), (200, "application/x-ndjson"));
    let from_lines: Vec<Value> = lines.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(from_lines, listed);

    // CSV: a header and one row per record, the summary's figures in their columns.
    let (status, ct, csv) = text(&c, &server.url(&format!("/v1/results?batch={batch}&format=csv"))).await;
    assert_eq!((status, ct.as_str()), (200, "text/csv"));
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 1 + records.len());
    let column = |name: &str| rows[0].iter().position(|c| *c == name).unwrap();
    assert_eq!(rows[0].len(), collide::api::listing::CSV_COLUMNS.len());
    for (i, answer) in listed.iter().enumerate() {
        let row = &rows[1 + i];
        assert_eq!(row.len(), rows[0].len());
        assert_eq!(row[column("index")], i.to_string());
        assert_eq!(row[column("status")], answer["status"].as_str().unwrap());
        match answer["result"]["summary"]["largest_fraction"].as_f64() {
            Some(x) => assert_eq!(row[column("largest_fraction")].parse::<f64>().unwrap(), x),
            None => assert_eq!(row[column("largest_fraction")], ""),
        }
    }

    // Scopes: the campaign holds this batch only; all results hold both batches, in order.
    let campaign = get_json(&c, &server.url("/v1/results?campaign=listing&limit=1000")).await;
    assert_eq!(campaign["results"].as_array().unwrap().len(), records.len());
    let all = get_json(&c, &server.url("/v1/results?limit=1000")).await;
    let all = all["results"].as_array().unwrap();
    assert_eq!(all.len(), records.len() + 1);
    assert_eq!(all[..records.len()], listed[..]);

    // Refusals: an unknown batch, a cursor it never gave, a page size out of range, paging a stream.
    let unknown = server.url(&format!("/v1/results?batch={}", uuid::Uuid::now_v7()));
    assert_eq!(text(&c, &unknown).await.0, 404);
    for bad in ["/v1/results?cursor=7", "/v1/results?limit=0", "/v1/results?format=csv&limit=5"] {
        let (status, _, body) = text(&c, &server.url(bad)).await;
        assert_eq!(status, 400, "{bad}: {body}");
        assert_eq!(serde_json::from_str::<Value>(&body).unwrap()["error"], "bad_request");
    }
}
