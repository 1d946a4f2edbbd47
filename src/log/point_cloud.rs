//! `sensor_msgs/msg/PointCloud2` with its `sensor_msgs/msg/PointField`s: an unorganised cloud
//! (height 1) of little-endian points, each `point_step` bytes with named fields at fixed byte
//! offsets, as RViz, Foxglove and PCL (`pcl_conversions`) read it. Colour follows PCL's
//! convention: a `FLOAT32` field `rgb` whose four bytes are the packed `0x00RRGGBB` integer.
//! [`CloudLayout`] lays fields out with natural alignment and writes points; [`PointCloud2Msg`]
//! reads fields back by name (for tests and tools). Units are whatever the writer says (the map's
//! clouds: metres in the map's frame).

use serde::{Deserialize, Serialize};

use super::header::Header;

/// `PointField.datatype` values (sensor_msgs/msg/PointField constants).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    /// `UINT8 = 2`.
    U8,
    /// `UINT32 = 6`.
    U32,
    /// `FLOAT32 = 7`.
    F32,
}

impl FieldType {
    /// The `datatype` code.
    pub fn code(self) -> u8 {
        match self {
            FieldType::U8 => 2,
            FieldType::U32 => 6,
            FieldType::F32 => 7,
        }
    }

    /// Bytes of one value (also its alignment).
    pub fn size(self) -> u32 {
        match self {
            FieldType::U8 => 1,
            FieldType::U32 | FieldType::F32 => 4,
        }
    }

    /// The type of a `datatype` code this module writes.
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            2 => Some(FieldType::U8),
            6 => Some(FieldType::U32),
            7 => Some(FieldType::F32),
            _ => None,
        }
    }
}

/// `sensor_msgs/msg/PointField`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointFieldMsg {
    /// Field name.
    pub name: String,
    /// Byte offset in a point.
    pub offset: u32,
    /// `datatype` code ([`FieldType::code`]).
    pub datatype: u8,
    /// Values per point (1 here).
    pub count: u32,
}

/// `sensor_msgs/msg/PointCloud2`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointCloud2Msg {
    /// Stamp and frame of the points.
    pub header: Header,
    /// 1: an unorganised cloud.
    pub height: u32,
    /// Number of points.
    pub width: u32,
    /// The fields of a point.
    pub fields: Vec<PointFieldMsg>,
    /// Always false here (little endian).
    pub is_bigendian: bool,
    /// Bytes per point.
    pub point_step: u32,
    /// Bytes per row (`point_step × width`).
    pub row_step: u32,
    /// The points.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
    /// True when no point has a non-finite coordinate.
    pub is_dense: bool,
}

/// A layout of point fields: names, types and offsets with natural alignment.
#[derive(Debug, Clone, PartialEq)]
pub struct CloudLayout {
    fields: Vec<PointFieldMsg>,
    types: Vec<FieldType>,
    point_step: u32,
}

impl CloudLayout {
    /// Lay out `fields` in order, each aligned to its size; the point is padded to 4 bytes.
    pub fn new<'a>(fields: impl IntoIterator<Item = (&'a str, FieldType)>) -> Self {
        let mut offset = 0u32;
        let mut out = Vec::new();
        let mut types = Vec::new();
        for (name, ty) in fields {
            offset = offset.div_ceil(ty.size()) * ty.size();
            out.push(PointFieldMsg {
                name: name.to_string(),
                offset,
                datatype: ty.code(),
                count: 1,
            });
            types.push(ty);
            offset += ty.size();
        }
        CloudLayout {
            fields: out,
            types,
            point_step: offset.div_ceil(4) * 4,
        }
    }

    /// Bytes per point.
    pub fn point_step(&self) -> u32 {
        self.point_step
    }

    /// The fields, in order.
    pub fn fields(&self) -> &[PointFieldMsg] {
        &self.fields
    }

    /// Append one point to `data`: `values[i]` is field `i`'s value (integers given as f64 are
    /// rounded and saturated to the field's type). Panics if the value count is not the field
    /// count (a programming error).
    pub fn push_point(&self, values: &[PointValue], data: &mut Vec<u8>) {
        assert_eq!(values.len(), self.fields.len(), "one value per field");
        let start = data.len();
        data.resize(start + self.point_step as usize, 0);
        let point = &mut data[start..];
        for ((f, ty), v) in self.fields.iter().zip(&self.types).zip(values) {
            let o = f.offset as usize;
            match (ty, v) {
                (FieldType::F32, PointValue::F32(x)) => {
                    point[o..o + 4].copy_from_slice(&x.to_le_bytes())
                }
                (FieldType::U32, PointValue::U32(x)) => {
                    point[o..o + 4].copy_from_slice(&x.to_le_bytes())
                }
                (FieldType::U8, PointValue::U8(x)) => point[o] = *x,
                (ty, v) => panic!("field {} is {ty:?}, value {v:?}", f.name),
            }
        }
    }

    /// The message holding `data` (points pushed by [`CloudLayout::push_point`]).
    pub fn message(&self, header: Header, data: Vec<u8>, is_dense: bool) -> PointCloud2Msg {
        let width = (data.len() / self.point_step.max(1) as usize) as u32;
        PointCloud2Msg {
            header,
            height: 1,
            width,
            fields: self.fields.clone(),
            is_bigendian: false,
            point_step: self.point_step,
            row_step: self.point_step * width,
            data,
            is_dense,
        }
    }
}

/// One field value of a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointValue {
    /// `FLOAT32`.
    F32(f32),
    /// `UINT32`.
    U32(u32),
    /// `UINT8`.
    U8(u8),
}

/// PCL's packed colour: the `0x00RRGGBB` integer's bytes as an `f32` (the `rgb` field).
pub fn packed_rgb(rgb: [u8; 3]) -> f32 {
    f32::from_bits(((rgb[0] as u32) << 16) | ((rgb[1] as u32) << 8) | rgb[2] as u32)
}

impl PointCloud2Msg {
    /// The field named `name`.
    pub fn field(&self, name: &str) -> Option<&PointFieldMsg> {
        self.fields.iter().find(|f| f.name == name)
    }

    /// Check the layout: one row, little endian, `row_step` and `data` consistent with the
    /// points, every field inside a point.
    pub fn check(&self) -> Result<(), String> {
        if self.is_bigendian {
            return Err("big-endian point clouds are not read".into());
        }
        let points = self.height as u64 * self.width as u64;
        if self.row_step as u64 != self.point_step as u64 * self.width as u64
            || self.data.len() as u64 != points * self.point_step as u64
        {
            return Err(format!(
                "{} × {} points of {} bytes, row_step {}, but {} data bytes",
                self.height,
                self.width,
                self.point_step,
                self.row_step,
                self.data.len()
            ));
        }
        for f in &self.fields {
            let ty = FieldType::from_code(f.datatype)
                .ok_or_else(|| format!("field {}: datatype {} not read", f.name, f.datatype))?;
            if f.offset + ty.size() * f.count > self.point_step {
                return Err(format!("field {} lies beyond the point", f.name));
            }
        }
        Ok(())
    }

    /// The values of field `name` of every point, as f64 (`None` when there is no such field).
    pub fn values(&self, name: &str) -> Option<Vec<f64>> {
        let f = self.field(name)?;
        let ty = FieldType::from_code(f.datatype)?;
        let o = f.offset as usize;
        Some(
            self.data
                .chunks_exact(self.point_step as usize)
                .map(|p| match ty {
                    FieldType::U8 => p[o] as f64,
                    FieldType::U32 => {
                        u32::from_le_bytes(p[o..o + 4].try_into().expect("4 bytes")) as f64
                    }
                    FieldType::F32 => {
                        f32::from_le_bytes(p[o..o + 4].try_into().expect("4 bytes")) as f64
                    }
                })
                .collect(),
        )
    }

    /// The `rgb` field unpacked, per point.
    pub fn rgb(&self) -> Option<Vec<[u8; 3]>> {
        let f = self.field("rgb")?;
        let o = f.offset as usize;
        Some(
            self.data
                .chunks_exact(self.point_step as usize)
                .map(|p| {
                    let v = u32::from_le_bytes(p[o..o + 4].try_into().expect("4 bytes"));
                    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
                })
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::cdr;
    use crate::log::header::Time;

    #[test]
    fn layout_aligns_each_field_to_its_size() {
        let l = CloudLayout::new([
            ("x", FieldType::F32),
            ("label", FieldType::U8),
            ("confidence", FieldType::F32),
            ("a", FieldType::U8),
            ("b", FieldType::U8),
        ]);
        let offsets: Vec<u32> = l.fields().iter().map(|f| f.offset).collect();
        assert_eq!(offsets, vec![0, 4, 8, 12, 13]);
        assert_eq!(l.point_step(), 16);
    }

    #[test]
    fn points_round_trip_through_cdr() {
        let l = CloudLayout::new([
            ("x", FieldType::F32),
            ("rgb", FieldType::F32),
            ("label", FieldType::U8),
            ("n", FieldType::U32),
        ]);
        let mut data = Vec::new();
        l.push_point(
            &[
                PointValue::F32(1.5),
                PointValue::F32(packed_rgb([10, 20, 30])),
                PointValue::U8(3),
                PointValue::U32(70_000),
            ],
            &mut data,
        );
        l.push_point(
            &[
                PointValue::F32(-2.25),
                PointValue::F32(packed_rgb([255, 0, 128])),
                PointValue::U8(0),
                PointValue::U32(1),
            ],
            &mut data,
        );
        let header = Header {
            stamp: Time::from_nanos(1_500_000_000),
            frame_id: "base_link".into(),
        };
        let msg = l.message(header, data, true);
        let bytes = cdr::encode(&msg).unwrap();
        let back: PointCloud2Msg = cdr::decode(&bytes).unwrap();
        assert_eq!(back, msg);
        back.check().unwrap();
        assert_eq!(back.width, 2);
        assert_eq!(back.row_step, 2 * back.point_step);
        assert_eq!(back.values("x").unwrap(), vec![1.5, -2.25]);
        assert_eq!(back.values("label").unwrap(), vec![3.0, 0.0]);
        assert_eq!(back.values("n").unwrap(), vec![70_000.0, 1.0]);
        assert_eq!(back.rgb().unwrap(), vec![[10, 20, 30], [255, 0, 128]]);
        assert!(back.values("missing").is_none());
    }

    #[test]
    fn inconsistent_sizes_are_refused() {
        let l = CloudLayout::new([("x", FieldType::F32)]);
        let mut msg = l.message(Header::default(), vec![0; 12], true);
        msg.check().unwrap();
        msg.row_step = 8;
        assert!(msg.check().is_err());
    }
}
