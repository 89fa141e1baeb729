//! The `results` table: exactly one result per job (its primary key is the job), written in
//! the same transaction that marks the job done.

use super::{with_pool, BeginWrite, Pool};
use serde::Deserialize;
use uuid::Uuid;

/// The stored result JSON of a job, as text.
pub async fn get(pool: &Pool, job: Uuid) -> sqlx::Result<Option<String>> {
    with_pool!(pool, p => {
        sqlx::query_scalar("SELECT result FROM results WHERE job_id = $1").bind(job.to_string()).fetch_optional(p).await
    })
}

/// Which results `/v1/statistics` aggregates.
#[derive(Clone, Debug, Default)]
pub struct Scope {
    pub batch: Option<Uuid>,
    pub campaign: Option<String>,
    /// The model that answered (the result's `/model`).
    pub answered_by: Option<String>,
    /// Only this caller's batches (`Caller::scope`).
    pub owner: Option<String>,
}

/// Writes the packed record of every summary row that has none (rows stored before the
/// records were, which SQL cannot write: `migrations/sqlite/20261220000001_summary_records.sql`),
/// in one transaction; returns how many. Run at every open: after the first it finds none.
pub async fn pack_missing(pool: &Pool) -> sqlx::Result<u64> {
    with_pool!(pool, p => {
        let mut tx = p.begin_write().await?;
        let rows: Vec<Unpacked> = sqlx::query_as(
            "SELECT job_id, outcome_class, v_over_v_esc, impact_angle_deg, water_retention, largest_fraction,
                    q_r_over_q_star_rd, ls12_largest_fraction, fragments
             FROM result_summaries WHERE packed IS NULL",
        )
        .fetch_all(&mut *tx)
        .await?;
        for Unpacked { job_id, row } in &rows {
            sqlx::query("UPDATE result_summaries SET packed = $1 WHERE job_id = $2")
                .bind(row.packed())
                .bind(job_id)
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
        Ok(rows.len() as u64)
    })
}

/// A summary row without its packed record, as [`pack_missing`] reads it.
#[derive(sqlx::FromRow)]
struct Unpacked {
    job_id: String,
    #[sqlx(flatten)]
    row: SummaryRow,
}

/// The bytes of one [`SummaryRow::packed`] record.
pub const PACKED_BYTES: usize = 56;

/// A result's `summary` figures, as `result_summaries` holds them for the statistics. The
/// store reads them from the result JSON itself (`/summary`, `/model`), so it needs nothing
/// from the workers.
#[derive(Clone, Debug, PartialEq, Deserialize, sqlx::FromRow)]
pub struct SummaryRow {
    pub outcome_class: String,
    pub v_over_v_esc: f64,
    pub impact_angle_deg: f64,
    /// The summary's `water_retained_in_largest` (`water_retention` before session 15).
    #[serde(rename = "water_retained_in_largest", alias = "water_retention")]
    pub water_retention: Option<f64>,
    pub largest_fraction: f64,
    pub q_r_over_q_star_rd: Option<f64>,
    pub ls12_largest_fraction: Option<f64>,
    pub fragments: i64,
}

impl SummaryRow {
    /// The row's figures as one fixed-width binary record (`result_summaries.packed`), which the
    /// statistics read: v/v_esc, the angle, the water retained, the largest fraction, Q_R/Q*_RD,
    /// LS12's largest fraction as little-endian f64 (an absent figure NaN: a stored figure is
    /// finite), then the fragments as a little-endian i64.
    pub fn packed(&self) -> Vec<u8> {
        let absent = |x: Option<f64>| x.unwrap_or(f64::NAN);
        let figures = [
            self.v_over_v_esc,
            self.impact_angle_deg,
            absent(self.water_retention),
            self.largest_fraction,
            absent(self.q_r_over_q_star_rd),
            absent(self.ls12_largest_fraction),
        ];
        let mut bytes: Vec<u8> = figures.iter().flat_map(|x| x.to_le_bytes()).collect();
        bytes.extend(self.fragments.to_le_bytes());
        bytes
    }

    /// A row from its class and [`packed`](Self::packed) figures; None for figures that are
    /// not a whole row (a required one absent or not finite, fragments negative).
    pub fn from_packed(outcome_class: &str, record: &[u8; PACKED_BYTES]) -> Option<Self> {
        let word = |k: usize| <[u8; 8]>::try_from(&record[8 * k..8 * k + 8]).expect("8 bytes");
        let figure = |k: usize| Some(f64::from_le_bytes(word(k))).filter(|x| x.is_finite());
        let optional = |k: usize| {
            let x = f64::from_le_bytes(word(k));
            if x.is_nan() {
                Some(None)
            } else {
                x.is_finite().then_some(Some(x))
            }
        };
        Some(SummaryRow {
            outcome_class: (!outcome_class.is_empty()).then(|| outcome_class.to_owned())?,
            v_over_v_esc: figure(0)?,
            impact_angle_deg: figure(1)?,
            water_retention: optional(2)?,
            largest_fraction: figure(3)?,
            q_r_over_q_star_rd: optional(4)?,
            ls12_largest_fraction: optional(5)?,
            fragments: Some(i64::from_le_bytes(word(6))).filter(|n| *n >= 0)?,
        })
    }

    /// The summary of a result, if it has one whose figures are all finite numbers.
    pub fn of(result: &serde_json::Value) -> Option<Self> {
        let row = Self::deserialize(result.get("summary")?).ok()?;
        let optional = [row.water_retention, row.q_r_over_q_star_rd, row.ls12_largest_fraction];
        let finite =
            [row.v_over_v_esc, row.impact_angle_deg, row.largest_fraction].iter().all(|x| x.is_finite())
                && optional.iter().flatten().all(|x| x.is_finite())
                && row.fragments >= 0;
        finite.then_some(row)
    }
}

/// The statement that writes a summary row (`SummaryRow::of`), bound by
/// [`insert_summary_row!`].
pub const INSERT_SUMMARY: &str =
    "INSERT INTO result_summaries (job_id, model, outcome_class, v_over_v_esc, impact_angle_deg,
         water_retention, largest_fraction, q_r_over_q_star_rd, ls12_largest_fraction, fragments, packed)
     VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11)";

/// `insert_summary_row!(tx, job, model, row)`: writes a done job's summary row in the
/// transaction `tx` (of either backend) that stores its result, with the model that answered;
/// a result without a readable summary gets none (the statistics count it `unreadable`).
/// Exported for the statistics benchmark, which fills a store with synthetic results.
#[macro_export]
macro_rules! insert_summary_row {
    ($tx:expr, $job:expr, $model:expr, $row:expr) => {{
        let row: &$crate::db::results::SummaryRow = $row;
        sqlx::query($crate::db::results::INSERT_SUMMARY)
            .bind($job)
            .bind($model)
            .bind(row.outcome_class.as_str())
            .bind(row.v_over_v_esc)
            .bind(row.impact_angle_deg)
            .bind(row.water_retention)
            .bind(row.largest_fraction)
            .bind(row.q_r_over_q_star_rd)
            .bind(row.ls12_largest_fraction)
            .bind(row.fragments)
            .bind(row.packed())
            .execute(&mut *$tx)
            .await
            .map(|_| ())
    }};
}
pub use crate::insert_summary_row;

/// What the statistics aggregate over a scope.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summaries {
    /// The summary of every done job in scope that has a readable one.
    pub rows: Vec<SummaryRow>,
    /// `no_contact` jobs in scope.
    pub no_contact: i64,
    /// Done jobs in scope whose result has no readable summary.
    pub unreadable: i64,
}

/// The summaries of the done jobs in scope, from `result_summaries` (numbers only: no result
/// JSON is read), and the counts of misses and of done jobs without a readable summary.
///
/// One statement (one snapshot, on either backend): the misses and the done jobs in scope,
/// counted from `jobs` (its status index) in two scalar subqueries, and over the summaries in
/// scope the classes joined with commas and the `packed` records joined into one byte string
/// (two aggregates of one scan, so they see the rows in the same order). Rows would cross one
/// at a time (sqlx's SQLite driver takes about a microsecond per value: a second for 100,000
/// summaries), and figures as text cost the database its float-to-text and the server a parse
/// of each; fixed-width records are copied. `jobs` and `batches` are joined only when the scope
/// needs them.
pub async fn summaries(pool: &Pool, scope: &Scope) -> sqlx::Result<Summaries> {
    let scoped = scope.campaign.is_some() || scope.owner.is_some();
    // SQLite's `string_agg` of blobs joins their bytes as text (the database is UTF-8, so they
    // are not converted), cast back to a blob; PostgreSQL has `string_agg` of `bytea`.
    let packed = match pool.dialect() {
        super::Dialect::Sqlite => "CAST(string_agg(s.packed, '') AS BLOB)",
        super::Dialect::Postgres => "string_agg(s.packed, ''::bytea)",
    };
    let (no_contact, done, classes, records): (i64, i64, Option<String>, Option<Vec<u8>>) = with_pool!(pool, p => {
        let mut q = sqlx::QueryBuilder::new("SELECT ");
        for status in ["no_contact", "done"] {
            q.push("(SELECT count(*) FROM jobs j");
            if scoped {
                q.push(" JOIN batches b ON b.id = j.batch_id");
            }
            q.push(" WHERE j.status = ").push_bind(status);
            push_scope(&mut q, scope);
            q.push("), ");
        }
        q.push(format!("string_agg(s.outcome_class, ','), {packed} FROM result_summaries s"));
        if scoped || scope.batch.is_some() {
            q.push(" JOIN jobs j ON j.id = s.job_id");
        }
        if scoped {
            q.push(" JOIN batches b ON b.id = j.batch_id");
        }
        q.push(" WHERE s.packed IS NOT NULL");
        push_scope(&mut q, scope);
        if let Some(model) = &scope.answered_by {
            q.push(" AND s.model = ").push_bind(model.clone());
        }
        q.build_query_as().fetch_one(p).await?
    });
    let classes: Vec<&str> = classes.as_deref().map_or_else(Vec::new, |c| c.split(',').collect());
    let records = records.unwrap_or_default();
    let mut rows = Vec::with_capacity(classes.len());
    let mut unreadable_rows = 0;
    if records.len() == classes.len() * PACKED_BYTES {
        for (class, record) in classes.iter().zip(records.chunks_exact(PACKED_BYTES)) {
            match SummaryRow::from_packed(class, record.try_into().expect("chunks of PACKED_BYTES")) {
                Some(r) => rows.push(r),
                None => unreadable_rows += 1,
            }
        }
    } else {
        // Records of another width than this server writes: none can be read.
        tracing::error!(
            classes = classes.len(),
            bytes = records.len(),
            "summary records of an unknown width"
        );
        unreadable_rows = classes.len() as i64;
    }
    // A miss is answered by no model ("none"); a done job by the model its summary names, so a
    // done job without one is in no model's scope.
    let (no_contact, unreadable) = match scope.answered_by.as_deref() {
        None => (no_contact, done - rows.len() as i64),
        Some(model) => (if model == "none" { no_contact } else { 0 }, unreadable_rows),
    };
    Ok(Summaries { rows, no_contact, unreadable })
}

/// The batch, campaign and owner conditions of a scope, on `j` (jobs) and `b` (batches).
fn push_scope<DB: sqlx::Database>(q: &mut sqlx::QueryBuilder<'_, DB>, scope: &Scope)
where
    for<'a> String: sqlx::Encode<'a, DB> + sqlx::Type<DB>,
{
    if let Some(batch) = scope.batch {
        q.push(" AND j.batch_id = ").push_bind(batch.to_string());
    }
    if let Some(campaign) = &scope.campaign {
        q.push(" AND b.campaign = ").push_bind(campaign.clone());
    }
    if let Some(owner) = &scope.owner {
        q.push(" AND b.owner = ").push_bind(owner.clone());
    }
}

/// One record's answer, for `GET /v1/results`: the batch's record at `idx`, the job that
/// answers it and that job's result (None until done).
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct RecordAnswer {
    pub batch_seq: i64,
    pub batch_id: String,
    pub idx: i64,
    pub job_id: String,
    pub encounter_id: String,
    pub status: String,
    pub error: Option<String>,
    pub result: Option<String>,
}

/// Which records `GET /v1/results` lists: one batch's, a campaign's, or all.
#[derive(Clone, Debug, Default)]
pub struct Listing {
    pub batch: Option<Uuid>,
    pub campaign: Option<String>,
    /// Only this caller's batches (`Caller::scope`).
    pub owner: Option<String>,
}

/// Up to `limit` answers in scope after `after` (a batch's sequence number and a record
/// index), in batch order and then record order.
pub async fn answers(
    pool: &Pool,
    scope: &Listing,
    after: Option<(i64, i64)>,
    limit: u32,
) -> sqlx::Result<Vec<RecordAnswer>> {
    with_pool!(pool, p => {
    let mut q = sqlx::QueryBuilder::new(
        "SELECT b.seq AS batch_seq, b.id AS batch_id, br.idx, j.id AS job_id, j.encounter_id, j.status,
                j.error, r.result
         FROM batch_records br
         JOIN batches b ON b.id = br.batch_id
         JOIN jobs j ON j.id = br.job_id
         LEFT JOIN results r ON r.job_id = j.id
         WHERE 1 = 1",
    );
    if let Some(batch) = scope.batch {
        q.push(" AND b.id = ").push_bind(batch.to_string());
    }
    if let Some(campaign) = &scope.campaign {
        q.push(" AND b.campaign = ").push_bind(campaign.clone());
    }
    if let Some(owner) = &scope.owner {
        q.push(" AND b.owner = ").push_bind(owner.clone());
    }
    if let Some((seq, idx)) = after {
        q.push(" AND (b.seq > ").push_bind(seq);
        q.push(" OR (b.seq = ").push_bind(seq).push(" AND br.idx > ").push_bind(idx).push("))");
    }
    q.push(" ORDER BY b.seq, br.idx LIMIT ").push_bind(i64::from(limit));
    q.build_query_as().fetch_all(p).await
    })
}

#[cfg(test)]
mod tests {
    use super::{SummaryRow, PACKED_BYTES};
    use serde_json::json;

    #[test]
    fn a_summary_row_needs_every_figure_a_finite_number() {
        let result = json!({"model": "sph", "summary": {
            "outcome_class": "merger", "v_over_v_esc": 1.2, "impact_angle_deg": 30.0,
            "water_retention": null, "largest_fraction": 0.9, "q_r_over_q_star_rd": 0.1,
            "ls12_largest_fraction": 0.95, "fragments": 3}});
        let row = SummaryRow::of(&result).expect("a whole summary");
        assert_eq!((row.outcome_class.as_str(), row.fragments, row.water_retention), ("merger", 3, None));
        for (field, hole) in
            [("v_over_v_esc", json!(null)), ("largest_fraction", json!("x")), ("fragments", json!(-1))]
        {
            let mut broken = result.clone();
            broken["summary"][field] = hole;
            assert_eq!(SummaryRow::of(&broken), None, "{field}");
        }
        assert_eq!(SummaryRow::of(&json!({"model": "none"})), None);
    }

    #[test]
    fn a_packed_summary_reads_back_as_the_same_row_exactly() {
        let row = SummaryRow {
            outcome_class: "hit_and_run".into(),
            v_over_v_esc: 0.1 + 0.2,
            impact_angle_deg: 45.0,
            water_retention: None,
            largest_fraction: 1e-300,
            q_r_over_q_star_rd: Some(123_456_789.123_456_79),
            ls12_largest_fraction: None,
            fragments: 0,
        };
        let record: [u8; PACKED_BYTES] = row.packed().try_into().expect("PACKED_BYTES long");
        assert_eq!(SummaryRow::from_packed("hit_and_run", &record), Some(row.clone()));
        let with = |k: usize, x: f64| {
            let mut r = record;
            r[8 * k..8 * k + 8].copy_from_slice(&x.to_le_bytes());
            r
        };
        // A required figure absent or infinite, an optional one infinite, negative fragments,
        // no class: not a row.
        for broken in [
            with(0, f64::NAN),
            with(3, f64::INFINITY),
            with(2, f64::NEG_INFINITY),
            with(6, f64::from_bits(u64::MAX)),
        ] {
            assert_eq!(SummaryRow::from_packed("hit_and_run", &broken), None);
        }
        assert_eq!(SummaryRow::from_packed("", &record), None);
    }
}
