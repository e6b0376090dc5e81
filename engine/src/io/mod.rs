//! Input/output: VTK XML writers for ParaView and checkpoint files.

pub mod checkpoint;
pub mod vtk;
