//! The per-contact lever arms and the weak-contact rule of the stiffness matrix.

use granpack_moduli::{DVec3, Network};
use granpack_moduli::{
    ModuliOptions, WeakContacts, compute, networks::jittered_fcc, statistics, stiffness_action,
};

fn net() -> Network {
    jittered_fcc(2, 3, 0.02, 0.8)
}

/// A network without arms (an old file) is solved with the radii: bit for bit the same as the
/// arms set to the radii, and its JSON without the fields loads.
#[test]
fn missing_arms_are_the_radii() {
    let a = net();
    let mut b = a.clone();
    for c in &mut b.contacts {
        c.arm_i = Some(b.radii[c.i]);
        c.arm_j = Some(b.radii[c.j]);
    }
    let o = ModuliOptions::default();
    let (ma, mb) = (compute(&a, &o).unwrap(), compute(&b, &o).unwrap());
    assert_eq!(ma.stiffness, mb.stiffness);
    let mut v = serde_json::to_value(&b).unwrap();
    for c in v["contacts"].as_array_mut().unwrap() {
        c.as_object_mut().unwrap().remove("arm_i");
        c.as_object_mut().unwrap().remove("arm_j");
    }
    let old: Network = serde_json::from_value(v).unwrap();
    assert!(old.contacts.iter().all(|c| c.arm_i.is_none()));
    assert_eq!(compute(&old, &o).unwrap().stiffness, ma.stiffness);
}

/// The arms scale the rotation columns: a pure rotation θ of one grain moves its contact points
/// by ℓ θ × n, so the net force on the grain changes in proportion to ℓ (with no tangential
/// force and no geometric terms, exactly), and a bad arm is refused by name.
#[test]
fn arms_scale_the_rotation_response() {
    let mut a = net();
    for c in &mut a.contacts {
        c.tangential_force = DVec3::ZERO;
    }
    let n = a.positions.len();
    let g = a.contacts[0].i;
    let mut theta = vec![DVec3::ZERO; n];
    theta[g] = DVec3::new(1e-9, -2e-9, 0.5e-9);
    let zero = vec![DVec3::ZERO; n];
    let o = ModuliOptions::default();
    let full = stiffness_action(&a, &o, &zero, &theta, [0.0; 6]).unwrap();
    let mut b = a.clone();
    for c in &mut b.contacts {
        c.arm_i = Some(0.9 * b.radii[c.i]);
        c.arm_j = Some(0.9 * b.radii[c.j]);
    }
    let short = stiffness_action(&b, &o, &zero, &theta, [0.0; 6]).unwrap();
    let f = full.forces[g];
    assert!(f.length() > 0.0);
    assert!((short.forces[g] - 0.9 * f).length() <= 1e-12 * f.length());
    // torques: arm × arm
    let t = full.torques[g];
    assert!((short.torques[g] - 0.81 * t).length() <= 1e-12 * t.length());
    b.contacts[3].arm_j = Some(-1.0);
    let e = compute(&b, &o).unwrap_err().to_string();
    assert!(e.contains("contact 3: arm_j"), "{e}");
}

/// Weak contacts: with `Keep` they add their stiffness (moduli up, no rattler change, the
/// statistics still count only the force-carrying contacts); with `Drop` they are gone.
#[test]
fn weak_contacts_are_kept_as_springs_without_changing_the_backbone() {
    let a = net();
    let mut forces: Vec<f64> = a.contacts.iter().map(|c| c.normal_force).collect();
    forces.sort_by(f64::total_cmp);
    // the weakest 3 % of the contacts fall below the threshold
    let threshold = forces[forces.len() * 3 / 100];
    let keep = ModuliOptions {
        force_threshold: threshold,
        ..ModuliOptions::default()
    };
    let drop = ModuliOptions {
        weak_contacts: WeakContacts::Drop,
        ..keep.clone()
    };
    let weak = a
        .contacts
        .iter()
        .filter(|c| c.normal_force <= threshold)
        .count();
    assert!(weak >= 2);
    let (mk, md) = (compute(&a, &keep).unwrap(), compute(&a, &drop).unwrap());
    assert_eq!(mk.rattlers, md.rattlers);
    assert_eq!(mk.contacts, md.contacts);
    assert_eq!((mk.weak_contacts, md.weak_contacts), (weak, 0));
    assert!(mk.bulk > md.bulk && mk.shear > md.shear);
    let (sk, sd) = (statistics(&a, &keep), statistics(&a, &drop));
    assert_eq!(sk.contacts, sd.contacts);
    assert_eq!(sk.contacts, a.contacts.len() - weak);
}
