//! Float32 EXR field maps, written block by block so that memory stays bounded by one block
//! of scan lines whatever the map's size.
//!
//! Channels are named (`B.x`, `Bmag`, `J.xy`, ...); the grid's pose, extents, orientation of
//! the lines and the units of every channel go into text attributes of the header.
//!
//! Blocks are compressed on a pool of threads (uncompressed ones written on a thread of their
//! own) while the caller's [`RowSource`] evaluates the next ones on the calling thread, so a
//! GPU evaluation overlaps the compression and the disk; the blocks
//! are written in increasing order whatever thread finishes first, so the file's bytes do not
//! depend on the number of threads (docs/output.md).
//!
//! The exr crate keeps custom attributes in a `HashMap`, whose order changes from run to run;
//! [`write_exr`] rewrites each header's attributes sorted by name after writing (same bytes,
//! permuted within the header, so no offset moves), so that the same map is the same file.

use std::io::{Read, Seek, SeekFrom, Write};

use exr::block::chunk::Chunk;
use exr::block::writer::ChunksWriter;
use exr::block::UncompressedBlock;
use exr::prelude::*;
use smallvec::SmallVec;

use super::exr_zip::{zip_chunk, DEFAULT_ZIP_LEVEL};

/// Supplies the samples of one scan line: `width * channels` values, pixel-major
/// (`row[x * channels + c]`), channels in the order given to [`write_exr`]. Lines are asked for
/// layer by layer, top to bottom.
pub trait RowSource {
    /// Line `y` (0 = the top line of the image) of layer `layer`.
    fn row(&mut self, layer: usize, y: usize) -> std::io::Result<&[f32]>;
}

/// The lossless EXR compressions a float32 map can use (`--exr-compression`). PXR24 (float32
/// rounded to 24 bits) and B44 (half floats only) are lossy and left out: a map's floats must
/// read back as evaluated. Measured sizes and times: docs/output.md.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ExrCompression {
    /// Uncompressed: the fastest to write, the largest.
    None,
    /// Run-length encoding.
    Rle,
    /// zlib, one scan line per block.
    Zips,
    /// zlib, 16 scan lines per block (the default: the size of `zips` at its speed or
    /// better, readable everywhere; deflated at [`ExrOptions::zip_level`]).
    #[default]
    Zip,
    /// Wavelet and Huffman, 32 lines per block.
    Piz,
}

crate::choice::named_choice!(ExrCompression, "EXR compression");

impl ExrCompression {
    /// Every compression with its word, as on the command line, and its help.
    pub const ALL: [(Self, &'static str, &'static str); 5] = [
        (
            Self::None,
            "none",
            "uncompressed: the fastest to write, the largest",
        ),
        (Self::Rle, "rle", "run-length encoding"),
        (Self::Zips, "zips", "zlib, one scan line per block"),
        (
            Self::Zip,
            "zip",
            "zlib, 16 scan lines per block (the size of `zips` at its speed or better, \
             readable everywhere)",
        ),
        (Self::Piz, "piz", "wavelet and Huffman, 32 lines per block"),
    ];

    /// The exr crate's compression.
    pub fn to_exr(self) -> Compression {
        match self {
            Self::None => Compression::Uncompressed,
            Self::Rle => Compression::RLE,
            Self::Zips => Compression::ZIP1,
            Self::Zip => Compression::ZIP16,
            Self::Piz => Compression::PIZ,
        }
    }
}

/// How a map is encoded: the compression, the deflate level of `zip` and `zips`, and the
/// threads that compress (0: one per core, 1: the calling thread only; the bytes are the same
/// either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExrOptions {
    /// Block compression.
    pub compression: ExrCompression,
    /// Level of `zip` and `zips` blocks, in [`ZIP_LEVELS`](super::exr_zip::ZIP_LEVELS): 0 is
    /// magswarm's coder of repeated channel lines, 1-9 deflate's levels (ignored by the others).
    pub zip_level: u8,
    /// Compression threads (0: all cores).
    pub threads: usize,
}

impl Default for ExrOptions {
    fn default() -> Self {
        Self {
            compression: ExrCompression::default(),
            zip_level: DEFAULT_ZIP_LEVEL,
            threads: 0,
        }
    }
}

/// One layer (EXR part) of a map: its name and text attributes.
#[derive(Debug, Clone)]
pub struct ExrLayer {
    /// Layer name, e.g. "field" or "z0003".
    pub name: String,
    /// Text attributes of its header.
    pub attributes: Vec<(String, String)>,
}

/// Most bytes of uncompressed blocks queued for the writer thread: enough to keep it busy
/// while the next chunk is evaluated, small beside a chunk's own buffers.
const WRITE_AHEAD_BYTES: usize = 32 << 20;

/// Writes an EXR of one or more layers of `width x height` float32 pixels with the named
/// channels (a plane map has one layer; a box map one per slice), attributes in a fixed order,
/// compressed as `options` say (`ExrOptions::default()`: ZIP on every core).
pub fn write_exr_with<F: Read + Write + Seek + Send>(
    file: &mut F,
    width: usize,
    height: usize,
    channels: &[String],
    layers: &[ExrLayer],
    source: &mut dyn RowSource,
    options: ExrOptions,
) -> std::io::Result<()> {
    // EXR stores channels sorted by name.
    let (order, headers) = exr_headers((width, height), channels, layers, options);
    let nch = channels.len();
    let mut failure: Option<std::io::Error> = None;
    let to_io = |e: exr::error::Error| std::io::Error::other(e.to_string());
    let mut out = std::io::BufWriter::new(&mut *file);
    exr::block::write(&mut out, headers, true, |meta, writer| {
        // The line being written, channel-planar in the file's channel order: each source
        // line is transposed once and its channels copied out whole, not sample by sample
        // (docs/output.md, "How a map is written").
        let mut line_at: Option<(usize, usize)> = None;
        let mut planar: Vec<f32> = vec![0.0; width * nch];
        let blocks = meta.collect_ordered_blocks(|index| {
            let chans = &meta.headers[index.layer].channels;
            UncompressedBlock::from_lines(chans, index, |line| {
                let y = line.location.position.y();
                if line_at != Some((index.layer, y)) {
                    line_at = Some((index.layer, y));
                    match source.row(index.layer, y) {
                        Ok(row) => {
                            for (k, &c) in order.iter().enumerate() {
                                let dst = &mut planar[k * width..(k + 1) * width];
                                for (x, d) in dst.iter_mut().enumerate() {
                                    *d = row[x * nch + c];
                                }
                            }
                        }
                        Err(e) => {
                            if failure.is_none() {
                                failure = Some(e);
                            }
                            planar.fill(0.0);
                        }
                    }
                }
                let k = line.location.channel;
                line.write_samples_from_slice(&planar[k * width..(k + 1) * width])
                    .expect("line length matches the image width")
            })
        });
        let mut writer = writer.on_progress(|_| {});
        let headers = &meta.headers;
        let code =
            |(index, block): (usize, UncompressedBlock)| -> exr::error::Result<(usize, Chunk)> {
                let chunk = match options.compression {
                    ExrCompression::Zip | ExrCompression::Zips => {
                        zip_chunk(&headers[block.index.layer], block, options.zip_level)?
                    }
                    _ => block.compress_to_chunk(headers)?,
                };
                Ok((index, chunk))
            };
        if options.threads == 1 {
            // Everything on the calling thread, block after block.
            for block in blocks {
                let (index, chunk) = code(block)?;
                writer.write_chunk(index, chunk)?;
            }
            return Ok(());
        }
        let line_bytes = width * nch * 4;
        if options.compression == ExrCompression::None {
            // An uncompressed block is one scan line.
            return write_behind(writer, &meta, blocks, line_bytes.max(1));
        }
        let block_lines = options.compression.to_exr().scan_lines_per_block();
        let block_bytes = (line_bytes * block_lines).max(1);
        write_coded_on_pool(writer, blocks, &code, options.threads, block_bytes)
    })
    .map_err(to_io)?;
    out.flush()?;
    drop(out);
    if let Some(e) = failure {
        return Err(e);
    }
    canonical_attribute_order(file)
}

/// The channels' order in the file (sorted by name, as EXR stores them: indices into
/// `channels`) and one header per layer, with its attributes.
fn exr_headers(
    (width, height): (usize, usize),
    channels: &[String],
    layers: &[ExrLayer],
    options: ExrOptions,
) -> (Vec<usize>, SmallVec<[exr::meta::header::Header; 3]>) {
    let mut order: Vec<usize> = (0..channels.len()).collect();
    order.sort_by(|a, b| channels[*a].cmp(&channels[*b]));
    let descs: SmallVec<[ChannelDescription; 5]> = order
        .iter()
        .map(|&i| ChannelDescription::new(channels[i].as_str(), SampleType::F32, true))
        .collect();
    let headers: SmallVec<[exr::meta::header::Header; 3]> = layers
        .iter()
        .map(|layer| {
            let mut header = exr::meta::header::Header::new(
                Text::from(layer.name.as_str()),
                (width, height),
                descs.clone(),
            )
            .with_encoding(
                options.compression.to_exr(),
                exr::meta::BlockDescription::ScanLines,
                LineOrder::Increasing,
            );
            for (k, v) in &layer.attributes {
                header.own_attributes.other.insert(
                    Text::from(k.as_str()),
                    AttributeValue::Text(Text::from(v.as_str())),
                );
            }
            header
        })
        .collect();
    (order, headers)
}

/// Uncompressed blocks written on a thread of their own while the calling thread evaluates
/// and lays out the next ones, at most WRITE_AHEAD_BYTES of blocks of `block_bytes` in flight
/// (the same blocks in the same order).
fn write_behind<W: ChunksWriter + Send>(
    writer: W,
    meta: &exr::meta::MetaData,
    blocks: impl Iterator<Item = (usize, UncompressedBlock)>,
    block_bytes: usize,
) -> exr::error::UnitResult {
    let in_flight = (WRITE_AHEAD_BYTES / block_bytes).max(2);
    let (tx, rx) = std::sync::mpsc::sync_channel(in_flight);
    std::thread::scope(|s| {
        let written = std::thread::Builder::new()
            .name("magswarm exr writer".into())
            .spawn_scoped(s, move || {
                writer.compress_all_blocks_sequential(meta, rx.into_iter())
            })
            .map_err(exr::error::Error::from)?;
        for block in blocks {
            if tx.send(block).is_err() {
                break; // the writer failed: its error is returned below
            }
        }
        drop(tx);
        join(written)
    })
}

/// A block coded: its index in the file's order and its chunk.
type Coded = exr::error::Result<(usize, Chunk)>;

/// Compressed blocks coded by `code` on a pool of `threads` (one per core where 0) and written
/// in order by a writer thread, while the calling thread evaluates and lays out the next ones.
/// At most WRITE_AHEAD_BYTES of blocks of `block_bytes` (and at least two per thread) are in
/// flight, so a chunk's blocks are coded while the next chunk is evaluated.
fn write_coded_on_pool<W, C>(
    writer: W,
    blocks: impl Iterator<Item = (usize, UncompressedBlock)>,
    code: &C,
    threads: usize,
    block_bytes: usize,
) -> exr::error::UnitResult
where
    W: ChunksWriter + Send,
    C: Fn((usize, UncompressedBlock)) -> Coded + Sync,
{
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("magswarm exr {i}"))
        .build()
        .map_err(|e| exr::error::Error::from(std::io::Error::other(e.to_string())))?;
    let in_flight = (WRITE_AHEAD_BYTES / block_bytes).max(2 * pool.current_num_threads());
    // A slot is taken before a block is handed to the pool and given back once the writer
    // has written it.
    let (slot_tx, slot_rx) = std::sync::mpsc::sync_channel::<()>(in_flight);
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let failed = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|s| {
        let failed = &failed;
        let written = std::thread::Builder::new()
            .name("magswarm exr writer".into())
            .spawn_scoped(s, move || write_in_order(writer, done_rx, slot_rx, failed))
            .map_err(exr::error::Error::from)?;
        pool.in_place_scope(|scope| {
            for (seq, block) in blocks.enumerate() {
                if failed.load(std::sync::atomic::Ordering::Relaxed) || slot_tx.send(()).is_err() {
                    break; // the writer failed: its error is returned below
                }
                let done = done_tx.clone();
                scope.spawn(move |_| {
                    let _ = done.send((seq, code(block)));
                });
            }
        });
        drop(done_tx);
        join(written)
    })
}

/// The writer thread of [`write_coded_on_pool`]: writes the coded blocks in their order as
/// they come (`seq`, their place), gives back a slot for each, and marks `failed` at the first
/// error.
fn write_in_order<W: ChunksWriter>(
    mut writer: W,
    done: std::sync::mpsc::Receiver<(usize, Coded)>,
    slots: std::sync::mpsc::Receiver<()>,
    failed: &std::sync::atomic::AtomicBool,
) -> exr::error::UnitResult {
    let mut pending: std::collections::BTreeMap<usize, Coded> = std::collections::BTreeMap::new();
    let mut next = 0usize;
    let mut result = Ok(());
    for (seq, coded) in done {
        pending.insert(seq, coded);
        while let Some(coded) = pending.remove(&next) {
            next += 1;
            let _ = slots.recv();
            if result.is_ok() {
                result = coded.and_then(|(index, chunk)| writer.write_chunk(index, chunk));
                if result.is_err() {
                    failed.store(true, std::sync::atomic::Ordering::Relaxed);
                }
            }
        }
    }
    if result.is_ok() && !pending.is_empty() {
        // A block's task ended without its result (it panicked): the file would lack the
        // block.
        result = Err(exr::error::Error::from(std::io::Error::other(
            "an EXR block was not compressed",
        )));
    }
    result
}

/// The result of a writer thread; its panic as an error.
fn join(
    thread: std::thread::ScopedJoinHandle<'_, exr::error::UnitResult>,
) -> exr::error::UnitResult {
    thread.join().unwrap_or_else(|_| {
        Err(exr::error::Error::from(std::io::Error::other(
            "the EXR writer thread panicked",
        )))
    })
}

/// Sorts the attributes of every header of the EXR in `file` by name, in place.
fn canonical_attribute_order<F: Read + Write + Seek>(file: &mut F) -> std::io::Result<()> {
    let mut head = Vec::new();
    let mut want: u64 = 1 << 16;
    loop {
        file.seek(SeekFrom::Start(0))?;
        head.clear();
        Read::by_ref(file).take(want).read_to_end(&mut head)?;
        if let Some(sorted) = sorted_headers(&head) {
            file.seek(SeekFrom::Start(0))?;
            file.write_all(&sorted)?;
            file.seek(SeekFrom::End(0))?;
            return file.flush();
        }
        if (head.len() as u64) < want || want >= 1 << 28 {
            // Not a header this function understands: leave the (valid) file as it is.
            return Ok(());
        }
        want *= 4;
    }
}

/// The header part of an EXR file (`bytes` must hold all of it) with each header's attributes
/// sorted by name; `None` if `bytes` ends before the headers do. OpenEXR layout: magic, version
/// flags (bit 12: multi-part), then per header `name\0 type\0 size:i32 value` attributes and a
/// 0 byte; a multi-part file ends its list of headers with one more 0 byte.
fn sorted_headers(bytes: &[u8]) -> Option<Vec<u8>> {
    if bytes.get(..4)? != [0x76, 0x2f, 0x31, 0x01] {
        return None;
    }
    let flags = u32::from_le_bytes(bytes.get(4..8)?.try_into().ok()?);
    let multipart = flags & 0x1000 != 0;
    let zero_after = |from: usize| -> Option<usize> {
        Some(from + bytes.get(from..)?.iter().position(|&b| b == 0)?)
    };
    let mut out = bytes[..8].to_vec();
    let mut at = 8;
    loop {
        let mut attributes: Vec<(&[u8], &[u8])> = Vec::new();
        loop {
            let name_end = zero_after(at)?;
            if name_end == at {
                at += 1;
                break;
            }
            let type_end = zero_after(name_end + 1)?;
            let size = i32::from_le_bytes(bytes.get(type_end + 1..type_end + 5)?.try_into().ok()?);
            let end = type_end + 5 + usize::try_from(size).ok()?;
            attributes.push((&bytes[at..name_end], bytes.get(at..end)?));
            at = end;
        }
        attributes.sort_by(|a, b| a.0.cmp(b.0));
        for (_, whole) in attributes {
            out.extend_from_slice(whole);
        }
        out.push(0);
        if !multipart {
            break;
        }
        if *bytes.get(at)? == 0 {
            out.push(0);
            break;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests;
