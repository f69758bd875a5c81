//! The shell's geometric stiffness K_G(sigma) against plate theory's closed forms: the
//! buckling load of a simply supported plate in uniaxial compression, and the frequency
//! of a simply supported plate stiffened by tension.

use faer::sparse::SparseColMat;
use fem::assembly::{assemble, assemble_geometric};
use fem::eigen::{buckling, solve, EigenOptions};

const E: f64 = 7.0e10;
const NU: f64 = 0.3;
const T: f64 = 0.01;
const RHO: f64 = 2700.0;

/// A simply supported a x b plate (w held on the four edges, u on x = 0 and v on y = 0
/// against in-plane rigid motion), n x n elements.
fn plate(a: f64, b: f64, n: usize) -> fem::Model {
    let text = format!(
        "units = \"SI\"\n[mesh]\nrect = {{ lx = {a}, ly = {b}, nx = {n}, ny = {n} }}\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = {E:e}\nnu = {NU}\ndensity = {RHO}\nthickness = {T}\n\
         [[fix]]\nnodes = \"x0\"\ndofs = [1, 3]\n[[fix]]\nnodes = \"x1\"\ndofs = [3]\n[[fix]]\nnodes = \"y0\"\ndofs = [2, 3]\n[[fix]]\nnodes = \"y1\"\ndofs = [3]\n"
    );
    fem::Model::from_toml(&text, std::path::Path::new("plate.toml")).unwrap()
}

/// `a + s b` on their common pattern (K and K_G share [`assemble`]'s).
fn add(
    a: &SparseColMat<usize, f64>,
    s: f64,
    b: &SparseColMat<usize, f64>,
) -> SparseColMat<usize, f64> {
    assert_eq!(a.symbolic().col_ptr(), b.symbolic().col_ptr());
    let v: Vec<f64> = a
        .val()
        .iter()
        .zip(b.val())
        .map(|(x, y)| x + s * y)
        .collect();
    SparseColMat::new(a.symbolic().to_owned().unwrap(), v)
}

fn flexural_rigidity() -> f64 {
    E * T.powi(3) / (12.0 * (1.0 - NU * NU))
}

#[test]
fn simply_supported_square_plate_buckles_at_4_pi2_d_over_b2() {
    // Closed form (Timoshenko and Gere, Theory of Elastic Stability, sec. 9.2): a square
    // simply supported plate in uniaxial compression buckles in one half-wave each way at
    // N_cr = k pi^2 D / b^2, k = 4. The FE load factor (MITC4, bilinear K_G) is within
    // 0.5% of it on 16 x 16 and 32 x 32 elements (measured +0.33% and -0.21%), and closer
    // on the finer mesh.
    let ncr = 4.0 * std::f64::consts::PI.powi(2) * flexural_rigidity();
    let mut errors = Vec::new();
    for n in [16, 32] {
        let model = plate(1.0, 1.0, n);
        let sys = assemble(&model);
        let kg = assemble_geometric(&model, &vec![[-1.0, 0.0, 0.0]; model.mesh.elements.len()]);
        let opts = EigenOptions {
            modes: 2,
            ..Default::default()
        };
        let sol = buckling(&sys.k, &kg, &opts).unwrap();
        let lambda = sol.eigenvalues[0];
        errors.push(lambda / ncr - 1.0);
        // The second buckling mode, two half-waves along x: k = (m/phi + phi/m)^2 = 6.25.
        let k2 = sol.eigenvalues[1] / (std::f64::consts::PI.powi(2) * flexural_rigidity());
        assert!((k2 / 6.25 - 1.0).abs() < 0.05, "n = {n}: k2 = {k2}");
    }
    assert!(errors.iter().all(|e| e.abs() < 0.005), "{errors:?}");
    assert!(errors[1].abs() < errors[0].abs(), "{errors:?}");
}

#[test]
fn tension_stiffens_the_first_mode_by_the_closed_form_amount() {
    // Simply supported a x b plate under tension N_x (Leissa, Vibration of Plates, NASA
    // SP-160, sec. 10): rho t w_11^2 = D pi^4 (1/a^2 + 1/b^2)^2 + N_x pi^2 / a^2, so the
    // tension adds N_x pi^2 / (a^2 rho t) to w^2. The FE increase is within 1% of it.
    let (a, b) = (1.0, 0.6);
    let model = plate(a, b, 24);
    let sys = assemble(&model);
    let nx = 2.0e3; // N/m
    let kg = assemble_geometric(&model, &vec![[nx, 0.0, 0.0]; model.mesh.elements.len()]);
    let opts = EigenOptions {
        modes: 1,
        ..Default::default()
    };
    let w0 = solve(&sys.k, &sys.m, &opts).unwrap().eigenvalues[0];
    let w1 = solve(&add(&sys.k, 1.0, &kg), &sys.m, &opts)
        .unwrap()
        .eigenvalues[0];
    let pi2 = std::f64::consts::PI.powi(2);
    let free =
        flexural_rigidity() * pi2 * pi2 * (1.0 / (a * a) + 1.0 / (b * b)).powi(2) / (RHO * T);
    let gain = nx * pi2 / (a * a * RHO * T);
    assert!((w0 / free - 1.0).abs() < 0.01, "w0^2 {w0} vs {free}");
    assert!(
        ((w1 - w0) / gain - 1.0).abs() < 0.01,
        "gain {} vs {gain}",
        w1 - w0
    );
    // And a compression of the same size lowers it by as much.
    let w2 = solve(&add(&sys.k, -1.0, &kg), &sys.m, &opts)
        .unwrap()
        .eigenvalues[0];
    assert!(
        ((w0 - w2) / gain - 1.0).abs() < 0.01,
        "loss {} vs {gain}",
        w0 - w2
    );
}
