//! The stress modes of a body (`[stress]` in the body file): each mode shape's stresses
//! at the stored elements' centroids (`fem::stress::centroid_stress`), in the layout of
//! `modal::StressModes`, so that a run recovers the stresses of any deformation
//! `sum_a eta_a phi_a` as `sum_a eta_a sigma_a`.

use crate::{ModesError, Result};
use modal::StressModes;

/// The stress modes of `shapes` (`shapes[(a * nodes + i) * 6 + q]`, `modes` of them) on
/// the elements of set `set` of `model`.
pub fn stress_modes(
    model: &fem::Model,
    set: &str,
    shapes: &[f64],
    modes: usize,
    ctx: &str,
) -> Result<StressModes> {
    let elements: Vec<usize> = if set == "all" {
        (0..model.mesh.elements.len()).collect()
    } else {
        model
            .mesh
            .element_set(set, &format!("{ctx}: stress.elements"))
            .map_err(|e| ModesError::input(ctx, e.to_string()))?
            .to_vec()
    };
    let nn6 = model.mesh.nodes.len() * 6;
    let mut out = StressModes {
        elements: elements.iter().map(|&e| e as u32).collect(),
        offsets: vec![0],
        surfaces: Vec::new(),
        core: Vec::new(),
        values: Vec::new(),
    };
    for a in 0..modes {
        let u = &shapes[a * nn6..(a + 1) * nn6];
        for &e in &elements {
            let p = fem::stress::centroid_stress(model, e, u);
            if a == 0 {
                for s in &p.surfaces {
                    out.surfaces.push((s.layer as u32, s.z));
                }
                let last = *out.offsets.last().unwrap();
                out.offsets.push(last + 3 * p.surfaces.len() as u32 + 2);
                out.core.push(p.core);
            }
            for s in &p.surfaces {
                out.values.extend([s.s11, s.s22, s.t12]);
            }
            out.values.extend(p.transverse_shear);
        }
    }
    Ok(out)
}
