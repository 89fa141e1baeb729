//! The `results` table: exactly one result per job (its primary key is the job), written in
//! the same transaction that marks the job done.

use super::{with_pool, Pool};
use serde::Deserialize;
use uuid::Uuid;

/// The stored result JSON of a job, as text.
pub async fn get(pool: &Pool, job: Uuid) -> sqlx::Result<Option<String>> {
    with_pool!(pool, p => {
        sqlx::query_scalar("SELECT result FROM results WHERE job_id = $1").bind(job.to_string()).fetch_optional(p).await
    })
}

pub async fn count(pool: &Pool) -> sqlx::Result<i64> {
    with_pool!(pool, p => sqlx::query_scalar("SELECT count(*) FROM results").fetch_one(p).await)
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

/// A result's `summary` figures, as `result_summaries` holds them for the statistics. The
/// store reads them from the result JSON itself (`/summary`, `/model`), so it needs nothing
/// from the workers.
#[derive(Clone, Debug, PartialEq, Deserialize)]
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
         water_retention, largest_fraction, q_r_over_q_star_rd, ls12_largest_fraction, fragments)
     VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10)";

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
/// The rows cross from the database as one row of comma-joined columns (`string_agg`, which
/// SQLite and PostgreSQL both have; every aggregate sees the rows in the same order, and only
/// the rows that have a summary: an absent figure of one is an empty entry): sqlx's SQLite
/// driver hands rows over one at a time at about a microsecond per value, so 100,000
/// summaries took a second as rows and take tens of milliseconds this way. Figures travel as
/// the database's text of a float: SQLite's 15 significant digits, PostgreSQL's shortest text
/// that reads back exactly.
pub async fn summaries(pool: &Pool, scope: &Scope) -> sqlx::Result<Summaries> {
    let row: ConcatenatedRow = with_pool!(pool, p => {
    let mut q = sqlx::QueryBuilder::new(
        "SELECT count(*) FILTER (WHERE j.status = 'no_contact'),
                count(*) FILTER (WHERE j.status = 'done' AND s.job_id IS NULL),
                string_agg(s.outcome_class, ','),
                string_agg(CAST(s.v_over_v_esc AS TEXT), ','),
                string_agg(CAST(s.impact_angle_deg AS TEXT), ','),
                string_agg(CASE WHEN s.job_id IS NOT NULL THEN coalesce(CAST(s.water_retention AS TEXT), '') END, ','),
                string_agg(CAST(s.largest_fraction AS TEXT), ','),
                string_agg(CASE WHEN s.job_id IS NOT NULL THEN coalesce(CAST(s.q_r_over_q_star_rd AS TEXT), '') END, ','),
                string_agg(CASE WHEN s.job_id IS NOT NULL THEN coalesce(CAST(s.ls12_largest_fraction AS TEXT), '') END, ','),
                string_agg(CAST(s.fragments AS TEXT), ',')
         FROM jobs j
         JOIN batches b ON b.id = j.batch_id
         LEFT JOIN result_summaries s ON s.job_id = j.id AND j.status = 'done'
         WHERE j.status IN ('done', 'no_contact')",
    );
    if let Some(batch) = scope.batch {
        q.push(" AND b.id = ").push_bind(batch.to_string());
    }
    if let Some(campaign) = &scope.campaign {
        q.push(" AND b.campaign = ").push_bind(campaign.clone());
    }
    if let Some(model) = &scope.answered_by {
        // A miss is answered by no model ("none"); a done job by the model its summary names.
        q.push(" AND (s.model = ").push_bind(model.clone());
        if model == "none" {
            q.push(" OR j.status = 'no_contact'");
        }
        q.push(")");
    }
    if let Some(owner) = &scope.owner {
        q.push(" AND b.owner = ").push_bind(owner.clone());
    }
    q.build_query_as().fetch_one(p).await?
    });
    let (no_contact, mut unreadable, classes, speeds, angles, water, largest, q_r, ls12, fragments) = row;
    // Each figure column as numbers: Some(None) an empty entry, None one that is no number.
    let figures = |column: &Option<String>| -> Vec<Option<Option<f64>>> {
        let Some(text) = column.as_deref() else { return Vec::new() };
        text.split(',')
            .map(|t| {
                if t.is_empty() {
                    Some(None)
                } else {
                    t.parse::<f64>().ok().filter(|x| x.is_finite()).map(Some)
                }
            })
            .collect()
    };
    let [speeds, angles, water, largest, q_r, ls12, fragments] =
        [&speeds, &angles, &water, &largest, &q_r, &ls12, &fragments].map(figures);
    let mut rows = Vec::new();
    for (k, outcome_class) in
        classes.as_deref().unwrap_or("").split(',').filter(|c| !c.is_empty()).enumerate()
    {
        let at = |column: &[Option<Option<f64>>]| column.get(k).copied().flatten();
        let required = |column: &[Option<Option<f64>>]| at(column).flatten();
        let row = (|| {
            let fragments = required(&fragments)?;
            Some(SummaryRow {
                outcome_class: outcome_class.to_owned(),
                v_over_v_esc: required(&speeds)?,
                impact_angle_deg: required(&angles)?,
                water_retention: at(&water)?,
                largest_fraction: required(&largest)?,
                q_r_over_q_star_rd: at(&q_r)?,
                ls12_largest_fraction: at(&ls12)?,
                fragments: (fragments >= 0.0 && fragments.fract() == 0.0).then_some(fragments as i64)?,
            })
        })();
        match row {
            Some(r) => rows.push(r),
            None => unreadable += 1,
        }
    }
    Ok(Summaries { rows, no_contact, unreadable })
}

/// The counts and the comma-joined columns of [`summaries`]' query.
type ConcatenatedRow = (
    i64,
    i64,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
);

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
    use super::SummaryRow;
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
}
