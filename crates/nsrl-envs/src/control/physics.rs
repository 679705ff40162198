//! The physics of dm_control's `cartpole` domain (`suite/cartpole.xml`),
//! re-derived without MuJoCo: a cart on a slider joint carrying a rigid
//! pole on a hinge, stepped exactly the way MuJoCo steps the XML's model.
//!
//! # Model (from the XML)
//!
//! * slider: `slide` joint along x, `range = ±1.8` (limited, soft limit
//!   with `solreflimit = (0.08, 1)` and MuJoCo's default
//!   `solimp = (0.9, 0.95, 0.001, 0.5, 2)`), damping `5e-4`; the cart is a
//!   box geom of mass 1 (its rotational inertia never enters: the cart only
//!   translates);
//! * hinge: about y, damping `2e-6`, no armature; the pole is a capsule
//!   `fromto 0 0 0 → 0 0 1`, radius `0.045`, mass `0.1`, so its centre of
//!   mass is half way up (`l_c = 0.5`) and its inertia about the centre is
//!   MuJoCo's capsule inertia (a cylinder of length `L` plus two
//!   hemispheres, mass split by volume: [`capsule_inertia`]);
//! * motor on the slider with `gear = 10`, control in `[-1, 1]` (clamped);
//! * `timestep = 0.01`, `integrator = "RK4"`, gravity `9.81`, contacts
//!   disabled (joint limits are not contacts and stay on).
//!
//! # Equations of motion
//!
//! With `q = (x, θ)` (θ = 0 upright, positive θ tilts the pole towards +x),
//! `m_t = m_cart + m_pole`, `b = m_pole · l_c` and `I_h = I_c + m_pole · l_c²`
//! (the pole's inertia about the hinge):
//!
//! ```text
//! [ m_t      b cos θ ] [ẍ]   [ gear·u − d_x ẋ + b sin θ · θ̇² ]
//! [ b cos θ  I_h     ] [θ̈] = [ −d_θ θ̇ + b g sin θ            ]
//! ```
//!
//! # The slider limit
//!
//! When `|x| > 1.8`, MuJoCo adds one soft inequality constraint row
//! `J = ±1` on the slider. Its reference acceleration is
//! `a_ref = −B·(J v) − K·d(r)·r` with `r` the (negative) distance past the
//! limit, `K = 1 / (d_max² τ² ζ²)`, `B = 2 / (d_max τ)` from `solref = (τ, ζ)`,
//! `d(r)` the impedance of `solimp`, and regulariser
//! `R = (1 − d)/d · dof_invweight0` (MuJoCo's diagonal approximation, the
//! slider entry of `diag(M⁻¹)` at `qpos0`); `τ = 0.08` exceeds twice the
//! timestep, so MuJoCo's `refsafe` leaves it alone. For a single row MuJoCo's convex
//! (Newton) solver has the closed-form solution
//! `f = max(0, (a_ref − J a₀) / (J M⁻¹ Jᵀ + R))`, `q̈ = a₀ + M⁻¹ Jᵀ f`,
//! which is what [`Physics::acceleration`] computes.
//!
//! # Integration
//!
//! MuJoCo's `mj_RungeKutta` with the classic RK4 tableau on `(q, v)`, each
//! stage re-evaluating the acceleration (with the constraint) at its state;
//! positions of slide and hinge joints integrate as plain sums. The
//! operation order follows MuJoCo's (`dX = Σ c_j F_j`, `X = X₀ + h·dX`).

/// MuJoCo's `mjMINVAL`.
const MINVAL: f64 = 1e-15;

/// The constants of the cartpole model; defaults are dm_control's XML.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartpoleModel {
    /// Mass of the cart (box geom), kg (1).
    pub cart_mass: f64,
    /// Mass of the pole (capsule geom), kg (0.1).
    pub pole_mass: f64,
    /// Length of the pole's capsule segment (`fromto` distance), m (1).
    pub pole_length: f64,
    /// Radius of the pole's capsule, m (0.045).
    pub pole_radius: f64,
    /// Gravitational acceleration (positive, pointing down), m/s² (9.81).
    pub gravity: f64,
    /// Viscous damping of the slider, N·s/m (5e-4).
    pub slider_damping: f64,
    /// Viscous damping of the hinge, N·m·s/rad (2e-6).
    pub hinge_damping: f64,
    /// Armature of the slider and of the hinge (0, 0).
    pub armature: [f64; 2],
    /// Motor gear: force = gear · control, N (10).
    pub gear: f64,
    /// Integration timestep, s (0.01).
    pub timestep: f64,
    /// The slider's range is `[-slider_range, slider_range]`, m (1.8).
    pub slider_range: f64,
    /// `solreflimit` of the slider: (time constant, damping ratio).
    pub solref: [f64; 2],
    /// `solimp` of the slider limit: (d_min, d_max, width, midpoint, power).
    pub solimp: [f64; 5],
}

impl Default for CartpoleModel {
    fn default() -> Self {
        CartpoleModel {
            cart_mass: 1.0,
            pole_mass: 0.1,
            pole_length: 1.0,
            pole_radius: 0.045,
            gravity: 9.81,
            slider_damping: 5e-4,
            hinge_damping: 2e-6,
            armature: [0.0, 0.0],
            gear: 10.0,
            timestep: 0.01,
            slider_range: 1.8,
            solref: [0.08, 1.0],
            solimp: [0.9, 0.95, 0.001, 0.5, 2.0],
        }
    }
}

/// MuJoCo's inertia of a capsule of mass `mass`, radius `radius` and
/// cylinder length `length` about its centre of mass: `(I_perp, I_axial)`.
///
/// As `mjCGeom`'s inertia computation: the mass is split between the
/// cylinder and the two hemispheres (a sphere) by volume; the cylinder
/// contributes `m_c (3r² + L²)/12` (axial `m_c r²/2`), the sphere `2 m_s r²/5`
/// plus the hemispheres' offset term `m_s L (3r + 2L)/8`.
pub fn capsule_inertia(mass: f64, radius: f64, length: f64) -> (f64, f64) {
    let pi = std::f64::consts::PI;
    let (r, h) = (radius, length);
    let vol_sphere = 4.0 * pi * r * r * r / 3.0;
    let vol_cyl = pi * r * r * h;
    let density = mass / (vol_sphere + vol_cyl);
    let m_s = density * vol_sphere;
    let m_c = density * vol_cyl;
    let sphere_inertia = 2.0 * m_s * r * r / 5.0;
    let perp =
        m_c * (3.0 * r * r + h * h) / 12.0 + sphere_inertia + m_s * h * (3.0 * r + 2.0 * h) / 8.0;
    let axial = m_c * r * r / 2.0 + sphere_inertia;
    (perp, axial)
}

/// Quantities derived from a [`CartpoleModel`] (MuJoCo computes them when
/// it compiles the model; here whenever the model changes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derived {
    /// `m_cart + m_pole + armature_slider`: the slider's diagonal of `M`.
    pub m11: f64,
    /// `m_pole · l_c`: the coupling coefficient (`M₁₂ = b cos θ`).
    pub b: f64,
    /// `I_c + m_pole · l_c² + armature_hinge`: the hinge's diagonal of `M`.
    pub m22: f64,
    /// The pole's inertia about its centre, perpendicular to its axis.
    pub pole_inertia: f64,
    /// MuJoCo's `dof_invweight0`: `diag(M⁻¹)` at `qpos0` (θ = 0).
    pub invweight0: [f64; 2],
}

impl CartpoleModel {
    /// The derived quantities of this model.
    pub fn derived(&self) -> Derived {
        let (i_perp, _) = capsule_inertia(self.pole_mass, self.pole_radius, self.pole_length);
        let lc = 0.5 * self.pole_length;
        let m11 = self.cart_mass + self.pole_mass + self.armature[0];
        let b = self.pole_mass * lc;
        let m22 = i_perp + self.pole_mass * lc * lc + self.armature[1];
        let det = m11 * m22 - b * b;
        Derived {
            m11,
            b,
            m22,
            pole_inertia: i_perp,
            invweight0: [m22 / det, m11 / det],
        }
    }
}

/// MuJoCo's constraint impedance `d(r)` of `solimp` at distance `pos`
/// (margin 0): `getimpedance` in `engine_core_constraint.c`.
pub fn impedance(solimp: &[f64; 5], pos: f64) -> f64 {
    let [dmin, dmax, width, mid, power] = *solimp;
    if dmin == dmax || width <= MINVAL {
        return 0.5 * (dmin + dmax);
    }
    let x = (pos / width).abs();
    if x >= 1.0 || x <= 0.0 {
        return if x >= 1.0 { dmax } else { dmin };
    }
    let pw = |a: f64, b: f64| {
        if b == 1.0 {
            a
        } else if b == 2.0 {
            a * a
        } else {
            a.powf(b)
        }
    };
    let y = if power == 1.0 {
        x
    } else if x <= mid {
        let a = 1.0 / pw(mid, power - 1.0);
        a * pw(x, power)
    } else {
        let b = 1.0 / pw(1.0 - mid, power - 1.0);
        1.0 - b * pw(1.0 - x, power)
    };
    // MuJoCo clamps the impedance to [mjMINIMP, mjMAXIMP].
    (dmin + y * (dmax - dmin)).clamp(0.0001, 0.9999)
}

/// The simulated cartpole: model, derived constants and state
/// `qpos = (x, θ)`, `qvel = (ẋ, θ̇)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Physics {
    model: CartpoleModel,
    derived: Derived,
    /// Joint positions `(x, θ)`.
    pub qpos: [f64; 2],
    /// Joint velocities `(ẋ, θ̇)`.
    pub qvel: [f64; 2],
}

impl Default for Physics {
    fn default() -> Self {
        Physics::new(CartpoleModel::default())
    }
}

impl Physics {
    /// A cartpole with `model`, at rest in `qpos0 = (0, 0)`.
    pub fn new(model: CartpoleModel) -> Self {
        Physics {
            model,
            derived: model.derived(),
            qpos: [0.0; 2],
            qvel: [0.0; 2],
        }
    }

    /// The same physics in state `qpos = (x, θ)`, `qvel = (ẋ, θ̇)`.
    pub fn with_state(mut self, qpos: [f64; 2], qvel: [f64; 2]) -> Self {
        self.qpos = qpos;
        self.qvel = qvel;
        self
    }

    /// The model.
    pub fn model(&self) -> &CartpoleModel {
        &self.model
    }

    /// The derived constants of the model.
    pub fn derived(&self) -> &Derived {
        &self.derived
    }

    /// Replaces the model (the state is kept; derived constants are
    /// recomputed, as MuJoCo would on recompiling the XML).
    pub fn set_model(&mut self, model: CartpoleModel) {
        self.model = model;
        self.derived = model.derived();
    }

    /// `q̈` at state `(q, v)` under control `ctrl` (clamped to `[-1, 1]`, as
    /// MuJoCo clamps a `ctrllimited` actuator), with the slider limit's
    /// constraint force when the slider is past its range.
    pub fn acceleration(&self, q: [f64; 2], v: [f64; 2], ctrl: f64) -> [f64; 2] {
        let m = &self.model;
        let dv = &self.derived;
        let (s, c) = q[1].sin_cos();
        let m12 = dv.b * c;
        let det = dv.m11 * dv.m22 - m12 * m12;
        // M⁻¹ of the 2×2 mass matrix.
        let (i11, i12, i22) = (dv.m22 / det, -m12 / det, dv.m11 / det);
        // Generalised forces minus bias (Coriolis/centrifugal and gravity).
        let f0 = m.gear * ctrl.clamp(-1.0, 1.0) - m.slider_damping * v[0] + dv.b * s * v[1] * v[1];
        let f1 = -m.hinge_damping * v[1] + dv.b * m.gravity * s;
        let a0 = [i11 * f0 + i12 * f1, i12 * f0 + i22 * f1];
        // Slider limit: active when the distance to the nearer bound is < 0.
        let (dist, j) = if q[0] < -m.slider_range {
            (q[0] + m.slider_range, 1.0)
        } else if q[0] > m.slider_range {
            (m.slider_range - q[0], -1.0)
        } else {
            return a0;
        };
        let imp = impedance(&m.solimp, dist);
        let dmax = m.solimp[1];
        let [tc, zeta] = m.solref;
        let k = 1.0 / (dmax * dmax * tc * tc * zeta * zeta).max(MINVAL);
        let bb = 2.0 / (dmax * tc).max(MINVAL);
        let r = ((1.0 - imp) * dv.invweight0[0] / imp).max(MINVAL);
        let aref = -bb * (j * v[0]) - k * imp * dist;
        let ja0 = j * a0[0];
        let a = j * i11 * j;
        let f = ((aref - ja0) / (a + r)).max(0.0);
        [a0[0] + i11 * j * f, a0[1] + i12 * j * f]
    }

    /// One MuJoCo step (`mj_step` with the RK4 integrator) under `ctrl`.
    pub fn step(&mut self, ctrl: f64) {
        let h = self.model.timestep;
        let (q0, v0) = (self.qpos, self.qvel);
        let add = |x: [f64; 2], dx: [f64; 2], s: f64| [x[0] + s * dx[0], x[1] + s * dx[1]];
        let scl = |x: [f64; 2], s: f64| [x[0] * s, x[1] * s];
        // Stage 0 (F0 = (v0, a(q0, v0))).
        let a0 = self.acceleration(q0, v0, ctrl);
        // Stage 1: X1 = X0 + h·(½ F0).
        let (dq, dv) = (scl(v0, 0.5), scl(a0, 0.5));
        let (q1, v1) = (add(q0, dq, h), add(v0, dv, h));
        let a1 = self.acceleration(q1, v1, ctrl);
        // Stage 2: X2 = X0 + h·(½ F1).
        let (dq, dv) = (scl(v1, 0.5), scl(a1, 0.5));
        let (q2, v2) = (add(q0, dq, h), add(v0, dv, h));
        let a2 = self.acceleration(q2, v2, ctrl);
        // Stage 3: X3 = X0 + h·F2.
        let (q3, v3) = (add(q0, v2, h), add(v0, a2, h));
        let a3 = self.acceleration(q3, v3, ctrl);
        // dX = F0/6 + F1/3 + F2/3 + F3/6; X = X0 + h·dX.
        let (c0, c1) = (1.0 / 6.0, 1.0 / 3.0);
        let dq = add(add(add(scl(v0, c0), v1, c1), v2, c1), v3, c0);
        let dv = add(add(add(scl(a0, c0), a1, c1), a2, c1), a3, c0);
        self.qpos = add(q0, dq, h);
        self.qvel = add(v0, dv, h);
    }

    /// dm_control's `position` observation: `(x, cos θ, sin θ)` (the pole
    /// body's `xmat` entries `zz` and `xz`).
    pub fn bounded_position(&self) -> [f64; 3] {
        let (s, c) = self.qpos[1].sin_cos();
        [self.qpos[0], c, s]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_inertia_matches_mujocos_compiled_model() {
        // MuJoCo 4.0.1's body_inertia of dm_control's pole (see
        // tests/data/dmc_cartpole/reference.json).
        let (perp, axial) = capsule_inertia(0.1, 0.045, 1.0);
        assert!((perp - 0.0094245927672956).abs() < 1e-15, "{perp}");
        assert!((axial - 0.00010010377358491).abs() < 1e-16, "{axial}");
        let d = CartpoleModel::default().derived();
        assert!((d.invweight0[0] - 0.9733520544614127).abs() < 1e-13);
        assert!((d.invweight0[1] - 31.102394359323817).abs() < 1e-11);
    }

    #[test]
    fn hanging_pole_at_rest_stays_at_rest_and_upright_one_falls() {
        let mut p = Physics::default().with_state([0.0, std::f64::consts::PI], [0.0; 2]);
        for _ in 0..100 {
            p.step(0.0);
        }
        assert!(p.qvel[0].abs() < 1e-12 && p.qvel[1].abs() < 1e-10);
        let mut p = Physics::default().with_state([0.0, 0.01], [0.0; 2]);
        for _ in 0..100 {
            p.step(0.0);
        }
        assert!(
            p.qpos[1] > 0.1,
            "a tilted pole falls towards +θ: {:?}",
            p.qpos
        );
        assert!(p.qpos[0] < 0.0, "and pushes the cart the other way");
    }

    #[test]
    fn the_limit_stops_the_cart() {
        let mut p = Physics::default().with_state([1.7, std::f64::consts::PI], [3.0, 0.0]);
        let mut max_x: f64 = 0.0;
        for _ in 0..200 {
            p.step(1.0);
            max_x = max_x.max(p.qpos[0]);
        }
        assert!(max_x > 1.8 && max_x < 1.9, "soft limit: {max_x}");
        assert!(p.qpos[0] < 1.85);
    }

    #[test]
    fn impedance_is_mujocos_solimp_curve() {
        let s = [0.9, 0.95, 0.001, 0.5, 2.0];
        assert_eq!(impedance(&s, -0.002), 0.95);
        // x = 0.25 ≤ midpoint: y = x² / 0.5 = 0.125.
        assert!((impedance(&s, -0.00025) - (0.9 + 0.125 * 0.05)).abs() < 1e-15);
        // x = 0.75 > midpoint: y = 1 − 0.25² / 0.5 = 0.875.
        assert!((impedance(&s, -0.00075) - (0.9 + 0.875 * 0.05)).abs() < 1e-15);
    }
}
