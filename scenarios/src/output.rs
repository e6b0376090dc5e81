//! Writing one output frame of a run: a `.vtp` per solid material (particles) and one `.vti`
//! with the cell fields of every material plus the shared pressure, indexed by a `.pvd`
//! time series that ParaView opens directly. Each file is written atomically (temporary file
//! in the same directory, then renamed), so a run stopped at any point leaves complete files.
//!
//! A solid of a coupled scene has its own cell fields (step 1 of the paper's step: its dual
//! representation on the grid). In an MPM-only scene no system computes them, so a frame bins
//! the particles into cells when it is written ([`binned_solid_cells`]: ρ = Σ_p m_p / V,
//! u = Σ_p m_p v_p / Σ_p m_p, θ = Σ_p V_p / V, by the cell holding the particle's centre):
//! ParaView shows the solid's Eulerian picture at no cost per step.

use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, Particles, SharedCells};
use mpmice_engine::grid::Grid;
use mpmice_engine::io::vtk::{self, DataArray, PvdEntry};
use mpmice_engine::resources::{GridRes, SimClock};
use std::io;
use std::path::{Path, PathBuf};

/// Accumulates the frames of a run in a directory.
pub struct FrameWriter {
    dir: PathBuf,
    entries: Vec<PvdEntry>,
    /// Number of frames written so far.
    pub frames: usize,
}

/// `result`, with an error naming `path` (an I/O error alone does not say which file).
pub fn at_path<T>(path: &Path, result: io::Result<T>) -> io::Result<T> {
    result.map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", path.display())))
}

impl FrameWriter {
    /// Writer into `dir` (created if missing).
    pub fn new(dir: &Path) -> io::Result<Self> {
        at_path(dir, std::fs::create_dir_all(dir))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            entries: Vec::new(),
            frames: 0,
        })
    }

    /// Writer into `dir` that continues a run restarted from a checkpoint: `frames` frames
    /// were written before it, and `entries` are the `.pvd` entries of those frames.
    pub fn resume(dir: &Path, frames: usize, entries: Vec<PvdEntry>) -> io::Result<Self> {
        let mut w = Self::new(dir)?;
        w.frames = frames;
        w.entries = entries;
        Ok(w)
    }

    /// The `.pvd` entries of the frames written so far.
    pub fn entries(&self) -> &[PvdEntry] {
        &self.entries
    }

    /// Write the current state as frame `self.frames` (or with a custom `tag`).
    pub fn write(&mut self, world: &mut World, tag: Option<&str>) -> io::Result<()> {
        let time = world.resource::<SimClock>().time;
        let grid = world.resource::<GridRes>().0.clone();
        let label = tag
            .map(str::to_string)
            .unwrap_or_else(|| format!("{:05}", self.frames));
        let mut part = 0;
        let mut q = world.query::<(&Material, Option<&Particles>)>();
        let mut solids: Vec<(usize, String, &Particles)> = q
            .iter(world)
            .filter_map(|(m, p)| p.map(|p| (m.index, m.name.clone(), p)))
            .collect();
        solids.sort_by_key(|s| s.0);
        for (_, name, p) in solids {
            let file = format!("particles_{}_{label}.vtp", sanitize(&name));
            let path = self.dir.join(&file);
            at_path(&path, write_particles(&path, p))?;
            if tag.is_none() {
                self.entries.push(PvdEntry { time, part, file });
            }
            part += 1;
        }
        let mut qs = world.query_filtered::<(&Material, &Particles), Without<CellFields>>();
        let mut binned: Vec<(usize, String, BinnedCells)> = qs
            .iter(world)
            .map(|(m, p)| (m.index, m.name.clone(), binned_solid_cells(&grid, p)))
            .collect();
        binned.sort_by_key(|b| b.0);
        let mut qc = world.query::<(&Material, &CellFields)>();
        let mut fluids: Vec<(usize, String, &CellFields)> = qc
            .iter(world)
            .map(|(m, c)| (m.index, m.name.clone(), c))
            .collect();
        fluids.sort_by_key(|f| f.0);
        if !fluids.is_empty() || !binned.is_empty() {
            let shared = world.get_resource::<SharedCells>();
            let file = format!("cells_{label}.vti");
            let path = self.dir.join(&file);
            at_path(&path, write_cells(&path, &grid, &fluids, &binned, shared))?;
            if tag.is_none() {
                self.entries.push(PvdEntry { time, part, file });
            }
        }
        if tag.is_none() {
            self.frames += 1;
            let path = self.dir.join("series.pvd");
            at_path(&path, vtk::write_pvd(&path, &self.entries))?;
        }
        Ok(())
    }
}

fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn write_particles(path: &Path, p: &Particles) -> io::Result<()> {
    let j: Vec<f64> = p.def_grad.iter().map(|f| f.determinant()).collect();
    let pressure: Vec<f64> = p
        .stress
        .iter()
        .map(|s| -(s.x_axis.x + s.y_axis.y + s.z_axis.z) / 3.0)
        .collect();
    let mut arrays: Vec<DataArray> = vec![
        vtk::vectors("velocity", &p.v),
        vtk::scalars("mass", &p.mass[..]),
        vtk::scalars("volume", &p.vol[..]),
        vtk::scalars("J", j),
        vtk::scalars("mean_pressure", pressure),
        vtk::tensors("stress", &p.stress),
        vtk::tensors("deformation_gradient", &p.def_grad),
        vtk::scalars("temperature", &p.temp[..]),
        vtk::vectors("reference_position", &p.x0),
    ];
    arrays.push(DataArray {
        name: "id".into(),
        components: 1,
        values: vtk::ArrayValues::U32(std::borrow::Cow::Borrowed(&p.id)),
    });
    vtk::write_vtp(path, &p.x, &arrays)
}

/// The interior cells of a cell column, x fastest: one run per interior row (no copy).
fn interior_rows<'a, T: bytemuck::Pod, U: bytemuck::Pod>(grid: &Grid, v: &'a [T]) -> Vec<&'a [U]> {
    let g = [0, 1, 2].map(|d| grid.ghost(d));
    let c = grid.cells;
    let mut rows = Vec::with_capacity(c[1] * c[2]);
    for k in 0..c[2] {
        for j in 0..c[1] {
            let start = grid.cell_index(g[0], j + g[1], k + g[2]);
            rows.push(bytemuck::cast_slice(&v[start..start + c[0]]));
        }
    }
    rows
}

/// A cell column's interior as a VTK array of `components` f64 per cell.
fn interior<'a, T: bytemuck::Pod>(
    grid: &Grid,
    name: String,
    components: usize,
    v: &'a [T],
) -> DataArray<'a> {
    vtk::runs(name, components, interior_rows(grid, v))
}

/// ρ = m / V over the interior cells (computed: one column).
fn interior_density(grid: &Grid, mass: &[f64]) -> Vec<f64> {
    let vol = grid.cell_volume();
    interior_rows::<f64, f64>(grid, mass)
        .into_iter()
        .flatten()
        .map(|m| m / vol)
        .collect()
}

/// A particle-only solid's cell fields, binned from its particles for output.
#[derive(Clone, Debug, PartialEq)]
pub struct BinnedCells {
    /// Solid mass per storage cell (kg).
    pub mass: Vec<f64>,
    /// Mass-weighted particle velocity per cell (m/s; zero where the cell is empty).
    pub vel: Vec<glam::DVec3>,
    /// Solid volume fraction θ = Σ_p V_p / V (may exceed 1 under compression past the
    /// particles' share; it is the particles' own volume, not an equilibrated fraction).
    pub vol_frac: Vec<f64>,
}

/// Bin the particles of one solid by the cell that holds each particle's centre (particles
/// outside the physical domain land in ghost cells, which frames do not show).
pub fn binned_solid_cells(grid: &Grid, p: &Particles) -> BinnedCells {
    let n = grid.num_cells();
    let dims = grid.cell_dims();
    let mut mass = vec![0.0; n];
    let mut mom = vec![glam::DVec3::ZERO; n];
    let mut vol = vec![0.0; n];
    for i in 0..p.len() {
        let mut ijk = [0usize; 3];
        for (d, slot) in ijk.iter_mut().enumerate() {
            *slot = grid.cell_of(p.x[i][d], d).clamp(0, dims[d] as isize - 1) as usize;
        }
        let c = grid.cell_index(ijk[0], ijk[1], ijk[2]);
        mass[c] += p.mass[i];
        mom[c] += p.mass[i] * p.v[i];
        vol[c] += p.vol[i];
    }
    let cell_vol = grid.cell_volume();
    let vel = mass
        .iter()
        .zip(&mom)
        .map(|(&m, &q)| if m > 0.0 { q / m } else { glam::DVec3::ZERO })
        .collect();
    let vol_frac = vol.iter().map(|v| v / cell_vol).collect();
    BinnedCells {
        mass,
        vel,
        vol_frac,
    }
}

fn write_cells(
    path: &Path,
    grid: &Grid,
    fluids: &[(usize, String, &CellFields)],
    binned: &[(usize, String, BinnedCells)],
    shared: Option<&SharedCells>,
) -> io::Result<()> {
    let mut arrays = Vec::new();
    if let Some(s) = shared {
        arrays.push(interior(grid, "pressure".into(), 1, &s.press));
        arrays.push(interior(grid, "press_eq".into(), 1, &s.press_eq));
        let iters: Vec<f64> = interior_rows::<u32, u32>(grid, &s.press_eq_iters)
            .into_iter()
            .flatten()
            .map(|&i| f64::from(i))
            .collect();
        arrays.push(vtk::scalars("press_eq_iterations", iters));
    }
    for (_, name, c) in fluids {
        let n = sanitize(name);
        arrays.push(vtk::scalars(
            format!("{n}/density"),
            interior_density(grid, &c.mass),
        ));
        arrays.push(interior(grid, format!("{n}/velocity"), 3, &c.vel));
        arrays.push(interior(grid, format!("{n}/temperature"), 1, &c.temp));
        arrays.push(interior(grid, format!("{n}/vol_frac"), 1, &c.vol_frac));
        arrays.push(interior(grid, format!("{n}/rho_micro"), 1, &c.rho_micro));
        arrays.push(interior(
            grid,
            format!("{n}/sound_speed"),
            1,
            &c.sound_speed,
        ));
    }
    for (_, name, b) in binned {
        let n = sanitize(name);
        arrays.push(vtk::scalars(
            format!("{n}/density"),
            interior_density(grid, &b.mass),
        ));
        arrays.push(interior(grid, format!("{n}/velocity"), 3, &b.vel));
        arrays.push(interior(grid, format!("{n}/vol_frac"), 1, &b.vol_frac));
    }
    let cells = grid.cells;
    vtk::write_vti(
        path,
        grid.lower.to_array(),
        grid.dx.to_array(),
        cells,
        &arrays,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn binned_solid_cells_keep_mass_momentum_and_volume_per_cell() {
        // 2D grid of 2×2 cells over [0, 2]², slab thickness 1: cell volume 1 m³.
        let grid = Grid::new(2, DVec3::ZERO, DVec3::ONE, [2, 2, 1]);
        let mut p = Particles::default();
        p.push(
            DVec3::new(0.25, 0.25, 0.5),
            DVec3::new(1.0, 0.0, 0.0),
            2.0,
            0.25,
            300.0,
        );
        p.push(
            DVec3::new(0.75, 0.75, 0.5),
            DVec3::new(-2.0, 3.0, 0.0),
            1.0,
            0.5,
            300.0,
        );
        p.push(
            DVec3::new(1.5, 1.5, 0.5),
            DVec3::new(0.0, 0.0, 0.0),
            4.0,
            0.125,
            300.0,
        );
        let b = binned_solid_cells(&grid, &p);
        let lower_left = grid.cell_index(1, 1, 0);
        let upper_right = grid.cell_index(2, 2, 0);
        assert_eq!(b.mass[lower_left], 3.0);
        assert_eq!(b.vol_frac[lower_left], 0.75);
        // (2·(1,0) + 1·(−2,3)) / 3 = (0, 1).
        assert_eq!(b.vel[lower_left], DVec3::new(0.0, 1.0, 0.0));
        assert_eq!(b.mass[upper_right], 4.0);
        assert_eq!(b.vol_frac[upper_right], 0.125);
        let empty = grid.cell_index(2, 1, 0);
        assert_eq!((b.mass[empty], b.vol_frac[empty]), (0.0, 0.0));
        assert_eq!(b.mass.iter().sum::<f64>(), 7.0);
    }
}
