//! The queue's rules at the storage level (`collide::db`), on a real SQLite file and on a real
//! PostgreSQL database (where `COLLIDE_TEST_POSTGRES` names a server): the claim's fairness,
//! stale writes, expiry, claims racing from many connections, and the connection settings.

use crate::support::{scratch, TestStore};
use collide::db::batches::{self, NewBatch, NewJob, Submission};
use collide::db::jobs::{self, JobStatus, Lease};
use collide::db::Pool;
use collide::worker::runner::RunSettings;
use std::time::Duration;
use uuid::Uuid;

/// An empty batch of the default run settings, from no caller.
fn new_batch() -> NewBatch {
    NewBatch {
        id: Uuid::now_v7(),
        owner: String::new(),
        name: None,
        campaign: None,
        run: RunSettings::default(),
        idempotency_key: None,
        body_sha256: String::new(),
        warnings: vec![],
    }
}

async fn batch_of(pool: &Pool, n: usize) -> Vec<String> {
    let batch = new_batch();
    let new: Vec<NewJob> = (0..n)
        .map(|i| NewJob {
            id: Uuid::now_v7(),
            encounter_id: format!("e{i}"),
            record: serde_json::json!({"i": i}).to_string(),
            status: JobStatus::Queued,
            result: None,
        })
        .collect();
    let records: Vec<Uuid> = new.iter().map(|j| j.id).collect();
    assert_eq!(batches::submit(pool, &batch, &new, &records, 1000).await.unwrap(), Submission::Created);
    new.iter().map(|j| j.id.to_string()).collect()
}

#[tokio::test]
async fn claims_take_turns_between_batches_oldest_first() {
    let dir = scratch();
    for store in TestStore::both(&dir, "claims_take_turns").await {
        let pool = store.pool().await;
        let a = batch_of(&pool, 3).await;
        let b = batch_of(&pool, 2).await;
        let mut order = Vec::new();
        while let Some(c) = jobs::claim(&pool, Duration::from_secs(60), "test").await.unwrap() {
            order.push(c.id);
        }
        assert_eq!(
            order,
            [a[0].clone(), b[0].clone(), a[1].clone(), b[1].clone(), a[2].clone()],
            "{}",
            store.backend
        );
    }
}

#[tokio::test]
async fn a_worker_whose_lease_expired_can_no_longer_write() {
    let dir = scratch();
    for store in TestStore::both(&dir, "a_worker_whose_lease_expired").await {
        let pool = store.pool().await;
        let ids = batch_of(&pool, 1).await;
        let first = jobs::claim(&pool, Duration::ZERO, "test").await.unwrap().unwrap();
        assert_eq!(first.attempts, 1);
        tokio::time::sleep(Duration::from_millis(5)).await;
        let expired = jobs::requeue_expired(&pool, 3).await.unwrap();
        assert_eq!(expired, vec![(ids[0].clone(), "queued".to_owned(), 1)]);
        let second = jobs::claim(&pool, Duration::from_secs(60), "test").await.unwrap().unwrap();
        assert_eq!(second.attempts, 2);

        let stale = Lease { job: first.id.clone(), attempt: first.attempts };
        let result = serde_json::json!({"from": "stale"});
        assert!(!jobs::heartbeat(&pool, &stale, 0.5, Duration::from_secs(60)).await.unwrap());
        assert!(
            !jobs::complete(&pool, &stale, &result).await.unwrap(),
            "the stale worker's result is refused"
        );
        assert!(!jobs::fail(&pool, &stale, "stale").await.unwrap());
        let current = Lease { job: second.id.clone(), attempt: second.attempts };
        assert!(jobs::complete(&pool, &current, &serde_json::json!({"from": "current"})).await.unwrap());
        assert!(!jobs::complete(&pool, &current, &result).await.unwrap(), "one result per job");
        let stored =
            collide::db::results::get(&pool, Uuid::parse_str(&ids[0]).unwrap()).await.unwrap().unwrap();
        assert_eq!(stored, r#"{"from":"current"}"#, "{}", store.backend);
    }
}

#[tokio::test]
async fn an_expired_job_fails_after_max_attempts() {
    let dir = scratch();
    for store in TestStore::both(&dir, "an_expired_job_fails").await {
        let pool = store.pool().await;
        batch_of(&pool, 1).await;
        for attempt in 1..=2 {
            let c = jobs::claim(&pool, Duration::ZERO, "test").await.unwrap().unwrap();
            assert_eq!(c.attempts, attempt);
            tokio::time::sleep(Duration::from_millis(5)).await;
            let expired = jobs::requeue_expired(&pool, 2).await.unwrap();
            let want = if attempt == 2 { "failed" } else { "queued" };
            assert_eq!(expired[0].1, want);
        }
        assert!(
            jobs::claim(&pool, Duration::ZERO, "test").await.unwrap().is_none(),
            "a failed job is never claimed on {}",
            store.backend
        );
    }
}

#[tokio::test]
async fn the_database_is_opened_with_wal_normal_sync_foreign_keys_and_a_busy_timeout() {
    let dir = scratch();
    let path = dir.path().join("new").join("..").join("p.db");
    std::fs::create_dir_all(dir.path().join("new")).unwrap();
    let pool = collide::db::open_sqlite(&path).await.unwrap();
    let p = collide::db::pragmas(&pool).await.unwrap();
    assert_eq!(p.journal_mode, "wal");
    assert_eq!(p.synchronous, 1, "NORMAL");
    assert_eq!(p.foreign_keys, 1);
    assert_eq!(p.busy_timeout, collide::db::BUSY_TIMEOUT.as_millis() as i64);
    assert!(path.exists(), "created when missing");
}

/// Eight connections claim at once until the queue is empty: every job is claimed exactly once
/// (on PostgreSQL by `FOR UPDATE SKIP LOCKED`, on SQLite by its one writer), and none is left.
#[tokio::test]
async fn claims_racing_from_many_connections_take_each_job_exactly_once() {
    let dir = scratch();
    for store in TestStore::both(&dir, "claims_racing").await {
        let pool = store.pool().await;
        let mut ids = Vec::new();
        for _ in 0..4 {
            ids.extend(batch_of(&pool, 15).await);
        }
        let location = collide::db::Location::parse(store.db.as_os_str());
        let claimers = collide::db::open_for_workers(&location, 8).await.unwrap();
        let tasks: Vec<_> = (0..8)
            .map(|k| {
                let claimers = claimers.clone();
                tokio::spawn(async move {
                    let mut mine = Vec::new();
                    while let Some(c) =
                        jobs::claim(&claimers, Duration::from_secs(60), &format!("w{k}")).await.unwrap()
                    {
                        assert_eq!(c.attempts, 1, "{} claimed again", c.id);
                        mine.push(c.id);
                    }
                    mine
                })
            })
            .collect();
        let mut claimed = Vec::new();
        for t in tasks {
            claimed.extend(t.await.unwrap());
        }
        claimed.sort();
        ids.sort();
        assert_eq!(claimed, ids, "{}: each of the 60 jobs claimed once", store.backend);
    }
}

/// The statistics' summaries line up with their jobs when misses (no summary) sit between
/// done jobs: each done job's optional figures are its own, not a neighbour's.
#[tokio::test]
async fn summaries_keep_each_jobs_figures_beside_misses() {
    let dir = scratch();
    for store in TestStore::both(&dir, "summaries_beside_misses").await {
        let pool = store.pool().await;
        let summary = |water: Option<f64>, q: Option<f64>| {
            serde_json::json!({"model": "scaling-law", "summary": {
                "outcome_class": "merger", "v_over_v_esc": 1.1, "impact_angle_deg": 30.0,
                "water_retained_in_largest": water, "largest_fraction": 0.9,
                "q_r_over_q_star_rd": q, "ls12_largest_fraction": 0.95, "fragments": 2}})
        };
        let job = |status: JobStatus, result: Option<serde_json::Value>| NewJob {
            id: Uuid::now_v7(),
            encounter_id: Uuid::now_v7().to_string(),
            record: "{}".into(),
            status,
            result: result.as_ref().map(batches::NewResult::of),
        };
        let new = vec![
            job(JobStatus::NoContact, Some(serde_json::json!({"model": "none"}))),
            job(JobStatus::Done, Some(summary(Some(0.25), None))),
            job(JobStatus::NoContact, Some(serde_json::json!({"model": "none"}))),
            job(JobStatus::Done, Some(summary(None, Some(0.5)))),
        ];
        let batch = new_batch();
        let records: Vec<Uuid> = new.iter().map(|j| j.id).collect();
        assert_eq!(batches::submit(&pool, &batch, &new, &records, 10).await.unwrap(), Submission::Created);
        let s = collide::db::results::summaries(&pool, &Default::default()).await.unwrap();
        assert_eq!((s.no_contact, s.unreadable, s.rows.len()), (2, 0, 2), "{}", store.backend);
        // In no particular order (the statistics do not depend on it).
        let mut figures: Vec<_> = s.rows.iter().map(|r| (r.water_retention, r.q_r_over_q_star_rd)).collect();
        figures.sort_by_key(|f| f.0.is_none());
        assert_eq!(figures, [(Some(0.25), None), (None, Some(0.5))], "{}", store.backend);
    }
}

/// Summary rows stored before their packed records existed (`packed` NULL, as the migration
/// leaves them) get their records when the store is next opened, and then count as before.
#[tokio::test]
async fn summaries_stored_before_the_packed_records_get_them_at_the_next_open() {
    let dir = scratch();
    let store = TestStore::sqlite(&dir);
    let pool = store.pool().await;
    let result = serde_json::json!({"model": "sph", "summary": {
        "outcome_class": "erosion", "v_over_v_esc": 2.5, "impact_angle_deg": 60.0,
        "water_retained_in_largest": 0.125, "largest_fraction": 0.4,
        "q_r_over_q_star_rd": 1.5, "ls12_largest_fraction": 0.45, "fragments": 9}});
    let job = NewJob {
        id: Uuid::now_v7(),
        encounter_id: "e".into(),
        record: "{}".into(),
        status: JobStatus::Done,
        result: Some(batches::NewResult::of(&result)),
    };
    let batch = new_batch();
    let records = [job.id];
    assert_eq!(batches::submit(&pool, &batch, &[job], &records, 10).await.unwrap(), Submission::Created);
    let before = collide::db::results::summaries(&pool, &Default::default()).await.unwrap();
    collide::with_pool!(&pool, p => {
        sqlx::query("UPDATE result_summaries SET packed = NULL").execute(p).await.unwrap();
    });
    let unpacked = collide::db::results::summaries(&pool, &Default::default()).await.unwrap();
    assert_eq!((unpacked.rows.len(), unpacked.unreadable), (0, 1), "a row without its record is unreadable");
    pool.close().await;
    let reopened = store.pool().await;
    let after = collide::db::results::summaries(&reopened, &Default::default()).await.unwrap();
    assert_eq!(after, before);
    assert_eq!(after.rows[0].water_retention, Some(0.125));
}

/// A cancel reaches a running job through its worker's next write (the heartbeat is refused,
/// and so is the result), a queued one is never claimed, and a batch's cancel takes every open
/// job and leaves the finished ones.
#[tokio::test]
async fn a_cancel_fences_the_running_worker_and_empties_the_queue() {
    let dir = scratch();
    for store in TestStore::both(&dir, "a_cancel_fences").await {
        let pool = store.pool().await;
        let ids = batch_of(&pool, 3).await;
        let running = jobs::claim(&pool, Duration::from_secs(60), "test").await.unwrap().unwrap();
        let lease = Lease { job: running.id.clone(), attempt: running.attempts };
        let id = Uuid::parse_str(&running.id).unwrap();
        assert_eq!(
            jobs::cancel(&pool, id).await.unwrap(),
            jobs::Cancel::Canceled { was: JobStatus::Running }
        );
        assert!(
            !jobs::heartbeat(&pool, &lease, 0.5, Duration::from_secs(60)).await.unwrap(),
            "{}",
            store.backend
        );
        assert!(!jobs::complete(&pool, &lease, &serde_json::json!({})).await.unwrap());
        assert_eq!(jobs::cancel(&pool, id).await.unwrap(), jobs::Cancel::Finished(JobStatus::Canceled));
        let second = jobs::claim(&pool, Duration::from_secs(60), "test").await.unwrap().unwrap();
        assert_eq!(second.id, ids[1]);
        let batch = Uuid::parse_str(&second.batch_id).unwrap();
        let mut taken = jobs::cancel_batch(&pool, batch).await.unwrap();
        taken.sort_by(|a, b| a.0.cmp(&b.0));
        let want = [(ids[1].clone(), JobStatus::Running), (ids[2].clone(), JobStatus::Queued)];
        assert_eq!(taken, want, "{}", store.backend);
        assert!(jobs::claim(&pool, Duration::from_secs(60), "test").await.unwrap().is_none());
    }
}
