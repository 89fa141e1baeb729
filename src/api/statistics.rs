//! `/v1/statistics`: aggregates over the [`ResultSummary`] of every done job in scope, with the
//! number of results behind every figure.

use crate::worker::runner::ResultSummary;
use serde::Serialize;
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// Bin edges of v_imp/v_esc: below escape speed, then the steps where LS12's regimes change.
pub const SPEED_EDGES: [f64; 6] = [0.0, 1.0, 1.5, 2.0, 3.0, f64::INFINITY];
/// Bin edges of the impact angle (°): near head-on, the most likely 45° band, grazing.
pub const ANGLE_EDGES: [f64; 5] = [0.0, 30.0, 45.0, 60.0, 90.0];
/// Bin edges of Q_R/Q'*_RD: half-decades, with LS12's super-catastrophic onset at 1.8.
pub const Q_EDGES: [f64; 10] = [0.0, 0.01, 0.03, 0.1, 0.3, 1.0, 1.8, 3.0, 10.0, f64::INFINITY];

/// Count, mean, median and quartiles (linear interpolation between order statistics);
/// null figures when the count is 0.
#[derive(Debug, Serialize, ToSchema, PartialEq)]
pub struct Quantiles {
    pub count: usize,
    pub mean: Option<f64>,
    pub median: Option<f64>,
    pub q1: Option<f64>,
    pub q3: Option<f64>,
}

impl Quantiles {
    pub fn of(mut xs: Vec<f64>) -> Self {
        xs.sort_by(f64::total_cmp);
        let n = xs.len();
        let at = |q: f64| {
            (n > 0).then(|| {
                let pos = q * (n - 1) as f64;
                let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
                xs[lo] + (xs[hi] - xs[lo]) * (pos - lo as f64)
            })
        };
        Self {
            count: n,
            mean: (n > 0).then(|| xs.iter().sum::<f64>() / n as f64),
            median: at(0.5),
            q1: at(0.25),
            q3: at(0.75),
        }
    }
}

/// A bin `[lower, upper)`; `upper` null for an open end.
#[derive(Clone, Debug, Serialize, ToSchema, PartialEq)]
pub struct Range {
    pub lower: f64,
    pub upper: Option<f64>,
}

fn ranges(edges: &[f64]) -> Vec<Range> {
    edges.windows(2).map(|w| Range { lower: w[0], upper: w[1].is_finite().then_some(w[1]) }).collect()
}

fn bin(edges: &[f64], x: f64) -> Option<usize> {
    // The last bin holds its upper edge (90° is grazing, not out of range).
    let last = edges.len() - 2;
    edges.windows(2).position(|w| x >= w[0] && x < w[1]).or((x == edges[last + 1]).then_some(last))
}

#[derive(Debug, Serialize, ToSchema)]
pub struct WaterBin {
    pub v_over_v_esc: Range,
    pub impact_angle_deg: Range,
    /// `water_retained_in_largest`: the water in the largest body that leaves over the
    /// water of both bodies.
    pub retained_in_largest: Quantiles,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct WaterRetention {
    /// Over every result with water.
    pub overall: Quantiles,
    pub bins: Vec<WaterBin>,
}

/// M_lr/M_tot in one bin of Q_R/Q'*_RD, measured beside LS12's prediction.
#[derive(Debug, Serialize, ToSchema)]
pub struct LargestFractionBin {
    pub q_r_over_q_star_rd: Range,
    pub measured: Quantiles,
    pub ls12: Quantiles,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Fragments {
    pub count: usize,
    pub mean: Option<f64>,
}

/// `GET /v1/statistics`.
#[derive(Debug, Serialize, ToSchema)]
pub struct Statistics {
    /// Done jobs in scope (each with a summary).
    pub results: usize,
    /// Jobs per outcome class, `no_contact` included.
    pub outcomes: BTreeMap<String, usize>,
    /// The summaries' `water_retained_in_largest` (results' `statistics.water.retained_in_largest`).
    pub water_retained_in_largest: WaterRetention,
    pub largest_fraction: Vec<LargestFractionBin>,
    pub fragments: Fragments,
    /// Stored summaries that could not be read or hold non-finite figures, left out of every
    /// figure above rather than failing the request (none are written today: a result whose
    /// summary is not finite is refused when it is made).
    pub unreadable: usize,
}

/// Aggregates the summaries.
pub fn aggregate(summaries: &[ResultSummary], no_contact: usize) -> Statistics {
    // Counted by class, then named (a handful of classes, so a list beats a map).
    let mut by_class: Vec<(impact::statistics::OutcomeClass, usize)> = Vec::new();
    for s in summaries {
        match by_class.iter_mut().find(|(c, _)| *c == s.outcome_class) {
            Some((_, n)) => *n += 1,
            None => by_class.push((s.outcome_class, 1)),
        }
    }
    let mut outcomes = BTreeMap::new();
    for (class, n) in by_class {
        let class = serde_json::to_value(class).expect("classes serialise");
        outcomes.insert(class.as_str().unwrap_or("unknown").to_owned(), n);
    }
    if no_contact > 0 {
        outcomes.insert("no_contact".to_owned(), no_contact);
    }

    let (n_speed, n_angle) = (SPEED_EDGES.len() - 1, ANGLE_EDGES.len() - 1);
    let mut water: Vec<Vec<f64>> = vec![Vec::new(); n_speed * n_angle];
    let mut all_water = Vec::new();
    for s in summaries {
        let Some(w) = s.water_retained_in_largest else { continue };
        all_water.push(w);
        if let (Some(i), Some(j)) = (bin(&SPEED_EDGES, s.v_over_v_esc), bin(&ANGLE_EDGES, s.impact_angle_deg))
        {
            water[i * n_angle + j].push(w);
        }
    }
    let speed_ranges = ranges(&SPEED_EDGES);
    let angle_ranges = ranges(&ANGLE_EDGES);
    let bins = water
        .into_iter()
        .enumerate()
        .map(|(k, xs)| WaterBin {
            v_over_v_esc: speed_ranges[k / n_angle].clone(),
            impact_angle_deg: angle_ranges[k % n_angle].clone(),
            retained_in_largest: Quantiles::of(xs),
        })
        .collect();

    let n_q = Q_EDGES.len() - 1;
    let mut measured: Vec<Vec<f64>> = vec![Vec::new(); n_q];
    let mut predicted: Vec<Vec<f64>> = vec![Vec::new(); n_q];
    for s in summaries {
        let Some(k) = s.q_r_over_q_star_rd.and_then(|q| bin(&Q_EDGES, q)) else { continue };
        measured[k].push(s.largest_fraction);
        if let Some(p) = s.ls12_largest_fraction {
            predicted[k].push(p);
        }
    }
    let largest_fraction = ranges(&Q_EDGES)
        .into_iter()
        .zip(measured.into_iter().zip(predicted))
        .map(|(range, (m, p))| LargestFractionBin {
            q_r_over_q_star_rd: range,
            measured: Quantiles::of(m),
            ls12: Quantiles::of(p),
        })
        .collect();

    let count = summaries.len();
    Statistics {
        unreadable: 0,
        results: count,
        outcomes,
        water_retained_in_largest: WaterRetention { overall: Quantiles::of(all_water), bins },
        largest_fraction,
        fragments: Fragments {
            count,
            mean: (count > 0)
                .then(|| summaries.iter().map(|s| s.fragments as f64).sum::<f64>() / count as f64),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartiles_interpolate_between_order_statistics() {
        let q = Quantiles::of(vec![4.0, 1.0, 3.0, 2.0]);
        assert_eq!(
            (q.count, q.mean, q.median, q.q1, q.q3),
            (4, Some(2.5), Some(2.5), Some(1.75), Some(3.25))
        );
        assert_eq!(Quantiles::of(vec![]).median, None);
    }

    #[test]
    fn the_last_bin_holds_its_upper_edge() {
        assert_eq!(bin(&ANGLE_EDGES, 90.0), Some(3));
        assert_eq!(bin(&ANGLE_EDGES, 45.0), Some(2));
        assert_eq!(bin(&SPEED_EDGES, 7.0), Some(4));
        assert_eq!(bin(&ANGLE_EDGES, 91.0), None);
    }
}
