//! The force-carrying structure: the backbone (contacts above the force threshold, rattlers
//! removed recursively) and its grains and contacts in the matrix's numbering.

use super::*;

/// The force-carrying structure.
pub(crate) struct Structure {
    /// Input index of each structure grain.
    pub(crate) grains: Vec<usize>,
    pub(crate) contacts: Vec<StructContact>,
    /// Rattler flags and kept contacts, in the input's numbering.
    pub(crate) backbone: Backbone,
    pub(crate) rattlers: usize,
    pub(crate) degree: Vec<usize>,
    pub(crate) frictional: Vec<bool>,
    pub(crate) neighbours: Vec<Vec<usize>>,
}

/// The force-carrying structure of `network` under `options`: contacts with
/// `F_N > force_threshold`, then recursive rattler removal ([`granpack_core::rattlers`]) with
/// `min_contacts`. This is the one definition of the backbone: [`compute`], [`affine_moduli`],
/// [`statistics`] and the state measurements of `granpack-protocol` all call it.
pub fn backbone(network: &Network, options: &ModuliOptions) -> Backbone {
    let n = network.positions.len();
    let carrying: Vec<usize> = (0..network.contacts.len())
        .filter(|&k| network.contacts[k].normal_force > options.force_threshold)
        .collect();
    let pairs: Vec<(usize, usize)> = carrying
        .iter()
        .map(|&k| (network.contacts[k].i, network.contacts[k].j))
        .collect();
    let rattler = granpack_core::rattlers(n, &pairs, options.min_contacts);
    let contacts = carrying
        .into_iter()
        .filter(|&k| !rattler[network.contacts[k].i] && !rattler[network.contacts[k].j])
        .collect();
    Backbone { rattler, contacts }
}

pub(crate) fn structure(network: &Network, options: &ModuliOptions) -> Structure {
    let n = network.positions.len();
    let is_carrying = |c: &NetworkContact| c.normal_force > options.force_threshold;
    let bb = backbone(network, options);
    let rattler = &bb.rattler;
    let mut index = vec![usize::MAX; n];
    let mut grains = Vec::new();
    for g in 0..n {
        if !rattler[g] {
            index[g] = grains.len();
            grains.push(g);
        }
    }
    let m = grains.len();
    let mut contacts = Vec::new();
    let mut degree = vec![0; m];
    let mut frictional = vec![false; m];
    let mut neighbours = vec![Vec::new(); m];
    for c in &network.contacts {
        let carrying = is_carrying(c);
        if rattler[c.i]
            || rattler[c.j]
            || (!carrying && options.weak_contacts == WeakContacts::Drop)
        {
            continue;
        }
        let (p, q) = (index[c.i], index[c.j]);
        degree[p] += 1;
        degree[q] += 1;
        if c.tangential_stiffness > 0.0 {
            frictional[p] = true;
            frictional[q] = true;
        }
        if p != q {
            neighbours[p].push(q);
            neighbours[q].push(p);
        }
        let (arm_i, arm_j) = c.arms(network);
        contacts.push(StructContact {
            p,
            q,
            arm_ratio_p: arm_i / network.radii[c.i],
            arm_ratio_q: arm_j / network.radii[c.j],
            branch: network.branch(c),
            normal: c.normal,
            kn: c.normal_stiffness,
            kt: c.tangential_stiffness,
            fn_: c.normal_force,
            ft: c.tangential_force,
            carrying,
            slide: options.sliding.direction(c).unwrap_or(DVec3::ZERO),
        });
    }
    for nb in neighbours.iter_mut() {
        nb.sort_unstable();
        nb.dedup();
    }
    Structure {
        grains,
        contacts,
        backbone: bb,
        rattlers: n - m,
        degree,
        frictional,
        neighbours,
    }
}
