//! Obstacles (beyond the paper): spheres in the workspace and the arm's
//! collision spheres, as stage-wise constraints for `ilqg`'s constrained
//! solvers (hard limits) or as a one-sided quadratic barrier (the paper's
//! soft limits).
//!
//! For a collision sphere s (centre p_s(q) on a chain link, radius r_s) and an
//! obstacle o (centre c_o, radius r_o), the clearance is
//! `d_so(q) = |p_s(q) − c_o| − r_s − r_o`, and the constraint at every knot
//! k ≥ 1 is `margin − d_so(q_k) ≤ 0`, with the gradient
//! `−n_soᵀ J_s(q)` (n_so the unit vector from c_o to p_s, J_s the sphere
//! centre's 3×n point Jacobian) in the joint angles and 0 in the velocities.

use std::sync::Arc;

use ilqg::faer::MatMut;
use ilqg::{Constraints, StateBox};
use wam_model::{Data, Model};

/// A collision sphere on the arm (`[[collision.sphere]]`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionSphere {
    /// The chain link it moves with (its name in the URDF).
    pub link: String,
    /// Its centre in the link's frame (m). Default the link's origin.
    #[serde(default)]
    pub offset: [f64; 3],
    /// Its radius (m).
    pub radius: f64,
}

/// A spherical obstacle, fixed in the base frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Obstacle {
    /// Its centre (m, base frame).
    pub center: [f64; 3],
    /// Its radius (m).
    pub radius: f64,
}

/// The arm's collision spheres against the obstacles: every pair's clearance.
#[derive(Clone, Debug)]
pub struct Collisions {
    model: Arc<Model>,
    /// (index into `model.chain_links`, offset, radius) per sphere.
    spheres: Vec<(usize, [f64; 3], f64)>,
    described: Vec<CollisionSphere>,
    obstacles: Vec<Obstacle>,
    /// The clearance every pair keeps (m).
    pub margin: f64,
}

/// Scratch space of [`Collisions`].
#[derive(Debug)]
pub struct CollisionsWorkspace {
    data: Data,
    jac: Vec<f64>,
}

impl Collisions {
    /// The pairs of `spheres` (each on a chain link of `model`, checked by the
    /// caller) and `obstacles`.
    ///
    /// # Panics
    /// If a sphere's link is not on the chain.
    pub fn new(
        model: Arc<Model>,
        spheres: &[CollisionSphere],
        obstacles: Vec<Obstacle>,
        margin: f64,
    ) -> Self {
        let described = spheres.to_vec();
        let spheres = spheres
            .iter()
            .map(|s| {
                let i = model
                    .chain_links
                    .iter()
                    .position(|l| l.name == s.link)
                    .unwrap_or_else(|| panic!("collision sphere on {}: not a chain link", s.link));
                (i, s.offset, s.radius)
            })
            .collect();
        Self {
            model,
            spheres,
            described,
            obstacles,
            margin,
        }
    }

    /// The arm's collision spheres.
    pub fn spheres(&self) -> &[CollisionSphere] {
        &self.described
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Spheres of radius `radius` derived from the URDF's link frames: along
    /// the segment from each moving link's origin to the next one's (and from
    /// the last to the tool), on the first of the two links, at most `radius`
    /// apart, and one at the tool point. Coincident origins (a wrist's
    /// intersecting axes) give one sphere.
    pub fn default_spheres(model: &Model, radius: f64) -> Vec<CollisionSphere> {
        let n = model.nq();
        let mut data = Data::new(model);
        wam_model::forward_kinematics(model, &mut data, &vec![0.0; n]);
        // The link each body's joint moves (placement identity: the child link).
        let moving: Vec<&wam_model::ChainLink> = (0..n)
            .filter_map(|i| {
                model
                    .chain_links
                    .iter()
                    .find(|l| l.body == Some(i) && l.placement == wam_model::Placement::IDENTITY)
            })
            .collect();
        let tip = model
            .chain_link(&model.tip_link)
            .expect("the tip is a chain link");
        let mut out = Vec::new();
        for (a, link) in moving.iter().enumerate() {
            let body = link.body.expect("moving");
            let (rot, origin) = data.body_placement(body);
            let end = match moving.get(a + 1) {
                Some(next) => wam_model::link_point(&data, next, [0.0; 3]),
                None => data.tool_position(),
            };
            let d = [end[0] - origin[0], end[1] - origin[1], end[2] - origin[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if len < 1e-9 {
                continue;
            }
            let m = (len / radius).ceil() as usize;
            for j in 0..m {
                let t = j as f64 / m as f64;
                // The point in the body's frame: Rᵀ (t d).
                let w = [t * d[0], t * d[1], t * d[2]];
                let local = [
                    rot[0][0] * w[0] + rot[1][0] * w[1] + rot[2][0] * w[2],
                    rot[0][1] * w[0] + rot[1][1] * w[1] + rot[2][1] * w[2],
                    rot[0][2] * w[0] + rot[1][2] * w[1] + rot[2][2] * w[2],
                ];
                out.push(CollisionSphere {
                    link: link.name.clone(),
                    offset: local,
                    radius,
                });
            }
        }
        out.push(CollisionSphere {
            link: tip.name.clone(),
            offset: [0.0; 3],
            radius,
        });
        out
    }

    /// The number of (sphere, obstacle) pairs.
    pub fn pairs(&self) -> usize {
        self.spheres.len() * self.obstacles.len()
    }

    /// A fresh workspace.
    pub fn new_workspace(&self) -> CollisionsWorkspace {
        CollisionsWorkspace {
            data: Data::new(&self.model),
            jac: vec![0.0; 3 * self.model.nq()],
        }
    }

    /// Each pair's clearance d_so(q) (m) into `out` (sphere-major), with the
    /// gradients ∂d/∂q (one row of n per pair, into `grad` when given,
    /// row-major).
    pub fn clearances(
        &self,
        ws: &mut CollisionsWorkspace,
        q: &[f64],
        out: &mut [f64],
        mut grad: Option<&mut [f64]>,
    ) {
        let n = self.model.nq();
        wam_model::forward_kinematics(&self.model, &mut ws.data, q);
        let mut row = 0;
        for &(link, offset, radius) in &self.spheres {
            let l = &self.model.chain_links[link];
            let p = wam_model::link_point(&ws.data, l, offset);
            if grad.is_some() {
                wam_model::link_point_jacobian(&ws.data, l, p, &mut ws.jac);
            }
            for o in &self.obstacles {
                let d = [p[0] - o.center[0], p[1] - o.center[1], p[2] - o.center[2]];
                let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                out[row] = dist - radius - o.radius;
                if let Some(g) = grad.as_deref_mut() {
                    // At the centre the direction is undefined: any unit
                    // vector is a subgradient; take +z.
                    let u = if dist > 1e-12 {
                        [d[0] / dist, d[1] / dist, d[2] / dist]
                    } else {
                        [0.0, 0.0, 1.0]
                    };
                    for j in 0..n {
                        let c = &ws.jac[3 * j..3 * j + 3];
                        g[row * n + j] = u[0] * c[0] + u[1] * c[1] + u[2] * c[2];
                    }
                }
                row += 1;
            }
        }
    }

    /// The smallest clearance at q (m), and its pair (sphere, obstacle);
    /// +∞ without pairs.
    pub fn smallest_clearance(
        &self,
        ws: &mut CollisionsWorkspace,
        q: &[f64],
    ) -> (f64, usize, usize) {
        let mut c = vec![0.0; self.pairs()];
        self.clearances(ws, q, &mut c, None);
        let no = self.obstacles.len().max(1);
        c.iter()
            .enumerate()
            .fold((f64::INFINITY, 0, 0), |best, (i, &d)| {
                if d < best.0 {
                    (d, i / no, i % no)
                } else {
                    best
                }
            })
    }
}

/// The one-sided quadratic barrier of the obstacles under the paper's soft
/// limits: `w Σ_pairs max(0, margin − d)²` at every knot (× dt in the
/// running cost, like eq. 13's).
#[derive(Clone, Debug)]
pub struct ObstacleBarrier {
    /// w (1/m² per s).
    pub weight: f64,
    /// The pairs.
    pub collisions: Collisions,
}

impl ObstacleBarrier {
    /// The value at q.
    pub fn value(&self, ws: &mut CollisionsWorkspace, c: &mut [f64], q: &[f64]) -> f64 {
        self.collisions.clearances(ws, q, c, None);
        let m = self.collisions.margin;
        self.weight * c.iter().map(|d| (m - d).max(0.0).powi(2)).sum::<f64>()
    }

    /// Adds `2w (m − d) (−∇d)` to `lq` and the Gauss–Newton `2w ∇d ∇dᵀ` to
    /// `lqq` for every pair inside the margin. Returns the value.
    pub fn add_derivatives(
        &self,
        ws: &mut CollisionsWorkspace,
        c: &mut [f64],
        g: &mut [f64],
        q: &[f64],
        lq: &mut [f64],
        mut lqq: MatMut<'_, f64>,
    ) -> f64 {
        let n = q.len();
        self.collisions.clearances(ws, q, c, Some(g));
        let (m, w2) = (self.collisions.margin, 2.0 * self.weight);
        let mut v = 0.0;
        for (r, &d) in c.iter().enumerate() {
            let e = m - d;
            if e <= 0.0 {
                continue;
            }
            v += self.weight * e * e;
            let row = &g[r * n..(r + 1) * n];
            for j in 0..n {
                lq[j] -= w2 * e * row[j];
                for i in 0..n {
                    lqq[(i, j)] += w2 * row[i] * row[j];
                }
            }
        }
        v
    }
}

/// The constraints of a task with hard limits: its state box, with
/// obstacles every pair's `margin − d ≤ 0` at knots k ≥ 1, and with via
/// points of a hard tolerance one row at each of their knots.
#[derive(Clone, Debug)]
pub struct TaskConstraints {
    /// The joint-angle and joint-velocity box.
    pub limits: StateBox,
    /// The obstacles, if any.
    pub collisions: Option<Collisions>,
    /// Via points the tool must pass within a tolerance, if any.
    pub via: Option<ViaConstraints>,
}

/// Via points as hard constraints (`[[via]] tolerance` under hard limits):
/// at each point's knot, `(|r(q_k) − r_via|² − tol²) / (2 tol) ≤ 0`, in
/// metres near the boundary (its gradient `(r − r_via)ᵀ Jₚ / tol` has unit
/// norm there), smooth everywhere (no kink at the point itself).
#[derive(Clone, Debug)]
pub struct ViaConstraints {
    /// The arm.
    pub model: Arc<Model>,
    /// (knot, r_via, tol), on distinct knots in increasing order.
    pub points: Vec<(usize, [f64; 3], f64)>,
}

impl ViaConstraints {
    fn at(&self, k: usize) -> Option<&(usize, [f64; 3], f64)> {
        self.points
            .binary_search_by_key(&k, |p| p.0)
            .ok()
            .map(|i| &self.points[i])
    }
}

/// Scratch space of [`TaskConstraints`].
#[derive(Debug)]
pub struct TaskConstraintsWorkspace {
    collisions: Option<CollisionsWorkspace>,
    grad: Vec<f64>,
    via: Option<(Data, Vec<f64>)>,
}

impl TaskConstraints {
    fn pairs_at(&self, k: usize) -> usize {
        match &self.collisions {
            Some(c) if k >= 1 => c.pairs(),
            _ => 0,
        }
    }

    fn via_at(&self, k: usize) -> Option<&(usize, [f64; 3], f64)> {
        self.via.as_ref().and_then(|v| v.at(k))
    }

    /// The via row at knot k, if any: its value into `c` and, with `cx`, its
    /// Jacobian into `cx`'s q columns (the others 0).
    fn via_row(
        &self,
        ws: &mut TaskConstraintsWorkspace,
        k: usize,
        x: &[f64],
        c: &mut f64,
        cx: Option<MatMut<'_, f64>>,
    ) {
        let (Some(v), Some(&(_, target, tol))) = (&self.via, self.via_at(k)) else {
            return;
        };
        let n = v.model.nq();
        let (data, jac) = ws.via.as_mut().expect("workspace");
        wam_model::tool_jacobian(&v.model, data, &x[..n], jac);
        let p = data.tool_position();
        let e = [p[0] - target[0], p[1] - target[1], p[2] - target[2]];
        *c = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2] - tol * tol) / (2.0 * tol);
        if let Some(mut cx) = cx {
            for j in 0..cx.ncols() {
                cx[(0, j)] = if j < n {
                    (0..3).map(|i| e[i] * jac[6 * j + i]).sum::<f64>() / tol
                } else {
                    0.0
                };
            }
        }
    }
}

impl Constraints for TaskConstraints {
    type Workspace = TaskConstraintsWorkspace;
    fn workspace(&self) -> TaskConstraintsWorkspace {
        TaskConstraintsWorkspace {
            collisions: self.collisions.as_ref().map(Collisions::new_workspace),
            grad: vec![
                0.0;
                self.collisions
                    .as_ref()
                    .map_or(0, |c| c.pairs() * c.model.nq())
            ],
            via: self
                .via
                .as_ref()
                .map(|v| (Data::new(&v.model), vec![0.0; 6 * v.model.nq()])),
        }
    }
    fn max_len(&self) -> usize {
        self.limits.max_len()
            + self.collisions.as_ref().map_or(0, Collisions::pairs)
            + usize::from(self.via.as_ref().is_some_and(|v| !v.points.is_empty()))
    }
    fn len(&self, k: usize) -> usize {
        self.limits.len(k) + self.pairs_at(k) + usize::from(self.via_at(k).is_some())
    }
    fn evaluate(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64], c: &mut [f64]) {
        let nb = self.limits.len(k);
        self.limits.evaluate(&mut (), k, x, u, &mut c[..nb]);
        if let (Some(col), true) = (&self.collisions, self.pairs_at(k) > 0) {
            let n = col.model.nq();
            let out = &mut c[nb..nb + col.pairs()];
            col.clearances(
                ws.collisions.as_mut().expect("workspace"),
                &x[..n],
                out,
                None,
            );
            for v in out.iter_mut() {
                *v = col.margin - *v;
            }
        }
        let row = nb + self.pairs_at(k);
        if let Some(c) = c.get_mut(row).filter(|_| self.via_at(k).is_some()) {
            self.via_row(ws, k, x, c, None);
        }
    }
    fn jacobians(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        c: &mut [f64],
        mut cx: MatMut<'_, f64>,
        mut cu: MatMut<'_, f64>,
    ) {
        let nb = self.limits.len(k);
        let (nx, nu) = (cx.ncols(), cu.ncols());
        self.limits.jacobians(
            &mut (),
            k,
            x,
            u,
            &mut c[..nb],
            cx.rb_mut().submatrix_mut(0, 0, nb, nx),
            cu.rb_mut().submatrix_mut(0, 0, nb, nu),
        );
        let pairs = self.pairs_at(k);
        if let (Some(col), true) = (&self.collisions, pairs > 0) {
            let n = col.model.nq();
            let out = &mut c[nb..nb + pairs];
            col.clearances(
                ws.collisions.as_mut().expect("workspace"),
                &x[..n],
                out,
                Some(&mut ws.grad),
            );
            for (r, v) in out.iter_mut().enumerate() {
                *v = col.margin - *v;
                for j in 0..nx {
                    cx[(nb + r, j)] = if j < n { -ws.grad[r * n + j] } else { 0.0 };
                }
                for j in 0..nu {
                    cu[(nb + r, j)] = 0.0;
                }
            }
        }
        if self.via_at(k).is_some() {
            let row = nb + pairs;
            self.via_row(
                ws,
                k,
                x,
                &mut c[row],
                Some(cx.rb_mut().submatrix_mut(row, 0, 1, nx)),
            );
            for j in 0..nu {
                cu[(row, j)] = 0.0;
            }
        }
    }
}

use ilqg::faer::reborrow::ReborrowMut;
