//! Bounded random-input fuzzing of the CDR decoder on stable Rust (the cargo-fuzz target is in
//! fuzz/): mutations of valid Image, CameraInfo, JointState and TFMessage messages (bit flips,
//! byte overwrites with extreme values, truncations, insertions) and plain random bytes, decoded
//! and converted as the log reader does. Any input must give Ok or Err: a panic fails the test.
//! Runs a fixed number of inputs from a fixed seed (deterministic, about a second).

mod common;

use common::Xorshift64;
use surfmap::frame::CameraIntrinsics;
use surfmap::log::camera_info::CameraInfoMsg;
use surfmap::log::cdr::{decode, encode, encode_big_endian};
use surfmap::log::header::Time;
use surfmap::log::image::{EncodedImage, ImageMsg};
use surfmap::log::joint_state::JointStateMsg;
use surfmap::log::tf::{TfMessage, TransformStampedMsg};
use surfmap::robot::JointPositions;

fn exercise(data: &[u8]) -> usize {
    let mut ok = 0;
    if let Ok(img) = decode::<ImageMsg>(data) {
        ok += 1;
        let _ = img.to_rgb();
        let _ = img.to_depth();
        let _ = img.to_labels();
    }
    if let Ok(ci) = decode::<CameraInfoMsg>(data) {
        ok += 1;
        let _ = ci.intrinsics();
    }
    if let Ok(js) = decode::<JointStateMsg>(data) {
        ok += 1;
        let _ = js.positions();
    }
    if let Ok(tf) = decode::<TfMessage>(data) {
        ok += 1;
        for t in &tf.transforms {
            let _ = t.isometry();
        }
    }
    ok
}

fn seeds() -> Vec<Vec<u8>> {
    let mut rgb = surfmap::frame::RgbImage::new(4, 3);
    rgb.data
        .iter_mut()
        .enumerate()
        .for_each(|(i, b)| *b = i as u8);
    let img = EncodedImage::rgb8(&rgb);
    let msg = img.message(Time { sec: 5, nanosec: 6 }, "camera");
    let cam = CameraIntrinsics::centred(4, 3, 3.0);
    let ci = CameraInfoMsg::from_intrinsics(&cam, Time::default(), "camera");
    let js = JointStateMsg::from_positions(
        &JointPositions::parse("a=1,b=2,c=3").unwrap(),
        Time::default(),
    );
    let tf = TfMessage {
        transforms: vec![TransformStampedMsg::new(
            "world",
            "base",
            &nalgebra::Isometry3::identity(),
            Time::default(),
        )],
    };
    vec![
        encode(&msg).unwrap(),
        encode_big_endian(&msg).unwrap(),
        encode(&ci).unwrap(),
        encode_big_endian(&ci).unwrap(),
        encode(&js).unwrap(),
        encode(&tf).unwrap(),
    ]
}

#[test]
fn cdr_decoder_survives_mutated_and_random_input() {
    let seeds = seeds();
    for s in &seeds {
        assert!(exercise(s) >= 1, "valid seeds decode");
    }
    let mut rng = Xorshift64(0x5eed);
    let extremes = [0u8, 0xff, 0x7f, 0x80, 0x01];
    let n = 1_000_000;
    let mut decoded = 0;
    for i in 0..n {
        let mut d = if i % 10 == 9 {
            (0..rng.below(64)).map(|_| rng.next_u64() as u8).collect()
        } else {
            seeds[rng.below(seeds.len())].clone()
        };
        for _ in 0..=rng.below(4) {
            match rng.below(5) {
                0 if !d.is_empty() => {
                    let j = rng.below(d.len());
                    d[j] ^= 1 << rng.below(8);
                }
                1 if !d.is_empty() => {
                    let j = rng.below(d.len());
                    d[j] = extremes[rng.below(extremes.len())];
                }
                2 => {
                    let l = rng.below(d.len() + 1);
                    d.truncate(l);
                }
                3 => {
                    let j = rng.below(d.len() + 1);
                    d.insert(j, rng.next_u64() as u8);
                }
                _ if d.len() >= 4 => {
                    // A length or size field set to a huge value.
                    let j = rng.below(d.len() - 3) & !3;
                    d[j..j + 4].copy_from_slice(&u32::MAX.to_le_bytes());
                }
                _ => {}
            }
        }
        decoded += exercise(&d);
    }
    println!("cdr fuzz: {n} inputs, {decoded} decoded without error, no panic");
}
