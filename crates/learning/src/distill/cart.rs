//! CART decision trees that reproduce scikit-learn 1.9's `DecisionTreeClassifier`
//! (`criterion='gini'`) and `DecisionTreeRegressor` (`criterion='squared_error'`) with
//! `splitter='best'`, `max_features=None`, `random_state=0`, node for node
//! (docs/algorithms.md#cart-rules; checked by `tests/oracles/distill_oracle.py`).
//!
//! What is copied from sklearn's `_splitter.pyx`, `_partitioner.pyx`, `_criterion.pyx`,
//! `_tree.pyx`, `utils/_sorting.pyx` and `_classes.py`, because each of them can change a split:
//! - features are cast to `f32`; a threshold is `v[p−1]/2.0 + v[p]/2.0` of the two `f32` values,
//!   evaluated in `f64` (Cython promotes `float / 2.0` to double) and stored as `f64`; `x ≤ thr`
//!   goes left, in fitting and prediction (the `f32` value compared in `f64`);
//! - consecutive sorted values closer than `FEATURE_THRESHOLD = 1e-7` are not split between, and
//!   a feature whose range in the node is ≤ 1e-7 is constant (remembered for the descendants);
//! - the node's samples are sorted with sklearn's introsort (3-way partition, median of 3,
//!   insertion sort below 16, heapsort past depth 2·log2 n) and partitioned in place the same
//!   way, so that weighted sums are accumulated in sklearn's order, bit for bit;
//! - criterion updates go from whichever end is closer, as in sklearn; the split maximises the
//!   proxy (Gini: `−w_R·G_R − w_L·G_L`; MSE: `S_L²/w_L + S_R²/w_R`); a candidate replaces the best
//!   only if strictly better;
//! - features are visited in sklearn's Fisher–Yates order driven by its `rand_r` xorshift state,
//!   seeded as `RandomState(0).randint(0, 2^31 − 1)` = 209652396, so exact ties between
//!   features are broken as sklearn breaks them for `random_state=0`;
//! - depth-first growth (right child pushed first, so nodes are numbered in pre-order) without
//!   `max_leaf_nodes`, best-first growth on a `std::push_heap`/`pop_heap` max-heap of
//!   improvements (libstdc++'s algorithm) with it; `min_samples_split` is raised to
//!   `2·min_samples_leaf`; a node is a leaf at `max_depth`, below `min_samples_split`, below
//!   `2·min_samples_leaf`, at impurity ≤ ε (f64 machine epsilon) or when no split is valid;
//! - zero-weight samples are dropped before fitting (they count in no node);
//! - `tree_.value` holds class **fractions** (classifier) or the weighted mean (regressor).
//!
//! Classes are the label values 0..=max(y) (sklearn uses the distinct labels present; the two
//! agree when every label in 0..=max occurs — absent classes only add zero entries).

use super::DistillError;
use serde::{Deserialize, Serialize};

/// Values of a feature closer than this are not split between (sklearn `FEATURE_THRESHOLD`).
pub const FEATURE_THRESHOLD: f64 = 1e-7;
/// sklearn's `rand_r_state` for `random_state=0`: `RandomState(0).randint(0, 2**31 − 1)`.
pub const RANDOM_STATE_0_SEED: u32 = 209_652_396;
/// sklearn `TREE_UNDEFINED`, the threshold stored in leaves.
pub const TREE_UNDEFINED: f64 = -2.0;
/// Child index stored in leaves.
pub const NO_CHILD: usize = usize::MAX;

/// Growth limits (sklearn names and meanings). Default: `max_depth = 3` (the paper's depth-3
/// SOP trees), `min_samples_split = 2`, `min_samples_leaf = 1`, no `max_leaf_nodes`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TreeParams {
    /// Maximum depth (root = depth 0), ≥ 1. `usize::MAX` for unbounded (sklearn `None`).
    pub max_depth: usize,
    /// A node with fewer samples is a leaf (≥ 2).
    pub min_samples_split: usize,
    /// Each child keeps at least this many samples (≥ 1).
    pub min_samples_leaf: usize,
    /// Grow best-first to at most this many leaves (≥ 2); `None` = depth-first.
    pub max_leaf_nodes: Option<usize>,
}

impl Default for TreeParams {
    fn default() -> Self {
        Self {
            max_depth: 3,
            min_samples_split: 2,
            min_samples_leaf: 1,
            max_leaf_nodes: None,
        }
    }
}

/// One node of a fitted tree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Split feature; `None` for a leaf.
    pub feature: Option<usize>,
    /// Split threshold (`x ≤ threshold` goes left); [`TREE_UNDEFINED`] for a leaf.
    pub threshold: f64,
    /// Left child ([`NO_CHILD`] for a leaf).
    pub left: usize,
    /// Right child ([`NO_CHILD`] for a leaf).
    pub right: usize,
    /// Samples (with non-zero weight) in the node.
    pub n_samples: usize,
    /// Their total weight.
    pub weighted_n: f64,
    /// Gini impurity (classifier) or weighted variance (regressor) of the node.
    pub impurity: f64,
    /// Weighted class fractions (classifier) or `[weighted mean]` (regressor).
    pub value: Vec<f64>,
    /// Depth (root = 0).
    pub depth: usize,
}

impl Node {
    /// Whether the node is a leaf.
    pub fn is_leaf(&self) -> bool {
        self.feature.is_none()
    }
}

/// A fitted tree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tree {
    /// Nodes in sklearn's order (node 0 = root; pre-order for depth-first growth, creation order
    /// for best-first growth).
    pub nodes: Vec<Node>,
    /// Number of features.
    pub n_features: usize,
    /// Number of classes (0 for a regressor).
    pub n_classes: usize,
}

/// A root-to-leaf path: `(feature, went_left, threshold)` per split, `went_left = true` for the
/// `x ≤ threshold` branch.
pub type LeafPath = Vec<(usize, bool, f64)>;

/// `export_text` options beyond the names (sklearn's defaults: 10, 3, 2, false).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExportOptions {
    /// Deeper subtrees print as `truncated branch of depth k`.
    pub max_depth: usize,
    /// Indentation per level.
    pub spacing: usize,
    /// Decimals of thresholds and values.
    pub decimals: usize,
    /// Print class weights in classifier leaves.
    pub show_weights: bool,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            max_depth: 10,
            spacing: 3,
            decimals: 2,
            show_weights: false,
        }
    }
}

// ------------------------------------------------------------------------------------------------
// Criterion (sklearn `Gini` and `MSE`, single output)
// ------------------------------------------------------------------------------------------------

#[derive(Clone, Copy)]
enum Labels<'a> {
    Class(&'a [usize]),
    Reg(&'a [f64]),
}

struct Criterion<'a> {
    labels: Labels<'a>,
    weights: Option<&'a [f64]>,
    sum_total: Vec<f64>,
    sum_left: Vec<f64>,
    sum_right: Vec<f64>,
    sq_sum_total: f64,
    wn_samples: f64,
    wn_node: f64,
    wn_left: f64,
    wn_right: f64,
    start: usize,
    end: usize,
    pos: usize,
}

impl<'a> Criterion<'a> {
    fn new(
        labels: Labels<'a>,
        n_slots: usize,
        weights: Option<&'a [f64]>,
        wn_samples: f64,
    ) -> Self {
        Self {
            labels,
            weights,
            sum_total: vec![0.0; n_slots],
            sum_left: vec![0.0; n_slots],
            sum_right: vec![0.0; n_slots],
            sq_sum_total: 0.0,
            wn_samples,
            wn_node: 0.0,
            wn_left: 0.0,
            wn_right: 0.0,
            start: 0,
            end: 0,
            pos: 0,
        }
    }

    fn w(&self, i: usize) -> f64 {
        self.weights.map_or(1.0, |w| w[i])
    }

    /// Add `sign·w_i` (times y_i for regression) to `sum_left`.
    fn add_left(&mut self, i: usize, w: f64, subtract: bool) {
        match self.labels {
            Labels::Class(y) => {
                if subtract {
                    self.sum_left[y[i]] -= w;
                } else {
                    self.sum_left[y[i]] += w;
                }
            }
            Labels::Reg(y) => {
                if subtract {
                    self.sum_left[0] -= w * y[i];
                } else {
                    self.sum_left[0] += w * y[i];
                }
            }
        }
    }

    fn init(&mut self, samples: &[usize], start: usize, end: usize) {
        self.start = start;
        self.end = end;
        self.wn_node = 0.0;
        self.sq_sum_total = 0.0;
        self.sum_total.iter_mut().for_each(|v| *v = 0.0);
        for &i in &samples[start..end] {
            let w = self.w(i);
            match self.labels {
                Labels::Class(y) => self.sum_total[y[i]] += w,
                Labels::Reg(y) => {
                    let wy = w * y[i];
                    self.sum_total[0] += wy;
                    self.sq_sum_total += wy * y[i];
                }
            }
            self.wn_node += w;
        }
        self.reset();
    }

    fn reset(&mut self) {
        self.pos = self.start;
        self.sum_left.iter_mut().for_each(|v| *v = 0.0);
        self.sum_right.copy_from_slice(&self.sum_total);
        self.wn_left = 0.0;
        self.wn_right = self.wn_node;
    }

    fn reverse_reset(&mut self) {
        self.pos = self.end;
        self.sum_right.iter_mut().for_each(|v| *v = 0.0);
        self.sum_left.copy_from_slice(&self.sum_total);
        self.wn_right = 0.0;
        self.wn_left = self.wn_node;
    }

    fn update(&mut self, samples: &[usize], new_pos: usize) {
        let pos = self.pos;
        if new_pos - pos <= self.end - new_pos {
            for &i in &samples[pos..new_pos] {
                let w = self.w(i);
                self.add_left(i, w, false);
                self.wn_left += w;
            }
        } else {
            self.reverse_reset();
            for p in (new_pos..self.end).rev() {
                let i = samples[p];
                let w = self.w(i);
                self.add_left(i, w, true);
                self.wn_left -= w;
            }
        }
        self.wn_right = self.wn_node - self.wn_left;
        for c in 0..self.sum_total.len() {
            self.sum_right[c] = self.sum_total[c] - self.sum_left[c];
        }
        self.pos = new_pos;
    }

    fn node_impurity(&self) -> f64 {
        match self.labels {
            Labels::Class(_) => {
                let mut sq = 0.0;
                for &c in &self.sum_total {
                    sq += c * c;
                }
                1.0 - sq / (self.wn_node * self.wn_node)
            }
            Labels::Reg(_) => {
                let m = self.sum_total[0] / self.wn_node;
                self.sq_sum_total / self.wn_node - m * m
            }
        }
    }

    fn children_impurity(&self, samples: &[usize]) -> (f64, f64) {
        match self.labels {
            Labels::Class(_) => {
                let (mut sl, mut sr) = (0.0, 0.0);
                for c in 0..self.sum_total.len() {
                    sl += self.sum_left[c] * self.sum_left[c];
                    sr += self.sum_right[c] * self.sum_right[c];
                }
                (
                    1.0 - sl / (self.wn_left * self.wn_left),
                    1.0 - sr / (self.wn_right * self.wn_right),
                )
            }
            Labels::Reg(y) => {
                let mut sq_left = 0.0;
                for &i in &samples[self.start..self.pos] {
                    let w = self.w(i);
                    sq_left += w * y[i] * y[i];
                }
                let sq_right = self.sq_sum_total - sq_left;
                let ml = self.sum_left[0] / self.wn_left;
                let mr = self.sum_right[0] / self.wn_right;
                (
                    sq_left / self.wn_left - ml * ml,
                    sq_right / self.wn_right - mr * mr,
                )
            }
        }
    }

    fn proxy_improvement(&self, samples: &[usize]) -> f64 {
        match self.labels {
            Labels::Class(_) => {
                let (il, ir) = self.children_impurity(samples);
                -self.wn_right * ir - self.wn_left * il
            }
            Labels::Reg(_) => {
                let pl = self.sum_left[0] * self.sum_left[0];
                let pr = self.sum_right[0] * self.sum_right[0];
                pl / self.wn_left + pr / self.wn_right
            }
        }
    }

    fn impurity_improvement(&self, parent: f64, left: f64, right: f64) -> f64 {
        (self.wn_node / self.wn_samples)
            * (parent
                - (self.wn_right / self.wn_node * right)
                - (self.wn_left / self.wn_node * left))
    }

    fn node_value(&self) -> Vec<f64> {
        self.sum_total.iter().map(|s| s / self.wn_node).collect()
    }
}

// ------------------------------------------------------------------------------------------------
// sklearn's simultaneous sort (utils/_sorting.pyx, 3-way introsort)
// ------------------------------------------------------------------------------------------------

fn median3(v: &[f32]) -> f32 {
    let n = v.len();
    let (a, b, c) = (v[0], v[n / 2], v[n - 1]);
    if a < b {
        if b < c {
            b
        } else if a < c {
            c
        } else {
            a
        }
    } else if b < c {
        if a < c { a } else { c }
    } else {
        b
    }
}

fn insertion_sort(v: &mut [f32], idx: &mut [usize]) {
    for i in 1..v.len() {
        let (tv, ti) = (v[i], idx[i]);
        let mut j = i;
        while j > 0 && v[j - 1] > tv {
            v[j] = v[j - 1];
            idx[j] = idx[j - 1];
            j -= 1;
        }
        v[j] = tv;
        idx[j] = ti;
    }
}

fn sift_down(v: &mut [f32], idx: &mut [usize], start: usize, end: usize) {
    let mut root = start;
    loop {
        let child = root * 2 + 1;
        let mut maxind = root;
        if child < end && v[maxind] < v[child] {
            maxind = child;
        }
        if child + 1 < end && v[maxind] < v[child + 1] {
            maxind = child + 1;
        }
        if maxind == root {
            break;
        }
        v.swap(root, maxind);
        idx.swap(root, maxind);
        root = maxind;
    }
}

fn heapsort(v: &mut [f32], idx: &mut [usize]) {
    let n = v.len();
    if n < 2 {
        return;
    }
    let mut start = (n - 2) / 2;
    loop {
        sift_down(v, idx, start, n);
        if start == 0 {
            break;
        }
        start -= 1;
    }
    let mut end = n - 1;
    while end > 0 {
        v.swap(0, end);
        idx.swap(0, end);
        sift_down(v, idx, 0, end);
        end -= 1;
    }
}

fn introsort_3way(mut v: &mut [f32], mut idx: &mut [usize], mut maxd: isize) {
    while v.len() > 15 {
        if maxd <= 0 {
            heapsort(v, idx);
            return;
        }
        maxd -= 1;
        let pivot = median3(v);
        let (mut i, mut l, mut r) = (0, 0, v.len());
        while i < r {
            if v[i] < pivot {
                v.swap(i, l);
                idx.swap(i, l);
                i += 1;
                l += 1;
            } else if v[i] > pivot {
                r -= 1;
                v.swap(i, r);
                idx.swap(i, r);
            } else {
                i += 1;
            }
        }
        let (vl, vr) = std::mem::take(&mut v).split_at_mut(r);
        let (il, ir) = std::mem::take(&mut idx).split_at_mut(r);
        introsort_3way(&mut vl[..l], &mut il[..l], maxd);
        v = vr;
        idx = ir;
    }
    insertion_sort(v, idx);
}

/// sklearn `simultaneous_sort(values, indices, n, use_three_way_partition=True)`.
fn simultaneous_sort(v: &mut [f32], idx: &mut [usize]) {
    let n = v.len();
    if n == 0 {
        return;
    }
    let maxd = 2 * ((n as f64).log2() as isize);
    introsort_3way(v, idx, maxd);
}

// ------------------------------------------------------------------------------------------------
// Splitter (sklearn BestSplitter on dense float32 data, no missing values)
// ------------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
struct SplitRecord {
    feature: usize,
    pos: usize,
    threshold: f64,
    improvement: f64,
    impurity_left: f64,
    impurity_right: f64,
}

impl SplitRecord {
    fn init(end: usize) -> Self {
        Self {
            feature: 0,
            pos: end,
            threshold: 0.0,
            improvement: f64::NEG_INFINITY,
            impurity_left: f64::INFINITY,
            impurity_right: f64::INFINITY,
        }
    }
}

struct Splitter<'a> {
    x: Vec<f32>,
    n_features: usize,
    samples: Vec<usize>,
    features: Vec<usize>,
    constant_features: Vec<usize>,
    feature_values: Vec<f32>,
    rand_r_state: u32,
    min_samples_leaf: usize,
    crit: Criterion<'a>,
}

/// sklearn `our_rand_r`: xorshift, result modulo 2^31.
fn our_rand_r(seed: &mut u32) -> u32 {
    if *seed == 0 {
        *seed = 1;
    }
    *seed ^= *seed << 13;
    *seed ^= *seed >> 17;
    *seed ^= *seed << 5;
    *seed % (0x7FFF_FFFF_u32 + 1)
}

/// sklearn `rand_int(low, high)`: `low + our_rand_r() % (high − low)`.
fn rand_int(low: usize, high: usize, seed: &mut u32) -> usize {
    low + (our_rand_r(seed) as usize) % (high - low)
}

impl Splitter<'_> {
    fn xv(&self, sample: usize, feature: usize) -> f32 {
        self.x[sample * self.n_features + feature]
    }

    fn node_reset(&mut self, start: usize, end: usize) -> f64 {
        self.crit.init(&self.samples, start, end);
        self.crit.wn_node
    }

    /// sklearn `node_split_best`; returns the split and the new count of known constants.
    fn node_split(
        &mut self,
        start: usize,
        end: usize,
        impurity: f64,
        n_known_constants: usize,
    ) -> (SplitRecord, usize) {
        let n_features = self.n_features;
        let max_features = n_features;
        let mut best = SplitRecord::init(end);
        let mut best_proxy = f64::NEG_INFINITY;
        let mut f_i = n_features;
        let mut n_visited = 0usize;
        let mut n_found_constants = 0usize;
        let mut n_drawn_constants = 0usize;
        let mut n_total_constants = n_known_constants;

        while f_i > n_total_constants
            && (n_visited < max_features || n_visited <= n_found_constants + n_drawn_constants)
        {
            n_visited += 1;
            let mut f_j = rand_int(
                n_drawn_constants,
                f_i - n_found_constants,
                &mut self.rand_r_state,
            );
            if f_j < n_known_constants {
                self.features.swap(n_drawn_constants, f_j);
                n_drawn_constants += 1;
                continue;
            }
            f_j += n_found_constants;
            let feature = self.features[f_j];
            for p in start..end {
                self.feature_values[p] = self.xv(self.samples[p], feature);
            }
            simultaneous_sort(
                &mut self.feature_values[start..end],
                &mut self.samples[start..end],
            );
            if (self.feature_values[end - 1] as f64)
                <= self.feature_values[start] as f64 + FEATURE_THRESHOLD
            {
                self.features.swap(f_j, n_total_constants);
                n_found_constants += 1;
                n_total_constants += 1;
                continue;
            }
            f_i -= 1;
            self.features.swap(f_i, f_j);

            self.crit.reset();
            let mut p = start;
            while p < end {
                // next_p: skip values within FEATURE_THRESHOLD of their predecessor.
                p += 1;
                while p < end
                    && (self.feature_values[p] as f64)
                        <= self.feature_values[p - 1] as f64 + FEATURE_THRESHOLD
                {
                    p += 1;
                }
                let p_prev = p - 1;
                if p == end {
                    continue;
                }
                let (n_left, n_right) = (p - start, end - p);
                if n_left < self.min_samples_leaf || n_right < self.min_samples_leaf {
                    continue;
                }
                self.crit.update(&self.samples, p);
                // min_weight_leaf is 0 (min_weight_fraction_leaf = 0): nothing to reject.
                let proxy = self.crit.proxy_improvement(&self.samples);
                if proxy > best_proxy {
                    best_proxy = proxy;
                    let (a, b) = (self.feature_values[p_prev], self.feature_values[p]);
                    let thr = a as f64 / 2.0 + b as f64 / 2.0;
                    best = SplitRecord {
                        feature,
                        pos: p,
                        threshold: thr,
                        ..best
                    };
                }
            }
        }

        if best.pos < end {
            // partition_samples_final
            let (mut ps, mut pe) = (start, end);
            while ps < pe {
                if (self.xv(self.samples[ps], best.feature) as f64) <= best.threshold {
                    ps += 1;
                } else {
                    pe -= 1;
                    self.samples.swap(ps, pe);
                }
            }
            self.crit.reset();
            self.crit.update(&self.samples, best.pos);
            let (il, ir) = self.crit.children_impurity(&self.samples);
            best.impurity_left = il;
            best.impurity_right = ir;
            best.improvement = self.crit.impurity_improvement(impurity, il, ir);
        }
        // Keep the known constants in their original order; record the new ones.
        self.features[..n_known_constants]
            .copy_from_slice(&self.constant_features[..n_known_constants]);
        let (k, f) = (n_known_constants, n_found_constants);
        let found: Vec<usize> = self.features[k..k + f].to_vec();
        self.constant_features[k..k + f].copy_from_slice(&found);
        (best, n_total_constants)
    }
}

// ------------------------------------------------------------------------------------------------
// Builders
// ------------------------------------------------------------------------------------------------

/// libstdc++ `std::push_heap` on `heap` (max-heap by `less`), the new element last.
fn push_heap<T: Copy>(heap: &mut [T], less: impl Fn(&T, &T) -> bool) {
    let mut hole = heap.len() - 1;
    let value = heap[hole];
    push_heap_from(heap, &mut hole, 0, value, &less);
}

fn push_heap_from<T: Copy>(
    heap: &mut [T],
    hole: &mut usize,
    top: usize,
    value: T,
    less: &impl Fn(&T, &T) -> bool,
) {
    while *hole > top {
        let parent = (*hole - 1) / 2;
        if !less(&heap[parent], &value) {
            break;
        }
        heap[*hole] = heap[parent];
        *hole = parent;
    }
    heap[*hole] = value;
}

/// libstdc++ `std::pop_heap`: moves the maximum to the back (the caller pops it).
fn pop_heap<T: Copy>(heap: &mut [T], less: impl Fn(&T, &T) -> bool) {
    let n = heap.len();
    if n < 2 {
        return;
    }
    let last = n - 1;
    let value = heap[last];
    heap[last] = heap[0];
    // __adjust_heap(first, 0, len = last, value)
    let len = last;
    let mut hole = 0usize;
    let mut second = 0usize;
    while len >= 1 && second < (len - 1) / 2 {
        second = 2 * (second + 1);
        if less(&heap[second], &heap[second - 1]) {
            second -= 1;
        }
        heap[hole] = heap[second];
        hole = second;
    }
    if len & 1 == 0 && len >= 2 && second == (len - 2) / 2 {
        second = 2 * (second + 1);
        heap[hole] = heap[second - 1];
        hole = second - 1;
    }
    push_heap_from(&mut heap[..len.max(1)], &mut hole, 0, value, &less);
}

#[derive(Debug, Clone, Copy)]
struct FrontierRecord {
    node_id: usize,
    start: usize,
    end: usize,
    pos: usize,
    depth: usize,
    is_leaf: bool,
    impurity_left: f64,
    impurity_right: f64,
    improvement: f64,
}

struct Builder<'a> {
    splitter: Splitter<'a>,
    max_depth: usize,
    min_samples_split: usize,
    min_samples_leaf: usize,
    nodes: Vec<Node>,
}

impl Builder<'_> {
    #[allow(clippy::too_many_arguments)]
    fn add_node(
        &mut self,
        parent: Option<(usize, bool)>,
        is_leaf: bool,
        split: &SplitRecord,
        impurity: f64,
        n_samples: usize,
        weighted_n: f64,
        depth: usize,
    ) -> usize {
        let id = self.nodes.len();
        self.nodes.push(Node {
            feature: (!is_leaf).then_some(split.feature),
            threshold: if is_leaf {
                TREE_UNDEFINED
            } else {
                split.threshold
            },
            left: NO_CHILD,
            right: NO_CHILD,
            n_samples,
            weighted_n,
            impurity,
            value: self.splitter.crit.node_value(),
            depth,
        });
        if let Some((p, is_left)) = parent {
            if is_left {
                self.nodes[p].left = id;
            } else {
                self.nodes[p].right = id;
            }
        }
        id
    }

    fn leaf_by_size(&self, depth: usize, n: usize) -> bool {
        depth >= self.max_depth || n < self.min_samples_split || n < 2 * self.min_samples_leaf
    }

    fn depth_first(&mut self) {
        struct StackRecord {
            start: usize,
            end: usize,
            depth: usize,
            parent: Option<(usize, bool)>,
            impurity: f64,
            n_constant: usize,
        }
        let n = self.splitter.samples.len();
        let mut stack = vec![StackRecord {
            start: 0,
            end: n,
            depth: 0,
            parent: None,
            impurity: f64::INFINITY,
            n_constant: 0,
        }];
        let mut first = true;
        while let Some(rec) = stack.pop() {
            let n_node = rec.end - rec.start;
            let wn = self.splitter.node_reset(rec.start, rec.end);
            let mut is_leaf = self.leaf_by_size(rec.depth, n_node);
            let mut impurity = rec.impurity;
            if first {
                impurity = self.splitter.crit.node_impurity();
                first = false;
            }
            is_leaf = is_leaf || impurity <= f64::EPSILON;
            let mut split = SplitRecord::init(rec.end);
            let mut n_constant = rec.n_constant;
            if !is_leaf {
                let (s, c) = self
                    .splitter
                    .node_split(rec.start, rec.end, impurity, rec.n_constant);
                split = s;
                n_constant = c;
                // min_impurity_decrease = 0
                is_leaf = split.pos >= rec.end || split.improvement + f64::EPSILON < 0.0;
            }
            let id = self.add_node(rec.parent, is_leaf, &split, impurity, n_node, wn, rec.depth);
            if !is_leaf {
                stack.push(StackRecord {
                    start: split.pos,
                    end: rec.end,
                    depth: rec.depth + 1,
                    parent: Some((id, false)),
                    impurity: split.impurity_right,
                    n_constant,
                });
                stack.push(StackRecord {
                    start: rec.start,
                    end: split.pos,
                    depth: rec.depth + 1,
                    parent: Some((id, true)),
                    impurity: split.impurity_left,
                    n_constant,
                });
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn add_split_node(
        &mut self,
        start: usize,
        end: usize,
        impurity_in: f64,
        is_first: bool,
        parent: Option<(usize, bool)>,
        depth: usize,
    ) -> FrontierRecord {
        let wn = self.splitter.node_reset(start, end);
        let impurity = if is_first {
            self.splitter.crit.node_impurity()
        } else {
            impurity_in
        };
        let n_node = end - start;
        let mut is_leaf = self.leaf_by_size(depth, n_node) || impurity <= f64::EPSILON;
        let mut split = SplitRecord::init(end);
        if !is_leaf {
            split = self.splitter.node_split(start, end, impurity, 0).0;
            is_leaf = split.pos >= end || split.improvement + f64::EPSILON < 0.0;
        }
        let id = self.add_node(parent, is_leaf, &split, impurity, n_node, wn, depth);
        if is_leaf {
            FrontierRecord {
                node_id: id,
                start,
                end,
                pos: end,
                depth,
                is_leaf: true,
                impurity_left: impurity,
                impurity_right: impurity,
                improvement: 0.0,
            }
        } else {
            FrontierRecord {
                node_id: id,
                start,
                end,
                pos: split.pos,
                depth,
                is_leaf: false,
                impurity_left: split.impurity_left,
                impurity_right: split.impurity_right,
                improvement: split.improvement,
            }
        }
    }

    fn best_first(&mut self, max_leaf_nodes: usize) {
        let less = |a: &FrontierRecord, b: &FrontierRecord| a.improvement < b.improvement;
        let n = self.splitter.samples.len();
        let mut max_split_nodes = max_leaf_nodes as isize - 1;
        let mut frontier: Vec<FrontierRecord> = Vec::new();
        let root = self.add_split_node(0, n, f64::INFINITY, true, None, 0);
        frontier.push(root);
        push_heap(&mut frontier, less);
        while !frontier.is_empty() {
            pop_heap(&mut frontier, less);
            let Some(rec) = frontier.pop() else { break };
            if rec.is_leaf || max_split_nodes <= 0 {
                let node = &mut self.nodes[rec.node_id];
                node.feature = None;
                node.threshold = TREE_UNDEFINED;
                node.left = NO_CHILD;
                node.right = NO_CHILD;
            } else {
                max_split_nodes -= 1;
                let l = self.add_split_node(
                    rec.start,
                    rec.pos,
                    rec.impurity_left,
                    false,
                    Some((rec.node_id, true)),
                    rec.depth + 1,
                );
                let r = self.add_split_node(
                    rec.pos,
                    rec.end,
                    rec.impurity_right,
                    false,
                    Some((rec.node_id, false)),
                    rec.depth + 1,
                );
                frontier.push(l);
                push_heap(&mut frontier, less);
                frontier.push(r);
                push_heap(&mut frontier, less);
            }
        }
    }
}

// ------------------------------------------------------------------------------------------------
// Fitting, prediction, export
// ------------------------------------------------------------------------------------------------

fn config_error(name: &str, reason: String) -> DistillError {
    DistillError::InvalidConfig {
        name: name.into(),
        reason,
    }
}

fn check_params(p: &TreeParams) -> Result<(), DistillError> {
    if p.max_depth == 0 {
        return Err(config_error("max_depth", "must be at least 1".into()));
    }
    if p.min_samples_split < 2 {
        return Err(config_error(
            "min_samples_split",
            format!("{} must be at least 2", p.min_samples_split),
        ));
    }
    if p.min_samples_leaf == 0 {
        return Err(config_error(
            "min_samples_leaf",
            "must be at least 1".into(),
        ));
    }
    if let Some(m) = p.max_leaf_nodes
        && m < 2
    {
        return Err(config_error(
            "max_leaf_nodes",
            format!("{m} must be at least 2"),
        ));
    }
    Ok(())
}

/// Validate and cast the inputs; returns (x as f32 row-major, n_features).
fn prepare(
    x: &[Vec<f64>],
    n_targets: usize,
    weights: Option<&[f64]>,
) -> Result<(Vec<f32>, usize), DistillError> {
    let Some(first) = x.first() else {
        return Err(DistillError::EmptyDataset {
            what: "tree training rows".into(),
        });
    };
    let nf = first.len();
    if nf == 0 {
        return Err(DistillError::EmptyDataset {
            what: "tree features (rows have no columns)".into(),
        });
    }
    let mut x32 = Vec::with_capacity(x.len() * nf);
    for (r, row) in x.iter().enumerate() {
        if row.len() != nf {
            return Err(DistillError::Ragged {
                what: "tree training rows".into(),
                index: r,
                len: row.len(),
                expected: nf,
            });
        }
        for (f, &v) in row.iter().enumerate() {
            let v32 = v as f32;
            if !v32.is_finite() {
                return Err(DistillError::NonFinite {
                    what: "tree features (as float32)".into(),
                    channel: r,
                    index: f,
                });
            }
            x32.push(v32);
        }
    }
    if n_targets != x.len() {
        return Err(config_error(
            "targets",
            format!("{n_targets} targets for {} rows", x.len()),
        ));
    }
    if let Some(w) = weights {
        if w.len() != x.len() {
            return Err(config_error(
                "sample weights",
                format!("{} weights for {} rows", w.len(), x.len()),
            ));
        }
        if let Some(i) = w.iter().position(|v| !v.is_finite() || *v < 0.0) {
            return Err(config_error(
                "sample weights",
                format!("weight {} of row {i} is not finite and ≥ 0", w[i]),
            ));
        }
        if !w.iter().any(|&v| v > 0.0) {
            return Err(DistillError::EmptyDataset {
                what: "tree training rows (all weights are zero)".into(),
            });
        }
    }
    Ok((x32, nf))
}

fn build(
    x32: Vec<f32>,
    nf: usize,
    labels: Labels<'_>,
    n_slots: usize,
    weights: Option<&[f64]>,
    p: &TreeParams,
    seed: u32,
) -> Vec<Node> {
    let n_rows = x32.len() / nf;
    let mut samples = Vec::with_capacity(n_rows);
    let mut wn_samples = 0.0;
    for i in 0..n_rows {
        let w = weights.map_or(1.0, |w| w[i]);
        if weights.is_none() || w != 0.0 {
            samples.push(i);
        }
        wn_samples += w;
    }
    let splitter = Splitter {
        x: x32,
        n_features: nf,
        feature_values: vec![0.0; samples.len()],
        samples,
        features: (0..nf).collect(),
        constant_features: (0..nf).collect(),
        rand_r_state: seed,
        min_samples_leaf: p.min_samples_leaf,
        crit: Criterion::new(labels, n_slots, weights, wn_samples),
    };
    let mut b = Builder {
        splitter,
        max_depth: p.max_depth,
        min_samples_split: p.min_samples_split.max(2 * p.min_samples_leaf),
        min_samples_leaf: p.min_samples_leaf,
        nodes: Vec::new(),
    };
    match p.max_leaf_nodes {
        None => b.depth_first(),
        Some(m) => b.best_first(m),
    }
    b.nodes
}

impl Tree {
    /// Fit a Gini classification tree (sklearn `DecisionTreeClassifier(random_state=0)`) to
    /// `x` (rows of features) and labels `y` ∈ 0..n_classes, with optional sample weights.
    ///
    /// # Errors
    /// Empty, ragged or non-finite (as `f32`) data, mismatched lengths, negative or all-zero
    /// weights, or out-of-range parameters.
    pub fn fit_classifier(
        x: &[Vec<f64>],
        y: &[usize],
        weights: Option<&[f64]>,
        p: &TreeParams,
    ) -> Result<Tree, DistillError> {
        Self::fit_classifier_seeded(x, y, weights, p, RANDOM_STATE_0_SEED)
    }

    /// [`Tree::fit_classifier`] with sklearn's internal `rand_r` seed given explicitly
    /// (`RandomState(s).randint(0, 2**31 − 1)` for `random_state=s`).
    ///
    /// # Errors
    /// See [`Tree::fit_classifier`].
    pub fn fit_classifier_seeded(
        x: &[Vec<f64>],
        y: &[usize],
        weights: Option<&[f64]>,
        p: &TreeParams,
        seed: u32,
    ) -> Result<Tree, DistillError> {
        check_params(p)?;
        let (x32, nf) = prepare(x, y.len(), weights)?;
        let n_classes = y.iter().max().map_or(0, |m| m + 1);
        let nodes = build(x32, nf, Labels::Class(y), n_classes, weights, p, seed);
        Ok(Tree {
            nodes,
            n_features: nf,
            n_classes,
        })
    }

    /// Fit a squared-error regression tree (sklearn `DecisionTreeRegressor(random_state=0)`).
    ///
    /// # Errors
    /// As [`Tree::fit_classifier`], plus non-finite targets.
    pub fn fit_regressor(
        x: &[Vec<f64>],
        y: &[f64],
        weights: Option<&[f64]>,
        p: &TreeParams,
    ) -> Result<Tree, DistillError> {
        Self::fit_regressor_seeded(x, y, weights, p, RANDOM_STATE_0_SEED)
    }

    /// [`Tree::fit_regressor`] with an explicit `rand_r` seed.
    ///
    /// # Errors
    /// See [`Tree::fit_regressor`].
    pub fn fit_regressor_seeded(
        x: &[Vec<f64>],
        y: &[f64],
        weights: Option<&[f64]>,
        p: &TreeParams,
        seed: u32,
    ) -> Result<Tree, DistillError> {
        check_params(p)?;
        let (x32, nf) = prepare(x, y.len(), weights)?;
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            return Err(DistillError::NonFinite {
                what: "regression targets".into(),
                channel: 0,
                index: i,
            });
        }
        let nodes = build(x32, nf, Labels::Reg(y), 1, weights, p, seed);
        Ok(Tree {
            nodes,
            n_features: nf,
            n_classes: 0,
        })
    }

    /// Whether this is a classifier.
    pub fn is_classifier(&self) -> bool {
        self.n_classes > 0
    }

    /// The leaf a row falls into (sklearn `apply`): the feature value is cast to `f32` and
    /// compared (`≤` goes left) with the `f64` threshold. A NaN goes to the child that had more
    /// training samples (the right one on a tie), as sklearn does for trees fitted without
    /// missing values.
    ///
    /// # Panics
    /// If `row` has fewer than `n_features` values.
    pub fn leaf_of(&self, row: &[f64]) -> usize {
        let mut id = 0;
        while let Some(f) = self.nodes[id].feature {
            let node = &self.nodes[id];
            let v = row[f] as f32;
            let left = if v.is_nan() {
                self.nodes[node.left].n_samples > self.nodes[node.right].n_samples
            } else {
                v as f64 <= node.threshold
            };
            id = if left { node.left } else { node.right };
        }
        id
    }

    /// Predicted class: argmax of the leaf's class fractions, ties to the lowest index (0 for a
    /// regressor).
    pub fn predict_class(&self, row: &[f64]) -> usize {
        argmax(&self.nodes[self.leaf_of(row)].value)
    }

    /// Predicted value: the leaf mean (regressor) or the predicted class as `f64` (classifier).
    pub fn predict_value(&self, row: &[f64]) -> f64 {
        let leaf = &self.nodes[self.leaf_of(row)];
        if self.is_classifier() {
            argmax(&leaf.value) as f64
        } else {
            leaf.value[0]
        }
    }

    /// Depth of the tree (sklearn `get_depth()`; a lone root has depth 0).
    pub fn depth(&self) -> usize {
        self.nodes.iter().map(|n| n.depth).max().unwrap_or(0)
    }

    /// Number of leaves (sklearn `get_n_leaves()`).
    pub fn n_leaves(&self) -> usize {
        self.nodes.iter().filter(|n| n.is_leaf()).count()
    }

    /// Every leaf with its root-to-leaf path, leaves in left-to-right order: `(leaf, [(feature,
    /// went_left, threshold)])`, `went_left = true` for the `x ≤ threshold` branch.
    pub fn leaf_paths(&self) -> Vec<(usize, LeafPath)> {
        let mut out = Vec::new();
        let mut path = Vec::new();
        self.collect_paths(0, &mut path, &mut out);
        out
    }

    fn collect_paths(&self, id: usize, path: &mut LeafPath, out: &mut Vec<(usize, LeafPath)>) {
        let n = &self.nodes[id];
        match n.feature {
            None => out.push((id, path.clone())),
            Some(f) => {
                path.push((f, true, n.threshold));
                self.collect_paths(n.left, path, out);
                path.pop();
                path.push((f, false, n.threshold));
                self.collect_paths(n.right, path, out);
                path.pop();
            }
        }
    }

    /// Impurity-based feature importances (sklearn `feature_importances_`, normalised to sum 1;
    /// all zero for a lone root).
    pub fn feature_importances(&self) -> Vec<f64> {
        let mut imp = vec![0.0; self.n_features];
        for n in &self.nodes {
            if let Some(f) = n.feature {
                let (l, r) = (&self.nodes[n.left], &self.nodes[n.right]);
                imp[f] += n.weighted_n * n.impurity
                    - l.weighted_n * l.impurity
                    - r.weighted_n * r.impurity;
            }
        }
        let w0 = self.nodes[0].weighted_n;
        imp.iter_mut().for_each(|v| *v /= w0);
        let total: f64 = imp.iter().sum();
        if total > 0.0 {
            imp.iter_mut().for_each(|v| *v /= total);
        }
        imp
    }

    /// The rules as text, byte-identical to `sklearn.tree.export_text(tree, feature_names=…,
    /// class_names=…, decimals=…)` (spacing 3, max_depth 10, no weights). An empty
    /// `feature_names` (or a missing name) prints `feature_{i}`; classes print as their
    /// `class_names` entry, or their index.
    pub fn export_text(
        &self,
        feature_names: &[&str],
        class_names: Option<&[&str]>,
        decimals: usize,
    ) -> String {
        self.export_text_with(
            feature_names,
            class_names,
            &ExportOptions {
                decimals,
                ..ExportOptions::default()
            },
        )
    }

    /// [`Tree::export_text`] with all of sklearn's options.
    pub fn export_text_with(
        &self,
        feature_names: &[&str],
        class_names: Option<&[&str]>,
        opt: &ExportOptions,
    ) -> String {
        let mut out = String::new();
        self.export_rec(0, 1, feature_names, class_names, opt, &mut out);
        out
    }

    fn subtree_depth(&self, id: usize) -> usize {
        let n = &self.nodes[id];
        match n.feature {
            None => 1,
            Some(_) => 1 + self.subtree_depth(n.left).max(self.subtree_depth(n.right)),
        }
    }

    fn export_leaf(
        &self,
        n: &Node,
        class_names: Option<&[&str]>,
        opt: &ExportOptions,
        indent: &str,
        out: &mut String,
    ) {
        let d = opt.decimals;
        if self.is_classifier() {
            let k = argmax(&n.value);
            let name = if self.n_classes != 1 {
                class_names
                    .and_then(|c| c.get(k).map(|s| s.to_string()))
                    .unwrap_or_else(|| k.to_string())
            } else {
                k.to_string()
            };
            if opt.show_weights {
                let w: Vec<String> = n
                    .value
                    .iter()
                    .map(|v| format!("{:.*}", d, v * n.weighted_n))
                    .collect();
                out.push_str(&format!(
                    "{indent} weights: [{}] class: {name}\n",
                    w.join(", ")
                ));
            } else {
                out.push_str(&format!("{indent} class: {name}\n"));
            }
        } else {
            let v: Vec<String> = n.value.iter().map(|v| format!("{:.*}", d, v)).collect();
            out.push_str(&format!("{indent} value: [{}]\n", v.join(", ")));
        }
    }

    fn export_rec(
        &self,
        id: usize,
        depth: usize,
        feature_names: &[&str],
        class_names: Option<&[&str]>,
        opt: &ExportOptions,
        out: &mut String,
    ) {
        let sp = opt.spacing;
        let unit = format!("|{}", " ".repeat(sp));
        let full = unit.repeat(depth);
        let indent = format!("{}{}", &full[..full.len() - sp], "-".repeat(sp));
        let n = &self.nodes[id];
        if depth <= opt.max_depth + 1 {
            match n.feature {
                Some(f) => {
                    let name = feature_names
                        .get(f)
                        .map(|s| s.to_string())
                        .unwrap_or_else(|| format!("feature_{f}"));
                    let thr = format!("{:.*}", opt.decimals, n.threshold);
                    out.push_str(&format!("{indent} {name} <= {thr}\n"));
                    self.export_rec(n.left, depth + 1, feature_names, class_names, opt, out);
                    out.push_str(&format!("{indent} {name} >  {thr}\n"));
                    self.export_rec(n.right, depth + 1, feature_names, class_names, opt, out);
                }
                None => self.export_leaf(n, class_names, opt, &indent, out),
            }
        } else {
            let sd = self.subtree_depth(id);
            if sd == 1 {
                self.export_leaf(n, class_names, opt, &indent, out);
            } else {
                out.push_str(&format!("{indent} truncated branch of depth {sd}\n"));
            }
        }
    }
}

/// Index of the largest value, ties to the lowest (numpy `argmax`).
fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// Gini impurity `1 − Σ p_k²` of weighted class counts (0 for an empty node).
pub fn gini(counts: &[f64]) -> f64 {
    let w: f64 = counts.iter().sum();
    if w <= 0.0 {
        return 0.0;
    }
    1.0 - counts.iter().map(|c| (c / w) * (c / w)).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rand_r_matches_sklearn_xorshift() {
        // Hand-computed: seed 1 → 1 ^ (1<<13) = 8193; ^ (8193>>17 = 0) = 8193;
        // ^ (8193<<5 = 262176) = 270369.
        let mut s = 1u32;
        assert_eq!(our_rand_r(&mut s), 270_369);
        assert_eq!(s, 270_369);
        let mut z = 0u32;
        assert_eq!(our_rand_r(&mut z), 270_369, "seed 0 is replaced by 1");
    }

    #[test]
    fn sort_is_a_sort_for_all_paths() {
        // Lengths exercising insertion sort, 3-way partitioning and many duplicates.
        let mut g = crate::distill::Lcg::new(7);
        for n in [0usize, 1, 2, 15, 16, 17, 100, 1000] {
            for dup in [false, true] {
                let mut v: Vec<f32> = (0..n)
                    .map(|_| {
                        let u = g.next_u() as f32;
                        if dup { (u * 4.0).round() } else { u }
                    })
                    .collect();
                let orig = v.clone();
                let mut idx: Vec<usize> = (0..n).collect();
                simultaneous_sort(&mut v, &mut idx);
                assert!(v.windows(2).all(|w| w[0] <= w[1]), "n={n} dup={dup}");
                assert!(idx.iter().zip(&v).all(|(&i, &x)| orig[i] == x));
            }
        }
        // Heapsort directly.
        let mut v = vec![3.0f32, 1.0, 2.0, 5.0, 4.0, 0.0];
        let mut idx: Vec<usize> = (0..6).collect();
        heapsort(&mut v, &mut idx);
        assert_eq!(v, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(idx, vec![5, 1, 2, 0, 4, 3]);
    }

    #[test]
    fn heap_pops_in_descending_order() {
        let less = |a: &f64, b: &f64| a < b;
        let mut h: Vec<f64> = Vec::new();
        for v in [3.0, 1.0, 4.0, 1.5, 5.0, 9.0, 2.0, 6.0] {
            h.push(v);
            push_heap(&mut h, less);
        }
        let mut out = Vec::new();
        while !h.is_empty() {
            pop_heap(&mut h, less);
            out.push(h.pop().unwrap());
        }
        assert_eq!(out, vec![9.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.5, 1.0]);
    }

    #[test]
    fn gini_sanity() {
        assert_eq!(gini(&[5.0, 0.0]), 0.0);
        assert!((gini(&[1.0, 1.0]) - 0.5).abs() < 1e-15);
        assert!((gini(&[1.0, 1.0, 1.0]) - 2.0 / 3.0).abs() < 1e-15);
    }
}
