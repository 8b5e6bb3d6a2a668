//! PrefixSpan (Pei et al. 2001/2004) over sequences of single items, as the `prefixspan`
//! Python package (0.5.2) computes it: the support of a pattern is the number of **sequences**
//! that contain it as a subsequence (gaps allowed), docs/algorithms.md#control-modes-and-prefixspan.
//!
//! [`prefixspan`] projects by the first occurrence (classic PrefixSpan). [`prefixspan_gap`]
//! adds a gap constraint — consecutive pattern items at most `max_gap` positions apart
//! (`max_gap = 1`: contiguous) — which needs every occurrence, so it projects on the set of
//! match end positions per sequence. [`closed`] keeps the patterns that have no proper
//! super-pattern of equal support among those given. Output order: depth first, items of each
//! extension in ascending `Ord` order (the Python package uses first-seen order; compare as
//! sets).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A frequent pattern and its support (number of sequences containing it).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Pattern<T> {
    /// The items, in order.
    pub items: Vec<T>,
    /// Number of sequences that contain the pattern.
    pub support: usize,
}

/// All patterns of length 1..=`max_len` with support ≥ `min_support` (support ≥ 1 always), no
/// gap constraint.
pub fn prefixspan<T: Ord + Clone>(
    db: &[Vec<T>],
    min_support: usize,
    max_len: usize,
) -> Vec<Pattern<T>> {
    mine(db, min_support, max_len, None)
}

/// Like [`prefixspan`], with consecutive pattern items at most `max_gap` ≥ 1 positions apart in
/// the sequence (1 = adjacent). `max_gap = 0` finds nothing longer than 1.
pub fn prefixspan_gap<T: Ord + Clone>(
    db: &[Vec<T>],
    min_support: usize,
    max_len: usize,
    max_gap: usize,
) -> Vec<Pattern<T>> {
    mine(db, min_support, max_len, Some(max_gap))
}

/// A projected database: per sequence containing the prefix, the positions where a match of
/// the prefix can end (only the earliest without a gap constraint).
type Projection = Vec<(usize, Vec<usize>)>;

fn mine<T: Ord + Clone>(
    db: &[Vec<T>],
    min_support: usize,
    max_len: usize,
    max_gap: Option<usize>,
) -> Vec<Pattern<T>> {
    let min_support = min_support.max(1);
    let mut out = Vec::new();
    if max_len == 0 {
        return out;
    }
    // Length-1 patterns: every occurrence is a possible end.
    let mut first: BTreeMap<&T, Projection> = BTreeMap::new();
    for (s, seq) in db.iter().enumerate() {
        for (p, item) in seq.iter().enumerate() {
            let e = first.entry(item).or_default();
            match e.last_mut() {
                Some((ls, ends)) if *ls == s => {
                    if max_gap.is_some() {
                        ends.push(p);
                    }
                }
                _ => e.push((s, vec![p])),
            }
        }
    }
    let mut prefix = Vec::new();
    for (item, proj) in first {
        if proj.len() >= min_support {
            prefix.push(item.clone());
            grow(
                db,
                &mut prefix,
                proj,
                min_support,
                max_len,
                max_gap,
                &mut out,
            );
            prefix.pop();
        }
    }
    out
}

fn grow<T: Ord + Clone>(
    db: &[Vec<T>],
    prefix: &mut Vec<T>,
    proj: Projection,
    min_support: usize,
    max_len: usize,
    max_gap: Option<usize>,
    out: &mut Vec<Pattern<T>>,
) {
    out.push(Pattern {
        items: prefix.clone(),
        support: proj.len(),
    });
    if prefix.len() >= max_len {
        return;
    }
    let mut next: BTreeMap<&T, Projection> = BTreeMap::new();
    for (s, ends) in &proj {
        let seq = &db[*s];
        match max_gap {
            None => {
                // Suffix after the first occurrence; each item's first position in it.
                let start = ends[0] + 1;
                for (p, item) in seq.iter().enumerate().skip(start) {
                    let e = next.entry(item).or_default();
                    if e.last().is_none_or(|(ls, _)| ls != s) {
                        e.push((*s, vec![p]));
                    }
                }
            }
            Some(gap) => {
                // Positions q with e < q ≤ e + gap for some end e (ends ascending).
                let mut reach = vec![false; seq.len()];
                for &e in ends {
                    for r in reach
                        .iter_mut()
                        .take((e + gap + 1).min(seq.len()))
                        .skip(e + 1)
                    {
                        *r = true;
                    }
                }
                for (q, item) in seq.iter().enumerate() {
                    if !reach[q] {
                        continue;
                    }
                    let e = next.entry(item).or_default();
                    match e.last_mut() {
                        Some((ls, v)) if ls == s => v.push(q),
                        _ => e.push((*s, vec![q])),
                    }
                }
            }
        }
    }
    for (item, p) in next {
        if p.len() >= min_support {
            prefix.push(item.clone());
            grow(db, prefix, p, min_support, max_len, max_gap, out);
            prefix.pop();
        }
    }
}

/// Whether `a` is a subsequence of `b` (gaps allowed).
pub fn is_subsequence<T: PartialEq>(a: &[T], b: &[T]) -> bool {
    let mut it = b.iter();
    a.iter().all(|x| it.any(|y| y == x))
}

/// The closed patterns among `patterns`: those with no proper super-pattern (a longer pattern
/// containing it as a subsequence) of the same support in the list. Given every frequent
/// pattern (no `max_len` cut), this is the set of closed frequent patterns.
pub fn closed<T: Ord + Clone>(patterns: &[Pattern<T>]) -> Vec<Pattern<T>> {
    patterns
        .iter()
        .filter(|p| {
            !patterns.iter().any(|q| {
                q.support == p.support
                    && q.items.len() > p.items.len()
                    && is_subsequence(&p.items, &q.items)
            })
        })
        .cloned()
        .collect()
}

/// Support of `pattern` in `db` (number of sequences containing it; with `max_gap`, with
/// consecutive items at most that far apart).
pub fn support<T: PartialEq>(db: &[Vec<T>], pattern: &[T], max_gap: Option<usize>) -> usize {
    db.iter()
        .filter(|seq| contains(seq, pattern, max_gap))
        .count()
}

fn contains<T: PartialEq>(seq: &[T], pattern: &[T], max_gap: Option<usize>) -> bool {
    let Some(gap) = max_gap else {
        return is_subsequence(pattern, seq);
    };
    let Some((head, tail)) = pattern.split_first() else {
        return true;
    };
    // Set of reachable end positions, advanced item by item.
    let mut ends: Vec<usize> = (0..seq.len()).filter(|&i| &seq[i] == head).collect();
    for item in tail {
        let next: Vec<usize> = seq
            .iter()
            .enumerate()
            .filter(|&(q, v)| v == item && ends.iter().any(|&e| e < q && q <= e + gap))
            .map(|(q, _)| q)
            .collect();
        if next.is_empty() {
            return false;
        }
        ends = next;
    }
    !ends.is_empty()
}

/// Confidence of "A then B": `sup(A·B)/sup(A)`, `None` when `sup(A) = 0`.
pub fn confidence<T: PartialEq + Clone>(
    db: &[Vec<T>],
    a: &[T],
    b: &[T],
    max_gap: Option<usize>,
) -> Option<f64> {
    let sa = support(db, a, max_gap);
    if sa == 0 {
        return None;
    }
    let ab: Vec<T> = a.iter().chain(b).cloned().collect();
    Some(support(db, &ab, max_gap) as f64 / sa as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn db() -> Vec<Vec<&'static str>> {
        vec![
            vec!["T+E+", "T+E0", "T0E0", "T0E-", "T0E0"],
            vec!["T+E+", "T0E+", "T+E0", "T0E0", "T0E-"],
            vec!["T0E0", "T+E+", "T+E0", "T0E-"],
            vec!["T+E+", "T+E0", "T0E-", "T0E0"],
        ]
    }

    #[test]
    fn reference_database() {
        let pats = prefixspan(&db(), 3, usize::MAX);
        assert_eq!(pats.len(), 12, "{pats:?}");
        let sup = |items: &[&str]| pats.iter().find(|p| p.items == items).map(|p| p.support);
        assert_eq!(sup(&["T+E+", "T+E0", "T0E-"]), Some(4));
        assert_eq!(sup(&["T+E+", "T+E0", "T0E0"]), Some(3));
        for p in &pats {
            assert_eq!(support(&db(), &p.items, None), p.support, "{p:?}");
        }
        let mut c: Vec<(usize, Vec<&str>)> = closed(&pats)
            .into_iter()
            .map(|p| (p.support, p.items))
            .collect();
        c.sort();
        assert_eq!(
            c,
            vec![
                (3, vec!["T+E+", "T+E0", "T0E0"]),
                (3, vec!["T0E0", "T0E-"]),
                (4, vec!["T+E+", "T+E0", "T0E-"]),
                (4, vec!["T0E0"]),
            ]
        );
    }

    #[test]
    fn gap_constraint() {
        let d = db();
        // Adjacent only: T+E+ → T+E0 is adjacent in 3 of 4 sequences.
        let pats = prefixspan_gap(&d, 1, 2, 1);
        let s = pats
            .iter()
            .find(|p| p.items == ["T+E+", "T+E0"])
            .map(|p| p.support);
        assert_eq!(s, Some(3));
        for p in &pats {
            assert_eq!(support(&d, &p.items, Some(1)), p.support, "{p:?}");
        }
        // A large gap is no constraint.
        assert_eq!(
            prefixspan_gap(&d, 2, 9, 100),
            prefixspan(&d, 2, 9),
            "gap ≥ length must equal unconstrained"
        );
        assert_eq!(confidence(&d, &["T+E+"], &["T+E0"], Some(1)), Some(0.75));
        assert_eq!(confidence(&d, &["X"], &["T+E0"], None), None);
    }
}
