//! Recursive removal of rattlers: the grains that cannot carry force.

/// Mark the rattlers of a contact network of `n_grains` grains.
///
/// `contacts` lists the force-carrying contacts as grain index pairs. A grain with fewer than
/// `min_contacts` remaining contacts cannot be in equilibrium under contact forces alone (2 with
/// friction, 4 without, SPEC §6); it is removed together with its contacts, which may make its
/// neighbours rattlers in turn. Returns `is_rattler[i]`.
///
/// ```
/// // A triangle of grains 0-1-2 plus a grain 3 touching only grain 0.
/// let r = granpack_core::rattlers(4, &[(0, 1), (1, 2), (2, 0), (0, 3)], 2);
/// assert_eq!(r, vec![false, false, false, true]);
/// ```
pub fn rattlers(n_grains: usize, contacts: &[(usize, usize)], min_contacts: usize) -> Vec<bool> {
    let mut degree = vec![0usize; n_grains];
    for &(i, j) in contacts {
        degree[i] += 1;
        degree[j] += 1;
    }
    // Adjacency in compressed form.
    let mut start = vec![0usize; n_grains + 1];
    for i in 0..n_grains {
        start[i + 1] = start[i] + degree[i];
    }
    let mut fill = start.clone();
    let mut adj = vec![0usize; start[n_grains]];
    for &(i, j) in contacts {
        adj[fill[i]] = j;
        fill[i] += 1;
        adj[fill[j]] = i;
        fill[j] += 1;
    }
    let mut removed = vec![false; n_grains];
    let mut stack: Vec<usize> = (0..n_grains)
        .filter(|&i| degree[i] < min_contacts)
        .collect();
    for &i in &stack {
        removed[i] = true;
    }
    while let Some(i) = stack.pop() {
        for &j in &adj[start[i]..start[i + 1]] {
            if !removed[j] {
                degree[j] -= 1;
                if degree[j] < min_contacts {
                    removed[j] = true;
                    stack.push(j);
                }
            }
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_unravels_completely() {
        // A chain 0-1-2-3 has ends with one contact: everything goes with friction (min 2).
        assert_eq!(rattlers(4, &[(0, 1), (1, 2), (2, 3)], 2), vec![true; 4]);
        // A ring survives with friction but not without (min 4).
        let ring = [(0, 1), (1, 2), (2, 3), (3, 0)];
        assert_eq!(rattlers(4, &ring, 2), vec![false; 4]);
        assert_eq!(rattlers(4, &ring, 4), vec![true; 4]);
    }
}
