//! Boundary conditions of the cell-centred ICE state: the ghost ("extra") cells are filled
//! once per step where the reference fills them (after advection for the new state, before
//! advection for the Lagrangian state), and the face velocities on the domain boundary are
//! set after the face exchange (step 3).
//!
//! Per face and per variable (scene `FaceBc`):
//! * symmetry: scalars zero-gradient, the normal velocity component mirrored (face
//!   velocity 0);
//! * wall: as symmetry, but all velocity components mirrored (no slip);
//! * zero-gradient: copy of the adjacent interior cell;
//! * periodic: copy of the interior cell on the opposite side;
//! * Dirichlet: the given velocity / temperature / density (or the density ρ(p, T) from a
//!   given pressure) at the ghost-cell centre, the rest zero-gradient; the ghost mass is
//!   ρ·θV with the adjacent interior cell's volume fraction θ.
//!
//! With gravity along an axis, the ghost mass across a symmetry, wall or zero-gradient face
//! of that axis is extrapolated geometrically from the two adjacent interior cells
//! (M_g = M₁²/M₂): for an isothermal column in discrete hydrostatic balance this continues
//! the exact discrete profile, so the face pressure of the boundary face balances gravity.

use super::fields::Layout;
use crate::eos::FluidEos;
use glam::DVec3;
use mpmice_engine::scene::FaceBc;

/// Mutable view of one material's primitive cell state.
pub struct StateMut<'a> {
    /// Cell mass (kg).
    pub mass: &'a mut [f64],
    /// Velocity (m/s).
    pub vel: &'a mut [DVec3],
    /// Temperature (K).
    pub temp: &'a mut [f64],
    /// Specific volume (m³/kg).
    pub sp_vol: &'a mut [f64],
    /// Volume fractions of the last equilibration (read only; sets Dirichlet ghost masses).
    pub vol_frac: &'a [f64],
}

impl<'a> StateMut<'a> {
    /// The primitive state of a material's cell fields.
    pub fn of(cf: &'a mut mpmice_engine::components::CellFields) -> Self {
        let mpmice_engine::components::CellFields {
            mass,
            vel,
            temp,
            sp_vol,
            vol_frac,
            ..
        } = cf;
        StateMut {
            mass,
            vel,
            temp,
            sp_vol,
            vol_frac,
        }
    }
}

/// Calls `f(ghost, adjacent_interior, second_interior, periodic_partner)` for every ghost
/// cell of face (axis `d`, upper side if `upper`), over the full extent of the other axes.
pub fn for_face(l: &Layout, d: usize, upper: bool, mut f: impl FnMut(usize, usize, usize, usize)) {
    let n = l.n[d];
    let (ghost, adj, second, partner) = if upper {
        (n + 1, n, n.saturating_sub(1).max(1), 1)
    } else {
        (0, 1, 2.min(n), n)
    };
    let (a, b) = match d {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    for y in 0..l.dims[b] {
        for x in 0..l.dims[a] {
            let base = x * l.stride[a] + y * l.stride[b];
            let s = l.stride[d];
            f(
                base + ghost * s,
                base + adj * s,
                base + second * s,
                base + partner * s,
            );
        }
    }
}

/// Fill the ghost cells of one material's state.
pub fn fill_state_ghosts(
    l: &Layout,
    bcs: &[FaceBc; 6],
    eos: &FluidEos,
    gravity: DVec3,
    s: StateMut,
) {
    let StateMut {
        mass,
        vel,
        temp,
        sp_vol,
        vol_frac,
    } = s;
    for d in 0..l.dim {
        for upper in [false, true] {
            let bc = &bcs[2 * d + usize::from(upper)];
            let hydro = gravity[d] != 0.0 && l.n[d] >= 2;
            for_face(l, d, upper, |gc, ic, i2, pc| match bc {
                // filled by exchange with the rank that owns the cells
                FaceBc::Neighbor => {}
                FaceBc::Periodic => {
                    mass[gc] = mass[pc];
                    vel[gc] = vel[pc];
                    temp[gc] = temp[pc];
                    sp_vol[gc] = sp_vol[pc];
                }
                FaceBc::Symmetry | FaceBc::Wall | FaceBc::ZeroGradient => {
                    mass[gc] = if hydro {
                        mass[ic] * (mass[ic] / mass[i2])
                    } else {
                        mass[ic]
                    };
                    temp[gc] = temp[ic];
                    sp_vol[gc] = sp_vol[ic];
                    let mut v = vel[ic];
                    match bc {
                        FaceBc::Symmetry => v[d] = -v[d],
                        FaceBc::Wall => v = -v,
                        _ => {}
                    }
                    vel[gc] = v;
                }
                FaceBc::Dirichlet {
                    pressure,
                    velocity,
                    temperature,
                    density,
                } => {
                    let t = temperature.unwrap_or(temp[ic]);
                    temp[gc] = t;
                    vel[gc] = velocity.map(DVec3::from_array).unwrap_or(vel[ic]);
                    let rho = density.or_else(|| pressure.map(|p| eos.density(p, t)));
                    match rho {
                        Some(rho) => {
                            // ρ θ V with the adjacent cell's volume fraction
                            mass[gc] = rho * vol_frac[ic].max(super::TINY_VOL_FRAC) * l.vol;
                            sp_vol[gc] = 1.0 / rho;
                        }
                        None => {
                            mass[gc] = mass[ic];
                            sp_vol[gc] = sp_vol[ic];
                        }
                    }
                }
            });
        }
    }
}

/// Boundary face velocities of one material after the face exchange: the normal velocity
/// is zero on symmetry and wall faces and the given value on Dirichlet-velocity faces;
/// zero-gradient, periodic and other Dirichlet faces keep the computed value.
pub fn face_velocity_bcs(l: &Layout, bcs: &[FaceBc; 6], vel: &mut [Vec<f64>; 3]) {
    for d in 0..l.dim {
        for upper in [false, true] {
            let value = match &bcs[2 * d + usize::from(upper)] {
                FaceBc::Symmetry | FaceBc::Wall => Some(0.0),
                FaceBc::Dirichlet {
                    velocity: Some(v), ..
                } => Some(v[d]),
                _ => None,
            };
            let Some(value) = value else { continue };
            let face = if upper { l.n[d] + 1 } else { 1 };
            let (a, b) = match d {
                0 => (1, 2),
                1 => (0, 2),
                _ => (0, 1),
            };
            let arr = &mut vel[d];
            for y in l.g[b]..l.g[b] + l.n[b] {
                for x in l.g[a]..l.g[a] + l.n[a] {
                    arr[x * l.stride[a] + y * l.stride[b] + face * l.stride[d]] = value;
                }
            }
        }
    }
}

/// Pressure in the ghost cells after step 5: periodic faces copy P of the opposite interior
/// cell, Dirichlet-pressure faces take the value, every other face keeps its ghost
/// equilibrium pressure (computed from the BC-filled ghost state, hydrostatic with gravity)
/// plus the adjacent cell's ΔP.
pub fn pressure_ghosts(
    l: &Layout,
    bcs: &[FaceBc; 6],
    press_eq: &[f64],
    press: &mut [f64],
    del_press: &mut [f64],
) {
    for d in 0..l.dim {
        for upper in [false, true] {
            let bc = &bcs[2 * d + usize::from(upper)];
            for_face(l, d, upper, |gc, ic, _, pc| match bc {
                FaceBc::Neighbor => {}
                FaceBc::Periodic => {
                    press[gc] = press[pc];
                    del_press[gc] = del_press[pc];
                }
                FaceBc::Dirichlet {
                    pressure: Some(p), ..
                } => {
                    press[gc] = *p;
                    del_press[gc] = 0.0;
                }
                _ => {
                    del_press[gc] = del_press[ic];
                    press[gc] = press_eq[gc] + del_press[ic];
                }
            });
        }
    }
}

/// Ghost values of a scalar by copy: periodic faces from the opposite interior cell, every
/// other face from the adjacent one (the initial pressure guess of the ghost cells).
pub fn copy_scalar_ghosts(l: &Layout, bcs: &[FaceBc; 6], a: &mut [f64]) {
    for d in 0..l.dim {
        for upper in [false, true] {
            let bc = &bcs[2 * d + usize::from(upper)];
            if *bc == FaceBc::Neighbor {
                continue;
            }
            let periodic = *bc == FaceBc::Periodic;
            for_face(l, d, upper, |gc, ic, _, pc| {
                a[gc] = if periodic { a[pc] } else { a[ic] }
            });
        }
    }
}
