//! Bounded random-input fuzzing of the compressed image decoders on stable Rust: mutations (bit
//! flips, extreme bytes, truncations, insertions, huge size fields) of valid CDR
//! `sensor_msgs/msg/CompressedImage` messages — PNG and JPEG colour, compressedDepth PNG and
//! RVL of 16UC1 and 32FC1 depth, the plain transport's 16-bit depth PNG — peeked and decoded as colour and as depth exactly as the log
//! reader's two passes do. Any input must give Ok or Err: a panic fails the test. A fixed number
//! of inputs from a fixed seed (deterministic, a few seconds).

mod common;

use common::{images, Xorshift64};
use surfmap::log::compressed::{encode_jpeg, encode_png, CompressedImageMsg};
use surfmap::log::compressed_depth::{CompressedDepth, DepthCodec, DepthValues};
use surfmap::log::header::Time;
use surfmap::log::transport::{decode_depth, decode_rgb, peek, ImageRole, ImageTransport};

fn exercise(data: &[u8]) -> usize {
    let t = ImageTransport::Compressed;
    let mut ok = 0;
    if peek(ImageRole::Color, t, data).is_ok() {
        ok += 1;
        ok += usize::from(decode_rgb(t, data).is_ok());
    }
    if peek(ImageRole::Depth, t, data).is_ok() {
        ok += 1;
        ok += usize::from(decode_depth(t, data).is_ok());
    }
    ok
}

fn seeds() -> Vec<Vec<u8>> {
    let (rgb, depth, _) = images(3, 12, 8);
    let msg = |format: &str, data: &[u8]| {
        surfmap::log::cdr::encode(&CompressedImageMsg::new(
            Time { sec: 1, nanosec: 2 },
            "camera",
            format,
            data,
        ))
        .unwrap()
    };
    let mut out = vec![
        msg("rgb8; png compressed bgr8", &encode_png(&rgb).unwrap()),
        msg(
            "rgb8; jpeg compressed bgr8",
            &encode_jpeg(&rgb, 90).unwrap(),
        ),
        msg("jpeg", &encode_jpeg(&rgb, 40).unwrap()),
    ];
    let bare = CompressedDepth::parse("16UC1; png compressed ").unwrap();
    out.push(msg(bare.format_string(), &bare.encode(&depth).unwrap()));
    for values in [DepthValues::Millimetres16, DepthValues::InverseDepth32] {
        for codec in [DepthCodec::Png, DepthCodec::Rvl] {
            let f = CompressedDepth { values, codec };
            out.push(msg(f.format_string(), &f.encode(&depth).unwrap()));
        }
    }
    out
}

#[test]
fn compressed_decoders_survive_mutated_input() {
    let seeds = seeds();
    for s in &seeds {
        assert_eq!(exercise(s), 2, "valid seeds decode");
    }
    let mut rng = Xorshift64(0xc0ffee);
    let extremes = [0u8, 0xff, 0x7f, 0x80, 0x01];
    let n = 150_000;
    let mut decoded = 0;
    for _ in 0..n {
        let mut d = seeds[rng.below(seeds.len())].clone();
        for _ in 0..=rng.below(4) {
            match rng.below(5) {
                0 => {
                    let j = rng.below(d.len());
                    d[j] ^= 1 << rng.below(8);
                }
                1 => {
                    let j = rng.below(d.len());
                    d[j] = extremes[rng.below(extremes.len())];
                }
                2 => {
                    let l = 40 + rng.below(d.len().saturating_sub(40) + 1);
                    d.truncate(l.min(d.len()));
                }
                3 => {
                    let j = rng.below(d.len() + 1);
                    d.insert(j, rng.next_u64() as u8);
                }
                _ => {
                    // a size or length field set to a huge value
                    let j = rng.below(d.len() - 3);
                    d[j..j + 4].copy_from_slice(&u32::MAX.to_be_bytes());
                }
            }
        }
        decoded += exercise(&d);
    }
    println!("compressed fuzz: {n} inputs, {decoded} peeks and decodes without error, no panic");
    assert!(decoded > 0);
}
