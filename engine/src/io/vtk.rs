//! Minimal VTK XML writers that ParaView opens: PolyData (`.vtp`) for particles, ImageData
//! (`.vti`) for cell-centred fields, and a `.pvd` collection giving the time series.
//!
//! Data arrays are written inline as base64-encoded binary with a UInt64 byte-count header
//! (`format="binary"`, `header_type="UInt64"`), which is valid XML. The bytes are the columns'
//! own memory, viewed with `bytemuck` (no per-element conversion), so the file declares the
//! machine's byte order (little-endian on every platform we build for).
//!
//! Frames are streamed: each array is base64-encoded (the `base64` crate's streaming
//! encoder) straight from the columns into a buffered file, so writing a frame allocates no
//! whole-file string and no copy of a column that is written as stored: interior rows of a
//! field with ghost cells are written as runs of the column ([`ArrayValues::F64Runs`]), and
//! tensors are transposed to ParaView's row-major order a few at a time
//! ([`ArrayValues::Tensors`]). Every file goes to a temporary name in the same directory
//! first and is renamed into place when complete, so a reader (or a killed run) never sees a
//! truncated file.

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD;
use base64::write::EncoderWriter;
use std::borrow::Cow;
use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

/// One named data array: `components` values per tuple, stored flat.
pub struct DataArray<'a> {
    /// Array name shown in ParaView.
    pub name: String,
    /// Values per tuple (1 scalar, 3 vector, 9 tensor).
    pub components: usize,
    /// The values, tuple-major.
    pub values: ArrayValues<'a>,
}

/// Array element storage.
pub enum ArrayValues<'a> {
    /// 64-bit floats.
    F64(Cow<'a, [f64]>),
    /// 32-bit unsigned integers.
    U32(Cow<'a, [u32]>),
    /// 64-bit floats written as the concatenation of these runs (no copy).
    F64Runs(Vec<&'a [f64]>),
    /// 3×3 tensors, written row-major (xx, xy, xz, yx, ...) as ParaView expects.
    Tensors(&'a [glam::DMat3]),
}

impl DataArray<'_> {
    fn type_name(&self) -> &'static str {
        match self.values {
            ArrayValues::U32(_) => "UInt32",
            _ => "Float64",
        }
    }

    /// Length of the values in bytes.
    fn byte_len(&self) -> usize {
        match &self.values {
            ArrayValues::F64(v) => v.len() * 8,
            ArrayValues::U32(v) => v.len() * 4,
            ArrayValues::F64Runs(runs) => runs.iter().map(|r| r.len() * 8).sum(),
            ArrayValues::Tensors(t) => t.len() * 72,
        }
    }

    /// Stream the values' bytes, in the machine's byte order ([`BYTE_ORDER`]), into `out`.
    fn write_values(&self, out: &mut impl Write) -> io::Result<()> {
        match &self.values {
            ArrayValues::F64(v) => out.write_all(bytemuck::cast_slice(v)),
            ArrayValues::U32(v) => out.write_all(bytemuck::cast_slice(v)),
            ArrayValues::F64Runs(runs) => runs
                .iter()
                .try_for_each(|r| out.write_all(bytemuck::cast_slice(r))),
            ArrayValues::Tensors(t) => {
                let mut rows = [0.0f64; 9 * 64];
                for chunk in t.chunks(64) {
                    for (dst, m) in rows.chunks_exact_mut(9).zip(chunk) {
                        dst.copy_from_slice(&m.transpose().to_cols_array());
                    }
                    out.write_all(bytemuck::cast_slice(&rows[..9 * chunk.len()]))?;
                }
                Ok(())
            }
        }
    }

    /// The `<DataArray>` element: count header and values, base64-encoded together.
    fn write(&self, out: &mut impl Write) -> io::Result<()> {
        write!(
            out,
            "<DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"binary\">",
            self.type_name(),
            xml_escape(&self.name),
            self.components
        )?;
        {
            let mut enc = EncoderWriter::new(&mut *out, &STANDARD);
            enc.write_all(&(self.byte_len() as u64).to_ne_bytes())?;
            self.write_values(&mut enc)?;
            enc.finish()?;
        }
        out.write_all(b"</DataArray>\n")
    }
}

/// A scalar f64 array.
pub fn scalars<'a>(name: impl Into<String>, v: impl Into<Cow<'a, [f64]>>) -> DataArray<'a> {
    DataArray {
        name: name.into(),
        components: 1,
        values: ArrayValues::F64(v.into()),
    }
}

/// A 3-vector f64 array (x, y, z per tuple: `DVec3` is three packed f64), not copied.
pub fn vectors(name: impl Into<String>, v: &[glam::DVec3]) -> DataArray<'_> {
    DataArray {
        name: name.into(),
        components: 3,
        values: ArrayValues::F64(Cow::Borrowed(bytemuck::cast_slice(v))),
    }
}

/// A 3×3 tensor array, written row-major (xx, xy, xz, yx, ...) as ParaView expects.
pub fn tensors(name: impl Into<String>, v: &[glam::DMat3]) -> DataArray<'_> {
    DataArray {
        name: name.into(),
        components: 9,
        values: ArrayValues::Tensors(v),
    }
}

/// An f64 array of `components` values per tuple gathered from runs of a column.
pub fn runs<'a>(name: impl Into<String>, components: usize, runs: Vec<&'a [f64]>) -> DataArray<'a> {
    DataArray {
        name: name.into(),
        components,
        values: ArrayValues::F64Runs(runs),
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The byte order of the binary data: the machine's, since the arrays are written from the
/// columns' memory.
pub const BYTE_ORDER: &str = if cfg!(target_endian = "little") {
    "LittleEndian"
} else {
    "BigEndian"
};

fn header(kind: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"{BYTE_ORDER}\" header_type=\"UInt64\">\n"
    )
}

/// Write particles as PolyData vertices.
pub fn write_vtp(path: &Path, points: &[glam::DVec3], arrays: &[DataArray]) -> io::Result<()> {
    let n = points.len();
    super::write_atomic_with(path, |out| {
        out.write_all(header("PolyData").as_bytes())?;
        writeln!(
            out,
            "<PolyData>\n<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\">"
        )?;
        out.write_all(b"<PointData>\n")?;
        for a in arrays {
            a.write(out)?;
        }
        out.write_all(b"</PointData>\n<Points>\n")?;
        vectors("Points", points).write(out)?;
        out.write_all(b"</Points>\n<Verts>\n")?;
        let conn: Vec<u32> = (0..n as u32).collect();
        DataArray {
            name: "connectivity".into(),
            components: 1,
            values: ArrayValues::U32(conn.into()),
        }
        .write(out)?;
        let offs: Vec<u32> = (1..=n as u32).collect();
        DataArray {
            name: "offsets".into(),
            components: 1,
            values: ArrayValues::U32(offs.into()),
        }
        .write(out)?;
        out.write_all(b"</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n")
    })
}

/// Write cell-centred fields on a uniform grid as ImageData (`cells` per axis, ≥ 1).
pub fn write_vti(
    path: &Path,
    origin: [f64; 3],
    spacing: [f64; 3],
    cells: [usize; 3],
    arrays: &[DataArray],
) -> io::Result<()> {
    let ext = format!("0 {} 0 {} 0 {}", cells[0], cells[1], cells[2]);
    super::write_atomic_with(path, |out| {
        out.write_all(header("ImageData").as_bytes())?;
        writeln!(
            out,
            "<ImageData WholeExtent=\"{ext}\" Origin=\"{} {} {}\" Spacing=\"{} {} {}\">\n<Piece Extent=\"{ext}\">\n<CellData>",
            origin[0], origin[1], origin[2], spacing[0], spacing[1], spacing[2]
        )?;
        for a in arrays {
            a.write(out)?;
        }
        out.write_all(b"</CellData>\n</Piece>\n</ImageData>\n</VTKFile>\n")
    })
}

/// One entry of a `.pvd` collection.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PvdEntry {
    /// Simulated time (s).
    pub time: f64,
    /// Part index (one per file kind written per frame).
    pub part: usize,
    /// File name relative to the `.pvd`.
    pub file: String,
}

/// Write the `.pvd` collection (ParaView's time series).
pub fn write_pvd(path: &Path, entries: &[PvdEntry]) -> io::Result<()> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for e in entries {
        let _ = writeln!(
            s,
            "<DataSet timestep=\"{:e}\" group=\"\" part=\"{}\" file=\"{}\"/>",
            e.time,
            e.part,
            xml_escape(&e.file)
        );
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    super::write_atomic_with(path, |out| out.write_all(s.as_bytes()))
}

/// Standard base64 (RFC 4648) with padding.
pub fn base64(data: &[u8]) -> String {
    STANDARD.encode(data)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn written(a: &DataArray) -> String {
        let mut out = Vec::new();
        a.write(&mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    fn encoded(values: &[u8]) -> String {
        let mut blob = (values.len() as u64).to_ne_bytes().to_vec();
        blob.extend_from_slice(values);
        format!(">{}</DataArray>", base64(&blob))
    }

    fn ne_bytes_f64(v: &[f64]) -> Vec<u8> {
        if BYTE_ORDER == "LittleEndian" {
            v.iter().flat_map(|x| x.to_le_bytes()).collect()
        } else {
            v.iter().flat_map(|x| x.to_be_bytes()).collect()
        }
    }

    /// The streamed array is the count header and the values' bytes in the declared order,
    /// base64-encoded together (what the per-element conversion used to write).
    #[test]
    fn arrays_are_written_as_the_values_bytes_in_the_declared_order() {
        let f = [1.5, -0.0, f64::MIN_POSITIVE, 1e300];
        let u = [0u32, 1, 0xdead_beef];
        let per_element_u: Vec<u8> = if BYTE_ORDER == "LittleEndian" {
            u.iter().flat_map(|x| x.to_le_bytes()).collect()
        } else {
            u.iter().flat_map(|x| x.to_be_bytes()).collect()
        };
        let a = scalars("f", &f[..]);
        assert!(written(&a).contains(&encoded(&ne_bytes_f64(&f))));
        let b = DataArray {
            name: "u".into(),
            components: 1,
            values: ArrayValues::U32(u[..].into()),
        };
        assert!(written(&b).contains(&encoded(&per_element_u)));
    }

    #[test]
    fn runs_and_tensors_stream_the_same_bytes_as_their_copies() {
        let col: Vec<f64> = (0..20).map(|i| i as f64 * 0.5).collect();
        let gathered: Vec<f64> = col[2..6].iter().chain(&col[12..19]).copied().collect();
        let a = runs("r", 1, vec![&col[2..6], &col[12..19]]);
        assert!(written(&a).contains(&encoded(&ne_bytes_f64(&gathered))));
        // 130 tensors: more than one chunk of the transposing buffer.
        let t: Vec<glam::DMat3> = (0..130)
            .map(|i| glam::DMat3::from_cols_array(&std::array::from_fn(|k| (9 * i + k) as f64)))
            .collect();
        let row_major: Vec<f64> = t
            .iter()
            .flat_map(|m| {
                let c = m.to_cols_array();
                [c[0], c[3], c[6], c[1], c[4], c[7], c[2], c[5], c[8]]
            })
            .collect();
        assert!(written(&tensors("t", &t)).contains(&encoded(&ne_bytes_f64(&row_major))));
    }

    #[test]
    fn vectors_are_tuple_major() {
        let v = [
            glam::DVec3::new(1.0, 2.0, 3.0),
            glam::DVec3::new(4.0, 5.0, 6.0),
        ];
        let a = vectors("v", &v);
        let ArrayValues::F64(flat) = &a.values else {
            panic!("f64 array expected")
        };
        assert_eq!(&flat[..], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(a.components, 3);
    }

    #[test]
    fn a_failed_write_leaves_neither_the_file_nor_its_temporary() {
        let dir = std::env::temp_dir().join(format!("mpmice-vtk-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("frame.vtp");
        let r = super::super::write_atomic_with(&path, |out| {
            out.write_all(b"<?xml")?;
            Err(io::Error::other("disk full"))
        });
        assert!(r.is_err());
        assert!(!path.exists() && !super::super::temporary_path(&path).exists());
        super::super::write_atomic_with(&path, |out| out.write_all(b"done")).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"done");
        assert!(!super::super::temporary_path(&path).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn base64_matches_rfc4648_vectors() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }
}
