//! What foam-render's tests read back from its files: a PNG's pixels and text chunks, an
//! EXR's channels and string attributes, each in file order.
#![allow(dead_code)] // each test crate uses a part

use exr::prelude::{ReadChannels, ReadLayers};
use std::path::Path;

/// A PNG as the tests see it.
pub struct Png {
    pub width: u32,
    pub height: u32,
    pub bits: u8,
    /// 8-bit: one byte per sample; 16-bit: big-endian pairs.
    pub data: Vec<u8>,
    /// tEXt then iTXt chunks, `(keyword, text)`, in file order.
    pub text: Vec<(String, String)>,
}

impl Png {
    /// The text of chunk `key`.
    pub fn get(&self, key: &str) -> Option<&str> {
        find(&self.text, key)
    }
}

/// An RGB PNG (any other colour type fails the test).
pub fn read_png(path: impl AsRef<Path>) -> Png {
    let path = path.as_ref();
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut r = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut data = vec![0; r.output_buffer_size().unwrap()];
    let frame = r.next_frame(&mut data).unwrap();
    assert_eq!(frame.color_type, png::ColorType::Rgb);
    let info = r.info();
    let mut text: Vec<(String, String)> = info
        .uncompressed_latin1_text
        .iter()
        .map(|t| (t.keyword.clone(), t.text.clone()))
        .collect();
    for t in &info.utf8_text {
        text.push((t.keyword.clone(), t.get_text().unwrap()));
    }
    Png {
        width: info.width,
        height: info.height,
        bits: info.bit_depth as u8,
        data,
        text,
    }
}

/// An EXR's first layer as the tests see it.
pub struct Exr {
    pub width: usize,
    pub height: usize,
    /// Each channel's samples as f32, by name, in file (sorted) order.
    pub channels: Vec<(String, Vec<f32>)>,
    /// The layer's and the header's string attributes, `(name, text)`.
    pub text: Vec<(String, String)>,
}

impl Exr {
    /// Channel `name`'s samples.
    pub fn channel(&self, name: &str) -> &[f32] {
        &self
            .channels
            .iter()
            .find(|c| c.0 == name)
            .unwrap_or_else(|| panic!("no channel {name}"))
            .1
    }

    /// String attribute `key`.
    pub fn get(&self, key: &str) -> Option<&str> {
        find(&self.text, key)
    }
}

pub fn read_exr(path: impl AsRef<Path>) -> Exr {
    let path = path.as_ref();
    let exr = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let layer = &exr.layer_data;
    let channels = layer
        .channel_data
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
        .collect();
    let text = layer
        .attributes
        .other
        .iter()
        .chain(exr.attributes.other.iter())
        .filter_map(|(k, v)| match v {
            exr::meta::attribute::AttributeValue::Text(t) => Some((k.to_string(), t.to_string())),
            _ => None,
        })
        .collect();
    Exr {
        width: layer.size.0,
        height: layer.size.1,
        channels,
        text,
    }
}

fn find<'a>(pairs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    pairs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}
