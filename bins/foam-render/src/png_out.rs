//! The display image: sRGB PNG, 8 or 16 bits per channel, RGB, with provenance as text
//! chunks; its values are the view transform's ([`crate::view_transform`]). Encoded in
//! memory; the caller writes it atomically.

use crate::view_transform::{srgb_encode, DisplayTransform};

/// Bits per channel of the PNG.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PngDepth {
    #[value(name = "8")]
    Eight,
    #[value(name = "16")]
    Sixteen,
}

impl PngDepth {
    pub fn bits(self) -> u32 {
        match self {
            PngDepth::Eight => 8,
            PngDepth::Sixteen => 16,
        }
    }
}

/// A display value in `[0, 1]` as an 8-bit code (rounded to nearest).
pub fn code8(display: f64) -> u8 {
    (display * 255.0).round() as u8
}

/// A display value in `[0, 1]` as a 16-bit code (rounded to nearest).
pub fn code16(display: f64) -> u16 {
    (display * 65535.0).round() as u16
}

/// A linear value as an 8-bit sRGB code (clamped, rounded to nearest): the standard view.
pub fn srgb8(linear: f32) -> u8 {
    code8(srgb_encode(f64::from(linear)))
}

/// A linear value as a 16-bit sRGB code (clamped, rounded to nearest): the standard view.
pub fn srgb16(linear: f32) -> u16 {
    code16(srgb_encode(f64::from(linear)))
}

/// `rgb` (linear, `width × height` pixels row-major: a frame's beauty, raw or denoised) as
/// PNG bytes: RGB through `view` (opaque: pixels that met nothing show the view's
/// environment colour; coverage is the EXR's `A`), an `sRGB` chunk (perceptual intent),
/// and one text chunk per `(keyword, value)` (tEXt when the value is ASCII, else iTXt).
/// No time chunk, so the same image and text give the same bytes.
pub fn encode_png(
    width: u32,
    height: u32,
    rgb: &[[f32; 3]],
    view: &DisplayTransform,
    depth: PngDepth,
    text: &[(String, String)],
) -> Result<Vec<u8>, png::EncodingError> {
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    enc.set_compression(png::Compression::Balanced);
    let display = rgb.iter().flat_map(|&p| view.apply(p));
    let data: Vec<u8> = match depth {
        PngDepth::Eight => {
            enc.set_depth(png::BitDepth::Eight);
            display.map(code8).collect()
        }
        PngDepth::Sixteen => {
            enc.set_depth(png::BitDepth::Sixteen);
            display.flat_map(|v| code16(v).to_be_bytes()).collect()
        }
    };
    for (key, value) in text {
        if value.is_ascii() {
            enc.add_text_chunk(key.clone(), value.clone())?;
        } else {
            enc.add_itxt_chunk(key.clone(), value.clone())?;
        }
    }
    let mut w = enc.write_header()?;
    w.write_image_data(&data)?;
    w.finish()?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_optics::RenderOutput;

    #[test]
    fn the_srgb_curve_has_its_known_values() {
        assert_eq!(srgb8(0.0), 0);
        assert_eq!(srgb8(1.0), 255);
        assert_eq!(srgb8(0.5), 188); // 0.7354 * 255 = 187.5
        assert_eq!(srgb8(0.18), 118); // mid grey: 0.4614 * 255
        assert_eq!(srgb8(-1.0), 0);
        assert_eq!(srgb8(7.0), 255);
        assert_eq!(srgb8(f32::NAN), 0);
        assert_eq!(srgb8(f32::INFINITY), 255);
        assert_eq!(srgb16(1.0), 65535);
        assert_eq!(srgb16(0.5), 48192); // 0.735357 * 65535
                                        // The two pieces meet at the break point.
        let (a, b) = (srgb_encode(0.003_130_7), srgb_encode(0.003_130_9));
        assert!((a - b).abs() < 1e-5, "{a} {b}");
        // Monotone over every 8-bit step.
        let mut last = 0;
        for k in 0..=1000 {
            let v = srgb8(k as f32 / 1000.0);
            assert!(v >= last);
            last = v;
        }
    }

    fn image(w: u32, h: u32) -> RenderOutput {
        let n = (w * h) as usize;
        RenderOutput {
            width: w,
            height: h,
            rgb: (0..n).map(|i| [i as f32 / n as f32, 0.5, 1.0]).collect(),
            alpha: vec![1.0; n],
            depth: vec![1.0; n],
            normal: vec![[0.0, 0.0, 1.0]; n],
            events: vec![0.0; n],
            samples: vec![1; n],
            variance: vec![[0.0; 3]; n],
            albedo: vec![[0.0; 3]; n],
            albedo_normal: vec![[0.0; 3]; n],
            stats: Default::default(),
        }
    }

    #[test]
    fn text_chunks_and_pixels_read_back() {
        let img = image(5, 3);
        let text = vec![
            ("foam:frame".to_string(), "7".to_string()),
            ("foam:note".to_string(), "bulles µ".to_string()),
        ];
        for depth in [PngDepth::Eight, PngDepth::Sixteen] {
            let standard = DisplayTransform::new(&Default::default());
            let bytes =
                encode_png(img.width, img.height, &img.rgb, &standard, depth, &text).unwrap();
            assert_eq!(
                bytes,
                encode_png(img.width, img.height, &img.rgb, &standard, depth, &text).unwrap()
            );
            let mut r = png::Decoder::new(std::io::Cursor::new(&bytes))
                .read_info()
                .unwrap();
            let info = r.info();
            assert_eq!((info.width, info.height), (5, 3));
            assert_eq!(info.bit_depth as u32, depth.bits());
            assert!(info.srgb.is_some());
            assert_eq!(info.uncompressed_latin1_text[0].keyword, "foam:frame");
            assert_eq!(info.uncompressed_latin1_text[0].text, "7");
            assert_eq!(info.utf8_text[0].keyword, "foam:note");
            assert_eq!(info.utf8_text[0].get_text().unwrap(), "bulles µ");
            let mut buf = vec![0; r.output_buffer_size().unwrap()];
            r.next_frame(&mut buf).unwrap();
            match depth {
                PngDepth::Eight => assert_eq!(&buf[3..6], &[srgb8(1.0 / 15.0), 188, 255]),
                PngDepth::Sixteen => {
                    assert_eq!(u16::from_be_bytes([buf[2], buf[3]]), srgb16(0.5))
                }
            }
        }
    }
}
