//! Scenes into dataset splits (`mkepisodes --splits train=0.8,…`).

/// `--splits`: `name=share,…` (shares ≥ 0, not all zero; plain names).
pub fn parse(s: &str) -> Result<Vec<(String, f64)>, String> {
    let mut out = Vec::new();
    for part in s.split(',') {
        let (name, share) = part
            .split_once('=')
            .ok_or_else(|| format!("--splits: `{part}` is not name=share"))?;
        let share: f64 = share
            .trim()
            .parse()
            .map_err(|e| format!("--splits: `{share}` is not a number: {e}"))?;
        if !(share.is_finite() && share >= 0.0) || name.trim().is_empty() || name.contains('/') {
            return Err(format!(
                "--splits: `{part}` needs a plain name and a share ≥ 0"
            ));
        }
        out.push((name.trim().to_string(), share));
    }
    let total: f64 = out.iter().map(|s| s.1).sum();
    if total <= 0.0 {
        return Err("--splits: the shares add up to nothing".into());
    }
    Ok(out)
}

/// Scenes to splits: a seeded shuffle, then consecutive runs in proportion
/// (largest remainders), every split with a positive share getting a scene
/// while there are enough.
pub fn assign(n: usize, splits: &[(String, f64)], seed: u64) -> Vec<usize> {
    let order = scene::rng::SplitMix64::keyed(seed, "splits").permutation(n);
    let total: f64 = splits.iter().map(|s| s.1).sum();
    let exact: Vec<f64> = splits.iter().map(|s| s.1 / total * n as f64).collect();
    let mut counts: Vec<usize> = exact.iter().map(|e| e.floor() as usize).collect();
    let mut rest = n - counts.iter().sum::<usize>();
    let mut by_remainder: Vec<usize> = (0..splits.len()).collect();
    by_remainder.sort_by(|&a, &b| {
        (exact[b] - exact[b].floor())
            .total_cmp(&(exact[a] - exact[a].floor()))
            .then(a.cmp(&b))
    });
    for &k in by_remainder.iter().cycle().take(splits.len() * 2) {
        if rest == 0 {
            break;
        }
        if splits[k].1 > 0.0 && (counts[k] == 0 || exact[k] > counts[k] as f64) {
            counts[k] += 1;
            rest -= 1;
        }
    }
    let mut split_of = vec![0; n];
    let mut at = 0;
    for (k, &c) in counts.iter().enumerate() {
        for _ in 0..c {
            if at < n {
                split_of[order[at]] = k;
                at += 1;
            }
        }
    }
    split_of
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_become_counts_by_largest_remainder() {
        let s = parse("train=0.8,val=0.1,test=0.1").unwrap();
        // 10 scenes: 8, 1, 1 exactly.
        let of = assign(10, &s, 0);
        let count = |k| of.iter().filter(|&&x| x == k).count();
        assert_eq!((count(0), count(1), count(2)), (8, 1, 1));
        // 7 scenes: exact 5.6, 0.7, 0.7 → floors 5, 0, 0; the two left go
        // to the largest remainders (val and test, 0.7 each).
        let of = assign(7, &s, 0);
        let count = |k| of.iter().filter(|&&x| x == k).count();
        assert_eq!((count(0), count(1), count(2)), (5, 1, 1));
        // The same seed, the same assignment; the shuffle depends on it.
        assert_eq!(assign(7, &s, 3), assign(7, &s, 3));
    }

    #[test]
    fn bad_shares_are_refused_with_the_part() {
        assert!(parse("train")
            .unwrap_err()
            .contains("`train` is not name=share"));
        assert!(parse("train=x")
            .unwrap_err()
            .contains("`x` is not a number"));
        assert!(parse("a/b=1").unwrap_err().contains("plain name"));
        assert!(parse("train=0,val=0")
            .unwrap_err()
            .contains("add up to nothing"));
    }
}
