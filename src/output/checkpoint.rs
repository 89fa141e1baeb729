//! The restart checkpoint: the complete simulation state in bincode (exact f64), written at
//! every output time, so that `collide run --resume DIR` continues with identical results.

use serde::{Deserialize, Serialize};
use sph::Checkpoint;
use std::path::Path;

/// What a resumed run needs besides the simulation itself.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    /// The next output time to write (index into the scenario's output times).
    pub next_output: usize,
    pub checkpoint: Checkpoint,
}

pub fn write(path: &Path, state: &RunState) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    let file = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
    bincode::serialize_into(file, state)?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}

pub fn read(path: &Path) -> anyhow::Result<RunState> {
    let file = std::io::BufReader::new(
        std::fs::File::open(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
    );
    Ok(bincode::deserialize_from(file)?)
}
