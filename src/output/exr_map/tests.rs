//! Tests of `output::exr_map`.

use super::*;

struct Ramp(Vec<f32>);
impl RowSource for Ramp {
    fn row(&mut self, layer: usize, y: usize) -> std::io::Result<&[f32]> {
        for (x, v) in self.0.iter_mut().enumerate() {
            *v = (layer * 1000 + y * 10 + x) as f32;
        }
        Ok(&self.0)
    }
}

/// Smooth values with noise in the low bits, like a field map's.
struct Wavy(Vec<f32>);
impl RowSource for Wavy {
    fn row(&mut self, layer: usize, y: usize) -> std::io::Result<&[f32]> {
        for (i, v) in self.0.iter_mut().enumerate() {
            let k = (i * 2654435761usize + y * 40503 + layer * 7) % 1000;
            *v = ((i as f32) * 0.01 + y as f32 * 0.02).sin() * 1e-3 + k as f32 * 1e-12;
        }
        Ok(&self.0)
    }
}

fn write_with(options: ExrOptions, width: usize, height: usize, layers: usize) -> Vec<u8> {
    let layers: Vec<ExrLayer> = (0..layers)
        .map(|k| ExrLayer {
            name: format!("z{k}"),
            attributes: vec![("units".into(), "T".into())],
        })
        .collect();
    let channels = ["B.x".to_string(), "B.y".to_string()];
    let mut buf = std::io::Cursor::new(Vec::new());
    let mut source = Wavy(vec![0.0; width * 2]);
    write_exr_with(
        &mut buf,
        width,
        height,
        &channels,
        &layers,
        &mut source,
        options,
    )
    .unwrap();
    buf.into_inner()
}

/// Every compression (`zip` and `zips` at level 0 and three deflate levels) reads back exactly the
/// floats written (all are lossless), and the bytes are the same on 1, 2 and 5
/// compression threads (blocks are written in order).
#[test]
fn every_compression_reads_back_exactly_and_threads_do_not_change_the_bytes() {
    let (w, h) = (37, 70);
    let mut cases: Vec<(ExrCompression, u8)> = ExrCompression::ALL
        .iter()
        .map(|&(c, _, _)| (c, DEFAULT_ZIP_LEVEL))
        .collect();
    for level in [1, 4, 9] {
        cases.extend([(ExrCompression::Zip, level), (ExrCompression::Zips, level)]);
    }
    let mut zip_sizes = Vec::new();
    for (compression, zip_level) in cases {
        let options = |threads| ExrOptions {
            compression,
            zip_level,
            threads,
        };
        let one = write_with(options(1), w, h, 2);
        for threads in [2, 5] {
            assert_eq!(
                one,
                write_with(options(threads), w, h, 2),
                "{} level {zip_level} on {threads} threads",
                compression.name()
            );
        }
        if compression == ExrCompression::Zip {
            zip_sizes.push((zip_level, one.len()));
        }
        assert_reads_back(
            &one,
            &mut Wavy(vec![0.0; w * 2]),
            compression,
            &format!("{} level {zip_level}", compression.name()),
        );
    }
    // The levels differ: a level that was not applied would give one size.
    zip_sizes.sort();
    assert!(
        zip_sizes[1].1 > zip_sizes[3].1,
        "zip sizes by level: {zip_sizes:?}"
    );
}

/// Level 0 sends the channel lines that repeat others as matches: a map of four channels
/// of random bits, two of them copies of the other two (as J.yx is of J.xy), is stored in
/// about half its raw size, where random bits alone do not shrink; it reads back exactly.
#[test]
fn level_0_stores_repeated_channels_as_matches() {
    struct Copies(Vec<f32>);
    impl RowSource for Copies {
        fn row(&mut self, _layer: usize, y: usize) -> std::io::Result<&[f32]> {
            let width = self.0.len() / 4;
            for x in 0..width {
                // splitmix64 of the pixel: finite floats of random bits (exponent <= 127).
                let mut z = ((y * width + x) as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                z ^= z >> 31;
                let a = f32::from_bits(z as u32 & 0xbfff_ffff);
                let b = f32::from_bits((z >> 32) as u32 & 0xbfff_ffff);
                self.0[4 * x..4 * x + 4].copy_from_slice(&[a, b, a, b]);
            }
            Ok(&self.0)
        }
    }
    let (w, h) = (500, 40);
    let channels: Vec<String> = ["a", "b", "c", "d"].map(String::from).to_vec();
    let layers = [ExrLayer {
        name: "field".into(),
        attributes: vec![],
    }];
    let write = |compression| {
        let mut buf = std::io::Cursor::new(Vec::new());
        let options = ExrOptions {
            compression,
            zip_level: 0,
            threads: 2,
        };
        let mut source = Copies(vec![0.0; 4 * w]);
        write_exr_with(&mut buf, w, h, &channels, &layers, &mut source, options).unwrap();
        buf.into_inner()
    };
    let (plain, zip) = (write(ExrCompression::None), write(ExrCompression::Zip));
    assert!(
        (zip.len() as f64) < 0.56 * plain.len() as f64,
        "level 0: {} of {} bytes",
        zip.len(),
        plain.len()
    );
    assert_reads_back(
        &zip,
        &mut Copies(vec![0.0; 4 * w]),
        ExrCompression::Zip,
        "level 0",
    );
}

/// Every layer and channel of an EXR file in memory, as the exr crate reads it.
fn read_image(file: &[u8]) -> exr::error::Result<exr::image::FlatImage> {
    exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(file))
}

/// Reads `file` with the exr crate and checks that every layer is of `compression` and
/// holds, bit for bit, the rows `expect` gives (its channels in the file's order, sorted
/// by name).
fn assert_reads_back(
    file: &[u8],
    expect: &mut dyn RowSource,
    compression: ExrCompression,
    what: &str,
) {
    let image = read_image(file).unwrap();
    for (layer, l) in image.layer_data.iter().enumerate() {
        assert_eq!(l.encoding.compression, compression.to_exr(), "{what}");
        let (w, h) = (l.size.width(), l.size.height());
        let nch = l.channel_data.list.len();
        for y in 0..h {
            let row = expect.row(layer, y).unwrap().to_vec();
            for x in 0..w {
                for (c, ch) in l.channel_data.list.iter().enumerate() {
                    let got = ch.sample_data.value_by_flat_index(y * w + x).to_f32();
                    assert_eq!(
                        got.to_bits(),
                        row[x * nch + c].to_bits(),
                        "{what}: layer {layer} ({x}, {y}) channel {c}"
                    );
                }
            }
        }
    }
}

/// A file that takes `room` bytes and then fails every write, as a full disk does.
struct Full {
    inner: std::io::Cursor<Vec<u8>>,
    room: usize,
}
impl Read for Full {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.inner.read(buf)
    }
}
impl Seek for Full {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}
impl Write for Full {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let end = self.inner.position() as usize + buf.len();
        if end > self.room {
            return Err(std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                "no space left on device",
            ));
        }
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Fails at one line of one layer.
struct FailsAt(Wavy, usize);
impl RowSource for FailsAt {
    fn row(&mut self, layer: usize, y: usize) -> std::io::Result<&[f32]> {
        if layer * 1000 + y == self.1 {
            return Err(std::io::Error::other("the evaluation failed"));
        }
        self.0.row(layer, y)
    }
}

/// A full disk or a failed line is an error of the write, on one thread or many, for every
/// compression: neither hangs the pool and the writer thread waiting on each other, nor
/// passes silently. The disk fills early, in the middle, and at the end (the headers
/// rewritten in order).
#[test]
fn a_full_disk_or_a_failed_line_is_an_error_not_a_hang() {
    let (w, h) = (300, 200);
    let layers: Vec<ExrLayer> = (0..2)
        .map(|k| ExrLayer {
            name: format!("z{k}"),
            attributes: vec![("units".into(), "T".into())],
        })
        .collect();
    let channels = ["B.x".to_string(), "B.y".to_string()];
    for &(compression, _, _) in &ExrCompression::ALL {
        for threads in [1, 2, 5] {
            let options = ExrOptions {
                compression,
                threads,
                ..ExrOptions::default()
            };
            let whole = write_with(options, w, h, 2).len(); // the same layers and channels
            for room in [100, whole / 2, whole - 1] {
                let mut file = Full {
                    inner: std::io::Cursor::new(Vec::new()),
                    room,
                };
                let mut source = Wavy(vec![0.0; w * 2]);
                let e = write_exr_with(&mut file, w, h, &channels, &layers, &mut source, options);
                assert!(
                    e.is_err(),
                    "{} on {threads} threads, {room} of {whole} bytes",
                    compression.name()
                );
            }
            for line in [0, 117, 1000 + 199] {
                let mut buf = std::io::Cursor::new(Vec::new());
                let mut source = FailsAt(Wavy(vec![0.0; w * 2]), line);
                let e = write_exr_with(&mut buf, w, h, &channels, &layers, &mut source, options)
                    .expect_err("a failed line fails the write");
                assert!(e.to_string().contains("the evaluation failed"), "{e}");
            }
        }
    }
}

fn write(layers: usize) -> Vec<u8> {
    let attributes: Vec<(String, String)> = (0..12)
        .map(|k| (format!("key{k}"), format!("value {k}")))
        .collect();
    let layers: Vec<ExrLayer> = (0..layers)
        .map(|k| ExrLayer {
            name: format!("z{k}"),
            attributes: attributes.clone(),
        })
        .collect();
    let mut buf = std::io::Cursor::new(Vec::new());
    let channels = ["B.x".to_string()];
    let options = ExrOptions::default();
    write_exr_with(
        &mut buf,
        4,
        3,
        &channels,
        &layers,
        &mut Ramp(vec![0.0; 4]),
        options,
    )
    .unwrap();
    buf.into_inner()
}

/// Each write makes new hash maps (new random orders of 12 attributes: 12! of them), so
/// without the sorting two files would differ in their headers.
#[test]
fn the_same_map_is_the_same_file_and_still_reads() {
    for layers in [1, 3] {
        let a = write(layers);
        for _ in 0..3 {
            assert_eq!(a, write(layers), "{layers} layer(s)");
        }
        let image = read_image(&a).unwrap_or_else(|e| panic!("{layers} layer(s): {e}"));
        assert_eq!(image.layer_data.len(), layers);
        let l = &image.layer_data[layers - 1];
        assert_eq!(
            l.attributes.other.get(&Text::from("key7")),
            Some(&AttributeValue::Text(Text::from("value 7")))
        );
        let v = l.channel_data.list[0]
            .sample_data
            .value_by_flat_index(4 * 2 + 3);
        assert_eq!(v.to_f32(), ((layers - 1) * 1000 + 2 * 10 + 3) as f32);
    }
}
