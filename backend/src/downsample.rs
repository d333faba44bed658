//! Curves for plotting: Largest-Triangle-Three-Buckets (Steinarsson 2013), which keeps
//! the peaks and drops of a noisy curve at a few hundred points where averaging would
//! flatten them, and fixed episode buckets (mean, min, max) that line up across runs,
//! for bands over seeds.

/// The indices LTTB keeps of the points `(x[i], y[i])`: `points` of them (all when
/// there are no more than that), the first and the last always.
pub fn lttb(x: &[f64], y: &[f64], points: usize) -> Vec<usize> {
    let n = x.len().min(y.len());
    if points >= n || points < 3 {
        return if points < 3 && n > points {
            // Two points: the ends.
            [0, n - 1].into_iter().take(points.max(1)).collect()
        } else {
            (0..n).collect()
        };
    }
    let mut keep = Vec::with_capacity(points);
    keep.push(0);
    // The points between the ends go into points - 2 buckets.
    let every = (n - 2) as f64 / (points - 2) as f64;
    let mut a = 0usize;
    for b in 0..points - 2 {
        let start = (b as f64 * every) as usize + 1;
        let end = (((b + 1) as f64 * every) as usize + 1).min(n - 1);
        // The next bucket's mean (the last point for the last bucket).
        let (ns, ne) = (end, (((b + 2) as f64 * every) as usize + 1).min(n));
        let (mx, my) = if ns < ne && b + 1 < points - 2 {
            let k = (ne - ns) as f64;
            (
                x[ns..ne].iter().sum::<f64>() / k,
                y[ns..ne].iter().sum::<f64>() / k,
            )
        } else {
            (x[n - 1], y[n - 1])
        };
        let mut best = start;
        let mut best_area = -1.0;
        for i in start..end.max(start + 1).min(n - 1) {
            let area = ((x[a] - mx) * (y[i] - y[a]) - (x[a] - x[i]) * (my - y[a])).abs();
            if area > best_area {
                best_area = area;
                best = i;
            }
        }
        keep.push(best);
        a = best;
    }
    keep.push(n - 1);
    keep
}

/// Fixed-width buckets of `width` episodes from episode 0: per bucket its first
/// episode and the mean, min and max of `y`.
pub struct Buckets {
    pub episode: Vec<u64>,
    pub mean: Vec<f64>,
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

pub fn buckets(episodes: &[u64], y: &[f64], width: u64) -> Buckets {
    let width = width.max(1);
    let mut out = Buckets {
        episode: Vec::new(),
        mean: Vec::new(),
        min: Vec::new(),
        max: Vec::new(),
    };
    let mut i = 0;
    while i < episodes.len() {
        let start = episodes[i] / width * width;
        let (mut sum, mut k, mut lo, mut hi) = (0.0, 0usize, f64::INFINITY, f64::NEG_INFINITY);
        while i < episodes.len() && episodes[i] < start + width {
            sum += y[i];
            k += 1;
            lo = lo.min(y[i]);
            hi = hi.max(y[i]);
            i += 1;
        }
        out.episode.push(start);
        out.mean.push(sum / k as f64);
        out.min.push(lo);
        out.max.push(hi);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lttb_keeps_the_ends_and_a_spike() {
        let x: Vec<f64> = (0..1000).map(f64::from).collect();
        let mut y = vec![0.0; 1000];
        y[500] = 100.0;
        y[700] = -50.0;
        let keep = lttb(&x, &y, 50);
        assert_eq!(keep.len(), 50);
        assert_eq!(keep[0], 0);
        assert_eq!(*keep.last().unwrap(), 999);
        assert!(keep.contains(&500), "the spike survives");
        assert!(keep.contains(&700), "the drop survives");
        assert!(keep.windows(2).all(|w| w[0] < w[1]), "in order, no repeats");
    }

    #[test]
    fn lttb_leaves_short_curves_alone() {
        let x = [0.0, 1.0, 2.0];
        assert_eq!(lttb(&x, &x, 10), vec![0, 1, 2]);
        assert_eq!(lttb(&x, &x, 3), vec![0, 1, 2]);
        assert_eq!(lttb(&x, &x, 2), vec![0, 2]);
    }

    #[test]
    fn buckets_align_on_episode_multiples() {
        let e: Vec<u64> = (3..10).collect();
        let y: Vec<f64> = e.iter().map(|&v| v as f64).collect();
        let b = buckets(&e, &y, 4);
        assert_eq!(b.episode, vec![0, 4, 8]);
        assert_eq!(b.mean, vec![3.0, 5.5, 8.5]);
        assert_eq!(b.min, vec![3.0, 4.0, 8.0]);
        assert_eq!(b.max, vec![3.0, 7.0, 9.0]);
    }
}
