//! Step 3: face-centred velocities of every material, the face momentum exchange (fused into
//! the same pass over faces when the effect is on) and the face-velocity boundary conditions.
//!
//! u*_f = (ρ̄_L u_L + ρ̄_R u_R)/(ρ̄_L + ρ̄_R) − Δt v̂_f (p_eq,R − p_eq,L)/Δx + Δt g, on every
//! face bounding an interior cell (the domain-boundary faces are computed from the ghost
//! state, then exchanged, then overwritten by the BCs).
//!
//! v̂_f is the material's specific volume on the face. One material: the reference's
//! harmonic mean 2 v_L v_R/(v_L + v_R) = 2/(ρ_L + ρ_R). Several: its volume over its mass in
//! the two cells, (θ_L + θ_R)/(ρ̄_L + ρ̄_R) (the mass-weighted mean of v_L, v_R), which is the
//! same for a material filling both cells but weights each side by how much of the material
//! is there. The harmonic mean takes a trace's micro-density at full weight: a trace of a
//! cold, dense gas next to a contact (ρ = 118 kg/m³ against the gas's own 0.12 in a 1e3
//! pressure-ratio air | helium tube) froze the gas's face velocity at the contact while the
//! face pressures of step 6 accelerated it in the cell, so step 8's flux-form work
//! (W − Σ K) fell below the kinetic energy given and the gas's temperature went negative.

use super::MAX_MATERIALS;
use super::bc::face_velocity_bcs;
use super::exchange::{TwoCoefficients, exchange_scalar};
use super::fields::{FaceVelocity, IceConfig, Layout};
use super::split::{PerMat, by_index, par_rows};
use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, SharedCells};
use mpmice_engine::par::MIN_LEN;
use mpmice_engine::resources::{Boundaries, GridRes, SimClock};

/// Harmonic mean 2ab/(a + b) of two specific volumes.
#[inline]
pub fn harmonic(a: f64, b: f64) -> f64 {
    2.0 * a * b / (a + b)
}

/// A material's specific volume on the face between two cells of a mixture: its volume over
/// its mass there, V (θ_L + θ_R)/(M_L + M_R) (see the module doc).
#[inline(always)]
pub fn mixture_face_sp_vol(th_l: f64, th_r: f64, m_l: f64, m_r: f64, vol: f64) -> f64 {
    vol * (th_l + th_r) / (m_l + m_r + 1e-100)
}

/// u*_f of one material on one face from its lower (`l`) and upper (`r`) cell: masses, normal
/// velocities, v̂_f (already formed, [`harmonic`]) and p_eq,R − p_eq,L; `kdx` = Δt/Δx and
/// `g` = Δt g along the axis.
#[inline(always)]
fn predicted_face_velocity(
    m_l: f64,
    m_r: f64,
    u_l: f64,
    u_r: f64,
    sp_vol_f: f64,
    dp: f64,
    kdx: f64,
    g: f64,
) -> f64 {
    let adv = (m_l * u_l + m_r * u_r) / (m_l + m_r + 1e-100);
    adv - kdx * sp_vol_f * dp + g
}

/// Predicted face velocities u*_f of every material (step 3).
pub fn face_velocities(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    shared: Res<SharedCells>,
    mut q: Query<(&CellFields, &mut FaceVelocity)>,
) {
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let p = &shared.press_eq;
    let grav = cfg.gravity;
    let (mixture, vol) = (cfg.n_mat > 1, l.vol);
    for (cf, mut fv) in q.iter_mut() {
        let (mass, vel, sv, th) = (&cf.mass, &cf.vel, &cf.sp_vol, &cf.vol_frac);
        let [a, b, c] = &mut fv.vel;
        par_rows(
            (&mut a[..], &mut b[..], &mut c[..]),
            l.len(),
            l.row(),
            MIN_LEN,
            #[inline(always)]
            |off, (f0, f1, f2)| {
                let mut out: [&mut [f64]; 3] = [f0, f1, f2];
                let len = out[0].len();
                l.rows(
                    off,
                    len,
                    #[inline(always)]
                    |start, j, k| {
                        for (d, o) in out.iter_mut().enumerate().take(l.dim) {
                            let Some(range) = l.face_i(d, j, k) else {
                                continue;
                            };
                            let s = l.stride[d];
                            let (kdx, g) = (dt / l.dx[d], dt * grav[d]);
                            for i in range {
                                let hi = start + i;
                                let lo = hi - s;
                                let sp_vol_f = if mixture {
                                    mixture_face_sp_vol(th[lo], th[hi], mass[lo], mass[hi], vol)
                                } else {
                                    harmonic(sv[lo], sv[hi])
                                };
                                o[hi - off] = predicted_face_velocity(
                                    mass[lo],
                                    mass[hi],
                                    vel[lo][d],
                                    vel[hi][d],
                                    sp_vol_f,
                                    p[hi] - p[lo],
                                    kdx,
                                    g,
                                );
                            }
                        }
                    },
                );
            },
        );
    }
}

/// Step 3 with the face momentum exchange (only N > 1 with `momentum_exchange`), in one pass
/// over the faces: per face the predicted u*_f of every material (as [`face_velocities`]),
/// then their pointwise-implicit exchange with β_rs = Δt v̂_f,r θ̄_f,s K_rs. Fused so each
/// face's v̂_f is formed once and the face arrays are written once (no second pass that
/// reads them back).
pub fn face_velocities_and_exchange(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    shared: Res<SharedCells>,
    mut q: Query<(&Material, (&CellFields, &mut FaceVelocity))>,
) {
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let n = cfg.n_mat;
    let k_mom = &cfg.k_mom;
    let p = &shared.press_eq;
    let grav = cfg.gravity;
    let mut items = by_index(q.iter_mut());
    let mut cfs: [Option<&CellFields>; MAX_MATERIALS] = [None; MAX_MATERIALS];
    let mut out = PerMat::new();
    for (m, slot) in items.iter_mut().enumerate() {
        let Some((cf, fv)) = slot else { continue };
        cfs[m] = Some(*cf);
        let [a, b, c] = &mut fv.vel;
        out.0[m] = Some((&mut a[..], &mut b[..], &mut c[..]));
    }
    let mut mass: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut vel: [&[glam::DVec3]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut sv: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut th: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    for m in 0..n {
        let cf = cfs[m].expect("every material has cell fields");
        mass[m] = &cf.mass;
        vel[m] = &cf.vel;
        sv[m] = &cf.sp_vol;
        th[m] = &cf.vol_frac;
    }
    let cells = FaceCells {
        press: &p[..],
        mass,
        vel,
        sp_vol: sv,
        vol_frac: th,
        vol: l.vol,
    };
    par_rows(
        out,
        l.len(),
        l.row(),
        MIN_LEN / 4,
        #[inline(always)]
        |off, mut o: PerMat<(&mut [f64], &mut [f64], &mut [f64])>| {
            let len = o.get(0).0.len();
            l.rows(
                off,
                len,
                #[inline(always)]
                |start, j, k| {
                    for d in 0..l.dim {
                        let Some(range) = l.face_i(d, j, k) else {
                            continue;
                        };
                        // the axis-d face velocities of every material, picked once per row
                        let mut arr: [&mut [f64]; MAX_MATERIALS] = Default::default();
                        for (m, slot) in o.0.iter_mut().enumerate() {
                            if let Some(t) = slot {
                                arr[m] = match d {
                                    0 => &mut *t.0,
                                    1 => &mut *t.1,
                                    _ => &mut *t.2,
                                };
                            }
                        }
                        let row = FaceRow {
                            first: start + range.start,
                            end: start + range.end,
                            off,
                            stride: l.stride[d],
                            kdx: dt / l.dx[d],
                            g: dt * grav[d],
                            dt,
                        };
                        // two materials (the common mixture) with the loops over materials unrolled,
                        // the axis a constant
                        let faces = match (n, d) {
                            (2, 0) => exchange_faces::<2, 0>,
                            (2, 1) => exchange_faces::<2, 1>,
                            (2, _) => exchange_faces::<2, 2>,
                            (_, 0) => exchange_faces::<0, 0>,
                            (_, 1) => exchange_faces::<0, 1>,
                            _ => exchange_faces::<0, 2>,
                        };
                        faces(&row, n, &cells, k_mom, &mut arr);
                    }
                },
            );
        },
    );
}

/// One row of faces along one axis for [`exchange_faces`].
struct FaceRow {
    /// Flat index of the upper-side cell of the first and one past the last face.
    first: usize,
    end: usize,
    /// Flat index of the piece's first cell (output offset).
    off: usize,
    stride: usize,
    /// Δt/Δx and Δt g along the axis.
    kdx: f64,
    g: f64,
    dt: f64,
}

/// The cell arrays step 3 reads.
struct FaceCells<'a> {
    press: &'a [f64],
    mass: [&'a [f64]; MAX_MATERIALS],
    vel: [&'a [glam::DVec3]; MAX_MATERIALS],
    sp_vol: [&'a [f64]; MAX_MATERIALS],
    vol_frac: [&'a [f64]; MAX_MATERIALS],
    /// Cell volume V (m³).
    vol: f64,
}

/// u*_f of every material on a row of faces along axis `AXIS`, then their exchange; `N`
/// materials if non-zero (unrolled), else `n`. Every array is cut to the faces of the row
/// first (lower- and upper-side cells), so the loop runs without bounds checks.
#[inline(never)]
fn exchange_faces<const N: usize, const AXIS: usize>(
    row: &FaceRow,
    n: usize,
    cells: &FaceCells,
    k_mom: &[f64],
    arr: &mut [&mut [f64]; MAX_MATERIALS],
) {
    // chosen per row through a function pointer, so the wide path is entered here
    mpmice_engine::cpu::wide(
        #[inline(always)]
        || exchange_faces_in::<N, AXIS>(row, n, cells, k_mom, arr),
    )
}

/// [`exchange_faces`]' body.
#[inline(always)]
fn exchange_faces_in<const N: usize, const AXIS: usize>(
    row: &FaceRow,
    n: usize,
    cells: &FaceCells,
    k_mom: &[f64],
    arr: &mut [&mut [f64]; MAX_MATERIALS],
) {
    let nm = if N > 0 { N } else { n };
    let FaceCells {
        press: p,
        mass,
        vel,
        sp_vol: sv,
        vol_frac: th,
        vol,
    } = *cells;
    let (s, kdx, g, dt) = (row.stride, row.kdx, row.g, row.dt);
    let len = row.end - row.first;
    let (hi0, lo0) = (row.first, row.first - s);
    // the row's faces: lower-side cells lo0.., upper-side cells hi0..
    fn sides(a: &[f64], lo0: usize, hi0: usize, len: usize) -> (&[f64], &[f64]) {
        (&a[lo0..lo0 + len], &a[hi0..hi0 + len])
    }
    let side = |a| sides(a, lo0, hi0, len);
    let (p_lo, p_hi) = side(p);
    let mut m_lo: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut m_hi = m_lo;
    let (mut v_lo, mut v_hi, mut t_lo, mut t_hi) = (m_lo, m_lo, m_lo, m_lo);
    let mut u_lo: [&[glam::DVec3]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut u_hi = u_lo;
    for m in 0..nm {
        (m_lo[m], m_hi[m]) = side(mass[m]);
        (v_lo[m], v_hi[m]) = side(sv[m]);
        (t_lo[m], t_hi[m]) = side(th[m]);
        (u_lo[m], u_hi[m]) = (&vel[m][lo0..lo0 + len], &vel[m][hi0..hi0 + len]);
    }
    let first_out = hi0 - row.off;
    let mut out: [&mut [f64]; MAX_MATERIALS] = Default::default();
    for (o, a) in out.iter_mut().zip(arr.iter_mut()).take(nm) {
        *o = &mut a[first_out..first_out + len];
    }
    let ones = [1.0; MAX_MATERIALS];
    let two = (nm == 2).then(|| TwoCoefficients::of(k_mom));
    for i in 0..len {
        let dp = p_hi[i] - p_lo[i];
        let mut u = [0.0; MAX_MATERIALS];
        let mut vh = [0.0; MAX_MATERIALS];
        let mut tf = [0.0; MAX_MATERIALS];
        for m in 0..nm {
            vh[m] = if nm > 1 {
                mixture_face_sp_vol(t_lo[m][i], t_hi[m][i], m_lo[m][i], m_hi[m][i], vol)
            } else {
                harmonic(v_lo[m][i], v_hi[m][i])
            };
            u[m] = predicted_face_velocity(
                m_lo[m][i],
                m_hi[m][i],
                u_lo[m][i][AXIS],
                u_hi[m][i][AXIS],
                vh[m],
                dp,
                kdx,
                g,
            );
            tf[m] = 0.5 * (t_lo[m][i] + t_hi[m][i]);
        }
        if let Some(two) = &two {
            two.exchange(&vh, &tf, &ones, dt, &mut u);
        } else {
            exchange_scalar(
                nm,
                k_mom,
                &vh[..nm],
                &tf[..nm],
                &ones[..nm],
                dt,
                &mut u[..nm],
            );
        }
        for m in 0..nm {
            out[m][i] = u[m];
        }
    }
}

/// Face-velocity BCs on the domain-boundary faces (after the exchange).
pub fn face_velocity_boundaries(
    grid: Res<GridRes>,
    bcs: Res<Boundaries>,
    mut q: Query<&mut FaceVelocity>,
) {
    let l = Layout::new(&grid.0);
    for mut fv in q.iter_mut() {
        face_velocity_bcs(&l, &bcs.0, &mut fv.vel);
    }
}
