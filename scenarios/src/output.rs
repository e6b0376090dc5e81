//! Writing one output frame of a run: a `.vtp` per solid material (particles) and one `.vti`
//! with the cell fields of every fluid material plus the shared pressure, indexed by a `.pvd`
//! time series that ParaView opens directly. Each file is written atomically (temporary file
//! in the same directory, then renamed), so a run stopped at any point leaves complete files.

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
        let mut qc = world.query::<(&Material, &CellFields)>();
        let mut fluids: Vec<(usize, String, &CellFields)> = qc
            .iter(world)
            .map(|(m, c)| (m.index, m.name.clone(), c))
            .collect();
        if !fluids.is_empty() {
            fluids.sort_by_key(|f| f.0);
            let shared = world.get_resource::<SharedCells>();
            let file = format!("cells_{label}.vti");
            let path = self.dir.join(&file);
            at_path(&path, write_cells(&path, &grid, &fluids, shared))?;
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
        vtk::scalars("mass", p.mass.clone()),
        vtk::scalars("volume", p.vol.clone()),
        vtk::scalars("J", j),
        vtk::scalars("mean_pressure", pressure),
        vtk::tensors("stress", &p.stress),
        vtk::tensors("deformation_gradient", &p.def_grad),
        vtk::scalars("temperature", p.temp.clone()),
        vtk::vectors("reference_position", &p.x0),
    ];
    arrays.push(DataArray {
        name: "id".into(),
        components: 1,
        values: vtk::ArrayValues::U32(std::borrow::Cow::Borrowed(&p.id)),
    });
    vtk::write_vtp(path, &p.x, &arrays)
}

fn interior<T: Copy>(grid: &Grid, v: &[T]) -> Vec<T> {
    grid.interior_cells().map(|c| v[c]).collect()
}

fn write_cells(
    path: &Path,
    grid: &Grid,
    fluids: &[(usize, String, &CellFields)],
    shared: Option<&SharedCells>,
) -> io::Result<()> {
    let vol = grid.cell_volume();
    let mut arrays = Vec::new();
    if let Some(s) = shared {
        arrays.push(vtk::scalars("pressure", interior(grid, &s.press)));
        arrays.push(vtk::scalars("press_eq", interior(grid, &s.press_eq)));
        let iters: Vec<f64> = interior(grid, &s.press_eq_iters)
            .into_iter()
            .map(f64::from)
            .collect();
        arrays.push(vtk::scalars("press_eq_iterations", iters));
    }
    for (_, name, c) in fluids {
        let n = sanitize(name);
        let rho: Vec<f64> = interior(grid, &c.mass)
            .into_iter()
            .map(|m| m / vol)
            .collect();
        arrays.push(vtk::scalars(format!("{n}/density"), rho));
        arrays.push(vtk::vectors(
            format!("{n}/velocity"),
            &interior(grid, &c.vel),
        ));
        arrays.push(vtk::scalars(
            format!("{n}/temperature"),
            interior(grid, &c.temp),
        ));
        arrays.push(vtk::scalars(
            format!("{n}/vol_frac"),
            interior(grid, &c.vol_frac),
        ));
        arrays.push(vtk::scalars(
            format!("{n}/rho_micro"),
            interior(grid, &c.rho_micro),
        ));
        arrays.push(vtk::scalars(
            format!("{n}/sound_speed"),
            interior(grid, &c.sound_speed),
        ));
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
