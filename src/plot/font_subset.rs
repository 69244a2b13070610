//! A TrueType subset of the embedded font holding only the characters a figure draws, for
//! embedding in SVG files (`@font-face` with a `data:` URL), so that an SVG's text is drawn in
//! the figure's own typeface by any viewer, with or without DejaVu Sans installed
//! (docs/figures.md, "Text").
//!
//! The subset keeps the glyphs of the given characters (and the components of composite
//! glyphs, and glyph 0, `.notdef`), renumbered in their original order, with their outlines,
//! hinting instructions, advances and side bearings, and the `kern` pairs between them (the
//! same pairs the PNG text is kerned with); `cmap` is rebuilt (format 4) for the kept
//! characters. Dropped: `GPOS`, `GSUB`, `GDEF` and `MATH` (layout for scripts and mathematics a
//! figure does not use; without `GPOS` a viewer kerns with `kern`, as the PNG text is kerned),
//! `FFTM` (a build time stamp) and the glyph names (`post` format 3). The naming table, with the
//! copyright and the licence, is kept unchanged; the family name, "DejaVu Sans", names neither
//! Bitstream nor Vera, as the Bitstream Vera licence asks of modified copies
//! (`assets/fonts/LICENSE-DejaVu.txt`).
//!
//! TrueType layout as in the OpenType specification (tables `head`, `maxp`, `hhea`, `hmtx`,
//! `loca`, `glyf`, `cmap` format 4, `kern` format 0, `post`).

use std::collections::{BTreeMap, BTreeSet};

/// A font the subsetter cannot read (never user input: the embedded font is fixed).
#[derive(Debug, thiserror::Error)]
#[error("font subset: {0}")]
pub struct SubsetError(String);

fn bad(what: &str) -> SubsetError {
    SubsetError(what.to_string())
}

fn u16_at(d: &[u8], at: usize) -> Result<u16, SubsetError> {
    d.get(at..at + 2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .ok_or_else(|| bad("truncated table"))
}

fn u32_at(d: &[u8], at: usize) -> Result<u32, SubsetError> {
    d.get(at..at + 4)
        .map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
        .ok_or_else(|| bad("truncated table"))
}

/// The tables of a TrueType file, by tag.
fn tables(font: &[u8]) -> Result<BTreeMap<[u8; 4], &[u8]>, SubsetError> {
    let n = u16_at(font, 4)? as usize;
    let mut out = BTreeMap::new();
    for k in 0..n {
        let rec = 12 + 16 * k;
        let tag: [u8; 4] = font
            .get(rec..rec + 4)
            .ok_or_else(|| bad("truncated table directory"))?
            .try_into()
            .map_err(|_| bad("table tag"))?;
        let (off, len) = (
            u32_at(font, rec + 8)? as usize,
            u32_at(font, rec + 12)? as usize,
        );
        let data = font
            .get(off..off + len)
            .ok_or_else(|| bad("table beyond the end of the file"))?;
        out.insert(tag, data);
    }
    Ok(out)
}

fn table<'a>(t: &BTreeMap<[u8; 4], &'a [u8]>, tag: &[u8; 4]) -> Result<&'a [u8], SubsetError> {
    t.get(tag)
        .copied()
        .ok_or_else(|| SubsetError(format!("no {} table", String::from_utf8_lossy(tag))))
}

/// Composite glyph flags (OpenType `glyf`).
const ARG_1_AND_2_ARE_WORDS: u16 = 0x0001;
const WE_HAVE_A_SCALE: u16 = 0x0008;
const MORE_COMPONENTS: u16 = 0x0020;
const WE_HAVE_AN_X_AND_Y_SCALE: u16 = 0x0040;
const WE_HAVE_A_TWO_BY_TWO: u16 = 0x0080;

/// The byte offsets of the component glyph indices of a composite glyph (empty for a simple
/// glyph or an empty one).
fn component_offsets(glyph: &[u8]) -> Result<Vec<usize>, SubsetError> {
    if glyph.len() < 10 || (u16_at(glyph, 0)? as i16) >= 0 {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    let mut at = 10;
    loop {
        let flags = u16_at(glyph, at)?;
        out.push(at + 2);
        at += 4 + if flags & ARG_1_AND_2_ARE_WORDS != 0 {
            4
        } else {
            2
        };
        at += if flags & WE_HAVE_A_SCALE != 0 {
            2
        } else if flags & WE_HAVE_AN_X_AND_Y_SCALE != 0 {
            4
        } else if flags & WE_HAVE_A_TWO_BY_TWO != 0 {
            8
        } else {
            0
        };
        if flags & MORE_COMPONENTS == 0 {
            return Ok(out);
        }
    }
}

/// The subset of TrueType `font` for `chars` (characters outside the font or outside the Basic
/// Multilingual Plane are left out; they would be drawn as `.notdef` in the PNG too). `glyph_id`
/// maps a character to its glyph in `font` (the font's own `cmap`, read by the caller's parser).
pub fn subset(
    font: &[u8],
    chars: &BTreeSet<char>,
    glyph_id: impl Fn(char) -> u16,
) -> Result<Vec<u8>, SubsetError> {
    let t = tables(font)?;
    let (head, maxp, hhea, hmtx) = (
        table(&t, b"head")?,
        table(&t, b"maxp")?,
        table(&t, b"hhea")?,
        table(&t, b"hmtx")?,
    );
    let (loca, glyf) = (table(&t, b"loca")?, table(&t, b"glyf")?);
    let n_glyphs = u16_at(maxp, 4)? as usize;
    let long_loca = u16_at(head, 50)? != 0;
    let glyph = |g: usize| -> Result<&[u8], SubsetError> {
        let (a, b) = if long_loca {
            (
                u32_at(loca, 4 * g)? as usize,
                u32_at(loca, 4 * g + 4)? as usize,
            )
        } else {
            (
                2 * u16_at(loca, 2 * g)? as usize,
                2 * u16_at(loca, 2 * g + 2)? as usize,
            )
        };
        glyf.get(a..b).ok_or_else(|| bad("glyph beyond glyf"))
    };

    // The kept characters and glyphs: .notdef, each character's glyph, their components.
    let cmap: Vec<(u16, u16)> = chars
        .iter()
        .filter_map(|&c| {
            let code = u16::try_from(c as u32).ok()?;
            let g = glyph_id(c);
            (g != 0 && (g as usize) < n_glyphs && code != 0xFFFF).then_some((code, g))
        })
        .collect();
    let mut keep: BTreeSet<u16> = std::iter::once(0)
        .chain(cmap.iter().map(|&(_, g)| g))
        .collect();
    let mut todo: Vec<u16> = keep.iter().copied().collect();
    while let Some(g) = todo.pop() {
        let data = glyph(g as usize)?;
        for at in component_offsets(data)? {
            let c = u16_at(data, at)?;
            if (c as usize) < n_glyphs && keep.insert(c) {
                todo.push(c);
            }
        }
    }
    let order: Vec<u16> = keep.iter().copied().collect();
    let new_id: BTreeMap<u16, u16> = order
        .iter()
        .enumerate()
        .map(|(k, &g)| (g, k as u16))
        .collect();

    // glyf and loca (long offsets), components renumbered.
    let (new_glyf, new_loca) = glyf_and_loca(&order, &new_id, &glyph)?;
    let new_hmtx = hmtx_of(&order, hhea, hmtx)?;

    let mut out_tables: BTreeMap<[u8; 4], Vec<u8>> = BTreeMap::new();
    let mut new_head = head.to_vec();
    new_head[8..12].copy_from_slice(&[0; 4]); // checkSumAdjustment, set below
    new_head[50..52].copy_from_slice(&1u16.to_be_bytes()); // long loca
    let mut new_maxp = maxp.to_vec();
    new_maxp[4..6].copy_from_slice(&(order.len() as u16).to_be_bytes());
    let mut new_hhea = hhea.to_vec();
    new_hhea[34..36].copy_from_slice(&(order.len() as u16).to_be_bytes());
    let mut new_post = table(&t, b"post")?
        .get(..32)
        .ok_or_else(|| bad("post too short"))?
        .to_vec();
    new_post[0..4].copy_from_slice(&0x0003_0000u32.to_be_bytes());
    out_tables.insert(*b"head", new_head);
    out_tables.insert(*b"maxp", new_maxp);
    out_tables.insert(*b"hhea", new_hhea);
    out_tables.insert(*b"hmtx", new_hmtx);
    out_tables.insert(*b"loca", new_loca);
    out_tables.insert(*b"glyf", new_glyf);
    out_tables.insert(*b"post", new_post);
    out_tables.insert(*b"cmap", cmap_format4(&cmap, &new_id));
    if let Some(kern) = t.get(b"kern") {
        out_tables.insert(*b"kern", kern_subset(kern, &new_id)?);
    }
    for tag in [b"OS/2", b"name", b"cvt ", b"fpgm", b"prep", b"gasp"] {
        if let Some(d) = t.get(tag) {
            out_tables.insert(*tag, d.to_vec());
        }
    }
    Ok(assemble(out_tables))
}

/// The kept glyphs' `glyf` table (each padded to 4 bytes, its components renumbered by
/// `new_id`) and its `loca` table of long offsets.
fn glyf_and_loca<'f>(
    order: &[u16],
    new_id: &BTreeMap<u16, u16>,
    glyph: &dyn Fn(usize) -> Result<&'f [u8], SubsetError>,
) -> Result<(Vec<u8>, Vec<u8>), SubsetError> {
    let mut new_glyf = Vec::new();
    let mut new_loca = Vec::with_capacity(4 * (order.len() + 1));
    for &g in order {
        new_loca.extend_from_slice(&(new_glyf.len() as u32).to_be_bytes());
        let mut data = glyph(g as usize)?.to_vec();
        for at in component_offsets(&data)? {
            let c = u16_at(&data, at)?;
            let to = new_id.get(&c).copied().unwrap_or(0);
            data[at..at + 2].copy_from_slice(&to.to_be_bytes());
        }
        new_glyf.extend_from_slice(&data);
        while new_glyf.len() % 4 != 0 {
            new_glyf.push(0);
        }
    }
    new_loca.extend_from_slice(&(new_glyf.len() as u32).to_be_bytes());
    Ok((new_glyf, new_loca))
}

/// `hmtx`: one (advance, left side bearing) per kept glyph.
fn hmtx_of(order: &[u16], hhea: &[u8], hmtx: &[u8]) -> Result<Vec<u8>, SubsetError> {
    let n_metrics = u16_at(hhea, 34)? as usize;
    let mut new_hmtx = Vec::with_capacity(4 * order.len());
    for &g in order {
        let g = g as usize;
        let advance = u16_at(hmtx, 4 * g.min(n_metrics.saturating_sub(1)))?;
        let lsb = if g < n_metrics {
            u16_at(hmtx, 4 * g + 2)?
        } else {
            u16_at(hmtx, 4 * n_metrics + 2 * (g - n_metrics))?
        };
        new_hmtx.extend_from_slice(&advance.to_be_bytes());
        new_hmtx.extend_from_slice(&lsb.to_be_bytes());
    }
    Ok(new_hmtx)
}

/// A `cmap` with one format 4 subtable (Unicode BMP) for `(code, old glyph)` pairs, sorted by
/// code: one segment per character, and the final 0xFFFF segment.
fn cmap_format4(cmap: &[(u16, u16)], new_id: &BTreeMap<u16, u16>) -> Vec<u8> {
    let seg = cmap.len() + 1;
    let mut ends = Vec::new();
    let mut starts = Vec::new();
    let mut deltas = Vec::new();
    for &(code, g) in cmap {
        let to = new_id[&g];
        ends.push(code);
        starts.push(code);
        deltas.push(to.wrapping_sub(code));
    }
    ends.push(0xFFFF);
    starts.push(0xFFFF);
    deltas.push(1);
    let mut sub = Vec::new();
    let len = 16 + 8 * seg;
    for v in [4u16, len as u16, 0, 2 * seg as u16]
        .into_iter()
        .chain(search_header(seg, 2))
    {
        sub.extend_from_slice(&v.to_be_bytes());
    }
    for v in &ends {
        sub.extend_from_slice(&v.to_be_bytes());
    }
    sub.extend_from_slice(&0u16.to_be_bytes()); // reservedPad
    for v in starts.iter().chain(&deltas) {
        sub.extend_from_slice(&v.to_be_bytes());
    }
    sub.extend_from_slice(&vec![0u8; 2 * seg]); // idRangeOffset: all 0
                                                // Two encoding records (Unicode BMP, Windows Unicode BMP) sharing the subtable.
    let mut out = Vec::new();
    for v in [0u16, 2, 0, 3] {
        out.extend_from_slice(&v.to_be_bytes());
    }
    out.extend_from_slice(&20u32.to_be_bytes());
    for v in [3u16, 1] {
        out.extend_from_slice(&v.to_be_bytes());
    }
    out.extend_from_slice(&20u32.to_be_bytes());
    out.extend_from_slice(&sub);
    out
}

/// The `kern` table (version 0) with the horizontal format 0 pairs between kept glyphs,
/// renumbered and sorted (other subtables are left out).
fn kern_subset(kern: &[u8], new_id: &BTreeMap<u16, u16>) -> Result<Vec<u8>, SubsetError> {
    let mut pairs: Vec<(u16, u16, u16)> = Vec::new();
    if u16_at(kern, 0)? == 0 {
        let n = u16_at(kern, 2)? as usize;
        let mut at = 4;
        for _ in 0..n {
            let len = u16_at(kern, at + 2)? as usize;
            let coverage = u16_at(kern, at + 4)?;
            // Format 0 (high byte 0), horizontal (bit 0), not minimum or cross-stream.
            if coverage >> 8 == 0 && coverage & 0x7 == 0x1 {
                let n_pairs = u16_at(kern, at + 6)? as usize;
                for k in 0..n_pairs {
                    let p = at + 14 + 6 * k;
                    let (l, r) = (u16_at(kern, p)?, u16_at(kern, p + 2)?);
                    if let (Some(&l), Some(&r)) = (new_id.get(&l), new_id.get(&r)) {
                        pairs.push((l, r, u16_at(kern, p + 4)?));
                    }
                }
            }
            at += len.max(6);
        }
    }
    pairs.sort_unstable();
    pairs.dedup_by_key(|p| (p.0, p.1));
    let n = pairs.len();
    let mut out = Vec::new();
    for v in [0u16, 1, 0, (14 + 6 * n) as u16, 0x0001, n as u16]
        .into_iter()
        .chain(search_header(n, 6))
    {
        out.extend_from_slice(&v.to_be_bytes());
    }
    for (l, r, v) in pairs {
        for x in [l, r, v] {
            out.extend_from_slice(&x.to_be_bytes());
        }
    }
    Ok(out)
}

/// The binary-search header of an OpenType array of `n` records of `unit` bytes (table
/// directory, `cmap` format 4 segments, `kern` pairs): searchRange (`unit` times the largest
/// power of two not above `n`), entrySelector (its log2), rangeShift (the rest, in bytes).
fn search_header(n: usize, unit: usize) -> [u16; 3] {
    let pow = if n == 0 { 0 } else { 1usize << n.ilog2() };
    [
        (unit * pow) as u16,
        pow.checked_ilog2().unwrap_or(0) as u16,
        (unit * (n - pow)) as u16,
    ]
}

fn checksum(d: &[u8]) -> u32 {
    d.chunks(4).fold(0u32, |s, c| {
        let mut b = [0u8; 4];
        b[..c.len()].copy_from_slice(c);
        s.wrapping_add(u32::from_be_bytes(b))
    })
}

/// The font file of `tables` (sorted by tag, each 4-byte aligned), with the table checksums
/// and `head.checkSumAdjustment`.
fn assemble(tables: BTreeMap<[u8; 4], Vec<u8>>) -> Vec<u8> {
    let n = tables.len();
    let mut out = Vec::new();
    out.extend_from_slice(&0x0001_0000u32.to_be_bytes());
    for v in std::iter::once(n as u16).chain(search_header(n, 16)) {
        out.extend_from_slice(&v.to_be_bytes());
    }
    let mut offset = 12 + 16 * n;
    let mut body = Vec::new();
    let mut head_at = None;
    for (tag, data) in &tables {
        out.extend_from_slice(tag);
        out.extend_from_slice(&checksum(data).to_be_bytes());
        out.extend_from_slice(&(offset as u32).to_be_bytes());
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        if tag == b"head" {
            head_at = Some(offset);
        }
        body.extend_from_slice(data);
        while body.len() % 4 != 0 {
            body.push(0);
        }
        offset = 12 + 16 * n + body.len();
    }
    out.extend_from_slice(&body);
    if let Some(h) = head_at {
        let adjust = 0xB1B0_AFBAu32.wrapping_sub(checksum(&out));
        out[h + 8..h + 12].copy_from_slice(&adjust.to_be_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ab_glyph::{Font, FontRef};

    /// Read back by an independent parser (ab_glyph on ttf-parser), the subset maps every kept
    /// character to a glyph with the original's outline, advance and side bearing, kerns
    /// every pair as the original does, and its checksums hold; random characters the font
    /// covers, fresh each run, beside the figures' own.
    #[test]
    fn subset_keeps_outlines_metrics_and_kerning() {
        let font = super::super::font::DEJAVU_SANS;
        let original = FontRef::try_from_slice(font).unwrap();
        let mut rng = crate::rng::SplitMix64::fresh("font subset");
        let mut chars: BTreeSet<char> = "|B| of the actuator, plane y = 0 (mT) x (cm) µN 1e-5 Å \
             AVAWTo Fig. 2(c) −0.5 °"
            .chars()
            .collect();
        while chars.len() < 120 {
            let c = char::from_u32(0x20 + (rng.next_u64() % 0x2500) as u32).unwrap_or(' ');
            if original.glyph_id(c).0 != 0 {
                chars.insert(c);
            }
        }
        let sub = subset(font, &chars, |c| original.glyph_id(c).0).unwrap();
        let small = FontRef::try_from_slice(&sub).expect("the subset parses");
        assert_eq!(checksum(&sub), 0xB1B0_AFBA, "whole-file checksum");
        for (tag, data) in tables(&sub).unwrap() {
            let n = u16_at(&sub, 4).unwrap() as usize;
            let rec = (0..n)
                .map(|k| 12 + 16 * k)
                .find(|&r| sub[r..r + 4] == tag)
                .unwrap();
            let expect = if &tag == b"head" {
                let mut h = data.to_vec();
                h[8..12].copy_from_slice(&[0; 4]);
                checksum(&h)
            } else {
                checksum(data)
            };
            assert_eq!(u32_at(&sub, rec + 4).unwrap(), expect, "{tag:?} checksum");
        }
        assert!(
            small.glyph_count() < 2 * chars.len(),
            "{} glyphs",
            small.glyph_count()
        );
        for &c in &chars {
            let (a, b) = (original.glyph_id(c), small.glyph_id(c));
            if a.0 == 0 {
                assert_eq!(b.0, 0, "{c:?}");
                continue;
            }
            assert_ne!(b.0, 0, "{c:?} lost");
            assert_eq!(
                original.h_advance_unscaled(a),
                small.h_advance_unscaled(b),
                "{c:?}"
            );
            assert_eq!(
                original.h_side_bearing_unscaled(a),
                small.h_side_bearing_unscaled(b),
                "{c:?}"
            );
            let (oa, ob) = (original.outline(a), small.outline(b));
            assert_eq!(oa.is_some(), ob.is_some(), "{c:?}");
            if let (Some(oa), Some(ob)) = (oa, ob) {
                assert_eq!(oa.bounds, ob.bounds, "{c:?}");
                assert_eq!(
                    format!("{:?}", oa.curves),
                    format!("{:?}", ob.curves),
                    "{c:?}"
                );
            }
        }
        let mut kerned = 0;
        for &l in &chars {
            for &r in &chars {
                let k0 = original.kern_unscaled(original.glyph_id(l), original.glyph_id(r));
                let k1 = small.kern_unscaled(small.glyph_id(l), small.glyph_id(r));
                assert_eq!(k0, k1, "kern {l:?}{r:?}");
                kerned += (k0 != 0.0) as usize;
            }
        }
        assert!(
            kerned > 10,
            "only {kerned} kerned pairs: the test would not see lost kerning"
        );
        // A character the font lacks maps to .notdef in both.
        let none: BTreeSet<char> = ['\u{E000}', 'a'].into_iter().collect();
        let sub = subset(font, &none, |c| original.glyph_id(c).0).unwrap();
        let small = FontRef::try_from_slice(&sub).unwrap();
        assert_eq!(small.glyph_id('\u{E000}').0, 0);
        assert_ne!(small.glyph_id('a').0, 0);
        assert_eq!(small.glyph_id('b').0, 0);
    }
}
