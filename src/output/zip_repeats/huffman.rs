//! Deflate's pieces for one dynamic-Huffman block (RFC 1951): length-limited Huffman code
//! lengths, their canonical codes, the run-length coding of the code lengths, and the bit
//! writer that sends them.

/// Huffman code lengths for symbols of counts `freq`, none longer than `limit` bits, the
/// code complete (Kraft sum exactly 1: every inflater accepts it). Symbols of count zero get
/// no code, unless fewer than two are used: then one or two symbols get one bit each, since a
/// code of a single symbol is incomplete. Deterministic: ties are broken by symbol.
pub(super) fn code_lengths(freq: &[u32], limit: u8) -> Vec<u8> {
    let mut lens = vec![0u8; freq.len()];
    // Used symbols, least frequent first.
    let mut used: Vec<(u32, usize)> = freq
        .iter()
        .enumerate()
        .filter(|(_, &f)| f > 0)
        .map(|(s, &f)| (f, s))
        .collect();
    if used.len() < 2 {
        // One bit each for the used symbol and the first one or two others.
        let mut given = 0;
        for s in used.iter().map(|&(_, s)| s).chain(0..freq.len()) {
            if given < 2 && lens[s] == 0 {
                lens[s] = 1;
                given += 1;
            }
        }
        return lens;
    }
    used.sort_unstable();
    // Huffman's tree by two queues (leaves in order of count, then the merged nodes, made in
    // order of weight): depth of every leaf.
    let n = used.len();
    let mut weight: Vec<u64> = used.iter().map(|&(f, _)| u64::from(f)).collect();
    let mut parent = vec![0usize; 2 * n - 1];
    let (mut leaf, mut node) = (0usize, n);
    let take = |weight: &Vec<u64>, leaf: &mut usize, node: &mut usize, made: usize| {
        if *leaf < n && (*node >= made || weight[*leaf] <= weight[*node]) {
            *leaf += 1;
            *leaf - 1
        } else {
            *node += 1;
            *node - 1
        }
    };
    for made in n..2 * n - 1 {
        let a = take(&weight, &mut leaf, &mut node, made);
        let b = take(&weight, &mut leaf, &mut node, made);
        weight.push(weight[a] + weight[b]);
        parent[a] = made;
        parent[b] = made;
    }
    let root = 2 * n - 2;
    let mut depth = vec![0u32; 2 * n - 1];
    for i in (0..root).rev() {
        depth[i] = depth[parent[i]] + 1;
    }
    // Count codes per length, the longest folded into `limit`, then restore the Kraft sum by
    // lengthening codes (miniz's and zlib's way): the code stays optimal where no code was
    // too long, and near it otherwise.
    let limit = usize::from(limit);
    let mut count = vec![0u64; limit + 1];
    for &d in &depth[..n] {
        count[(d as usize).min(limit)] += 1;
    }
    let kraft =
        |count: &[u64]| -> u64 { (1..=limit).map(|l| count[l] << (limit - l)).sum::<u64>() };
    let full = 1u64 << limit;
    let mut total = kraft(&count);
    while total > full {
        count[limit] -= 1;
        for l in (1..limit).rev() {
            if count[l] > 0 {
                count[l] -= 1;
                count[l + 1] += 2;
                break;
            }
        }
        total -= 1;
    }
    debug_assert_eq!(kraft(&count), full);
    // The most frequent symbols take the shortest codes.
    let mut by_frequency = used.iter().rev();
    for (l, &c) in count.iter().enumerate().skip(1) {
        for _ in 0..c {
            let &(_, s) = by_frequency.next().expect("one symbol per code");
            lens[s] = l as u8;
        }
    }
    lens
}

/// The canonical codes of `lens` (RFC 1951, 3.2.2), bit-reversed for sending least
/// significant bit first.
pub(super) fn canonical_codes(lens: &[u8]) -> Vec<u16> {
    let mut count = [0u16; 16];
    for &l in lens {
        count[usize::from(l)] += 1;
    }
    count[0] = 0;
    let mut next = [0u16; 16];
    let mut code = 0u16;
    for bits in 1..16 {
        code = (code + count[bits - 1]) << 1;
        next[bits] = code;
    }
    lens.iter()
        .map(|&l| {
            if l == 0 {
                return 0;
            }
            let c = next[usize::from(l)];
            next[usize::from(l)] += 1;
            c.reverse_bits() >> (16 - l)
        })
        .collect()
}

/// Bits packed least significant first into a buffer sized for them beforehand (the stream's
/// exact size is known once the codes are: [`zlib_with_repeats`]), with 8 bytes of room past
/// the end: each flush stores the whole 64-bit accumulator and advances by its whole bytes, so
/// the inner loop has no branch on the fill level.
pub(super) struct BitWriter<'a> {
    buf: &'a mut [u8],
    pos: usize,
    acc: u64,
    bits: u32,
}

impl<'a> BitWriter<'a> {
    /// A writer at the start of `buf`.
    pub(super) fn new(buf: &'a mut [u8]) -> Self {
        Self {
            buf,
            pos: 0,
            acc: 0,
            bits: 0,
        }
    }
}

impl BitWriter<'_> {
    /// Adds the low `count` bits of `value`; the caller flushes before 64 bits are held.
    #[inline(always)]
    pub(super) fn push(&mut self, value: u32, count: u32) {
        self.acc |= u64::from(value) << self.bits;
        self.bits += count;
    }

    /// Stores the whole bytes held (fewer than 8 bits stay).
    #[inline(always)]
    pub(super) fn flush(&mut self) {
        self.buf[self.pos..self.pos + 8].copy_from_slice(&self.acc.to_le_bytes());
        let whole = self.bits >> 3;
        self.pos += whole as usize;
        self.acc = if whole == 8 {
            0
        } else {
            self.acc >> (8 * whole)
        };
        self.bits &= 7;
    }

    /// [`Self::push`] then [`Self::flush`] (`count` at most 32).
    #[inline(always)]
    pub(super) fn put(&mut self, value: u32, count: u32) {
        self.push(value, count);
        self.flush();
    }

    /// Bytes written, the last one padded with zero bits.
    pub(super) fn finish(mut self) -> usize {
        self.flush();
        if self.bits > 0 {
            self.buf[self.pos] = self.acc as u8;
            self.pos += 1;
        }
        self.pos
    }
}

/// The code length code's symbols for the lengths `lens` (RFC 1951, 3.2.7): each a symbol
/// 0-18 and its extra bits' value (16: repeat the last length 3-6 times; 17, 18: 3-10 and
/// 11-138 zeros).
pub(super) fn run_length_symbols(lens: &[u8]) -> Vec<(u8, u8)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < lens.len() {
        let l = lens[i];
        let run = lens[i..].iter().take_while(|&&x| x == l).count();
        let mut left = run;
        if l == 0 {
            while left >= 11 {
                let r = left.min(138);
                out.push((18, (r - 11) as u8));
                left -= r;
            }
            if left >= 3 {
                out.push((17, (left - 3) as u8));
                left = 0;
            }
        } else {
            out.push((l, 0));
            left -= 1;
            while left >= 3 {
                let r = left.min(6);
                out.push((16, (r - 3) as u8));
                left -= r;
            }
        }
        out.extend(std::iter::repeat_n((l, 0), left));
        i += run;
    }
    out
}
