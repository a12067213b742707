//! The `foam.BubbleFrame` protobuf message of the MCAP encoding, encoded, decoded and
//! described from a column list (`bubbles::COLUMNS`): `frame` is field 1 (uint32),
//! `time_s` field 2 (double), and the column at position `k` of the list (from `id` on)
//! is the packed repeated field `k + 1`. A new column at the end of the list is the next
//! field number; nothing here changes.
//!
//! Decoding follows protobuf's rules for what it may meet: fields it does not know are
//! skipped, a repeated field may come packed or one value at a time (or both), and a field
//! the file's schema does not declare is not there (an older file: the column reads as
//! absent). Every length is checked against the bytes that are there before anything is
//! reserved.

use super::proto::{field, file, message};
use crate::table::{Column, ColumnType, Values};
use prost::Message;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::FileDescriptorSet;
use std::borrow::Borrow;

pub const MESSAGE: &str = "foam.BubbleFrame";

/// The protobuf field number of the column at position `k` of the list.
fn number(k: usize) -> u32 {
    k as u32 + 1
}

fn proto_type(ty: ColumnType) -> Type {
    match ty {
        ColumnType::UInt32 => Type::Uint32,
        ColumnType::UInt64 => Type::Uint64,
        ColumnType::Float32 => Type::Float,
        ColumnType::Float64 => Type::Double,
        ColumnType::List(_) | ColumnType::ListInt64 => {
            unreachable!("foam.bubbles has no list columns")
        }
    }
}

/// The schema of `/bubbles`: a `FileDescriptorSet` with `foam.BubbleFrame`, declaring the
/// required columns and the optional ones in `optional`.
pub fn descriptor<C: Borrow<Column>>(declared: &[C], optional: &[&C]) -> Vec<u8> {
    let fields = declared
        .iter()
        .map(Borrow::borrow)
        .enumerate()
        .filter(|(_, c): &(usize, &Column)| {
            !c.is_optional() || optional.iter().any(|o| (*o).borrow().name == c.name)
        })
        .map(|(k, c)| field(c.name, number(k) as i32, proto_type(c.ty), k >= 2, None))
        .collect();
    FileDescriptorSet {
        file: vec![file(
            "foam/BubbleFrame.proto",
            "foam",
            &[],
            vec![message("BubbleFrame", fields)],
        )],
    }
    .encode_to_vec()
}

/// Which declared columns a file's `foam.BubbleFrame` descriptor declares (by position in
/// `declared`). Each required column must be there with its number and type; an optional
/// one may be missing (the file has no values for it); fields this build does not know are
/// ignored.
pub fn declared_in<C: Borrow<Column>>(
    declared: &[C],
    minor: u32,
    descriptor: &[u8],
) -> Result<Vec<bool>, String> {
    let set = FileDescriptorSet::decode(descriptor)
        .map_err(|e| format!("the {MESSAGE} schema is not a FileDescriptorSet ({e})"))?;
    let msg = set
        .file
        .iter()
        .filter(|f| f.package() == "foam")
        .flat_map(|f| &f.message_type)
        .find(|m| m.name() == "BubbleFrame")
        .ok_or_else(|| format!("the /bubbles schema does not describe {MESSAGE}"))?;
    declared
        .iter()
        .map(Borrow::borrow)
        .enumerate()
        .map(|(k, c): (usize, &Column)| {
            let Some(f) = msg.field.iter().find(|f| f.name() == c.name) else {
                return if c.is_optional() {
                    Ok(false)
                } else {
                    Err(format!("the {MESSAGE} schema has no field `{}`", c.name))
                };
            };
            if !c.known_in(minor) {
                return Ok(false);
            }
            let repeated = f.label() == Label::Repeated;
            if f.number() != number(k) as i32 || f.r#type() != proto_type(c.ty) || repeated != (k >= 2)
            {
                return Err(format!(
                    "the {MESSAGE} schema declares `{}` as field {} of type {:?}, expected field {} of type {:?}",
                    c.name,
                    f.number(),
                    f.r#type(),
                    number(k),
                    proto_type(c.ty)
                ));
            }
            Ok(true)
        })
        .collect()
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push(v as u8 | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// Encodes a frame: `columns[k]` holds the values of the column at position `k >= 2`
/// (`None`: not written). As prost writes proto3: fields in number order, zero scalars
/// and empty repeated fields left out.
pub fn encode(frame: u32, time_s: f64, columns: &[Option<&Values>]) -> Vec<u8> {
    let mut out = vec![];
    if frame != 0 {
        varint(&mut out, u64::from(number(0)) << 3);
        varint(&mut out, u64::from(frame));
    }
    if time_s != 0.0 {
        varint(&mut out, u64::from(number(1)) << 3 | 1);
        out.extend_from_slice(&time_s.to_le_bytes());
    }
    let mut body = vec![];
    for (k, v) in columns.iter().enumerate() {
        let Some(v) = v.filter(|v| !v.is_empty()) else {
            continue;
        };
        body.clear();
        match v {
            Values::UInt32(x) => x.iter().for_each(|&a| varint(&mut body, u64::from(a))),
            Values::UInt64(x) => x.iter().for_each(|&a| varint(&mut body, a)),
            Values::Float32(x) => x
                .iter()
                .for_each(|a| body.extend_from_slice(&a.to_le_bytes())),
            Values::Float64(x) => x
                .iter()
                .for_each(|a| body.extend_from_slice(&a.to_le_bytes())),
        }
        varint(&mut out, u64::from(number(k)) << 3 | 2);
        varint(&mut out, body.len() as u64);
        out.extend_from_slice(&body);
    }
    out
}

/// A decoded frame: `columns[k]` for each declared position (`None` for `frame`, `time_s`
/// and columns the file does not declare).
pub struct Decoded {
    pub frame: u32,
    pub time_s: f64,
    pub columns: Vec<Option<Values>>,
}

struct Wire<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Wire<'a> {
    fn done(&self) -> bool {
        self.at >= self.b.len()
    }
    fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = *self
                .b
                .get(self.at)
                .ok_or("a varint runs past the message")?;
            self.at += 1;
            if shift == 63 && byte > 1 {
                return Err("a varint longer than 64 bits".into());
            }
            v |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("a varint longer than 64 bits".into())
    }
    fn bytes(&mut self, n: u64) -> Result<&'a [u8], String> {
        let end = usize::try_from(n)
            .ok()
            .and_then(|n| self.at.checked_add(n))
            .filter(|&e| e <= self.b.len())
            .ok_or("a field runs past the message")?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn skip(&mut self, wire: u64) -> Result<(), String> {
        match wire {
            0 => self.varint().map(drop),
            1 => self.bytes(8).map(drop),
            2 => {
                let n = self.varint()?;
                self.bytes(n).map(drop)
            }
            5 => self.bytes(4).map(drop),
            w => Err(format!("wire type {w} (groups are not used by {MESSAGE})")),
        }
    }
}

fn u32_of(v: u64) -> Result<u32, String> {
    u32::try_from(v).map_err(|_| format!("a uint32 field holds {v}"))
}

/// Appends one value of `into`'s type read from `w` (a packed run or a single value).
fn scalar(w: &mut Wire, into: &mut Values) -> Result<(), String> {
    match into {
        Values::UInt32(v) => v.push(u32_of(w.varint()?)?),
        Values::UInt64(v) => v.push(w.varint()?),
        Values::Float32(v) => v.push(f32::from_le_bytes(w.bytes(4)?.try_into().unwrap())),
        Values::Float64(v) => v.push(f64::from_le_bytes(w.bytes(8)?.try_into().unwrap())),
    }
    Ok(())
}

fn wire_of(v: &Values) -> u64 {
    match v {
        Values::UInt32(_) | Values::UInt64(_) => 0,
        Values::Float64(_) => 1,
        Values::Float32(_) => 5,
    }
}

/// Decodes a message; `present[k]`: whether the file declares the column at position `k`.
pub fn decode<C: Borrow<Column>>(
    declared: &[C],
    present: &[bool],
    data: &[u8],
) -> Result<Decoded, String> {
    let declared: Vec<&Column> = declared.iter().map(Borrow::borrow).collect();
    let mut d = Decoded {
        frame: 0,
        time_s: 0.0,
        columns: declared
            .iter()
            .zip(present)
            .enumerate()
            .map(|(k, (c, &p))| (k >= 2 && p).then(|| Values::empty(c.ty)).flatten())
            .collect(),
    };
    let mut w = Wire { b: data, at: 0 };
    while !w.done() {
        let key = w.varint()?;
        let (tag, wire) = (key >> 3, key & 7);
        let k = tag.checked_sub(1).and_then(|k| usize::try_from(k).ok());
        let bad_wire = |name: &str| format!("field `{name}` has wire type {wire}");
        match k {
            Some(0) if wire == 0 => d.frame = u32_of(w.varint()?)?,
            Some(0) => return Err(bad_wire("frame")),
            Some(1) if wire == 1 => d.time_s = f64::from_le_bytes(w.bytes(8)?.try_into().unwrap()),
            Some(1) => return Err(bad_wire("time_s")),
            Some(k) if d.columns.get(k).is_some_and(Option::is_some) => {
                let v = d.columns[k].as_mut().expect("checked");
                if wire == 2 {
                    let n = w.varint()?;
                    let mut run = Wire {
                        b: w.bytes(n)?,
                        at: 0,
                    };
                    while !run.done() {
                        scalar(&mut run, v)?;
                    }
                } else if wire == wire_of(v) {
                    scalar(&mut w, v)?;
                } else {
                    return Err(bad_wire(declared[k].name));
                }
            }
            _ if tag == 0 => return Err("field number 0".into()),
            _ => w.skip(wire)?,
        }
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bubbles::COLUMNS;

    /// What the MCAP encoding wrote before this codec: prost's derived message.
    #[derive(Clone, PartialEq, Message)]
    struct Prost {
        #[prost(uint32, tag = "1")]
        frame: u32,
        #[prost(double, tag = "2")]
        time_s: f64,
        #[prost(uint64, repeated, tag = "3")]
        id: Vec<u64>,
        #[prost(double, repeated, tag = "4")]
        x: Vec<f64>,
        #[prost(uint32, repeated, tag = "11")]
        neighbours: Vec<u32>,
        #[prost(float, repeated, packed = "false", tag = "13")]
        extra: Vec<f32>,
    }

    fn values(m: &Prost) -> Vec<Option<Values>> {
        let mut c = vec![None; 13];
        c[2] = Some(Values::UInt64(m.id.clone()));
        c[3] = Some(Values::Float64(m.x.clone()));
        c[10] = Some(Values::UInt32(m.neighbours.clone()));
        c
    }

    #[test]
    fn encodes_as_prost_and_decodes_what_prost_writes_skipping_unknown_fields() {
        let m = Prost {
            frame: 7,
            time_s: 0.28,
            id: vec![1, 300, u64::MAX],
            x: vec![0.5, -1e300, f64::MIN_POSITIVE],
            neighbours: vec![0, 127, 128, u32::MAX],
            extra: vec![],
        };
        let v = values(&m);
        let refs: Vec<Option<&Values>> = v.iter().map(Option::as_ref).collect();
        assert_eq!(encode(7, 0.28, &refs), m.encode_to_vec());
        let empty = Prost {
            frame: 0,
            time_s: 0.0,
            id: vec![],
            x: vec![],
            neighbours: vec![],
            extra: vec![],
        };
        assert_eq!(
            encode(0, 0.0, &[None, None, Some(&Values::UInt64(vec![]))]),
            empty.encode_to_vec()
        );
        // A field the file does not declare (13, unpacked floats) is skipped.
        let mut with_extra = m.clone();
        with_extra.extra = vec![1.0, 2.0];
        let present: Vec<bool> = (0..COLUMNS.len())
            .map(|k| [2, 3, 10].contains(&k))
            .collect();
        let d = decode(COLUMNS, &present, &with_extra.encode_to_vec()).unwrap();
        assert_eq!((d.frame, d.time_s), (7, 0.28));
        assert_eq!(d.columns[..11], v[..11]);
        // Values one at a time, and a packed run after them, append.
        let mut b = vec![];
        for id in [5u64, 6] {
            varint(&mut b, 3 << 3);
            varint(&mut b, id);
        }
        b.extend(encode(
            0,
            0.0,
            &[None, None, Some(&Values::UInt64(vec![7]))],
        ));
        let d = decode(COLUMNS, &present, &b).unwrap();
        assert_eq!(d.columns[2], Some(Values::UInt64(vec![5, 6, 7])));
    }

    #[test]
    fn malformed_messages_are_errors() {
        let present = vec![true; COLUMNS.len()];
        // One packed run: every cut inside it is an error.
        let ok = encode(0, 0.0, &[None, None, Some(&Values::UInt64(vec![1, 300]))]);
        assert!(decode(COLUMNS, &present, &ok).is_ok());
        for cut in 1..ok.len() {
            assert!(
                decode(COLUMNS, &present, &ok[..cut]).is_err(),
                "cut at {cut}"
            );
        }
        for bad in [
            vec![0x08, 0x80, 0x80, 0x80, 0x80, 0x10], // frame > u32::MAX
            vec![0x09, 0, 0, 0, 0, 0, 0, 0, 0],       // frame with wire type 1
            vec![0x1b],                               // a group
            vec![0x00],                               // field number 0
            vec![0x1a, 0xff, 0xff, 0xff, 0xff, 0x0f], // a run longer than the message
            vec![0xff; 11],                           // a varint of 77 bits
        ] {
            assert!(decode(COLUMNS, &present, &bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn the_descriptor_names_every_column_and_reads_back() {
        // The required columns only; with the optional ones, in a file of their version.
        let d = descriptor(COLUMNS, &[]);
        let required: Vec<bool> = COLUMNS.iter().map(|c| !c.is_optional()).collect();
        assert_eq!(declared_in(COLUMNS, 1, &d).unwrap(), required);
        let all: Vec<_> = COLUMNS.iter().collect();
        let d = descriptor(COLUMNS, &all);
        assert_eq!(
            declared_in(COLUMNS, 2, &d).unwrap(),
            vec![true; COLUMNS.len()]
        );
        // In a 1.0 file, fields of those names are not these columns.
        assert_eq!(declared_in(COLUMNS, 0, &d).unwrap(), required);
        let fewer = descriptor(&COLUMNS[..5], &[]);
        let e = declared_in(COLUMNS, 0, &fewer).unwrap_err();
        assert!(e.contains("no field `z`"), "{e}");
        assert!(declared_in(COLUMNS, 0, b"\xff").is_err());
    }
}
