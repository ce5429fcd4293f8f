//! The depth layers in a box: the surfaces that fill most of its depth samples (peaks of a
//! log-depth histogram), and whether two of them are apart (a valley between them) or one surface
//! seen obliquely.

/// Layer widths grow with depth, but are taken at no less than this depth, metres: nearer than that,
/// depth sensors return nothing valid (the near limit of structured-light and stereo cameras), so a
/// width that kept shrinking would only split one surface's noise into layers.
pub(crate) const NEAREST_LAYER_DEPTH_M: f32 = 0.3;

/// The valley test leaves out this share of the span between two surfaces at each end (each
/// surface's own spread) ...
const VALLEY_MARGIN_SHARE: f32 = 0.2;
/// ... and looks at the middle share left (`1 - 2 * VALLEY_MARGIN_SHARE`) ...
const VALLEY_MIDDLE_SHARE: f32 = 0.6;
/// ... in this many windows, of which the sparsest counts: a gap narrower than a quarter of the
/// middle still shows.
const VALLEY_WINDOWS: usize = 4;

/// The narrowest layer width the histogram bins, metres (a 0 or negative setting cannot make bins of
/// no width).
const MIN_LAYER_WIDTH_M: f32 = 1e-3;

/// A peak's mass is counted this many bins either side of it (three bins, three quarters of a
/// layer width, with [`BINS_PER_LAYER`] = 4).
const PEAK_HALF_WINDOW_BINS: i64 = 1;

/// Bins per layer width in the depth histogram of [`dominant_depths`].
const BINS_PER_LAYER: i64 = 4;

/// The depths of the surfaces that fill most of the samples, densest first: peaks of a histogram over
/// log-depth (a layer is `width_at_1m` wide at 1 m and proportionally wider beyond), each peak's mass
/// the samples within three quarters of a layer width around it. A further peak needs `min_share` of all samples and
/// must lie at least one layer width from the peaks already taken; its depth is the median of its
/// window's samples.
pub(crate) fn dominant_depths(
    mut depths: Vec<f32>,
    width_at_1m: f32,
    max_layers: usize,
    min_share: f32,
) -> Vec<f32> {
    depths.retain(|d| d.is_finite() && *d > 0.0);
    if depths.is_empty() {
        return Vec::new();
    }
    depths.sort_by(f32::total_cmp);
    let delta = f64::from(width_at_1m.max(MIN_LAYER_WIDTH_M)) / BINS_PER_LAYER as f64;
    let bin_of = |d: f32| (f64::from(d.max(NEAREST_LAYER_DEPTH_M)).ln() / delta).floor() as i64;
    let (first, last) = (bin_of(depths[0]), bin_of(depths[depths.len() - 1]));
    let n = (last - first + 1) as usize;
    let mut counts = vec![0usize; n];
    for &d in &depths {
        counts[(bin_of(d) - first) as usize] += 1;
    }
    // Peaks of the mass within three bins (three quarters of a layer width): narrow enough that a
    // surface 1.2 layer widths behind another still makes its own peak.
    let half = PEAK_HALF_WINDOW_BINS;
    let mass = |b: i64| -> usize {
        (b - half..=b + half).filter(|&x| x >= 0 && x < n as i64).map(|x| counts[x as usize]).sum()
    };
    let masses: Vec<usize> = (0..n as i64).map(mass).collect();
    let mut peaks: Vec<i64> = (0..n as i64)
        .filter(|&b| {
            let m = masses[b as usize];
            m > 0 && (b - half..=b + half).all(|x| x < 0 || x >= n as i64 || masses[x as usize] <= m)
        })
        .collect();
    peaks.sort_by(|a, b| masses[*b as usize].cmp(&masses[*a as usize]).then(a.cmp(b)));
    let total = depths.len();
    let mut taken: Vec<i64> = Vec::new();
    let mut out = Vec::new();
    for b in peaks {
        if out.len() >= max_layers {
            break;
        }
        if !taken.is_empty() && (masses[b as usize] as f32) < min_share * total as f32 {
            break;
        }
        if taken.iter().any(|&t| (t - b).abs() < BINS_PER_LAYER) {
            continue;
        }
        taken.push(b);
        let lo = depths.partition_point(|&d| bin_of(d) < first + b - half);
        let hi = depths.partition_point(|&d| bin_of(d) <= first + b + half);
        out.push(depths[((lo + hi) / 2).min(depths.len() - 1)]);
    }
    out
}

/// Whether the sorted depths have a valley between surfaces at `a` and `b`: somewhere in the middle
/// [`VALLEY_MIDDLE_SHARE`] between them (the sparsest of [`VALLEY_WINDOWS`] windows) the depths are at most as dense as at
/// the sparser of the two surfaces (within half a layer width of each) times [`VALLEY_DEPTH`].
pub(crate) fn valley_between(sorted: &[f32], a: f32, b: f32, width_at_1m: f32) -> bool {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    let count = |x: f32, y: f32| {
        let i = sorted.partition_point(|&d| d < x);
        let j = sorted.partition_point(|&d| d <= y);
        j.saturating_sub(i) as f32
    };
    let half = |d: f32| 0.5 * width_at_1m * d.max(NEAREST_LAYER_DEPTH_M);
    let peak = |d: f32| count(d - half(d), d + half(d)) / (2.0 * half(d));
    let span = hi - lo;
    if span <= 0.0 {
        return false;
    }
    let q = VALLEY_MIDDLE_SHARE * span / VALLEY_WINDOWS as f32;
    let sparsest = (0..VALLEY_WINDOWS)
        .map(|k| {
            let x = lo + VALLEY_MARGIN_SHARE * span + k as f32 * q;
            count(x, x + q) / q
        })
        .fold(f32::INFINITY, f32::min);
    sparsest <= VALLEY_DEPTH * peak(lo).min(peak(hi))
}

/// A valley between two surfaces is at most this dense relative to the sparser surface. A single
/// surface seen obliquely (a table top running away from the camera) spreads over depth with a density
/// that changes slowly (well within a factor of 2 over its middle), so half is a gap, not a slope.
const VALLEY_DEPTH: f32 = 0.5;
