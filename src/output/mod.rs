//! Writing what a run produces: snapshots (VTK XML unstructured grids, which ParaView and
//! meshio open without extra code), damage pictures (PNG) and the restart checkpoint.

pub mod checkpoint;
pub mod font;
pub mod frame;
pub mod picture;
pub mod vtu;
