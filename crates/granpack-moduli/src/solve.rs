//! The reduced grain system and its two solvers: the direct sparse Cholesky with the singularity
//! probe and iterative refinement, and block-Jacobi preconditioned CG.

use super::*;

/// Reduced grain matrix (full symmetric storage) and reduced grain–strain coupling.
pub(crate) fn reduced_system(
    asm: &assembly::Assembled,
    red: &Reduction,
) -> Result<(SparseColMat<usize, f64>, Mat<f64>), ModuliError> {
    let nr = red.n_reduced;
    let mut trips: Vec<Triplet<usize, usize, f64>> = Vec::new();
    let mut emit = |p: usize, q: usize, b: &M6, mirror: bool| {
        let r = red.project(p, q, b);
        let ou = red.units[red.unit_of[p].0].offset;
        let ov = red.units[red.unit_of[q].0].offset;
        for a in 0..r.nrows() {
            for c in 0..r.ncols() {
                let v = r[(a, c)];
                if v != 0.0 {
                    trips.push(Triplet::new(ou + a, ov + c, v));
                    if mirror {
                        trips.push(Triplet::new(ov + c, ou + a, v));
                    }
                }
            }
        }
    };
    for (p, b) in asm.diag.iter().enumerate() {
        emit(p, p, b, false);
    }
    for (p, q, b) in &asm.offdiag {
        emit(*p, *q, b, true);
    }
    let a = SparseColMat::try_new_from_triplets(nr, nr, &trips)
        .map_err(|e| ModuliError::LinearAlgebra(format!("{e:?}")))?;
    let mut kqe = Mat::<f64>::zeros(nr, 6);
    for (p, c) in asm.coupling.iter().enumerate() {
        let r = red.project_left(p, c);
        let o = red.units[red.unit_of[p].0].offset;
        for a in 0..r.nrows() {
            for b in 0..6 {
                kqe[(o + a, b)] += r[(a, b)];
            }
        }
    }
    Ok((a, kqe))
}

pub(crate) fn residuals(
    a: &SparseColMat<usize, f64>,
    x: &Mat<f64>,
    b: &Mat<f64>,
) -> (Mat<f64>, Vec<f64>) {
    let n = b.nrows();
    let mut r = Mat::<f64>::zeros(n, b.ncols());
    let mut rel = Vec::with_capacity(b.ncols());
    let mut ax = vec![0.0; n];
    for k in 0..b.ncols() {
        let xk: Vec<f64> = (0..n).map(|i| x[(i, k)]).collect();
        cg::spmv(a, &xk, &mut ax);
        let mut num = 0.0;
        let mut den = 0.0;
        for i in 0..n {
            let v = b[(i, k)] - ax[i];
            r[(i, k)] = v;
            num += v * v;
            den += b[(i, k)] * b[(i, k)];
        }
        rel.push(if den > 0.0 { (num / den).sqrt() } else { 0.0 });
    }
    (r, rel)
}

/// Deterministic pseudo-random numbers in [−1, 1) (splitmix64).
pub(crate) fn probe_vector(n: usize) -> Vec<f64> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

pub(crate) struct SolveOutput {
    pub(crate) x: Mat<f64>,
    pub(crate) residual: f64,
    pub(crate) probe_residual: Option<f64>,
    pub(crate) iterations: Option<usize>,
    pub(crate) factor_nonzeros: Option<usize>,
    pub(crate) ordering: Option<Ordering>,
    pub(crate) mechanisms: bool,
    pub(crate) symbolic: f64,
    pub(crate) factorization: f64,
    pub(crate) solve: f64,
}

pub(crate) fn floppy_error(red: &Reduction, st: &Structure, detail: String) -> ModuliError {
    ModuliError::FloppyModes {
        modes: red.floppy_modes,
        grains: red
            .floppy_grains
            .iter()
            .take(20)
            .map(|&g| st.grains[g])
            .collect(),
        detail,
    }
}

pub(crate) fn dof_permutation(red: &Reduction, st: &Structure, network: &Network) -> Vec<usize> {
    let pos: Vec<DVec3> = st
        .grains
        .iter()
        .map(|&g| {
            let l = network.cell_lengths;
            let p = network.positions[g];
            p - (p / l).floor() * l
        })
        .collect();
    let order = ordering::nested_dissection(&pos, &st.neighbours);
    let mut done = vec![false; red.units.len()];
    let mut perm = Vec::with_capacity(red.n_reduced);
    for g in order {
        let u = red.unit_of[g].0;
        if !done[u] {
            done[u] = true;
            let unit = &red.units[u];
            perm.extend(unit.offset..unit.offset + unit.k);
        }
    }
    perm
}

pub(crate) fn solve_direct(
    a: &SparseColMat<usize, f64>,
    kqe: &Mat<f64>,
    red: &Reduction,
    st: &Structure,
    network: &Network,
    ordering: Ordering,
    options: &ModuliOptions,
) -> Result<SolveOutput, ModuliError> {
    let n = a.nrows();
    let t0 = Instant::now();
    let symbolic_for = |ordering: Ordering| {
        let perm_storage;
        let ord = match ordering {
            Ordering::Geometric => {
                let fwd = dof_permutation(red, st, network);
                let mut inv = vec![0usize; n];
                for (new, &old) in fwd.iter().enumerate() {
                    inv[old] = new;
                }
                perm_storage = faer::perm::Perm::new_checked(
                    fwd.into_boxed_slice(),
                    inv.into_boxed_slice(),
                    n,
                );
                SymmetricOrdering::Custom(perm_storage.as_ref())
            }
            _ => SymmetricOrdering::Amd,
        };
        factorize_symbolic_cholesky(a.symbolic(), Side::Lower, ord, Default::default())
            .map_err(|e| ModuliError::LinearAlgebra(format!("{e:?}")))
    };
    let (symbolic, used) = match ordering {
        Ordering::Auto => {
            let amd = symbolic_for(Ordering::Amd)?;
            let geo = symbolic_for(Ordering::Geometric)?;
            if geo.len_val() < amd.len_val() {
                (geo, Ordering::Geometric)
            } else {
                (amd, Ordering::Amd)
            }
        }
        o => (symbolic_for(o)?, o),
    };
    let t1 = Instant::now();
    let par = faer::get_global_parallelism();
    let mut values = vec![0.0f64; symbolic.len_val()];
    let mut mem =
        MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()));
    let plain = symbolic
        .factorize_numeric_llt(
            &mut values,
            a.as_ref(),
            Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map(|_| ())
        .map_err(|e| format!("the grain stiffness matrix is not positive definite ({e:?})"));
    let t2 = Instant::now();
    let mut factorization = (t2 - t1).as_secs_f64();
    let mut solve_mem = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(7, par));
    let mechanism: String;
    if let Err(msg) = plain {
        mechanism = msg;
    } else {
        let llt = faer::sparse::linalg::cholesky::LltRef::new(&symbolic, &values);
        // Right-hand sides: the six strain columns and the probe.
        let probe = probe_vector(n);
        let b = Mat::from_fn(n, 7, |i, k| if k < 6 { kqe[(i, k)] } else { probe[i] });
        let mut x = b.clone();
        llt.solve_in_place_with_conj(Conj::No, x.as_mut(), par, MemStack::new(&mut solve_mem));
        // One step of iterative refinement.
        let (mut r, _) = residuals(a, &x, &b);
        llt.solve_in_place_with_conj(Conj::No, r.as_mut(), par, MemStack::new(&mut solve_mem));
        for k in 0..7 {
            for i in 0..n {
                x[(i, k)] += r[(i, k)];
            }
        }
        let (_, rel) = residuals(a, &x, &b);
        let residual = rel[..6].iter().cloned().fold(0.0, f64::max);
        let probe_residual = rel[6];
        let regular = probe_residual <= options.singularity_tolerance
            && residual <= options.singularity_tolerance;
        if regular {
            return Ok(SolveOutput {
                x: Mat::from_fn(n, 6, |i, k| x[(i, k)]),
                residual,
                probe_residual: Some(probe_residual),
                iterations: None,
                factor_nonzeros: Some(symbolic.len_val()),
                ordering: Some(used),
                mechanisms: false,
                symbolic: (t1 - t0).as_secs_f64(),
                factorization,
                solve: t2.elapsed().as_secs_f64(),
            });
        }
        mechanism = format!(
            "the factorized grain matrix is numerically singular (probe residual {probe_residual:.3e}, strain residual {residual:.3e})"
        );
    }
    // A non-local mechanism (or a disconnected cluster) remains.
    let msg = mechanism;
    if options.floppy == FloppyPolicy::Error {
        return Err(floppy_error(
            red,
            st,
            format!("{msg}: a non-local mechanism remains"),
        ));
    }
    // Shifted factorization M = K + τ diag(K) as the preconditioner of CG on K itself: the
    // mechanisms are exact null vectors orthogonal to the load, CG converges on the range and
    // the strain response is exact; if the load is not in the range, a mechanism deforms the
    // cell and there is no rigidity.
    let t3 = Instant::now();
    let tau = 1e-9;
    let mut shifted = a.clone();
    {
        let (sym, val) = shifted.parts_mut();
        let col_ptr = sym.col_ptr();
        let row_idx = sym.row_idx();
        for j in 0..n {
            for t in col_ptr[j]..col_ptr[j + 1] {
                if row_idx[t] == j {
                    val[t] *= 1.0 + tau;
                }
            }
        }
    }
    symbolic
        .factorize_numeric_llt(
            &mut values,
            shifted.as_ref(),
            Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map_err(|e| {
            floppy_error(
                red,
                st,
                format!("{msg}; the shifted matrix K + τ diag(K) is not positive definite either ({e:?})"),
            )
        })?;
    factorization += t3.elapsed().as_secs_f64();
    let llt = faer::sparse::linalg::cholesky::LltRef::new(&symbolic, &values);
    let t4 = Instant::now();
    let mut tmp = Mat::<f64>::zeros(n, 6);
    let mut precond = |r: &[f64], z: &mut [f64]| {
        for i in 0..n {
            for k in 0..6 {
                tmp[(i, k)] = r[6 * i + k];
            }
        }
        llt.solve_in_place_with_conj(Conj::No, tmp.as_mut(), par, MemStack::new(&mut solve_mem));
        for i in 0..n {
            for k in 0..6 {
                z[6 * i + k] = tmp[(i, k)];
            }
        }
    };
    let b: Vec<f64> = (0..n * 6).map(|t| kqe[(t / 6, t % 6)]).collect();
    let (xv, _iterations, residual) = cg::pcg6_with(a, &mut precond, &b, 1e-14, 300);
    if residual > options.singularity_tolerance {
        return Err(ModuliError::NoRigidity {
            ratio: 0.0,
            direction: [0.0; 6],
            grains: st.grains.len(),
            contacts: st.contacts.len(),
        });
    }
    Ok(SolveOutput {
        x: Mat::from_fn(n, 6, |i, k| xv[6 * i + k]),
        residual,
        probe_residual: None,
        iterations: None,
        factor_nonzeros: Some(symbolic.len_val()),
        ordering: Some(used),
        mechanisms: true,
        symbolic: (t1 - t0).as_secs_f64(),
        factorization,
        solve: t4.elapsed().as_secs_f64(),
    })
}

pub(crate) fn solve_cg(
    a: &SparseColMat<usize, f64>,
    kqe: &Mat<f64>,
    red: &Reduction,
    tolerance: f64,
    max_iterations: usize,
) -> Result<SolveOutput, ModuliError> {
    let n = a.nrows();
    let t0 = Instant::now();
    let b: Vec<f64> = (0..n * 6).map(|t| kqe[(t / 6, t % 6)]).collect();
    let (xv, iterations, residual) = cg::pcg6(a, red, &b, tolerance, max_iterations);
    let x = Mat::from_fn(n, 6, |i, k| xv[6 * i + k]);
    let converged = residual <= tolerance.max(1e-15) * 10.0;
    if !converged {
        return Err(ModuliError::NotConverged {
            iterations,
            residual,
        });
    }
    Ok(SolveOutput {
        x,
        residual,
        probe_residual: None,
        iterations: Some(iterations),
        factor_nonzeros: None,
        ordering: None,
        mechanisms: false,
        symbolic: 0.0,
        factorization: 0.0,
        solve: t0.elapsed().as_secs_f64(),
    })
}
