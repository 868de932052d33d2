//! Paired statistics for `summary.md`: the mean of paired differences with a 95% confidence
//! interval from Student's t distribution, counts of better / equal / worse, and Wilcoxon's
//! signed-rank test. Written here (no statistics crate): the t distribution for whole degrees
//! of freedom has a closed form (Abramowitz and Stegun 26.7.3 and 26.7.4), and the normal tail
//! is `erfc`, a series below 2 and a continued fraction above.
//!
//! The same per unit (a graph): each unit's mean difference, kept exact as a sum over a count
//! ([`ExactMean`]), then over the units a percentile bootstrap interval ([`bootstrap_ci`], a
//! fixed-seed generator, so the same every time) and the signed-rank test of the means
//! ([`paired_by_unit`]); the share of a gap closed ([`gap_closed`]); and Benjamini and
//! Hochberg's adjusted p values ([`benjamini_hochberg`]).
//!
//! Also the descriptive helpers every report uses ([`mean_sd`], [`median`]).
//!
//! Differences are fixed-point integers (10^6 units per cost unit, as costs are), so "equal"
//! and the ties of the signed-rank test are exact, for the means of units too (compared as
//! fractions).

use std::cmp::Ordering;
use std::collections::BTreeMap;
use tcgre::splitmix::SplitMix64;

/// Mean and sample standard deviation (0 for a single value); `None` for no values.
pub fn mean_sd(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() == 1 {
        return Some((mean, 0.0));
    }
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    Some((mean, var.sqrt()))
}

/// The median (the upper one of an even count), sorting `values`; NaN for none.
pub fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f64::NAN)
}

/// `P(|T| < t)` for Student's t with `df` (at least 1) degrees of freedom.
pub fn t_central(t: f64, df: u64) -> f64 {
    assert!(df >= 1, "t distribution needs at least 1 degree of freedom");
    let theta = (t.abs() / (df as f64).sqrt()).atan();
    let (sin, cos) = theta.sin_cos();
    let cos2 = cos * cos;
    // The series has df/2 terms; they shrink at least geometrically once past the first few.
    let series = |first: u64, last: u64, ratio: &dyn Fn(u64) -> f64| {
        let (mut term, mut sum) = (1.0f64, 1.0f64);
        for k in first..=last {
            term *= cos2 * ratio(k);
            sum += term;
            if term < sum * 1e-17 {
                break;
            }
        }
        sum
    };
    if df % 2 == 1 {
        // (2/pi) (theta + sin cos (1 + 2/3 cos^2 + 2*4/(3*5) cos^4 + ... to cos^(df-3)))
        let sum = if df >= 3 { series(1, (df - 3) / 2, &|k| (2 * k) as f64 / (2 * k + 1) as f64) } else { 0.0 };
        (2.0 / std::f64::consts::PI * (theta + sin * cos * sum)).min(1.0)
    } else {
        // sin (1 + 1/2 cos^2 + 1*3/(2*4) cos^4 + ... to cos^(df-2))
        let sum = series(1, (df - 2) / 2, &|k| (2 * k - 1) as f64 / (2 * k) as f64);
        (sin * sum).min(1.0)
    }
}

/// The two-sided critical value: the `t` with `P(|T| < t) = level` (0 < level < 1), e.g. 2.262
/// for `level` 0.95 and 9 degrees of freedom.
pub fn t_critical(level: f64, df: u64) -> f64 {
    assert!(level > 0.0 && level < 1.0, "level must be in (0, 1)");
    // Bisection on theta = atan(t / sqrt(df)) in (0, pi/2), where P(|T| < t) is increasing.
    let (mut lo, mut hi) = (0.0f64, std::f64::consts::FRAC_PI_2);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if t_central((df as f64).sqrt() * mid.tan(), df) < level {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (df as f64).sqrt() * (0.5 * (lo + hi)).tan()
}

/// The complementary error function.
pub fn erfc(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.0 {
        // erf(x) = 2/sqrt(pi) sum (-1)^n x^(2n+1) / (n! (2n+1))
        let (mut power, mut sum) = (x, x);
        for n in 1..200 {
            power *= -x * x / n as f64;
            let term = power / (2 * n + 1) as f64;
            sum += term;
            if term.abs() < 1e-17 * sum.abs() {
                break;
            }
        }
        return 1.0 - 2.0 / std::f64::consts::PI.sqrt() * sum;
    }
    if x > 27.0 {
        return 0.0;
    }
    // erfc(x) = exp(-x^2)/sqrt(pi) / (x + (1/2)/(x + 1/(x + (3/2)/(x + 2/(x + ...))))),
    // evaluated by the modified Lentz method.
    let tiny = 1e-300;
    let mut f = x;
    let (mut c, mut d) = (x, 0.0f64);
    for i in 1..1000 {
        let a = i as f64 / 2.0;
        d = x + a * d;
        if d.abs() < tiny {
            d = tiny;
        }
        d = 1.0 / d;
        c = x + a / c;
        if c.abs() < tiny {
            c = tiny;
        }
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (-x * x).exp() / std::f64::consts::PI.sqrt() / f
}

/// Most non-zero differences for which the signed-rank test uses its exact distribution.
pub const WILCOXON_EXACT_MAX: usize = 50;

/// Wilcoxon's signed-rank test, two-sided.
#[derive(Clone, Debug, PartialEq)]
pub struct Wilcoxon {
    /// Non-zero differences (zeros are dropped).
    pub n: usize,
    /// Sum of the ranks of the positive differences (ties of |d| get their average rank).
    pub w_plus: f64,
    pub p: f64,
    /// Whether `p` is from the exact distribution (else the normal approximation).
    pub exact: bool,
}

/// A mean kept exact: the sum of fixed-point values (micro-units) over their count (at least
/// 1), so two means are equal only when they are, and compare without rounding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExactMean {
    pub sum: i128,
    pub count: u64,
}

impl ExactMean {
    /// A single value.
    pub fn of(value: i64) -> ExactMean {
        ExactMean { sum: value.into(), count: 1 }
    }

    /// The mean in cost units.
    pub fn cost(&self) -> f64 {
        self.sum as f64 / self.count.max(1) as f64 / tcgre::COST_SCALE as f64
    }

    /// Orders the absolute values: `|a/m|` against `|b/n|` as `|a| n` against `|b| m`.
    fn cmp_magnitude(&self, other: &ExactMean) -> Ordering {
        let scaled = |m: &ExactMean, by: &ExactMean| m.sum.unsigned_abs() * u128::from(by.count);
        scaled(self, other).cmp(&scaled(other, self))
    }
}

/// The means of the values of each unit, `(unit, value)` in any order; in the order of the
/// units.
pub fn unit_means(values: impl IntoIterator<Item = (u64, i64)>) -> Vec<ExactMean> {
    let mut units: BTreeMap<u64, ExactMean> = BTreeMap::new();
    for (unit, value) in values {
        let mean = units.entry(unit).or_insert(ExactMean { sum: 0, count: 0 });
        mean.sum += i128::from(value);
        mean.count += 1;
    }
    units.into_values().collect()
}

/// The signed-rank test of `diffs`: zeros dropped, average ranks for tied absolute values;
/// for up to [`WILCOXON_EXACT_MAX`] non-zero differences the exact distribution of W+ under the
/// null hypothesis (every sign equally likely, given these ranks, so it is exact with ties too),
/// above that the normal approximation with the tie correction of the variance and a
/// continuity correction of 1/2. `None` when every difference is zero.
pub fn wilcoxon(diffs: &[i64]) -> Option<Wilcoxon> {
    wilcoxon_means(&diffs.iter().map(|&d| ExactMean::of(d)).collect::<Vec<_>>())
}

/// [`wilcoxon`] of means (a unit's mean difference each): ranked and tied exactly, as
/// fractions.
pub fn wilcoxon_means(means: &[ExactMean]) -> Option<Wilcoxon> {
    let mut nonzero: Vec<ExactMean> = means.iter().copied().filter(|m| m.sum != 0).collect();
    if nonzero.is_empty() {
        return None;
    }
    nonzero.sort_by(ExactMean::cmp_magnitude);
    let n = nonzero.len();
    // Doubled ranks: a tie group at sorted positions i..=j (0-based) has average rank
    // (i + j + 2) / 2, so twice the rank is a whole number.
    let mut doubled = vec![0u64; n];
    let mut tie_term = 0.0f64;
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && nonzero[j + 1].cmp_magnitude(&nonzero[i]) == Ordering::Equal {
            j += 1;
        }
        for r in &mut doubled[i..=j] {
            *r = (i + j + 2) as u64;
        }
        let t = (j - i + 1) as f64;
        tie_term += t * t * t - t;
        i = j + 1;
    }
    let w2: u64 = nonzero.iter().zip(&doubled).filter(|(d, _)| d.sum > 0).map(|(_, r)| r).sum();
    let w_plus = w2 as f64 / 2.0;
    let nf = n as f64;
    if n <= WILCOXON_EXACT_MAX {
        // Distribution of the doubled sum over the 2^n equally likely sign patterns.
        let total: u64 = doubled.iter().sum();
        let mut prob = vec![0.0f64; total as usize + 1];
        prob[0] = 1.0;
        let mut reach = 0usize;
        for &r in &doubled {
            let r = r as usize;
            reach += r;
            for s in (0..=reach).rev() {
                let with = if s >= r { prob[s - r] } else { 0.0 };
                prob[s] = 0.5 * (prob[s] + with);
            }
        }
        let w2 = w2 as usize;
        let lower: f64 = prob[..=w2].iter().sum();
        let upper: f64 = prob[w2..].iter().sum();
        let p = (2.0 * lower.min(upper)).min(1.0);
        return Some(Wilcoxon { n, w_plus, p, exact: true });
    }
    let mean = nf * (nf + 1.0) / 4.0;
    let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie_term / 48.0;
    let z = ((w_plus - mean).abs() - 0.5).max(0.0) / var.sqrt();
    let p = erfc(z / std::f64::consts::SQRT_2).min(1.0);
    Some(Wilcoxon { n, w_plus, p, exact: false })
}

/// A paired comparison: differences `algo - reference` over matched runs, in micro-units.
#[derive(Clone, Debug, PartialEq)]
pub struct Paired {
    pub pairs: usize,
    /// Mean difference in cost units.
    pub mean: f64,
    /// The 95% confidence interval of the mean difference (t distribution, `pairs - 1`
    /// degrees of freedom); `None` for a single pair.
    pub ci: Option<(f64, f64)>,
    /// Pairs where the algorithm cost strictly less than the reference, exactly as much, more.
    pub better: usize,
    pub equal: usize,
    pub worse: usize,
    /// `None` when every difference is zero.
    pub wilcoxon: Option<Wilcoxon>,
}

/// The paired comparison of `diffs` (algorithm minus reference, micro-units); `None` for no pairs.
pub fn paired(diffs: &[i64]) -> Option<Paired> {
    if diffs.is_empty() {
        return None;
    }
    let n = diffs.len();
    let values: Vec<f64> = diffs.iter().map(|&d| tcgre::cost_to_f64(d)).collect();
    let (mean, sd) = mean_sd(&values).expect("not empty");
    let ci = (n >= 2).then(|| {
        let half = t_critical(0.95, n as u64 - 1) * sd / (n as f64).sqrt();
        (mean - half, mean + half)
    });
    let [better, equal, worse] = signs(diffs.iter().map(|&d| i128::from(d)));
    Some(Paired { pairs: n, mean, ci, better, equal, worse, wilcoxon: wilcoxon(diffs) })
}

/// How many of `values` are negative, zero and positive.
fn signs(values: impl Iterator<Item = i128>) -> [usize; 3] {
    let mut counts = [0; 3];
    for v in values {
        counts[(v.signum() + 1) as usize] += 1;
    }
    counts
}

/// A paired comparison per unit (a graph): over the units' mean differences `algo - reference`.
#[derive(Clone, Debug, PartialEq)]
pub struct ByUnit {
    pub units: usize,
    /// The pairs of all units.
    pub pairs: u64,
    /// The mean over the units of their mean differences, in cost units.
    pub mean: f64,
    /// The 95% bootstrap interval of `mean` over the units ([`bootstrap_ci`]); `None` for a
    /// single unit.
    pub ci: Option<(f64, f64)>,
    /// Units whose mean difference is negative, exactly zero, positive.
    pub better: usize,
    pub equal: usize,
    pub worse: usize,
    /// The signed-rank test of the units' means ([`wilcoxon_means`]); `None` when every mean
    /// is zero.
    pub wilcoxon: Option<Wilcoxon>,
}

/// The paired comparison of the units' mean differences `means`; `None` for no units.
pub fn paired_by_unit(means: &[ExactMean]) -> Option<ByUnit> {
    if means.is_empty() {
        return None;
    }
    let values: Vec<f64> = means.iter().map(ExactMean::cost).collect();
    let mean_of = |units: &[usize]| units.iter().map(|&u| values[u]).sum::<f64>() / units.len() as f64;
    let all: Vec<usize> = (0..values.len()).collect();
    let [better, equal, worse] = signs(means.iter().map(|m| m.sum));
    Some(ByUnit {
        units: means.len(),
        pairs: means.iter().map(|m| m.count).sum(),
        mean: mean_of(&all),
        ci: bootstrap_ci(values.len(), |units| Some(mean_of(units))),
        better,
        equal,
        worse,
        wilcoxon: wilcoxon_means(means),
    })
}

/// Resamples of a bootstrap.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// The seed of every bootstrap: the same resamples, so the same interval, every time.
const BOOTSTRAP_SEED: u64 = 0x6870_722d_7374_6174;

/// The 95% percentile bootstrap interval of `statistic` over `units` units:
/// [`BOOTSTRAP_RESAMPLES`] resamples of the units with replacement, each handed to `statistic`
/// as the indices of its units, drawn from `SplitMix64` with a fixed seed; the interval runs
/// from the 251st smallest to the 251st largest of the resamples' values (2.5% of them below
/// it, 2.5% above). `None` for fewer than 2 units, or when `statistic` has no value for a
/// resample.
pub fn bootstrap_ci(units: usize, statistic: impl Fn(&[usize]) -> Option<f64>) -> Option<(f64, f64)> {
    if units < 2 {
        return None;
    }
    let mut rng = SplitMix64(BOOTSTRAP_SEED);
    let mut resample = vec![0; units];
    let mut values = Vec::with_capacity(BOOTSTRAP_RESAMPLES);
    for _ in 0..BOOTSTRAP_RESAMPLES {
        for unit in &mut resample {
            *unit = rng.below(units);
        }
        values.push(statistic(&resample)?);
    }
    values.sort_by(f64::total_cmp);
    let tail = BOOTSTRAP_RESAMPLES / 40;
    Some((values[tail], values[BOOTSTRAP_RESAMPLES - 1 - tail]))
}

/// The share of the gap between a reference and the oracle that an algorithm closes,
/// `(reference - algorithm) / (reference - oracle)` on mean cost: 1 at the oracle's cost, 0 at
/// the reference's, negative above it.
#[derive(Clone, Debug, PartialEq)]
pub struct GapClosed {
    pub units: usize,
    pub runs: usize,
    /// The mean gap `reference - oracle` over the runs, in cost units.
    pub gap: f64,
    /// The share on the means over the runs; `None` when the gap is not positive.
    pub pooled: Option<f64>,
    /// The share on the means over the units of the units' means; `None` when that gap is not
    /// positive.
    pub per_unit: Option<f64>,
    /// The 95% bootstrap interval of `per_unit` over the units ([`bootstrap_ci`], each
    /// resample's share of its own means); `None` without `per_unit`, for a single unit, or
    /// when the gap of a resample is not positive.
    pub ci: Option<(f64, f64)>,
}

/// The gap closed over `runs`: `(unit, reference - algorithm, reference - oracle)` of runs
/// (micro-units) of the same setting and graph; `None` for no runs.
pub fn gap_closed(runs: &[(u64, i64, i64)]) -> Option<GapClosed> {
    if runs.is_empty() {
        return None;
    }
    let sum = |part: fn(&(u64, i64, i64)) -> i64| runs.iter().map(|r| i128::from(part(r))).sum::<i128>();
    let (closed_sum, gap_sum) = (sum(|r| r.1), sum(|r| r.2));
    let costs = |means: Vec<ExactMean>| means.iter().map(ExactMean::cost).collect::<Vec<f64>>();
    let closed = costs(unit_means(runs.iter().map(|&(u, c, _)| (u, c))));
    let gap = costs(unit_means(runs.iter().map(|&(u, _, g)| (u, g))));
    let share = |units: &[usize]| {
        let total: f64 = units.iter().map(|&u| gap[u]).sum();
        (total > 0.0).then(|| units.iter().map(|&u| closed[u]).sum::<f64>() / total)
    };
    let per_unit = share(&(0..gap.len()).collect::<Vec<_>>());
    Some(GapClosed {
        units: gap.len(),
        runs: runs.len(),
        gap: gap_sum as f64 / runs.len() as f64 / tcgre::COST_SCALE as f64,
        pooled: (gap_sum > 0).then(|| closed_sum as f64 / gap_sum as f64),
        per_unit,
        ci: per_unit.and_then(|_| bootstrap_ci(gap.len(), share)),
    })
}

/// Benjamini and Hochberg's adjusted p values (q) of a family of tests, in the order of `p`:
/// with the `m` p values sorted increasingly, `q` of the `i`-th (from 1) is the least over
/// `j >= i` of `m p_(j) / j`, at most 1. So q never decreases with p, tied p values share
/// their q, and the tests with `q < alpha` are the ones the step-up procedure rejects at a
/// false discovery rate of `alpha` (for independent or positively dependent tests).
pub fn benjamini_hochberg(p: &[f64]) -> Vec<f64> {
    let m = p.len() as f64;
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut q = vec![1.0; p.len()];
    let mut least = 1.0f64;
    for (rank, &i) in order.iter().enumerate().rev() {
        // m / rank is at least 1 when rounded too, so q is never below p.
        least = least.min(p[i] * (m / (rank + 1) as f64));
        q[i] = least;
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-300)
    }

    #[test]
    fn t_critical_values_match_the_tables_and_the_closed_forms() {
        // df 1: t = tan(0.475 pi); df 2: t = (2p - 1) / sqrt(2 p (1 - p)) with p = 0.975.
        let df1 = (0.475 * std::f64::consts::PI).tan();
        assert!(close(t_critical(0.95, 1), df1, 1e-12), "{}", t_critical(0.95, 1));
        let df2 = 0.95 / (2.0f64 * 0.975 * 0.025).sqrt();
        assert!(close(t_critical(0.95, 2), df2, 1e-12), "{}", t_critical(0.95, 2));
        // Textbook table values (two-sided 95%), to the tables' 3 decimals.
        for (df, table) in
            [(3, 3.182), (4, 2.776), (5, 2.571), (9, 2.262), (10, 2.228), (29, 2.045), (30, 2.042), (120, 1.980)]
        {
            let t = t_critical(0.95, df);
            assert!((t - table).abs() < 5e-4, "df {df}: {t} against {table}");
        }
        // Far out it is the normal's 1.959964.
        assert!((t_critical(0.95, 1_000_000) - 1.959964).abs() < 1e-5);
        // 99%, df 9: 3.250.
        assert!((t_critical(0.99, 9) - 3.250).abs() < 5e-4);
    }

    #[test]
    fn the_t_distribution_at_known_points() {
        // df 1 is Cauchy: P(|T| < 1) = 1/2. df 2: P(|T| < t) = t / sqrt(2 + t^2).
        assert!(close(t_central(1.0, 1), 0.5, 1e-14));
        assert!(close(t_central(3.0, 2), 3.0 / 11.0f64.sqrt(), 1e-14));
        assert_eq!(t_central(0.0, 7), 0.0);
        assert!(t_central(1e9, 7) <= 1.0);
    }

    #[test]
    fn erfc_matches_known_values() {
        // From Python's math.erfc.
        for (x, expected) in [
            (0.0, 1.0),
            (0.5, 0.4795001221869535),
            (1.0, 0.15729920705028513),
            (1.959963984540054 / std::f64::consts::SQRT_2, 0.05),
            (1.9999, 0.004679802092970608),
            (2.0, 0.004677734981047265),
            (3.0, 2.2090496998585438e-05),
            (5.0, 1.5374597944280351e-12),
            (-1.0, 1.842700792949715),
        ] {
            assert!(close(erfc(x), expected, 1e-12), "erfc({x}) = {} against {expected}", erfc(x));
        }
    }

    #[test]
    fn wilcoxon_exact_on_darwin_s_maize_data() {
        // Fisher's example (Darwin's cross- and self-fertilised Zea mays, differences in eighths
        // of an inch): W- = 10 + 14 = 24, two-sided exact p = 2 * 676 / 2^15 = 0.041259765625
        // (R's wilcox.test and scipy agree).
        let d = [6, 8, 14, 16, 23, 24, 28, 29, 41, -48, 49, 56, 60, -67, 75];
        let w = wilcoxon(&d).unwrap();
        assert_eq!((w.n, w.w_plus, w.exact), (15, 96.0, true));
        assert!(close(w.p, 1352.0 / 32768.0, 1e-12), "{}", w.p);
        // The sign of every difference flipped gives the same two-sided p.
        let flipped: Vec<i64> = d.iter().map(|x| -x).collect();
        assert!(close(wilcoxon(&flipped).unwrap().p, w.p, 1e-12));
    }

    #[test]
    fn wilcoxon_drops_zeros_and_averages_tied_ranks() {
        // 0 dropped; |d| = 1, 2, 2, 3 have ranks 1, 2.5, 2.5, 4; W+ = 1 + 2.5 + 4 = 7.5. Of the 16
        // sign patterns, 4 have W+ >= 7.5 (1 + 2.5 + 4 twice, 2.5 + 2.5 + 4, all four), so the
        // two-sided p is 2 * 4/16 = 0.5.
        let w = wilcoxon(&[1, -2, 0, 2, 3]).unwrap();
        assert_eq!((w.n, w.w_plus), (4, 7.5));
        assert!(close(w.p, 0.5, 1e-12), "{}", w.p);
        assert_eq!(wilcoxon(&[0, 0, 0]), None);
        // One difference: p = 2 * 1/2 = 1.
        assert_eq!(wilcoxon(&[5]).unwrap().p, 1.0);
        // Six of the same sign, no ties: p = 2 / 64.
        assert!(close(wilcoxon(&[-1, -2, -3, -4, -5, -6]).unwrap().p, 2.0 / 64.0, 1e-12));
    }

    #[test]
    fn wilcoxon_normal_approximation_with_ties_and_continuity() {
        // 60 values 1..=60, negative when divisible by 3, each twice (120 differences, 60 ties
        // of two). Checked in Python: W+ = 4760, mean 3630, variance 146410 - 60 * 6 / 48,
        // z = (1130 - 0.5) / sqrt(146402.5) = 2.95809, p = erfc(z / sqrt 2) = 0.0030955.
        let mut d = Vec::new();
        for k in 1..=60i64 {
            let sign = if k % 3 == 0 { -1 } else { 1 };
            d.push(sign * k);
            d.push(sign * k);
        }
        let w = wilcoxon(&d).unwrap();
        assert_eq!((w.n, w.exact), (120, false));
        let n = 120.0f64;
        let expected_w: f64 = (1..=60).filter(|k| k % 3 != 0).map(|k| 2.0 * (2 * k) as f64 - 1.0).sum();
        assert_eq!(w.w_plus, expected_w);
        let var = n * (n + 1.0) * (2.0 * n + 1.0) / 24.0 - 60.0 * 6.0 / 48.0;
        let z = ((expected_w - n * (n + 1.0) / 4.0).abs() - 0.5) / var.sqrt();
        assert!(close(w.p, erfc(z / std::f64::consts::SQRT_2), 1e-12));
        assert_eq!(w.w_plus, 4760.0);
        assert!(close(w.p, 0.0030955300685360427, 1e-9), "{}", w.p);
    }

    #[test]
    fn wilcoxon_exact_at_the_largest_exact_size() {
        // 1..=50, negative when divisible by 4: W+ = 963; the exact two-sided p from the integer
        // counts of all 2^50 sign patterns (computed in Python) is 0.0013303578723942167 (the
        // normal approximation would say 0.00171).
        let d: Vec<i64> = (1..=50).map(|k| if k % 4 == 0 { -k } else { k }).collect();
        let w = wilcoxon(&d).unwrap();
        assert_eq!((w.n, w.w_plus, w.exact), (WILCOXON_EXACT_MAX, 963.0, true));
        assert!(close(w.p, 0.0013303578723942167, 1e-9), "{}", w.p);
        let mut more = d.clone();
        more.push(51);
        assert!(!wilcoxon(&more).unwrap().exact, "51 non-zero differences use the normal approximation");
    }

    #[test]
    fn paired_counts_ties_and_gives_the_t_interval() {
        // Differences 1, 2, 3, 0, -1 (cost units): mean 1, sd sqrt(2.5), t(0.975, 4) = 2.776445.
        let d: Vec<i64> = [1, 2, 3, 0, -1].iter().map(|x| x * 1_000_000).collect();
        let p = paired(&d).unwrap();
        assert_eq!((p.pairs, p.better, p.equal, p.worse), (5, 1, 1, 3));
        assert!(close(p.mean, 1.0, 1e-12));
        let half = 2.7764451051977987 * 2.5f64.sqrt() / 5.0f64.sqrt();
        let (lo, hi) = p.ci.unwrap();
        assert!(close(lo, 1.0 - half, 1e-9) && close(hi, 1.0 + half, 1e-9), "{lo} {hi}");
        assert!(p.wilcoxon.is_some());
        let one = paired(&[3]).unwrap();
        assert_eq!(one.ci, None);
        assert_eq!(paired(&[]), None);
        let same = paired(&[0, 0]).unwrap();
        assert_eq!((same.equal, same.ci, same.wilcoxon), (2, Some((0.0, 0.0)), None));
    }

    fn mean(sum: i128, count: u64) -> ExactMean {
        ExactMean { sum, count }
    }

    #[test]
    fn unit_means_sum_each_unit_in_the_order_of_the_units() {
        let means = unit_means([(3, 5), (1, 2), (3, -1), (1, 2), (2, 0), (1, -7)]);
        assert_eq!(means, vec![mean(-3, 3), mean(0, 1), mean(4, 2)]);
        assert!(close(means[2].cost(), 2e-6, 1e-12));
        assert!(unit_means([]).is_empty());
    }

    #[test]
    fn wilcoxon_of_fractional_means_ties_and_ranks_them_exactly() {
        // Means 1/3, -2/6, 5/2, 7/3, 4, 9/4 and 0 (dropped): 1/3 and 2/6 tie (ranks 1.5), then
        // 9/4 < 7/3 < 5/2 < 4 (ranks 3 to 6). W+ = 1.5 + 5 + 4 + 6 + 3 = 19.5; of the 64 sign
        // patterns 3 have W+ >= 19.5, so p = 2 * 3/64 (counted with fractions in Python).
        let means = [mean(1, 3), mean(-2, 6), mean(5, 2), mean(7, 3), mean(4, 1), mean(9, 4), mean(0, 2)];
        let w = wilcoxon_means(&means).unwrap();
        assert_eq!((w.n, w.w_plus, w.exact), (6, 19.5, true));
        assert!(close(w.p, 3.0 / 32.0, 1e-12), "{}", w.p);
        // Without 9/4 and with -7/3: W+ = 1.5 + 4 + 5 = 10.5, p = 2 * 8/32.
        let w = wilcoxon_means(&[mean(1, 3), mean(-2, 6), mean(5, 2), mean(-7, 3), mean(4, 1)]).unwrap();
        assert_eq!(w.w_plus, 10.5);
        assert!(close(w.p, 0.5, 1e-12), "{}", w.p);
        // Means that floating point cannot tell apart (2^53 + 1 and 2^53) are not tied.
        let big = 1i128 << 53;
        assert_eq!((big as f64 + 1.0), big as f64);
        assert_eq!(wilcoxon_means(&[mean(big + 1, 1), mean(-big, 1)]).unwrap().w_plus, 2.0);
        assert_eq!(wilcoxon_means(&[mean(0, 3), mean(0, 1)]), None);
    }

    #[test]
    fn the_bootstrap_is_the_same_every_time_and_brackets_the_mean() {
        let means: Vec<ExactMean> = [1, 2, 3, 4, 10].iter().map(|&c| mean(c * 1_000_000, 1)).collect();
        let first = paired_by_unit(&means).unwrap();
        assert_eq!(first, paired_by_unit(&means).unwrap());
        let (lo, hi) = first.ci.unwrap();
        assert!(close(first.mean, 4.0, 1e-12));
        assert!(1.0 < lo && lo < 4.0 && 4.0 < hi && hi < 10.0, "{lo} {hi}");
        // 0..=99: the mean's bootstrap standard error is sd * sqrt(99/100) / 10 = 2.872, so the
        // interval is about 49.5 -+ 1.96 * 2.872 = [43.87, 55.13].
        let (lo, hi) = bootstrap_ci(100, |units| Some(units.iter().sum::<usize>() as f64 / 100.0)).unwrap();
        assert!((lo - 43.87).abs() < 0.6 && (hi - 55.13).abs() < 0.6, "{lo} {hi}");
        // Two units: a resample is both of one unit (a quarter each) or one of each, so the
        // interval runs from the smaller mean to the larger.
        let two = paired_by_unit(&[mean(1_000_000, 2), mean(-3_000_000, 1)]).unwrap();
        assert_eq!(two.ci, Some((-3.0, 0.5)));
        assert!(close(two.mean, -1.25, 1e-12));
        assert_eq!((two.units, two.pairs, two.better, two.equal, two.worse), (2, 3, 1, 0, 1));
        // One unit: no interval; a statistic without a value: none.
        assert_eq!(paired_by_unit(&[mean(5, 1)]).unwrap().ci, None);
        assert_eq!(bootstrap_ci(3, |units| (units[0] != 2).then_some(1.0)), None);
        assert_eq!(paired_by_unit(&[]), None);
        let same = paired_by_unit(&[mean(0, 1), mean(0, 4)]).unwrap();
        assert_eq!((same.ci, same.equal, same.wilcoxon), (Some((0.0, 0.0)), 2, None));
    }

    #[test]
    fn gap_closed_on_a_hand_made_set() {
        // Graph 1: closed 1 and 0 of gaps 2 and 2; graph 2: closed 3 of 4. Pooled 4/8; per
        // graph (0.5 + 3) / (2 + 4); resamples of one graph give 0.25 and 0.75.
        let m = 1_000_000;
        let g = gap_closed(&[(1, m, 2 * m), (1, 0, 2 * m), (2, 3 * m, 4 * m)]).unwrap();
        assert_eq!((g.units, g.runs), (2, 3));
        assert!(close(g.gap, 8.0 / 3.0, 1e-12));
        assert_eq!(g.pooled, Some(0.5));
        assert!(close(g.per_unit.unwrap(), 3.5 / 6.0, 1e-12));
        let (lo, hi) = g.ci.unwrap();
        assert!(close(lo, 0.25, 1e-12) && close(hi, 0.75, 1e-12), "{lo} {hi}");
        // No gap, a negative one: no share.
        let none = gap_closed(&[(1, m, 0), (2, -m, 0)]).unwrap();
        assert_eq!((none.pooled, none.per_unit, none.ci, none.gap), (None, None, None, 0.0));
        assert_eq!(gap_closed(&[(1, 0, -m)]).unwrap().pooled, None);
        // A positive gap, but not in every resample (graph 2 alone): no interval.
        let mixed = gap_closed(&[(1, 0, 3 * m), (2, 0, -m)]).unwrap();
        assert_eq!((mixed.pooled, mixed.per_unit, mixed.ci), (Some(0.0), Some(0.0), None));
        assert_eq!(gap_closed(&[]), None);
    }

    #[test]
    fn benjamini_hochberg_against_hand_computed_q() {
        let check = |p: &[f64], q: &[f64]| {
            let got = benjamini_hochberg(p);
            assert_eq!(got.len(), q.len());
            assert!(got.iter().zip(q).all(|(g, q)| close(*g, *q, 1e-12)), "{p:?}: {got:?} against {q:?}");
        };
        // Sorted 0.005, 0.01, 0.03, 0.04, 0.5: 5p/rank = 0.025, 0.025, 0.05, 0.05, 0.5.
        check(&[0.01, 0.04, 0.03, 0.005, 0.5], &[0.025, 0.05, 0.05, 0.025, 0.5]);
        // Monotone: 3 * 0.04 / 2 = 0.06 is lowered to the next one's 0.045.
        check(&[0.04, 0.045, 0.001], &[0.045, 0.045, 0.003]);
        // Ties share the q of the last of them: 4 * 0.02 / 3.
        check(&[0.02, 0.9, 0.02, 0.02], &[0.08 / 3.0, 0.9, 0.08 / 3.0, 0.08 / 3.0]);
        let tied = benjamini_hochberg(&[0.02, 0.02, 0.02, 0.9]);
        assert!(tied[0] == tied[1] && tied[1] == tied[2]);
        // At most 1; one test is its own p; none.
        check(&[0.6, 0.9], &[0.9, 0.9]);
        check(&[1.0, 1.0, 1.0], &[1.0, 1.0, 1.0]);
        check(&[0.3], &[0.3]);
        assert!(benjamini_hochberg(&[]).is_empty());
    }

    proptest::proptest! {
        /// q is the definition's: the least over the p values at least as large of
        /// m p / (how many p values are at most it), at most 1; so q >= p and q follows p's order.
        #[test]
        fn benjamini_hochberg_is_its_definition(p in proptest::collection::vec(0u32..=20, 0..12)) {
            let p: Vec<f64> = p.iter().map(|&x| f64::from(x) / 20.0).collect();
            let m = p.len() as f64;
            let q = benjamini_hochberg(&p);
            for (i, &pi) in p.iter().enumerate() {
                let expected = p
                    .iter()
                    .filter(|&&pj| pj >= pi)
                    .map(|&pj| m * pj / p.iter().filter(|&&pk| pk <= pj).count() as f64)
                    .fold(1.0f64, f64::min);
                proptest::prop_assert!(close(q[i], expected, 1e-12) || q[i] == expected, "{p:?} {q:?}");
                proptest::prop_assert!(q[i] >= pi && q[i] <= 1.0);
                for (j, &pj) in p.iter().enumerate() {
                    proptest::prop_assert!(pi > pj || q[i] <= q[j]);
                }
            }
        }
    }
}
