//! Snapshots as VTK XML UnstructuredGrid files (`.vtu`), one vertex cell per particle, with
//! every field as point data in inline base64 binary (little-endian, UInt64 headers), and a
//! `.pvd` collection that gives ParaView the times.
//!
//! The grid's field data holds the time (`TimeValue`, VTK's name for it, in s after first
//! contact) and the names behind the integer codes: one one-value array per material
//! (`material:basalt` = 0) and per body (`body:target` = 0), which ParaView lists in its
//! information panel and meshio reads into `mesh.field_data`. With the fragments of the state,
//! each particle also carries its damage-aware fragment (`fragment`, 0 the most massive) and
//! the bound aggregate that fragment belongs to (`aggregate`, 0 the largest remnant).

use base64::Engine;
use sph::particles::FieldValues;
use sph::{Particles, Simulation};
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

/// Appends one binary DataArray: base64 of (u64 byte count, little-endian data).
fn data_array(xml: &mut String, name: &str, kind: &str, components: usize, bytes: &[u8]) {
    let mut block = Vec::with_capacity(bytes.len() + 8);
    block.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    block.extend_from_slice(bytes);
    let _ = writeln!(
        xml,
        "<DataArray type=\"{kind}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"binary\">{}</DataArray>",
        base64::engine::general_purpose::STANDARD.encode(&block)
    );
}

fn f64s(values: impl Iterator<Item = f64>) -> Vec<u8> {
    values.flat_map(f64::to_le_bytes).collect()
}

fn i64s(values: impl Iterator<Item = i64>) -> Vec<u8> {
    values.flat_map(i64::to_le_bytes).collect()
}

/// What a snapshot says beside the particle fields: the names behind the material and body
/// codes, and each particle's fragment and aggregate (indices, by particle index) where known.
#[derive(Clone, Debug, Default)]
pub struct Labels<'a> {
    pub material_names: &'a [String],
    pub body_names: &'a [String],
    pub fragment: Option<Vec<u32>>,
    pub aggregate: Option<Vec<u32>>,
}

/// `text` safe inside an XML attribute.
fn attribute(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Writes the current state of `sim` to `path`: every particle field ([`Particles::fields`],
/// under its own name but for the few renamed here; D itself rather than D^(1/3)), the
/// damage-reduced pressure `pressure`, and `labels` (module docs).
pub fn write_snapshot(
    path: &Path,
    sim: &Simulation,
    pressure: &[f64],
    labels: &Labels,
) -> std::io::Result<()> {
    let p: &Particles = sim.particles();
    let n = p.len();
    let mut xml = String::new();
    let _ = write!(
        xml,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n<FieldData>\n<DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{:e}</DataArray>\n",
        sim.time()
    );
    for (kind, names) in [("material", labels.material_names), ("body", labels.body_names)] {
        for (code, name) in names.iter().enumerate() {
            // Variants of one material (a strengthless body's fluid basalt beside a strong
            // body's, or two density scales) share its name; a repeated name gets its code, so
            // that every code keeps a key (`material:basalt`, `material:basalt#2`).
            let label = if names[..code].contains(name) { format!("{name}#{code}") } else { name.clone() };
            let _ = writeln!(
                xml,
                "<DataArray type=\"Int64\" Name=\"{kind}:{}\" NumberOfTuples=\"1\" format=\"ascii\">{code}</DataArray>",
                attribute(&label)
            );
        }
    }
    let _ = write!(xml, "</FieldData>\n<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n<Points>\n");
    data_array(&mut xml, "position", "Float64", 3, &f64s(p.pos.iter().flat_map(|x| x.iter().copied())));
    xml.push_str("</Points>\n<Cells>\n");
    data_array(&mut xml, "connectivity", "Int64", 1, &i64s(0..n as i64));
    data_array(&mut xml, "offsets", "Int64", 1, &i64s(1..=n as i64));
    data_array(&mut xml, "types", "UInt8", 1, &vec![1u8; n]);
    xml.push_str("</Cells>\n<PointData Scalars=\"damage\" Vectors=\"velocity\">\n");
    data_array(&mut xml, "pressure", "Float64", 1, &f64s(pressure.iter().copied()));
    for (name, ids) in [("fragment", &labels.fragment), ("aggregate", &labels.aggregate)] {
        if let Some(ids) = ids {
            data_array(&mut xml, name, "Int64", 1, &i64s(ids.iter().map(|&i| i64::from(i))));
        }
    }
    for field in p.fields() {
        if field.values.is_empty() {
            continue;
        }
        let name = match field.name {
            // The points themselves.
            "pos" => continue,
            // D itself, which is what a picture shows.
            "damage_cbrt" => {
                data_array(&mut xml, "damage", "Float64", 1, &f64s(p.damage_cbrt.iter().map(|d| d.powi(3))));
                continue;
            }
            "vel" => "velocity",
            "h" => "smoothing_length",
            "av_alpha" => "viscosity_alpha",
            name => name,
        };
        match field.values {
            FieldValues::Scalar(v) => data_array(&mut xml, name, "Float64", 1, &f64s(v.iter().copied())),
            FieldValues::Vector(v) => {
                data_array(&mut xml, name, "Float64", 3, &f64s(v.iter().flat_map(|x| x.iter().copied())))
            }
            FieldValues::Tensor(v) => data_array(
                &mut xml,
                name,
                "Float64",
                9,
                &f64s(v.iter().flat_map(|x| x.to_matrix().iter().copied().collect::<Vec<_>>())),
            ),
            FieldValues::Count(v) => {
                data_array(&mut xml, name, "Int64", 1, &i64s(v.iter().map(|&x| x as i64)))
            }
            FieldValues::Index(v) => {
                data_array(&mut xml, name, "Int64", 1, &i64s(v.iter().map(|&x| x as i64)))
            }
        }
    }
    xml.push_str("</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    std::fs::File::create(path)?.write_all(xml.as_bytes())
}

/// Writes a ParaView collection of `(time, file name)` snapshots.
pub fn write_collection(path: &Path, snapshots: &[(f64, String)]) -> std::io::Result<()> {
    let mut xml = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\">\n<Collection>\n",
    );
    for (t, file) in snapshots {
        let _ = writeln!(xml, "<DataSet timestep=\"{t:e}\" part=\"0\" file=\"{file}\"/>");
    }
    xml.push_str("</Collection>\n</VTKFile>\n");
    std::fs::write(path, xml)
}
