//! Hostile image and video input: a decompression bomb is refused from its header with bounded
//! memory; truncated or corrupt PNG, JPEG and MP4 files are failures, never partly gray frames.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use birdseye::frame::{decode_bytes, Gray8, Rgba8, MAX_SIDE};
use birdseye::source::FrameSource;
use birdseye::Error;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("birdseye-reliab-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// Deflate bits, least significant first; Huffman codes are written most significant first.
struct Bits {
    out: Vec<u8>,
    acc: u64,
    n: u32,
}

impl Bits {
    fn put(&mut self, value: u64, count: u32) {
        self.acc |= value << self.n;
        self.n += count;
        while self.n >= 8 {
            self.out.push(self.acc as u8);
            self.acc >>= 8;
            self.n -= 8;
        }
    }
    fn code(&mut self, code: u64, len: u32) {
        let reversed = (0..len).fold(0, |r, i| r | (((code >> i) & 1) << (len - 1 - i)));
        self.put(reversed, len);
    }
}

/// A `side` x `side` 8-bit gray PNG of zeros, written without ever holding the pixels: one
/// fixed-Huffman deflate block of a literal 0 and then (length 258, distance 1) copies.
fn zero_png(side: u32) -> Vec<u8> {
    let raw = side as u64 * (side as u64 + 1); // a filter byte per row
    let mut bits = Bits {
        out: Vec::new(),
        acc: 0,
        n: 0,
    };
    bits.put(0x78, 8); // zlib header: deflate, 32K window
    bits.put(0x01, 8);
    bits.put(1, 1); // BFINAL
    bits.put(1, 2); // fixed Huffman
    bits.code(0x30, 8); // literal 0
    let mut left = raw - 1;
    while left > 0 {
        let len = left.min(258);
        if len < 3 {
            for _ in 0..len {
                bits.code(0x30, 8);
            }
        } else if len == 258 {
            bits.code(0b1100_0101, 8); // symbol 285
            bits.code(0, 5); // distance 1
        } else {
            // Lengths 3..=10 are symbols 257..=264 (7-bit codes 1..=8); longer tails are
            // written as literals, which only happens once at the end.
            if len <= 10 {
                bits.code(len - 2, 7);
                bits.code(0, 5);
            } else {
                for _ in 0..len {
                    bits.code(0x30, 8);
                }
            }
        }
        left -= len;
    }
    bits.code(0, 7); // end of block
    if bits.n > 0 {
        let pad = 8 - bits.n;
        bits.put(0, pad);
    }
    // Adler-32 of all zeros: a = 1, b = count mod 65521.
    let adler = ((raw % 65521) << 16) as u32 | 1;
    bits.out.extend_from_slice(&adler.to_be_bytes());

    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&side.to_be_bytes());
    ihdr.extend_from_slice(&side.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]); // 8-bit gray, deflate, adaptive, no interlace
    chunk(&mut png, b"IHDR", &ihdr);
    chunk(&mut png, b"IDAT", &bits.out);
    chunk(&mut png, b"IEND", &[]);
    png
}

/// The bomb in a folder of the calling test's own (tests run in parallel in one process).
fn bomb(test: &str) -> PathBuf {
    let path = scratch(&format!("bomb-{test}")).join("bomb.png");
    if !path.exists() {
        std::fs::write(&path, zero_png(23000)).unwrap();
    }
    path
}

#[test]
fn the_zero_png_generator_writes_valid_pngs() {
    // The same generator at a decodable size gives an all-zero image of that size, so the
    // bomb below is a real PNG and its refusal comes from the size check.
    let small = zero_png(300);
    let img = decode_bytes(&small, Path::new("small.png")).unwrap();
    assert_eq!((img.width(), img.height()), (300, 300));
    assert!(img.to_luma8().into_raw().iter().all(|&v| v == 0));
}

#[test]
fn decompression_bomb_is_refused_from_its_header() {
    let path = bomb("header");
    let size = std::fs::metadata(&path).unwrap().len();
    assert!(size < 4 << 20, "bomb is {size} bytes");
    for result in [
        Rgba8::load(&path).map(|_| ()),
        Gray8::load(&path).map(|_| ()),
    ] {
        match result {
            Err(Error::ImageTooLarge {
                width,
                height,
                max_side,
                ..
            }) => assert_eq!((width, height, max_side), (23000, 23000, MAX_SIDE)),
            other => panic!("expected ImageTooLarge, got {other:?}"),
        }
    }
    let e = Rgba8::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("bomb.png") && e.contains("23000x23000") && e.contains("16384"),
        "{e}"
    );
    // A batch records it as a failed frame and goes on.
    let mut source = FrameSource::open(std::slice::from_ref(&path)).unwrap();
    let first = source.next().expect("one item");
    assert!(
        matches!(first, Err(ref f) if matches!(f.error, Error::ImageTooLarge { .. })),
        "{:?}",
        first.err()
    );
    assert!(source.next().is_none());
}

/// Max RSS in kB of a command, from GNU time's `-v` report.
fn max_rss_kb(cmd: &mut Command) -> (u64, String) {
    let out = cmd.output().expect("run /usr/bin/time (GNU time)");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    let rss = err
        .lines()
        .find_map(|l| l.trim().strip_prefix("Maximum resident set size (kbytes):"))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no max RSS in GNU time's report: {err}"));
    (rss, err)
}

#[test]
fn decompression_bomb_costs_the_gray_command_under_100_mb() {
    let path = bomb("rss");
    let out = scratch("bomb-out").join("gray.png");
    let (rss_kb, err) = max_rss_kb(
        Command::new("/usr/bin/time")
            .arg("-v")
            .arg(env!("CARGO_BIN_EXE_birdseye"))
            .args(["gray", "--backend", "cpu", "--input"])
            .arg(&path)
            .arg("--output")
            .arg(&out),
    );
    assert!(err.contains("23000x23000"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "no output for a refused input");
    println!("gray on the 23000x23000 bomb: max RSS {} MB", rss_kb / 1024);
    assert!(rss_kb < 100 * 1024, "max RSS {rss_kb} kB");
}

fn jpeg_of(path: &Path) -> Vec<u8> {
    // A real road frame as JPEG (encoded here with the image crate's encoder).
    let img = image::open(path).unwrap().to_rgb8();
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 90)
        .encode_image(&img)
        .unwrap();
    bytes
}

#[test]
fn jpeg_cut_in_half_is_an_error_not_a_gray_frame() {
    let frame = common::opencv_ref("straight_lines1_decoded_bgr.png");
    let whole = jpeg_of(&frame);
    let dir = scratch("jpeg");
    let good = dir.join("whole.jpg");
    std::fs::write(&good, &whole).unwrap();
    let img = Rgba8::load(&good).unwrap();
    assert_eq!((img.width, img.height), (1280, 720));

    let half = dir.join("half.jpg");
    std::fs::write(&half, &whole[..whole.len() / 2]).unwrap();
    let e = Rgba8::load(&half).unwrap_err();
    assert!(matches!(e, Error::ImageDecode { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("half.jpg") && msg.contains("truncated"),
        "{msg}"
    );
    assert!(Gray8::load(&half).is_err());
    // Cut just before the end-of-image marker: still incomplete.
    let almost = dir.join("almost.jpg");
    std::fs::write(&almost, &whole[..whole.len() - 2]).unwrap();
    assert!(Rgba8::load(&almost).is_err());
}

fn png_of(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap()
}

/// Byte offset of the first chunk of `kind`.
fn find_chunk(png: &[u8], kind: &[u8; 4]) -> usize {
    png.windows(4).position(|w| w == kind).unwrap() - 4
}

#[test]
fn png_with_a_broken_crc_or_cut_short_is_an_error() {
    let frame = common::opencv_ref("straight_lines1_gray.png");
    let whole = png_of(&frame);
    let dir = scratch("png");
    // Flip one bit inside the first IDAT chunk's data: the chunk's CRC no longer matches.
    let mut flipped = whole.clone();
    let idat = find_chunk(&whole, b"IDAT");
    flipped[idat + 8 + 100] ^= 0x10;
    let bad = dir.join("crc.png");
    std::fs::write(&bad, &flipped).unwrap();
    let msg = Rgba8::load(&bad).unwrap_err().to_string();
    assert!(msg.contains("crc.png") && msg.contains("CRC"), "{msg}");

    // Only the stored CRC of IEND damaged: the pixels are intact, the file is still corrupt.
    let mut tail = whole.clone();
    let n = tail.len();
    tail[n - 1] ^= 0xFF;
    let bad = dir.join("iend.png");
    std::fs::write(&bad, &tail).unwrap();
    assert!(Gray8::load(&bad).is_err());

    for (name, cut) in [("half", whole.len() / 2), ("no_iend", whole.len() - 12)] {
        let p = dir.join(format!("{name}.png"));
        std::fs::write(&p, &whole[..cut]).unwrap();
        let msg = Gray8::load(&p).unwrap_err().to_string();
        assert!(msg.contains(&format!("{name}.png")), "{msg}");
        assert!(msg.contains("truncated"), "{msg}");
    }
    // The untouched file still loads, equal to the reference gray image.
    let ok = Gray8::load(&frame).unwrap();
    assert_eq!((ok.width, ok.height), (1280, 720));
}

fn encode_clip(path: &Path, frames: u32, faststart: bool) {
    let mut cmd = Command::new("ffmpeg");
    cmd.args(["-v", "error", "-y", "-loop", "1", "-i"])
        .arg(common::opencv_ref("straight_lines1_decoded_bgr.png"))
        .args([
            "-frames:v",
            &frames.to_string(),
            "-vf",
            "scale=320:180",
            "-c:v",
            "mpeg4",
            "-q:v",
            "2",
            "-pix_fmt",
            "yuv420p",
        ]);
    if faststart {
        cmd.args(["-movflags", "+faststart"]);
    }
    let ok = cmd
        .arg(path)
        .status()
        .expect("ffmpeg is needed for the video tests (apt-get install ffmpeg)");
    assert!(ok.success());
}

/// (frames decoded, failures) of a source over `path`.
fn read_all(path: &Path) -> (usize, Vec<String>) {
    let mut ok = 0;
    let mut failed = Vec::new();
    for item in FrameSource::open(&[path.to_path_buf()]).unwrap() {
        match item {
            Ok(_) => ok += 1,
            Err(f) => failed.push(format!("{}: {}", f.name, f.error)),
        }
    }
    (ok, failed)
}

#[test]
fn mp4_cut_in_half_is_recorded_as_a_failure() {
    let dir = scratch("mp4");
    for faststart in [true, false] {
        let whole = dir.join(format!("whole_{faststart}.mp4"));
        encode_clip(&whole, 24, faststart);
        let (ok, failed) = read_all(&whole);
        assert_eq!((ok, failed.len()), (24, 0), "{failed:?}");

        let bytes = std::fs::read(&whole).unwrap();
        let half = dir.join(format!("half_{faststart}.mp4"));
        std::fs::write(&half, &bytes[..bytes.len() / 2]).unwrap();
        let (ok, failed) = read_all(&half);
        assert!(
            ok < 24,
            "faststart {faststart}: {ok} frames from half a file"
        );
        assert_eq!(failed.len(), 1, "faststart {faststart}: {failed:?}");
        assert!(failed[0].contains("half_"), "{failed:?}");
        println!("faststart {faststart}: {ok} frames, then: {}", failed[0]);
    }
}

/// Images built by hand around their validating constructors (public fields, the wrong number
/// of bytes, or a zero side) are errors at every library entry point, on both backends, never
/// a panic inside a stage.
#[test]
fn hand_built_images_with_the_wrong_size_are_errors_on_both_backends() {
    use birdseye::pipeline::{Backend, FrameConfig, FramePipeline, LinesConfig};
    use birdseye::stages::canny::CannyConfig;
    use birdseye::stages::hough::HoughConfig;
    use birdseye::stages::warp::{Border, WarpConfig};
    let short_gray = Gray8 {
        width: 64,
        height: 48,
        data: vec![0; 64 * 47],
    };
    let empty_gray = Gray8 {
        width: 0,
        height: 48,
        data: Vec::new(),
    };
    let short_rgba = Rgba8 {
        width: 64,
        height: 48,
        data: vec![0; 4 * 64 * 48 - 1],
    };
    let spec = WarpConfig {
        homography: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        out_width: 64,
        out_height: 48,
        border: Border::Replicate,
        lens: None,
    };
    let lines = LinesConfig {
        edges_input: false,
        blur_ksize: 5,
        canny: CannyConfig::default(),
        hough: HoughConfig::default(),
        segments: None,
        roi: None,
    };
    for backend in [Backend::Cpu, Backend::Gpu(common::gpu())] {
        let name = backend.describe();
        for gray in [&short_gray, &empty_gray] {
            assert!(backend.blur(gray, 5, 0.0).is_err(), "{name}: blur");
            assert!(backend.warp_gray(gray, &spec).is_err(), "{name}: warp");
            assert!(
                backend.edges(gray, 5, &CannyConfig::default()).is_err(),
                "{name}: edges"
            );
            assert!(backend.lines(gray, &lines).is_err(), "{name}: lines");
        }
        assert!(backend.gray(&short_rgba).is_err(), "{name}: gray");
        assert!(
            backend.warp_rgba(&short_rgba, &spec).is_err(),
            "{name}: warp rgba"
        );
        let config = FrameConfig {
            src_width: 64,
            src_height: 48,
            warp: spec.clone(),
            blur_ksize: 5,
            blur_sigma: 0.0,
            read_back_bev: false,
            edges: None,
            lanes: None,
            read_back_bev_rgba: false,
        };
        let mut pipeline = FramePipeline::new(&backend, config, 1).unwrap();
        let err = pipeline.submit(0, &short_rgba, None).unwrap_err();
        assert!(err.to_string().contains("image data"), "{name}: {err}");
    }
}
