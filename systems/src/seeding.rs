//! What a solid's regions fill of one particle-lattice sub-cell (the setup of the paper's
//! §3 particles and of the initial volume fractions θ). A sub-cell is the box of side
//! Δx/n_ppc around a lattice point; it becomes at most one particle. The material's `fill`
//! chooses the rule ([`Fill`]):
//!
//! * **`centre`** (the reference's): the sub-cell belongs, whole, to the first region
//!   containing its centre: V_p = θ_r V_sub at the lattice point. A curved boundary becomes a
//!   staircase of sub-cells.
//! * **`clipped`**: a sub-cell that a region boundary cuts is sampled on a regular grid of
//!   [`samples_per_axis`]^D points s; it holds a particle if any sample is inside a region,
//!   with V_p = V_sub Σ_s θ_r(s) / N_s (θ_r of the first region containing s, 0 outside) and
//!   m_p = ρ₀ V_p, at the centroid of the samples inside. The particles then carry the
//!   regions' volume, mass and first moment to the sampling error. A sub-cell that no
//!   boundary cuts (decided exactly from the shapes, [`is_cut`]) is seeded by the centre
//!   rule, bit for bit: a body whose boundaries lie on sub-cell faces seeds as before.
//!
//! The fluids' initial θ in a clipped sub-cell is the mean over the same samples of their
//! painted θ times what the solids leave (`ice::spawn_fluid`), so Σθ = 1 in every cell at the
//! start.

use glam::DVec3;
use mpmice_engine::scene::{Fill, Region, Shape};

/// Sample points per axis of a cut sub-cell: 16 (256 in 2D), 8 in 3D (512).
pub fn samples_per_axis(dim: usize) -> usize {
    if dim >= 3 { 8 } else { 16 }
}

/// What a material's regions fill of a sub-cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubCellFill {
    /// The region whose state the particle takes (the one containing the centre, else the
    /// first containing a sample).
    pub region: usize,
    /// Σ θ_r over the sub-cell / V_sub: the particle's volume is `share` V_sub.
    pub share: f64,
    /// Where the particle sits.
    pub position: DVec3,
}

/// Does `shape` contain all of the open box (lo, hi) (`Some(true)`), none of it
/// (`Some(false)`), or is it unknown / cut (`None`)? Conservative: `Some` only when sure.
fn classify_box(shape: &Shape, lo: DVec3, hi: DVec3, dim: usize) -> Option<bool> {
    // nearest and farthest distance of the box from a centre (first `dim` axes)
    let dist = |c: &[f64; 3]| {
        let (mut near, mut far) = (0.0, 0.0);
        for d in 0..dim {
            let a = lo[d] - c[d];
            let b = hi[d] - c[d];
            let n = if a > 0.0 {
                a
            } else if b < 0.0 {
                -b
            } else {
                0.0
            };
            let f = a.abs().max(b.abs());
            near += n * n;
            far += f * f;
        }
        (f64::sqrt(near), f64::sqrt(far))
    };
    match shape {
        Shape::Box { lower, upper } => {
            if (0..dim).any(|d| hi[d] <= lower[d] || lo[d] >= upper[d]) {
                Some(false)
            } else if (0..dim).all(|d| lo[d] >= lower[d] && hi[d] <= upper[d]) {
                Some(true)
            } else {
                None
            }
        }
        Shape::Sphere { center, radius } => {
            let (near, far) = dist(center);
            if near >= *radius {
                Some(false)
            } else if far <= *radius {
                Some(true)
            } else {
                None
            }
        }
        Shape::Annulus {
            center,
            inner_radius,
            outer_radius,
        } => {
            let (near, far) = dist(center);
            if far <= *inner_radius || near >= *outer_radius {
                Some(false)
            } else if near >= *inner_radius && far <= *outer_radius {
                Some(true)
            } else {
                None
            }
        }
        Shape::Everywhere => Some(true),
    }
}

/// Is the sub-cell of centre `x` and half-size `half` cut by a boundary of `regions`?
pub fn is_cut(regions: &[Region], x: DVec3, half: DVec3, dim: usize) -> bool {
    regions
        .iter()
        .any(|r| classify_box(&r.shape, x - half, x + half, dim).is_none())
}

/// The sample points of the sub-cell of centre `x`, half-size `half`.
pub fn samples(x: DVec3, half: DVec3, dim: usize) -> impl Iterator<Item = DVec3> {
    let m = samples_per_axis(dim);
    let count = m.pow(dim as u32);
    (0..count).map(move |s| {
        let mut y = x;
        let mut rest = s;
        for d in 0..dim {
            let a = rest % m;
            rest /= m;
            y[d] = x[d] - half[d] + (a as f64 + 0.5) / m as f64 * 2.0 * half[d];
        }
        y
    })
}

/// The first region containing `x`.
fn region_at(regions: &[Region], x: DVec3, dim: usize) -> Option<usize> {
    regions.iter().position(|r| r.shape.contains(x, dim))
}

/// What `regions` fill of the sub-cell of centre `x`, half-size `half`, under `rule`;
/// `None`: no particle.
pub fn sub_cell_fill(
    regions: &[Region],
    x: DVec3,
    half: DVec3,
    dim: usize,
    rule: Fill,
) -> Option<SubCellFill> {
    let at_centre = region_at(regions, x, dim);
    if rule == Fill::Centre || !is_cut(regions, x, half, dim) {
        return at_centre.map(|j| SubCellFill {
            region: j,
            share: regions[j].volume_fraction,
            position: x,
        });
    }
    let (mut sum, mut count, mut inside) = (0.0, 0usize, 0usize);
    let mut first = None;
    let mut centroid = DVec3::ZERO;
    for y in samples(x, half, dim) {
        count += 1;
        if let Some(j) = region_at(regions, y, dim) {
            sum += regions[j].volume_fraction;
            first.get_or_insert(j);
            centroid += y;
            inside += 1;
        }
    }
    if inside == 0 {
        return None;
    }
    let region = at_centre.or(first)?;
    // the centroid of the samples inside (x̄ = Σ y / N_in); the inactive axes stay at x
    let mut position = x;
    for d in 0..dim {
        position[d] = centroid[d] / inside as f64;
    }
    Some(SubCellFill {
        region,
        share: sum / count as f64,
        position,
    })
}

/// Is the sub-cell filled by samples for a solid of these `regions` and `rule` (clipped, and
/// a boundary cuts it)? The fluids then fill what its samples leave.
pub fn clips(regions: &[Region], rule: Fill, x: DVec3, half: DVec3, dim: usize) -> bool {
    rule == Fill::Clipped && is_cut(regions, x, half, dim)
}

/// The share of point `y` a solid of these `regions` takes: θ_r of the first region
/// containing it, 0 outside them.
pub fn solid_share_at(regions: &[Region], y: DVec3, dim: usize) -> f64 {
    region_at(regions, y, dim).map_or(0.0, |j| regions[j].volume_fraction)
}
