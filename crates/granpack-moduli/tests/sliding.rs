//! The `sliding` option of the moduli: contacts at the Coulomb limit lose their tangential
//! stiffness along the sliding direction only.

use granpack_moduli::networks::fcc_hertz_mindlin;
use granpack_moduli::{DVec3, ModuliError, ModuliOptions, SlidingContacts, affine_moduli, compute};

const MU: f64 = 0.3;

/// An FCC crystal where every other contact carries `F_T` at `ratio · μ F_N` along a tangent
/// direction that turns from contact to contact.
fn crystal(ratio: f64) -> granpack_moduli::Network {
    let alpha_t = 2.0 * (1.0 - 0.3) / (2.0 - 0.3);
    let mut net = fcc_hertz_mindlin(2, 1e-3, 2.668891720e-8, 70e9 / (1.0 - 0.09), alpha_t);
    for (k, c) in net.contacts.iter_mut().enumerate() {
        if k % 2 == 0 {
            let a = DVec3::new(1.0, 0.3 * k as f64, -0.7).normalize();
            let t = (a - c.normal * a.dot(c.normal)).normalize();
            c.tangential_force = t * ratio * MU * c.normal_force;
        }
    }
    net
}

fn sliding(level: f64) -> ModuliOptions {
    ModuliOptions {
        sliding: SlidingContacts::Sliding {
            friction: MU,
            mobilization: level,
        },
        ..ModuliOptions::default()
    }
}

#[test]
fn contacts_below_the_mobilization_level_stay_elastic() {
    let net = crystal(0.9);
    let e = compute(&net, &ModuliOptions::default()).unwrap();
    let s = compute(&net, &sliding(0.95)).unwrap();
    assert_eq!(e.stiffness, s.stiffness);
    let s = compute(&net, &sliding(0.85)).unwrap();
    assert!(
        s.shear < e.shear * (1.0 - 1e-3),
        "{} vs {}",
        s.shear,
        e.shear
    );
}

/// The affine tensor with sliding contacts against a hand sum with the remaining tangential
/// direction written as `s = n × t` (a different expression from the crate's
/// `1 − n⊗n − t⊗t`): `C_aff = (1/V) Σ E(r)ᵀ K E(r)`, `K = K_N n⊗n + K_T s⊗s` when sliding.
#[test]
fn affine_tensor_of_sliding_contacts_keeps_k_t_across_the_sliding_direction() {
    let net = crystal(1.0);
    let got = affine_moduli(&net, &sliding(1.0 - 1e-9)).stiffness;
    let mut want = [[0.0; 6]; 6];
    let mut sliding_contacts = 0;
    for c in &net.contacts {
        let n = c.normal;
        let r = net.branch(c);
        let ft = c.tangential_force.length();
        let k = |u: DVec3| -> DVec3 {
            let mut f = n * (c.normal_stiffness * n.dot(u));
            if ft > 0.0 {
                let s = n.cross(c.tangential_force / ft);
                f += s * (c.tangential_stiffness * s.dot(u));
            } else {
                f += (u - n * n.dot(u)) * c.tangential_stiffness;
            }
            f
        };
        sliding_contacts += (ft > 0.0) as usize;
        // Column b of E(r): ε·r for the unit Voigt strain b (engineering shear).
        let col = |b: usize| -> DVec3 {
            match b {
                0 => DVec3::new(r.x, 0.0, 0.0),
                1 => DVec3::new(0.0, r.y, 0.0),
                2 => DVec3::new(0.0, 0.0, r.z),
                3 => DVec3::new(0.0, 0.5 * r.z, 0.5 * r.y),
                4 => DVec3::new(0.5 * r.z, 0.0, 0.5 * r.x),
                _ => DVec3::new(0.5 * r.y, 0.5 * r.x, 0.0),
            }
        };
        for a in 0..6 {
            for b in 0..6 {
                want[a][b] += col(a).dot(k(col(b))) / net.volume();
            }
        }
    }
    assert!(sliding_contacts > 0);
    for a in 0..6 {
        for b in 0..6 {
            assert!(
                (got[a][b] - want[a][b]).abs() <= 1e-12 * want[0][0],
                "C_aff[{a}][{b}] {} vs {}",
                got[a][b],
                want[a][b]
            );
        }
    }
}

#[test]
fn bad_sliding_options_name_the_field() {
    let net = crystal(1.0);
    for (opt, field) in [
        (sliding(0.0), "sliding.mobilization"),
        (sliding(1.5), "sliding.mobilization"),
        (
            ModuliOptions {
                sliding: SlidingContacts::Sliding {
                    friction: f64::NAN,
                    mobilization: 1.0,
                },
                ..ModuliOptions::default()
            },
            "sliding.friction",
        ),
    ] {
        match compute(&net, &opt) {
            Err(ModuliError::Param(e)) => assert_eq!(e.field, field),
            other => panic!("expected a parameter error on {field}, got {other:?}"),
        }
    }
}
