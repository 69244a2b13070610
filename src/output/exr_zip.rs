//! EXR's ZIP block coding (`zip`, 16 scan lines a block, and `zips`, one) at a chosen level.
//!
//! The coding is OpenEXR's: the block's little-endian bytes split into even and odd halves,
//! each byte replaced by its difference from the one before plus 128, the result deflated as
//! a zlib stream; a block that does not shrink is stored raw (readers tell the two apart by the
//! size). Any EXR reader reads the blocks: the level only changes which deflate stream encodes
//! the same bytes. Level 0, the default ([`DEFAULT_ZIP_LEVEL`]), is magswarm's own coder
//! (`output::zip_repeats`): the bytes Huffman-coded, the block's channel lines that repeat
//! earlier ones (the Jacobian's symmetric half) sent as matches, no other search. Levels 1-9
//! are miniz_oxide's deflate levels: the exr crate's is 4, which on a field map's blocks runs
//! at 40 MiB/s on one core here, 5x slower than level 1 for files 5-7 % smaller (docs/output.md,
//! "`zip` and `zips`: magswarm's own coder"); at level 4 the blocks are byte for byte the exr
//! crate's own (tested below). A map's compression is the bulk of its time with `zip` (docs/output.md, "`zip` and `zips`:
//! magswarm's own coder").

use exr::block::chunk::{Chunk, CompressedBlock, CompressedScanLineBlock};
use exr::block::UncompressedBlock;
use exr::meta::header::Header;

use super::zip_repeats;

/// The level of `zip` and `zips` blocks unless `--exr-zip-level` says otherwise: magswarm's
/// coder of repeated channel lines, the fastest (measured in docs/output.md, "`zip` and
/// `zips`: magswarm's own coder").
pub const DEFAULT_ZIP_LEVEL: u8 = 0;

/// The levels offered: 0 (magswarm's coder of repeated lines), then deflate's 1 (fastest) to
/// 9 (smallest).
pub const ZIP_LEVELS: std::ops::RangeInclusive<u8> = 0..=9;

/// The bytes a ZIP block stores for the block whose samples are `raw_le` (little-endian, in
/// the file's layout: line by line, each line's channels one after another, `line_bytes` each):
/// the predicted bytes as a zlib stream coded at `level` (0: [`zip_repeats`]' coder of the
/// repeated lines; 1-9: deflate's), or `raw_le` itself where that is no smaller. (Keeping each
/// thread's compressor and buffers from block to block instead made no measurable difference:
/// 2048 x 2048 maps, three interleaved pairs, docs/output.md.)
pub fn zip_block_bytes(raw_le: &[u8], level: u8, line_bytes: usize) -> Vec<u8> {
    let predicted = predicted(raw_le);
    let deflated = if level == 0 {
        let repeats = zip_repeats::line_repeats(raw_le, &predicted, line_bytes);
        zip_repeats::zlib_with_repeats(&predicted, &repeats, raw_le.len())
    } else {
        Some(miniz_oxide::deflate::compress_to_vec_zlib(
            &predicted, level,
        ))
    };
    match deflated {
        Some(d) if d.len() < raw_le.len() => d,
        _ => raw_le.to_vec(),
    }
}

/// OpenEXR's ZIP predictor: the even bytes, then the odd ones (the first half takes the extra
/// byte of an odd length), each byte then replaced by its difference from the one before,
/// plus 128, modulo 256. Written so that the compiler vectorises both passes: the bytes split
/// from little-endian u16 pairs, the differences taken from the split copy into a second
/// buffer (an in-place pass carries a dependency from byte to byte): 98 against 666 us for the
/// byte loops it replaced on an 852 kB block (docs/output.md, "`zip` and `zips`: magswarm's own coder").
pub(crate) fn predicted(raw_le: &[u8]) -> Vec<u8> {
    let n = raw_le.len();
    let mut split = vec![0u8; n];
    let (first, second) = split.split_at_mut(n.div_ceil(2));
    let pairs = raw_le
        .chunks_exact(2)
        .map(|p| u16::from_le_bytes([p[0], p[1]]));
    for ((a, b), pair) in first.iter_mut().zip(second.iter_mut()).zip(pairs) {
        *a = pair as u8;
        *b = (pair >> 8) as u8;
    }
    if n % 2 == 1 {
        first[n / 2] = raw_le[n - 1];
    }
    let mut predicted = vec![0u8; n];
    if let (Some(head), Some(&s0)) = (predicted.first_mut(), split.first()) {
        *head = s0;
        for ((d, current), previous) in predicted[1..].iter_mut().zip(&split[1..]).zip(&split) {
            *d = current.wrapping_sub(*previous).wrapping_add(128);
        }
    }
    predicted
}

/// Codes one block of a ZIP or ZIPS scan-line layer whose channels are all float32, as the
/// exr crate's `UncompressedBlock::compress_to_chunk` would at level 4.
pub fn zip_chunk(header: &Header, block: UncompressedBlock, level: u8) -> std::io::Result<Chunk> {
    let UncompressedBlock { index, mut data } = block;
    let expected = header.channels.bytes_per_pixel * index.pixel_size.area();
    if data.len() != expected || data.len() % 4 != 0 {
        return Err(std::io::Error::other(format!(
            "EXR block of {} bytes, {expected} expected",
            data.len()
        )));
    }
    // Native float32 to the file's little-endian order (nothing to do on x86 and ARM).
    if cfg!(target_endian = "big") {
        for word in data.chunks_exact_mut(4) {
            word.reverse();
        }
    }
    let y = i32::try_from(index.pixel_position.y())
        .ok()
        .and_then(|y| y.checked_add(header.own_attributes.layer_position.y()))
        .ok_or_else(|| std::io::Error::other("EXR block line beyond i32"))?;
    Ok(Chunk {
        layer_index: index.layer,
        compressed_block: CompressedBlock::ScanLine(CompressedScanLineBlock {
            y_coordinate: y,
            compressed_pixels_le: zip_block_bytes(&data, level, 4 * index.pixel_size.width()),
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use exr::prelude::*;

    /// Blocks of float32 lines in the file's layout, and the header they belong to.
    fn header(width: usize, height: usize, channels: usize, compression: Compression) -> Header {
        let descs: smallvec::SmallVec<[ChannelDescription; 5]> = (0..channels)
            .map(|c| ChannelDescription::new(format!("c{c}").as_str(), SampleType::F32, true))
            .collect();
        Header::new(Text::from("field"), (width, height), descs).with_encoding(
            compression,
            exr::meta::BlockDescription::ScanLines,
            LineOrder::Increasing,
        )
    }

    fn block(
        header: &Header,
        y: usize,
        lines: usize,
        values: impl Fn(usize) -> f32,
    ) -> UncompressedBlock {
        let width = header.layer_size.width();
        let n = width * lines * header.channels.list.len();
        let data: Vec<u8> = (0..n).flat_map(|i| values(i).to_ne_bytes()).collect();
        UncompressedBlock {
            index: exr::block::BlockIndex {
                layer: 0,
                pixel_position: Vec2(0, y),
                pixel_size: Vec2(width, lines),
                level: Vec2(0, 0),
            },
            data,
        }
    }

    fn pixels(chunk: &Chunk) -> (&[u8], i32) {
        match &chunk.compressed_block {
            CompressedBlock::ScanLine(b) => (&b.compressed_pixels_le, b.y_coordinate),
            _ => panic!("a scan-line block"),
        }
    }

    /// At level 4 every block is byte for byte what the exr crate writes (its own predictor
    /// and miniz_oxide at level 4): smooth field-like values with noisy low bits, random bits
    /// (which do not shrink and are stored raw), zeros, and blocks of one and of 16 lines.
    #[test]
    fn level_4_blocks_are_the_exr_crate_s() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut random = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for (compression, lines) in [(Compression::ZIP16, 16), (Compression::ZIP1, 1)] {
            let header = header(97, 80, 3, compression);
            let seeds: [u64; 4] = std::array::from_fn(|_| random());
            let kinds: [Box<dyn Fn(usize) -> f32>; 4] = [
                Box::new(move |i| {
                    let noise = (seeds[0] >> (i % 50)) as f32 * 1e-25;
                    ((i as f32) * 0.003).sin() * 2e-3 + noise
                }),
                Box::new(move |i| {
                    f32::from_bits((seeds[1].wrapping_mul(i as u64 + 1) >> 17) as u32)
                }),
                Box::new(|_| 0.0),
                Box::new(move |i| {
                    if i % 7 == 0 {
                        f32::NAN
                    } else {
                        -(i as f32) * seeds[3] as f32
                    }
                }),
            ];
            for (k, values) in kinds.iter().enumerate() {
                let y = lines * (k + 1);
                let ours = zip_chunk(&header, block(&header, y, lines, values), 4).unwrap();
                let theirs = block(&header, y, lines, values)
                    .compress_to_chunk(std::slice::from_ref(&header))
                    .unwrap();
                assert_eq!(pixels(&ours), pixels(&theirs), "kind {k}, {lines} line(s)");
                assert_eq!(ours.layer_index, theirs.layer_index);
            }
        }
    }

    /// Every level codes bytes that the exr crate's reader (zune-inflate, not miniz) decodes
    /// back to the block; higher levels are no larger on field-like data; a block of random
    /// bits is stored raw; odd lengths split as OpenEXR splits them.
    #[test]
    fn every_level_decodes_to_the_block() {
        let header = header(61, 32, 2, Compression::ZIP16);
        // A dipole-like fall-off over the block's pixels in the first channel, zeros in the
        // second (B.y on a plane of symmetry): level 1's greedy matching finds little in the
        // first alone.
        let smooth = |i: usize| {
            let (x, line) = (i % 61, i / 122);
            let (u, v) = (x as f32 / 61.0, line as f32 / 16.0);
            if (i / 61) % 2 == 0 {
                1e-3 / (1.0 + u * u + v * v).powf(1.5)
            } else {
                0.0
            }
        };
        let mut sizes = Vec::new();
        for level in ZIP_LEVELS {
            let raw = block(&header, 16, 16, smooth);
            let chunk = zip_chunk(&header, raw, level).unwrap();
            let (bytes, y) = pixels(&chunk);
            assert_eq!(y, 16);
            let back = Compression::ZIP16
                .decompress_image_section_from_le(
                    &header,
                    bytes.to_vec(),
                    exr::meta::attribute::IntegerBounds::new(Vec2(0, 16), Vec2(61, 16)),
                    true,
                )
                .unwrap();
            assert_eq!(back, block(&header, 16, 16, smooth).data, "level {level}");
            assert!(
                bytes.len() < back.len(),
                "level {level} shrinks smooth data: {} of {}",
                bytes.len(),
                back.len()
            );
            sizes.push(bytes.len());
        }
        assert!(
            sizes[8] <= sizes[0],
            "level 9 ({}) vs 1 ({})",
            sizes[8],
            sizes[0]
        );
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let bits: Vec<u32> = (0..61 * 16 * 2)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 32) as u32
            })
            .collect();
        let noise = |i: usize| f32::from_bits(bits[i]);
        let raw = block(&header, 0, 16, noise);
        let expect = raw.data.clone();
        let chunk = zip_chunk(&header, raw, DEFAULT_ZIP_LEVEL).unwrap();
        assert_eq!(
            pixels(&chunk).0,
            expect.as_slice(),
            "random bits are stored raw"
        );
        // Odd length: the first half takes the extra byte, as OpenEXR's predictor does:
        // 1 3 5 | 2 4 as differences plus 128.
        assert_eq!(predicted(&[1, 2, 3, 4, 5]), vec![1, 130, 130, 125, 130]);
        assert_eq!(predicted(&[200, 7]), vec![200, 191]);
        assert!(predicted(&[]).is_empty());
    }

    /// The predictor against its definition written index by index, for even and odd
    /// lengths (a float32 block is always even; the definition covers both).
    #[test]
    fn the_predictor_is_openexr_s_at_every_length() {
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for n in [0usize, 1, 2, 3, 16, 17, 31, 32, 33, 1000, 1001, 65_536] {
            let raw: Vec<u8> = (0..n)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    x as u8
                })
                .collect();
            let half = n.div_ceil(2);
            let split: Vec<u8> = (0..n)
                .map(|i| {
                    if i < half {
                        raw[2 * i]
                    } else {
                        raw[2 * (i - half) + 1]
                    }
                })
                .collect();
            let want: Vec<u8> = (0..n)
                .map(|i| {
                    if i == 0 {
                        split[0]
                    } else {
                        split[i].wrapping_sub(split[i - 1]).wrapping_add(128)
                    }
                })
                .collect();
            assert_eq!(predicted(&raw), want, "length {n}");
        }
    }

    /// A block whose size does not match its header is refused, not written.
    #[test]
    fn a_block_of_the_wrong_size_is_refused() {
        let header = header(10, 16, 1, Compression::ZIP16);
        let mut raw = block(&header, 0, 16, |_| 1.0);
        raw.data.pop();
        assert!(zip_chunk(&header, raw, 1).is_err());
    }
}
