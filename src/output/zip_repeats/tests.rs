//! Tests of `output::zip_repeats`.

use super::*;

fn xorshift(seed: u64) -> impl FnMut() -> u64 {
    let mut s = seed;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    }
}

fn inflate(z: &[u8]) -> Vec<u8> {
    miniz_oxide::inflate::decompress_to_vec_zlib(z).expect("a valid zlib stream")
}

/// Random bytes with random repeats copied in (of every length class, up to the farthest
/// distance, some longer than one match, some overlapping their source) inflate back to
/// the same bytes with miniz_oxide; so do empty data, one byte, bytes of one value, and
/// data without repeats.
#[test]
fn streams_inflate_to_their_data() {
    let mut rng = xorshift(0x9e37_79b9_7f4a_7c15);
    for case in 0..40 {
        let n = 1 + (rng() % 200_000) as usize;
        // Skewed bytes, so that the Huffman code has lengths of many sizes.
        let mut data: Vec<u8> = (0..n)
            .map(|_| (rng() % 256).min(rng() % 256).min(rng() % 256) as u8)
            .collect();
        let mut repeats = Vec::new();
        let mut at = 1 + (rng() % 100) as usize;
        while at < n {
            let distance = 1 + (rng() as usize % MAX_DISTANCE.min(at));
            let len = (MIN_MATCH + (rng() % 700) as usize).min(n - at);
            if len < MIN_MATCH {
                break;
            }
            for k in at..at + len {
                data[k] = data[k - distance];
            }
            repeats.push(Repeat { at, len, distance });
            at += len + (rng() % 3000) as usize;
        }
        let z = zlib_with_repeats(&data, &repeats, usize::MAX).unwrap();
        assert_eq!(inflate(&z), data, "case {case}: {} repeats", repeats.len());
        assert_eq!(
            inflate(&zlib_with_repeats(&data, &[], usize::MAX).unwrap()),
            data,
            "case {case}"
        );
    }
    for data in [vec![], vec![7u8], vec![0u8; 100_000], (0..=255u8).collect()] {
        assert_eq!(
            inflate(&zlib_with_repeats(&data, &[], usize::MAX).unwrap()),
            data
        );
    }
    // The farthest distance and the longest matches, with a tail of 259 bytes (258 + 1
    // cannot be sent as two matches of 3 or more: sent as 256 + 3).
    let mut data: Vec<u8> = (0..MAX_DISTANCE + 259).map(|_| rng() as u8).collect();
    data.copy_within(0..259, MAX_DISTANCE);
    let r = Repeat {
        at: MAX_DISTANCE,
        len: 259,
        distance: MAX_DISTANCE,
    };
    assert_eq!(
        inflate(&zlib_with_repeats(&data, &[r], usize::MAX).unwrap()),
        data
    );
    assert_eq!(match_lengths(259).collect::<Vec<_>>(), [256, 3]);
    assert_eq!(match_lengths(516).collect::<Vec<_>>(), [258, 258]);
    assert_eq!(match_lengths(517).collect::<Vec<_>>(), [258, 256, 3]);
    assert_eq!(match_lengths(2).count(), 0);
}

/// Code lengths are complete (Kraft sum 1), within the limit, and no longer than
/// Huffman's where the limit does not bind; counts of Fibonacci growth force the limit.
#[test]
fn code_lengths_are_complete_and_limited() {
    let kraft = |lens: &[u8]| -> f64 {
        lens.iter()
            .filter(|&&l| l > 0)
            .map(|&l| 0.5f64.powi(i32::from(l)))
            .sum()
    };
    let mut fib = vec![1u32, 1];
    while fib.len() < 30 {
        let k = fib.len();
        fib.push(fib[k - 1] + fib[k - 2]);
    }
    let lens = code_lengths(&fib, 15);
    assert_eq!(kraft(&lens), 1.0);
    assert_eq!(lens.iter().max(), Some(&15));
    assert!(lens.iter().all(|&l| l > 0));
    let lens = code_lengths(&fib[..19], 7);
    assert_eq!(kraft(&lens), 1.0);
    assert!(lens.iter().all(|&l| (1..=7).contains(&l)));
    // Without the limit binding: equal counts give equal lengths.
    let lens = code_lengths(&[5; 8], 15);
    assert_eq!(lens, vec![3; 8]);
    // Fewer than two used symbols still make a complete code.
    for freq in [vec![0u32; 30], vec![0, 0, 9, 0]] {
        let lens = code_lengths(&freq, 15);
        assert_eq!(kraft(&lens), 1.0, "{freq:?}");
        assert!(freq.iter().zip(&lens).all(|(&f, &l)| f == 0 || l > 0));
    }
}

/// A block whose channel lines repeat earlier ones: each repeated line becomes a run in
/// both halves of the predicted bytes, at half its distance; a line farther than the
/// window is left; and the stream is smaller than the block by about the repeated bytes.
#[test]
fn repeated_lines_are_found_and_coded() {
    let mut rng = xorshift(0x2545_f491_4f6c_dd1d);
    let (width, lines) = (1000usize, 12usize);
    let line_bytes = 4 * width;
    let mut raw: Vec<u8> = (0..line_bytes * lines).map(|_| rng() as u8).collect();
    // Line 3 repeats line 1, line 7 repeats line 3 (so line 1 too), line 11 repeats line 0.
    for (to, from) in [(3usize, 1usize), (7, 3), (11, 0)] {
        raw.copy_within(from * line_bytes..(from + 1) * line_bytes, to * line_bytes);
    }
    let predicted = crate::output::exr_zip::predicted(&raw);
    let repeats = line_repeats(&raw, &predicted, line_bytes);
    let half = raw.len() / 2;
    let step = line_bytes / 2;
    // Distances 2, 4 and 11 lines of half-lines: 4000, 8000 and 22000 bytes.
    let mut want = Vec::new();
    for first in [0, half] {
        for (line, distance) in [(3usize, 2 * step), (7, 4 * step), (11, 11 * step)] {
            want.push((first + line * step, distance));
        }
    }
    let got: Vec<(usize, usize)> = repeats
        .iter()
        .map(|r| (r.at - usize::from(r.at % step != 0), r.distance))
        .collect();
    assert_eq!(got, want, "{repeats:?}");
    assert!(
        repeats.iter().all(|r| (r.at + r.len) % step == 0),
        "{repeats:?}"
    );
    let z = zlib_with_repeats(&predicted, &repeats, usize::MAX).unwrap();
    assert_eq!(inflate(&z), predicted);
    // Random bytes do not shrink; the three repeated lines' bytes are saved.
    let saved = raw.len() as f64 - z.len() as f64;
    assert!(
        saved > 0.97 * 3.0 * line_bytes as f64,
        "{} of {} bytes",
        z.len(),
        raw.len()
    );
    // Beyond the window: a line 17 lines of 4000 bytes back (34,000 predicted bytes).
    let mut far: Vec<u8> = (0..line_bytes * 18).map(|_| rng() as u8).collect();
    far.copy_within(0..line_bytes, 17 * line_bytes);
    let predicted = crate::output::exr_zip::predicted(&far);
    assert!(line_repeats(&far, &predicted, line_bytes).is_empty());
    // Lines that do not divide the block find nothing.
    assert!(line_repeats(&raw, &crate::output::exr_zip::predicted(&raw), 2998).is_empty());
}
