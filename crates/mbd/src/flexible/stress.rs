//! Stress recovery during a run (`[outputs] stress`): a flexible body's stress modes
//! (`modal::StressModes`, the stresses of each mode shape at the stored elements'
//! centroids) restricted to its active modes, summed with the modal coordinates,
//! `sigma = sum_a eta_a sigma_a` (stresses are linear in the deformation), then von Mises
//! per surface and the transverse shear magnitude per element; allocation-free with the
//! caller's scratch row.

use modal::StressModes;

/// A body's stress modes on its active modes: `values[a * row + j]`.
#[derive(Clone, Debug)]
pub struct StressTable {
    pub elements: Vec<u32>,
    pub offsets: Vec<u32>,
    pub core: Vec<bool>,
    pub row: usize,
    pub values: Vec<f64>,
}

/// The peaks of one state over a body's stored elements.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StressPeaks {
    /// The largest surface von Mises stress (a sandwich's face sheets) and its element.
    pub face_vm: f64,
    pub face_elem: u32,
    /// The largest transverse shear magnitude (a sandwich's core shear) and its element.
    pub core_shear: f64,
    pub core_elem: u32,
}

impl StressTable {
    /// The file's stress modes for the active modes `idx` (0-based file indices).
    pub fn new(s: &StressModes, idx: &[usize]) -> Self {
        let row = s.row_len();
        let mut values = Vec::with_capacity(row * idx.len());
        for &a in idx {
            values.extend_from_slice(&s.values[a * row..(a + 1) * row]);
        }
        Self {
            elements: s.elements.clone(),
            offsets: s.offsets.clone(),
            core: s.core.clone(),
            row,
            values,
        }
    }

    /// `sigma = sum_a eta_a sigma_a` into `scratch[..row]`.
    fn sum<'s>(&self, eta: &[f64], scratch: &'s mut [f64]) -> &'s [f64] {
        let sigma = &mut scratch[..self.row];
        sigma.fill(0.0);
        for (a, &e) in eta.iter().enumerate() {
            let col = &self.values[a * self.row..(a + 1) * self.row];
            for (s, v) in sigma.iter_mut().zip(col) {
                *s += e * v;
            }
        }
        sigma
    }

    /// Per stored element k: its largest surface von Mises and its transverse shear
    /// magnitude, `f(k, element, von_mises, shear)`.
    fn per_element(&self, sigma: &[f64], mut f: impl FnMut(usize, u32, f64, f64)) {
        for (k, &elem) in self.elements.iter().enumerate() {
            let block = &sigma[self.offsets[k] as usize..self.offsets[k + 1] as usize];
            let (surfaces, shear) = block.split_at(block.len() - 2);
            let vm = surfaces
                .chunks_exact(3)
                .map(|s| (s[0] * s[0] - s[0] * s[1] + s[1] * s[1] + 3.0 * s[2] * s[2]).sqrt())
                .fold(0.0, f64::max);
            f(k, elem, vm, shear[0].hypot(shear[1]));
        }
    }

    /// The peaks at modal coordinates `eta`; `scratch` holds at least `row` values.
    pub fn peaks(&self, eta: &[f64], scratch: &mut [f64]) -> StressPeaks {
        let sigma = self.sum(eta, scratch);
        let mut p = StressPeaks::default();
        self.per_element(sigma, |_, elem, vm, tau| {
            if vm > p.face_vm {
                (p.face_vm, p.face_elem) = (vm, elem);
            }
            if tau > p.core_shear {
                (p.core_shear, p.core_elem) = (tau, elem);
            }
        });
        p
    }

    /// Per mesh element (`von_mises[e]`, `shear[e]`, e the body's mesh index; elements
    /// not stored are left as they are): the fields of [`peaks`](Self::peaks).
    pub fn fields(
        &self,
        eta: &[f64],
        scratch: &mut [f64],
        von_mises: &mut [f64],
        shear: &mut [f64],
    ) {
        let sigma = self.sum(eta, scratch);
        self.per_element(sigma, |_, elem, vm, tau| {
            von_mises[elem as usize] = vm;
            shear[elem as usize] = tau;
        });
    }
}
