//! Element kernels: constant strain triangle (CST) and the zero-thickness 4-node cohesive
//! interface (COH2D4). Kernels write element stiffness `k_e` (row-major) and internal force
//! `f_e` into caller buffers, apart (an assembly may need only the forces); DOF order is
//! node-major `[u0x, u0y, u1x, u1y, …]`.
use crate::voigt::{Strain, Stress, Tangent};

/// Geometry of a CST: area and the strain–displacement operator B (3 × 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CstGeometry {
    /// Area (positive for a counter-clockwise triangle).
    pub area: f64,
    /// Shape function derivatives `[∂N_a/∂x, ∂N_a/∂y]` for the three nodes.
    pub grad: [[f64; 2]; 3],
}

impl CstGeometry {
    /// Geometry from the three node coordinates; `None` for a degenerate (zero-area) triangle.
    pub fn new(x: [[f64; 2]; 3]) -> Option<CstGeometry> {
        let two_a = (x[1][0] - x[0][0]) * (x[2][1] - x[0][1]) - (x[2][0] - x[0][0]) * (x[1][1] - x[0][1]);
        if two_a == 0.0 || !two_a.is_finite() {
            return None;
        }
        let grad = std::array::from_fn(|a| {
            let (j, k) = ((a + 1) % 3, (a + 2) % 3);
            [(x[j][1] - x[k][1]) / two_a, (x[k][0] - x[j][0]) / two_a]
        });
        Some(CstGeometry { area: 0.5 * two_a, grad })
    }

    /// Strain from the element displacements.
    pub fn strain(&self, u: &[f64; 6]) -> Strain {
        let mut e = Strain::zeros();
        for a in 0..3 {
            let (dx, dy) = (self.grad[a][0], self.grad[a][1]);
            let (ux, uy) = (u[2 * a], u[2 * a + 1]);
            e[0] += dx * ux;
            e[1] += dy * uy;
            e[2] += dy * ux + dx * uy;
        }
        e
    }

    /// Column `2a + i` of B as a Voigt vector.
    fn b_column(&self, col: usize) -> [f64; 3] {
        let [dx, dy] = self.grad[col / 2];
        if col.is_multiple_of(2) {
            [dx, 0.0, dy]
        } else {
            [0.0, dy, dx]
        }
    }

    /// `f_e = Bᵀσ·A·t`.
    pub fn force(&self, thickness: f64, stress: &Stress, f_e: &mut [f64; 6]) {
        let vol = self.area * thickness;
        for (i, f) in f_e.iter_mut().enumerate() {
            let bi = self.b_column(i);
            *f = vol * (bi[0] * stress[0] + bi[1] * stress[1] + bi[2] * stress[2]);
        }
    }

    /// `k_e = BᵀCB·A·t`.
    pub fn matrix(&self, thickness: f64, tangent: &Tangent, k_e: &mut [f64; 36]) {
        let vol = self.area * thickness;
        let cols: [[f64; 3]; 6] = std::array::from_fn(|c| self.b_column(c));
        // CB for each column, then Bᵀ(CB).
        let cb: [[f64; 3]; 6] = std::array::from_fn(|c| {
            let b = cols[c];
            std::array::from_fn(|r| tangent[(r, 0)] * b[0] + tangent[(r, 1)] * b[1] + tangent[(r, 2)] * b[2])
        });
        for i in 0..6 {
            let bi = cols[i];
            for j in 0..6 {
                let c = cb[j];
                k_e[6 * i + j] = vol * (bi[0] * c[0] + bi[1] * c[1] + bi[2] * c[2]);
            }
        }
    }

    /// A bound on every |entry| of [`CstGeometry::matrix`]: `A·t·g²·Σ|C_rs|` with `g` the largest
    /// |∂N/∂x|, |∂N/∂y| (each entry is `A·t·b_iᵀ C b_j`, whose terms are at most `g·|C_rs|·g`).
    pub fn matrix_bound(&self, thickness: f64, tangent: &Tangent) -> f64 {
        let g = self.grad.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        self.area.abs() * thickness * g * g * tangent.iter().map(|v| v.abs()).sum::<f64>()
    }
}

/// Integration rule along a cohesive element.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CohesiveIntegration {
    /// Two points at the end node pairs (Newton–Cotes/Lobatto): no spurious traction oscillation
    /// for stiff interfaces; the default.
    Lobatto,
    /// Two-point Gauss.
    Gauss,
}

impl CohesiveIntegration {
    /// Weights `(N_pair0, N_pair1)` of the two node pairs at each integration point.
    pub fn points(self) -> [[f64; 2]; 2] {
        match self {
            CohesiveIntegration::Lobatto => [[1.0, 0.0], [0.0, 1.0]],
            CohesiveIntegration::Gauss => {
                let g = 0.5 / 3f64.sqrt();
                [[0.5 + g, 0.5 - g], [0.5 - g, 0.5 + g]]
            }
        }
    }
}

/// Geometry of a COH2D4: local frame from the bottom face (node 0 → node 1) and the length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CohesiveGeometry {
    /// Unit tangent t = (x₁ − x₀)/|x₁ − x₀|.
    pub tangent: [f64; 2],
    /// Unit normal n = (−t_y, t_x), from the bottom face to the top face.
    pub normal: [f64; 2],
    /// Length of the reference (bottom) face.
    pub length: f64,
}

/// Node pairs (bottom, top) of a COH2D4: node 3 faces node 0, node 2 faces node 1.
pub const COHESIVE_PAIRS: [(usize, usize); 2] = [(0, 3), (1, 2)];

impl CohesiveGeometry {
    /// Frame from the four node coordinates; `None` for a zero-length element.
    pub fn new(x: [[f64; 2]; 4]) -> Option<CohesiveGeometry> {
        let d = [x[1][0] - x[0][0], x[1][1] - x[0][1]];
        let length = (d[0] * d[0] + d[1] * d[1]).sqrt();
        if length == 0.0 || !length.is_finite() {
            return None;
        }
        let tangent = [d[0] / length, d[1] / length];
        Some(CohesiveGeometry { tangent, normal: [-tangent[1], tangent[0]], length })
    }

    /// Local opening `[δ_n, δ_t]` at an integration point with pair weights `w`.
    pub fn opening(&self, u: &[f64; 8], w: [f64; 2]) -> [f64; 2] {
        let mut jump = [0.0; 2];
        for (p, &(bot, top)) in COHESIVE_PAIRS.iter().enumerate() {
            for i in 0..2 {
                jump[i] += w[p] * (u[2 * top + i] - u[2 * bot + i]);
            }
        }
        let (n, t) = (self.normal, self.tangent);
        [n[0] * jump[0] + n[1] * jump[1], t[0] * jump[0] + t[1] * jump[1]]
    }

    /// Adds one integration point's force: traction `[T_n, T_t]` with integration weight
    /// `weight` (length share × thickness).
    pub fn add_point_force(&self, w: [f64; 2], weight: f64, traction: [f64; 2], f_e: &mut [f64; 8]) {
        let r = [self.normal, self.tangent]; // δ = R·jump
        let tg = [0, 1].map(|i| weight * (r[0][i] * traction[0] + r[1][i] * traction[1]));
        let coef = pair_signs(w);
        for a in 0..4 {
            if coef[a] == 0.0 {
                continue;
            }
            for i in 0..2 {
                f_e[2 * a + i] += coef[a] * tg[i];
            }
        }
    }

    /// Adds one integration point's stiffness: tangent `∂T/∂δ` with integration weight `weight`.
    pub fn add_point_matrix(&self, w: [f64; 2], weight: f64, tangent: &[[f64; 2]; 2], k_e: &mut [f64; 64]) {
        let r = [self.normal, self.tangent]; // δ = R·jump
                                             // Global 2×2 tangent Rᵀ D R.
        let mut kg = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                let mut s = 0.0;
                for a in 0..2 {
                    for b in 0..2 {
                        s += r[a][i] * tangent[a][b] * r[b][j];
                    }
                }
                kg[i][j] = weight * s;
            }
        }
        let coef = pair_signs(w);
        for a in 0..4 {
            if coef[a] == 0.0 {
                continue;
            }
            for i in 0..2 {
                for b in 0..4 {
                    if coef[b] == 0.0 {
                        continue;
                    }
                    for j in 0..2 {
                        k_e[8 * (2 * a + i) + 2 * b + j] += coef[a] * coef[b] * kg[i][j];
                    }
                }
            }
        }
    }

    /// The opening at an integration point with pair weights `w` as a linear map of the element
    /// displacements: `opening(u)[i] = Σ_k G[i][k]·u[k]`, so that [`CohesiveGeometry::add_point_matrix`]
    /// adds `weight·Gᵀ·D·G` (a low-rank change of one point's tangent, `model::rank_update`).
    pub fn point_operator(&self, w: [f64; 2]) -> [[f64; 8]; 2] {
        let r = [self.normal, self.tangent]; // δ = R·jump
        let coef = pair_signs(w);
        let mut g = [[0.0; 8]; 2];
        for (i, row) in g.iter_mut().enumerate() {
            for a in 0..4 {
                for j in 0..2 {
                    row[2 * a + j] = coef[a] * r[i][j];
                }
            }
        }
        g
    }

    /// A bound on what [`CohesiveGeometry::add_point_matrix`] adds to any |entry|:
    /// `weight·Σ|D_ab|` (its terms are `coef·coef·weight·R_ai·D_ab·R_bj`, with |coef| ≤ 1 for pair
    /// weights in [0, 1] and |R| ≤ 1 for a rotation).
    pub fn point_matrix_bound(weight: f64, tangent: &[[f64; 2]; 2]) -> f64 {
        weight.abs() * tangent.iter().flatten().map(|v| v.abs()).sum::<f64>()
    }
}

/// Signed pair weights per node: jump = Σ_p w_p (u_top,p − u_bot,p), so +w_p on the top nodes
/// and −w_p on the bottom nodes.
fn pair_signs(w: [f64; 2]) -> [f64; 4] {
    let mut coef = [0.0; 4];
    for (p, &(bot, top)) in COHESIVE_PAIRS.iter().enumerate() {
        coef[top] += w[p];
        coef[bot] -= w[p];
    }
    coef
}
