//! A deflate coder for EXR ZIP blocks whose only matches are the block's repeated channel
//! lines: magswarm's `--exr-zip-level 0`, the default (docs/output.md, "`zip` and `zips`:
//! magswarm's own coder").
//!
//! Why: a field map's float32 samples are, after OpenEXR's predictor, bytes of almost uniform
//! distribution (Huffman coding alone saves nothing: docs/output.md), and what `zip` saves on
//! a map with the Jacobian comes from its three channels that repeat others exactly (J.yx =
//! J.xy, J.zx = J.xz, J.zy = J.yz: the field is curl-free). A general deflate coder searches
//! every position for such matches: miniz_oxide's fastest level spends about half of a
//! 4096 x 4096 map's CPU time doing so. Here the repeats are found a whole line at a time (a
//! hash and a comparison of each channel's line), coded as back-references, and every other
//! byte as a literal of one dynamic Huffman block (RFC 1951, section 3.2.7) in a zlib stream
//! (RFC 1950). Any inflater reads it: a ZIP block is any zlib stream of the predicted bytes.

use std::collections::HashMap;

/// The farthest back a deflate match may reach (RFC 1951, 3.2.5).
pub const MAX_DISTANCE: usize = 32_768;
const MIN_MATCH: usize = 3;
const MAX_MATCH: usize = 258;

/// Bytes `at..at + len` of a buffer repeat those `distance` bytes before them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Repeat {
    /// First repeated byte.
    pub at: usize,
    /// Bytes repeated.
    pub len: usize,
    /// How far back the source is (1 to [`MAX_DISTANCE`]).
    pub distance: usize,
}

/// The repeats within `predicted`, OpenEXR's predicted bytes of the block `raw_le` (its
/// even bytes then its odd bytes, as differences: `exr_zip::predicted`), that come from
/// channel lines of `line_bytes` bytes equal to an earlier line of the block: each such line
/// is a run in both halves of the predicted bytes, half its length, at half its distance (all
/// but the run's first byte, which follows the byte before the line; it is taken where it
/// also repeats). A line whose nearest equal line is more than [`MAX_DISTANCE`] predicted
/// bytes back is not a repeat. In increasing order of `at`, none overlapping; every repeat
/// is checked byte for byte, so a hash collision only costs a comparison.
pub fn line_repeats(raw_le: &[u8], predicted: &[u8], line_bytes: usize) -> Vec<Repeat> {
    let n = raw_le.len();
    if line_bytes < 2 || line_bytes % 2 != 0 || n % line_bytes != 0 || predicted.len() != n {
        return Vec::new();
    }
    let (half, step) = (n / 2, line_bytes / 2);
    // For each line, the nearest earlier line with the same bytes.
    let mut last: HashMap<u64, usize> = HashMap::new();
    let mut source: Vec<Option<usize>> = Vec::with_capacity(n / line_bytes);
    for (i, line) in raw_le.chunks_exact(line_bytes).enumerate() {
        let key = line_hash(line);
        let earlier = last
            .get(&key)
            .copied()
            .filter(|&j| raw_le[j * line_bytes..(j + 1) * line_bytes] == *line);
        source.push(earlier);
        last.insert(key, i);
    }
    let mut repeats = Vec::new();
    for first in [0, half] {
        for (i, j) in source.iter().enumerate() {
            let Some(j) = *j else { continue };
            let distance = (i - j) * step;
            if distance > MAX_DISTANCE {
                continue;
            }
            let start = first + i * step;
            let end = start + step;
            // The first byte repeats only if the bytes before the two lines are equal too.
            let at = if predicted[start] == predicted[start - distance] {
                start
            } else {
                start + 1
            };
            let len = end - at;
            if len >= MIN_MATCH && predicted[at..end] == predicted[at - distance..end - distance] {
                repeats.push(Repeat { at, len, distance });
            }
        }
    }
    repeats
}

/// A fast 64-bit hash of a line's bytes (FxHash's mixing, eight bytes at a time).
fn line_hash(bytes: &[u8]) -> u64 {
    const K: u64 = 0x517c_c1b7_2722_0a95;
    let mut words = bytes.chunks_exact(8);
    let mut h = bytes.len() as u64;
    for w in &mut words {
        let w = u64::from_le_bytes(w.try_into().expect("eight bytes"));
        h = (h.rotate_left(5) ^ w).wrapping_mul(K);
    }
    for &b in words.remainder() {
        h = (h.rotate_left(5) ^ u64::from(b)).wrapping_mul(K);
    }
    h
}

/// Base lengths of the length codes 257-285, and their extra bits (RFC 1951, 3.2.5).
const LENGTH_BASE: [u16; 29] = [
    3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131,
    163, 195, 227, 258,
];
const LENGTH_EXTRA: [u8; 29] = [
    0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0,
];
/// Base distances of the distance codes 0-29, and their extra bits.
const DISTANCE_BASE: [u16; 30] = [
    1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537,
    2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577,
];
const DISTANCE_EXTRA: [u8; 30] = [
    0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13,
    13,
];
/// The order in which the code length code's lengths are sent (RFC 1951, 3.2.7).
const CODE_LENGTH_ORDER: [usize; 19] = [
    16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15,
];
const END_OF_BLOCK: usize = 256;

use huffman::{canonical_codes, code_lengths, run_length_symbols, BitWriter};

/// The code (index into a base table) of `value`: the last base not above it.
fn code_of(base: &[u16], value: usize) -> usize {
    base.partition_point(|&b| usize::from(b) <= value) - 1
}

/// One match of a repeat as deflate sends it: (length code index, distance code index).
fn match_codes(len: usize, distance: usize) -> (usize, usize) {
    (
        code_of(&LENGTH_BASE, len),
        code_of(&DISTANCE_BASE, distance),
    )
}

/// The lengths (3 to 258) of the matches a repeat of `len` bytes is sent as: as many of 258
/// as fit, the last two balanced so that none is shorter than 3.
fn match_lengths(mut len: usize) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        if len < MIN_MATCH {
            return None;
        }
        let piece = if len <= MAX_MATCH {
            len
        } else if len - MAX_MATCH < MIN_MATCH {
            len - MIN_MATCH
        } else {
            MAX_MATCH
        };
        len -= piece;
        Some(piece)
    })
}

/// `data` as a zlib stream of one dynamic Huffman block: every byte a literal except the
/// `repeats` (in increasing order, not overlapping, each of at least 3 bytes and within
/// [`MAX_DISTANCE`], as [`line_repeats`] makes them), which are
/// sent as matches; None where the stream would take `at_most` bytes or more (it is then not
/// coded at all: a ZIP block that does not shrink is stored raw).
pub fn zlib_with_repeats(data: &[u8], repeats: &[Repeat], at_most: usize) -> Option<Vec<u8>> {
    let counts = SymbolCounts::of(data, repeats);
    let codes = BlockCodes::of(&counts);
    let size = codes.stream_size(&counts);
    if size >= at_most {
        return None;
    }
    Some(write_stream(data, repeats, &counts, &codes, size))
}

/// How often each symbol of the block occurs, the extra bits its matches take, and the runs of
/// literals between the repeats.
struct SymbolCounts {
    lit_freq: [u32; 286],
    dist_freq: [u32; 30],
    extra_bits: u64,
    literal_runs: Vec<std::ops::Range<usize>>,
}

impl SymbolCounts {
    fn of(data: &[u8], repeats: &[Repeat]) -> Self {
        // The symbols' counts: literals four histograms at a time (no store waits on the last).
        let mut lit = [[0u32; 256]; 4];
        let mut literal_runs = Vec::with_capacity(repeats.len() + 1);
        let mut at = 0;
        for r in repeats {
            debug_assert!(r.at >= at && r.len >= MIN_MATCH);
            debug_assert!(r.distance <= r.at && r.distance <= MAX_DISTANCE);
            literal_runs.push(at..r.at);
            at = r.at + r.len;
        }
        literal_runs.push(at..data.len());
        for run in &literal_runs {
            let bytes = &data[run.clone()];
            let mut quads = bytes.chunks_exact(4);
            for q in &mut quads {
                lit[0][usize::from(q[0])] += 1;
                lit[1][usize::from(q[1])] += 1;
                lit[2][usize::from(q[2])] += 1;
                lit[3][usize::from(q[3])] += 1;
            }
            for &b in quads.remainder() {
                lit[0][usize::from(b)] += 1;
            }
        }
        let mut lit_freq = [0u32; 286];
        for (s, f) in lit_freq.iter_mut().take(256).enumerate() {
            *f = lit.iter().map(|h| h[s]).sum();
        }
        lit_freq[END_OF_BLOCK] = 1;
        let mut dist_freq = [0u32; 30];
        let mut extra_bits = 0u64;
        for r in repeats {
            for len in match_lengths(r.len) {
                let (lc, dc) = match_codes(len, r.distance);
                lit_freq[257 + lc] += 1;
                dist_freq[dc] += 1;
                extra_bits += u64::from(LENGTH_EXTRA[lc]) + u64::from(DISTANCE_EXTRA[dc]);
            }
        }
        Self {
            lit_freq,
            dist_freq,
            extra_bits,
            literal_runs,
        }
    }
}

/// The block's Huffman codes (literals and lengths, distances) and the run-length coded code
/// lengths that its header sends, with their own code.
struct BlockCodes {
    lit_lens: Vec<u8>,
    dist_lens: Vec<u8>,
    lit_codes: Vec<u16>,
    dist_codes: Vec<u16>,
    hlit: usize,
    hdist: usize,
    rle: Vec<(u8, u8)>,
    cl_lens: Vec<u8>,
    cl_codes: Vec<u16>,
    hclen: usize,
}

/// Extra bits of a code-length symbol (RFC 1951, 3.2.7).
fn rle_extra(s: u8) -> u32 {
    match s {
        16 => 2,
        17 => 3,
        18 => 7,
        _ => 0,
    }
}

impl BlockCodes {
    fn of(c: &SymbolCounts) -> Self {
        let (lit_freq, dist_freq) = (&c.lit_freq, &c.dist_freq);
        let lit_lens = code_lengths(lit_freq, 15);
        let dist_lens = code_lengths(dist_freq, 15);
        let lit_codes = canonical_codes(&lit_lens);
        let dist_codes = canonical_codes(&dist_lens);
        let hlit = 257.max(lit_lens.iter().rposition(|&l| l > 0).map_or(0, |p| p + 1));
        let hdist = 1.max(dist_lens.iter().rposition(|&l| l > 0).map_or(0, |p| p + 1));
        let all_lens: Vec<u8> = lit_lens[..hlit]
            .iter()
            .chain(&dist_lens[..hdist])
            .copied()
            .collect();
        let rle = run_length_symbols(&all_lens);
        let mut cl_freq = [0u32; 19];
        for &(s, _) in &rle {
            cl_freq[usize::from(s)] += 1;
        }
        let cl_lens = code_lengths(&cl_freq, 7);
        let cl_codes = canonical_codes(&cl_lens);
        let hclen = 4.max(
            CODE_LENGTH_ORDER
                .iter()
                .rposition(|&s| cl_lens[s] > 0)
                .map_or(0, |p| p + 1),
        );
        Self {
            lit_lens,
            dist_lens,
            lit_codes,
            dist_codes,
            hlit,
            hdist,
            rle,
            cl_lens,
            cl_codes,
            hclen,
        }
    }

    /// The stream's exact size, bytes: the zlib header, the block's header and code lengths,
    /// its symbols, the checksum.
    fn stream_size(&self, c: &SymbolCounts) -> usize {
        let (cl_lens, hclen) = (&self.cl_lens, self.hclen);
        let weighted = |freq: &[u32], lens: &[u8]| -> u64 {
            freq.iter()
                .zip(lens)
                .map(|(&f, &l)| u64::from(f) * u64::from(l))
                .sum()
        };
        let header_bits = 3
            + 5
            + 5
            + 4
            + 3 * hclen as u64
            + self
                .rle
                .iter()
                .map(|&(s, _)| u64::from(cl_lens[usize::from(s)]) + u64::from(rle_extra(s)))
                .sum::<u64>();
        let bits = header_bits
            + weighted(&c.lit_freq, &self.lit_lens)
            + weighted(&c.dist_freq, &self.dist_lens)
            + c.extra_bits;
        2 + bits.div_ceil(8) as usize + 4
    }
}

/// The zlib stream of `data` with `repeats` sent as matches, `size` bytes (as
/// [`BlockCodes::stream_size`] counts them).
fn write_stream(
    data: &[u8],
    repeats: &[Repeat],
    counts: &SymbolCounts,
    codes: &BlockCodes,
    size: usize,
) -> Vec<u8> {
    let (lit_lens, lit_codes) = (&codes.lit_lens, &codes.lit_codes);
    let (dist_lens, dist_codes) = (&codes.dist_lens, &codes.dist_codes);
    let (cl_lens, cl_codes, rle) = (&codes.cl_lens, &codes.cl_codes, &codes.rle);
    let (hlit, hdist, hclen) = (codes.hlit, codes.hdist, codes.hclen);
    let literal_runs = &counts.literal_runs;
    // 8 bytes of room for the writer's whole-word stores.
    let mut out = vec![0u8; size + 8];
    // zlib header: deflate with a 32 KiB window, no dictionary, check bits (RFC 1950).
    out[..2].copy_from_slice(&[0x78, 0x01]);
    let mut w = BitWriter::new(&mut out[2..]);
    w.put(1, 1); // the final block
    w.put(2, 2); // dynamic Huffman codes
    w.put((hlit - 257) as u32, 5);
    w.put((hdist - 1) as u32, 5);
    w.put((hclen - 4) as u32, 4);
    for &s in &CODE_LENGTH_ORDER[..hclen] {
        w.put(u32::from(cl_lens[s]), 3);
    }
    for &(s, extra) in rle {
        let c = usize::from(s);
        w.put(u32::from(cl_codes[c]), u32::from(cl_lens[c]));
        w.put(u32::from(extra), rle_extra(s));
    }
    // Literal codes and lengths in one table: code in the low 16 bits, length above.
    let mut table = [0u32; 256];
    for (s, t) in table.iter_mut().enumerate() {
        *t = u32::from(lit_codes[s]) | u32::from(lit_lens[s]) << 16;
    }
    // Three literals of at most 15 bits between flushes (at most 7 + 45 bits held).
    let send_literals = |w: &mut BitWriter, bytes: &[u8]| {
        let mut triples = bytes.chunks_exact(3);
        for t in &mut triples {
            for &b in t {
                let e = table[usize::from(b)];
                w.push(e & 0xffff, e >> 16);
            }
            w.flush();
        }
        for &b in triples.remainder() {
            let e = table[usize::from(b)];
            w.put(e & 0xffff, e >> 16);
        }
    };
    for (run, r) in literal_runs.iter().zip(repeats) {
        send_literals(&mut w, &data[run.clone()]);
        for len in match_lengths(r.len) {
            let (lc, dc) = match_codes(len, r.distance);
            let s = 257 + lc;
            w.put(u32::from(lit_codes[s]), u32::from(lit_lens[s]));
            w.put(
                (len - usize::from(LENGTH_BASE[lc])) as u32,
                u32::from(LENGTH_EXTRA[lc]),
            );
            w.put(u32::from(dist_codes[dc]), u32::from(dist_lens[dc]));
            w.put(
                (r.distance - usize::from(DISTANCE_BASE[dc])) as u32,
                u32::from(DISTANCE_EXTRA[dc]),
            );
        }
    }
    if let Some(last) = literal_runs.last() {
        send_literals(&mut w, &data[last.clone()]);
    }
    w.put(
        u32::from(lit_codes[END_OF_BLOCK]),
        u32::from(lit_lens[END_OF_BLOCK]),
    );
    let written = 2 + w.finish();
    debug_assert_eq!(written + 4, size);
    out.truncate(written);
    let mut adler = simd_adler32::Adler32::new();
    adler.write(data);
    out.extend_from_slice(&adler.finish().to_be_bytes());
    out
}

mod huffman;
#[cfg(test)]
mod tests;
