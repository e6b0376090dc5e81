//! Minimal VTK XML writers that ParaView opens: PolyData (`.vtp`) for particles, ImageData
//! (`.vti`) for cell-centred fields, and a `.pvd` collection giving the time series.
//!
//! Data arrays are written inline as base64-encoded binary with a UInt64 byte-count header
//! (`format="binary"`, `header_type="UInt64"`), which is valid XML. The bytes are the columns'
//! own memory, viewed with `bytemuck` (no per-element conversion), so the file declares the
//! machine's byte order (little-endian on every platform we build for).

use std::fmt::Write as _;
use std::io;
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
    F64(std::borrow::Cow<'a, [f64]>),
    /// 32-bit unsigned integers.
    U32(std::borrow::Cow<'a, [u32]>),
}

impl DataArray<'_> {
    fn type_name(&self) -> &'static str {
        match self.values {
            ArrayValues::F64(_) => "Float64",
            ArrayValues::U32(_) => "UInt32",
        }
    }

    /// The values' bytes, in the machine's byte order ([`BYTE_ORDER`]).
    fn bytes(&self) -> &[u8] {
        match &self.values {
            ArrayValues::F64(v) => bytemuck::cast_slice(v),
            ArrayValues::U32(v) => bytemuck::cast_slice(v),
        }
    }

    fn write(&self, out: &mut String) {
        let data = self.bytes();
        let mut blob = Vec::with_capacity(8 + data.len());
        blob.extend_from_slice(&(data.len() as u64).to_ne_bytes());
        blob.extend_from_slice(data);
        let _ = write!(
            out,
            "<DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"binary\">",
            self.type_name(),
            xml_escape(&self.name),
            self.components
        );
        out.push_str(&base64(&blob));
        out.push_str("</DataArray>\n");
    }
}

/// A scalar f64 array.
pub fn scalars(name: impl Into<String>, v: Vec<f64>) -> DataArray<'static> {
    DataArray {
        name: name.into(),
        components: 1,
        values: ArrayValues::F64(v.into()),
    }
}

/// A 3-vector f64 array (x, y, z per tuple: `DVec3` is three packed f64).
pub fn vectors(name: impl Into<String>, v: &[glam::DVec3]) -> DataArray<'static> {
    let flat: Vec<f64> = bytemuck::cast_slice(v).to_vec();
    DataArray {
        name: name.into(),
        components: 3,
        values: ArrayValues::F64(flat.into()),
    }
}

/// A 3×3 tensor array, written row-major (xx, xy, xz, yx, ...) as ParaView expects.
pub fn tensors(name: impl Into<String>, v: &[glam::DMat3]) -> DataArray<'static> {
    let flat: Vec<f64> = v
        .iter()
        .flat_map(|m| m.transpose().to_cols_array())
        .collect();
    DataArray {
        name: name.into(),
        components: 9,
        values: ArrayValues::F64(flat.into()),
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
    let mut s = header("PolyData");
    let _ = writeln!(
        s,
        "<PolyData>\n<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\">"
    );
    s.push_str("<PointData>\n");
    for a in arrays {
        a.write(&mut s);
    }
    s.push_str("</PointData>\n<Points>\n");
    vectors("Points", points).write(&mut s);
    s.push_str("</Points>\n<Verts>\n");
    let conn: Vec<u32> = (0..n as u32).collect();
    let offs: Vec<u32> = (1..=n as u32).collect();
    DataArray {
        name: "connectivity".into(),
        components: 1,
        values: ArrayValues::U32(conn.into()),
    }
    .write(&mut s);
    DataArray {
        name: "offsets".into(),
        components: 1,
        values: ArrayValues::U32(offs.into()),
    }
    .write(&mut s);
    s.push_str("</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    super::write_atomic(path, s)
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
    let mut s = header("ImageData");
    let _ = writeln!(
        s,
        "<ImageData WholeExtent=\"{ext}\" Origin=\"{} {} {}\" Spacing=\"{} {} {}\">\n<Piece Extent=\"{ext}\">\n<CellData>",
        origin[0], origin[1], origin[2], spacing[0], spacing[1], spacing[2]
    );
    for a in arrays {
        a.write(&mut s);
    }
    s.push_str("</CellData>\n</Piece>\n</ImageData>\n</VTKFile>\n");
    super::write_atomic(path, s)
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
    super::write_atomic(path, s)
}

/// Standard base64 (RFC 4648) with padding.
pub fn base64(data: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(data.len().div_ceil(3) * 4);
    for chunk in data.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        out.push(T[(n >> 18) as usize & 63] as char);
        out.push(T[(n >> 12) as usize & 63] as char);
        out.push(if chunk.len() > 1 {
            T[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if chunk.len() > 2 {
            T[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The byte view of the columns is exactly the values' bytes in the declared order, the
    /// count header included (what the per-element conversion used to write).
    #[test]
    fn arrays_are_written_as_the_values_bytes_in_the_declared_order() {
        let f = [1.5, -0.0, f64::MIN_POSITIVE, 1e300];
        let u = [0u32, 1, 0xdead_beef];
        let per_element_f: Vec<u8> = if BYTE_ORDER == "LittleEndian" {
            f.iter().flat_map(|x| x.to_le_bytes()).collect()
        } else {
            f.iter().flat_map(|x| x.to_be_bytes()).collect()
        };
        let per_element_u: Vec<u8> = if BYTE_ORDER == "LittleEndian" {
            u.iter().flat_map(|x| x.to_le_bytes()).collect()
        } else {
            u.iter().flat_map(|x| x.to_be_bytes()).collect()
        };
        let a = scalars("f", f.to_vec());
        assert_eq!(a.bytes(), &per_element_f[..]);
        let b = DataArray {
            name: "u".into(),
            components: 1,
            values: ArrayValues::U32(u[..].into()),
        };
        assert_eq!(b.bytes(), &per_element_u[..]);
        let mut out = String::new();
        a.write(&mut out);
        let mut blob = (per_element_f.len() as u64).to_ne_bytes().to_vec();
        blob.extend_from_slice(&per_element_f);
        assert!(
            out.contains(&format!(">{}</DataArray>", base64(&blob))),
            "{out}"
        );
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
    fn base64_matches_rfc4648_vectors() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }
}
